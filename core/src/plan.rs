//! Planning: instantiate the blocks of a flattened diagram, check every port, shape, unit and loop, order the
//! blocks, and lay every signal out in one preallocated buffer.
//!
//! Validation collects *all* problems before giving up, so a user fixes a diagram in one pass.

use crate::block::{Block, BlockSpec, Inputs, Outputs, PortShape, PortSpec, Slot, Tick};
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::flatten::{Endpoint, Flat, FlatBlock, FlatWire, IoDecl, Origin};
use crate::registry::{BuildCtx, Registry};
use crate::shape::Shape;

use crate::suggest;
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::{HashMap, HashSet, VecDeque};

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
    pub(crate) schedule: crate::exec::Schedule,
    /// The integrator of the continuous states, for a diagram that has some.
    pub(crate) cont: Option<Box<crate::solver::Continuous>>,
}

/// The `Io` block of the top level: the adapter writes its outputs and reads its inputs.
#[derive(Clone)]
struct IoBlock {
    spec: BlockSpec,
}

impl Block for IoBlock {
    fn spec(&self) -> BlockSpec {
        self.spec.clone()
    }
    fn output(&mut self, _: &Tick, _: &Inputs, _: &mut Outputs) {}
    fn has_update(&self) -> bool {
        false
    }
    /// The adapter's values are exogenous: constant in a linear model unless perturbed by name.
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<crate::Jacobian> {
        let m = self.spec.inputs.iter().map(shape_len).sum();
        let p = self.spec.outputs.iter().map(shape_len).sum();
        Some(crate::Jacobian::zeros(0, m, p))
    }
}

/// The boundary of an inlined subsystem: each exposed port passes straight through.
#[derive(Clone)]
struct Boundary {
    spec: BlockSpec,
}

impl Block for Boundary {
    fn spec(&self) -> BlockSpec {
        self.spec.clone()
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        for i in 0..u.len() {
            y.set(i, u.get(i));
        }
    }
    fn has_update(&self) -> bool {
        false
    }
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<crate::Jacobian> {
        let m: usize = self.spec.inputs.iter().map(shape_len).sum();
        let mut j = crate::Jacobian::zeros(0, m, m);
        for i in 0..m {
            j.d[i * m + i] = 1.0;
        }
        Some(j)
    }
}

fn io_block(io: &IoDecl) -> Box<dyn Block> {
    if io.boundary {
        let ports: Vec<&(String, Shape)> = io.outputs.iter().chain(io.inputs.iter()).collect();
        Box::new(Boundary {
            spec: BlockSpec {
                inputs: ports.iter().map(|(n, s)| PortSpec::input(n, *s)).collect(),
                outputs: ports.iter().map(|(n, s)| PortSpec::output(n, *s)).collect(),
            },
        })
    } else {
        Box::new(IoBlock {
            spec: BlockSpec {
                inputs: io
                    .inputs
                    .iter()
                    .map(|(n, s)| {
                        PortSpec::input(n, *s)
                            .no_feedthrough()
                            .doc("read by the I/O adapter")
                    })
                    .collect(),
                outputs: io
                    .outputs
                    .iter()
                    .map(|(n, s)| PortSpec::output(n, *s).doc("written by the I/O adapter"))
                    .collect(),
            },
        })
    }
}

