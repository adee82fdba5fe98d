//! Dormand–Prince 5(4) with SciPy's `RK45` error control: the tableau, the trial step, the step-size controller,
//! the initial step and the step-underflow fault.

use super::{deriv, Fault, Integrator, OdeSystem, Step};
use crate::fault::{FaultKind, MAX_STEPS_PER_TICK};

const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
const ERROR_EXPONENT: f64 = -1.0 / 5.0;

/// Dormand–Prince 5(4) tableau (as SciPy's `RK45`).
const DP_C: [f64; 6] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];
const DP_A: [[f64; 5]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
];
const DP_B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
const DP_E: [f64; 7] = [
    -71.0 / 57600.0,
    0.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
];

impl Integrator {
    /// A Dopri5 step from `t` (k1 known) towards `b` that meets the tolerance, leaving the candidate in `xn`:
    /// `(h, lands_on_b)`. SciPy's `RK45` controller: safety 0.9, factor in [0.2, 10], no growth after a rejection.
    pub(super) fn dopri_accept(
        &mut self,
        sys: &mut impl OdeSystem,
        t: f64,
        b: f64,
        rtol: f64,
        atol: f64,
        max_step: f64,
    ) -> Step<(f64, bool)> {
        if self.h == 0.0 {
            self.h = self.initial_step(sys, t, b, rtol, atol, max_step)?;
        }
        let proposal = self.h.min(max_step);
        let mut h = proposal;
        let mut rejected = false;
        loop {
            let min_step = 10.0 * (next_up(t) - t);
            if h < min_step {
                return Err(self.underflow(t, h, rtol, atol));
            }
            // A stiff model would shrink the step far below the tick and grind on for minutes: a budget per tick.
            if self.tick_steps >= MAX_STEPS_PER_TICK {
                return Err(Fault {
                    kind: FaultKind::StepBudget,
                    state: self.worst_error(h, rtol, atol),
                    value: MAX_STEPS_PER_TICK as f64,
                    t,
                });
            }
            self.tick_steps += 1;
            // Stretch by a hair rather than leave a sliver of a step before the tick.
            let last = t + h * (1.0 + 1e-8) >= b;
            if last {
                h = b - t;
            }
            self.dopri5_trial(sys, t, h)?;
            // A step across a switching surface goes to `locate` before the error test, which the jump would
            // fail however short the step.
            if !self.g0.is_empty() {
                self.surfaces(sys, t + h, true);
                if self.crossed() {
                    return Ok((h, last));
                }
            }
            let norm = self.error_norm(h, rtol, atol);
            if norm < 1.0 {
                let mut factor = if norm == 0.0 {
                    MAX_FACTOR
                } else {
                    MAX_FACTOR.min(SAFETY * norm.powf(ERROR_EXPONENT))
                };
                if rejected {
                    factor = factor.min(1.0);
                }
                // A step shortened to land on the tick says nothing against the longer proposal.
                self.h = if last && !rejected {
                    (h * factor).max(proposal)
                } else {
                    h * factor
                };
                return Ok((h, last));
            }
            h *= MIN_FACTOR.max(SAFETY * norm.powf(ERROR_EXPONENT));
            self.stats.rejected += 1;
            rejected = true;
        }
    }

    /// SciPy's `select_initial_step` (Hairer, Nørsett & Wanner II.4) for order 4.
    fn initial_step(
        &mut self,
        sys: &mut impl OdeSystem,
        t: f64,
        b: f64,
        rtol: f64,
        atol: f64,
        max_step: f64,
    ) -> Step<f64> {
        let n = self.x.len() as f64;
        let (mut d0, mut d1) = (0.0, 0.0);
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs() * rtol;
            d0 += (self.x[i] / sc).powi(2);
            d1 += (self.k[0][i] / sc).powi(2);
        }
        let (d0, d1) = ((d0 / n).sqrt(), (d1 / n).sqrt());
        let interval = b - t;
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(interval);
        for i in 0..self.x.len() {
            self.xs[i] = self.x[i] + h0 * self.k[0][i];
        }
        let (k, rest) = self.k.split_at_mut(1);
        deriv(sys, t + h0, &self.xs, &mut rest[0], &mut self.stats)?;
        let mut d2 = 0.0;
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs() * rtol;
            d2 += ((rest[0][i] - k[0][i]) / sc).powi(2);
        }
        let d2 = (d2 / n).sqrt() / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / 5.0)
        };
        Ok((100.0 * h0).min(h1).min(interval).min(max_step))
    }

    /// One Dopri5 step of `h` from `(t, x)` with k1 known: the candidate into `xn` and k7 = f(t + h, xn), the
    /// model holding that stage.
    // Index loops: each element combines the same index of several stage vectors.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn dopri5_trial(&mut self, sys: &mut impl OdeSystem, t: f64, h: f64) -> Step {
        let n = self.x.len();
        for s in 1..6 {
            for i in 0..n {
                let mut acc = 0.0;
                for (j, a) in DP_A[s].iter().enumerate().take(s) {
                    acc += a * self.k[j][i];
                }
                self.xs[i] = self.x[i] + h * acc;
            }
            self.f(sys, t + DP_C[s] * h, s, true)?;
        }
        for i in 0..n {
            let mut acc = 0.0;
            for (j, bj) in DP_B.iter().enumerate() {
                acc += bj * self.k[j][i];
            }
            self.xn[i] = self.x[i] + h * acc;
        }
        deriv(sys, t + h, &self.xn, &mut self.k[6], &mut self.stats)
    }

    /// RMS of the Dopri5 error estimate scaled by `atol + rtol·max(|x|, |x_new|)`.
    fn error_norm(&self, h: f64, rtol: f64, atol: f64) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs().max(self.xn[i].abs()) * rtol;
            sum += (self.error(i, h) / sc).powi(2);
        }
        (sum / self.x.len() as f64).sqrt()
    }

    fn error(&self, i: usize, h: f64) -> f64 {
        let mut e = 0.0;
        for (j, ej) in DP_E.iter().enumerate() {
            e += ej * self.k[j][i];
        }
        e * h
    }

    /// A step-size underflow, naming the state with the largest scaled error.
    fn underflow(&self, t: f64, h: f64, rtol: f64, atol: f64) -> Fault {
        Fault {
            kind: FaultKind::StepUnderflow,
            state: self.worst_error(h, rtol, atol),
            value: h,
            t,
        }
    }

    /// The state with the largest scaled error estimate of the last trial step.
    fn worst_error(&self, h: f64, rtol: f64, atol: f64) -> usize {
        let mut worst = (0, -1.0);
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs().max(self.xn[i].abs()) * rtol;
            let e = (self.error(i, h) / sc).abs();
            if e > worst.1 || e.is_nan() {
                worst = (i, e);
            }
        }
        worst.0
    }
}

/// The next float above `t` (for SciPy's smallest step, 10 ulp).
fn next_up(t: f64) -> f64 {
    if t.is_nan() || t == f64::INFINITY {
        return t;
    }
    let bits = t.to_bits();
    if t == 0.0 {
        f64::from_bits(1)
    } else if t > 0.0 {
        f64::from_bits(bits + 1)
    } else {
        f64::from_bits(bits - 1)
    }
}
