//! Parts: one `Subsystem` block inlined from its file, its exposed ports made pass-through boundary blocks.

use super::consts::{const_hint, substitute};
use super::inline::inline;
use super::limits::canonical;
use super::{is_const_expr, Ctx, SubsystemInfo, MAX_PART_DEPTH};
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::Diagram;
use crate::params::ParamMap;
use crate::source::SourceFile;
use ron::Value;
use std::path::Path;

/// Inlines the part that `Subsystem` block `local_id` (flat id `id`) of `d` names: its file read and checked,
/// its constants set from `params` and `--set`, then its blocks under the prefix `id`.
pub(super) fn inline_subsystem(
    cx: &mut Ctx,
    d: &Diagram,
    local_id: &str,
    id: &str,
    p: ParamMap,
    every: u64,
) {
    let Some((rel, inner_params)) = part_args(cx, d, local_id, p) else {
        return;
    };
    let Some((inner, path, canon)) = load_part(cx, d, local_id, &rel) else {
        return;
    };
    check_part(cx, d, local_id, &inner);
    let consts = part_consts(cx, d, local_id, id, &rel, &inner, inner_params);
    cx.out.subsystems.push(SubsystemInfo {
        prefix: id.to_string(),
        name: inner.name.clone(),
        file: path,
    });
    cx.stack.push(canon);
    inline(cx, inner, consts, id, every);
    cx.stack.pop();
}

/// The `Subsystem` block's `file` and `params`; anything else is an unknown parameter.
fn part_args(
    cx: &mut Ctx,
    d: &Diagram,
    local_id: &str,
    mut p: ParamMap,
) -> Option<(String, Vec<(String, Value)>)> {
    let span = d.block_span(local_id);
    let Some(Value::String(rel)) = p.remove("file") else {
        cx.diags.push(
            Diagnostic::new(
                Code::BadParam,
                format!("subsystem `{local_id}` needs `file: \"path/to/part.ron\"`"),
            )
            .hint("the path is relative to this diagram's folder")
            .at(&d.source, span),
        );
        return None;
    };
    let inner_params = match p.remove("params") {
        None => vec![],
        Some(Value::Map(m)) => m
            .into_iter()
            .filter_map(|(k, v)| match k {
                Value::String(k) => Some((k, v)),
                _ => None,
            })
            .collect(),
        Some(_) => {
            cx.diags.push(
                Diagnostic::new(
                    Code::BadParam,
                    format!("subsystem `{local_id}`: `params` must be a map"),
                )
                .hint("e.g. `params: {\"alpha\": 0.25}` overrides the part's constants")
                .at(&d.source, d.locations.param(local_id, "params")),
            );
            vec![]
        }
    };
    for (k, _) in &p.entries {
        cx.diags.push(
            Diagnostic::new(
                Code::UnknownParam,
                format!("unknown parameter `{k}` of subsystem `{local_id}`"),
            )
            .hint("`Subsystem` takes `file`, `params` and `every`")
            .at(&d.source, d.locations.param(local_id, k)),
        );
    }
    Some((rel, inner_params))
}

/// The part's diagram, read and parsed, with its path and canonical path; refused past the depth limit or when
/// it includes itself.
fn load_part(
    cx: &mut Ctx,
    d: &Diagram,
    local_id: &str,
    rel: &str,
) -> Option<(Diagram, std::path::PathBuf, std::path::PathBuf)> {
    let span = d.block_span(local_id);
    let dir = d
        .source
        .path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let path = dir.join(rel);
    let canon = canonical(&path);
    let file_span = d.locations.string_in_block(local_id, rel).or(span);
    if cx.stack.len() > MAX_PART_DEPTH {
        cx.diags.push(
            Diagnostic::new(
                Code::SubsystemDepth,
                format!(
                    "subsystem `{local_id}` is nested {} parts deep, more than the limit of {MAX_PART_DEPTH}",
                    cx.stack.len()
                ),
            )
            .hint("flatten the chain of parts: a part may use parts, up to 64 levels")
            .at(&d.source, file_span),
        );
        return None;
    }
    if cx.stack.contains(&canon) {
        let chain: Vec<String> = cx
            .stack
            .iter()
            .chain(std::iter::once(&canon))
            .map(|p| {
                p.file_name()
                    .map_or_else(|| p.display().to_string(), |f| f.to_string_lossy().into())
            })
            .collect();
        cx.diags.push(
            Diagnostic::new(
                Code::SubsystemCycle,
                format!(
                    "subsystem `{local_id}` includes itself: {}",
                    chain.join(" → ")
                ),
            )
            .hint("a part cannot contain itself, directly or through other parts")
            .at(&d.source, file_span),
        );
        return None;
    }
    let text = match crate::files::read_text(&path) {
        Ok(t) => t,
        Err(e) => {
            cx.diags.push(
                Diagnostic::new(
                    Code::SubsystemFile,
                    format!(
                        "subsystem `{local_id}`: cannot read `{}`: {e}",
                        path.display()
                    ),
                )
                .hint("the path is relative to the folder of the diagram that uses it")
                .at(&d.source, file_span),
            );
            return None;
        }
    };
    let inner = match Diagram::parse(SourceFile::new(&path, text)) {
        Ok(i) => i,
        // Not a diagram's text at all (no location, see `Diagram::parse`): point at the line that names the file.
        Err(e) if e.at.is_none() => {
            cx.diags.push(
                Diagnostic::new(
                    Code::SubsystemFile,
                    format!("subsystem `{local_id}`: {}", e.message),
                )
                .hint("`file` names a part's diagram (a `.ron` file that begins with `Diagram(`), relative to the folder of the diagram that uses it")
                .at(&d.source, file_span),
            );
            return None;
        }
        Err(e) => {
            cx.diags.push(e);
            return None;
        }
    };
    Some((inner, path, canon))
}

