//! `ctrlgraph-core`: the diagram language, its checks, the plan and the two-phase executor.
//!
//! Data flows one way: text → [`diagram`] (parsed, located) → [`flatten`] (subsystems inlined, constants
//! substituted) → [`plan`] (validated, scheduled, one preallocated signal buffer) → [`exec`] (ticks). This crate
//! knows nothing of quadrotors, files other than diagrams, or the outside world.

pub mod block;
pub mod params;
pub mod registry;
pub mod shape;
pub mod suggest;

pub use block::{Block, BlockSpec, Inputs, Outputs, PortShape, PortSpec, Slot, Tick};
pub use params::{FromParams, ParamDoc, ParamError, ParamMap};
pub use registry::{BuildCtx, Registry};
pub use shape::Shape;
