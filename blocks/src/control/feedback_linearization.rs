//! `FeedbackLinearization`: eq 18 with the damping sign of S1 (S6): `ν = Γ(ψ)⁻¹(v + D(ψ)q̇)`,
//! `v = q̈ᵈ − K_p q̃ − K_d q̃̇ (+ v_extra)`, which makes `q̃̈ = −K_p q̃ − K_d q̃̇ + Ξd` exactly.

use super::laws::fl_law;
use crate::ports::ports;
use crate::quad::model::{v4, V4};
use crate::validate::{finish, fixed, gamma_param};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick, Tunable,
};

ctrlgraph_core::params! {
    /// Parameters of `FeedbackLinearization`.
    pub struct FeedbackLinearizationParams {
        /// Proportional gains K_p per axis (S6).
        kp: Vec<f64> = vec![1.25, 1.25, 3.5, 1.0],
        /// Derivative gains K_d per axis (S6).
        kd: Vec<f64> = vec![1.1, 1.1, 2.0, 2.0],
        /// Model γ (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
    }
}

/// Feedback linearisation (S6).
#[derive(Clone, Debug)]
pub struct FeedbackLinearization {
    kp: V4,
    kd: V4,
    gamma: [f64; 8],
}

impl FeedbackLinearization {
    /// Builds the law.
    pub fn new(p: &FeedbackLinearizationParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let kp: [f64; 4] = fixed("kp", &p.kp, &mut errs);
        let kd: [f64; 4] = fixed("kd", &p.kd, &mut errs);
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        finish(errs, || FeedbackLinearization {
            kp: V4::from(kp),
            kd: V4::from(kd),
            gamma,
        })
    }
}

/// Port indices (see [`crate::ports`]).
impl FeedbackLinearization {
    /// Input `q`.
    const IN_Q: usize = 0;
    /// Input `dq`.
    const IN_DQ: usize = 1;
    /// Input `qd`.
    const IN_QD: usize = 2;
    /// Input `dqd`.
    const IN_DQD: usize = 3;
    /// Input `ddqd`.
    const IN_DDQD: usize = 4;
    /// Input `v_extra`.
    const IN_V_EXTRA: usize = 5;
    /// Output `nu`.
    const OUT_NU: usize = 0;
    /// Output `v`.
    const OUT_V: usize = 1;
}

impl Block for FeedbackLinearization {
    /// The gains, one per axis (x, y, z, ψ).
    fn tunables(&self) -> Vec<Tunable> {
        vec![
            Tunable::new("kp", self.kp.as_slice()),
            Tunable::new("kd", self.kd.as_slice()),
        ]
    }
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        let g = match name {
            "kp" => self.kp.as_mut_slice(),
            _ => self.kd.as_mut_slice(),
        };
        g.copy_from_slice(value);
        Ok(())
    }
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
                Self::IN_DDQD => PortSpec::input("ddqd", Shape::vector(4))
                    .unit("accel")
                    .doc("desired acceleration"),
                Self::IN_V_EXTRA => PortSpec::input("v_extra", Shape::vector(4))
                    .unit("accel")
                    .optional()
                    .doc("added to v inside eq 18 (Architecture 2 compensation, S7.4)"),
            ],
            outputs: ports![
                Self::OUT_NU => PortSpec::output("nu", Shape::vector(4))
                    .unit("cmd")
                    .doc("Bebop command ν"),
                Self::OUT_V => PortSpec::output("v", Shape::vector(4))
                    .unit("accel")
                    .doc("linearised input v"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let (nu, v) = fl_law(
            &v4(u.get(Self::IN_Q)),
            &v4(u.get(Self::IN_DQ)),
            &v4(u.get(Self::IN_QD)),
            &v4(u.get(Self::IN_DQD)),
            &v4(u.get(Self::IN_DDQD)),
            &self.kp,
            &self.kd,
            &v4(u.get(Self::IN_V_EXTRA)),
            &self.gamma,
        );
        y.set(Self::OUT_NU, nu.as_slice());
        y.set(Self::OUT_V, v.as_slice());
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `FeedbackLinearization`.
pub fn register(r: &mut Registry) {
    r.register::<FeedbackLinearizationParams, FeedbackLinearization, _>(
        "FeedbackLinearization",
        "control",
        "Feedback linearisation, eq 18 with the S1 damping sign (S6): ν = Γ(ψ)⁻¹(v + D(ψ)q̇), \
         v = q̈ᵈ − K_p q̃ − K_d q̃̇ + v_extra; the tracking error then obeys q̃̈ = −K_p q̃ − K_d q̃̇ + Ξd.",
        "",
        |p, _| FeedbackLinearization::new(&p),
    );
}
