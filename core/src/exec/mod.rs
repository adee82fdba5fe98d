//! The executor: ticks a [`Plan`]. Each tick runs every block's `output` in topological order of the feedthrough
//! graph, then, in ascending block index, the `update` of every block that has one ([`Block::has_update`]). A
//! block with `every: N` runs on base ticks divisible by N and its outputs are held in between (zero-order hold).
//! Nothing here allocates.
//!
//! [`Block::has_update`]: crate::Block::has_update

#![allow(unsafe_code)]

mod system;

use crate::block::{Block, Inputs, Outputs, Slot, Tick};
use crate::fault::{FaultKind, NonFinite};
use crate::plan::schedule::Step;
use crate::plan::Plan;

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
    blocks: &mut [Box<dyn Block>],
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

    /// Integrates the continuous states over the current tick (see [`crate::solver`]); a fault stops the
    /// integration for good, named by the state where it happened.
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
        let Some(c) = cont.as_mut() else { return };
        if c.fault.is_some() {
            return;
        }
        let mut sys = system::PlanSystem {
            states: &c.states,
            eval: &c.eval,
            surf: &c.surf,
            blocks,
            buf,
            steps: &schedule.output,
            in_slots,
            in_slots_out,
            in_range,
            out_rel,
            every,
            tick: *tick,
            period: *base_period,
        };
        let t0 = *tick as f64 * *base_period;
        let t1 = (*tick + 1) as f64 * *base_period;
        if let Err(f) = c.solver.advance(&mut sys, t0, t1) {
            let signal = match f.kind {
                FaultKind::Chattering => sys.surface_name(ids, f.state),
                _ => sys.state_name(ids, f.state),
            };
            c.fault = Some(NonFinite {
                signal,
                value: f.value,
                tick: *tick,
                t: f.t,
                kind: f.kind,
                message: String::new(),
            });
        }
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

    /// The first non-finite value among the block outputs, naming `block.port[i]`, or the solver's fault; where
    /// a block says why it failed ([`Block::error`]), that block and its message instead.
    pub fn check_finite(&self) -> Result<(), NonFinite> {
        let fault = self.cont.as_ref().and_then(|c| c.fault.as_ref());
        // Fast path: one pass over the whole buffer, without branching on block boundaries.
        if fault.is_none() && self.buf.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        // Only now (something is wrong): a block that knows why names the cause.
        for (b, blk) in self.blocks.iter().enumerate() {
            if let Some(message) = blk.error() {
                return Err(NonFinite {
                    signal: self.ids[b].clone(),
                    value: f64::NAN,
                    tick: self.tick,
                    t: self.tick as f64 * self.base_period,
                    kind: FaultKind::Block,
                    message,
                });
            }
        }
        if let Some(f) = fault {
            return Err(f.clone());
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
                            message: String::new(),
                        });
                    }
                }
            }
        }
        Ok(())
    }
}
