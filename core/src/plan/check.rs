//! The diagnostics of planning: a [`Checker`] with one method per kind of problem, each anchored in the file and
//! span the problem comes from.

use super::build::{parent, Resolved};
use super::layout::{fixed, sel_shape};
use crate::block::PortSpec;
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::Endpoint;
use crate::flatten::{Flat, FlatBlock, FlatWire, Origin};
use crate::registry::Registry;
use crate::shape::Shape;
use crate::suggest;
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::HashMap;

pub(super) fn port_list(ports: &[PortSpec]) -> String {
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

pub(super) fn local_id(id: &str) -> &str {
    id.rsplit('/').next().unwrap_or(id)
}

/// Reports problems, each anchored in the file and span it comes from.
pub(super) struct Checker<'a> {
    pub(super) flat: &'a Flat,
    pub(super) diags: Vec<Diagnostic>,
}

impl Checker<'_> {
    pub(super) fn push(&mut self, d: Diagnostic, o: Origin) {
        self.diags.push(self.flat.diag_at(d, o));
    }
    pub(super) fn param_origin(&self, b: &FlatBlock, param: Option<&str>) -> Origin {
        let l = &self.flat.locations[b.origin.file];
        let span = param.and_then(|p| l.param(local_id(&b.id), p));
        Origin {
            file: b.origin.file,
            span: span.unwrap_or(b.origin.span),
        }
    }
}

/// The diagnostics of planning, one method per kind of problem, in the words the tests and docs quote.
impl Checker<'_> {
    pub(super) fn unknown_kind(&mut self, b: &FlatBlock, reg: &Registry) {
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

    pub(super) fn param_error(&mut self, b: &FlatBlock, e: crate::params::ParamError) {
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

    pub(super) fn driven_twice(&mut self, w: &FlatWire, first: &FlatWire) {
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

    pub(super) fn unconnected_input(&mut self, fb: &FlatBlock, p: &PortSpec) {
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
    pub(super) fn algebraic_loop(&mut self, path: &[&Resolved]) {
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

    pub(super) fn infer_failed(&mut self, fb: &FlatBlock, msg: &str) {
        self.push(
            Diagnostic::new(
                Code::ShapeMismatch,
                format!("block `{}` ({}): {msg}", fb.id, fb.kind),
            )
            .hint("check the sizes of the signals wired to it"),
            fb.origin,
        );
    }

    pub(super) fn shape_unresolved(&mut self, fb: &FlatBlock) {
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
    pub(super) fn check_wire(&mut self, w: &Resolved, sp: &PortSpec, dp: &PortSpec) {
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

    pub(super) fn signal_too_large(&mut self, fb: &FlatBlock, p: &PortSpec, len: usize) {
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
    pub(super) fn plan_too_large(&mut self, total: usize) {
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
    pub(super) fn unexposed_port(&mut self, e: &Endpoint, o: Origin, source: bool) {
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

    pub(super) fn unknown_block(&mut self, e: &Endpoint, o: Origin, index: &HashMap<&str, usize>) {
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
    pub(super) fn unknown_port(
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
pub(super) fn cycle_in(
    g: &DiGraph<usize, usize>,
    scc: &[NodeIndex],
) -> Vec<petgraph::graph::EdgeIndex> {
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
