//! Parameter checks shared by the block constructors.
//!
//! Each check records a [`ParamError`] in the constructor's list instead of returning early, so that a diagram with
//! several bad parameters gets every message at once; [`finish`] turns the list into the constructor's result. The
//! wording of each message is part of the catalog's behaviour (tests and users match on it), so a check keeps the
//! message it had in the blocks that used it before it moved here.

use crate::quad::model::Disc;
use ctrlgraph_core::ParamError;

/// Checks that parameter `name` has exactly `N` entries and copies it; records an error (and returns zeros)
/// otherwise.
pub(crate) fn fixed<const N: usize>(name: &str, v: &[f64], errs: &mut Vec<ParamError>) -> [f64; N] {
    let mut a = [0.0; N];
    if v.len() == N {
        a.copy_from_slice(v);
    } else {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must have {N} entries, got {}", v.len()),
            )
            .hint(format!("write `{name}` as a list of {N} numbers")),
        );
    }
    a
}

/// Like [`fixed`], but a single entry is broadcast to all `N` (e.g. `r: [0.15]`).
pub(crate) fn fixed_or_scalar<const N: usize>(
    name: &str,
    v: &[f64],
    errs: &mut Vec<ParamError>,
) -> [f64; N] {
    if v.len() == 1 {
        [v[0]; N]
    } else if v.len() == N {
        fixed(name, v, errs)
    } else {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must have 1 or {N} entries, got {}", v.len()),
            )
            .hint(format!(
                "write `{name}` as [value] or a list of {N} numbers"
            )),
        );
        [0.0; N]
    }
}

/// True when a list read by [`fixed_or_scalar`] had an accepted length, i.e. its entries are the user's and worth
/// checking one by one.
pub(crate) fn broadcast_len_ok<const N: usize>(v: &[f64]) -> bool {
    v.len() == 1 || v.len() == N
}

/// Records `message` for parameter `name` when some entry fails `ok` (e.g. `R ≻ 0` for a weight diagonal).
pub(crate) fn entries(
    name: &str,
    v: &[f64],
    ok: impl Fn(f64) -> bool,
    message: &str,
    errs: &mut Vec<ParamError>,
) {
    if v.iter().any(|x| !ok(*x)) {
        errs.push(ParamError::new(name, message));
    }
}

/// Records an error unless `v > 0` (periods, masses, time constants that divide).
pub(crate) fn positive(name: &str, v: f64, errs: &mut Vec<ParamError>) {
    if !(v > 0.0 && v.is_finite()) {
        errs.push(ParamError::new(
            name,
            format!("`{name}` must be a positive number, got {v}"),
        ));
    }
}

/// Records an error unless `v ≥ 0`.
pub(crate) fn non_negative(name: &str, v: f64, errs: &mut Vec<ParamError>) {
    if !(v >= 0.0 && v.is_finite()) {
        errs.push(ParamError::new(
            name,
            format!("`{name}` must be zero or positive, got {v}"),
        ));
    }
}

/// Records an error unless `v` is finite (gains, weights of a law: any sign).
pub(crate) fn finite(name: &str, v: f64, errs: &mut Vec<ParamError>) {
    if !v.is_finite() {
        errs.push(ParamError::new(
            name,
            format!("`{name}` must be a finite number"),
        ));
    }
}

/// Records "`name` is NaN" (or ±inf unless `allow_infinite`) with `hint`: the wording of [`Array`] values, for
/// scalar parameters of the same blocks.
///
/// [`Array`]: crate::generic::values::Array
pub(crate) fn number(
    name: &str,
    v: f64,
    allow_infinite: bool,
    hint: &str,
    errs: &mut Vec<ParamError>,
) {
    if v.is_nan() || (!allow_infinite && v.is_infinite()) {
        errs.push(ParamError::new(name, format!("`{name}` is {v}")).hint(hint));
    }
}

/// Records an error when a count (sub-steps, hold ticks, port sizes) is 0.
pub(crate) fn at_least_one(name: &str, v: u64, hint: Option<&str>, errs: &mut Vec<ParamError>) {
    if v == 0 {
        let e = ParamError::new(name, format!("`{name}` must be at least 1"));
        errs.push(match hint {
            Some(h) => e.hint(h),
            None => e,
        });
    }
}

