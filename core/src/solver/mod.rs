//! Continuous time, as numerics: the integrators that advance a vector of continuous states over one base period,
//! landing exactly on its end. They know nothing of diagrams or plans: the model is an [`OdeSystem`] (the
//! executor's view of a plan's continuous part, `exec::system`), so each method is tested on plain ODEs too.
//!
//! A tick is a major step: the output phase and the discrete updates run as in a discrete diagram; then
//! [`Integrator::advance`] integrates all continuous states together from `t_k` to `t_{k+1}`. At every stage (a
//! minor step) it hands the stage's state to the system, which re-evaluates the blocks that depend on it.
//!
//! Two methods, one file each: fixed RK4 sub-steps (`rk4.rs`) and Dormand–Prince 5(4) with SciPy's `RK45` error
//! control (`dopri5.rs`). With surfaces, a sign change inside a step is bracketed by bisection to [`EVENT_TOL`] and
//! the solver steps to the left end, then across (`events.rs`), so a step edge or a limit lands on its time instead
//! of being smeared over a step. Nothing here allocates per tick.

mod dopri5;
mod events;
mod rk4;

use crate::fault::FaultKind;

/// Most RK4 sub-steps per base tick a diagram may ask for (`period / step`), checked at load: more would spend
/// minutes on one tick.
pub const MAX_RK4_SUBSTEPS: u32 = 100_000;

/// Width, in s relative to max(1, |t|), to which a zero crossing is bracketed.
pub const EVENT_TOL: f64 = 1e-12;

/// The model a solver integrates: `dx = f(t, x)` over `n` states, with `ng` switching surfaces `g(t, x)` and an
/// optional projection of the state onto its admissible set (a limited integrator's bounds).
///
/// The solver calls [`OdeSystem::stage`] before every [`OdeSystem::derivatives`] and, where a method does not
/// evaluate the derivatives at a point it needs the surfaces of, before [`OdeSystem::surfaces`] too; so both read
/// the stage last written.
pub trait OdeSystem {
    /// Reads the model's current state into `x` (a discrete update may have reset it since the last step).
    fn gather(&mut self, x: &mut [f64]);
    /// Writes `x` into the model.
    fn scatter(&mut self, x: &[f64]);
    /// Writes the stage state `x` and re-evaluates, at `t`, everything the derivatives and surfaces read.
    fn stage(&mut self, t: f64, x: &[f64]);
    /// `dx = f(t, x)` at the stage last written. `Err(i)`: element `i` is not finite (the rest may be unwritten).
    fn derivatives(&mut self, t: f64, dx: &mut [f64]) -> Result<(), usize>;
    /// The surfaces at the stage last evaluated, into `g`.
    fn surfaces(&mut self, t: f64, g: &mut [f64]);
    /// Projects a candidate state at time `t` in place (a no-op for most models).
    fn project(&mut self, t: f64, x: &mut [f64]);
}

/// Counters of the integration so far (since the plan was built or reset).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected Dopri5 steps.
    pub rejected: u64,
    /// Evaluations of the derivatives (stages).
    pub evals: u64,
    /// Zero crossings located.
    pub events: u64,
}

/// A method with its settings, as checked at load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// `substeps` equal RK4 steps of `h` per period.
    Rk4 {
        /// Sub-steps per base period.
        substeps: u32,
        /// Their length, period / substeps.
        h: f64,
    },
    /// Adaptive Dormand–Prince 5(4).
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
        /// Largest step.
        max_step: f64,
    },
}

impl Method {
    /// RK4 in ⌈period / step⌉ equal sub-steps; the tolerance keeps period = 10 × step at 10, not 11, after
    /// rounding.
    pub fn rk4(period: f64, step: f64) -> Method {
        let n = ((period / step) * (1.0 - 1e-12)).ceil().max(1.0);
        let substeps = if n > u32::MAX as f64 {
            u32::MAX
        } else {
            n as u32
        };
        Method::Rk4 {
            substeps,
            h: period / substeps as f64,
        }
    }

    /// `rk4` or `dopri5`.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5 { .. } => "dopri5",
        }
    }
}

/// Why an integration stopped: which state (a surface, for [`FaultKind::Chattering`]), the value found (NaN or
/// ±inf; the step size for an underflow; the count for a budget), when.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    /// [`FaultKind::Derivative`] or [`FaultKind::StepUnderflow`].
    pub kind: FaultKind,
    /// Index of the state (the non-finite derivative, or the largest error estimate), or of the surface.
    pub state: usize,
    /// The value, or the step size.
    pub value: f64,
    /// Time of the stage or step.
    pub t: f64,
}

/// An integrator's working memory: the state, the stage vectors, the surfaces and the step proposal.
#[derive(Clone, Debug)]
pub struct Integrator {
    method: Method,
    /// State, stage state, candidate state, and the seven stage derivatives.
    x: Vec<f64>,
    xs: Vec<f64>,
    xn: Vec<f64>,
    k: [Vec<f64>; 7],
    /// Surfaces at the start of the step, and at a candidate.
    g0: Vec<f64>,
    g1: Vec<f64>,
    /// Dopri5's step proposal (0: not chosen yet).
    h: f64,
    stats: SolverStats,
    /// Dopri5 trial steps and located crossings in the tick being integrated, against the per-tick budgets.
    tick_steps: u64,
    tick_events: u64,
}

