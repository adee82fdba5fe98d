//! `RecursiveLqr`: the online recursive LQR of S4/S3.7: at each tick one Riccati step from the stored P with
//! `F_i = F(ψ_i)`, `u_i = K_i x_i`, then P ← P_i; P₀ = p0_scale·I₈.

use super::laws::{dare, lqr_step};
use super::{GainPorts, GainState};
use crate::quad::model::{discretise, v8, Disc, M4, M48, M8, V4, V8};
use crate::validate::{
    broadcast_len_ok, disc_param, entries, finish, fixed, fixed_or_scalar, gamma_param, positive,
};
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Tick, Tunable};

ctrlgraph_core::params! {
    /// Parameters of `RecursiveLqr`.
    pub struct RecursiveLqrParams {
        /// Diagonal of the state weight Q (S4, seed §6.7).
        q: Vec<f64> = vec![1.2, 1.2, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0],
        /// Diagonal of the input weight R (4 entries, or 1 broadcast).
        r: Vec<f64> = vec![0.15, 0.15, 0.15, 0.15],
        /// Factor on Q (S4 option `lqr_q_scale`; 0.1 = group-code scale).
        q_scale: f64 = 1.0,
        /// P₀ = p0_scale · I₈ (S3.7: the seed's P = I₈).
        p0_scale: f64 = 1.0,
        /// Discretisation of the error model, "euler" (seed eq 5) or "zoh" (S2.3).
        disc: String = "euler".to_string(),
        /// Use the stationary DARE gain (at ψ = 0) from the first tick instead of the warm-up recursion.
        fixed_gain: bool = false,
        /// Model γ for F_i (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
    }
}

/// The recursive LQR (S4).
#[derive(Clone, Debug)]
pub struct RecursiveLqr {
    q: M8,
    r: M4,
    p0: M8,
    disc: Disc,
    gamma: [f64; 8],
    period: f64,
    fixed_k: Option<M48>,
    /// The Riccati recursion: stored P and the pending P_i.
    state: GainState,
}

impl RecursiveLqr {
    /// Builds the regulator for block period `period`.
    pub fn new(p: &RecursiveLqrParams, period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let q: [f64; 8] = fixed("q", &p.q, &mut errs);
        let r: [f64; 4] = fixed_or_scalar("r", &p.r, &mut errs);
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        let disc = disc_param(&p.disc, &mut errs);
        positive("q_scale", p.q_scale, &mut errs);
        positive("p0_scale", p.p0_scale, &mut errs);
        positive("period", period, &mut errs);
        if broadcast_len_ok::<4>(&p.r) {
            entries(
                "r",
                &r,
                |v| v > 0.0 && v.is_finite(),
                "`r` entries must be positive and finite (R ≻ 0)",
                &mut errs,
            );
        }
        if p.q.len() == 8 {
            entries(
                "q",
                &q,
                |v| v >= 0.0 && v.is_finite(),
                "`q` entries must be zero or positive, and finite (Q ⪰ 0)",
                &mut errs,
            );
        }
        finish(errs, || {
            let qm = M8::from_diagonal(&V8::from(q)) * p.q_scale;
            let rm = M4::from_diagonal(&V4::from(r));
            let fixed_k = p.fixed_gain.then(|| {
                let (f, g) = discretise(0.0, &gamma, period, disc);
                dare(&f, &g, &qm, &rm, 1e-14, 1_000_000).0
            });
            let p0 = M8::identity() * p.p0_scale;
            RecursiveLqr {
                q: qm,
                r: rm,
                p0,
                disc,
                gamma,
                period,
                fixed_k,
                state: GainState::initial(&p0),
            }
        })
    }
}

impl Block for RecursiveLqr {
    fn spec(&self) -> BlockSpec {
        GainPorts::spec()
    }
    /// The weights as the Riccati recursion uses them: the diagonals of Q (`q` × `q_scale`) and R. The next step
    /// of the recursion uses the new ones; with `fixed_gain` the gain is solved again.
    fn tunables(&self) -> Vec<Tunable> {
        vec![
            Tunable::new("q", self.q.diagonal().as_slice()),
            Tunable::new("r", self.r.diagonal().as_slice()),
        ]
    }
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        let (q, r) = super::tuned_weights(name, value, &self.q, &self.r)?;
        if self.fixed_k.is_some() {
            let (f, g) = discretise(0.0, &self.gamma, self.period, self.disc);
            self.fixed_k = Some(dare(&f, &g, &q, &r, 1e-14, 1_000_000).0);
        }
        (self.q, self.r) = (q, r);
        Ok(())
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let x = v8(u.get(GainPorts::IN_X));
        let k = match self.fixed_k {
            Some(k) => k,
            None => {
                let (f, g) = discretise(
                    u.scalar(GainPorts::IN_PSI),
                    &self.gamma,
                    self.period,
                    self.disc,
                );
                let (k, pn) = lqr_step(&self.state.p, &f, &g, &self.q, &self.r);
                self.state.p_pending = pn;
                k
            }
        };
        y.set(GainPorts::OUT_U, (k * x).as_slice());
        y.set(GainPorts::OUT_K, k.as_slice());
    }

    fn update(&mut self, _tick: &Tick, _u: &Inputs) {
        if self.fixed_k.is_none() {
            self.state.p = self.state.p_pending;
        }
    }

    fn reset(&mut self) {
        self.state = GainState::initial(&self.p0);
    }
}

/// Registers `RecursiveLqr`.
pub fn register(r: &mut Registry) {
    r.register::<RecursiveLqrParams, RecursiveLqr, _>(
        "RecursiveLqr",
        "control",
        "Online recursive LQR (S4, S3.7): each tick K_i = −(R + GᵀPG)⁻¹GᵀPF_i, P ← Q + F_iᵀPF_i + F_iᵀPGK_i from \
         P₀ = I₈, with F_i = I + T A(ψ_i) (S2.3); u = K_i x. Warms up over ~4 s to the DARE gain.",
        "",
        |p, ctx| RecursiveLqr::new(&p, ctx.period),
    );
}
