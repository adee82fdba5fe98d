//! Planning: instantiate the blocks of a flattened diagram, check every port, shape, unit and loop, order the
//! blocks, and lay every signal out in one preallocated buffer.
//!
//! Validation collects *all* problems before giving up, so a user fixes a diagram in one pass.

use crate::block::{Block, BlockSpec, Inputs, Outputs, PortShape, PortSpec, Slot, Tick};
use crate::diag::Diagnostic;
use crate::flatten::{Endpoint, Flat, FlatBlock, IoDecl, Origin};
use crate::registry::{BuildCtx, Registry};
use crate::shape::Shape;

use crate::suggest;
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::HashMap;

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
    /// Per block: range into `in_slots`.
    pub(crate) in_range: Vec<(usize, usize)>,
    pub(crate) in_slots: Vec<Slot>,
    /// Per block: outputs region `[start, end)` in `buf`.
    pub(crate) out_region: Vec<(usize, usize)>,
    /// Per block: range into `out_rel` / `out_abs`.
    pub(crate) out_range: Vec<(usize, usize)>,
    pub(crate) out_rel: Vec<Slot>,
    pub(crate) out_abs: Vec<Slot>,
    pub(crate) buf: Vec<f64>,
    pub(crate) initial_buf: Vec<f64>,
    pub(crate) zeros: Vec<f64>,
    pub(crate) base_period: f64,
    pub(crate) tick: u64,
    pub(crate) probes: Vec<Probe>,
    pub(crate) io: Vec<IoBinding>,
    pub(crate) wires: Vec<PlanWire>,
    pub(crate) name: String,
    pub(crate) subsystems: Vec<String>,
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

struct Checker<'a> {
    flat: &'a Flat,
    locs: &'a [crate::source::Locations],
    diags: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn push(&mut self, d: Diagnostic, o: Origin) {
        self.diags.push(self.flat.diag_at(d, o));
    }
    fn param_origin(&self, b: &FlatBlock, param: Option<&str>) -> Origin {
        let l = &self.locs[b.origin.file];
        let span = param.and_then(|p| l.param(local_id(&b.id), p));
        Origin {
            file: b.origin.file,
            span: span.unwrap_or(b.origin.span),
        }
    }
}

