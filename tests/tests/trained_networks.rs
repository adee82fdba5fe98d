//! The diagrams with trained networks (Architecture 1, Architecture 2 with the trained DNN, Architecture 1+2) give
//! the numbers docs/architectures.md publishes for them: `gusts_turbulence`, seeds 0–4 (`--runs 5`), MAE and peak in
//! m, printed there to 4 decimals (the table "gusts_turbulence (5 runs)", made by `ctrlgraph reproduce`). The
//! shipped networks are pinned by graphs/models/manifest.json (tests/tests/models_manifest.rs), so a change here is
//! a change of the runtime, the blocks or the networks, and the doc must be regenerated with it.

use ctrlgraph::run::{run, RunOptions};
use std::path::PathBuf;

/// (diagram, MAE, peak, control share in %) from docs/architectures.md (no share for Architecture 1 alone).
const PUBLISHED: &[(&str, f64, f64, Option<f64>)] = &[
    ("arch1/rlqr", 0.1131, 0.2015, None),
    ("arch1/lqr", 0.0920, 0.1985, None),
    ("arch1/pid", 0.0950, 0.1360, None),
    ("arch1/fl", 0.1775, 0.3823, None),
    ("arch2/rlqr_dnn", 0.0515, 0.1135, Some(19.0)),
    ("arch2/lqr_dnn", 0.0463, 0.0682, Some(24.0)),
    ("arch2/pid_dnn", 0.0896, 0.1548, Some(10.0)),
    ("arch2/fl_dnn", 0.0825, 0.1960, Some(3.0)),
    ("arch12/rlqr", 0.1103, 0.1920, Some(26.0)),
    ("arch12/lqr", 0.0884, 0.1597, Some(27.0)),
    ("arch12/pid", 0.0960, 0.1385, Some(11.0)),
    ("arch12/fl", 0.1805, 0.3723, Some(4.0)),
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
        if (m - mae).abs() > 0.5e-4 + 1e-12 || (p - peak).abs() > 0.5e-4 + 1e-12 {
            wrong.push(format!(
                "{name}: MAE {m:.6} / peak {p:.6}, published {mae} / {peak}"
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
