//! Bit identity, pinned: the SHA-256 of `log.csv` and the metrics of `summary.json` for every shipped diagram
//! (its default scenario, seed 0) and for the robust LQR in every world scenario, against the committed
//! `tests/fixtures/log_hashes.txt`. A change that alters any log fails here, naming the runs it changed; if the
//! change is meant, rerun with `CTRLGRAPH_BLESS=1` to rewrite the file and say why in the commit message
//! (docs/testing.md).

use ctrlgraph::run::{run, RunError, RunOptions};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `(case name, diagram, scenario)`: every diagram of the shipped folders, then the world scenarios.
fn cases() -> Vec<(String, PathBuf, Option<String>)> {
    let mut out = vec![];
    for dir in [
        "standalone",
        "arch1",
        "arch1_literal",
        "arch2",
        "arch12",
        "examples",
        "bench",
    ] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("graphs").join(dir))
            .unwrap_or_else(|e| panic!("graphs/{dir}: {e}"))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "ron"))
            .collect();
        files.sort();
        for f in files {
            let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
            out.push((format!("{dir}/{stem}"), f, None));
        }
    }
    for s in [
        "nominal",
        "gusts",
        "gusts_turbulence",
        "latency",
        "mismatch",
        "stress",
    ] {
        out.push((
            format!("standalone/rlqr@{s}"),
            root().join("graphs/standalone/rlqr.ron"),
            Some(s.to_string()),
        ));
    }
    out
}

/// One line: `case sha256(log.csv) metrics-as-json` (a run that stops on a non-finite signal keeps its log).
fn fingerprint(name: &str, file: &Path, scenario: &Option<String>) -> String {
    let out = std::env::temp_dir().join(format!(
        "ctrlgraph-hash-{}-{}",
        name.replace(['/', '@'], "-"),
        std::process::id()
    ));
    let r = run(&RunOptions {
        file: file.to_path_buf(),
        scenario: scenario.clone(),
        seed: 0,
        runs: 1,
        out: Some(out.clone()),
        record: true,
        ..Default::default()
    });
    match r {
        Ok(_) | Err(RunError::NonFinite { .. }) => {}
        Err(e) => panic!("{name}: {e}"),
    }
    let log = std::fs::read(out.join("log.csv")).unwrap_or_else(|e| panic!("{name}: log.csv: {e}"));
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("summary.json")).unwrap_or_else(|e| panic!("{name}: {e}")),
    )
    .unwrap();
    std::fs::remove_dir_all(&out).ok();
    let hash: String = Sha256::digest(&log)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    format!("{name} {hash} {}", summary["metrics"])
}

#[test]
fn every_shipped_log_is_bit_identical_to_the_pinned_one() {
    let cases = cases();
    assert!(cases.len() > 30, "only {} cases", cases.len());
    // Two threads: the runs are independent and the machine has two cores.
    let (a, b) = cases.split_at(cases.len() / 2);
    let (fa, fb) = std::thread::scope(|s| {
        let ha = s.spawn(|| {
            a.iter()
                .map(|(n, f, sc)| fingerprint(n, f, sc))
                .collect::<Vec<_>>()
        });
        let hb = s.spawn(|| {
            b.iter()
                .map(|(n, f, sc)| fingerprint(n, f, sc))
                .collect::<Vec<_>>()
        });
        (ha.join().unwrap(), hb.join().unwrap())
    });
    let now: Vec<String> = fa.into_iter().chain(fb).collect();
    let file = root().join("tests/fixtures/log_hashes.txt");
    if std::env::var_os("CTRLGRAPH_BLESS").is_some() {
        std::fs::write(&file, now.join("\n") + "\n").unwrap();
        return;
    }
    let pinned = std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{}: {e}; write it with CTRLGRAPH_BLESS=1", file.display()));
    let by_name = |lines: &[&str]| -> BTreeMap<String, String> {
        lines
            .iter()
            .filter_map(|l| {
                l.split_once(' ')
                    .map(|(n, r)| (n.to_string(), r.to_string()))
            })
            .collect()
    };
    let want = by_name(&pinned.lines().collect::<Vec<_>>());
    let got = by_name(&now.iter().map(String::as_str).collect::<Vec<_>>());
    let mut diffs = vec![];
    for (name, g) in &got {
        match want.get(name) {
            Some(w) if w == g => {}
            Some(w) => diffs.push(format!("{name}: changed\n  pinned {w}\n  now    {g}")),
            None => diffs.push(format!("{name}: new, not pinned")),
        }
    }
    for name in want.keys().filter(|n| !got.contains_key(*n)) {
        diffs.push(format!("{name}: pinned, no longer run"));
    }
    assert!(
        diffs.is_empty(),
        "{} of {} logs differ from tests/fixtures/log_hashes.txt (rerun with CTRLGRAPH_BLESS=1 if meant, and \
         say why in the commit):\n{}",
        diffs.len(),
        got.len(),
        diffs.join("\n")
    );
}
