//! Eq 4, sign-corrected (S2.1), as one block in both directions: `InputMap` maps the virtual acceleration input
//! `u` to the Bebop command `ν = Γ(ψ)⁻¹(u + q̈ᵈ + D(ψ)q̇ᵈ)`, so that the error dynamics become
//! `ẍ̃ = −D x̃̇ + u + Ξd`; `AppliedInput` ([`super::applied_input`]) is its inverse. Both kinds share [`Eq4Map`]:
//! the same γ check, the same q̈ᵈ, q̇ᵈ, ψ inputs, and only the direction of the map differs.

use crate::ports::ports;
use crate::quad::model::{applied_u, eq4_nu, v4};
use crate::validate::{finish, gamma_param};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of `InputMap`.
    pub struct InputMapParams {
        /// Model γ used by the controller (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
    }
}

/// Which way an [`Eq4Map`] applies eq 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// `InputMap`: ν = Γ(ψ)⁻¹(u + q̈ᵈ + D(ψ)q̇ᵈ).
    Command,
    /// `AppliedInput`: u_eq = Γ(ψ)ν − q̈ᵈ − D(ψ)q̇ᵈ.
    Applied,
}

/// Eq 4 (S2.1) or its inverse, with model γ.
#[derive(Clone, Debug)]
pub struct Eq4Map {
    direction: Direction,
    gamma: [f64; 8],
}

impl Eq4Map {
    /// Builds the map; `gamma` is checked as the `gamma` parameter.
    pub fn new(direction: Direction, gamma: &[f64]) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let gamma = gamma_param("gamma", gamma, &mut errs);
        finish(errs, || Eq4Map { direction, gamma })
    }
}

/// Port indices (see [`crate::ports`]).
impl Eq4Map {
    /// Input mapped: `u` (InputMap) or `nu` (AppliedInput).
    const IN_FROM: usize = 0;
    /// Input `ddqd`.
    const IN_DDQD: usize = 1;
    /// Input `dqd`.
    const IN_DQD: usize = 2;
    /// Input `psi`.
    const IN_PSI: usize = 3;
    /// Output: `nu` (InputMap) or `u_eq` (AppliedInput).
    const OUT_TO: usize = 0;
}

impl Block for Eq4Map {
    fn spec(&self) -> BlockSpec {
        let (from, to) = match self.direction {
            Direction::Command => (
                PortSpec::input("u", Shape::vector(4))
                    .unit("accel")
                    .doc("virtual input u"),
                PortSpec::output("nu", Shape::vector(4))
                    .unit("cmd")
                    .doc("Bebop command ν"),
            ),
            Direction::Applied => (
                PortSpec::input("nu", Shape::vector(4))
                    .unit("cmd")
                    .doc("Bebop command ν"),
                PortSpec::output("u_eq", Shape::vector(4))
                    .unit("accel")
                    .doc("applied virtual input Γν − q̈ᵈ − Dq̇ᵈ"),
            ),
        };
        BlockSpec {
            inputs: ports![
                Self::IN_FROM => from,
                Self::IN_DDQD => PortSpec::input("ddqd", Shape::vector(4))
                    .unit("accel")
                    .doc("desired acceleration"),
                Self::IN_DQD => PortSpec::input("dqd", Shape::vector(4))
                    .unit("twist")
                    .doc("desired velocity"),
                Self::IN_PSI => PortSpec::input("psi", Shape::vector(1))
                    .unit("rad")
                    .doc("measured yaw"),
            ],
            outputs: ports![Self::OUT_TO => to],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let (x, ddqd, dqd, psi) = (
            v4(u.get(Self::IN_FROM)),
            v4(u.get(Self::IN_DDQD)),
            v4(u.get(Self::IN_DQD)),
            u.scalar(Self::IN_PSI),
        );
        let v = match self.direction {
            Direction::Command => eq4_nu(&x, &ddqd, &dqd, psi, &self.gamma),
            Direction::Applied => applied_u(&x, &ddqd, &dqd, psi, &self.gamma),
        };
        y.set(Self::OUT_TO, v.as_slice());
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `InputMap`.
pub fn register(r: &mut Registry) {
    r.register::<InputMapParams, Eq4Map, _>(
        "InputMap",
        "control",
        "Eq 4, sign-corrected (S2.1): ν = Γ(ψ)⁻¹(u + q̈ᵈ + D(ψ)q̇ᵈ), D = Λ(ψ)R(ψ)ᵀ; with it the error dynamics are \
         ẋ = A(ψ)x + Bu + B_d d.",
        "",
        |p, _| Eq4Map::new(Direction::Command, &p.gamma),
    );
}

#[cfg(test)]
mod tests {
    use ctrlgraph_core::{BuildCtx, Inputs, Outputs, ParamMap, Registry, Slot, Tick};

    /// Runs kind `kind` of the shared block once on inputs (x, q̈ᵈ, q̇ᵈ, ψ).
    fn map(kind: &str, x: [f64; 4], ddqd: [f64; 4], dqd: [f64; 4], psi: f64) -> [f64; 4] {
        let mut r = Registry::new();
        super::register(&mut r);
        super::super::applied_input::register(&mut r);
        let mut b = r
            .get(kind)
            .unwrap()
            .build(&ParamMap::default(), &BuildCtx::for_tests(0.01))
            .ok()
            .unwrap();
        let buf: Vec<f64> = [&x[..], &ddqd, &dqd, &[psi]].concat();
        let slots = [0, 4, 8, 12].map(|o| Slot {
            offset: o,
            len: if o == 12 { 1 } else { 4 },
        });
        let mut y = [0.0; 4];
        let out = [Slot { offset: 0, len: 4 }];
        let tick = Tick {
            index: 0,
            t: 0.0,
            dt: 0.01,
        };
        b.output(
            &tick,
            &Inputs::new(&buf, &slots),
            &mut Outputs::new(&mut y, &out),
        );
        y
    }

    /// The two kinds are one map in two directions: AppliedInput undoes InputMap, with their own port names.
    #[test]
    fn applied_input_inverts_input_map() {
        let (u, ddqd, dqd, psi) = (
            [0.3, -0.2, 0.1, 0.05],
            [0.01, 0.02, -0.03, 0.0],
            [0.1, 0.0, 0.2, -0.1],
            0.7,
        );
        let nu = map("InputMap", u, ddqd, dqd, psi);
        let back = map("AppliedInput", nu, ddqd, dqd, psi);
        for j in 0..4 {
            assert!((back[j] - u[j]).abs() < 1e-12, "{back:?} vs {u:?}");
        }
        let mut r = Registry::new();
        super::register(&mut r);
        super::super::applied_input::register(&mut r);
        let names = |kind: &str| {
            let s = r.get(kind).unwrap().example_spec().unwrap();
            (s.inputs[0].name.clone(), s.outputs[0].name.clone())
        };
        assert_eq!(names("InputMap"), ("u".into(), "nu".into()));
        assert_eq!(names("AppliedInput"), ("nu".into(), "u_eq".into()));
    }
}
