//! The simulated world: the S1 Bebop 2 plant integrated by RK4 under the S10 wind model, with the command path
//! (latency, first-order lag, saturation) and sensor noise. Used by the runtime's simulation adapter and, through
//! [`BebopWorld`] and [`Wind`], by the `BebopPlant` and `WindGusts` blocks, so that a diagram and the adapter
//! simulate exactly the same thing.
//!
//! Random numbers (turbulence, sensor noise) come from ChaCha8 streams seeded from one `u64`: the same seed gives
//! the same run on every platform. Nothing here allocates after construction.

use super::model::{self, clip_cmd, rk4_step, PlantParams, V4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// One 1 − cos gust of S10.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gust {
    /// Start time t_k in s.
    pub t0: f64,
    /// Duration τ_k in s.
    pub tau: f64,
    /// Peak force A_k in N.
    pub amp: f64,
    /// Direction β_k in degrees (0 = +x, 90 = +y).
    pub beta_deg: f64,
}

/// The default gust table of S10.
pub fn default_gusts() -> Vec<Gust> {
    model::GUSTS_S10
        .iter()
        .map(|&(t0, tau, amp, beta_deg)| Gust {
            t0,
            tau,
            amp,
            beta_deg,
        })
        .collect()
}

/// Gust magnitude `g_k(t) = A/2 (1 − cos(2π(t − t_k)/τ))` on `[t_k, t_k + τ]`, 0 elsewhere (S10).
#[inline]
pub fn gust_shape(g: &Gust, t: f64) -> f64 {
    if t >= g.t0 && t <= g.t0 + g.tau && g.tau > 0.0 {
        0.5 * g.amp * (1.0 - (2.0 * std::f64::consts::PI * (t - g.t0) / g.tau).cos())
    } else {
        0.0
    }
}

/// Wind model parameters (S10). `Default` is the S10 default profile with turbulence on.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Gust list.
    pub gusts: Vec<Gust>,
    /// Turbulence standard deviation σ_w in N (0 = off).
    pub sigma_w: f64,
    /// Turbulence correlation time τ_w in s.
    pub tau_w: f64,
    /// Factor on every gust amplitude (stress profile: 0.5/0.15).
    pub amplitude_scale: f64,
}

impl Default for WindConfig {
    fn default() -> Self {
        WindConfig {
            gusts: default_gusts(),
            sigma_w: model::SIGMA_W,
            tau_w: model::TAU_W,
            amplitude_scale: 1.0,
        }
    }
}

impl WindConfig {
    /// No wind at all.
    pub fn calm() -> Self {
        WindConfig {
            gusts: Vec::new(),
            sigma_w: 0.0,
            ..WindConfig::default()
        }
    }
}

/// Per-axis (x, y) first-order Gauss–Markov turbulence sampled exactly on the 1 ms grid and held between grid
/// points (S10): `w_{k+1} = a w_k + σ√(1 − a²) n_k`, `a = e^{−δ/τ_w}`, `w_0 ~ N(0, σ²)`.
#[derive(Clone, Debug)]
struct Turbulence {
    rng: ChaCha8Rng,
    a: f64,
    b: f64,
    k: u64,
    w: [f64; 2],
}

impl Turbulence {
    fn new(sigma: f64, tau: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let a = if tau > 0.0 {
            (-model::TURB_DT / tau).exp()
        } else {
            0.0
        };
        let b = sigma * (1.0 - a * a).sqrt();
        let n0: f64 = rng.sample(StandardNormal);
        let n1: f64 = rng.sample(StandardNormal);
        Turbulence {
            rng,
            a,
            b,
            k: 0,
            w: [sigma * n0, sigma * n1],
        }
    }

    /// Grid index holding time `t`; the small epsilon keeps `t = kδ` computed as `i·T + j·h` on grid point k.
    #[inline]
    fn index(t: f64) -> u64 {
        let k = (t / model::TURB_DT + 1e-6).floor();
        if k > 0.0 {
            k as u64
        } else {
            0
        }
    }

