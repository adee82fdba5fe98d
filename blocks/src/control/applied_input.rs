//! `AppliedInput`: the inverse of eq 4 (S2.1), `u_eq = Γ(ψ)ν − q̈ᵈ − D(ψ)q̇ᵈ`: the virtual input that a command ν
//! actually applies, whatever controller produced it (used by the Kalman filter of S7.1).

use crate::quad::model::{applied_u, v4};
use crate::validate::{finish, gamma_param};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of `AppliedInput`.
    pub struct AppliedInputParams {
        /// Model γ (S1).
        gamma: Vec<f64> = vec![4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980],
    }
}

/// Inverse of eq 4 (S2.1).
#[derive(Clone, Debug)]
pub struct AppliedInput {
    gamma: [f64; 8],
}

impl AppliedInput {
    /// Builds the map.
    pub fn new(p: &AppliedInputParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        finish(errs, || AppliedInput { gamma })
    }
}

impl Block for AppliedInput {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![
                PortSpec::input("nu", Shape::vector(4))
                    .unit("cmd")
                    .doc("Bebop command ν"),
                PortSpec::input("ddqd", Shape::vector(4))
                    .unit("accel")
                    .doc("desired acceleration"),
                PortSpec::input("dqd", Shape::vector(4))
                    .unit("twist")
                    .doc("desired velocity"),
                PortSpec::input("psi", Shape::vector(1))
                    .unit("rad")
                    .doc("measured yaw"),
            ],
            outputs: vec![PortSpec::output("u_eq", Shape::vector(4))
                .unit("accel")
                .doc("applied virtual input Γν − q̈ᵈ − Dq̇ᵈ")],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let ueq = applied_u(
            &v4(u.get(0)),
            &v4(u.get(1)),
            &v4(u.get(2)),
            u.scalar(3),
            &self.gamma,
        );
        y.set(0, ueq.as_slice());
    }
}

/// Registers `AppliedInput`.
pub fn register(r: &mut Registry) {
    r.register::<AppliedInputParams, AppliedInput, _>(
        "AppliedInput",
        "control",
        "Inverse of eq 4 (S2.1): u_eq = Γ(ψ)ν − q̈ᵈ − D(ψ)q̇ᵈ, the virtual input actually applied by a command ν \
         (gives the same error dynamics for any controller; input of the S7.1 Kalman filter).",
        "",
        |p, _| AppliedInput::new(&p),
    );
}
