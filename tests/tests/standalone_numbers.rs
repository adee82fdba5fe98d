//! Issue 3 acceptance through the full stack (diagram file → plan → simulated Bebop → metrics): the standalone
//! controllers reproduce the spec's closed-loop numbers (S11) to the digits printed there.

use ctrlgraph::run::{run, RunOptions};
use std::path::PathBuf;

fn metrics(diagram: &str, scenario: &str, sets: &[&str]) -> (f64, f64, f64) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = std::env::temp_dir().join(format!(
        "ctrlgraph-s11-{diagram}-{scenario}-{}",
        sets.join("_").replace(['=', '.'], "-")
    ));
    let r = run(&RunOptions {
        file: root.join(format!("graphs/standalone/{diagram}.ron")),
        scenario: Some(scenario.into()),
        seed: 0,
        runs: 1,
        sets: sets.iter().map(|s| s.to_string()).collect(),
        out: Some(out),
        record: false,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let m = &r.summary.metrics;
    (
        m["mae_m"].as_f64().unwrap(),
        m["peak_m"].as_f64().unwrap(),
        m["max_abs_cmd"].as_f64().unwrap(),
    )
}

/// `got` rounds to `printed` at the number of decimals printed in the spec.
fn same_digits(got: f64, printed: &str) {
    let decimals = printed.split('.').nth(1).map_or(0, str::len) as i32;
    let want: f64 = printed.parse().unwrap();
    let scale = 10f64.powi(decimals);
    assert!(
        ((got * scale).round() - want * scale).abs() < 0.5,
        "got {got:.8}, spec prints {printed}"
    );
}

#[test]
fn gusts_only_matches_s11_cross_check_values() {
    // S11 "Deterministic cross-check values … gusts only".
    for (c, mae, peak) in [
        ("rlqr", "0.050735", "0.114103"),
        ("lqr", "0.050901", "0.087508"),
        ("pid", "0.100421", "0.164786"),
        ("fl", "0.071065", "0.184913"),
    ] {
        let (m, p, nu) = metrics(c, "gusts", &[]);
        same_digits(m, mae);
        same_digits(p, peak);
        assert!(nu < 1.0, "{c}: no saturation");
    }
}

#[test]
fn no_wind_matches_s11_table() {
    for (c, mae, sets) in [
        ("rlqr", "0.0227", vec![]),
        ("lqr", "0.0345", vec![]),
        ("pid", "0.0871", vec![]),
        ("fl", "0.0266", vec![]),
        ("pid", "0.0533", vec!["ctrl.mode=eq4"]),
        ("lqr", "0.0576", vec!["ctrl.q_scale=0.1"]),
    ] {
        let (m, _, _) = metrics(c, "nominal", &sets);
        same_digits(m, mae);
    }
}
