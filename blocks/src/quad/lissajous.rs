//! `Lissajous`: a desired trajectory with one sine per axis, `qᵈ_k = c_k + a_k sin(ω_k t + φ_k)`, with its analytic
//! velocity and acceleration: the figure-eight (ω_y = 2ω_x) and the circle (equal ω, φ_x = π/2) are special cases.
//! Same ports as `CircleTrajectory`, so it replaces it in any diagram (`--set 'traj=Lissajous(…)'`): generalisation
//! tests fly a controller, or a trained reference network, on a path it was not tuned on.

use super::trajectory;
use crate::validate::{at_least_one, finish, finite, fixed};
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Tick};

ctrlgraph_core::params! {
    /// Parameters of `Lissajous`.
    pub struct LissajousParams {
        /// Amplitudes [a_x, a_y, a_z] in m (default: a figure-eight 0.8 m wide and 0.4 m deep).
        amplitude: Vec<f64> = vec![0.4, 0.2, 0.0],
        /// Angular rates [ω_x, ω_y, ω_z] in rad/s (ω_y = 2ω_x: a figure-eight; a lap takes 2π/ω_x).
        omega: Vec<f64> = vec![0.4, 0.8, 0.0],
        /// Phases [φ_x, φ_y, φ_z] in rad.
        phase: Vec<f64> = vec![0.0, 0.0, 0.0],
        /// Centre [x, y, z] in m.
        center: Vec<f64> = vec![0.0, 0.0, 0.0],
        /// Constant desired yaw ψᵈ in rad.
        yaw: f64 = 0.0,
        /// Hold the reference for this many base ticks (as `CircleTrajectory`'s `hold_steps`).
        hold_steps: u64 = 1,
    }
}

/// The curve; outputs the (possibly held) reference and the analytic reference at `tick.t`.
#[derive(Clone, Debug)]
pub struct Lissajous {
    a: [f64; 3],
    w: [f64; 3],
    phi: [f64; 3],
    c: [f64; 3],
    yaw: f64,
    hold: u64,
    base_period: f64,
}

impl Lissajous {
    /// Builds the block; `base_period` converts held tick indices back to time.
    pub fn new(p: &LissajousParams, base_period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let a: [f64; 3] = fixed("amplitude", &p.amplitude, &mut errs);
        let w: [f64; 3] = fixed("omega", &p.omega, &mut errs);
        let phi: [f64; 3] = fixed("phase", &p.phase, &mut errs);
        let c: [f64; 3] = fixed("center", &p.center, &mut errs);
        for (name, v) in [
            ("amplitude", a),
            ("omega", w),
            ("phase", phi),
            ("center", c),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                errs.push(ParamError::new(
                    name,
                    format!("`{name}` must be finite numbers, got {v:?}"),
                ));
            }
        }
        finite("yaw", p.yaw, &mut errs);
        at_least_one("hold_steps", p.hold_steps, Some("1 = no hold"), &mut errs);
        finish(errs, || Lissajous {
            a,
            w,
            phi,
            c,
            yaw: p.yaw,
            hold: p.hold_steps,
            base_period,
        })
    }

    /// `(qᵈ, q̇ᵈ, q̈ᵈ)` at time `t`, analytic.
    pub fn eval(&self, t: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
        let (mut q, mut dq, mut ddq) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        for k in 0..3 {
            let (s, co) = (self.w[k] * t + self.phi[k]).sin_cos();
            q[k] = self.c[k] + self.a[k] * s;
            dq[k] = self.a[k] * self.w[k] * co;
            ddq[k] = -self.a[k] * self.w[k] * self.w[k] * s;
        }
        q[3] = self.yaw;
        (q, dq, ddq)
    }
}