    /// Advances the process to the grid point holding `t` (never backwards: queries are monotone in a run).
    #[inline]
    fn advance_to(&mut self, t: f64) {
        let target = Self::index(t);
        // Draws happen in a fixed order (x then y, once per grid point) whatever the query pattern, so the
        // sequence depends on the seed only.
        while self.k < target {
            let nx: f64 = self.rng.sample(StandardNormal);
            let ny: f64 = self.rng.sample(StandardNormal);
            self.w[0] = self.a * self.w[0] + self.b * nx;
            self.w[1] = self.a * self.w[1] + self.b * ny;
            self.k += 1;
        }
    }
}

/// The S10 wind force: gusts (analytic in t) plus held turbulence. Disturbance `d = [F_x, F_y, 0, 0]`.
#[derive(Clone, Debug)]
pub struct Wind {
    /// Gusts with the amplitude scale applied and the direction pre-resolved to `(g, cos β, sin β)`.
    gusts: Vec<(Gust, f64, f64)>,
    turb: Turbulence,
    cfg: WindConfig,
    seed: u64,
}

impl Wind {
    /// A wind process from its configuration and seed.
    pub fn new(cfg: &WindConfig, seed: u64) -> Self {
        let gusts = cfg
            .gusts
            .iter()
            .map(|g| {
                let mut g = *g;
                g.amp *= cfg.amplitude_scale;
                let b = g.beta_deg.to_radians();
                (g, b.cos(), b.sin())
            })
            .collect();
        Wind {
            gusts,
            turb: Turbulence::new(cfg.sigma_w, cfg.tau_w, seed),
            cfg: cfg.clone(),
            seed,
        }
    }

    /// Gust part only, at time `t` (S10).
    #[inline]
    pub fn gust_force(&self, t: f64) -> V4 {
        let mut d = V4::zeros();
        for (g, c, s) in &self.gusts {
            let m = gust_shape(g, t);
            d[0] += m * c;
            d[1] += m * s;
        }
        d
    }

    /// Force at time `t`, advancing the turbulence to `t` (times must not decrease).
    #[inline]
    pub fn force(&mut self, t: f64) -> V4 {
        self.turb.advance_to(t);
        self.peek(t)
    }

    /// Force at `t` with the turbulence at its current grid point (no advance).
    #[inline]
    pub fn peek(&self, t: f64) -> V4 {
        let mut d = self.gust_force(t);
        d[0] += self.turb.w[0];
        d[1] += self.turb.w[1];
        d
    }

    /// Restarts the process (same seed, same sequence).
    pub fn reset(&mut self) {
        *self = Wind::new(&self.cfg.clone(), self.seed);
    }
}

/// Simulated-plant parameters (S1). `Default` = the spec's nominal plant.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// γ of the true plant (model mismatch studies change it).
    #[serde(deserialize_with = "ctrlgraph_core::params::array")]
    pub gamma: [f64; 8],
    /// Mass in kg.
    pub mass: f64,
    /// Yaw inertia in kg·m².
    pub iz: f64,
    /// RK4 sub-steps per control period.
    pub substeps: usize,
    /// First-order command lag time constant in s (0 = none).
    pub lag_tau: f64,
    /// Command latency in control periods.
    pub latency_ticks: usize,
    /// Pose measurement noise σ (m, rad).
    pub pose_noise: f64,
    /// Velocity measurement noise σ (m/s, rad/s).
    pub vel_noise: f64,
    /// Initial pose.
    #[serde(deserialize_with = "ctrlgraph_core::params::array")]
    pub q0: [f64; 4],
    /// Initial velocity.
    #[serde(deserialize_with = "ctrlgraph_core::params::array")]
    pub dq0: [f64; 4],
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            gamma: model::GAMMA,
            mass: model::MASS,
            iz: model::IZ,
            substeps: model::SUBSTEPS,
            lag_tau: 0.0,
            latency_ticks: 0,
            pose_noise: 0.0,
            vel_noise: 0.0,
            q0: [0.0; 4],
            dq0: [0.0; 4],
        }
    }
}

