//! Reading a plan by name and introspecting it: slots of `block.port` selections, probes added after planning,
//! ids, kinds, specs, order, wires, the solver's counters. For set-up, test and tool code, not the hot path.

use super::{IoBinding, Plan, PlanWire, Probe, ProbeColumn};
use crate::block::{BlockSpec, Slot};
use crate::diagram::Endpoint;
use crate::solver::SolverStats;

/// Why a `block.port` name does not name a signal of the plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum QueryError {
    /// Not of the form `block.port`, `block.port[i]` or `block.port[a..b]` (the parser's message).
    Syntax(String),
    /// No block of that id (nor a part exposing that port).
    NoBlock {
        /// The id as written.
        block: String,
    },
    /// The block has no port of that name.
    NoPort {
        /// Block id.
        block: String,
        /// Port as written.
        port: String,
        /// The block's output ports.
        outputs: Vec<String>,
        /// Its input ports.
        inputs: Vec<String>,
    },
    /// The selection runs past the end of the signal.
    PastEnd {
        /// The name as written.
        name: String,
        /// Elements of the signal.
        len: usize,
    },
}

impl std::fmt::Display for QueryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QueryError::Syntax(m) => f.write_str(m),
            QueryError::NoBlock { block } => write!(f, "no block `{block}` in the diagram"),
            QueryError::NoPort {
                block,
                port,
                outputs,
                inputs,
            } => write!(
                f,
                "`{block}` has no port `{port}`; outputs: {}; inputs: {}",
                outputs.join(", "),
                inputs.join(", ")
            ),
            QueryError::PastEnd { name, len } => write!(
                f,
                "`{name}` selects past the end of a signal of {len} element{}",
                if *len == 1 { "" } else { "s" }
            ),
        }
    }
}

impl std::error::Error for QueryError {}

/// For callers that report set-up errors as text.
impl From<QueryError> for String {
    fn from(e: QueryError) -> String {
        e.to_string()
    }
}

impl Plan {
    /// The solver's counters, for a diagram with continuous states.
    pub fn solver_stats(&self) -> Option<SolverStats> {
        self.cont.as_ref().map(|c| c.solver.stats())
    }

    /// The solver integrating the continuous states (`rk4`, `dopri5`), for a diagram that has some.
    pub fn solver_method(&self) -> Option<&'static str> {
        self.cont.as_ref().map(|c| c.solver.method().name())
    }

    /// Number of continuous state elements of the whole diagram.
    pub fn cont_len(&self) -> usize {
        self.blocks.iter().map(|b| b.cont_len()).sum()
    }

    /// The blocks the solver re-evaluates at every minor step (indices into `block_ids`), in order.
    pub fn stage_blocks(&self) -> Vec<usize> {
        self.cont.as_ref().map_or_else(Vec::new, |c| {
            c.eval
                .iter()
                .map(|&i| self.schedule.output[i].block as usize)
                .collect()
        })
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

    /// Every file the plan is made of, fingerprinted: the diagram and its parts in load order, then the files its
    /// blocks read (models, tables, the diagrams a design block linearised, and theirs).
    pub fn inputs(&self) -> &[crate::files::Input] {
        &self.inputs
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
    pub fn probe_slot(&self, name: &str) -> Result<Slot, QueryError> {
        let e = Endpoint::parse(name).map_err(QueryError::Syntax)?;
        let b = self.block_of(&e)?;
        let spec = &self.specs[b];
        let base = if let Some(k) = spec.outputs.iter().position(|p| p.name == e.port) {
            self.out_abs[self.out_range[b].0 + k]
        } else if let Some(k) = spec.inputs.iter().position(|p| p.name == e.port) {
            self.in_slots[self.in_range[b].0 + k]
        } else {
            let names = |ps: &[crate::block::PortSpec]| ps.iter().map(|p| p.name.clone()).collect();
            return Err(QueryError::NoPort {
                block: e.block.clone(),
                port: e.port.clone(),
                outputs: names(&spec.outputs),
                inputs: names(&spec.inputs),
            });
        };
        match e.sel {
            Some((a, z)) if z <= base.len => Ok(Slot {
                offset: base.offset + a,
                len: z - a,
            }),
            Some(_) => Err(QueryError::PastEnd {
                name: name.to_string(),
                len: base.len,
            }),
            None => Ok(base),
        }
    }

    /// The index of the block an endpoint names (an exposed port of an inlined subsystem, `sub.port`, lives in
    /// its boundary block `sub/io:port`).
    pub(crate) fn block_of(&self, e: &Endpoint) -> Result<usize, QueryError> {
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
                .ok_or_else(|| QueryError::NoBlock {
                    block: e.block.clone(),
                }),
        }
    }

    /// Current value of `block.port` (set-up and test code).
    pub fn signal(&self, name: &str) -> Result<&[f64], QueryError> {
        Ok(self.read(self.probe_slot(name)?))
    }

    /// The diagram's probes.
    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }

    /// Adds a probe after planning (e.g. from the command line).
    pub fn add_probe(&mut self, name: &str) -> Result<(), QueryError> {
        let slot = self.probe_slot(name)?;
        let e = Endpoint::parse(name).map_err(QueryError::Syntax)?;
        let first = e.sel.map_or(0, |s| s.0);
        self.probes.push(Probe {
            name: name.to_string(),
            slot,
            columns: (0..slot.len)
                .map(|k| ProbeColumn {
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

/// Tunable parameters by name (`block.param`), shared by the diagram's bounds (planning) and `tune` (run time).
impl Plan {
    /// Every tunable parameter as (`block.param`, current value), in block order.
    pub(crate) fn tunable_values(&self) -> Vec<(String, Vec<f64>)> {
        self.blocks
            .iter()
            .zip(&self.ids)
            .flat_map(|(blk, id)| {
                blk.tunables()
                    .into_iter()
                    .map(move |t| (format!("{id}.{}", t.name), t.value))
            })
            .collect()
    }

    /// The block of tunable parameter `block.param` and its current value (block ids hold no `.`).
    pub(crate) fn tunable_value(&self, name: &str) -> Option<(usize, Vec<f64>)> {
        let (id, local) = name.rsplit_once('.')?;
        let b = self.ids.iter().position(|i| i == id)?;
        let t = self.blocks[b]
            .tunables()
            .into_iter()
            .find(|t| t.name == local)?;
        Some((b, t.value))
    }
}
