//! `Rlqr`: the robust recursive regulator of Terra, Cerri & Ishihara (S3), run online (S3.7): each tick one step
//! of the closed form S3.3 from the stored P with `F_i = F(ψ_i)`, or of the exact μ → ∞ limit S3.5
//! (`limit: true`); `u_i = K_i x_i`, then P ← P_i.

use super::laws::{h_choice, rlqr_limit_gain, rlqr_limit_step, rlqr_step, RlqrData};
use super::{GainPorts, GainState};
use crate::quad::model::{discretise, v8, Disc, M4, M48, M8, V4, V8};
use crate::validate::{
    broadcast_len_ok, disc_param, entries, finish, fixed, fixed_or_scalar, gamma_param, positive,
    row, row_count,
};
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Tick, Tunable};

ctrlgraph_core::params! {
    /// Parameters of `Rlqr`.
    pub struct RlqrParams {
        /// Penalty μ of S3.1 (S3.8: 1e15, which reproduces the μ → ∞ gain to ~1e-12).
        mu: f64 = 1e15,
        /// Use the exact μ → ∞ limit S3.5 (K = −E_G⁻¹E_F) instead of the closed form with finite μ.
        limit: bool = false,
        /// Uncertainty input matrix H (S3.9): "velocity" = [I₄; 0], "group" (x–y coupled), "identity" = I₈.
        h: String = "velocity".to_string(),
        /// α of λ̂ = (1 + α)‖μHᵀH‖₂ (S3.4).
        alpha_lambda: f64 = 0.5,
        /// E_F (4×8) as a list of 4 rows (S3.8).
        ef: Vec<Vec<f64>> = vec![
            vec![0.0354, 0.0, 0.0, 0.0, 0.0285, 0.0, 0.0, 0.0],
            vec![0.0, 0.0354, 0.0, 0.0, 0.0, 0.0285, 0.0, 0.0],
            vec![0.0, 0.0, 0.0295, 0.0, 0.0, 0.0, 0.1425, 0.0],
            vec![0.0, 0.0, 0.0, 0.0295, 0.0, 0.0, 0.0, 0.1425],
        ],
        /// Diagonal of E_G (4 entries, or 1 broadcast; S3.8: 0.01875).
        eg: Vec<f64> = vec![0.01875, 0.01875, 0.01875, 0.01875],
        /// Diagonal of the state weight Q (S3.8).
        q: Vec<f64> = vec![1.2, 1.2, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0],
        /// Diagonal of the input weight R (4 entries, or 1 broadcast; S3.8: 0.15).
        r: Vec<f64> = vec![0.15, 0.15, 0.15, 0.15],
        /// P₀ = p0_scale · I₈ (S3.7).
        p0_scale: f64 = 1.0,
        /// Discretisation of the error model, "euler" or "zoh" (S2.3).
        disc: String = "euler".to_string(),
        /// Model γ for F_i (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
    }
}

/// The RLQR (S3).
#[derive(Clone, Debug)]
pub struct Rlqr {
    data: RlqrData,
    /// `Some(K_∞)` in the limit mode.
    k_inf: Option<M48>,
    p0: M8,
    disc: Disc,
    gamma: [f64; 8],
    period: f64,
    /// The Riccati recursion: stored P and the pending P_i.
    state: GainState,
}