/// The first element where `lower > upper`, as a block-level error naming both limits (and the element when
/// there are several).
pub(crate) fn limits(lower: &[f64], upper: &[f64]) -> Result<(), ParamError> {
    let n = lower.len();
    match (0..n).find(|&i| lower[i] > upper[i]) {
        None => Ok(()),
        Some(i) => {
            let at = if n > 1 {
                format!(" at element {i}")
            } else {
                String::new()
            };
            Err(ParamError::block(format!(
                "`lower` ({}) is above `upper` ({}){at}",
                lower[i], upper[i]
            ))
            .hint("swap the limits"))
        }
    }
}

/// Checks that a matrix parameter written as rows has `R` rows, recording `hint` with the error otherwise.
pub(crate) fn row_count<const R: usize>(
    name: &str,
    rows: &[Vec<f64>],
    hint: &str,
    errs: &mut Vec<ParamError>,
) -> bool {
    let ok = rows.len() == R;
    if !ok {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must have {R} rows, got {}", rows.len()),
            )
            .hint(hint),
        );
    }
    ok
}

/// Row `i` (from 0) of a matrix parameter, which must have `C` entries; records an error (numbered from 1) and
/// returns `None` otherwise.
pub(crate) fn row<const C: usize>(
    name: &str,
    i: usize,
    row: &[f64],
    errs: &mut Vec<ParamError>,
) -> Option<[f64; C]> {
    if row.len() == C {
        let mut a = [0.0; C];
        a.copy_from_slice(row);
        Some(a)
    } else {
        errs.push(ParamError::new(
            name,
            format!(
                "row {} of `{name}` must have {C} entries, got {}",
                i + 1,
                row.len()
            ),
        ));
        None
    }
}

/// `sizes` must be a non-empty list of positive lengths.
pub(crate) fn check_sizes(sizes: &[usize]) -> Result<(), ParamError> {
    let hint = "give one positive length per port, e.g. sizes: [2, 2]";
    if sizes.is_empty() {
        return Err(ParamError::new("sizes", "`sizes` is empty").hint(hint));
    }
    if sizes.len() > ctrlgraph_core::MAX_PORTS {
        return Err(ParamError::new(
            "sizes",
            format!(
                "`sizes` has {} entries; a block has at most {} ports",
                sizes.len(),
                ctrlgraph_core::MAX_PORTS
            ),
        )
        .hint(hint));
    }
    let total = sizes.iter().fold(0usize, |a, n| a.saturating_add(*n));
    if total > ctrlgraph_core::MAX_WIDTH {
        return Err(ParamError::new(
            "sizes",
            format!(
                "`sizes` add up to {total} elements; a signal has at most {}",
                ctrlgraph_core::MAX_WIDTH
            ),
        )
        .hint(hint));
    }
    if let Some(i) = sizes.iter().position(|n| *n == 0) {
        return Err(
            ParamError::new("sizes", format!("`sizes` has a 0 at position {i}")).hint(hint),
        );
    }
    Ok(())
}

/// Reads the γ parameter (8 entries, odd ones non-zero because Γ is inverted by eq 4 and eq 18).
pub(crate) fn gamma_param(name: &str, v: &[f64], errs: &mut Vec<ParamError>) -> [f64; 8] {
    let g: [f64; 8] = fixed(name, v, errs);
    if v.len() == 8 && (0..4).any(|i| g[2 * i] == 0.0) {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` has a zero command gain (entries 1, 3, 5, 7)"),
            )
            .hint("Γ must be invertible; use the identified values of S1"),
        );
    }
    g
}

/// Reads the `disc` parameter (S2.3).
pub(crate) fn disc_param(s: &str, errs: &mut Vec<ParamError>) -> Disc {
    Disc::parse(s).unwrap_or_else(|| {
        errs.push(
            ParamError::new("disc", format!("unknown discretisation `{s}`"))
                .hint("use \"euler\" or \"zoh\""),
        );
        Disc::Euler
    })
}

/// Turns collected errors into the constructor's result.
pub(crate) fn finish<T>(
    errs: Vec<ParamError>,
    value: impl FnOnce() -> T,
) -> Result<T, Vec<ParamError>> {
    if errs.is_empty() {
        Ok(value())
    } else {
        Err(errs)
    }
}