/// Plant and wind together.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// The plant.
    pub plant: PlantConfig,
    /// The wind.
    pub wind: WindConfig,
}

/// Stream numbers inside one seed: turbulence and sensor noise never share random numbers, so switching noise on
/// does not change the wind.
const NOISE_STREAM: u64 = 1;

/// The simulated Bebop 2 in its wind field, advanced one control period at a time.
#[derive(Clone, Debug)]
pub struct BebopWorld {
    params: PlantParams,
    cfg: PlantConfig,
    period: f64,
    seed: u64,
    wind: Wind,
    noise: ChaCha8Rng,
    q: V4,
    dq: V4,
    q_meas: [f64; 4],
    dq_meas: [f64; 4],
    /// Latency ring buffer (length `latency_ticks`, preallocated).
    ring: Vec<[f64; 4]>,
    head: usize,
    lag: V4,
    steps: u64,
}

impl BebopWorld {
    /// A world at rest at `q0` at t = 0. `period` is the control period (ν is held over it).
    pub fn new(cfg: &WorldConfig, period: f64, seed: u64) -> Self {
        let p = &cfg.plant;
        let mut noise = ChaCha8Rng::seed_from_u64(seed);
        noise.set_stream(NOISE_STREAM);
        let mut w = BebopWorld {
            params: PlantParams {
                gamma: p.gamma,
                xi: model::xi_diag(p.mass, p.iz),
            },
            cfg: p.clone(),
            period,
            seed,
            wind: Wind::new(&cfg.wind, seed),
            noise,
            q: V4::from(p.q0),
            dq: V4::from(p.dq0),
            q_meas: p.q0,
            dq_meas: p.dq0,
            ring: vec![[0.0; 4]; p.latency_ticks],
            head: 0,
            lag: V4::zeros(),
            steps: 0,
        };
        w.measure();
        w
    }

    /// Draws this instant's measurement noise (only when configured, so a noiseless run draws nothing).
    /// The plant's state [q; q̇] (the command lag, latency queue and wind are not part of it).
    pub fn plant_state(&self) -> [f64; 8] {
        let mut x = [0.0; 8];
        x[..4].copy_from_slice(self.q.as_slice());
        x[4..].copy_from_slice(self.dq.as_slice());
        x
    }

    /// Sets [q; q̇] (analysis: `linearize` moves the state); the measurements follow without noise.
    pub fn set_plant_state(&mut self, x: &[f64]) {
        self.q = model::v4(&x[..4]);
        self.dq = model::v4(&x[4..8]);
        self.q_meas.copy_from_slice(&x[..4]);
        self.dq_meas.copy_from_slice(&x[4..8]);
    }

    fn measure(&mut self) {
        for j in 0..4 {
            let mut nq = 0.0;
            let mut nv = 0.0;
            if self.cfg.pose_noise > 0.0 {
                let n: f64 = self.noise.sample(StandardNormal);
                nq = self.cfg.pose_noise * n;
            }
            if self.cfg.vel_noise > 0.0 {
                let n: f64 = self.noise.sample(StandardNormal);
                nv = self.cfg.vel_noise * n;
            }
            self.q_meas[j] = self.q[j] + nq;
            self.dq_meas[j] = self.dq[j] + nv;
        }
    }

    /// Measured pose `[x, y, z, ψ]` (with sensor noise if configured).
    pub fn pose(&self) -> [f64; 4] {
        self.q_meas
    }

    /// Measured velocity (with sensor noise if configured).
    pub fn vel(&self) -> [f64; 4] {
        self.dq_meas
    }

    /// True pose (for metrics).
    pub fn true_pose(&self) -> [f64; 4] {
        self.q.into()
    }

    /// True velocity.
    pub fn true_vel(&self) -> [f64; 4] {
        self.dq.into()
    }

    /// Wind disturbance `[F_x, F_y, F_z, τ_ψ]` at the current time (the oracle DNN's truth, S7.5).
    pub fn force(&self) -> [f64; 4] {
        self.wind.peek(self.time()).into()
    }

