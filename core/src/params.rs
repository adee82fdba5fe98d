//! Typed block parameters.
//!
//! A block's parameters arrive as the RON map written in the diagram (after `$const` substitution). Each block kind
//! declares its parameter struct with [`params!`](crate::params!), which generates a strict reader (unknown names
//! rejected, like serde's `deny_unknown_fields`, but reporting every bad parameter at once with the list of valid
//! names) and the catalog entry (name, type, default, description) from one declaration.

use crate::code::Code;
use ron::Value;
use serde::de::DeserializeOwned;

/// The parameters of one block as written in the diagram, in source order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParamMap {
    /// `(name, value)` pairs.
    pub entries: Vec<(String, Value)>,
}

/// What kind of problem a [`ParamError`] is; it decides the diagnostic's [`Code`].
#[derive(Clone, Debug, PartialEq)]
pub enum ParamErrorKind {
    /// A parameter the block kind does not take, with the closest valid name when one is close enough.
    Unknown {
        /// The valid parameter the author probably meant.
        suggestion: Option<String>,
    },
    /// A required parameter that was not given.
    Missing,
    /// A parameter of the wrong type or value, or parameters inconsistent with each other.
    Invalid,
    /// An expression written in a parameter (see [`crate::expr`]) that does not parse or check.
    Expr,
}

/// One problem with one parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// Unknown, missing or invalid.
    pub kind: ParamErrorKind,
    /// The parameter concerned, if any.
    pub param: Option<String>,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub hint: Option<String>,
}

impl ParamError {
    /// Parameter `param` is invalid (ill-typed, out of range, inconsistent with another).
    pub fn new(param: &str, message: impl Into<String>) -> Self {
        ParamError {
            kind: ParamErrorKind::Invalid,
            param: Some(param.to_string()),
            message: message.into(),
            hint: None,
        }
    }
    /// An error about the block as a whole (e.g. inconsistent sizes).
    pub fn block(message: impl Into<String>) -> Self {
        ParamError {
            kind: ParamErrorKind::Invalid,
            param: None,
            message: message.into(),
            hint: None,
        }
    }
    /// The block kind takes no parameter `param`; `suggestion` is the valid one probably meant.
    pub fn unknown(param: &str, suggestion: Option<&str>) -> Self {
        ParamError {
            kind: ParamErrorKind::Unknown {
                suggestion: suggestion.map(str::to_string),
            },
            ..ParamError::new(param, format!("unknown parameter `{param}`"))
        }
    }
    /// Required parameter `param` is not given.
    pub fn missing(param: &str) -> Self {
        ParamError {
            kind: ParamErrorKind::Missing,
            ..ParamError::new(param, format!("missing parameter `{param}`"))
        }
    }
    /// Parameter `param` holds an expression that does not parse or check; `message` locates the problem inside
    /// the string.
    pub fn expr(param: &str, message: impl Into<String>) -> Self {
        ParamError {
            kind: ParamErrorKind::Expr,
            ..ParamError::new(param, message)
        }
    }
    /// The diagnostic code of this kind of problem.
    pub fn code(&self) -> Code {
        match self.kind {
            ParamErrorKind::Unknown { .. } => Code::UnknownParam,
            ParamErrorKind::Missing => Code::MissingParam,
            ParamErrorKind::Invalid => Code::BadParam,
            ParamErrorKind::Expr => Code::BadExpr,
        }
    }
    /// Adds a hint.
    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }
}

/// Catalog description of one parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDoc {
    /// Parameter name.
    pub name: &'static str,
    /// Rust type, as written in the declaration.
    pub ty: &'static str,
    /// The default value rendered as diagram RON (serialised from the value itself, so a constant such as
    /// `GAMMA.to_vec()` shows its numbers), `None` when required.
    pub default: Option<String>,
    /// Description.
    pub doc: &'static str,
}

/// Implemented by parameter structs (normally through [`params!`](crate::params!)).
pub trait FromParams: Sized {
    /// Reads and checks the parameters, reporting every problem.
    fn from_params(p: &ParamMap) -> Result<Self, Vec<ParamError>>;
    /// Catalog entries.
    fn docs() -> Vec<ParamDoc>;
}

/// Blocks without parameters.
impl FromParams for () {
    fn from_params(p: &ParamMap) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        p.check_unknown(&[], &mut errs);
        if errs.is_empty() {
            Ok(())
        } else {
            Err(errs)
        }
    }
    fn docs() -> Vec<ParamDoc> {
        Vec::new()
    }
}

