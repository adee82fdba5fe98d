//! `Pid`: the PID of S5 (seed eq 17), `w = −(K_p q̃ + K_d q̃̇ + K_i I)`, sent directly as the Bebop command
//! (default, S5 decision) or through eq 4 (`mode: "eq4"`, the seed's Algorithm 1 line 20).

use super::laws::{pid_integrate, pid_w};
use crate::ports::ports;
use crate::quad::model::{eq4_nu, v4, v8, V4};
use crate::validate::{finish, fixed, gamma_param, positive};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick, Tunable,
};

ctrlgraph_core::params! {
    /// Parameters of `Pid`.
    pub struct PidParams {
        /// Proportional gains K_p per axis (S5).
        kp: Vec<f64> = vec![0.35, 0.35, 3.0, 1.0],
        /// Integral gains K_i per axis (S5).
        ki: Vec<f64> = vec![0.001, 0.0001, 0.01, 0.01],
        /// Derivative gains K_d per axis (S5).
        kd: Vec<f64> = vec![0.4, 0.4, 0.4, 1.0],
        /// "direct" (ν = w, default, S5) or "eq4" (ν = Γ⁻¹(w + q̈ᵈ + Dq̇ᵈ)).
        mode: String = "direct".to_string(),
        /// Model γ, used in "eq4" mode (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
    }
}

/// Where the PID output goes (S5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PidMode {
    /// ν = w.
    Direct,
    /// ν = Γ(ψ)⁻¹(w + q̈ᵈ + D(ψ)q̇ᵈ).
    Eq4,
}

/// The S5 PID with integrator `I_i = I_{i−1} + T q̃_i`, `I_{−1} = 0`.
#[derive(Clone, Debug)]
pub struct Pid {
    kp: V4,
    ki: V4,
    kd: V4,
    mode: PidMode,
    gamma: [f64; 8],
    period: f64,
    /// `I_{i−1}`: the committed integral. `output` uses `I_{i−1} + T q̃_i` (S11.0 step 3), `update` commits it.
    integral: V4,
}

impl Pid {
    /// Builds the PID for block period `period` (the integrator's T).
    pub fn new(p: &PidParams, period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let kp: [f64; 4] = fixed("kp", &p.kp, &mut errs);
        let ki: [f64; 4] = fixed("ki", &p.ki, &mut errs);
        let kd: [f64; 4] = fixed("kd", &p.kd, &mut errs);
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        positive("period", period, &mut errs);
        let mode = match p.mode.as_str() {
            "direct" => PidMode::Direct,
            "eq4" => PidMode::Eq4,
            other => {
                errs.push(
                    ParamError::new("mode", format!("unknown PID mode `{other}`"))
                        .hint("use \"direct\" or \"eq4\""),
                );
                PidMode::Direct
            }
        };
        finish(errs, || Pid {
            kp: V4::from(kp),
            ki: V4::from(ki),
            kd: V4::from(kd),
            mode,
            gamma,
            period,
            integral: Pid::initial_integral(),
        })
    }
}

impl Pid {
    /// `I_{−1} = 0` (S5).
    fn initial_integral() -> V4 {
        V4::zeros()
    }
}

/// Port indices (see [`crate::ports`]).
impl Pid {
    /// Input `x`.
    const IN_X: usize = 0;
    /// Input `ddqd`.
    const IN_DDQD: usize = 1;
    /// Input `dqd`.
    const IN_DQD: usize = 2;
    /// Input `psi`.
    const IN_PSI: usize = 3;
    /// Output `nu`.
    const OUT_NU: usize = 0;
    /// Output `w`.
    const OUT_W: usize = 1;
}

