//! The functions of the language: names, how each compiles, how it is called (for hints).

use super::program::{clamp, if_, max, min, sign};

/// How a function compiles.
#[derive(Clone, Copy)]
pub(super) enum Func {
    F1(fn(f64) -> f64),
    F2(fn(f64, f64) -> f64),
    F3(fn(f64, f64, f64) -> f64),
    /// `min`/`max`: two or more arguments, folded pairwise.
    Variadic(fn(f64, f64) -> f64),
}

/// Every function: name, how it compiles, how it is called (for hints).
pub(super) const FUNCTIONS: [(&str, Func, &str); 23] = [
    ("sin", Func::F1(f64::sin), "sin(x)"),
    ("cos", Func::F1(f64::cos), "cos(x)"),
    ("tan", Func::F1(f64::tan), "tan(x)"),
    ("asin", Func::F1(f64::asin), "asin(x)"),
    ("acos", Func::F1(f64::acos), "acos(x)"),
    ("atan", Func::F1(f64::atan), "atan(x)"),
    ("atan2", Func::F2(f64::atan2), "atan2(y, x)"),
    ("sinh", Func::F1(f64::sinh), "sinh(x)"),
    ("cosh", Func::F1(f64::cosh), "cosh(x)"),
    ("tanh", Func::F1(f64::tanh), "tanh(x)"),
    ("exp", Func::F1(f64::exp), "exp(x)"),
    ("ln", Func::F1(f64::ln), "ln(x)"),
    ("log10", Func::F1(f64::log10), "log10(x)"),
    ("sqrt", Func::F1(f64::sqrt), "sqrt(x)"),
    ("abs", Func::F1(f64::abs), "abs(x)"),
    ("sign", Func::F1(sign), "sign(x)"),
    ("floor", Func::F1(f64::floor), "floor(x)"),
    ("min", Func::Variadic(min), "min(a, b, …)"),
    ("max", Func::Variadic(max), "max(a, b, …)"),
    ("pow", Func::F2(f64::powf), "pow(x, y)"),
    ("hypot", Func::F2(f64::hypot), "hypot(x, y)"),
    ("clamp", Func::F3(clamp), "clamp(x, lo, hi)"),
    ("if", Func::F3(if_), "if(c, a, b)"),
];

/// Whether `name` is a function of the language (or `if`), so not available as a port or parameter name.
pub fn is_function(name: &str) -> bool {
    FUNCTIONS.iter().any(|(n, _, _)| *n == name)
}

/// The names of the functions, for docs and hints.
pub fn function_names() -> impl Iterator<Item = &'static str> {
    FUNCTIONS.iter().map(|(n, _, _)| *n)
}

/// Whether `s` is a name of the language: a letter or `_`, then letters, digits or `_`.
pub fn is_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next()
        .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
