//! The world's integrator, `quad::model::rk4_step` (S1, S11.0 step 7), against closed-form solutions of the S1 plant
//! and its convergence order.
//!
//! With the yaw held (ν₄ = 0, ψ̇ = 0, d₄ = 0) the plant is linear with constant coefficients in the body frame:
//! `w = R(ψ)ᵀ q̇_xy` obeys `ẇ_j = γ_odd,j ν_j − γ_even,j w_j + ξ_j e_j(t)` for a force `d_xy = R(ψ) e(t)`, and z
//! does the same in the world frame. With only the yaw driven (ν = (0, 0, 0, ν₄), q̇_xy = 0) x, y stay at rest and
//! ψ obeys the same scalar law with γ8 < 0 (an anti-damped axis). Each axis is then `ẍ = a − c ẋ + b sin(ωt)`,
//! solved here by hand. A time-varying force checks that the disturbance is sampled at the stage times: RK4's
//! global error falls by 2⁴ = 16 when the step halves; sampling `d` at the wrong time drops the order to 1.

use ctrlgraph_blocks::quad::model::{self, rk4_step, rot, xi_diag, PlantParams, V4};

/// Closed form of `ẍ = a − c ẋ + b sin(ωt)`, `x(0) = x0`, `ẋ(0) = v0` (c ≠ 0, either sign): `(x(t), ẋ(t))`.
///
/// `ẋ = a/c + B(t) + C e^{−ct}` with the particular part `B = b (c sin ωt − ω cos ωt)/(c² + ω²)` and
/// `C = v0 − a/c + bω/(c² + ω²)`; `x` is its integral.
fn scalar(a: f64, c: f64, b: f64, w: f64, x0: f64, v0: f64, t: f64) -> (f64, f64) {
    let k = b / (c * c + w * w);
    let (s, co) = (w * t).sin_cos();
    let e = (-c * t).exp();
    let cc = v0 - a / c + k * w;
    let v = a / c + k * (c * s - w * co) + cc * e;
    let x = x0 + a / c * t + k * (c * (1.0 - co) / w - s) + cc * (1.0 - e) / c;
    (x, v)
}

/// A test case: command, initial state, force amplitudes (body frame for x, y) and the force frequency.
struct Case {
    nu: V4,
    q0: V4,
    /// Initial velocity in the body frame for x, y (world for z, ψ).
    w0: V4,
    b: V4,
    omega: f64,
}

impl Case {
    /// Yaw held at 0.7 rad, x, y, z commanded and forced (the rotation couples x and y in the world frame).
    fn translation() -> Case {
        Case {
            nu: V4::new(0.3, -0.2, 0.5, 0.0),
            q0: V4::new(0.1, -0.2, 0.3, 0.7),
            w0: V4::new(0.05, 0.2, -0.1, 0.0),
            b: V4::new(0.1, -0.05, 0.08, 0.0),
            omega: 2.0,
        }
    }

    /// Only the yaw axis moves, through γ7, γ8 < 0 and a forcing torque.
    fn yaw() -> Case {
        Case {
            nu: V4::new(0.0, 0.0, 0.0, 0.4),
            q0: V4::new(0.1, -0.2, 0.3, 0.2),
            w0: V4::new(0.0, 0.0, 0.0, -0.3),
            b: V4::new(0.0, 0.0, 0.0, 0.002),
            omega: 3.0,
        }
    }

    /// World-frame force at time `t`: `[R(ψ0) (b_x, b_y), b_z, b_ψ] sin(ωt)`.
    fn force(&self, t: f64) -> V4 {
        let r = rot(self.q0[3]);
        let mut body = self.b * (self.omega * t).sin();
        let xy = r.fixed_view::<2, 2>(0, 0) * body.fixed_rows::<2>(0);
        body[0] = xy[0];
        body[1] = xy[1];
        body
    }

    fn dq0(&self) -> V4 {
        rot(self.q0[3]) * self.w0
    }

    /// The exact `(q(t), q̇(t))`, axis by axis in the body frame, rotated back for x, y.
    fn exact(&self, t: f64) -> (V4, V4) {
        let g = model::GAMMA;
        let xi = xi_diag(model::MASS, model::IZ);
        let (mut p, mut v) = (V4::zeros(), V4::zeros());
        for j in 0..4 {
            let (x, dx) = scalar(
                g[2 * j] * self.nu[j],
                g[2 * j + 1],
                xi[j] * self.b[j],
                self.omega,
                0.0,
                self.w0[j],
                t,
            );
            p[j] = x;
            v[j] = dx;
        }
        let r = rot(self.q0[3]);
        (self.q0 + r * p, r * v)
    }
}

