//! `InputMap`: eq 4, sign-corrected (S2.1): maps the virtual acceleration input `u` to the Bebop command
//! `ν = Γ(ψ)⁻¹(u + q̈ᵈ + D(ψ)q̇ᵈ)`, so that the error dynamics become `ẍ̃ = −D x̃̇ + u + Ξd`.

use crate::quad::model::{eq4_nu, v4};
use crate::validate::{finish, gamma_param};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of `InputMap`.
    pub struct InputMapParams {
        /// Model γ used by the controller (S1).
        gamma: Vec<f64> = vec![4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980],
    }
}

/// Eq 4 (S2.1).
#[derive(Clone, Debug)]
pub struct InputMap {
    gamma: [f64; 8],
}

impl InputMap {
    /// Builds the map.
    pub fn new(p: &InputMapParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        finish(errs, || InputMap { gamma })
    }
}

impl Block for InputMap {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![
                PortSpec::input("u", Shape::vector(4))
                    .unit("accel")
                    .doc("virtual input u"),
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
            outputs: vec![PortSpec::output("nu", Shape::vector(4))
                .unit("cmd")
                .doc("Bebop command ν")],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let nu = eq4_nu(
            &v4(u.get(0)),
            &v4(u.get(1)),
            &v4(u.get(2)),
            u.scalar(3),
            &self.gamma,
        );
        y.set(0, nu.as_slice());
    }
}

/// Registers `InputMap`.
pub fn register(r: &mut Registry) {
    r.register::<InputMapParams, InputMap, _>(
        "InputMap",
        "control",
        "Eq 4, sign-corrected (S2.1): ν = Γ(ψ)⁻¹(u + q̈ᵈ + D(ψ)q̇ᵈ), D = Λ(ψ)R(ψ)ᵀ; with it the error dynamics are \
         ẋ = A(ψ)x + Bu + B_d d.",
        "",
        |p, _| InputMap::new(&p),
    );
}
