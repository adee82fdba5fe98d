//! Determinism: the same diagram, scenario and seed give byte-identical logs; another seed gives another log.

use ctrlgraph::run::{run, RunOptions};
use std::path::PathBuf;

fn log(seed: u64, tag: &str) -> Vec<u8> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = std::env::temp_dir().join(format!("ctrlgraph-det-{tag}-{}", std::process::id()));
    run(&RunOptions {
        file: root.join("graphs/standalone/rlqr.ron"),
        scenario: Some("gusts_turbulence".into()),
        seed,
        runs: 1,
        duration: Some(8.0),
        out: Some(out.clone()),
        record: true,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let bytes = std::fs::read(out.join("log.csv")).unwrap();
    std::fs::remove_dir_all(&out).ok();
    bytes
}

#[test]
fn same_seed_same_bytes() {
    let a = log(4, "a");
    let b = log(4, "b");
    assert!(a.len() > 10_000);
    assert!(a == b, "two runs with seed 4 differ");
    let c = log(5, "c");
    assert!(a != c, "seed 5 must change the turbulence");
}
