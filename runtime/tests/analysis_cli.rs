//! `ctrlgraph linearize` and `ctrlgraph analyze` as a user meets them: the report, its JSON, the files written
//! and every usage error (docs/analysis.md). The numbers themselves are checked against python-control in
//! tests/tests/analysis.rs.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn ctrlgraph(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn analyze_reports_the_spectral_radius_and_margins() {
    let dir = std::env::temp_dir().join(format!("cg-analyze-{}", std::process::id()));
    let (c, out, err) = ctrlgraph(&[
        "analyze",
        "graphs/analysis/margins_loop.ron",
        "--loop",
        "plant.u[0]",
        "--bode",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(c, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rho = r["spectral_radius"].as_f64().unwrap();
    // |0.97606899 ± 0.08578736i| of python-control's closed loop.
    assert!((rho - 0.979_831_69).abs() < 1e-8, "{rho}");
    assert_eq!(r["stable"], true);
    let gm = r["margins"]["gain_margin"].as_f64().unwrap();
    assert!((gm - 2.214_438_511).abs() < 1e-8, "{gm}");
    for f in ["loop.png", "loop.svg"] {
        let len = std::fs::metadata(dir.join(f)).unwrap().len();
        assert!(len > 5_000, "{f}: {len} bytes");
    }
    assert!(err.contains("exact: plant, error, kp"), "{err}");
    // The text report.
    let (c, out, _) = ctrlgraph(&["analyze", "graphs/analysis/lqr_loop.ron"]);
    assert_eq!(c, 0);
    assert!(out.contains("spectral radius 0.9904752"), "{out}");
    assert!(out.contains("stable (every |λ| < 1)"), "{out}");
    assert!(out.contains("note: not an equilibrium"), "{out}");
    // A loop closed through the simulated Bebop shows no state: no spectral radius is claimed.
    let (c, out, _) = ctrlgraph(&["analyze", "graphs/standalone/lqr_designed.ron", "--json"]);
    assert_eq!(c, 0);
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        r["spectral_radius"].is_null() && r["stable"].is_null(),
        "{out}"
    );
    let (_, out, _) = ctrlgraph(&["analyze", "graphs/standalone/lqr_designed.ron"]);
    assert!(
        out.contains("put the plant in the diagram") && !out.contains("spectral radius"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn linearize_writes_the_formats() {
    let (c, out, err) = ctrlgraph(&[
        "linearize",
        "graphs/analysis/pendulum.ron",
        "--input",
        "torque.u",
        "--output",
        "theta.y",
        "--format",
        "json",
    ]);
    assert_eq!(c, 0, "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(m["states"][0], "theta.x[0]");
    assert_eq!(m["numeric"], serde_json::json!(["sin"]));
    assert!(
        err.contains("central differences") && err.contains("sin"),
        "{err}"
    );
    let (c, out, _) = ctrlgraph(&["linearize", "graphs/analysis/pendulum.ron"]);
    assert_eq!(c, 0);
    assert!(
        out.contains("states: [") && out.contains("\"omega.x[0]\""),
        "RON: {out}"
    );
    // --state moves the operating point: the pendulum hanging straight down (θ = 0) has ∂ω⁺/∂θ = −T g cos 0.
    let f = std::env::temp_dir().join(format!("cg-state-{}.json", std::process::id()));
    std::fs::write(&f, r#"{"states": ["theta.x[0]"], "x0": [0.0]}"#).unwrap();
    let (c, out, err) = ctrlgraph(&[
        "linearize",
        "graphs/analysis/pendulum.ron",
        "--state",
        f.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert_eq!(c, 0, "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    let a10 = m["a"][1][0].as_f64().unwrap();
    assert!((a10 + 0.01 * 9.81).abs() < 1e-10, "{a10}");
    assert!(
        err.contains("not an equilibrium"),
        "the torque no longer balances: {err}"
    );
    std::fs::write(&f, r#"{"states": ["theta.x"], "x0": [0.0]}"#).unwrap();
    let (c, _, err) = ctrlgraph(&[
        "linearize",
        "graphs/analysis/pendulum.ron",
        "--state",
        f.to_str().unwrap(),
    ]);
    assert_eq!(c, 1);
    assert!(
        err.contains("no state `theta.x` in the diagram; its states: theta.x[0], omega.x[0]"),
        "{err}"
    );
    let _ = std::fs::remove_file(&f);
    // A diagram with an `Io` block is flown to the operating point against the simulated Bebop.
    let (c, _, err) = ctrlgraph(&[
        "linearize",
        "graphs/standalone/lqr_designed.ron",
        "--at",
        "2",
        "--scenario",
        "gusts",
        "--input",
        "ctrl.x",
        "--output",
        "ctrl.u",
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("at t = 2 s"), "{err}");
}

#[test]
fn bad_requests_are_named() {
    let cases: &[(&[&str], i32, &str)] = &[
        (
            &[
                "linearize",
                "graphs/analysis/margins_loop.ron",
                "--input",
                "plant.v",
            ],
            1,
            "--input plant.v: `plant` has no port `v`; outputs: y; inputs: u",
        ),
        (
            &[
                "linearize",
                "graphs/analysis/margins_loop.ron",
                "--format",
                "mat",
            ],
            2,
            "give the file with --out model.mat",
        ),
        (
            &["linearize", "graphs/analysis/margins_loop.ron", "--at=-1"],
            1,
            "--at -1: give a time ≥ 0 in seconds",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/margins_loop.ron",
                "--scenario",
                "gusts",
            ],
            1,
            "--scenario gusts: the diagram has no `Io` block",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/lqr_loop.ron",
                "--loop",
                "plant.u",
            ],
            2,
            "select one element, e.g. --loop plant.u[0]",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/lqr_loop.ron",
                "--input",
                "plant.u[0]",
            ],
            2,
            "--input and --output go together",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/lqr_loop.ron",
                "--input",
                "plant.u[0]",
                "--output",
                "plant.y[0]",
            ],
            2,
            "add --bode DIR",
        ),
    ];
    for (args, code, msg) in cases {
        let (c, _, err) = ctrlgraph(args);
        assert_eq!(c, *code, "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: {err}");
    }
}
