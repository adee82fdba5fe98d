//! `WindGusts`: the S10 wind force as a signal (1 − cos gusts plus Gauss–Markov turbulence on the 1 ms grid),
//! sharing [`Wind`] with the simulated world.

use super::world::{Gust, Wind, WindConfig};
use crate::ports::ports;
use crate::validate::{finish, non_negative, positive};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of `WindGusts`.
    pub struct WindGustsParams {
        /// Gust list (S10 default table: fan on the −y side plus one gust along +x).
        gusts: Vec<Gust> = vec![
            Gust { t0: 4.0, tau: 2.0, amp: 0.12, beta_deg: 90.0 },
            Gust { t0: 8.5, tau: 1.5, amp: 0.10, beta_deg: 0.0 },
            Gust { t0: 13.0, tau: 3.0, amp: 0.15, beta_deg: 90.0 },
            Gust { t0: 19.0, tau: 2.0, amp: 0.12, beta_deg: 90.0 },
        ],
        /// Turbulence standard deviation σ_w in N (S10; 0 = gusts only, deterministic).
        sigma_w: f64 = 0.015,
        /// Turbulence correlation time τ_w in s (S10).
        tau_w: f64 = 0.5,
        /// Factor on every gust amplitude (S10 stress profile: 0.5/0.15).
        amplitude_scale: f64 = 1.0,
    }
}

/// The S10 disturbance `d = [F_x, F_y, 0, 0]` at `tick.t`.
#[derive(Clone, Debug)]
pub struct WindGusts {
    wind: Wind,
}

impl WindGusts {
    /// Builds the wind with its own random stream `seed`.
    pub fn new(p: &WindGustsParams, seed: u64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        non_negative("sigma_w", p.sigma_w, &mut errs);
        positive("tau_w", p.tau_w, &mut errs);
        for (k, g) in p.gusts.iter().enumerate() {
            if g.tau.is_nan() || g.tau <= 0.0 {
                errs.push(ParamError::new(
                    "gusts",
                    format!("gust {} has a non-positive duration `tau`", k + 1),
                ));
            }
        }
        finish(errs, || {
            let cfg = WindConfig {
                gusts: p.gusts.clone(),
                sigma_w: p.sigma_w,
                tau_w: p.tau_w,
                amplitude_scale: p.amplitude_scale,
            };
            WindGusts {
                wind: Wind::new(&cfg, seed),
            }
        })
    }
}

/// Port indices (see [`crate::ports`]).
impl WindGusts {
    /// Output `force`.
    const OUT_FORCE: usize = 0;
}

impl Block for WindGusts {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: ports![
                Self::OUT_FORCE => PortSpec::output("force", Shape::vector(4))
                    .unit("force")
                    .doc("wind force [F_x, F_y, 0, 0] in N at tick.t"),
            ],
        }
    }

    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        // The turbulence is a function of time and seed only (advanced in a fixed draw order), so advancing it
        // here is equivalent to evaluating a stored sample path.
        let d = self.wind.force(tick.t);
        y.set(Self::OUT_FORCE, d.as_slice());
    }

    fn reset(&mut self) {
        self.wind.reset();
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `WindGusts`.
pub fn register(r: &mut Registry) {
    r.register::<WindGustsParams, WindGusts, _>(
        "WindGusts",
        "quad",
        "Wind-gust force of S10: Σ_k A_k/2 (1 − cos 2π(t − t_k)/τ_k) [cos β_k, sin β_k] on [t_k, t_k + τ_k], plus \
         per-axis Gauss–Markov turbulence (σ_w, τ_w) sampled exactly on a 1 ms grid and held, seeded from the block \
         seed. Output at tick.t (held over the tick by a plant).",
        "",
        |p, ctx| WindGusts::new(&p, ctx.block_seed()),
    );
}
