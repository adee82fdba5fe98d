//! The limits of a diagram the flattener enforces: nesting depth of parts, `every`, the base period.

use super::inline::show;
use super::PathBuf;
use crate::code::Code;
use crate::diag::Diagnostic;
use ron::Value;
use std::path::Path;

/// Deepest nesting of parts accepted (the flattener recurses once per level; thousands would overflow the stack).
pub const MAX_PART_DEPTH: usize = 64;

pub(super) fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Largest accepted `every`, in base ticks (a part's `every` times its blocks' own included): a run has at most 10⁹
/// ticks (the runtime's `MAX_TICKS`), so a block slowed down further would never run after its first tick.
pub const MAX_EVERY: u64 = 999_999_999;

/// The largest `every` and why, as the messages state it.
pub(super) fn every_limit() -> String {
    format!(
        "the largest is {MAX_EVERY}: a run has at most 10⁹ ticks, so a block slowed down further would run only on the first tick"
    )
}

/// "`what`: `every` must be a positive integer, got `v` (the limit)": the one wording of a bad `every`, in a
/// diagram or from the command line.
pub(super) fn bad_every(what: &str, v: &Value) -> Diagnostic {
    Diagnostic::new(
        Code::BadEvery,
        format!(
            "{what}: `every` must be a positive integer, got `{}` ({})",
            show(v),
            every_limit()
        ),
    )
}

pub(super) fn every_of(v: &Value) -> Option<u64> {
    match v {
        Value::Number(n) => {
            let f = n.into_f64();
            (f.fract() == 0.0 && (1.0..=MAX_EVERY as f64).contains(&f)).then_some(f as u64)
        }
        _ => None,
    }
}

/// Smallest accepted base period (1 µs): below it a run of any useful length has more ticks than memory.
pub const MIN_PERIOD: f64 = 1e-6;
/// Largest accepted base period (1 h): the simulated world integrates in 1 ms steps within a period.
pub const MAX_PERIOD: f64 = 3600.0;
