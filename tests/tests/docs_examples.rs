//! The examples of docs/testing-your-diagrams.md, verbatim (paths made absolute), so the page cannot drift.

use ctrlgraph::testing::{load, Sim};

fn p(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
}

#[test]
fn my_diagram_is_valid() {
    if let Err(d) = load(p("graphs/standalone/rlqr.ron")) {
        panic!("{}", d.render(false));
    }
}

#[test]
fn rlqr_holds_altitude_error_small_in_gusts() {
    let mut sim = Sim::new(p("graphs/standalone/rlqr.ron"), Some("gusts"), 0).unwrap();
    let x = sim.trace("err.x", 1000).unwrap();
    let worst_z = x[300..].iter().map(|x| x[6].abs()).fold(0.0, f64::max);
    assert!(worst_z < 0.02, "z error {worst_z} m");
    sim.step().unwrap();
    assert_eq!(sim.signal("drone.pose").unwrap().len(), 4);
}

#[test]
fn a_softer_position_gain_tracks_worse() {
    // Mean |x − xᵈ| over 20 s, with and without a parameter override.
    let mean_x_error = |sets: &[&str]| {
        let mut sim =
            Sim::with_sets(p("graphs/standalone/fl.ron"), Some("gusts"), 0, sets).unwrap();
        let mut sum = 0.0;
        for _ in 0..2000 {
            sim.step().unwrap();
            sum += (sim.signal("drone.pose").unwrap()[0] - sim.signal("traj.qd").unwrap()[0]).abs();
        }
        sum / 2000.0
    };
    assert!(mean_x_error(&["ctrl.kp=[0.5, 0.5, 3.5, 1.0]"]) > mean_x_error(&[]));
}
