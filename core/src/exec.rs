//! The executor: ticks a [`Plan`]. Each tick runs every block's `output` in topological order of the feedthrough
//! graph, then, in ascending block index, the `update` of every block that has one ([`Block::has_update`]). A
//! block with `every: N` runs on base ticks divisible by N and its outputs are held in between (zero-order hold).
//! Nothing here allocates.
//!
//! [`Block::has_update`]: crate::Block::has_update

use crate::block::{Inputs, Outputs, Slot, Tick};
use crate::plan::{IoBinding, Plan, PlanWire, Probe};
use crate::BlockSpec;

/// What went wrong where a run stops early.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FaultKind {
    /// A block output became NaN or infinite.
    #[default]
    Signal,
    /// The derivative of a continuous state became NaN or infinite at a solver stage.
    Derivative,
    /// The adaptive solver's step fell below 10 ulp of t: the model is too stiff or discontinuous there.
    StepUnderflow,
}

/// A non-finite value found in the plan's signals, or a solver failure.
#[derive(Clone, Debug, PartialEq)]
pub struct NonFinite {
    /// `block.port[i]`; for a solver fault, the continuous state `block.name`.
    pub signal: String,
    /// Value found (NaN or ±inf); for a step underflow, the step size.
    pub value: f64,
    /// Base tick at which it was found (the tick being integrated, for a solver fault).
    pub tick: u64,
    /// Time of that tick, or of the solver stage.
    pub t: f64,
    /// Which of the three.
    pub kind: FaultKind,
}

impl std::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.kind {
            FaultKind::Signal => write!(
                f,
                "signal `{}` became {} at tick {} (t = {:.4} s)",
                self.signal, self.value, self.tick, self.t
            ),
            FaultKind::Derivative => write!(
                f,
                "the derivative of continuous state `{}` became {} at t = {:.6} s (solver stage in tick {})",
                self.signal, self.value, self.t, self.tick
            ),
            FaultKind::StepUnderflow => write!(
                f,
                "the solver's step size underflowed to {:e} s at t = {:.6} s (tick {}); `{}` has the largest \
                 error estimate: the model is stiff or discontinuous there; loosen rtol/atol, give the block a \
                 zero-crossing surface, or use `solver: Rk4(step: …)`",
                self.value, self.t, self.tick, self.signal
            ),
        }
    }
}

