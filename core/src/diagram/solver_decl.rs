//! The `solver:` field of a diagram: which integrator advances the continuous states, with its settings, as
//! written (checked here; the integrators themselves are in [`crate::solver`]).

use serde::Deserialize;

/// The `solver:` field of a diagram.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SolverDecl {
    /// Not written: `Rk4(step: 0.001)` when the diagram has continuous blocks, nothing otherwise.
    #[default]
    Auto,
    /// Discrete time only: a continuous block is a load error.
    Discrete,
    /// Classical fourth-order Runge–Kutta in `⌈period / step⌉` equal sub-steps per base tick.
    Rk4 {
        /// Largest sub-step in s.
        step: f64,
        /// Locate zero crossings of the blocks' switching surfaces (default true).
        #[serde(default = "yes")]
        events: bool,
    },
    /// Dormand–Prince 5(4), adaptive, error per step below `atol + rtol·|x|` (RMS norm), stepping onto every tick.
    Dopri5 {
        /// Relative tolerance (default 1e-6).
        #[serde(default = "default_rtol")]
        rtol: f64,
        /// Absolute tolerance (default 1e-9).
        #[serde(default = "default_atol")]
        atol: f64,
        /// Largest step in s (default: unlimited; steps never cross a tick).
        #[serde(default = "unlimited")]
        max_step: f64,
        /// Locate zero crossings (default true).
        #[serde(default = "yes")]
        events: bool,
    },
}

fn yes() -> bool {
    true
}
fn default_rtol() -> f64 {
    1e-6
}
fn default_atol() -> f64 {
    1e-9
}
fn unlimited() -> f64 {
    f64::INFINITY
}

/// The RK4 sub-step used when a diagram with continuous blocks does not choose a solver (1 ms, the spec's plant
/// step).
pub const DEFAULT_RK4_STEP: f64 = 1e-3;

impl SolverDecl {
    /// Checks the numbers; the message says what to write instead.
    pub fn check(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("`{name}` must be a positive number, got {v}"))
            }
        };
        match *self {
            SolverDecl::Auto | SolverDecl::Discrete => Ok(()),
            SolverDecl::Rk4 { step, .. } => pos("step", step),
            SolverDecl::Dopri5 {
                rtol,
                atol,
                max_step,
                ..
            } => {
                pos("rtol", rtol)?;
                if rtol < 100.0 * f64::EPSILON {
                    return Err(format!(
                        "`rtol` {rtol} is below 100 ε (2.2e-14): no step can meet it"
                    ));
                }
                if !(atol.is_finite() && atol >= 0.0) {
                    return Err(format!("`atol` must be ≥ 0, got {atol}"));
                }
                if max_step.is_nan() || max_step <= 0.0 {
                    return Err(format!("`max_step` must be positive, got {max_step}"));
                }
                Ok(())
            }
        }
    }
}