/// Builds a plan from a flattened diagram. Returns every problem found.
pub fn build(flat: &Flat, reg: &Registry, seed: u64) -> Result<Plan, Vec<Diagnostic>> {
    let mut ck = Checker {
        flat,
        locs: &flat.locations,
        diags: vec![],
    };
    // 1. Instantiate.
    let mut blocks: Vec<Option<Box<dyn Block>>> = Vec::with_capacity(flat.blocks.len());
    for b in &flat.blocks {
        if let Some(io) = &b.io {
            blocks.push(Some(io_block(io)));
            continue;
        }
        let Some(kind) = reg.get(&b.kind) else {
            let hint = match suggest::closest(&b.kind, reg.names()) {
                Some(s) => format!("did you mean `{s}`? (`ctrlgraph blocks` lists every kind)"),
                None => "`ctrlgraph blocks` lists every kind".to_string(),
            };
            let o = {
                let l = &ck.locs[b.origin.file];
                Origin {
                    file: b.origin.file,
                    span: l
                        .block(local_id(&b.id))
                        .map_or(b.origin.span, |x| x.kind_span),
                }
            };
            ck.push(
                Diagnostic::new(
                    "unknown-kind",
                    format!("block `{}`: unknown block kind `{}`", b.id, b.kind),
                )
                .hint(hint),
                o,
            );
            blocks.push(None);
            continue;
        };
        let ctx = BuildCtx {
            block_id: b.id.clone(),
            period: flat.period * b.every as f64,
            base_period: flat.period,
            seed,
            dir: b.dir.clone(),
        };
        match kind.build(&b.params, &ctx) {
            Ok(blk) => blocks.push(Some(blk)),
            Err(errs) => {
                for e in errs {
                    let code = if e.message.starts_with("unknown parameter") {
                        "unknown-param"
                    } else if e.message.starts_with("missing parameter") {
                        "missing-param"
                    } else {
                        "bad-param"
                    };
                    let mut d = Diagnostic::new(
                        code,
                        format!("block `{}` ({}): {}", b.id, b.kind, e.message),
                    );
                    if let Some(h) = e.hint {
                        d = d.hint(h);
                    }
                    let o = ck.param_origin(b, e.param.as_deref());
                    ck.push(d, o);
                }
                blocks.push(None);
            }
        }
    }
    let index: HashMap<&str, usize> = flat
        .blocks
        .iter()
        .enumerate()
        .map(|(i, b)| (b.id.as_str(), i))
        .collect();
    let mut specs: Vec<Option<BlockSpec>> = blocks
        .iter()
        .map(|b| b.as_ref().map(|b| b.spec()))
        .collect();

    // 2. Resolve wires.
    struct W {
        src: usize,
        sp: usize,
        sel: Option<(usize, usize)>,
        dst: usize,
        dp: usize,
        wire: usize,
    }
    let mut ws: Vec<W> = vec![];
    let mut driver: HashMap<(usize, usize), usize> = HashMap::new();
    // Inputs wired from a block that failed to build: not reported as unconnected, and not shape-checked.
    let mut poisoned_inputs: std::collections::HashSet<(usize, usize)> = Default::default();
    for (k, w) in flat.wires.iter().enumerate() {
        let s = resolve(&mut ck, &index, &specs, &w.src, w.src_origin, true);
        let d = resolve(&mut ck, &index, &specs, &w.dst, w.dst_origin, false);
        if let (None, Some(d)) = (s, d) {
            poisoned_inputs.insert(d);
        }
        if let (Some((sb, sp)), Some((db, dp))) = (s, d) {
            if let Some(&prev) = driver.get(&(db, dp)) {
                let first = &flat.wires[ws[prev].wire];
                ck.push(
                    Diagnostic::new(
                        "input-driven-twice",
                        format!(
                            "input `{}` is driven twice: by `{}` and by `{}`",
                            w.dst, first.src, w.src
                        ),
                    )
                    .hint(
                        "an input takes exactly one wire; add the signals with a `Sum` block first",
                    ),
                    w.dst_origin,
                );
                continue;
            }
            driver.insert((db, dp), ws.len());
            ws.push(W {
                src: sb,
                sp,
                sel: w.src.sel,
                dst: db,
                dp,
                wire: k,
            });
        }
    }
    // 3. Unconnected required inputs.
    for (b, spec) in specs.iter().enumerate() {
        let Some(spec) = spec else { continue };
        for (i, p) in spec.inputs.iter().enumerate() {
            if !p.optional && !driver.contains_key(&(b, i)) && !poisoned_inputs.contains(&(b, i)) {
                let fb = &flat.blocks[b];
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
                ck.push(
                    Diagnostic::new(
                        "unconnected-input",
                        format!("input `{}.{}` is not connected", fb.id, p.name),
                    )
                    .hint(hint),
                    fb.origin,
                );
            }
        }
    }
    // 6. Algebraic loops: cycles of direct-feedthrough edges.
    let mut g: DiGraph<usize, usize> = DiGraph::new();
    let nodes: Vec<NodeIndex> = (0..flat.blocks.len()).map(|i| g.add_node(i)).collect();
    for (k, w) in ws.iter().enumerate() {
        if let Some(ds) = &specs[w.dst] {
            if ds.inputs[w.dp].feedthrough {
                g.add_edge(nodes[w.src], nodes[w.dst], k);
            }
        }
    }
    let mut in_loop = vec![false; flat.blocks.len()];
    // kosaraju_scc is iterative: tarjan_scc recurses once per block of a chain and overflows the stack at ~1e5.
    for scc in petgraph::algo::kosaraju_scc(&g) {
        let self_loop = scc.len() == 1 && g.find_edge(scc[0], scc[0]).is_some();
        if scc.len() < 2 && !self_loop {
            continue;
        }
        for n in &scc {
            in_loop[g[*n]] = true;
        }
        let path = cycle_in(&g, &scc);
        let mut text = String::new();
        for (n, &e) in path.iter().enumerate() {
            let fw = &flat.wires[ws[g[e]].wire];
            if n == 0 {
                text.push_str(&format!("{}", fw.src));
            } else {
                text.push_str(&format!(" → {}", fw.src));
            }
            text.push_str(&format!(" → {}", fw.dst));
        }
        let first = &flat.wires[ws[g[path[0]]].wire];
        ck.push(
            Diagnostic::new("algebraic-loop", format!("algebraic loop: {text}"))
                .hint("every block on this loop feeds its input straight through to its output; insert a `UnitDelay` (or a block with state) on one of the wires"),
            first.dst_origin,
        );
    }
    // 4. Shape inference: a block with inferred ports learns its input shapes from its drivers.
    let sel_shape = |s: Shape, sel: Option<(usize, usize)>| match sel {
        Some((a, b)) => Shape::vector(b - a),
        None => s,
    };
    let fixed = |p: &PortSpec| match p.shape {
        PortShape::Fixed(s) => Some(s),
        PortShape::Inferred => None,
    };
    let mut done: Vec<bool> = specs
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
    // Worklist: a block is (re)visited when one of its drivers gets resolved, so a chain declared against the signal
    // flow costs O(N), not one pass over all blocks per link.
    let mut consumers: Vec<Vec<usize>> = vec![Vec::new(); specs.len()];
    for w in &ws {
        consumers[w.src].push(w.dst);
    }
    let mut queue: std::collections::VecDeque<usize> =
        (0..specs.len()).filter(|&b| !done[b]).collect();
    while let Some(b) = queue.pop_front() {
        {
            if done[b] {
                continue;
            }
            let spec = specs[b].as_ref().expect("not done implies built");
            // A block fed by a failed block, or missing a required input, is skipped silently: its cause is
            // already reported and a follow-on shape error would only confuse.
            let poisoned = spec
                .inputs
                .iter()
                .enumerate()
                .any(|(i, p)| match driver.get(&(b, i)) {
                    Some(&w) => specs[ws[w].src].is_none() && done[ws[w].src],
                    None => !p.optional || poisoned_inputs.contains(&(b, i)),
                });
            if poisoned || in_loop[b] {
                specs[b] = None;
                done[b] = true;
                queue.extend(consumers[b].iter().copied().filter(|&c| !done[c]));
                continue;
            }
            let mut shapes = Vec::with_capacity(spec.inputs.len());
            let mut ready = true;
            for (i, p) in spec.inputs.iter().enumerate() {
                let s = match driver.get(&(b, i)) {
                    Some(&w) => {
                        let w = &ws[w];
                        specs[w.src]
                            .as_ref()
                            .and_then(|s| fixed(&s.outputs[w.sp]))
                            .map(|s| sel_shape(s, w.sel))
                    }
                    None => Some(fixed(p).unwrap_or(Shape { rows: 0, cols: 0 })),
                };
                match s {
                    Some(s) => shapes.push(s),
                    None => ready = false,
                }
            }
            if !ready {
                continue;
            }
            let blk = blocks[b].as_mut().expect("built");
            match blk.infer(&shapes) {
                Ok(()) => {
                    specs[b] = Some(blk.spec());
                }
                Err(msg) => {
                    let fb = &flat.blocks[b];
                    ck.push(
                        Diagnostic::new(
                            "shape-mismatch",
                            format!("block `{}` ({}): {msg}", fb.id, fb.kind),
                        )
                        .hint("check the sizes of the signals wired to it"),
                        fb.origin,
                    );
                    specs[b] = None;
                }
            }
            done[b] = true;
            queue.extend(consumers[b].iter().copied().filter(|&c| !done[c]));
        }
    }
    for (b, d) in done.iter().enumerate() {
        if !d {
            let fb = &flat.blocks[b];
            ck.push(
                Diagnostic::new(
                    "shape-unresolved",
                    format!("block `{}` ({}): the shapes of its signals cannot be inferred", fb.id, fb.kind),
                )
                .hint("it sits in a loop of blocks whose sizes all depend on each other; give one of them an explicit size (e.g. `UnitDelay(initial: [0, 0])`)"),
                fb.origin,
            );
            specs[b] = None;
        }
    }
    // 5. Shapes, selections and units along each wire.
    for w in &ws {
        let (Some(ss), Some(ds)) = (&specs[w.src], &specs[w.dst]) else {
            continue;
        };
        let sp = &ss.outputs[w.sp];
        let dp = &ds.inputs[w.dp];
        let fw = &flat.wires[w.wire];
        let (Some(s_shape), Some(d_shape)) = (fixed(sp), fixed(dp)) else {
            continue;
        };
        if let Some((_, end)) = w.sel {
            if end > s_shape.len() {
                ck.push(
                    Diagnostic::new(
                        "bad-selection",
                        format!(
                            "`{}` selects past the end of `{}.{}`, which has shape {s_shape}",
                            fw.src, fw.src.block, fw.src.port
                        ),
                    )
                    .hint(format!("valid indices are 0..{}", s_shape.len())),
                    fw.src_origin,
                );
                continue;
            }
        }
        let s_eff = sel_shape(s_shape, w.sel);
        if s_eff != d_shape {
            ck.push(
                Diagnostic::new(
                    "shape-mismatch",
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
                ck.push(
                    Diagnostic::new(
                        "unit-mismatch",
                        format!("wire `{}` → `{}`: unit mismatch, `{a}` into an input that expects `{b}`", fw.src, fw.dst),
                    )
                    .hint("wire a signal of the quantity the input expects, or convert it with a block (e.g. `InputMap` turns an accel into a cmd)"),
                    fw.dst_origin,
                );
            }
        }
    }
    // 5b. Sizes: a signal or a plan too large to allocate is a diagnostic, not an out-of-memory abort.
    let mut total = 0usize;
    for (b, s) in specs.iter().enumerate() {
        let Some(s) = s else { continue };
        for p in s.inputs.iter().chain(s.outputs.iter()) {
            let Some(len) = fixed(p).map(|s| s.rows.saturating_mul(s.cols)) else {
                continue;
            };
            if len > crate::block::MAX_WIDTH {
                let fb = &flat.blocks[b];
                ck.push(
                    Diagnostic::new(
                        "signal-too-large",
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
        }
        total = s.outputs.iter().fold(total, |t, p| {
            t.saturating_add(fixed(p).map_or(0, |s| s.rows.saturating_mul(s.cols)))
        });
    }
    if total > crate::block::MAX_BUFFER {
        ck.diags.push(
            Diagnostic::new(
                "plan-too-large",
                format!(
                    "the diagram's signals add up to {total} elements, more than the limit of {}",
                    crate::block::MAX_BUFFER
                ),
            )
            .hint("split the diagram, or check for a block size with extra digits"),
        );
    }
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
    let order: Vec<usize> = match petgraph::algo::toposort(&g, None) {
        Ok(o) => o.into_iter().map(|n| g[n]).collect(),
        Err(_) => unreachable!("cycles were reported above"),
    };

    // 7. Buffer layout: zeros first (read by unconnected optional inputs), then each block's outputs contiguously.
    let shape_len = |p: &PortSpec| fixed(p).map_or(0, |s| s.len());
    let zeros_len = specs
        .iter()
        .flat_map(|s| s.inputs.iter().map(shape_len))
        .max()
        .unwrap_or(0)
        .max(1);
    let mut off = zeros_len;
    let mut out_region = vec![];
    let mut out_range = vec![];
    let mut out_rel = vec![];
    let mut out_abs = vec![];
    for s in &specs {
        let start = off;
        let r0 = out_rel.len();
        for p in &s.outputs {
            let len = shape_len(p);
            out_rel.push(Slot {
                offset: off - start,
                len,
            });
            out_abs.push(Slot { offset: off, len });
            off += len;
        }
        out_region.push((start, off));
        out_range.push((r0, out_rel.len()));
    }
    let mut in_range = vec![];
    let mut in_slots = vec![];
    for (b, s) in specs.iter().enumerate() {
        let r0 = in_slots.len();
        for (i, p) in s.inputs.iter().enumerate() {
            let slot = match driver.get(&(b, i)) {
                Some(&w) => {
                    let w = &ws[w];
                    let base = out_abs[out_range[w.src].0 + w.sp];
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
            in_slots.push(slot);
        }
        in_range.push((r0, in_slots.len()));
    }
    let buf = vec![0.0; off];
    let mut plan = Plan {
        blocks,
        ids: flat.blocks.iter().map(|b| b.id.clone()).collect(),
        kinds: flat.blocks.iter().map(|b| b.kind.clone()).collect(),
        every: flat.blocks.iter().map(|b| b.every).collect(),
        specs,
        order,
        in_range,
        in_slots,
        out_region,
        out_range,
        out_rel,
        out_abs,
        initial_buf: buf.clone(),
        buf,
        zeros: vec![0.0; zeros_len],
        base_period: flat.period,
        tick: 0,
        probes: vec![],
        io: vec![],
        wires: ws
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
    };
    // 8. Probes and I/O bindings.
    let mut diags = vec![];
    for (p, o) in &flat.probes {
        match plan.probe_slot(p) {
            Ok(slot) => {
                let e = Endpoint::parse(p).expect("parsed at flatten");
                let first = e.sel.map_or(0, |s| s.0);
                let base = format!("{}.{}", e.block, e.port);
                plan.probes.push(Probe {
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
                    Diagnostic::new("unknown-port", msg)
                        .hint("probe an output (`block.y`) or a connected input"),
                    *o,
                ),
            ),
        }
    }
    for (b, fb) in flat.blocks.iter().enumerate() {
        if let Some(io) = &fb.io {
            if io.boundary {
                continue;
            }
            let s = &plan.specs[b];
            let (r0, _) = plan.in_range[b];
            let (o0, _) = plan.out_range[b];
            plan.io.push(IoBinding {
                block: fb.id.clone(),
                inputs: s
                    .inputs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.name.clone(), plan.in_slots[r0 + i]))
                    .collect(),
                outputs: s
                    .outputs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.name.clone(), plan.out_abs[o0 + i]))
                    .collect(),
            });
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    Ok(plan)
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
            let exposed: Vec<String> = ck
                .flat
                .blocks
                .iter()
                .filter(|b| {
                    b.id.starts_with(&format!("{}/", e.block))
                        && b.io.as_ref().is_some_and(|i| i.boundary)
                })
                .flat_map(|b| {
                    let io = b.io.as_ref().expect("filtered");
                    let v: &Vec<(String, Shape)> = if source { &io.inputs } else { &io.outputs };
                    v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>()
                })
                .collect();
            ck.push(
                Diagnostic::new(
                    "unknown-port",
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
            return None;
        }
        let ids: Vec<&str> = index.keys().copied().collect();
        let hint = match suggest::closest(&e.block, ids.iter().copied()) {
            Some(s) => format!("did you mean `{s}`?"),
            None => "declare the block in `blocks: { … }` first".into(),
        };
        ck.push(
            Diagnostic::new(
                "unknown-block",
                format!("wire end `{e}`: no block `{}`", e.block),
            )
            .hint(hint),
            o,
        );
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
            let kind = &ck.flat.blocks[b].kind;
            let what = if source { "output" } else { "input" };
            let mut hint = format!("`{kind}` has {what}s: {}", port_list(ports));
            if other.iter().any(|p| p.name == e.port) {
                hint = format!(
                    "`{}.{}` is an {}; wires go from an output to an input. {hint}",
                    e.block,
                    e.port,
                    if source { "input" } else { "output" }
                );
            } else if let Some(s) = suggest::closest(&e.port, ports.iter().map(|p| p.name.as_str()))
            {
                hint = format!("did you mean `{}.{s}`? {hint}", e.block);
            }
            ck.push(
                Diagnostic::new(
                    "unknown-port",
                    format!("unknown {what} `{}.{}`", e.block, e.port),
                )
                .hint(hint),
                o,
            );
            None
        }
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