/// What the executor loops over, worked out once when the plan is built.
#[derive(Clone, Debug, Default)]
pub(crate) struct Schedule {
    /// The output phase: one entry per block, in topological order, holding everything it reads per block (one
    /// contiguous array instead of an index into five per-block vectors).
    output: Vec<Step>,
    /// The blocks whose `update` does something (`Block::has_update`), ascending index: the update phase runs
    /// these only, in the order it always ran every block. [`Step`]s as well (their output fields unused), so the
    /// update phase too reads one entry per block.
    update: Vec<Step>,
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
    every: u64,
    /// Its period, `base_period × every` (the `Tick::dt` it sees).
    pub(crate) dt: f64,
    /// Index into `Plan::blocks`.
    pub(crate) block: u32,
    /// Its outputs region `[out_start, out_end)` in `Plan::buf`.
    out_start: u32,
    out_end: u32,
    /// Its range `[in0, in1)` of `Plan::in_slots` (the update phase) and of `Plan::in_slots_out` (the output phase).
    in0: u32,
    in1: u32,
    /// Its range `[o0, o1)` of `Plan::out_rel`.
    o0: u32,
    o1: u32,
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

/// Runs one block's `output` at `ti`: its inputs read the buffer through the output phase's slot table
/// (`Plan::in_slots_out`), its outputs are its own region, which it writes. Shared by the output phase and the
/// solver's minor steps.
///
/// The views are built from raw parts without bounds checks: the planner laid out every slot and region inside
/// `buf`, `in_slots`, `out_rel` and `blocks` (the `debug_assert`s restate it), and these few instructions are
/// the executor's whole cost per block (docs/performance.md §1).
#[inline]
pub(crate) fn run_output(
    s: &Step,
    blocks: &mut [Box<dyn crate::Block>],
    buf: &mut [f64],
    in_slots: &[Slot],
    out_rel: &[Slot],
    ti: &Tick,
) {
    let (in0, in1, o0, o1) = (s.in0 as usize, s.in1 as usize, s.o0 as usize, s.o1 as usize);
    debug_assert!(s.out_start <= s.out_end && s.out_end as usize <= buf.len());
    debug_assert!(in0 <= in1 && in1 <= in_slots.len() && o0 <= o1 && o1 <= out_rel.len());
    debug_assert!((s.block as usize) < blocks.len());
    let p = buf.as_mut_ptr();
    // SAFETY: the ranges are inside their tables (planner, restated above); no slot of the output phase's table
    // overlaps the block's own output region (the planner points such an input at the zero region), so the input
    // view and the output view never alias, and the relative output slots lie inside the region.
    unsafe {
        let u = Inputs::from_raw(p, in_slots.get_unchecked(in0..in1));
        let mut y = Outputs::from_raw(p.add(s.out_start as usize), out_rel.get_unchecked(o0..o1));
        blocks
            .get_unchecked_mut(s.block as usize)
            .output(ti, &u, &mut y);
    }
}

impl Step {
    /// Calls `f` with the [`Tick`] the step sees at base tick `base.index`, if it runs then: `base` itself for a
    /// block that runs every tick (its period is the base period, and `base_period × 1` is `base_period` bit for
    /// bit), else its own tick on the ticks divisible by its `every` (a zero-order hold in between). One home for
    /// the skip of both phases; only blocks with `every` > 1 pay the 64-bit division.
    #[inline(always)]
    fn at(&self, base: &Tick, f: impl FnOnce(&Tick)) {
        if self.every == 1 {
            f(base);
        } else if base.index % self.every == 0 {
            f(&Tick {
                dt: self.dt,
                ..*base
            });
        }
    }
}

impl Plan {
    /// The tick every block with `every: 1` sees now.
    #[inline]
    fn base_tick(&self) -> Tick {
        Tick {
            index: self.tick,
            t: self.tick as f64 * self.base_period,
            dt: self.base_period,
        }
    }

    /// The output phase of the current tick.
    #[inline]
    pub fn output_phase(&mut self) {
        let base = self.base_tick();
        // Borrow the fields apart: the loop reads the schedule and slot tables while blocks write the buffer.
        let Plan {
            schedule,
            blocks,
            buf,
            in_slots_out,
            out_rel,
            ..
        } = self;
        for s in &schedule.output {
            s.at(&base, |ti| {
                run_output(s, blocks, buf, in_slots_out, out_rel, ti)
            });
        }
    }

    /// The update phase of the current tick; advances the tick counter.
    #[inline]
    pub fn update_phase(&mut self) {
        let base = self.base_tick();
        let Plan {
            schedule,
            blocks,
            buf,
            in_slots,
            ..
        } = self;
        for s in &schedule.update {
            s.at(&base, |ti| {
                debug_assert!(s.in0 <= s.in1 && (s.in1 as usize) <= in_slots.len());
                debug_assert!((s.block as usize) < blocks.len());
                // SAFETY: the planner laid every input slot inside the buffer, which nothing writes during
                // `update`, and the ranges inside their tables (restated above).
                unsafe {
                    let u = Inputs::from_raw(
                        buf.as_ptr(),
                        in_slots.get_unchecked(s.in0 as usize..s.in1 as usize),
                    );
                    blocks.get_unchecked_mut(s.block as usize).update(ti, &u);
                }
            });
        }
        if self.cont.is_some() {
            self.integrate();
        }
        self.tick += 1;
    }

