//! Inlining one diagram level into the flat list: blocks with path ids, wires, probes, `--set` replacements.

use super::check;
use super::consts::{const_expr, join, substitute, ALLOWS_INFINITE};
use super::io::io_decl;
use super::limits::{bad_every, every_of};
use super::part::inline_subsystem;
use super::{is_const_expr, Ctx, Flat, FlatBlock, FlatWire, IoDecl, Origin, MAX_EVERY};
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::{Diagram, Endpoint, KindDecl};
use crate::params::ParamMap;
use crate::source::{Locations, Span};
use crate::suggest;
use ron::Value;
use std::path::{Path, PathBuf};

/// `--set 'id=Kind(…)'`: gives the flat block `id` another kind and parameters; its wires, probes and `every` stay
/// (an `every` among the new parameters replaces it). The planner then checks the new block against its wires like
/// any other, so a replacement without the ports the wires use is a located error there.
pub(super) fn replace_block(cx: &mut Ctx, id: &str, decl: &KindDecl) {
    let set = format!("--set {id}={}(…)", decl.kind);
    let refuse =
        |msg: String, hint: &str| Diagnostic::new(Code::BadSet, msg).hint(hint.to_string());
    if matches!(decl.kind.as_str(), "Subsystem" | "Io") {
        cx.diags.push(refuse(
            format!("`{set}`: a `{}` cannot be put in from the command line", decl.kind),
            "replace a block by another block kind; to swap a part, give the diagram a constant for its `file` and `--set` that",
        ));
        return;
    }
    let Some(b) = cx.out.blocks.iter_mut().find(|b| b.id == id) else {
        let hint = if cx.out.subsystems.iter().any(|sub| sub.prefix == id) {
            "this is a part: replace one of its blocks (`--set 'part/block=Kind(…)'`)".to_string()
        } else {
            let ids: Vec<&str> = cx.out.blocks.iter().map(|b| b.id.as_str()).collect();
            match suggest::closest(id, ids.iter().copied()) {
                Some(s) => format!("did you mean `{s}`?"),
                None => "use a block id of the diagram (inner blocks as `sub/id`)".into(),
            }
        };
        cx.diags.push(refuse(
            format!("`{set}`: the diagram has no block `{id}`"),
            &hint,
        ));
        return;
    };
    if b.io.is_some() {
        cx.diags.push(refuse(
            format!("`{set}`: `{id}` is an `Io` block, the diagram's boundary"),
            "the boundary is chosen with `--io`; replace a computing block",
        ));
        return;
    }
    let mut params = decl.params.clone();
    if let Some(v) = params.remove("every") {
        match every_of(&v) {
            Some(e) => b.every = e,
            None => {
                cx.diags.push(bad_every(&format!("`{set}`"), &v));
                return;
            }
        }
    }
    b.kind = decl.kind.clone();
    b.params = params;
}

/// Inlines one diagram level (`prefix` empty at the top, `sub` or `sub/inner` in parts) into `cx.out`: its
/// constants, then its blocks, wires and probes, with ids prefixed and `every` multiplied by `every_mult`.
pub(super) fn inline(
    cx: &mut Ctx,
    mut d: Diagram,
    consts: Vec<(String, Value)>,
    prefix: &str,
    every_mult: u64,
) {
    let file = cx.out.files.len();
    cx.out.files.push(d.source.clone());
    // Filled at the end (moved, not cloned): subsystems inlined meanwhile take the next indices.
    cx.out.locations.push(Locations::default());
    let dir = d
        .source
        .path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let resolved = resolve_consts(cx, &d, consts);
    // The declarations are moved into the flat blocks, not cloned (one parameter map per block).
    let blocks = std::mem::take(&mut d.blocks);
    let mut level = Level {
        d,
        file,
        dir,
        prefix,
        every_mult,
        resolved,
        subsystem_ids: Vec::new(),
        boundary_ids: Vec::new(),
    };
    let mut seen = std::collections::HashSet::new();
    for b in blocks {
        if !seen.insert(b.id.clone()) {
            let span = nth_block_span(&level.d, &b.id, 2);
            cx.diags.push(check::duplicate_block(&level.d, &b.id, span));
            continue;
        }
        level.block(cx, &b.id, b.decl);
    }
    level.wires(cx);
    level.probes(cx);
    level.tunable(cx);
    cx.out.locations[file] = level.d.locations;
}

