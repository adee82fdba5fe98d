//! Architecture 2 through the full stack (diagram → DOBC part → simulated Bebop): with the `oracle` DNN stand-in
//! (true force + N(0, 0.05²), S7.5) on the deterministic `gusts` scenario, the compensation improves every
//! controller (issue 5 acceptance: I% > 0), and the control share is a fraction in (0, 1).

use ctrlgraph::run::{run, RunOptions};
use std::path::PathBuf;

fn metrics(file: &str, scenario: &str) -> serde_json::Value {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = std::env::temp_dir().join(format!(
        "ctrlgraph-a2-{}-{scenario}-{}-{n}",
        file.replace('/', "_"),
        std::process::id()
    ));
    let r = run(&RunOptions {
        file: root.join(file),
        scenario: Some(scenario.into()),
        seed: 0,
        runs: 1,
        out: Some(out.clone()),
        record: false,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{file}: {e}"));
    std::fs::remove_dir_all(out).ok();
    serde_json::Value::Object(r.summary.metrics.clone())
}

#[test]
fn oracle_compensation_improves_every_controller_in_gusts() {
    for c in ["rlqr", "lqr", "pid", "fl"] {
        let base = metrics(&format!("graphs/standalone/{c}.ron"), "gusts");
        let a2 = metrics(&format!("graphs/arch2/{c}.ron"), "gusts");
        let (m0, m2) = (
            base["mae_m"].as_f64().unwrap(),
            a2["mae_m"].as_f64().unwrap(),
        );
        let improvement = (1.0 - m2 / m0) * 100.0;
        assert!(
            improvement > 2.0,
            "{c}: I% = {improvement:.2} (MAE {m0:.5} → {m2:.5})"
        );
        let share = a2["u_dist_share"].as_f64().unwrap();
        assert!(share > 0.01 && share < 0.6, "{c}: share {share}");
        assert!(
            a2["max_abs_cmd"].as_f64().unwrap() < 1.0,
            "{c}: no saturation"
        );
    }
}

#[test]
fn static_stand_in_runs_and_helps_the_robust_lqr() {
    let base = metrics("graphs/standalone/rlqr.ron", "gusts")["mae_m"]
        .as_f64()
        .unwrap();
    let stat = metrics("graphs/arch2/rlqr_static.ron", "gusts")["mae_m"]
        .as_f64()
        .unwrap();
    assert!(stat < base, "static map: {stat} vs standalone {base}");
}
