//! The diagnostics of flattening one diagram level, one function per kind of problem, in the words the tests and
//! docs quote; each is located in the level's own file.

use super::consts::const_hint;
use super::limits::{bad_every, every_limit};
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::Diagram;
use crate::source::Span;
use ron::Value;

pub(super) fn duplicate_block(d: &Diagram, id: &str, second: Option<Span>) -> Diagnostic {
    Diagnostic::new(
        Code::DuplicateBlock,
        format!("block id `{id}` is declared twice"),
    )
    .hint("block ids must be unique within a diagram; rename one of them")
    .at(&d.source, second)
}

pub(super) fn bad_block_id(d: &Diagram, id: &str, span: Option<Span>) -> Diagnostic {
    Diagnostic::new(
        Code::BadBlockId,
        format!("block id `{id}` is not usable in wires"),
    )
    .hint("use letters, digits, `_` and `-` only (no `.`, `/`, `[`, spaces)")
    .at(&d.source, span)
}

pub(super) fn undefined_const_in_const(
    d: &Diagram,
    name: &str,
    undefined: &str,
    consts: &[(String, Value)],
) -> Diagnostic {
    Diagnostic::new(
        Code::UndefinedConst,
        format!("constant `{name}` refers to undefined constant `{undefined}`"),
    )
    .hint(const_hint(&undefined[1..], consts))
    .at(&d.source, d.locations.konst(name))
}

pub(super) fn undefined_const_in_block(
    d: &Diagram,
    id: &str,
    undefined: &str,
    consts: &[(String, Value)],
    span: Option<Span>,
) -> Diagnostic {
    Diagnostic::new(
        Code::UndefinedConst,
        format!("block `{id}` uses undefined constant `{undefined}`"),
    )
    .hint(const_hint(&undefined[1..], consts))
    .at(
        &d.source,
        d.locations.string_in_block(id, undefined).or(span),
    )
}

pub(super) fn non_finite_param(d: &Diagram, id: &str, param: &str) -> Diagnostic {
    Diagnostic::new(
        Code::NonFiniteParam,
        format!("block `{id}`: parameter `{param}` contains NaN or an infinite number"),
    )
    .hint("parameters must be finite numbers")
    .at(&d.source, d.locations.param(id, param))
}

pub(super) fn bad_block_every(d: &Diagram, id: &str, v: &Value) -> Diagnostic {
    bad_every(&format!("block `{id}`"), v)
        .hint("`every: N` runs the block on every N-th base tick and holds its outputs in between")
        .at(&d.source, d.locations.param(id, "every"))
}

pub(super) fn every_overflow(d: &Diagram, id: &str, own: u64, part: u64) -> Diagnostic {
    Diagnostic::new(
        Code::BadEvery,
        format!(
            "block `{id}`: `every: {own}` in a part that runs every {part} base ticks is every {} base ticks ({})",
            u128::from(own) * u128::from(part),
            every_limit()
        ),
    )
    .hint("lower this block's `every` or the `every` of the part that contains it")
    .at(&d.source, d.locations.param(id, "every"))
}

pub(super) fn selection_on_destination(d: &Diagram, end: &str, span: Span) -> Diagnostic {
    Diagnostic::new(
        Code::BadEndpoint,
        format!("`{end}`: element selection is only allowed on the source"),
    )
    .hint("select on the producer (`a.y[0..2]`) and wire it to a whole input")
    .at(&d.source, Some(span))
}

pub(super) fn bad_wire_end(d: &Diagram, why: String, span: Span) -> Diagnostic {
    Diagnostic::new(Code::BadEndpoint, why)
        .hint("wires are written `(\"source_block.output\", \"dest_block.input\")`")
        .at(&d.source, Some(span))
}

pub(super) fn bad_probe(d: &Diagram, why: String, span: Option<Span>) -> Diagnostic {
    Diagnostic::new(Code::BadEndpoint, why)
        .hint("probes are written `\"block.port\"`, optionally with `[i]` or `[a..b]`")
        .at(&d.source, span)
}
