//! `ErrorState`: builds the error state `x = [q̇ − q̇ᵈ; q − qᵈ]` of S2 (velocity errors first, yaw error wrapped)
//! and passes the measured yaw on to the controllers (S11.0 step 2).

use crate::ports::ports;
use crate::quad::model::error_state_into;
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, PortSpec, Registry, Shape, Tick};

/// The S2 error state.
#[derive(Clone, Debug, Default)]
pub struct ErrorState;

/// Port indices (see [`crate::ports`]).
impl ErrorState {
    /// Input `q`.
    const IN_Q: usize = 0;
    /// Input `dq`.
    const IN_DQ: usize = 1;
    /// Input `qd`.
    const IN_QD: usize = 2;
    /// Input `dqd`.
    const IN_DQD: usize = 3;
    /// Output `x`.
    const OUT_X: usize = 0;
    /// Output `psi`.
    const OUT_PSI: usize = 1;
}

impl Block for ErrorState {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![
                Self::IN_Q => PortSpec::input("q", Shape::vector(4))
                    .unit("pose")
                    .doc("measured pose"),
                Self::IN_DQ => PortSpec::input("dq", Shape::vector(4))
                    .unit("twist")
                    .doc("measured velocity"),
                Self::IN_QD => PortSpec::input("qd", Shape::vector(4))
                    .unit("pose")
                    .doc("desired pose"),
                Self::IN_DQD => PortSpec::input("dqd", Shape::vector(4))
                    .unit("twist")
                    .doc("desired velocity"),
            ],
            outputs: ports![
                Self::OUT_X => PortSpec::output("x", Shape::vector(8))
                    .unit("state")
                    .doc("error state [q̇ − q̇ᵈ; q − qᵈ]"),
                Self::OUT_PSI => PortSpec::output("psi", Shape::vector(1))
                    .unit("rad")
                    .doc("measured yaw q₄"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let q = u.get(Self::IN_Q);
        error_state_into(
            q,
            u.get(Self::IN_DQ),
            u.get(Self::IN_QD),
            u.get(Self::IN_DQD),
            y.get(Self::OUT_X),
        );
        y.set_scalar(Self::OUT_PSI, q[3]);
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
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