    /// Integrates the continuous states over the current tick (see [`crate::solver`]).
    fn integrate(&mut self) {
        let Plan {
            cont,
            blocks,
            buf,
            schedule,
            in_slots,
            in_slots_out,
            in_range,
            out_rel,
            every,
            ids,
            tick,
            base_period,
            ..
        } = self;
        if let Some(c) = cont.as_mut() {
            let mut sys = crate::solver::Sys {
                blocks,
                buf,
                steps: &schedule.output,
                in_slots,
                in_slots_out,
                in_range,
                out_rel,
                every,
                ids,
                tick: *tick,
                period: *base_period,
            };
            c.advance(&mut sys);
        }
    }

    /// The solver's counters, for a diagram with continuous states.
    pub fn solver_stats(&self) -> Option<crate::solver::SolverStats> {
        self.cont.as_ref().map(|c| c.stats())
    }

    /// The solver integrating the continuous states (`rk4`, `dopri5`), for a diagram that has some.
    pub fn solver_method(&self) -> Option<&'static str> {
        self.cont.as_ref().map(|c| c.method_name())
    }

    /// Number of continuous state elements of the whole diagram.
    pub fn cont_len(&self) -> usize {
        self.blocks.iter().map(|b| b.cont_len()).sum()
    }

    /// The blocks the solver re-evaluates at every minor step (indices into `block_ids`), in order.
    pub fn stage_blocks(&self) -> Vec<usize> {
        self.cont.as_ref().map_or_else(Vec::new, |c| {
            c.stage_blocks()
                .iter()
                .map(|&i| self.schedule.output[i].block as usize)
                .collect()
        })
    }

    /// One whole tick (outputs, then updates) for diagrams without an I/O adapter.
    #[inline]
    pub fn step(&mut self) {
        self.output_phase();
        self.update_phase();
    }

    /// Runs `n` ticks.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Restores the initial state of every block and of the buffer, tick 0.
    pub fn reset(&mut self) {
        for b in &mut self.blocks {
            b.reset();
        }
        self.buf.copy_from_slice(&self.initial_buf);
        self.tick = 0;
        if let Some(c) = self.cont.as_mut() {
            c.reset();
        }
    }

