//! Control family: the control-law math ([`laws`]) and one block per law or mapping — error state (S2), eq 4
//! and its inverse (S2.1), feedback linearisation (S6), PID (S5), recursive LQR (S4) and the robust RLQR (S3).

pub mod applied_input;
pub mod compensator;
pub mod error_state;
pub mod feedback_linearization;
pub mod input_map;
pub mod laws;
pub mod pid;
pub mod recursive_lqr;
pub mod rlqr;

use crate::quad::model::{M4, M8, V4, V8};
use ctrlgraph_core::Registry;

/// Registers the family's kinds.
pub fn register(r: &mut Registry) {
    error_state::register(r);
    input_map::register(r);
    applied_input::register(r);
    feedback_linearization::register(r);
    pid::register(r);
    recursive_lqr::register(r);
    rlqr::register(r);
    compensator::register(r);
}

/// The state of the online gain recursions (`Rlqr`, `RecursiveLqr`): the stored P, which plays P_{i+1} for this
/// tick's step, and the P_i that `output` computed and `update` commits.
#[derive(Clone, Debug)]
struct GainState {
    p: M8,
    p_pending: M8,
}

impl GainState {
    /// Both at P₀ (S3.7).
    fn initial(p0: &M8) -> Self {
        GainState {
            p: *p0,
            p_pending: *p0,
        }
    }
}

/// Ports shared by the online gain recursions (`Rlqr`, `RecursiveLqr`): error state and yaw in, u = K_i x_i and
/// the gain out.
struct GainPorts;

impl GainPorts {
    /// Input `x`.
    const IN_X: usize = 0;
    /// Input `psi`.
    const IN_PSI: usize = 1;
    /// Output `u`.
    const OUT_U: usize = 0;
    /// Output `k`.
    const OUT_K: usize = 1;

    /// The port list, in index order.
    fn spec() -> ctrlgraph_core::BlockSpec {
        use crate::ports::ports;
        use ctrlgraph_core::{BlockSpec, PortSpec, Shape};
        BlockSpec {
            inputs: ports![
                Self::IN_X => PortSpec::input("x", Shape::vector(8))
                    .unit("state")
                    .doc("error state"),
                Self::IN_PSI => PortSpec::input("psi", Shape::vector(1))
                    .unit("rad")
                    .doc("measured yaw (F_i = F(ψ_i))"),
            ],
            outputs: ports![
                Self::OUT_U => PortSpec::output("u", Shape::vector(4))
                    .unit("accel")
                    .doc("virtual input u = K_i x_i"),
                Self::OUT_K => PortSpec::output("k", Shape::matrix(4, 8))
                    .doc("gain K_i (4×8, column-major)"),
            ],
        }
    }
}

/// The weights (Q, R) after a change of the diagonal `name` (`q` or `r`) to `value`, as the online LQRs tune them:
/// Q ⪰ 0 and R ≻ 0, or the reason it is refused.
pub(crate) fn tuned_weights(name: &str, value: &[f64], q: &M8, r: &M4) -> Result<(M8, M4), String> {
    if name == "q" {
        if value.iter().any(|v| *v < 0.0) {
            return Err("`q` entries must be zero or positive (Q ⪰ 0)".into());
        }
        Ok((M8::from_diagonal(&V8::from_column_slice(value)), *r))
    } else {
        if value.iter().any(|v| *v <= 0.0) {
            return Err("`r` entries must be positive (R ≻ 0)".into());
        }
        Ok((*q, M4::from_diagonal(&V4::from_column_slice(value))))
    }
}
