//! The diagrams with trained networks (Architecture 1, literal and as a correction, Architecture 2 with the trained
//! DNN, Architecture 1+2) give the numbers docs/architectures.md publishes for them: `gusts_turbulence`, seeds 0–4
//! (`--runs 5`), MAE and peak in m, printed there to 4 decimals (the table "gusts_turbulence (5 runs)"; the
//! literal networks' MAE in "Architecture 1 as a learnt correction", from bench/arch1/correction.py). The shipped
//! networks are pinned by graphs/models/manifest.json (tests/tests/models_manifest.rs), so a change here is a change
//! of the runtime, the blocks or the networks, and the doc must be regenerated with it.

use ctrlgraph::run::{run, RunOptions};
use std::path::PathBuf;

/// (diagram, MAE, peak, control share in %) from docs/architectures.md (no share for Architecture 1 alone; the
/// literal Architecture 1 networks are published with their MAE only, in the tables of "Architecture 1 as a learnt
/// correction").
const PUBLISHED: &[(&str, f64, Option<f64>, Option<f64>)] = &[
    ("arch1/rlqr", 0.0571, Some(0.1129), None),
    ("arch1/lqr", 0.0542, Some(0.0946), None),
    ("arch1/pid", 0.0642, Some(0.0998), None),
    ("arch1/fl", 0.0816, Some(0.1895), None),
    ("arch1_literal/rlqr", 0.1131, None, None),
    ("arch1_literal/lqr", 0.0920, None, None),
    ("arch1_literal/pid", 0.0950, None, None),
    ("arch1_literal/fl", 0.1775, None, None),
    ("arch2/rlqr_dnn", 0.0515, Some(0.1135), Some(19.0)),
    ("arch2/lqr_dnn", 0.0463, Some(0.0682), Some(24.0)),
    ("arch2/pid_dnn", 0.0896, Some(0.1548), Some(10.0)),
    ("arch2/fl_dnn", 0.0825, Some(0.1960), Some(3.0)),
    ("arch12/rlqr", 0.0492, Some(0.1072), Some(19.0)),
    ("arch12/lqr", 0.0446, Some(0.0632), Some(24.0)),
    ("arch12/pid", 0.0562, Some(0.0936), Some(10.0)),
    ("arch12/fl", 0.0796, Some(0.1852), Some(3.0)),
];

#[test]
fn trained_network_diagrams_give_the_published_numbers() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut wrong = vec![];
    for (name, mae, peak, share) in PUBLISHED {
        let out = std::env::temp_dir().join(format!(
            "ctrlgraph-trained-{}-{}",
            name.replace('/', "-"),
            std::process::id()
        ));
        let r = run(&RunOptions {
            file: root.join(format!("graphs/{name}.ron")),
            scenario: Some("gusts_turbulence".into()),
            seed: 0,
            runs: 5,
            out: Some(out.clone()),
            record: false,
            ..Default::default()
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        std::fs::remove_dir_all(&out).ok();
        let (m, p) = (
            r.summary.metric("mae_m").unwrap(),
            r.summary.metric("peak_m").unwrap(),
        );
        // Printed to 4 decimals: the value must round to the published digits.
        let off = |got: f64, want: f64| (got - want).abs() > 0.5e-4 + 1e-12;
        if off(m, *mae) || peak.is_some_and(|peak| off(p, peak)) {
            wrong.push(format!(
                "{name}: MAE {m:.6} / peak {p:.6}, published {mae} / {peak:?}"
            ));
        }
        // The share is printed as a whole percentage.
        if let Some(share) = share {
            let got = r.summary.metric("u_dist_share").map(|v| v * 100.0);
            if got.is_none_or(|g| (g - share).abs() > 0.5 + 1e-9) {
                wrong.push(format!(
                    "{name}: control share {got:?} %, published {share} %"
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "differ from docs/architectures.md:\n{}",
        wrong.join("\n")
    );
}
