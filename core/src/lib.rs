//! `ctrlgraph-core`: the diagram language, its checks, the plan and the two-phase executor.
//!
//! Data flows one way: text → [`diagram`] (parsed, located) → [`flatten`] (subsystems inlined, constants
//! substituted) → [`plan`] (validated, scheduled, one preallocated signal buffer, the continuous part) →
//! [`exec`] (ticks, integrating the continuous states with a [`solver`]). This crate knows nothing of
//! quadrotors, files other than diagrams, or the outside world.
//!
//! The modules are layered; each imports only from its own layer or below (checked by
//! `tests/tests/architecture.rs`, which fails on an upward import or a circle):
//!
//! | layer | modules | what |
//! |---|---|---|
//! | 6 | [`linearize`] | linear models of a plan (analysis) |
//! | 5 | [`exec`] | the output and update phases; the plan's continuous part as an ODE for the solver |
//! | 4 | [`plan`] | instantiate, check, order, lay out; schedule, continuous part, queries |
//! | 3 | [`flatten`] | subsystems inlined, constants and overrides substituted |
//! | 2 | [`diagram`] | the RON syntax tree, wire ends, the `solver:` field |
//! | 1 | [`solver`] | RK4, Dopri5 and zero crossings over any `OdeSystem` (numerics only) |
//! | 0 | [`block`], [`shape`], [`params`](mod@params), [`registry`], [`expr`], [`fault`], [`code`], [`diag`], [`source`], [`suggest`], [`files`] | the foundation: ports and blocks, parameters, expressions, diagnostics |

pub mod block;
pub mod code;
pub mod diag;
pub mod diagram;
pub mod exec;
pub mod expr;
pub mod fault;
pub mod files;
pub mod flatten;
pub mod linearize;
pub mod params;
pub mod plan;
pub mod registry;
pub mod shape;
pub mod solver;
pub mod source;
pub mod suggest;
pub mod tune;

pub use block::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, PortShape, PortSpec, Slot, Tick, Tunable,
    MAX_BUFFER, MAX_PORTS, MAX_WIDTH,
};
pub use code::Code;
pub use diag::{Diagnostic, Diagnostics, SourceFileExt};
pub use diagram::SolverDecl;
pub use fault::{FaultKind, NonFinite};
pub use flatten::Overrides;
pub use params::{FromParams, ParamDoc, ParamError, ParamErrorKind, ParamMap};
pub use plan::Plan;
pub use registry::{BuildCtx, Registry};
pub use shape::Shape;
pub use solver::SolverStats;

use std::path::Path;

/// Loads, flattens, validates and plans a diagram file in one call.
pub fn load_plan(
    path: &Path,
    reg: &Registry,
    overrides: &Overrides,
    seed: u64,
) -> Result<Plan, Diagnostics> {
    let flat = flatten::load(path, overrides).map_err(Diagnostics)?;
    plan::build(&flat, reg, seed).map_err(Diagnostics)
}

/// Like [`load_plan`] with the top-level text given in memory (subsystems are still read from disk).
pub fn load_plan_str(
    path: &Path,
    text: &str,
    reg: &Registry,
    overrides: &Overrides,
    seed: u64,
) -> Result<Plan, Diagnostics> {
    let flat = flatten::load_str(path, text, overrides).map_err(Diagnostics)?;
    plan::build(&flat, reg, seed).map_err(Diagnostics)
}
