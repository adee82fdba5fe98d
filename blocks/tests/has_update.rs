//! `Block::has_update`: every kind that answers false (so the executor never calls its `update`) gives the same
//! outputs, bit for bit, whether its `update` is called each tick or never, and the kinds that answer false are
//! exactly the stateless ones listed here.

mod common;
mod fmus;

use common::{every_kind, run};

/// The kinds whose `update` is the default no-op.
const WITHOUT_UPDATE: &[&str] = &[
    "AppliedInput",
    "CircleTrajectory",
    "Clock",
    "Compensator",
    "Concat",
    "Constant",
    "DeadZone",
    "Derivative",
    "Dlqr",
    "ErrorState",
    "Expr",
    "FeedbackLinearization",
    "Fmu",
    "Gain",
    "InputMap",
    "KalmanDesign",
    "Lissajous",
    "Lookup1D",
    "Lqr",
    "LqrDesign",
    "MathFunction",
    "Ode",
    "Onnx",
    "PolePlacement",
    "Probe",
    "Product",
    "Saturation",
    "Select",
    "Sine",
    "Split",
    "StateSpace",
    "Step",
    "Sum",
    "Switch",
    "TimeSeries",
    "TransferFunction",
    "WindGusts",
];

#[test]
fn kinds_without_update_do_not_change_when_updated() {
    let mut without = Vec::new();
    for mut k in every_kind() {
        if k.block.has_update() {
            continue;
        }
        without.push(k.kind.to_string());
        let mut never = k.block.clone();
        let updated = run(&mut *k.block, &k.ins, &k.outs, true);
        let skipped = run(&mut *never, &k.ins, &k.outs, false);
        assert!(
            updated == skipped,
            "{}: has_update() is false but calling update changes its outputs",
            k.kind
        );
    }
    without.sort();
    assert_eq!(without, WITHOUT_UPDATE);
}