impl ParamMap {
    /// Looks a parameter up by name.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.entries.iter().find(|(k, _)| k == name).map(|(_, v)| v)
    }

    /// Sets (or overrides) a parameter.
    pub fn set(&mut self, name: &str, value: Value) {
        match self.entries.iter_mut().find(|(k, _)| k == name) {
            Some(e) => e.1 = value,
            None => self.entries.push((name.to_string(), value)),
        }
    }

    /// Removes and returns a parameter.
    pub fn remove(&mut self, name: &str) -> Option<Value> {
        let i = self.entries.iter().position(|(k, _)| k == name)?;
        Some(self.entries.remove(i).1)
    }

    /// Reports every name not in `known`, suggesting the closest known one.
    pub fn check_unknown(&self, known: &[&str], errs: &mut Vec<ParamError>) {
        for (k, _) in &self.entries {
            if !known.contains(&k.as_str()) {
                let suggestion = crate::suggest::closest(k, known.iter().copied());
                let hint = match suggestion {
                    Some(s) => format!("did you mean `{s}`? valid parameters: {}", list(known)),
                    None if known.is_empty() => "this block kind takes no parameters".to_string(),
                    None => format!("valid parameters: {}", list(known)),
                };
                errs.push(ParamError::unknown(k, suggestion).hint(hint));
            }
        }
    }

    /// Reads parameter `name` as `T`, falling back to `default`; records a missing or ill-typed parameter in `errs`.
    pub fn take<T: DeserializeOwned>(
        &self,
        name: &str,
        default: Option<T>,
        ty: &str,
        errs: &mut Vec<ParamError>,
    ) -> Option<T> {
        match self.get(name) {
            Some(v) => match v.clone().into_rust::<T>() {
                Ok(t) => Some(t),
                // An optional parameter written as a bare value (`lower: 1.0`, not `Some(1.0)`).
                Err(_)
                    if !matches!(v, Value::Option(_))
                        && Value::Option(Some(Box::new(v.clone())))
                            .into_rust::<T>()
                            .is_ok() =>
                {
                    Value::Option(Some(Box::new(v.clone())))
                        .into_rust::<T>()
                        .ok()
                }
                // A list parameter written as a bare number (`r: 0.15`, or `--set ctrl.r=0.15`) is a list of
                // one: blocks that broadcast it do, the others report the length they need.
                Err(_)
                    if matches!(v, Value::Number(_))
                        && Value::Seq(vec![v.clone()]).into_rust::<T>().is_ok() =>
                {
                    Value::Seq(vec![v.clone()]).into_rust::<T>().ok()
                }
                Err(e) => {
                    errs.push(
                        ParamError::new(
                            name,
                            format!(
                                "parameter `{name}` is ill-typed: {}",
                                plain_serde(&e.to_string())
                            ),
                        )
                        .hint(format!("`{name}` must be a {}", describe_type(ty))),
                    );
                    None
                }
            },
            None => match default {
                Some(d) => Some(d),
                None => {
                    errs.push(
                        ParamError::missing(name)
                            .hint(format!("add `{name}: …` (a {})", describe_type(ty))),
                    );
                    None
                }
            },
        }
    }
}

/// A parameter value as a diagram author writes it: one line of RON (`[1.0, 2.0]`, `(t0: 4.0, tau: 2.0)`, `"pd"`,
/// `inf`), for the catalog's default column.
pub fn render_default<T: serde::Serialize>(v: &T) -> String {
    let one_line = ron::ser::PrettyConfig::new()
        .new_line("")
        .indentor("")
        .separator(" ")
        .compact_arrays(true)
        .compact_structs(true)
        .compact_maps(true);
    // Every parameter type serialises (primitives, lists, derived structs); a failure would be a bug in a
    // hand-written `Serialize`, shown rather than hidden.
    ron::ser::to_string_pretty(v, one_line).unwrap_or_else(|e| format!("<{e}>"))
}

/// Serde's messages name Rust types (`Expected f64`); say it in a diagram author's words.
fn plain_serde(msg: &str) -> String {
    msg.replace("f64", "a number")
        .replace("f32", "a number")
        .replace("usize", "a non-negative integer")
        .replace("u64", "a non-negative integer")
        .replace("u32", "a non-negative integer")
        .replace("i64", "an integer")
        .replace("Expected a string", "Expected a string in double quotes")
}

/// Drops "missing parameter `x`" when an unknown parameter already suggests `x` (a typo is one mistake, not two).
pub fn dedupe(errs: &mut Vec<ParamError>) {
    let suggested: Vec<String> = errs
        .iter()
        .filter_map(|e| match &e.kind {
            ParamErrorKind::Unknown { suggestion } => suggestion.clone(),
            _ => None,
        })
        .collect();
    errs.retain(|e| {
        !(e.kind == ParamErrorKind::Missing
            && e.param.as_ref().is_some_and(|p| suggested.contains(p)))
    });
}

fn list(names: &[&str]) -> String {
    names.join(", ")
}

/// Plain-words reading of a Rust parameter type, for hints aimed at people who do not read Rust.
pub fn describe_type(ty: &str) -> String {
    let t: String = ty.chars().filter(|c| !c.is_whitespace()).collect();
    match t.as_str() {
        "f64" => "number".into(),
        "u32" | "u64" | "usize" => "non-negative integer".into(),
        "i32" | "i64" => "integer".into(),
        "bool" => "`true` or `false`".into(),
        "String" => "string in double quotes".into(),
        "Vec<f64>" => "list of numbers, e.g. [1.0, 2.0]".into(),
        "Vec<Vec<f64>>" => "matrix as a list of rows, e.g. [[1.0, 0.0], [0.0, 1.0]]".into(),
        "Option<f64>" => "number (optional)".into(),
        "Option<Vec<f64>>" => "list of numbers (optional)".into(),
        "Array" => "number, list of numbers, or matrix as a list of rows".into(),
        "BTreeMap<String,usize>" => "map of names to sizes, e.g. {\"x\": 2}".into(),
        "BTreeMap<String,String>" => "map of names to strings, e.g. {\"y\": \"2*x\"}".into(),
        "BTreeMap<String,f64>" => "map of names to numbers, e.g. {\"k\": 1.5}".into(),
        "Exprs" => {
            "list of expression strings, e.g. [\"x[1]\", \"-x[0]\"], or one string \"[…]\"".into()
        }
        other => format!("`{other}`"),
    }
}

