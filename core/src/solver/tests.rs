//! The integrators on plain ODEs with known solutions, no plan involved.

use super::*;

/// `dx = a x` (each state its own rate), optionally a surface `x[0] − level`, recording every stage time.
struct Linear {
    rate: Vec<f64>,
    x: Vec<f64>,
    stage_x: Vec<f64>,
    level: Option<f64>,
    stages: Vec<f64>,
    /// Derivative of this state becomes NaN after this time.
    nan_after: Option<(usize, f64)>,
}

impl Linear {
    fn new(rate: &[f64], x0: &[f64]) -> Linear {
        Linear {
            rate: rate.to_vec(),
            x: x0.to_vec(),
            stage_x: x0.to_vec(),
            level: None,
            stages: vec![],
            nan_after: None,
        }
    }
}

impl OdeSystem for Linear {
    fn gather(&mut self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn scatter(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    fn stage(&mut self, t: f64, x: &[f64]) {
        self.stage_x.copy_from_slice(x);
        self.stages.push(t);
    }
    fn derivatives(&mut self, t: f64, dx: &mut [f64]) -> Result<(), usize> {
        for (i, d) in dx.iter_mut().enumerate() {
            *d = self.rate[i] * self.stage_x[i];
            if self.nan_after.is_some_and(|(k, t0)| k == i && t > t0) {
                *d = f64::NAN;
            }
            if !d.is_finite() {
                return Err(i);
            }
        }
        Ok(())
    }
    fn surfaces(&mut self, _: f64, g: &mut [f64]) {
        if let Some(l) = self.level {
            g[0] = self.stage_x[0] - l;
        }
    }
    fn project(&mut self, _: f64, _: &mut [f64]) {}
}

#[test]
fn rk4_has_its_fourth_order_amplification() {
    let h = 0.1;
    let mut sys = Linear::new(&[-1.0], &[1.0]);
    let mut s = Integrator::new(Method::rk4(1.0, h), 1, 0);
    s.advance(&mut sys, 0.0, 1.0).unwrap();
    let expected = rk4_amp(h).powi(10);
    assert!(
        (sys.x[0] - expected).abs() < 1e-15,
        "{} vs {expected}",
        sys.x[0]
    );
    // RK4's global error at h = 0.1 is about 3e-7 here, not zero: the test sees the method, not exp.
    assert!((sys.x[0] - (-1.0f64).exp()).abs() > 1e-7);
    assert_eq!(s.stats().steps, 10);
    assert_eq!(s.stats().evals, 40);
}

#[test]
fn rk4_substeps_round_down_at_exact_multiples() {
    assert_eq!(
        Method::rk4(0.01, 0.001),
        Method::Rk4 {
            substeps: 10,
            h: 0.001
        }
    );
    match Method::rk4(0.01, 0.003) {
        Method::Rk4 { substeps, .. } => assert_eq!(substeps, 4),
        m => panic!("{m:?}"),
    }
}

#[test]
fn dopri5_meets_its_tolerance_on_exponentials() {
    let mut sys = Linear::new(&[-1.0, 2.0], &[1.0, 0.5]);
    let m = Method::Dopri5 {
        rtol: 1e-10,
        atol: 1e-12,
        max_step: f64::INFINITY,
    };
    let mut s = Integrator::new(m, 2, 0);
    s.advance(&mut sys, 0.0, 1.0).unwrap();
    let e0 = (sys.x[0] - (-1.0f64).exp()).abs();
    let e1 = (sys.x[1] - 0.5 * 2.0f64.exp()).abs() / (0.5 * 2.0f64.exp());
    assert!(e0 < 1e-9 && e1 < 1e-9, "errors {e0:e} {e1:e}");
    assert!(s.stats().steps > 5, "{:?}", s.stats());
    // Seven stages per step, FSAL: six new evaluations per accepted or rejected step, plus the start.
    let st = s.stats();
    assert_eq!(st.evals, 6 * (st.steps + st.rejected) + 2);
}

/// One RK4 step of `τ` on `dx = −x`, as a factor.
fn rk4_amp(tau: f64) -> f64 {
    1.0 - tau + tau * tau / 2.0 - tau.powi(3) / 6.0 + tau.powi(4) / 24.0
}

/// The stage time nearest `t`.
fn nearest(stages: &[f64], t: f64) -> f64 {
    stages
        .iter()
        .map(|s| (s - t).abs())
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_crossing_is_located_to_the_event_tolerance() {
    // x = e^{-t} crosses 0.5 at ln 2; RK4 in steps of 0.1 crosses where its own step from t = 0.6 does, found
    // here by bisection on the step's polynomial; Dopri5 at rtol 1e-12 at ln 2 itself.
    let x6 = rk4_amp(0.1).powi(6);
    let (mut lo, mut hi) = (0.0, 0.1);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if x6 * rk4_amp(mid) > 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rk4_star = 0.6 + lo;
    let dopri = Method::Dopri5 {
        rtol: 1e-12,
        atol: 1e-14,
        max_step: f64::INFINITY,
    };
    for (m, t_star, tol) in [
        (Method::rk4(1.0, 0.1), rk4_star, 4.0 * EVENT_TOL),
        (dopri, 2.0f64.ln(), 1e-10),
    ] {
        let mut sys = Linear::new(&[-1.0], &[1.0]);
        sys.level = Some(0.5);
        let mut s = Integrator::new(m, 1, 1);
        s.advance(&mut sys, 0.0, 1.0).unwrap();
        assert_eq!(s.stats().events, 1, "{m:?}");
        let d = nearest(&sys.stages, t_star);
        assert!(d <= tol, "{m:?}: nearest stage {d:e} from the crossing");
        // Without the surface no stage lands there.
        let mut plain = Linear::new(&[-1.0], &[1.0]);
        Integrator::new(m, 1, 0)
            .advance(&mut plain, 0.0, 1.0)
            .unwrap();
        assert!(nearest(&plain.stages, t_star) > 1e-6, "{m:?}");
    }
}

#[test]
fn a_non_finite_derivative_is_a_fault_naming_the_state() {
    let mut sys = Linear::new(&[-1.0, -1.0], &[1.0, 1.0]);
    sys.nan_after = Some((1, 0.5));
    let mut s = Integrator::new(Method::rk4(1.0, 0.1), 2, 0);
    let f = s.advance(&mut sys, 0.0, 1.0).unwrap_err();
    assert_eq!(f.kind, FaultKind::Derivative);
    assert_eq!(f.state, 1);
    assert!(f.value.is_nan());
    assert!(f.t > 0.5 && f.t <= 0.6, "{}", f.t);
    // The model holds the last accepted state: five steps of 0.1.
    assert!(
        (sys.x[0] - rk4_amp(0.1).powi(5)).abs() < 1e-15,
        "{}",
        sys.x[0]
    );
}

/// `dx = −sign(x)` with the surface `x`: the solution reaches 0 and slides along it.
struct Sliding {
    x: f64,
    stage_x: f64,
}

impl OdeSystem for Sliding {
    fn gather(&mut self, x: &mut [f64]) {
        x[0] = self.x;
    }
    fn scatter(&mut self, x: &[f64]) {
        self.x = x[0];
    }
    fn stage(&mut self, _: f64, x: &[f64]) {
        self.stage_x = x[0];
    }
    fn derivatives(&mut self, _: f64, dx: &mut [f64]) -> Result<(), usize> {
        dx[0] = if self.stage_x >= 0.0 { -1.0 } else { 1.0 };
        Ok(())
    }
    fn surfaces(&mut self, _: f64, g: &mut [f64]) {
        g[0] = self.stage_x;
    }
    fn project(&mut self, _: f64, _: &mut [f64]) {}
}

#[test]
fn a_sliding_surface_stops_at_the_event_budget() {
    // Dopri5 steps onto the surface and across it, again and again, each time by at most the event tolerance.
    let m = Method::Dopri5 {
        rtol: 1e-6,
        atol: 1e-9,
        max_step: f64::INFINITY,
    };
    let mut sys = Sliding {
        x: 0.001,
        stage_x: 0.001,
    };
    let mut s = Integrator::new(m, 1, 1);
    let f = s.advance(&mut sys, 0.0, 0.01).unwrap_err();
    assert_eq!(f.kind, FaultKind::Chattering);
    assert_eq!(f.state, 0);
    assert_eq!(s.stats().events, crate::fault::MAX_EVENTS_PER_TICK);
    assert!((f.t - 0.001).abs() < 1e-6, "{}", f.t);
    // RK4's fixed sub-steps average the switch inside a step instead: the tick ends, x stays near the surface.
    let mut sys = Sliding {
        x: 0.001,
        stage_x: 0.001,
    };
    let mut s = Integrator::new(Method::rk4(0.01, 0.001), 1, 1);
    s.advance(&mut sys, 0.0, 0.01).unwrap();
    assert!(sys.x.abs() <= 0.001, "{}", sys.x);
}

#[test]
fn a_stiff_decay_stops_at_the_step_budget() {
    let mut sys = Linear::new(&[-1e9], &[1.0]);
    let m = Method::Dopri5 {
        rtol: 1e-6,
        atol: 1e-9,
        max_step: f64::INFINITY,
    };
    let mut s = Integrator::new(m, 1, 0);
    let f = s.advance(&mut sys, 0.0, 0.01).unwrap_err();
    assert_eq!(f.kind, FaultKind::StepBudget);
    assert_eq!(f.state, 0);
    let st = s.stats();
    assert_eq!(st.steps + st.rejected, crate::fault::MAX_STEPS_PER_TICK);
    // The budget is per tick: the same system over a tenth of a microsecond (a few hundred steps) integrates.
    let mut sys = Linear::new(&[-1e9], &[1.0]);
    let mut s = Integrator::new(m, 1, 0);
    s.advance(&mut sys, 0.0, 1e-7).unwrap();
    assert!((sys.x[0] - (-100.0f64).exp()).abs() < 1e-9, "{}", sys.x[0]);
}