/// A part keeps the diagram's base period and does not choose the solver.
fn check_part(cx: &mut Ctx, d: &Diagram, local_id: &str, inner: &Diagram) {
    let span = d.block_span(local_id);
    if (inner.period - cx.out.period).abs() > 1e-12 * cx.out.period.abs() {
        cx.diags.push(
            Diagnostic::new(
                Code::PeriodMismatch,
                format!(
                    "subsystem `{local_id}` has period {} s but the diagram has {} s",
                    inner.period, cx.out.period
                ),
            )
            .hint("give the part the same base period; slow parts down with `every: N`")
            .at(&d.source, span),
        );
    }
    if inner.solver != crate::diagram::SolverDecl::Auto {
        cx.diags.push(
            Diagnostic::new(
                Code::BadSolver,
                format!("part `{local_id}` sets `solver`, but only the top-level diagram chooses the solver"),
            )
            .hint("remove `solver` from the part and set it in the diagram that uses it; one solver integrates every continuous state")
            .at(&inner.source, inner.locations.field("solver")),
        );
    }
}

/// The part's constants: its own, overridden by the `Subsystem` block's `params` (which may refer to the outer
/// constants), then by `--set part.CONST=value`.
fn part_consts(
    cx: &mut Ctx,
    d: &Diagram,
    local_id: &str,
    id: &str,
    rel: &str,
    inner: &Diagram,
    inner_params: Vec<(String, Value)>,
) -> Vec<(String, Value)> {
    let span = d.block_span(local_id);
    // Subsystem params override the part's consts; they may refer to the outer consts.
    let mut consts = inner.consts.clone();
    let outer: Vec<(String, Value)> = d.consts.clone();
    for (k, mut v) in inner_params {
        let mut undef = vec![];
        let mut nf = false;
        substitute(&mut v, &outer, &mut undef, &mut nf);
        // Inside the part, "2*$ki" would be computed from the part's own `ki`, not this diagram's: refused, not
        // silently misread.
        if let Value::String(src) = &v {
            if is_const_expr(src) {
                cx.diags.push(
                    Diagnostic::new(
                        Code::BadExpr,
                        format!("subsystem `{local_id}`: parameter `{k}` is an expression, `{src}`"),
                    )
                    .hint(format!(
                        "a part's parameter takes a value: compute it as a constant of this diagram, e.g. \
                         consts: {{ \"{k}\": \"{src}\" }}, and pass `\"{k}\": \"${k}\"`"
                    ))
                    .at(&d.source, d.locations.string_in_block(local_id, src).or(span)),
                );
                continue;
            }
        }
        for u in undef {
            cx.diags.push(
                Diagnostic::new(
                    Code::UndefinedConst,
                    format!("subsystem `{local_id}` uses undefined constant `{u}`"),
                )
                .hint(const_hint(&u[1..], &outer))
                .at(
                    &d.source,
                    d.locations.string_in_block(local_id, &u).or(span),
                ),
            );
        }
        match consts.iter_mut().find(|(n, _)| n == &k) {
            Some(c) => c.1 = v,
            None => cx.diags.push(
                Diagnostic::new(
                    Code::UnknownParam,
                    format!("subsystem `{local_id}`: part `{rel}` has no constant `{k}`"),
                )
                .hint(const_hint(&k, &inner.consts))
                .at(
                    &d.source,
                    d.locations.string_in_block(local_id, &k).or(span),
                ),
            ),
        }
    }
    // `--set part.CONST=value` on the command line sets the part's own constant, after its `params`.
    for (k, v) in &cx.part_sets {
        if let Some((sub, name)) = k.rsplit_once('.') {
            if sub == id {
                if let Some(c) = consts.iter_mut().find(|(n, _)| n == name) {
                    c.1 = v.clone();
                    cx.used_part_sets.push(k.clone());
                }
            }
        }
    }
    consts
}