impl Block for Pid {
    /// The gains, one per axis (x, y, z, ψ).
    fn tunables(&self) -> Vec<Tunable> {
        vec![
            Tunable::new("kp", self.kp.as_slice()),
            Tunable::new("ki", self.ki.as_slice()),
            Tunable::new("kd", self.kd.as_slice()),
        ]
    }
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        let g = match name {
            "kp" => self.kp.as_mut_slice(),
            "ki" => self.ki.as_mut_slice(),
            _ => self.kd.as_mut_slice(),
        };
        g.copy_from_slice(value);
        Ok(())
    }
    fn spec(&self) -> BlockSpec {
        let w_unit = match self.mode {
            PidMode::Direct => "cmd",
            PidMode::Eq4 => "accel",
        };
        BlockSpec {
            inputs: ports![
                Self::IN_X => PortSpec::input("x", Shape::vector(8))
                    .unit("state")
                    .doc("error state"),
                Self::IN_DDQD => PortSpec::input("ddqd", Shape::vector(4))
                    .unit("accel")
                    .optional()
                    .doc("desired acceleration (eq4 mode)"),
                Self::IN_DQD => PortSpec::input("dqd", Shape::vector(4))
                    .unit("twist")
                    .optional()
                    .doc("desired velocity (eq4 mode)"),
                Self::IN_PSI => PortSpec::input("psi", Shape::vector(1))
                    .unit("rad")
                    .optional()
                    .doc("measured yaw (eq4 mode)"),
            ],
            outputs: ports![
                Self::OUT_NU => PortSpec::output("nu", Shape::vector(4))
                    .unit("cmd")
                    .doc("Bebop command ν"),
                Self::OUT_W => PortSpec::output("w", Shape::vector(4))
                    .unit(w_unit)
                    .doc("PID output w"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let x = v8(u.get(Self::IN_X));
        let integral = pid_integrate(&self.integral, &x, self.period);
        let w = pid_w(&x, &integral, &self.kp, &self.ki, &self.kd);
        let nu = match self.mode {
            PidMode::Direct => w,
            PidMode::Eq4 => eq4_nu(
                &w,
                &v4(u.get(Self::IN_DDQD)),
                &v4(u.get(Self::IN_DQD)),
                u.scalar(Self::IN_PSI),
                &self.gamma,
            ),
        };
        y.set(Self::OUT_NU, nu.as_slice());
        y.set(Self::OUT_W, w.as_slice());
    }

    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        self.integral = pid_integrate(&self.integral, &v8(u.get(Self::IN_X)), self.period);
    }

    fn reset(&mut self) {
        self.integral = Pid::initial_integral();
    }
}

/// Registers `Pid`.
pub fn register(r: &mut Registry) {
    r.register::<PidParams, Pid, _>(
        "Pid",
        "control",
        "PID of S5 (seed eq 17): I_i = I_{i−1} + T q̃_i, w = −(K_p q̃ + K_d q̃̇ + K_i I_i); mode \"direct\" sends \
         ν = w (default), mode \"eq4\" sends ν = Γ(ψ)⁻¹(w + q̈ᵈ + D(ψ)q̇ᵈ).",
        "",
        |p, ctx| Pid::new(&p, ctx.period),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use ctrlgraph_core::{BuildCtx, ParamMap};

    #[test]
    fn bad_mode_and_lengths_are_reported() {
        let mut r = Registry::new();
        register(&mut r);
        let mut p = ParamMap::default();
        p.set("mode", ron::Value::String("eq5".into()));
        p.set("kp", ron::Value::Seq(vec![ron::Value::Number(1.0.into())]));
        let e = match r.get("Pid").unwrap().build(&p, &BuildCtx::for_tests(0.01)) {
            Err(e) => e,
            Ok(_) => panic!("accepted a bad mode"),
        };
        assert!(e
            .iter()
            .any(|e| e.message == "`kp` must have 4 entries, got 1"));
        let m = e
            .iter()
            .find(|e| e.param.as_deref() == Some("mode"))
            .unwrap();
        assert_eq!(m.hint.as_deref(), Some("use \"direct\" or \"eq4\""));
    }
}
