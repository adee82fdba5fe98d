//! `AppliedInput`: the inverse of eq 4 (S2.1), `u_eq = Γ(ψ)ν − q̈ᵈ − D(ψ)q̇ᵈ`: the virtual input that a command ν
//! actually applies, whatever controller produced it (used by the Kalman filter of S7.1). The block is the
//! [`Eq4Map`] of `InputMap`, run in the other direction.

use super::input_map::{Direction, Eq4Map};
use ctrlgraph_core::Registry;

ctrlgraph_core::params! {
    /// Parameters of `AppliedInput`.
    pub struct AppliedInputParams {
        /// Model γ (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
    }
}

/// Registers `AppliedInput`.
pub fn register(r: &mut Registry) {
    r.register::<AppliedInputParams, Eq4Map, _>(
        "AppliedInput",
        "control",
        "Inverse of eq 4 (S2.1): u_eq = Γ(ψ)ν − q̈ᵈ − D(ψ)q̇ᵈ, the virtual input actually applied by a command ν \
         (gives the same error dynamics for any controller; input of the S7.1 Kalman filter).",
        "",
        |p, _| Eq4Map::new(Direction::Applied, &p.gamma),
    );
}
