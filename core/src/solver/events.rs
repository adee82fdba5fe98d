//! Zero crossings: the surfaces at the two ends of a step, the test for a sign change, and the bisection that
//! brackets the first crossing to [`EVENT_TOL`] and steps onto it and across.

use super::{Fault, Integrator, Method, OdeSystem, Step, EVENT_TOL};
use crate::fault::{FaultKind, MAX_EVENTS_PER_TICK};

impl Integrator {
    /// Evaluates the surfaces at the stage the model holds, into `g1` (`candidate`) or `g0`.
    pub(super) fn surfaces(&mut self, sys: &mut impl OdeSystem, t: f64, candidate: bool) {
        let g = if candidate {
            &mut self.g1
        } else {
            &mut self.g0
        };
        sys.surfaces(t, g);
    }

    pub(super) fn crossed(&self) -> bool {
        self.first_crossed().is_some()
    }

    /// The first surface whose sign changed between `g0` and `g1`.
    fn first_crossed(&self) -> Option<usize> {
        self.g0
            .iter()
            .zip(&self.g1)
            .position(|(&a, &b)| (a < 0.0 && b >= 0.0) || (a > 0.0 && b <= 0.0))
    }

    /// A surface changed sign inside `[t, t + h]`: brackets the first crossing by bisection, steps to its left
    /// end and then across it. Returns the time reached (the right end).
    pub(super) fn locate(&mut self, sys: &mut impl OdeSystem, t: f64, h: f64) -> Step<f64> {
        // Each crossing moves time on by at most the tolerance: a sliding surface would never end the tick.
        if self.tick_events >= MAX_EVENTS_PER_TICK {
            return Err(Fault {
                kind: FaultKind::Chattering,
                state: self.first_crossed().unwrap_or(0),
                value: MAX_EVENTS_PER_TICK as f64,
                t,
            });
        }
        self.tick_events += 1;
        self.stats.events += 1;
        let tol = EVENT_TOL * t.abs().max(1.0);
        let (mut lo, mut hi) = (0.0, h);
        while hi - lo > tol {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            self.trial_with_surfaces(sys, t, mid)?;
            if self.crossed() {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        // Step to the left end (the old mode throughout), then over the crossing (a step of at most `tol`).
        let mut tn = t;
        if lo > 0.0 {
            match self.method {
                // A fixed step is at most a sub-step long: one step of it to the left end.
                Method::Rk4 { .. } => {
                    self.trial(sys, t, lo)?;
                    self.project(sys, t + lo);
                    std::mem::swap(&mut self.x, &mut self.xn);
                    self.stats.steps += 1;
                }
                // The adaptive step that crossed may be long: reach the left end under error control (a crossing
                // found earlier on the way is located there; each nested interval is shorter).
                Method::Dopri5 { .. } => self.span(sys, t, t + lo)?,
            }
            tn = t + lo;
            self.f(sys, tn, 0, false)?;
        }
        let across = (t + hi) - tn;
        self.trial(sys, tn, across)?;
        self.project(sys, t + hi);
        std::mem::swap(&mut self.x, &mut self.xn);
        self.stats.steps += 1;
        Ok(t + hi)
    }

    /// A trial step of size `h` from `(t, x)`, then the surfaces at its end into `g1`.
    fn trial_with_surfaces(&mut self, sys: &mut impl OdeSystem, t: f64, h: f64) -> Step {
        self.trial(sys, t, h)?;
        if let Method::Rk4 { .. } = self.method {
            sys.stage(t + h, &self.xn);
        }
        self.surfaces(sys, t + h, true);
        Ok(())
    }
}