/// Constants in order; each may refer to earlier ones, or be an expression of them.
fn resolve_consts(cx: &mut Ctx, d: &Diagram, consts: Vec<(String, Value)>) -> Vec<(String, Value)> {
    let mut resolved: Vec<(String, Value)> = Vec::new();
    // The numeric constants so far, as expressions see them (`$name`), kept as they come: rebuilt per
    // expression, a chain of n constants cost n² (20 000 of them, half a minute).
    let mut numbers = std::collections::BTreeMap::new();
    let push = |resolved: &mut Vec<(String, Value)>,
                numbers: &mut std::collections::BTreeMap<String, f64>,
                name: String,
                v: Value| {
        if let Value::Number(x) = &v {
            numbers.insert(format!("${name}"), x.into_f64());
        }
        resolved.push((name, v));
    };
    for (name, mut v) in consts {
        if let Value::String(src) = &v {
            if is_const_expr(src) {
                let v = const_expr(cx, d, &name, src, &resolved, &numbers);
                push(&mut resolved, &mut numbers, name, v);
                continue;
            }
        }
        let mut undef = vec![];
        let mut nf = false;
        substitute(&mut v, &resolved, &mut undef, &mut nf);
        for u in undef {
            cx.diags
                .push(check::undefined_const_in_const(d, &name, &u, &resolved));
        }
        push(&mut resolved, &mut numbers, name, v);
    }
    resolved
}

/// One diagram level being inlined.
struct Level<'p> {
    d: Diagram,
    /// Index of its file in `Flat::files`.
    file: usize,
    /// Its folder, against which its blocks resolve relative paths.
    dir: PathBuf,
    prefix: &'p str,
    every_mult: u64,
    /// Its constants, resolved.
    resolved: Vec<(String, Value)>,
    /// Ids (local) of its `Subsystem` blocks, and (flat) of its boundary `Io` blocks, for wire ends.
    subsystem_ids: Vec<String>,
    boundary_ids: Vec<String>,
}