/// Largest error over q and q̇ at `t_end`, integrating with `n` steps of `stepper`.
fn global_error(
    case: &Case,
    t_end: f64,
    n: usize,
    stepper: impl Fn(&V4, &V4, &V4, f64, f64, &dyn Fn(f64) -> V4) -> (V4, V4),
) -> f64 {
    let h = t_end / n as f64;
    let (mut q, mut dq) = (case.q0, case.dq0());
    let force = |t: f64| case.force(t);
    for k in 0..n {
        (q, dq) = stepper(&q, &dq, &case.nu, k as f64 * h, h, &force);
    }
    let (qe, dqe) = case.exact(t_end);
    (q - qe).abs().max().max((dq - dqe).abs().max())
}

fn shipped(q: &V4, dq: &V4, nu: &V4, t: f64, h: f64, d: &dyn Fn(f64) -> V4) -> (V4, V4) {
    rk4_step(q, dq, nu, t, h, &PlantParams::default(), d)
}

/// Error ratios for steps 0.05, 0.025, 0.0125, 0.00625 s over 2 s (asymptotic range: errors 1e-7 to 1e-11, far
/// above rounding).
fn ratios(
    case: &Case,
    stepper: impl Fn(&V4, &V4, &V4, f64, f64, &dyn Fn(f64) -> V4) -> (V4, V4) + Copy,
) -> (Vec<f64>, Vec<f64>) {
    let errs: Vec<f64> = [40, 80, 160, 320]
        .iter()
        .map(|&n| global_error(case, 2.0, n, stepper))
        .collect();
    let r = errs.windows(2).map(|w| w[0] / w[1]).collect();
    (errs, r)
}

#[test]
fn closed_form_solver_satisfies_its_equation() {
    // The reference itself: x(0), ẋ(0) and ẍ = a − cẋ + b sin ωt by central differences (c of both signs).
    for &(a, c, b, w) in &[(1.3, 3.1, 0.4, 2.0), (2.3, -0.398, 0.25, 3.0)] {
        let (x0, v0) = scalar(a, c, b, w, 0.2, -0.7, 0.0);
        assert!((x0 - 0.2).abs() < 1e-15 && (v0 + 0.7).abs() < 1e-15);
        let (t, e) = (1.1, 1e-4);
        let (xp, vp) = scalar(a, c, b, w, 0.2, -0.7, t + e);
        let (xm, vm) = scalar(a, c, b, w, 0.2, -0.7, t - e);
        let (_, v) = scalar(a, c, b, w, 0.2, -0.7, t);
        assert!(((xp - xm) / (2.0 * e) - v).abs() < 1e-7);
        let acc = (vp - vm) / (2.0 * e);
        assert!((acc - (a - c * v + b * (w * t).sin())).abs() < 1e-7);
    }
}

#[test]
fn rk4_matches_the_closed_form_at_the_shipped_step() {
    // 1 ms (S1: 10 sub-steps of the 10 ms period) over 2 s: RK4's error is ~C h⁴, far below a micrometre.
    for case in [Case::translation(), Case::yaw()] {
        let e = global_error(&case, 2.0, 2000, shipped);
        assert!(e < 1e-11, "global error {e:e} at h = 1 ms");
    }
}

#[test]
fn rk4_is_fourth_order() {
    for (name, case) in [("translation", Case::translation()), ("yaw", Case::yaw())] {
        let (errs, r) = ratios(&case, shipped);
        eprintln!("{name}: errors {errs:?}, ratios {r:?}");
        for q in &r {
            assert!(
                (13.0..19.0).contains(q),
                "{name}: error ratio {q:.2} when h halves (want ≈ 16); errors {errs:?}"
            );
        }
    }
}

/// The check above fails on a wrong integrator: the same RK4 with the disturbance sampled at the step's start
/// (a plausible slip) converges only at first order, ratio ≈ 2.
#[test]
fn the_order_check_rejects_a_stage_time_slip() {
    let p = PlantParams::default();
    let slipped = |q: &V4, dq: &V4, nu: &V4, t: f64, h: f64, d: &dyn Fn(f64) -> V4| {
        let d0 = d(t);
        rk4_step(q, dq, nu, t, h, &p, |_| d0)
    };
    let (errs, r) = ratios(&Case::translation(), slipped);
    assert!(
        r.iter().all(|q| !(13.0..19.0).contains(q)),
        "a first-order slip passed the order check: ratios {r:?}, errors {errs:?}"
    );
}
