//! `ErrorState`: builds the error state `x = [q̇ − q̇ᵈ; q − qᵈ]` of S2 (velocity errors first, yaw error wrapped)
//! and passes the measured yaw on to the controllers (S11.0 step 2).

use crate::quad::model::{error_state, v4};
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, PortSpec, Registry, Shape, Tick};

/// The S2 error state.
#[derive(Clone, Debug, Default)]
pub struct ErrorState;

impl Block for ErrorState {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![
                PortSpec::input("q", Shape::vector(4))
                    .unit("pose")
                    .doc("measured pose"),
                PortSpec::input("dq", Shape::vector(4))
                    .unit("twist")
                    .doc("measured velocity"),
                PortSpec::input("qd", Shape::vector(4))
                    .unit("pose")
                    .doc("desired pose"),
                PortSpec::input("dqd", Shape::vector(4))
                    .unit("twist")
                    .doc("desired velocity"),
            ],
            outputs: vec![
                PortSpec::output("x", Shape::vector(8))
                    .unit("state")
                    .doc("error state [q̇ − q̇ᵈ; q − qᵈ]"),
                PortSpec::output("psi", Shape::vector(1))
                    .unit("rad")
                    .doc("measured yaw q₄"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let q = v4(u.get(0));
        let x = error_state(&q, &v4(u.get(1)), &v4(u.get(2)), &v4(u.get(3)));
        y.set(0, x.as_slice());
        y.set_scalar(1, q[3]);
    }
}

/// Registers `ErrorState`.
pub fn register(r: &mut Registry) {
    r.register::<(), ErrorState, _>(
        "ErrorState",
        "control",
        "Error state of S2: x = [q̇ − q̇ᵈ; q − qᵈ] (velocity errors first, yaw error wrapped to (−π, π]), and the \
         measured yaw ψ = q₄ for the ψ-dependent controllers (S11.0 step 2).",
        "",
        |(), _| Ok(ErrorState),
    );
}