impl Level<'_> {
    fn origin_of(&self, span: Option<Span>) -> Origin {
        Origin {
            file: self.file,
            span: span.unwrap_or_default(),
        }
    }

    /// One block declaration: its id checked, constants substituted, `every` resolved, then emitted by kind.
    fn block(&mut self, cx: &mut Ctx, b_id: &str, decl: KindDecl) {
        let span = self.d.block_span(b_id);
        if b_id.is_empty() || b_id.contains(['.', '/', '[', ']', ' ', ':']) {
            cx.diags.push(check::bad_block_id(&self.d, b_id, span));
            return;
        }
        let mut params = decl.params;
        self.substitute_params(cx, b_id, span, &mut params);
        let every = self.every(cx, b_id, &mut params);
        let id = join(self.prefix, b_id);
        let origin = self.origin_of(span);
        match decl.kind.as_str() {
            "Subsystem" => {
                self.subsystem_ids.push(b_id.to_string());
                inline_subsystem(cx, &self.d, b_id, &id, params, every);
            }
            "Io" if !self.prefix.is_empty() => self.boundary(cx, b_id, id, &params, origin),
            "Io" => match io_decl(&params, true) {
                Ok(io) => cx.out.blocks.push(FlatBlock {
                    id,
                    kind: "Io".into(),
                    params: ParamMap::default(),
                    every: 1,
                    origin,
                    dir: self.dir.clone(),
                    io: Some(io),
                }),
                Err(e) => cx.diags.push(self.at_body(e, b_id, span)),
            },
            kind => cx.out.blocks.push(FlatBlock {
                id,
                kind: kind.to_string(),
                params,
                every,
                origin,
                dir: self.dir.clone(),
                io: None,
            }),
        }
    }

    /// `e` located on the body of block `b_id`'s declaration.
    fn at_body(&self, e: Diagnostic, b_id: &str, span: Option<Span>) -> Diagnostic {
        e.at(
            &self.d.source,
            self.d.locations.block(b_id).map(|l| l.body).or(span),
        )
    }

    /// `$name` references replaced by the level's constants; undefined ones and non-finite numbers reported.
    fn substitute_params(
        &self,
        cx: &mut Ctx,
        b_id: &str,
        span: Option<Span>,
        params: &mut ParamMap,
    ) {
        let mut undef = vec![];
        let mut nonfinite_params = vec![];
        for (k, v) in params.entries.iter_mut() {
            let mut nonfinite = false;
            substitute(v, &self.resolved, &mut undef, &mut nonfinite);
            if nonfinite {
                nonfinite_params.push(k.clone());
            }
        }
        for u in &undef {
            cx.diags.push(check::undefined_const_in_block(
                &self.d,
                b_id,
                u,
                &self.resolved,
                span,
            ));
        }
        for k in nonfinite_params
            .iter()
            .filter(|k| !ALLOWS_INFINITE.contains(&k.as_str()))
        {
            cx.diags.push(check::non_finite_param(&self.d, b_id, k));
        }
    }

    /// The block's `every` (removed from its parameters) times the part's, within the limit.
    fn every(&self, cx: &mut Ctx, b_id: &str, params: &mut ParamMap) -> u64 {
        let own = match params.remove("every") {
            None => 1,
            Some(v) => match every_of(&v) {
                Some(e) => e,
                None => {
                    cx.diags.push(check::bad_block_every(&self.d, b_id, &v));
                    1
                }
            },
        };
        // Inside parts each `every` multiplies the part's: the product has the same limit (and cannot overflow).
        match own.checked_mul(self.every_mult).filter(|&e| e <= MAX_EVERY) {
            Some(e) => e,
            None => {
                cx.diags
                    .push(check::every_overflow(&self.d, b_id, own, self.every_mult));
                self.every_mult
            }
        }
    }

    /// A part's `Io` block: one pass-through per port (`sub/io:u`), so that the algebraic-loop check sees each
    /// exposed signal on its own and no false loop closes through the boundary.
    fn boundary(
        &mut self,
        cx: &mut Ctx,
        b_id: &str,
        id: String,
        params: &ParamMap,
        origin: Origin,
    ) {
        let io = match io_decl(params, false) {
            Ok(io) => io,
            Err(e) => {
                let span = self.d.block_span(b_id);
                cx.diags.push(self.at_body(e, b_id, span));
                return;
            }
        };
        let ports = io
            .outputs
            .iter()
            .map(|p| (false, p))
            .chain(io.inputs.iter().map(|p| (true, p)));
        for (leaving, (name, shape)) in ports {
            let one = vec![(name.clone(), *shape)];
            cx.out.blocks.push(FlatBlock {
                id: format!("{id}:{name}"),
                kind: "Io".into(),
                params: ParamMap::default(),
                every: 1,
                origin,
                dir: self.dir.clone(),
                io: Some(IoDecl {
                    inputs: if leaving { one.clone() } else { vec![] },
                    outputs: if leaving { vec![] } else { one },
                    boundary: true,
                }),
            });
        }
        self.boundary_ids.push(id);
    }

    /// `sub.port` of a part made the inlined boundary block, every id prefixed, `a/io` made `a/io:port`.
    fn resolve_end(&self, cx: &Ctx, e: &mut Endpoint) {
        resolve_subsystem_end(e, &self.subsystem_ids, self.prefix, &cx.out);
        if self.boundary_ids.contains(&e.block) {
            e.block = format!("{}:{}", e.block, e.port);
        }
    }

    fn wires(&self, cx: &mut Ctx) {
        for (k, (s, t)) in self.d.wires.iter().enumerate() {
            let (ss, ts) = self.d.locations.wires.get(k).copied().unwrap_or_default();
            match (Endpoint::parse(s), Endpoint::parse(t)) {
                (Ok(_), Ok(dst)) if dst.sel.is_some() => {
                    cx.diags
                        .push(check::selection_on_destination(&self.d, t, ts));
                }
                (Ok(mut src), Ok(mut dst)) => {
                    self.resolve_end(cx, &mut src);
                    self.resolve_end(cx, &mut dst);
                    cx.out.wires.push(FlatWire {
                        src,
                        dst,
                        src_origin: self.origin_of(Some(ss)),
                        dst_origin: self.origin_of(Some(ts)),
                    });
                }
                (a, b) => {
                    for (e, sp) in [(a.err(), ss), (b.err(), ts)] {
                        if let Some(e) = e {
                            cx.diags.push(check::bad_wire_end(&self.d, e, sp));
                        }
                    }
                }
            }
        }
    }

    /// `tunable:` bounds, named with this level's prefix; the planner checks them against the blocks.
    fn tunable(&self, cx: &mut Ctx) {
        for (name, b) in &self.d.tunable {
            let quoted = format!("\"{name}\"");
            let sp = self
                .d
                .source
                .text
                .find(&quoted)
                .map(|offset| crate::source::Span {
                    offset,
                    len: quoted.len(),
                });
            let full = if self.prefix.is_empty() {
                name.clone()
            } else {
                format!("{}/{name}", self.prefix)
            };
            cx.out.tunable.push((full, b.clone(), self.origin_of(sp)));
        }
    }

    fn probes(&self, cx: &mut Ctx) {
        for (k, p) in self.d.probes.iter().enumerate() {
            let sp = self.d.locations.probes.get(k).copied();
            match Endpoint::parse(p) {
                Ok(mut e) => {
                    let label = if self.prefix.is_empty() {
                        p.clone()
                    } else {
                        format!("{}/{p}", self.prefix)
                    };
                    cx.out.probe_labels.push(label);
                    self.resolve_end(cx, &mut e);
                    cx.out.probes.push((e.to_string(), self.origin_of(sp)));
                }
                Err(e) => cx.diags.push(check::bad_probe(&self.d, e, sp)),
            }
        }
    }
}