fn port_list(ports: &[PortSpec]) -> String {
    if ports.is_empty() {
        "none".into()
    } else {
        ports
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn local_id(id: &str) -> &str {
    id.rsplit('/').next().unwrap_or(id)
}

/// Reports problems, each anchored in the file and span it comes from.
struct Checker<'a> {
    flat: &'a Flat,
    diags: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn push(&mut self, d: Diagnostic, o: Origin) {
        self.diags.push(self.flat.diag_at(d, o));
    }
    fn param_origin(&self, b: &FlatBlock, param: Option<&str>) -> Origin {
        let l = &self.flat.locations[b.origin.file];
        let span = param.and_then(|p| l.param(local_id(&b.id), p));
        Origin {
            file: b.origin.file,
            span: span.unwrap_or(b.origin.span),
        }
    }
}

/// A wire after resolution: both ends as port indices, and the wire of [`Flat::wires`] it comes from (for messages).
struct Resolved {
    src: usize,
    sp: usize,
    sel: Option<(usize, usize)>,
    dst: usize,
    dp: usize,
    wire: usize,
}

/// What the stages of [`build`] hand on to each other.
///
/// A block whose spec is `None` failed, or depends on one that failed: its cause is already reported, so later
/// stages skip it rather than add follow-on errors (one mistake, one diagnostic).
struct Builder<'a> {
    flat: &'a Flat,
    ck: Checker<'a>,
    /// Per block: the instance, `None` when it could not be built.
    blocks: Vec<Option<Box<dyn Block>>>,
    /// Per block: its ports, `None` when it failed or was given up on.
    specs: Vec<Option<BlockSpec>>,
    /// Block id → index.
    index: HashMap<&'a str, usize>,
    wires: Vec<Resolved>,
    /// `(block, input)` → index into `wires` of the one wire driving it.
    driver: HashMap<(usize, usize), usize>,
    /// Inputs wired from a block that failed to build: not reported as unconnected, and not shape-checked.
    poisoned_inputs: HashSet<(usize, usize)>,
    /// Direct-feedthrough edges: node `i` is block `i`, an edge's weight indexes `wires`.
    graph: DiGraph<usize, usize>,
    /// Per block: it sits on an algebraic loop (already reported).
    in_loop: Vec<bool>,
}

/// Builds a plan from a flattened diagram. Returns every problem found.
///
/// The stages run in this order, and so do the diagnostics they report; the schedule and the buffer are only made
/// when no check failed.
pub fn build(flat: &Flat, reg: &Registry, seed: u64) -> Result<Plan, Vec<Diagnostic>> {
    let mut b = Builder::new(flat);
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
    Ok(plan)
}

