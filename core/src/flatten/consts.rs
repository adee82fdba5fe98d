//! Constants: `$name` substitution, expression constants evaluated once at load, non-finite numbers.

use super::Ctx;
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::Diagram;
use crate::source::Span;
use crate::suggest;
use ron::Value;

pub(super) fn const_hint(name: &str, consts: &[(String, Value)]) -> String {
    let names: Vec<&str> = consts.iter().map(|(n, _)| n.as_str()).collect();
    match suggest::closest(name, names.iter().copied()) {
        Some(s) => format!(
            "did you mean `{s}`? declared constants: {}",
            names.join(", ")
        ),
        None if names.is_empty() => "declare it in `consts: { \"name\": value }`".into(),
        None => format!("declared constants: {}", names.join(", ")),
    }
}

/// Parameters where ±inf means "no limit" (saturation and integrator bounds, a rate limiter's rates); NaN is still
/// caught by the block.
pub(super) const ALLOWS_INFINITE: &[&str] = &["lower", "upper", "rising", "falling"];

pub(super) fn join(prefix: &str, id: &str) -> String {
    if prefix.is_empty() {
        id.to_string()
    } else {
        format!("{prefix}/{id}")
    }
}

/// Replaces `"$name"` strings by constants, reporting undefined ones; also reports non-finite numbers.
pub(super) fn substitute(
    v: &mut Value,
    consts: &[(String, Value)],
    undefined: &mut Vec<String>,
    nonfinite: &mut bool,
) {
    match v {
        // From the end: a constant most often refers to one just before it (a chain of 20 000 stays linear).
        Value::String(s) if s.starts_with('$') => {
            match consts.iter().rev().find(|(n, _)| n == &s[1..]) {
                Some((_, c)) => *v = c.clone(),
                None => undefined.push(s.clone()),
            }
        }
        Value::Number(n) if !n.into_f64().is_finite() => *nonfinite = true,
        Value::Seq(items) => items
            .iter_mut()
            .for_each(|i| substitute(i, consts, undefined, nonfinite)),
        Value::Map(m) => {
            for (_, i) in m.iter_mut() {
                substitute(i, consts, undefined, nonfinite);
            }
        }
        Value::Option(Some(b)) => substitute(b, consts, undefined, nonfinite),
        _ => {}
    }
}

/// Whether string constant `s` is an expression (`"2*sqrt($kp)"`, `"-$m"`): it refers to a constant (`$` then a
/// letter or `_`) and is not a bare reference `"$name"` (which keeps its value, a list included). Any other string
/// stays a string: a file path, a trajectory name or a date is never read as arithmetic, and a string that looks
/// like an expression but is broken is reported rather than kept as text.
pub fn is_const_expr(s: &str) -> bool {
    let refers = s.char_indices().any(|(i, c)| {
        c == '$' && s[i + 1..].starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
    });
    let bare = s.strip_prefix('$').is_some_and(crate::expr::is_name);
    refers && !bare
}

/// The value of expression constant `name` = `src` over the numeric constants `before` it, once at load; a
/// `bad-expr` diagnostic located at the offending character of the string when it does not evaluate (the value
/// is then NaN, so the load fails whatever uses it).
pub(super) fn const_expr(
    cx: &mut Ctx,
    d: &Diagram,
    name: &str,
    src: &str,
    before: &[(String, Value)],
    numbers: &std::collections::BTreeMap<String, f64>,
) -> Value {
    let e = match crate::expr::eval_const(src, numbers) {
        Ok(x) => return Value::Number(ron::Number::F64(x.into())),
        Err(e) => e,
    };
    let mut message = e.message;
    // A constant that exists but is not a number (a list, a string) is not "unknown".
    if let Some(n) = message
        .strip_prefix("unknown constant `$")
        .and_then(|m| m.strip_suffix('`'))
    {
        if before.iter().any(|(k, _)| k == n) {
            message = format!("constant `${n}` is not a single number");
        }
    }
    let literal = d.locations.konst_string(name, src);
    // The character itself when the literal is written without escapes (its bytes are the value's), else the string.
    let span = literal.map(|l| {
        let text = d.source.text.get(l.offset + 1..l.offset + l.len - 1);
        if text == Some(src) {
            let at = src
                .char_indices()
                .nth(e.col - 1)
                .map_or(src.len(), |(i, _)| i);
            Span {
                offset: l.offset + 1 + at,
                len: src[at..].chars().next().map_or(0, char::len_utf8),
            }
        } else {
            l
        }
    });
    cx.diags.push(
        Diagnostic::new(
            Code::BadExpr,
            format!(
                "constant `{name}`, column {}: {message}{}",
                e.col,
                crate::expr::caret(src, e.col)
            ),
        )
        .hint(format!(
            "{}; an expression constant may use the numeric constants declared before it",
            e.hint
        ))
        .at(&d.source, span.or(d.locations.konst(name))),
    );
    Value::Number(ron::Number::F64(f64::NAN.into()))
}
