//! The stages of [`super::build`]: instantiate the blocks, resolve the wires, check unconnected inputs and
//! algebraic loops, infer shapes, check wires and sizes, then order the blocks and make the plan.

use super::boundary::io_block;
use super::check::{cycle_in, Checker};
use super::continuous::Continuous;
use super::layout::{elements, fixed, sel_shape, Layout};
use super::schedule::Schedule;
use super::{Plan, PlanWire};
use crate::block::{Block, BlockSpec};
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::Endpoint;
use crate::flatten::{Flat, FlatBlock, Origin};
use crate::registry::{BuildCtx, Registry};
use crate::shape::Shape;
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::{HashMap, HashSet, VecDeque};

/// A wire after resolution: both ends as port indices, and the wire of [`Flat::wires`] it comes from (for messages).
pub(super) struct Resolved {
    pub(super) src: usize,
    pub(super) sp: usize,
    pub(super) sel: Option<(usize, usize)>,
    pub(super) dst: usize,
    pub(super) dp: usize,
    pub(super) wire: usize,
}

/// What the stages of [`build`] hand on to each other.
///
/// A block whose spec is `None` failed, or depends on one that failed: its cause is already reported, so later
/// stages skip it rather than add follow-on errors (one mistake, one diagnostic).
pub(super) struct Builder<'a> {
    pub(super) flat: &'a Flat,
    pub(super) ck: Checker<'a>,
    /// Per block: the instance, `None` when it could not be built.
    pub(super) blocks: Vec<Option<Box<dyn Block>>>,
    /// Per block: its ports, `None` when it failed or was given up on.
    pub(super) specs: Vec<Option<BlockSpec>>,
    /// Block id → index.
    pub(super) index: HashMap<&'a str, usize>,
    pub(super) wires: Vec<Resolved>,
    /// `(block, input)` → index into `wires` of the one wire driving it.
    pub(super) driver: HashMap<(usize, usize), usize>,
    /// Inputs wired from a block that failed to build: not reported as unconnected, and not shape-checked.
    pub(super) poisoned_inputs: HashSet<(usize, usize)>,
    /// Direct-feedthrough edges: node `i` is block `i`, an edge's weight indexes `wires`.
    pub(super) graph: DiGraph<usize, usize>,
    /// Per block: it sits on an algebraic loop (already reported).
    pub(super) in_loop: Vec<bool>,
    /// The files the blocks read while they were built.
    pub(super) inputs: crate::files::InputLog,
}

impl<'a> Builder<'a> {
    pub(super) fn new(flat: &'a Flat) -> Self {
        Builder {
            flat,
            ck: Checker {
                flat,
                diags: vec![],
            },
            blocks: Vec::with_capacity(flat.blocks.len()),
            specs: vec![],
            index: flat
                .blocks
                .iter()
                .enumerate()
                .map(|(i, b)| (b.id.as_str(), i))
                .collect(),
            wires: vec![],
            driver: HashMap::new(),
            poisoned_inputs: HashSet::new(),
            graph: DiGraph::new(),
            in_loop: vec![],
            inputs: Default::default(),
        }
    }

    /// One instance per block (an `Io` block becomes an adapter binding or a subsystem's pass-through); reports
    /// unknown kinds and every bad parameter.
    pub(super) fn instantiate_blocks(&mut self, reg: &Registry, seed: u64) {
        let flat = self.flat;
        for b in &flat.blocks {
            let blk = match &b.io {
                Some(io) => Some(io_block(io)),
                None => self.instantiate(b, reg, seed),
            };
            self.blocks.push(blk);
        }
        self.specs = self
            .blocks
            .iter()
            .map(|b| b.as_ref().map(|b| b.spec()))
            .collect();
    }

    pub(super) fn instantiate(
        &mut self,
        b: &FlatBlock,
        reg: &Registry,
        seed: u64,
    ) -> Option<Box<dyn Block>> {
        let Some(kind) = reg.get(&b.kind) else {
            self.ck.unknown_kind(b, reg);
            return None;
        };
        let ctx = BuildCtx {
            block_id: b.id.clone(),
            period: self.flat.period * b.every as f64,
            base_period: self.flat.period,
            seed,
            dir: b.dir.clone(),
            inputs: self.inputs.clone(),
        };
        match kind.build(&b.params, &ctx) {
            Ok(blk) => Some(blk),
            Err(errs) => {
                for e in errs {
                    self.ck.param_error(b, e);
                }
                None
            }
        }
    }

