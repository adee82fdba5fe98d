//! `--set 'id=Kind(…)'` replaces a block of a diagram by another declaration, keeping its wires: the S8 circle
//! written as a `Lissajous` flies the same flight as `CircleTrajectory` (to rounding), a figure-eight reaches the
//! controller, and every way of getting it wrong is a `bad-set` error that names the block and what to write.

use ctrlgraph::testing::{load_with, Sim};
use std::path::PathBuf;

fn rlqr() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../graphs/standalone/rlqr.ron")
}

fn poses(sets: &[&str]) -> Vec<Vec<f64>> {
    Sim::with_sets(rlqr(), Some("gusts_turbulence"), 2, sets)
        .unwrap_or_else(|d| panic!("{}", d.render(false)))
        .trace("drone.pose", 800)
        .unwrap()
}

fn error(set: &str) -> String {
    load_with(rlqr(), &[set], 0)
        .err()
        .unwrap_or_else(|| panic!("`--set {set}` was accepted"))
        .render(false)
}

#[test]
fn the_circle_as_a_lissajous_flies_the_same_flight() {
    // x = 0.3 sin(0.5t + π/2) = 0.3 cos 0.5t, y = 0.3 sin 0.5t, z = 0.15 sin 0.5t: the S8 circle.
    let lissajous = format!(
        "traj=Lissajous(amplitude: [0.3, 0.3, 0.15], omega: [0.5, 0.5, 0.5], phase: [{:?}, 0.0, 0.0])",
        std::f64::consts::FRAC_PI_2
    );
    let a = poses(&[&lissajous]);
    let b = poses(&[]);
    let worst = a
        .iter()
        .zip(&b)
        .flat_map(|(p, q)| p.iter().zip(q).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    // sin(θ + π/2) and cos θ differ in the last bits only; over 8 s of closed loop that stays far below a µm.
    assert!(worst < 1e-9, "poses differ by {worst:e} m");
    // A figure-eight is another flight, and `--set traj.PARAM` after the replacement refines the new block.
    let eight = poses(&["traj=Lissajous()"]);
    let wider = poses(&["traj=Lissajous()", "traj.amplitude=[0.6, 0.2, 0.0]"]);
    assert!(eight != b && wider != eight);
}

#[test]
fn bad_replacements_are_named() {
    let cases = [
        (
            "nope=Gain(k: 1.0)",
            "`--set nope=Gain(…)`: the diagram has no block `nope`",
        ),
        (
            "drone=Gain(k: 1.0)",
            "`drone` is an `Io` block, the diagram's boundary",
        ),
        (
            "traj=Subsystem(file: \"x.ron\")",
            "a `Subsystem` cannot be put in from the command line",
        ),
        (
            "traj=Lissajous(omega: [1.0, 2.0]",
            "the block declaration is not valid RON",
        ),
        (
            "traj=Lissajous(every: 0)",
            "`every` must be a positive integer",
        ),
        // A bare word is a string for a constant; the hint says how to replace the block instead.
        ("traj=Lissajous", "replace it (`--set 'traj=Kind(…)'`)"),
        // The new block is checked against the wires like any other, naming its kind.
        ("ctrl=Lissajous()", "`Lissajous` has inputs: none"),
        (
            "traj=Lissajous(omegaa: [1.0, 2.0, 3.0])",
            "did you mean `omega`?",
        ),
    ];
    for (set, want) in cases {
        let e = error(set);
        assert!(e.contains(want), "`--set {set}`: {e}");
    }
}
