//! Planning: instantiate the blocks of a flattened diagram, check every port, shape, unit and loop, order the
//! blocks, and lay every signal out in one preallocated buffer.
//!
//! Validation collects *all* problems before giving up, so a user fixes a diagram in one pass.

//! The stages live one per file: `build` (instantiate, resolve, check, infer, order), `check` (one method per
//! kind of diagnostic), `layout` (the buffer), `boundary` (`Io` blocks and probes), `schedule` (what the
//! executor loops over), `continuous` (the continuous part the solver integrates) and `query` (reading a
//! plan by name, for set-up code).

mod boundary;
mod build;
mod check;
pub(crate) mod continuous;
mod layout;
mod query;

pub use query::QueryError;
pub(crate) mod schedule;

use crate::block::{Block, BlockSpec, Slot};
use crate::diag::Diagnostic;
use crate::flatten::Flat;
use crate::registry::Registry;

/// One probed element column: `block.port[i]` and where it lives.
#[derive(Clone, Debug)]
pub struct ProbeColumn {
    /// Column name, `block.port[i]`.
    pub name: String,
    /// Buffer offset.
    pub offset: usize,
}

/// A probed signal (possibly a selection).
#[derive(Clone, Debug)]
pub struct Probe {
    /// As written (`err.x`, `drone.pose[0..3]`).
    pub name: String,
    /// Its elements.
    pub slot: Slot,
    /// One column per element.
    pub columns: Vec<ProbeColumn>,
}

/// An `Io` block at the top level, to be bound by an I/O adapter.
#[derive(Clone, Debug)]
pub struct IoBinding {
    /// Block id (`drone`).
    pub block: String,
    /// Ports the diagram writes (the adapter reads them after the output phase): name, slot.
    pub inputs: Vec<(String, Slot)>,
    /// Ports the adapter writes before the output phase: name, slot.
    pub outputs: Vec<(String, Slot)>,
}

/// A wire after resolution, kept for drawing and introspection.
#[derive(Clone, Debug)]
pub struct PlanWire {
    /// Source block index.
    pub src: usize,
    /// Source port index.
    pub src_port: usize,
    /// Destination block index.
    pub dst: usize,
    /// Destination port index.
    pub dst_port: usize,
    /// As written.
    pub label: String,
}

/// A checked, scheduled diagram with its signal buffer: ready to tick. Cloning gives an independent run.
#[derive(Clone)]
pub struct Plan {
    pub(crate) blocks: Vec<Box<dyn Block>>,
    pub(crate) ids: Vec<String>,
    pub(crate) kinds: Vec<String>,
    pub(crate) specs: Vec<BlockSpec>,
    pub(crate) every: Vec<u64>,
    pub(crate) order: Vec<usize>,
    /// Per block: range into `in_slots` and `in_slots_out`.
    pub(crate) in_range: Vec<(usize, usize)>,
    /// Each input's slot in `buf`: its driver's output (or a selection of it), or the zero region when unwired.
    pub(crate) in_slots: Vec<Slot>,
    /// The same slots as the output phase reads them: an input wired from its own block's outputs (legal only
    /// without feedthrough, so `output` does not read it) points at the zero region, so no input view of `output`
    /// overlaps the region the block is writing.
    pub(crate) in_slots_out: Vec<Slot>,
    /// Per block: outputs region `[start, end)` in `buf`.
    pub(crate) out_region: Vec<(usize, usize)>,
    /// Per block: range into `out_rel` / `out_abs`.
    pub(crate) out_range: Vec<(usize, usize)>,
    pub(crate) out_rel: Vec<Slot>,
    pub(crate) out_abs: Vec<Slot>,
    pub(crate) buf: Vec<f64>,
    pub(crate) initial_buf: Vec<f64>,
    pub(crate) base_period: f64,
    pub(crate) tick: u64,
    pub(crate) probes: Vec<Probe>,
    pub(crate) io: Vec<IoBinding>,
    pub(crate) wires: Vec<PlanWire>,
    pub(crate) name: String,
    pub(crate) subsystems: Vec<String>,
    /// What the executor loops over, derived from the fields above when the plan is built.
    pub(crate) schedule: schedule::Schedule,
    /// The integrator of the continuous states, for a diagram that has some.
    pub(crate) cont: Option<Box<continuous::Continuous>>,
    /// Every file the plan is made of: the diagram's files, then the files its blocks read.
    pub(crate) inputs: Vec<crate::files::Input>,
    /// The diagram's bounds on tunable parameters (`tunable:`), checked against the blocks.
    pub(crate) bounds: Vec<TunableBound>,
}

/// A diagram's bounds on one tunable parameter, expanded to its elements (±inf for an open side).
#[derive(Clone, Debug, PartialEq)]
pub struct TunableBound {
    /// `block.param`.
    pub name: String,
    /// Per element.
    pub min: Vec<f64>,
    /// Per element.
    pub max: Vec<f64>,
}

/// Builds a plan from a flattened diagram. Returns every problem found.
///
/// The stages run in this order, and so do the diagnostics they report; the schedule and the buffer are only made
/// when no check failed.
pub fn build(flat: &Flat, reg: &Registry, seed: u64) -> Result<Plan, Vec<Diagnostic>> {
    let mut b = build::Builder::new(flat);
    b.instantiate_blocks(reg, seed);
    b.resolve_wires();
    b.check_unconnected_inputs();
    b.find_algebraic_loops();
    b.infer_shapes();
    b.check_wires();
    b.check_sizes();
    let mut plan = b.into_plan()?;
    plan.bind_io(flat);
    plan.bind_probes(flat)?;
    plan.bind_bounds(flat)?;
    debug_assert_eq!(plan.check_layout(), Ok(()), "plan of `{}`", plan.name);
    Ok(plan)
}