    /// Each wire's ends as port indices; reports unknown blocks and ports, and inputs driven twice.
    pub(super) fn resolve_wires(&mut self) {
        let flat = self.flat;
        for (k, w) in flat.wires.iter().enumerate() {
            let s = resolve(
                &mut self.ck,
                &self.index,
                &self.specs,
                &w.src,
                w.src_origin,
                true,
            );
            let d = resolve(
                &mut self.ck,
                &self.index,
                &self.specs,
                &w.dst,
                w.dst_origin,
                false,
            );
            if let (None, Some(d)) = (s, d) {
                self.poisoned_inputs.insert(d);
            }
            let (Some((src, sp)), Some((dst, dp))) = (s, d) else {
                continue;
            };
            if let Some(&prev) = self.driver.get(&(dst, dp)) {
                self.ck.driven_twice(w, &flat.wires[self.wires[prev].wire]);
                continue;
            }
            self.driver.insert((dst, dp), self.wires.len());
            self.wires.push(Resolved {
                src,
                sp,
                sel: w.src.sel,
                dst,
                dp,
                wire: k,
            });
        }
    }

    /// Every required input of a built block has a wire.
    pub(super) fn check_unconnected_inputs(&mut self) {
        for (b, spec) in self.specs.iter().enumerate() {
            let Some(spec) = spec else { continue };
            for (i, p) in spec.inputs.iter().enumerate() {
                if !p.optional
                    && !self.driver.contains_key(&(b, i))
                    && !self.poisoned_inputs.contains(&(b, i))
                {
                    self.ck.unconnected_input(&self.flat.blocks[b], p);
                }
            }
        }
    }

    /// Cycles of direct-feedthrough edges, each reported once with its path. Their blocks are marked, so that shape
    /// inference skips them.
    pub(super) fn find_algebraic_loops(&mut self) {
        let n = self.flat.blocks.len();
        let nodes: Vec<NodeIndex> = (0..n).map(|i| self.graph.add_node(i)).collect();
        for (k, w) in self.wires.iter().enumerate() {
            if let Some(ds) = &self.specs[w.dst] {
                if ds.inputs[w.dp].feedthrough {
                    self.graph.add_edge(nodes[w.src], nodes[w.dst], k);
                }
            }
        }
        self.in_loop = vec![false; n];
        let g = &self.graph;
        // kosaraju_scc is iterative: tarjan_scc recurses once per block of a chain and overflows the stack at ~1e5.
        for scc in petgraph::algo::kosaraju_scc(g) {
            let self_loop = scc.len() == 1 && g.find_edge(scc[0], scc[0]).is_some();
            if scc.len() < 2 && !self_loop {
                continue;
            }
            for n in &scc {
                self.in_loop[g[*n]] = true;
            }
            let path: Vec<&Resolved> = cycle_in(g, &scc)
                .into_iter()
                .map(|e| &self.wires[g[e]])
                .collect();
            self.ck.algebraic_loop(&path);
        }
    }

    /// A block with inferred ports learns its input shapes from its drivers, and then tells its output shapes.
    ///
    /// Worklist: a block is (re)visited when one of its drivers gets resolved, so a chain declared against the
    /// signal flow costs O(N), not one pass over all blocks per link.
    pub(super) fn infer_shapes(&mut self) {
        let n = self.specs.len();
        let mut done: Vec<bool> = self
            .specs
            .iter()
            .map(|s| {
                s.as_ref().is_none_or(|s| {
                    s.inputs
                        .iter()
                        .chain(s.outputs.iter())
                        .all(|p| fixed(p).is_some())
                })
            })
            .collect();
        let mut consumers: Vec<Vec<usize>> = vec![Vec::new(); n];
        for w in &self.wires {
            consumers[w.src].push(w.dst);
        }
        let mut queue: VecDeque<usize> = (0..n).filter(|&b| !done[b]).collect();
        while let Some(b) = queue.pop_front() {
            if done[b] || !self.infer_block(b, &done) {
                continue;
            }
            done[b] = true;
            queue.extend(consumers[b].iter().copied().filter(|&c| !done[c]));
        }
        for (b, d) in done.iter().enumerate() {
            if !d {
                self.ck.shape_unresolved(&self.flat.blocks[b]);
                self.specs[b] = None;
            }
        }
    }

