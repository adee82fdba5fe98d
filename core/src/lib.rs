//! `ctrlgraph-core`: the diagram language, its checks, the plan and the two-phase executor.
//!
//! Data flows one way: text → [`diagram`] (parsed, located) → [`flatten`] (subsystems inlined, constants
//! substituted) → [`plan`] (validated, scheduled, one preallocated signal buffer) → [`exec`] (ticks). This crate
//! knows nothing of quadrotors, files other than diagrams, or the outside world.

pub mod block;
pub mod code;
pub mod diag;
pub mod diagram;
pub mod exec;
pub mod expr;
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

pub use block::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, PortShape, PortSpec, Slot, Tick, MAX_BUFFER,
    MAX_PORTS, MAX_WIDTH,
};
pub use code::Code;
pub use diag::{Diagnostic, Diagnostics, SourceFileExt};
pub use exec::{FaultKind, NonFinite};
pub use flatten::Overrides;
pub use params::{FromParams, ParamDoc, ParamError, ParamErrorKind, ParamMap};
pub use plan::Plan;
pub use registry::{BuildCtx, Registry};
pub use shape::Shape;
pub use solver::{SolverDecl, SolverStats};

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