/// Rewrites `sub.port` (a subsystem's exposed port) to the inlined boundary block `sub/io.port`, and prefixes ids.
pub(super) fn resolve_subsystem_end(
    e: &mut Endpoint,
    subsystems: &[String],
    prefix: &str,
    out: &Flat,
) {
    if subsystems.contains(&e.block) {
        let inner = join(prefix, &e.block);
        let found = out.blocks.iter().find(|b| {
            b.id.starts_with(&format!("{inner}/"))
                && !b.id[inner.len() + 1..].contains('/')
                && b.io.as_ref().is_some_and(|io| {
                    io.inputs
                        .iter()
                        .chain(io.outputs.iter())
                        .any(|(n, _)| n == &e.port)
                })
        });
        e.block = match found {
            Some(b) => b.id.clone(),
            // Left pointing at the subsystem itself; the planner reports the unknown port with the exposed list.
            None => inner,
        };
    } else {
        e.block = join(prefix, &e.block);
    }
}

pub(super) fn nth_block_span(d: &Diagram, id: &str, n: usize) -> Option<Span> {
    d.locations
        .blocks
        .iter()
        .filter(|b| b.id == id)
        .nth(n - 1)
        .map(|b| b.id_span)
}

pub(super) fn show(v: &Value) -> String {
    ron::to_string(v).unwrap_or_else(|_| "?".into())
}