    /// The first non-finite value among the block outputs, naming `block.port[i]`.
    pub fn check_finite(&self) -> Result<(), NonFinite> {
        if let Some(f) = self.cont.as_ref().and_then(|c| c.fault()) {
            return Err(f.clone());
        }
        // Fast path: one pass over the whole buffer, without branching on block boundaries.
        if self.buf.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        for b in 0..self.blocks.len() {
            let (o0, o1) = self.out_range[b];
            for (k, slot) in self.out_abs[o0..o1].iter().enumerate() {
                for i in 0..slot.len {
                    let v = self.buf[slot.offset + i];
                    if !v.is_finite() {
                        return Err(NonFinite {
                            signal: format!(
                                "{}.{}[{i}]",
                                self.ids[b], self.specs[b].outputs[k].name
                            ),
                            value: v,
                            tick: self.tick,
                            t: self.tick as f64 * self.base_period,
                            kind: FaultKind::Signal,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Current base tick index (ticks completed so far).
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Time of the current tick in seconds.
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.base_period
    }

    /// Base period in seconds.
    pub fn period(&self) -> f64 {
        self.base_period
    }

    /// Diagram name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The whole signal buffer.
    pub fn buffer(&self) -> &[f64] {
        &self.buf
    }

    /// Reads a slot.
    #[inline]
    pub fn read(&self, s: Slot) -> &[f64] {
        &self.buf[s.offset..s.offset + s.len]
    }

    /// Writes a slot (adapters write `Io` outputs before the output phase).
    #[inline]
    pub fn write(&mut self, s: Slot, v: &[f64]) {
        self.buf[s.offset..s.offset + s.len].copy_from_slice(v);
    }

    /// The slot of `block.port` (an output, or the driver of an input), with an optional `[i]`/`[a..b]` selection.
    /// For set-up code, not for the hot path.
    pub fn probe_slot(&self, name: &str) -> Result<Slot, String> {
        let e = crate::flatten::Endpoint::parse(name)?;
        let b = self.block_of(&e)?;
        let spec = &self.specs[b];
        let base = if let Some(k) = spec.outputs.iter().position(|p| p.name == e.port) {
            self.out_abs[self.out_range[b].0 + k]
        } else if let Some(k) = spec.inputs.iter().position(|p| p.name == e.port) {
            self.in_slots[self.in_range[b].0 + k]
        } else {
            return Err(format!(
                "`{}` has no port `{}`; outputs: {}; inputs: {}",
                e.block,
                e.port,
                spec.outputs
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                spec.inputs
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        };
        match e.sel {
            Some((a, z)) if z <= base.len => Ok(Slot {
                offset: base.offset + a,
                len: z - a,
            }),
            Some(_) => Err(format!(
                "`{name}` selects past the end of a signal of {} elements",
                base.len
            )),
            None => Ok(base),
        }
    }

    /// The index of the block an endpoint names (an exposed port of an inlined subsystem, `sub.port`, lives in
    /// its boundary block `sub/io:port`).
    pub(crate) fn block_of(&self, e: &crate::flatten::Endpoint) -> Result<usize, String> {
        match self.ids.iter().position(|i| *i == e.block) {
            Some(b) => Ok(b),
            None => self
                .ids
                .iter()
                .position(|i| {
                    i.strip_prefix(&format!("{}/", e.block))
                        .and_then(|r| r.strip_suffix(&format!(":{}", e.port)))
                        .is_some_and(|io| !io.contains('/'))
                })
                .ok_or_else(|| format!("no block `{}` in the diagram", e.block)),
        }
    }

    /// Current value of `block.port` (set-up and test code).
    pub fn signal(&self, name: &str) -> Result<&[f64], String> {
        Ok(self.read(self.probe_slot(name)?))
    }

    /// The diagram's probes.
    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }

    /// Adds a probe after planning (e.g. from the command line).
    pub fn add_probe(&mut self, name: &str) -> Result<(), String> {
        let slot = self.probe_slot(name)?;
        let e = crate::flatten::Endpoint::parse(name)?;
        let first = e.sel.map_or(0, |s| s.0);
        self.probes.push(Probe {
            name: name.to_string(),
            slot,
            columns: (0..slot.len)
                .map(|k| crate::plan::ProbeColumn {
                    name: format!("{}.{}[{}]", e.block, e.port, first + k),
                    offset: slot.offset + k,
                })
                .collect(),
        });
        Ok(())
    }

    /// Top-level `Io` blocks awaiting an adapter.
    pub fn io(&self) -> &[IoBinding] {
        &self.io
    }

    /// Block ids, in declaration order.
    pub fn block_ids(&self) -> &[String] {
        &self.ids
    }

    /// Block kinds, in declaration order.
    pub fn block_kinds(&self) -> &[String] {
        &self.kinds
    }

    /// Block port declarations, in declaration order.
    pub fn block_specs(&self) -> &[BlockSpec] {
        &self.specs
    }

    /// `every` of each block.
    pub fn block_every(&self) -> &[u64] {
        &self.every
    }

    /// The execution order of the output phase (indices into `block_ids`).
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// The blocks the update phase runs, ascending (indices into `block_ids`): those whose `update` does something.
    pub fn update_blocks(&self) -> Vec<usize> {
        self.schedule
            .update
            .iter()
            .map(|s| s.block as usize)
            .collect()
    }

    /// Resolved wires.
    pub fn wires(&self) -> &[PlanWire] {
        &self.wires
    }

    /// Id prefixes of inlined subsystems.
    pub fn subsystems(&self) -> &[String] {
        &self.subsystems
    }

    /// Number of blocks.
    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    /// True for a diagram without blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }
}