impl Block for Lissajous {
    fn spec(&self) -> BlockSpec {
        trajectory::spec()
    }

    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        trajectory::write(tick, self.hold, self.base_period, y, |t| {
            let (q, dq, ddq) = self.eval(t);
            [q, dq, ddq]
        });
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Lissajous`.
pub fn register(r: &mut Registry) {
    r.register::<LissajousParams, Lissajous, _>(
        "Lissajous",
        "quad",
        "Desired path with one sine per axis: qᵈ_k = centre_k + amplitude_k·sin(omega_k·t + phase_k) for x, y, z, \
         ψᵈ = yaw, with analytic q̇ᵈ and q̈ᵈ; the default is a figure-eight (ω_y = 2ω_x), a circle is equal omegas \
         with phase [π/2, 0, 0]. Same ports as `CircleTrajectory` (replace it with `--set 'traj=Lissajous(…)'`); \
         optionally held for `hold_steps` base ticks. `qd_exact` is never held.",
        "",
        |p, ctx| Lissajous::new(&p, ctx.base_period),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quad::model::Circle;

    /// The declared defaults (a figure-eight).
    fn defaults() -> LissajousParams {
        LissajousParams {
            amplitude: vec![0.4, 0.2, 0.0],
            omega: vec![0.4, 0.8, 0.0],
            phase: vec![0.0; 3],
            center: vec![0.0; 3],
            yaw: 0.0,
            hold_steps: 1,
        }
    }

    fn block(p: LissajousParams) -> Lissajous {
        Lissajous::new(&p, 0.01).unwrap()
    }

    #[test]
    fn derivatives_match_central_differences() {
        let b = block(LissajousParams {
            phase: vec![0.3, -1.1, 0.7],
            amplitude: vec![0.4, 0.2, 0.1],
            omega: vec![0.4, 0.8, 1.3],
            ..defaults()
        });
        let h = 1e-5;
        for &t in &[0.0, 0.37, 5.2, 31.0] {
            let (q, dq, ddq) = b.eval(t);
            let (qp, dqp, _) = b.eval(t + h);
            let (qm, dqm, _) = b.eval(t - h);
            for k in 0..3 {
                assert!(
                    ((qp[k] - qm[k]) / (2.0 * h) - dq[k]).abs() < 1e-9,
                    "dq[{k}] at {t}"
                );
                assert!(
                    ((dqp[k] - dqm[k]) / (2.0 * h) - ddq[k]).abs() < 1e-9,
                    "ddq[{k}] at {t}"
                );
            }
            assert_eq!(q[3], 0.0);
        }
    }

    #[test]
    fn figure_eight_and_circle_are_special_cases() {
        // Default: x = a sin θ, y = (a/2) sin 2θ = a sin θ cos θ (a = 0.4 m, θ = 0.4t), so y² = x²(1 − x²/a²): the
        // lemniscate of Gerono, crossing itself at the origin twice per lap.
        let b = block(defaults());
        for i in 0..200 {
            let t = i as f64 * 0.0785;
            let (q, _, _) = b.eval(t);
            let (x, y) = (q[0], q[1]);
            assert!(
                (y * y - x * x * (1.0 - x * x / 0.16)).abs() < 1e-12,
                "t = {t}"
            );
        }
        // The S8 circle: amplitude [r, r, z_ratio·r], equal omegas, phase [π/2, 0, 0].
        let c = Circle::default();
        let (r, w) = (c.radius, c.omega);
        let b = block(LissajousParams {
            amplitude: vec![r, r, c.z_ratio * r],
            omega: vec![w, w, w],
            phase: vec![std::f64::consts::FRAC_PI_2, 0.0, 0.0],
            ..defaults()
        });
        for i in 0..100 {
            let t = i as f64 * 0.251;
            let (q, dq, ddq) = b.eval(t);
            let (qc, dqc, ddqc) = c.eval(t);
            for k in 0..4 {
                assert!((q[k] - qc[k]).abs() < 1e-14);
                assert!((dq[k] - dqc[k]).abs() < 1e-14);
                assert!((ddq[k] - ddqc[k]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = Lissajous::new(
            &LissajousParams {
                omega: vec![0.4],
                yaw: f64::NAN,
                phase: vec![0.0, f64::INFINITY, 0.0],
                ..defaults()
            },
            0.01,
        )
        .unwrap_err();
        let msgs: Vec<&str> = e.iter().map(|e| e.message.as_str()).collect();
        assert!(
            msgs.contains(&"`omega` must have 3 entries, got 1"),
            "{msgs:?}"
        );
        assert!(msgs.iter().any(|m| m.contains("yaw")), "{msgs:?}");
        assert!(
            msgs.iter().any(|m| m.starts_with("`phase` must be finite")),
            "{msgs:?}"
        );
    }
}
