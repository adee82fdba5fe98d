//! Gain and phase margins of `ctrlgraph analyze --loop` (`ctrlgraph::tools::analysis::margins`) against
//! python-control's `stability_margins` on five discrete loops (tests/fixtures/margins.json, made by
//! tests/analysis/make_margins_fixtures.py; docs/analysis.md, "How it is checked"): a crossover inside
//! (0, π/T), two phase and two gain crossovers, a phase crossover exactly at Nyquist, one at ω = 0, and an
//! integrator (a pole on the unit circle). Each loop is built as a diagram (plant, `Sum`, `Gain`) and broken at
//! each of its three input ports: a SISO loop has one return ratio, whichever port cuts it.

use ctrlgraph_core::linearize::{linearize, Request};
use ctrlgraph_core::{load_plan_str, Overrides};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn fixture() -> Value {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("tests/fixtures/margins.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Every port that cuts the loop ref → error → kp → plant → error.
const CUTS: [&str; 3] = ["plant.u[0]", "kp.u[0]", "error.in1[0]"];

/// Margins against the Brent-refined crossings of the exact response: 1e-9 relative (absolute below 1).
const EXACT: f64 = 1e-9;
/// Against python-control's `method="poly"` (polynomial roots).
const POLY: f64 = 1e-8;
/// Against python-control's `method="frd"` (a frequency grid; ~1e-6 relative on the resonance).
const FRD: f64 = 1e-5;

/// Where python-control 0.10.2 reports no crossing but one exists (L real and negative at z = −1 or z = 1):
/// `(loop, method, field)`. ctrlgraph is checked against the exact crossing there (issue 32.1).
const CONTROL_MISSES: &[(&str, &str, &str)] = &[
    ("delay", "control_poly", "gm"),
    ("delay", "control_poly", "wpc"),
    ("delay", "control_frd", "gm"),
    ("delay", "control_frd", "wpc"),
    ("dc", "control_frd", "gm"),
    ("dc", "control_frd", "wpc"),
];

/// The loop of fixture entry `f` as a diagram's RON.
fn diagram(f: &Value) -> String {
    let m = |k: &str| serde_json::to_string(&f[k]).unwrap();
    format!(
        "Diagram(name: \"loop\", period: {dt:?}, blocks: {{ \"ref\": Constant(value: [0.0]), \
         \"plant\": DiscreteStateSpace(a: {a}, b: {b}, c: {c}), \"error\": Sum(signs: \"+-\"), \
         \"kp\": Gain(k: {kp:?}) }}, wires: [(\"ref.y\", \"error.in0\"), (\"plant.y\", \"error.in1\"), \
         (\"error.y\", \"kp.u\"), (\"kp.y\", \"plant.u\")])",
        dt = f["dt"].as_f64().unwrap(),
        a = m("a"),
        b = m("b"),
        c = m("c"),
        kp = f["kp"].as_f64().unwrap(),
    )
}

/// ctrlgraph's margins of loop `f` broken at `cut`, as the fixture's fields.
fn margins_at(f: &Value, cut: &str) -> [(&'static str, Option<f64>); 4] {
    let plan = load_plan_str(
        Path::new("margins.ron"),
        &diagram(f),
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .unwrap_or_else(|d| panic!("{}", d.render(false)));
    let l = linearize(
        &plan,
        &Request {
            inputs: vec![cut.into()],
            outputs: vec![cut.into()],
            open: true,
            label: "--loop",
        },
    )
    .unwrap();
    let m = ctrlgraph::tools::analysis::margins(&l, 0, 0);
    [
        ("gm", m.gain_margin),
        ("wpc", m.phase_crossover),
        ("pm", m.phase_margin_deg),
        ("wgc", m.gain_crossover),
    ]
}

/// |got − want| ≤ tol·max(1, |want|), both absent, or (for a known miss) want absent.
fn agrees(name: &str, source: &str, key: &str, got: Option<f64>, want: &Value, tol: f64) {
    match (got, want.as_f64()) {
        (Some(g), Some(w)) => assert!(
            (g - w).abs() <= tol * w.abs().max(1.0),
            "{name} {key}: ctrlgraph {g}, {source} {w} (|Δ| = {:e})",
            (g - w).abs()
        ),
        (None, None) => {}
        (Some(_), None) if CONTROL_MISSES.contains(&(name, source, key)) => {}
        (g, _) => panic!("{name} {key}: ctrlgraph {g:?}, {source} {want}"),
    }
}

#[test]
fn margins_agree_with_python_control_at_every_cut() {
    let fx = fixture();
    let loops = fx["loops"].as_array().unwrap();
    assert_eq!(loops.len(), 5);
    for f in loops {
        let name = f["name"].as_str().unwrap();
        for cut in CUTS {
            for (key, got) in margins_at(f, cut) {
                let tag = format!("{name} at {cut}");
                agrees(&tag, "exact", key, got, &f["exact"][key], EXACT);
                for (source, tol) in [("control_poly", POLY), ("control_frd", FRD)] {
                    agrees(name, source, key, got, &f[source][key], tol);
                }
            }
        }
    }
}

#[test]
fn the_fixture_covers_the_hard_cases() {
    // The cases the margins were wrong on or could be: guard against the fixture being regenerated without them.
    let fx = fixture();
    let by = |n: &str| {
        fx["loops"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["name"] == n)
            .unwrap()
            .clone()
    };
    let count = |n: &str, k: &str| by(n)[k].as_array().unwrap().len();
    assert!(count("resonance", "phase_crossovers") >= 2);
    assert!(count("resonance", "gain_crossovers") >= 2);
    let nyquist = std::f64::consts::PI / by("delay")["dt"].as_f64().unwrap();
    assert_eq!(by("delay")["exact"]["wpc"].as_f64(), Some(nyquist));
    assert_eq!(by("dc")["exact"]["wpc"].as_f64(), Some(0.0));
    // The third-order loop's second phase crossover is at Nyquist too, but the smaller margin is inside.
    let third = by("third_order");
    assert!(third["exact"]["wpc"].as_f64().unwrap() < 0.5 * std::f64::consts::PI / 0.1);
}