    /// Settles block `b` when it can be: false while a driver's shape is still unknown.
    pub(super) fn infer_block(&mut self, b: usize, done: &[bool]) -> bool {
        // A block fed by a failed block, or missing a required input, is skipped silently: its cause is already
        // reported and a follow-on shape error would only confuse.
        if self.in_loop[b] || self.poisoned(b, done) {
            self.specs[b] = None;
            return true;
        }
        let Some(shapes) = self.input_shapes(b) else {
            return false;
        };
        let blk = self.blocks[b].as_mut().expect("built");
        match blk.infer(&shapes) {
            Ok(()) => self.specs[b] = Some(blk.spec()),
            Err(msg) => {
                self.ck.infer_failed(&self.flat.blocks[b], &msg);
                self.specs[b] = None;
            }
        }
        true
    }

    /// Block `b` (not yet settled) reads a settled failed block, or lacks a required input.
    pub(super) fn poisoned(&self, b: usize, done: &[bool]) -> bool {
        let spec = self.specs[b].as_ref().expect("not done implies built");
        spec.inputs
            .iter()
            .enumerate()
            .any(|(i, p)| match self.driver.get(&(b, i)) {
                Some(&w) => self.specs[self.wires[w].src].is_none() && done[self.wires[w].src],
                None => !p.optional || self.poisoned_inputs.contains(&(b, i)),
            })
    }

    /// The shapes arriving at block `b`'s inputs (`0 × 0` for an unconnected inferred one); `None` while one of its
    /// drivers is not resolved yet.
    pub(super) fn input_shapes(&self, b: usize) -> Option<Vec<Shape>> {
        let spec = self.specs[b].as_ref().expect("not done implies built");
        spec.inputs
            .iter()
            .enumerate()
            .map(|(i, p)| match self.driver.get(&(b, i)) {
                Some(&w) => {
                    let w = &self.wires[w];
                    self.specs[w.src]
                        .as_ref()
                        .and_then(|s| fixed(&s.outputs[w.sp]))
                        .map(|s| sel_shape(s, w.sel))
                }
                None => Some(fixed(p).unwrap_or(Shape { rows: 0, cols: 0 })),
            })
            .collect()
    }

    /// Along each wire between two checked blocks: the selection fits, the shapes and the unit tags agree.
    pub(super) fn check_wires(&mut self) {
        for w in &self.wires {
            let (Some(ss), Some(ds)) = (&self.specs[w.src], &self.specs[w.dst]) else {
                continue;
            };
            self.ck.check_wire(w, &ss.outputs[w.sp], &ds.inputs[w.dp]);
        }
    }

    /// A signal or a plan too large to allocate is a diagnostic, not an out-of-memory abort.
    pub(super) fn check_sizes(&mut self) {
        let mut total = 0usize;
        for (b, s) in self.specs.iter().enumerate() {
            let Some(s) = s else { continue };
            for p in s.inputs.iter().chain(s.outputs.iter()) {
                let Some(len) = fixed(p).map(elements) else {
                    continue;
                };
                if len > crate::block::MAX_WIDTH {
                    self.ck.signal_too_large(&self.flat.blocks[b], p, len);
                }
            }
            total = s
                .outputs
                .iter()
                .fold(total, |t, p| t.saturating_add(fixed(p).map_or(0, elements)));
        }
        if total > crate::block::MAX_BUFFER {
            self.ck.plan_too_large(total);
        }
    }

