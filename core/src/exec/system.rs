//! The executor's view of a plan's continuous part as an [`OdeSystem`]: the solver's stage states go into the
//! continuous blocks, the blocks of the continuous part are re-evaluated in the output phase's order (discrete
//! outputs held), and the derivatives and surfaces are read back from the blocks.

#![allow(unsafe_code)]

use super::run_output;
use crate::block::{Block, Inputs, Slot, Tick};
use crate::plan::continuous::{StateRange, SurfRange};
use crate::plan::schedule::Step;
use crate::solver::OdeSystem;

/// What the solver reads and writes of a plan during one tick.
pub(super) struct PlanSystem<'a> {
    pub states: &'a [StateRange],
    pub eval: &'a [usize],
    pub surf: &'a [SurfRange],
    pub blocks: &'a mut [Box<dyn Block>],
    pub buf: &'a mut [f64],
    pub steps: &'a [Step],
    pub in_slots: &'a [Slot],
    /// The output phase's view of the input slots (`Plan::in_slots_out`).
    pub in_slots_out: &'a [Slot],
    pub in_range: &'a [(usize, usize)],
    pub out_rel: &'a [Slot],
    pub every: &'a [u64],
    pub tick: u64,
    pub period: f64,
}

impl PlanSystem<'_> {
    fn block_tick(&self, b: usize, t: f64) -> Tick {
        Tick {
            index: self.tick,
            t,
            dt: self.period * self.every[b] as f64,
        }
    }

    /// The name `block.state` of element `i` of the state vector.
    pub fn state_name(&self, ids: &[String], i: usize) -> String {
        let s = self
            .states
            .iter()
            .find(|s| (s.x0..s.x0 + s.n).contains(&i))
            .expect("index inside the state");
        let names = self.blocks[s.block].cont_names();
        let local = names
            .get(i - s.x0)
            .cloned()
            .unwrap_or_else(|| format!("x[{}]", i - s.x0));
        format!("{}.{local}", ids[s.block])
    }

    /// The name `block.surface[k]` of element `i` of the surface vector.
    pub fn surface_name(&self, ids: &[String], i: usize) -> String {
        match self.surf.iter().find(|s| (s.g0..s.g0 + s.n).contains(&i)) {
            Some(s) => format!("{}.surface[{}]", ids[s.block], i - s.g0),
            None => format!("surface[{i}]"),
        }
    }
}

impl OdeSystem for PlanSystem<'_> {
    fn gather(&mut self, x: &mut [f64]) {
        for s in self.states {
            self.blocks[s.block].read_cont(&mut x[s.x0..s.x0 + s.n]);
        }
    }

    fn scatter(&mut self, x: &[f64]) {
        for s in self.states {
            self.blocks[s.block].write_cont(&x[s.x0..s.x0 + s.n]);
        }
    }

    fn stage(&mut self, t: f64, x: &[f64]) {
        self.scatter(x);
        for &i in self.eval {
            let s = &self.steps[i];
            let tick = Tick {
                index: self.tick,
                t,
                dt: s.dt,
            };
            run_output(
                s,
                self.blocks,
                self.buf,
                self.in_slots_out,
                self.out_rel,
                &tick,
            );
        }
    }

    fn derivatives(&mut self, t: f64, dx: &mut [f64]) -> Result<(), usize> {
        for s in self.states {
            let tick = self.block_tick(s.block, t);
            let (i0, i1) = self.in_range[s.block];
            // SAFETY: the planner laid every input slot inside the buffer; it is not written while the view lives (the block writes `dx`).
            let u = unsafe { Inputs::from_raw(self.buf.as_ptr(), &self.in_slots[i0..i1]) };
            let d = &mut dx[s.x0..s.x0 + s.n];
            self.blocks[s.block].derivatives(&tick, &u, d);
            if let Some(k) = d.iter().position(|v| !v.is_finite()) {
                return Err(s.x0 + k);
            }
        }
        Ok(())
    }

    fn surfaces(&mut self, t: f64, g: &mut [f64]) {
        for s in self.surf {
            let tick = self.block_tick(s.block, t);
            let (i0, i1) = self.in_range[s.block];
            // SAFETY: as in `derivatives`: every slot inside the buffer, which is not written while the view lives.
            let u = unsafe { Inputs::from_raw(self.buf.as_ptr(), &self.in_slots[i0..i1]) };
            self.blocks[s.block].surface(&tick, &u, &mut g[s.g0..s.g0 + s.n]);
        }
    }

    fn project(&mut self, t: f64, x: &mut [f64]) {
        for s in self.states {
            let tick = self.block_tick(s.block, t);
            self.blocks[s.block].project_cont(&tick, &mut x[s.x0..s.x0 + s.n]);
        }
    }
}