#[doc(hidden)]
#[macro_export]
macro_rules! __param_default {
    () => {
        None
    };
    ($d:expr) => {
        Some($d)
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __param_default_doc {
    ($ty:ty) => {
        None
    };
    ($ty:ty, $d:expr) => {{
        let d: $ty = $d;
        Some($crate::params::render_default(&d))
    }};
}

/// Declares a block's parameter struct, its strict reader and its catalog entries in one place.
///
/// ```
/// ctrlgraph_core::params! {
///     /// Parameters of a gain.
///     pub struct GainParams {
///         /// The gain.
///         k: f64,
///         /// An offset added after the gain.
///         offset: f64 = 0.0,
///     }
/// }
/// ```
#[macro_export]
macro_rules! params {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $( $(#[doc = $doc:literal])+ $field:ident : $ty:ty $(= $default:expr)? ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq)]
        $vis struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        impl $crate::params::FromParams for $name {
            fn from_params(
                p: &$crate::params::ParamMap,
            ) -> ::core::result::Result<Self, Vec<$crate::params::ParamError>> {
                let known: &[&str] = &[$(stringify!($field)),*];
                let mut errs = Vec::new();
                p.check_unknown(known, &mut errs);
                $(
                    let $field: Option<$ty> = p.take::<$ty>(
                        stringify!($field),
                        $crate::__param_default!($($default)?),
                        stringify!($ty),
                        &mut errs,
                    );
                )*
                if !errs.is_empty() {
                    $crate::params::dedupe(&mut errs);
                    return Err(errs);
                }
                Ok($name { $( $field: $field.expect("checked above"), )* })
            }

            fn docs() -> Vec<$crate::params::ParamDoc> {
                vec![$(
                    $crate::params::ParamDoc {
                        name: stringify!($field),
                        ty: stringify!($ty),
                        default: $crate::__param_default_doc!($ty $(, $default)?),
                        doc: concat!($($doc),+).trim_ascii(),
                    },
                )*]
            }
        }
    };
}

/// Reads a fixed-size array from a RON list `[a, b, …]` (serde's default wants a tuple `(a, b, …)`, which a diagram
/// author would not guess). Use with `#[serde(deserialize_with = "ctrlgraph_core::params::array")]`.
pub fn array<'de, D, const N: usize>(d: D) -> Result<[f64; N], D::Error>
where
    D: serde::Deserializer<'de>,
{
    struct V<const N: usize>;
    impl<'de, const N: usize> serde::de::Visitor<'de> for V<N> {
        type Value = [f64; N];
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "a list of {N} numbers")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut s: A) -> Result<[f64; N], A::Error> {
            let mut a = [0.0; N];
            for (i, slot) in a.iter_mut().enumerate() {
                *slot = s
                    .next_element()?
                    .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
            }
            if s.next_element::<f64>()?.is_some() {
                return Err(serde::de::Error::invalid_length(N + 1, &self));
            }
            Ok(a)
        }
    }
    d.deserialize_seq(V::<N>)
}

#[cfg(test)]
mod tests {
    use super::render_default;

    #[derive(serde::Serialize)]
    struct Gust {
        t0: f64,
        amp: f64,
    }

    /// Defaults read as a diagram author writes them, on one line, numbers shortest round-trip.
    #[test]
    fn defaults_render_as_one_line_of_diagram_ron() {
        assert_eq!(render_default(&0.5), "0.5");
        assert_eq!(render_default(&1.0), "1.0");
        assert_eq!(render_default(&f64::INFINITY), "inf");
        assert_eq!(render_default(&f64::NEG_INFINITY), "-inf");
        assert_eq!(render_default(&1e-4), "0.0001");
        assert_eq!(render_default(&3u64), "3");
        assert_eq!(render_default(&true), "true");
        assert_eq!(render_default(&"pd".to_string()), "\"pd\"");
        assert_eq!(render_default(&Vec::<f64>::new()), "[]");
        assert_eq!(render_default(&vec![4.5922, -0.398]), "[4.5922, -0.398]");
        assert_eq!(
            render_default(&vec![vec![1.0, 0.0], vec![0.0, 1.0]]),
            "[[1.0, 0.0], [0.0, 1.0]]"
        );
        assert_eq!(
            render_default(&vec![Gust { t0: 4.0, amp: 0.1 }]),
            "[(t0: 4.0, amp: 0.1)]"
        );
        assert_eq!(render_default(&None::<String>), "None");
    }
}