impl Rlqr {
    /// Builds the regulator for block period `period`.
    pub fn new(p: &RlqrParams, period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let q: [f64; 8] = fixed("q", &p.q, &mut errs);
        let r: [f64; 4] = fixed_or_scalar("r", &p.r, &mut errs);
        let eg: [f64; 4] = fixed_or_scalar("eg", &p.eg, &mut errs);
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        let disc = disc_param(&p.disc, &mut errs);
        positive("mu", p.mu, &mut errs);
        positive("p0_scale", p.p0_scale, &mut errs);
        positive("period", period, &mut errs);
        if !(p.alpha_lambda > 0.0 && p.alpha_lambda.is_finite()) {
            errs.push(
                ParamError::new("alpha_lambda", "`alpha_lambda` must be positive")
                    .hint("Σ ⪰ 0 needs λ̂ > ‖μHᵀH‖ (S3.4); the spec uses 0.5"),
            );
        }
        let mut ef = M48::zeros();
        if row_count::<4>(
            "ef",
            &p.ef,
            "write E_F as 4 rows of 8 numbers (S3.8)",
            &mut errs,
        ) {
            for (i, r) in p.ef.iter().enumerate() {
                if let Some(r) = row::<8>("ef", i, r, &mut errs) {
                    for (j, v) in r.iter().enumerate() {
                        ef[(i, j)] = *v;
                    }
                }
            }
        }
        let h = h_choice(&p.h);
        if h.is_none() {
            errs.push(
                ParamError::new("h", format!("unknown H choice `{}`", p.h))
                    .hint("use \"velocity\", \"group\" or \"identity\""),
            );
        }
        if broadcast_len_ok::<4>(&p.r) {
            entries(
                "r",
                &r,
                |v| v > 0.0,
                "`r` entries must be positive (R ≻ 0)",
                &mut errs,
            );
        }
        if p.limit && (p.eg.len() == 4 || p.eg.len() == 1) && eg.contains(&0.0) {
            errs.push(
                ParamError::new("eg", "the μ → ∞ limit needs an invertible E_G")
                    .hint("give every `eg` entry a non-zero value, or use `limit: false`"),
            );
        }
        finish(errs, || {
            let (hht, hn) = h.unwrap_or((M8::zeros(), 0.0));
            let egm = M4::from_diagonal(&V4::from(eg));
            let data = RlqrData::new(
                M8::from_diagonal(&V8::from(q)),
                M4::from_diagonal(&V4::from(r)),
                ef,
                egm,
                hht,
                hn,
                p.mu,
                p.alpha_lambda,
            );
            let p0 = M8::identity() * p.p0_scale;
            Rlqr {
                data,
                k_inf: p.limit.then(|| rlqr_limit_gain(&ef, &egm)),
                p0,
                disc,
                gamma,
                period,
                state: GainState::initial(&p0),
            }
        })
    }
}

impl Block for Rlqr {
    fn spec(&self) -> BlockSpec {
        GainPorts::spec()
    }
    /// The diagonals of Q and R; the next step of the recursion uses the new ones (E_F, E_G, μ and the limit
    /// gain do not depend on them).
    fn tunables(&self) -> Vec<Tunable> {
        vec![
            Tunable::new("q", self.data.q.diagonal().as_slice()),
            Tunable::new("r", self.data.r.diagonal().as_slice()),
        ]
    }
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        let (q, r) = super::tuned_weights(name, value, &self.data.q, &self.data.r)?;
        self.data = self.data.with_weights(q, r);
        Ok(())
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let x = v8(u.get(GainPorts::IN_X));
        let (f, g) = discretise(
            u.scalar(GainPorts::IN_PSI),
            &self.gamma,
            self.period,
            self.disc,
        );
        let (_, k, pn) = match &self.k_inf {
            Some(ki) => rlqr_limit_step(&self.state.p, &f, &g, ki, &self.data),
            None => rlqr_step(&self.state.p, &f, &g, &self.data),
        };
        self.state.p_pending = pn;
        y.set(GainPorts::OUT_U, (k * x).as_slice());
        y.set(GainPorts::OUT_K, k.as_slice());
    }

    fn update(&mut self, _tick: &Tick, _u: &Inputs) {
        self.state.p = self.state.p_pending;
    }

    fn reset(&mut self) {
        self.state = GainState::initial(&self.p0);
    }
}

/// Registers `Rlqr`.
pub fn register(r: &mut Registry) {
    r.register::<RlqrParams, Rlqr, _>(
        "Rlqr",
        "control",
        "Robust recursive LQR (S3, Terra–Cerri–Ishihara 2014), online from P₀ = I₈ (S3.7): closed form S3.3 \
         M = Σ + 𝓘P⁻¹𝓘ᵀ + 𝓖R⁻¹𝓖ᵀ, K = −R⁻¹𝓖ᵀM⁻¹𝓕, P ← Q + 𝓕ᵀM⁻¹𝓕, or with `limit: true` the exact μ → ∞ \
         limit K = −E_G⁻¹E_F (S3.5); u = K_i x.",
        "",
        |p, ctx| Rlqr::new(&p, ctx.period),
    );
}
