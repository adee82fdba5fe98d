//! What the executor loops over, derived from a plan's order and layout once it is built: one [`Step`] per block
//! and phase, holding everything the executor reads per block.

use super::Plan;

/// What the executor loops over, worked out once when the plan is built.
#[derive(Clone, Debug, Default)]
pub(crate) struct Schedule {
    /// The output phase: one entry per block, in topological order, holding everything it reads per block (one
    /// contiguous array instead of an index into five per-block vectors).
    pub(crate) output: Vec<Step>,
    /// The blocks whose `update` does something (`Block::has_update`), ascending index: the update phase runs
    /// these only, in the order it always ran every block. [`Step`]s as well (their output fields unused), so the
    /// update phase too reads one entry per block.
    pub(crate) update: Vec<Step>,
}

impl Schedule {
    /// The output phase's steps, in order.
    pub(crate) fn output_steps(&self) -> &[Step] {
        &self.output
    }
}

/// One block of a phase. Offsets and ranges are stored as `u32` to keep an entry at 48 bytes (the buffer holds at
/// most `MAX_BUFFER` = 2²⁶ elements; `Step::of` checks every value fits).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Step {
    /// The block's `every`.
    pub(crate) every: u64,
    /// Its period, `base_period × every` (the `Tick::dt` it sees).
    pub(crate) dt: f64,
    /// Index into `Plan::blocks`.
    pub(crate) block: u32,
    /// Its outputs region `[out_start, out_end)` in `Plan::buf`.
    pub(crate) out_start: u32,
    pub(crate) out_end: u32,
    /// Its range `[in0, in1)` of `Plan::in_slots` (the update phase) and of `Plan::in_slots_out` (the output phase).
    pub(crate) in0: u32,
    pub(crate) in1: u32,
    /// Its range `[o0, o1)` of `Plan::out_rel`.
    pub(crate) o0: u32,
    pub(crate) o1: u32,
}

const _: () = assert!(std::mem::size_of::<Step>() == 48);

/// `x` as a `u32` for a [`Step`] (plans are far below the limit; see `MAX_BUFFER`).
fn small(x: usize) -> u32 {
    u32::try_from(x).expect("plan offsets fit in u32")
}

impl Step {
    /// Block `b`'s entry.
    fn of(p: &Plan, b: usize) -> Step {
        Step {
            every: p.every[b],
            dt: p.base_period * p.every[b] as f64,
            block: small(b),
            out_start: small(p.out_region[b].0),
            out_end: small(p.out_region[b].1),
            in0: small(p.in_range[b].0),
            in1: small(p.in_range[b].1),
            o0: small(p.out_range[b].0),
            o1: small(p.out_range[b].1),
        }
    }
}

impl Schedule {
    /// The schedule of a plan whose blocks, order and layout are final.
    pub(crate) fn new(p: &Plan) -> Schedule {
        Schedule {
            output: p.order.iter().map(|&b| Step::of(p, b)).collect(),
            update: (0..p.blocks.len())
                .filter(|&b| p.blocks[b].has_update())
                .map(|b| Step::of(p, b))
                .collect(),
        }
    }
}
