//! `ctrlgraph compare REFERENCE RUN…` prints each run's MAE and its improvement over the reference,
//! I% = (1 − MAE_run / MAE_ref)·100 (docs/model.md S9). The MAEs are set by hand in copies of a real run's
//! summary.json, so the printed numbers are checked against values computed here, not against another run.

use std::path::{Path, PathBuf};
use std::process::Command;

fn ctrlgraph(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."))
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A copy of `summary` in `dir/name/summary.json` with `metrics.mae_m` replaced (or removed, for `None`).
fn with_mae(summary: &serde_json::Value, dir: &Path, name: &str, mae: Option<f64>) -> PathBuf {
    let mut s = summary.clone();
    let m = s["metrics"].as_object_mut().expect("metrics object");
    match mae {
        Some(v) => {
            m.insert("mae_m".into(), v.into());
        }
        None => {
            m.remove("mae_m");
        }
    }
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("summary.json"), serde_json::to_string(&s).unwrap()).unwrap();
    d
}

/// The number after `key` in `line`, up to the next space or comma.
fn number_after(line: &str, key: &str) -> f64 {
    let rest = &line[line
        .find(key)
        .unwrap_or_else(|| panic!("`{key}` in `{line}`"))
        + key.len()..];
    let end = rest.find([' ', ',']).unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|_| panic!("a number after `{key}` in `{line}`"))
}

#[test]
fn compare_prints_the_improvement_of_each_run() {
    let dir = std::env::temp_dir().join(format!("cg-compare-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let base = dir.join("base");
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/lqr.ron",
        "--duration",
        "1",
        "--no-log",
        "--out",
        base.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(base.join("summary.json")).unwrap()).unwrap();
    // Reference 0.08 m; a run 0.0612347 m better by 23.45662… %, one 0.1 m worse by 25 %, one equal.
    let (r, better, worse, same) = (0.08, 0.0612347, 0.1, 0.08);
    let dirs: Vec<PathBuf> = [
        ("ref", r),
        ("better", better),
        ("worse", worse),
        ("same", same),
    ]
    .iter()
    .map(|(n, v)| with_mae(&summary, &dir, n, Some(*v)))
    .collect();
    let args: Vec<&str> = dirs.iter().map(|d| d.to_str().unwrap()).collect();
    let mut cmd = vec!["compare"];
    cmd.extend(&args);
    let (c, out, err) = ctrlgraph(&cmd);
    assert_eq!(c, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 4, "{out}");
    assert!(lines[0].starts_with("reference "), "{out}");
    assert_eq!(number_after(lines[0], "MAE "), 0.08, "{out}");
    for (line, mae) in lines[1..].iter().zip([better, worse, same]) {
        // Printed with 6 decimals (MAE) and 2 (I%).
        let want = (1.0 - mae / r) * 100.0;
        assert!((number_after(line, "MAE ") - mae).abs() <= 0.5e-6, "{line}");
        let got = number_after(line, "I% = ");
        assert!(
            (got - want).abs() <= 0.005 + 1e-12,
            "{line}: I% should be {want:.4}"
        );
    }
    assert_eq!(number_after(lines[1], "I% = "), 23.46, "{out}");
    assert_eq!(number_after(lines[2], "I% = "), -25.0, "{out}");
    assert_eq!(number_after(lines[3], "I% = "), 0.0, "{out}");
    // A summary without the MAE is an error naming the file, exit 1.
    let none = with_mae(&summary, &dir, "none", None);
    let (c, _, err) = ctrlgraph(&["compare", args[0], none.to_str().unwrap()]);
    assert_eq!(c, 1, "{err}");
    assert!(
        err.contains("summary.json") && err.contains("no metrics.mae_m"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
