//! Architecture 2 through the full stack (diagram → DOBC part → simulated Bebop) with the DNN stand-ins of S7.5:
//! `oracle` (true force + N(0, 0.05²)) and `static` (F̂ = m k_p,eff q̃).
//!
//! 1. On `gusts_turbulence`, seeds 0–4 (`--runs 5`), the standalone, oracle and static diagrams give the MAE, peak,
//!    I% and control share that docs/architectures.md publishes (table "`gusts_turbulence` (5 runs)", columns
//!    "standalone", "Arch 2, oracle" and "Arch 2, static"), to the printed digits.
//! 2. On the deterministic `gusts` scenario the oracle compensation improves every controller (issue 5
//!    acceptance: I% > 0) without saturating the command.

use ctrlgraph::run::{run, RunOptions};
use std::path::PathBuf;

fn metrics(file: &str, scenario: &str) -> serde_json::Value {
    metrics_runs(file, scenario, 1)
}

fn metrics_runs(file: &str, scenario: &str, runs: u32) -> serde_json::Value {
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
        runs,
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

/// (controller, standalone [MAE, peak], oracle [MAE, peak, I%, share], static [MAE, peak, I%, share]).
type Published = (&'static str, [f64; 2], [f64; 4], [f64; 4]);

/// docs/architectures.md, "`gusts_turbulence` (5 runs)": per controller, the standalone MAE / peak (m), then for the
/// oracle and the static stand-in MAE / peak (m), I% and the control share (%), as printed there.
const PUBLISHED: &[Published] = &[
    (
        "rlqr",
        [0.0613, 0.1223],
        [0.0513, 0.0920, 16.3, 31.0],
        [0.0516, 0.1142, 15.8, 18.0],
    ),
    (
        "lqr",
        [0.0570, 0.0904],
        [0.0476, 0.0895, 16.5, 42.0],
        [0.0408, 0.0650, 28.5, 31.0],
    ),
    (
        "pid",
        [0.1015, 0.1710],
        [0.0957, 0.1382, 5.7, 10.0],
        [0.0888, 0.1536, 12.5, 10.0],
    ),
    (
        "fl",
        [0.0851, 0.2010],
        [0.0820, 0.1910, 3.6, 3.0],
        [0.0829, 0.1971, 2.6, 3.0],
    ),
];

#[test]
fn stand_ins_give_the_published_numbers_in_gusts_turbulence() {
    let num =
        |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
    // A value printed with `d` decimals must round to the printed digits.
    let near =
        |got: f64, printed: f64, d: i32| (got - printed).abs() <= 0.5 * 10f64.powi(-d) + 1e-12;
    let mut wrong = vec![];
    for (c, base, oracle, stat) in PUBLISHED {
        let m0 = metrics_runs(&format!("graphs/standalone/{c}.ron"), "gusts_turbulence", 5);
        let (mae0, peak0) = (num(&m0, "mae_m"), num(&m0, "peak_m"));
        if !near(mae0, base[0], 4) || !near(peak0, base[1], 4) {
            wrong.push(format!(
                "{c} standalone: {mae0:.6} / {peak0:.6}, published {base:?}"
            ));
        }
        for (variant, want) in [("", oracle), ("_static", stat)] {
            let m = metrics_runs(
                &format!("graphs/arch2/{c}{variant}.ron"),
                "gusts_turbulence",
                5,
            );
            let (mae, peak) = (num(&m, "mae_m"), num(&m, "peak_m"));
            let imp = (1.0 - mae / mae0) * 100.0;
            let share = num(&m, "u_dist_share") * 100.0;
            if !near(mae, want[0], 4)
                || !near(peak, want[1], 4)
                || !near(imp, want[2], 1)
                || !near(share, want[3], 0)
            {
                wrong.push(format!(
                    "arch2/{c}{variant}: {mae:.6} / {peak:.6}, I% {imp:.3}, share {share:.2} %; published {want:?}"
                ));
            }
            assert!(num(&m, "max_abs_cmd") < 1.0, "{c}{variant}: saturated");
        }
    }
    assert!(
        wrong.is_empty(),
        "differ from docs/architectures.md:\n{}",
        wrong.join("\n")
    );
}