    /// Once every check passed: the schedule and the buffer layout, as a plan without probes or I/O bindings.
    pub(super) fn into_plan(self) -> Result<Plan, Vec<Diagnostic>> {
        let Builder {
            flat,
            ck,
            blocks,
            specs,
            wires,
            driver,
            graph,
            inputs,
            ..
        } = self;
        if !ck.diags.is_empty() {
            return Err(ck.diags);
        }
        let blocks: Vec<Box<dyn Block>> = blocks
            .into_iter()
            .map(|b| b.expect("no diagnostics"))
            .collect();
        let specs: Vec<BlockSpec> = specs
            .into_iter()
            .map(|s| s.expect("no diagnostics"))
            .collect();
        let order: Vec<usize> = match petgraph::algo::toposort(&graph, None) {
            Ok(o) => o.into_iter().map(|n| graph[n]).collect(),
            Err(_) => unreachable!("cycles were reported above"),
        };
        let layout = Layout::new(&specs, &wires, &driver);
        let buf = vec![0.0; layout.len];
        let mut plan = Plan {
            blocks,
            ids: flat.blocks.iter().map(|b| b.id.clone()).collect(),
            kinds: flat.blocks.iter().map(|b| b.kind.clone()).collect(),
            every: flat.blocks.iter().map(|b| b.every).collect(),
            specs,
            order,
            in_range: layout.in_range,
            in_slots: layout.in_slots,
            in_slots_out: layout.in_slots_out,
            out_region: layout.out_region,
            out_range: layout.out_range,
            out_rel: layout.out_rel,
            out_abs: layout.out_abs,
            initial_buf: buf.clone(),
            buf,
            base_period: flat.period,
            tick: 0,
            probes: vec![],
            io: vec![],
            wires: wires
                .iter()
                .map(|w| PlanWire {
                    src: w.src,
                    src_port: w.sp,
                    dst: w.dst,
                    dst_port: w.dp,
                    label: flat.wires[w.wire].src.to_string(),
                })
                .collect(),
            name: flat.name.clone(),
            subsystems: flat.subsystems.iter().map(|s| s.prefix.clone()).collect(),
            schedule: Default::default(),
            cont: None,
            bounds: Vec::new(),
            // The diagram's own files first (in load order), then what its blocks read.
            inputs: flat
                .files
                .iter()
                .map(|f| crate::files::Input::of(&f.path, f.text.as_bytes()))
                .chain(inputs.inputs())
                .collect(),
        };
        plan.schedule = Schedule::new(&plan);
        let world_io: Vec<bool> = flat
            .blocks
            .iter()
            .map(|b| b.io.as_ref().is_some_and(|io| !io.boundary))
            .collect();
        match Continuous::new(&plan, plan.schedule.output_steps(), flat.solver, &world_io) {
            Ok(c) => plan.cont = c.map(Box::new),
            Err(e) => {
                let d = Diagnostic::new(Code::BadSolver, e.message).hint(e.hint);
                return Err(vec![match e.block {
                    Some(b) => flat.diag_at(d, flat.blocks[b].origin),
                    // A setting from the command line has no line in the file to point at.
                    None if flat.solver_from_set => d,
                    None => flat.diag_at(d, flat.solver_origin),
                }]);
            }
        }
        Ok(plan)
    }
}

pub(super) fn parent(id: &str) -> &str {
    id.rsplit_once('/').map_or(id, |(p, _)| p)
}

/// Finds the ports of endpoint `e`: an output when `source`, else an input. Reports unknown blocks and ports.
pub(super) fn resolve(
    ck: &mut Checker,
    index: &HashMap<&str, usize>,
    specs: &[Option<BlockSpec>],
    e: &Endpoint,
    o: Origin,
    source: bool,
) -> Option<(usize, usize)> {
    let Some(&b) = index.get(e.block.as_str()) else {
        // A subsystem whose port is not exposed keeps the subsystem's own id.
        if ck.flat.subsystems.iter().any(|s| s.prefix == e.block) {
            ck.unexposed_port(e, o, source);
        } else {
            ck.unknown_block(e, o, index);
        }
        return None;
    };
    let spec = specs[b].as_ref()?;
    let (ports, other) = if source {
        (&spec.outputs, &spec.inputs)
    } else {
        (&spec.inputs, &spec.outputs)
    };
    match ports.iter().position(|p| p.name == e.port) {
        Some(i) => Some((b, i)),
        None => {
            ck.unknown_port(b, e, o, ports, other, source);
            None
        }
    }
}