/// Ok, or the fault that stopped the step (recorded by the caller).
type Step<T = ()> = Result<T, Fault>;

impl Integrator {
    /// An integrator of `n` states with `ng` tracked surfaces (0: events off).
    pub fn new(method: Method, n: usize, ng: usize) -> Integrator {
        Integrator {
            method,
            x: vec![0.0; n],
            xs: vec![0.0; n],
            xn: vec![0.0; n],
            k: std::array::from_fn(|_| vec![0.0; n]),
            g0: vec![0.0; ng],
            g1: vec![0.0; ng],
            h: 0.0,
            stats: SolverStats::default(),
            tick_steps: 0,
            tick_events: 0,
        }
    }

    /// The method and its settings.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Restarts the counters and the step proposal (the model restores its own state).
    pub fn reset(&mut self) {
        self.h = 0.0;
        self.stats = SolverStats::default();
    }

    /// The counters so far.
    pub fn stats(&self) -> SolverStats {
        self.stats
    }

    /// Integrates from `t0` to `t1` and writes the state reached into the model. After a fault the model holds
    /// the last accepted state.
    pub fn advance(&mut self, sys: &mut impl OdeSystem, t0: f64, t1: f64) -> Step {
        // A discrete update (an integrator's reset) may have changed a block's state.
        sys.gather(&mut self.x);
        self.tick_steps = 0;
        self.tick_events = 0;
        let r = match self.method {
            Method::Rk4 { substeps, h } => self.rk4_period(sys, t0, t1, substeps, h),
            Method::Dopri5 { .. } => self.span(sys, t0, t1),
        };
        sys.scatter(&self.x);
        r
    }

    /// Integrates `[a, b]`: one RK4 step, or as many Dopri5 steps as the tolerance needs; stops at and steps over
    /// every zero crossing inside.
    fn span(&mut self, sys: &mut impl OdeSystem, a: f64, b: f64) -> Step {
        let mut t = a;
        let mut fresh = true;
        while t < b {
            // k1 at (t, x); the model then holds the stage at (t, x), where the surfaces start.
            if fresh {
                self.f(sys, t, 0, false)?;
            }
            fresh = true;
            self.surfaces(sys, t, false);
            let (h, last) = match self.method {
                Method::Rk4 { .. } => {
                    let h = b - t;
                    self.trial(sys, t, h)?;
                    (h, true)
                }
                Method::Dopri5 {
                    rtol,
                    atol,
                    max_step,
                } => self.dopri_accept(sys, t, b, rtol, atol, max_step)?,
            };
            // The candidate is in `xn`; with surfaces, find whether one changed sign inside the step.
            if !self.g0.is_empty() {
                if let Method::Rk4 { .. } = self.method {
                    sys.stage(t + h, &self.xn);
                }
                self.surfaces(sys, t + h, true);
                if self.crossed() {
                    t = self.locate(sys, t, h)?;
                    continue;
                }
            }
            let tn = if last { b } else { t + h };
            let projected = self.project(sys, tn);
            std::mem::swap(&mut self.x, &mut self.xn);
            self.stats.steps += 1;
            t = tn;
            // Dopri5's last stage is f(t + h, x_new): reuse it as the next k1 (FSAL) unless projection moved x.
            if let Method::Dopri5 { .. } = self.method {
                if !projected {
                    let (k1, k7) = self.k.split_at_mut(6);
                    k1[0].copy_from_slice(&k7[0]);
                    fresh = false;
                }
            }
        }
        Ok(())
    }

    /// One step of the method from `(t, x)` with k1 known, leaving the result in `xn` (Dopri5: and k7 =
    /// f(t + h, xn), the model holding that stage).
    fn trial(&mut self, sys: &mut impl OdeSystem, t: f64, h: f64) -> Step {
        match self.method {
            Method::Rk4 { .. } => self.rk4_trial(sys, t, h),
            Method::Dopri5 { .. } => self.dopri5_trial(sys, t, h),
        }
    }

    /// k[slot] = f(t, x) (`stage_state` false) or f(t, xs) (true).
    fn f(&mut self, sys: &mut impl OdeSystem, t: f64, slot: usize, stage_state: bool) -> Step {
        let x = if stage_state { &self.xs } else { &self.x };
        deriv(sys, t, x, &mut self.k[slot], &mut self.stats)
    }

    /// Applies the model's projection to the candidate `xn` (at time `t`); true when it changed it.
    fn project(&mut self, sys: &mut impl OdeSystem, t: f64) -> bool {
        self.xs.copy_from_slice(&self.xn);
        sys.project(t, &mut self.xn);
        self.xs != self.xn
    }
}

/// dx = f(t, x): the stage, then the derivatives; a non-finite element is a fault.
fn deriv(
    sys: &mut impl OdeSystem,
    t: f64,
    x: &[f64],
    dx: &mut [f64],
    stats: &mut SolverStats,
) -> Step {
    sys.stage(t, x);
    stats.evals += 1;
    sys.derivatives(t, dx).map_err(|i| Fault {
        kind: FaultKind::Derivative,
        state: i,
        value: dx[i],
        t,
    })
}

#[cfg(test)]
mod tests;