impl<'a> Builder<'a> {
    fn new(flat: &'a Flat) -> Self {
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
        }
    }

    /// One instance per block (an `Io` block becomes an adapter binding or a subsystem's pass-through); reports
    /// unknown kinds and every bad parameter.
    fn instantiate_blocks(&mut self, reg: &Registry, seed: u64) {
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

    fn instantiate(&mut self, b: &FlatBlock, reg: &Registry, seed: u64) -> Option<Box<dyn Block>> {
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
    fn resolve_wires(&mut self) {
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
    fn check_unconnected_inputs(&mut self) {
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
    fn find_algebraic_loops(&mut self) {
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
    fn infer_shapes(&mut self) {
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
    fn infer_block(&mut self, b: usize, done: &[bool]) -> bool {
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
    fn poisoned(&self, b: usize, done: &[bool]) -> bool {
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
    fn input_shapes(&self, b: usize) -> Option<Vec<Shape>> {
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
    fn check_wires(&mut self) {
        for w in &self.wires {
            let (Some(ss), Some(ds)) = (&self.specs[w.src], &self.specs[w.dst]) else {
                continue;
            };
            self.ck.check_wire(w, &ss.outputs[w.sp], &ds.inputs[w.dp]);
        }
    }

    /// A signal or a plan too large to allocate is a diagnostic, not an out-of-memory abort.
    fn check_sizes(&mut self) {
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
    fn into_plan(self) -> Result<Plan, Vec<Diagnostic>> {
        let Builder {
            flat,
            ck,
            blocks,
            specs,
            wires,
            driver,
            graph,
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
        };
        plan.schedule = crate::exec::Schedule::new(&plan);
        let world_io: Vec<bool> = flat
            .blocks
            .iter()
            .map(|b| b.io.as_ref().is_some_and(|io| !io.boundary))
            .collect();
        match crate::solver::Continuous::new(
            &plan,
            plan.schedule.output_steps(),
            flat.solver,
            &world_io,
        ) {
            Ok(c) => plan.cont = c.map(Box::new),
            Err(e) => {
                let d = Diagnostic::new(Code::BadSolver, e.message).hint(e.hint);
                let o = e
                    .block
                    .map_or(flat.solver_origin, |b| flat.blocks[b].origin);
                return Err(vec![flat.diag_at(d, o)]);
            }
        }
        Ok(plan)
    }
}

/// Where every signal lives in the plan's buffer: zeros first (read by unconnected optional inputs, and by the
/// output phase for an input wired from its own block), as wide as the widest input, then each block's outputs
/// contiguously, in block order; an input reads its driver's slot, or a selection of it.
struct Layout {
    /// Length of the whole buffer.
    len: usize,
    out_region: Vec<(usize, usize)>,
    out_range: Vec<(usize, usize)>,
    out_rel: Vec<Slot>,
    out_abs: Vec<Slot>,
    in_range: Vec<(usize, usize)>,
    in_slots: Vec<Slot>,
    in_slots_out: Vec<Slot>,
}

impl Layout {
    fn new(
        specs: &[BlockSpec],
        wires: &[Resolved],
        driver: &HashMap<(usize, usize), usize>,
    ) -> Layout {
        let zeros_len = specs
            .iter()
            .flat_map(|s| s.inputs.iter().map(shape_len))
            .max()
            .unwrap_or(0)
            .max(1);
        let mut l = Layout {
            len: zeros_len,
            out_region: vec![],
            out_range: vec![],
            out_rel: vec![],
            out_abs: vec![],
            in_range: vec![],
            in_slots: vec![],
            in_slots_out: vec![],
        };
        l.lay_out_outputs(specs);
        l.lay_out_inputs(specs, wires, driver);
        l
    }

    fn lay_out_outputs(&mut self, specs: &[BlockSpec]) {
        for s in specs {
            let start = self.len;
            let r0 = self.out_rel.len();
            for p in &s.outputs {
                let len = shape_len(p);
                self.out_rel.push(Slot {
                    offset: self.len - start,
                    len,
                });
                self.out_abs.push(Slot {
                    offset: self.len,
                    len,
                });
                self.len += len;
            }
            self.out_region.push((start, self.len));
            self.out_range.push((r0, self.out_rel.len()));
        }
    }

    fn lay_out_inputs(
        &mut self,
        specs: &[BlockSpec],
        wires: &[Resolved],
        driver: &HashMap<(usize, usize), usize>,
    ) {
        for (b, s) in specs.iter().enumerate() {
            let r0 = self.in_slots.len();
            for (i, p) in s.inputs.iter().enumerate() {
                let slot = match driver.get(&(b, i)) {
                    Some(&w) => {
                        let w = &wires[w];
                        let base = self.out_abs[self.out_range[w.src].0 + w.sp];
                        match w.sel {
                            Some((a, e)) => Slot {
                                offset: base.offset + a,
                                len: e - a,
                            },
                            None => base,
                        }
                    }
                    None => Slot {
                        offset: 0,
                        len: shape_len(p),
                    },
                };
                self.in_slots.push(slot);
                let (o0, o1) = self.out_region[b];
                let own = slot.offset < o1 && slot.offset + slot.len > o0;
                self.in_slots_out.push(if own {
                    Slot {
                        offset: 0,
                        len: slot.len,
                    }
                } else {
                    slot
                });
            }
            self.in_range.push((r0, self.in_slots.len()));
        }
    }
}

impl Plan {
    /// The ports of each top-level `Io` block, for the I/O adapter.
    fn bind_io(&mut self, flat: &Flat) {
        for (b, fb) in flat.blocks.iter().enumerate() {
            let Some(io) = &fb.io else { continue };
            if io.boundary {
                continue;
            }
            let s = &self.specs[b];
            let (r0, _) = self.in_range[b];
            let (o0, _) = self.out_range[b];
            let binding = IoBinding {
                block: fb.id.clone(),
                inputs: s
                    .inputs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.name.clone(), self.in_slots[r0 + i]))
                    .collect(),
                outputs: s
                    .outputs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.name.clone(), self.out_abs[o0 + i]))
                    .collect(),
            };
            self.io.push(binding);
        }
    }

    /// One column per element of every probe; reports the probes that name no signal.
    fn bind_probes(&mut self, flat: &Flat) -> Result<(), Vec<Diagnostic>> {
        let mut diags = vec![];
        for (k, (p, o)) in flat.probes.iter().enumerate() {
            match self.probe_slot(p) {
                Ok(slot) => {
                    // Columns are named as the user wrote the probe (a part's port, not its pass-through block).
                    let shown = flat.probe_labels.get(k).unwrap_or(p);
                    let e = Endpoint::parse(shown)
                        .or_else(|_| Endpoint::parse(p))
                        .expect("parsed at flatten");
                    let first = e.sel.map_or(0, |s| s.0);
                    let base = format!("{}.{}", e.block, e.port);
                    self.probes.push(Probe {
                        name: p.clone(),
                        slot,
                        columns: (0..slot.len)
                            .map(|k| ProbeColumn {
                                name: format!("{base}[{}]", first + k),
                                offset: slot.offset + k,
                            })
                            .collect(),
                    });
                }
                Err(msg) => diags.push(
                    flat.diag_at(
                        Diagnostic::new(Code::UnknownPort, msg)
                            .hint("probe an output (`block.y`) or a connected input"),
                        *o,
                    ),
                ),
            }
        }
        if diags.is_empty() {
            Ok(())
        } else {
            Err(diags)
        }
    }
}

/// The shape a port declares, `None` while inferred.
fn fixed(p: &PortSpec) -> Option<Shape> {
    match p.shape {
        PortShape::Fixed(s) => Some(s),
        PortShape::Inferred => None,
    }
}

/// Elements of a port as laid out (0 for an inferred one; every port is fixed by then).
fn shape_len(p: &PortSpec) -> usize {
    fixed(p).map_or(0, |s| s.len())
}

/// Elements of a shape, saturating: sizes are checked against the limits before anything is multiplied for real.
fn elements(s: Shape) -> usize {
    s.rows.saturating_mul(s.cols)
}

/// The shape a wire delivers: its source's, or that of the selection.
fn sel_shape(s: Shape, sel: Option<(usize, usize)>) -> Shape {
    match sel {
        Some((a, b)) => Shape::vector(b - a),
        None => s,
    }
}

fn parent(id: &str) -> &str {
    id.rsplit_once('/').map_or(id, |(p, _)| p)
}

/// Finds the ports of endpoint `e`: an output when `source`, else an input. Reports unknown blocks and ports.
fn resolve(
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

/// The diagnostics of planning, one method per kind of problem, in the words the tests and docs quote.
impl Checker<'_> {
    fn unknown_kind(&mut self, b: &FlatBlock, reg: &Registry) {
        let hint = match suggest::closest(&b.kind, reg.names()) {
            Some(s) => format!("did you mean `{s}`? (`ctrlgraph blocks` lists every kind)"),
            None => "`ctrlgraph blocks` lists every kind".to_string(),
        };
        let o = Origin {
            file: b.origin.file,
            span: self.flat.locations[b.origin.file]
                .block(local_id(&b.id))
                .map_or(b.origin.span, |x| x.kind_span),
        };
        self.push(
            Diagnostic::new(
                Code::UnknownKind,
                format!("block `{}`: unknown block kind `{}`", b.id, b.kind),
            )
            .hint(hint),
            o,
        );
    }

    fn param_error(&mut self, b: &FlatBlock, e: crate::params::ParamError) {
        // The code follows the error's kind, never its wording.
        let mut d = Diagnostic::new(
            e.code(),
            format!("block `{}` ({}): {}", b.id, b.kind, e.message),
        );
        if let Some(h) = e.hint {
            d = d.hint(h);
        }
        let o = self.param_origin(b, e.param.as_deref());
        self.push(d, o);
    }

    fn driven_twice(&mut self, w: &FlatWire, first: &FlatWire) {
        self.push(
            Diagnostic::new(
                Code::InputDrivenTwice,
                format!(
                    "input `{}` is driven twice: by `{}` and by `{}`",
                    w.dst, first.src, w.src
                ),
            )
            .hint("an input takes exactly one wire; add the signals with a `Sum` block first"),
            w.dst_origin,
        );
    }

    fn unconnected_input(&mut self, fb: &FlatBlock, p: &PortSpec) {
        let hint = if fb.io.as_ref().is_some_and(|io| io.boundary) {
            format!(
                "this is a port of subsystem `{}`: wire it inside the part or from outside",
                parent(&fb.id)
            )
        } else {
            format!(
                "wire a signal to it, e.g. `(\"other.y\", \"{}.{}\")`",
                fb.id, p.name
            )
        };
        self.push(
            Diagnostic::new(
                Code::UnconnectedInput,
                format!("input `{}.{}` is not connected", fb.id, p.name),
            )
            .hint(hint),
            fb.origin,
        );
    }

    /// `path`: the wires of the loop in order, anchored at the destination of the first.
    fn algebraic_loop(&mut self, path: &[&Resolved]) {
        let mut text = String::new();
        for (n, w) in path.iter().enumerate() {
            let fw = &self.flat.wires[w.wire];
            if n == 0 {
                text.push_str(&format!("{}", fw.src));
            } else {
                text.push_str(&format!(" → {}", fw.src));
            }
            text.push_str(&format!(" → {}", fw.dst));
        }
        let first = &self.flat.wires[path[0].wire];
        self.push(
            Diagnostic::new(Code::AlgebraicLoop, format!("algebraic loop: {text}"))
                .hint("every block on this loop feeds its input straight through to its output; insert a `UnitDelay` (or a block with state) on one of the wires"),
            first.dst_origin,
        );
    }

    fn infer_failed(&mut self, fb: &FlatBlock, msg: &str) {
        self.push(
            Diagnostic::new(
                Code::ShapeMismatch,
                format!("block `{}` ({}): {msg}", fb.id, fb.kind),
            )
            .hint("check the sizes of the signals wired to it"),
            fb.origin,
        );
    }

    fn shape_unresolved(&mut self, fb: &FlatBlock) {
        self.push(
            Diagnostic::new(
                Code::ShapeUnresolved,
                format!("block `{}` ({}): the shapes of its signals cannot be inferred", fb.id, fb.kind),
            )
            .hint("it sits in a loop of blocks whose sizes all depend on each other; give one of them an explicit size (e.g. `UnitDelay(initial: [0, 0])`)"),
            fb.origin,
        );
    }

    /// The checks of one wire from output `sp` to input `dp`; a selection past the end is the only report then.
    fn check_wire(&mut self, w: &Resolved, sp: &PortSpec, dp: &PortSpec) {
        let fw = &self.flat.wires[w.wire];
        let (Some(s_shape), Some(d_shape)) = (fixed(sp), fixed(dp)) else {
            return;
        };
        if let Some((_, end)) = w.sel {
            if end > s_shape.len() {
                self.push(
                    Diagnostic::new(
                        Code::BadSelection,
                        format!(
                            "`{}` selects past the end of `{}.{}`, which has shape {s_shape}",
                            fw.src, fw.src.block, fw.src.port
                        ),
                    )
                    .hint(format!("valid indices are 0..{}", s_shape.len())),
                    fw.src_origin,
                );
                return;
            }
        }
        let s_eff = sel_shape(s_shape, w.sel);
        if s_eff != d_shape {
            self.push(
                Diagnostic::new(
                    Code::ShapeMismatch,
                    format!("wire `{}` → `{}`: shape mismatch, the source is {s_eff} but the input expects {d_shape}", fw.src, fw.dst),
                )
                .hint(if s_eff.len() > d_shape.len() {
                    format!("select elements on the source, e.g. `\"{}.{}[0..{}]\"`", fw.src.block, fw.src.port, d_shape.len())
                } else {
                    "use a `Concat` block to build a larger signal".to_string()
                }),
                fw.dst_origin,
            );
        }
        if let (Some(a), Some(b)) = (sp.unit, dp.unit) {
            if a != b {
                self.push(
                    Diagnostic::new(
                        Code::UnitMismatch,
                        format!("wire `{}` → `{}`: unit mismatch, `{a}` into an input that expects `{b}`", fw.src, fw.dst),
                    )
                    .hint("wire a signal of the quantity the input expects, or convert it with a block (e.g. `InputMap` turns an accel into a cmd)"),
                    fw.dst_origin,
                );
            }
        }
    }

    fn signal_too_large(&mut self, fb: &FlatBlock, p: &PortSpec, len: usize) {
        self.push(
            Diagnostic::new(
                Code::SignalTooLarge,
                format!(
                    "`{}.{}` has {len} elements; a signal has at most {}",
                    fb.id,
                    p.name,
                    crate::block::MAX_WIDTH
                ),
            )
            .hint("check the sizes given to this block and to the blocks feeding it"),
            fb.origin,
        );
    }

    /// Not anchored: the whole diagram is too large, not one place in it.
    fn plan_too_large(&mut self, total: usize) {
        self.diags.push(
            Diagnostic::new(
                Code::PlanTooLarge,
                format!(
                    "the diagram's signals add up to {total} elements, more than the limit of {}",
                    crate::block::MAX_BUFFER
                ),
            )
            .hint("split the diagram, or check for a block size with extra digits"),
        );
    }

    /// `e` names a subsystem, but none of the ports that subsystem exposes.
    fn unexposed_port(&mut self, e: &Endpoint, o: Origin, source: bool) {
        let prefix = format!("{}/", e.block);
        let exposed: Vec<String> = self
            .flat
            .blocks
            .iter()
            .filter(|b| b.id.starts_with(&prefix) && b.io.as_ref().is_some_and(|i| i.boundary))
            .flat_map(|b| {
                let io = b.io.as_ref().expect("filtered");
                let v: &Vec<(String, Shape)> = if source { &io.inputs } else { &io.outputs };
                v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>()
            })
            .collect();
        self.push(
            Diagnostic::new(
                Code::UnknownPort,
                format!(
                    "unknown {} `{}.{}`: subsystem `{}` exposes {}: {}",
                    if source { "output" } else { "input" },
                    e.block,
                    e.port,
                    e.block,
                    if source { "outputs" } else { "inputs" },
                    if exposed.is_empty() {
                        "none".into()
                    } else {
                        exposed.join(", ")
                    }
                ),
            )
            .hint("a part exposes the ports of its `Io` blocks"),
            o,
        );
    }

    fn unknown_block(&mut self, e: &Endpoint, o: Origin, index: &HashMap<&str, usize>) {
        let ids: Vec<&str> = index.keys().copied().collect();
        let hint = match suggest::closest(&e.block, ids.iter().copied()) {
            Some(s) => format!("did you mean `{s}`?"),
            None => "declare the block in `blocks: { … }` first".into(),
        };
        self.push(
            Diagnostic::new(
                Code::UnknownBlock,
                format!("wire end `{e}`: no block `{}`", e.block),
            )
            .hint(hint),
            o,
        );
    }

    /// Block `b` has no port `e.port` among `ports` (its outputs when `source`); `other` are the rest.
    fn unknown_port(
        &mut self,
        b: usize,
        e: &Endpoint,
        o: Origin,
        ports: &[PortSpec],
        other: &[PortSpec],
        source: bool,
    ) {
        let kind = &self.flat.blocks[b].kind;
        let what = if source { "output" } else { "input" };
        let mut hint = format!("`{kind}` has {what}s: {}", port_list(ports));
        if other.iter().any(|p| p.name == e.port) {
            hint = format!(
                "`{}.{}` is an {}; wires go from an output to an input. {hint}",
                e.block,
                e.port,
                if source { "input" } else { "output" }
            );
        } else if let Some(s) = suggest::closest(&e.port, ports.iter().map(|p| p.name.as_str())) {
            hint = format!("did you mean `{}.{s}`? {hint}", e.block);
        }
        self.push(
            Diagnostic::new(
                Code::UnknownPort,
                format!("unknown {what} `{}.{}`", e.block, e.port),
            )
            .hint(hint),
            o,
        );
    }
}

/// A cycle (as edges) inside a strongly connected component.
fn cycle_in(g: &DiGraph<usize, usize>, scc: &[NodeIndex]) -> Vec<petgraph::graph::EdgeIndex> {
    use petgraph::visit::EdgeRef;
    let start = *scc.iter().min().expect("non-empty");
    if let Some(e) = g.find_edge(start, start) {
        return vec![e];
    }
    // BFS from start back to start, staying in the component; gives a shortest loop through `start`.
    let mut prev: HashMap<NodeIndex, petgraph::graph::EdgeIndex> = HashMap::new();
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(n) = queue.pop_front() {
        let mut edges: Vec<_> = g.edges(n).collect();
        edges.sort_by_key(|e| e.id());
        for e in edges {
            let t = e.target();
            if !scc.contains(&t) {
                continue;
            }
            if t == start {
                let mut path = vec![e.id()];
                let mut cur = n;
                while cur != start {
                    let pe = prev[&cur];
                    path.push(pe);
                    cur = g.edge_endpoints(pe).expect("edge").0;
                }
                path.reverse();
                return path;
            }
            if let std::collections::hash_map::Entry::Vacant(v) = prev.entry(t) {
                v.insert(e.id());
                queue.push_back(t);
            }
        }
    }
    vec![]
}