    /// Current time `steps × period` in s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.period
    }

    /// Advances one control period with command `ν` (S11.0 steps 5 and 7).
    pub fn step(&mut self, nu: &[f64; 4]) {
        self.step_with_force(nu, &[0.0; 4]);
    }

    /// As [`step`](Self::step), with an extra disturbance held over the period (added to the wind).
    pub fn step_with_force(&mut self, nu: &[f64; 4], extra: &[f64; 4]) {
        // Latency: the command applied now is the one given `latency_ticks` periods ago (zeros before).
        let mut cmd = *nu;
        if !self.ring.is_empty() {
            cmd = self.ring[self.head];
            self.ring[self.head] = *nu;
            self.head = (self.head + 1) % self.ring.len();
        }
        let mut c = V4::from(cmd);
        // First-order lag, discretised exactly for a command held over the period.
        if self.cfg.lag_tau > 0.0 {
            let a = 1.0 - (-self.period / self.cfg.lag_tau).exp();
            self.lag += (c - self.lag) * a;
            c = self.lag;
        }
        let c = clip_cmd(&c);
        let extra = V4::from(*extra);
        let n = self.cfg.substeps.max(1);
        let h = self.period / n as f64;
        let t0 = self.time();
        let wind = &mut self.wind;
        for j in 0..n {
            let t = t0 + j as f64 * h;
            let (q, dq) = rk4_step(&self.q, &self.dq, &c, t, h, &self.params, |s| {
                wind.force(s) + extra
            });
            self.q = q;
            self.dq = dq;
        }
        self.steps += 1;
        // Bring the turbulence to the new current time so that `force()` reports d(t_{i+1}).
        self.wind.force(self.time());
        self.measure();
    }

    /// Restarts the world from its initial state (same seed, same random numbers).
    pub fn reset(&mut self) {
        let cfg = WorldConfig {
            plant: self.cfg.clone(),
            wind: self.wind.cfg.clone(),
        };
        *self = BebopWorld::new(&cfg, self.period, self.seed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// S10: gust shape at a few times against the formula.
    #[test]
    fn gust_shape_values() {
        let g = Gust {
            t0: 4.0,
            tau: 2.0,
            amp: 0.12,
            beta_deg: 90.0,
        };
        assert_eq!(gust_shape(&g, 3.99), 0.0);
        assert_eq!(gust_shape(&g, 6.01), 0.0);
        assert!((gust_shape(&g, 5.0) - 0.12).abs() < 1e-15);
        assert!((gust_shape(&g, 4.5) - 0.06).abs() < 1e-15);
        let w = Wind::new(
            &WindConfig {
                sigma_w: 0.0,
                ..WindConfig::default()
            },
            3,
        );
        let d = w.gust_force(5.0);
        assert!(d[0].abs() < 1e-15 && (d[1] - 0.12).abs() < 1e-15);
        let d = w.gust_force(9.25); // gust 2 (8.5, 1.5, 0.10, 0°) at its peak
        assert!((d[0] - 0.10).abs() < 1e-15 && d[1].abs() < 1e-15);
        let t = 13.4; // gust 3
        let want = 0.075 * (1.0 - (2.0 * std::f64::consts::PI * 0.4 / 3.0).cos());
        assert!((w.gust_force(t)[1] - want).abs() < 1e-15);
        let s = Wind::new(
            &WindConfig {
                sigma_w: 0.0,
                amplitude_scale: 0.5 / 0.15,
                ..WindConfig::default()
            },
            0,
        );
        assert!((s.gust_force(5.0)[1] - 0.4).abs() < 1e-12);
    }

    /// S10: stationary std of the turbulence ≈ σ_w; lag-1 correlation = e^{−δ/τ}; seeds decide the sequence.
    #[test]
    fn turbulence_statistics_and_seeds() {
        let cfg = WindConfig {
            gusts: vec![],
            ..WindConfig::default()
        };
        let mut w = Wind::new(&cfg, 42);
        let n = 400_000usize; // 400 s = 800 τ_w
        let (mut s, mut s2, mut c1, mut prev) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..n {
            let x = w.force(k as f64 * 1e-3)[0];
            s += x;
            s2 += x * x;
            if k > 0 {
                c1 += x * prev;
            }
            prev = x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        let std = var.sqrt();
        // 800 correlation times → relative std error of σ̂ ≈ 1/√(2·400) ≈ 3.5 %; allow 4σ.
        assert!((std - 0.015).abs() < 0.15 * 0.015, "std {std}");
        assert!(mean.abs() < 0.004, "mean {mean}");
        let rho = (c1 / (n - 1) as f64 - mean * mean) / var;
        assert!((rho - (-1e-3f64 / 0.5).exp()).abs() < 1e-3, "rho {rho}");

        let seq = |seed| {
            let mut w = Wind::new(&cfg, seed);
            (0..50)
                .map(|k| w.force(k as f64 * 0.01))
                .collect::<Vec<_>>()
        };
        assert_eq!(seq(7), seq(7));
        assert_ne!(seq(7), seq(8));
        // Held between grid points, and the query pattern does not change the sequence.
        let mut a = Wind::new(&cfg, 9);
        let mut b = Wind::new(&cfg, 9);
        let x1 = a.force(0.0101);
        assert_eq!(x1, a.force(0.0109));
        for k in 0..=10 {
            b.force(k as f64 * 1e-3);
        }
        assert_eq!(b.force(0.0105), x1);
    }

    /// `WorldConfig` reads from RON with defaults for everything left out and rejects unknown names.
    #[test]
    fn world_config_from_ron() {
        let c: WorldConfig = ron::from_str(
            "(plant: (latency_ticks: 2, q0: [0.0, 0.0, 1.0, 0.5]), wind: (sigma_w: 0.0))",
        )
        .unwrap();
        assert_eq!(c.plant.latency_ticks, 2);
        assert_eq!(c.plant.q0, [0.0, 0.0, 1.0, 0.5]);
        assert_eq!(c.plant.gamma, model::GAMMA);
        assert_eq!(c.wind.gusts, default_gusts());
        assert_eq!(c.wind.sigma_w, 0.0);
        assert_eq!(WorldConfig::default().wind.sigma_w, 0.015);
        assert!(ron::from_str::<WorldConfig>("(plant: (mas: 1.0))").is_err());
        let w = BebopWorld::new(&c, 0.01, 0);
        assert_eq!(w.true_pose(), [0.0, 0.0, 1.0, 0.5]);
    }

    /// The world: deterministic per seed; latency delays the command by whole periods; calm world at rest stays.
    #[test]
    fn world_latency_and_determinism() {
        let mut cfg = WorldConfig {
            wind: WindConfig::calm(),
            ..WorldConfig::default()
        };
        let mut w = BebopWorld::new(&cfg, 0.01, 1);
        w.step(&[0.0; 4]);
        assert_eq!(w.true_pose(), [0.0; 4]);
        cfg.plant.latency_ticks = 3;
        let mut a = BebopWorld::new(&cfg, 0.01, 1);
        for _ in 0..3 {
            a.step(&[0.5, 0.0, 0.0, 0.0]);
            assert_eq!(a.true_vel(), [0.0; 4]);
        }
        a.step(&[0.5, 0.0, 0.0, 0.0]);
        assert!(a.true_vel()[0] > 0.0);

        let cfg = WorldConfig {
            plant: PlantConfig {
                pose_noise: 0.001,
                vel_noise: 0.01,
                ..PlantConfig::default()
            },
            ..WorldConfig::default()
        };
        let run = |seed| {
            let mut w = BebopWorld::new(&cfg, 0.01, seed);
            for _ in 0..100 {
                w.step(&[0.01, 0.02, 0.0, 0.0]);
            }
            (w.pose(), w.vel(), w.true_pose(), w.force())
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
