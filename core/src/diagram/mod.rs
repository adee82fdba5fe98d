//! The diagram model as written in a RON file: plain data, parsed with serde, located in its source text.
//!
//! Block kinds are externally tagged (`"ctrl": Rlqr(mu: 1e15)`) but not a closed Rust enum: the kind name and its
//! parameter map are captured generically and resolved against the [`Registry`](crate::Registry) later, so a new
//! block kind needs no change here.

mod endpoint;
mod solver_decl;

pub use endpoint::Endpoint;
pub use solver_decl::{SolverDecl, DEFAULT_RK4_STEP};

use crate::code::Code;
use crate::diag::Diagnostic;
use crate::params::ParamMap;
use crate::source::{Locations, SourceFile, Span};
use ron::Value;
use serde::de::{Deserializer, EnumAccess, MapAccess, VariantAccess, Visitor};
use serde::Deserialize;
use std::fmt;

/// `Kind(key: value, …)`: a block or metric declaration before its kind is looked up.
#[derive(Clone, Debug, PartialEq)]
pub struct KindDecl {
    /// Kind name as written.
    pub kind: String,
    /// Parameters as written.
    pub params: ParamMap,
}

impl<'de> Deserialize<'de> for KindDecl {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_enum("Kind", &[], KindVisitor)
    }
}

struct KindVisitor;

impl<'de> Visitor<'de> for KindVisitor {
    type Value = KindDecl;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a block kind with its parameters, e.g. `Gain(k: [[2.0]])`")
    }
    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<KindDecl, A::Error> {
        let (Ident(kind), variant) = data.variant::<Ident>()?;
        let params = variant.struct_variant(&[], ParamsVisitor)?;
        Ok(KindDecl { kind, params })
    }
}

struct ParamsVisitor;

impl<'de> Visitor<'de> for ParamsVisitor {
    type Value = ParamMap;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("parameters in parentheses, e.g. `(k: 2.0)` or `()`")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<ParamMap, M::Error> {
        let mut p = ParamMap::default();
        while let Some(Ident(k)) = m.next_key::<Ident>()? {
            let v: Value = m.next_value()?;
            p.entries.push((k, v));
        }
        Ok(p)
    }
}

/// A field name inside `Kind( … )`: RON gives it as an identifier, not a string.
struct Ident(String);

impl<'de> Deserialize<'de> for Ident {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct IV;
        impl Visitor<'_> for IV {
            type Value = Ident;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a parameter name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Ident, E> {
                Ok(Ident(v.to_string()))
            }
        }
        d.deserialize_identifier(IV)
    }
}

/// A map that keeps source order and duplicate keys (so duplicates can be reported, not silently merged).
#[derive(Clone, Debug, PartialEq)]
pub struct Ordered<V>(pub Vec<(String, V)>);

impl<V> Default for Ordered<V> {
    fn default() -> Self {
        Ordered(Vec::new())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for Ordered<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct OV<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for OV<V> {
            type Value = Ordered<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a map `{ \"name\": value, … }`")
            }
            fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<Ordered<V>, M::Error> {
                let mut v = Vec::new();
                while let Some(k) = m.next_key::<String>()? {
                    v.push((k, m.next_value()?));
                }
                Ok(Ordered(v))
            }
        }
        d.deserialize_map(OV(std::marker::PhantomData))
    }
}

#[derive(Deserialize)]
#[serde(rename = "Diagram", deny_unknown_fields)]
struct RawDiagram {
    name: String,
    period: f64,
    #[serde(default)]
    description: String,
    #[serde(default)]
    consts: Ordered<Value>,
    blocks: Ordered<KindDecl>,
    #[serde(default)]
    wires: Vec<(String, String)>,
    #[serde(default)]
    probes: Vec<String>,
    #[serde(default)]
    metrics: Vec<KindDecl>,
    #[serde(default)]
    solver: SolverDecl,
    #[serde(default)]
    tunable: Ordered<Bounds>,
}

/// Bounds a diagram puts on a tunable parameter (`tunable: {"ctrl.kp": (min: [0, 0, 0, 0], max: 5.0)}`): every
/// change must stay inside them. A number bounds every element; a side left out is open.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// Lowest value, per element or for all (default −inf).
    #[serde(default = "BoundValue::below")]
    pub min: BoundValue,
    /// Highest value, per element or for all (default inf).
    #[serde(default = "BoundValue::above")]
    pub max: BoundValue,
}

/// One side of [`Bounds`]: a number for every element, or one per element.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum BoundValue {
    /// Every element.
    All(f64),
    /// One per element.
    Each(Vec<f64>),
}

impl BoundValue {
    fn below() -> Self {
        BoundValue::All(f64::NEG_INFINITY)
    }
    fn above() -> Self {
        BoundValue::All(f64::INFINITY)
    }

    /// The bound for `n` elements (`None` when a list has another length).
    pub fn expand(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            BoundValue::All(v) => Some(vec![*v; n]),
            BoundValue::Each(v) if v.len() == n => Some(v.clone()),
            BoundValue::Each(_) => None,
        }
    }
}

/// One block declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockDecl {
    /// Block id (unique within its diagram).
    pub id: String,
    /// Kind and parameters.
    pub decl: KindDecl,
}

/// A parsed diagram file.
#[derive(Clone, Debug)]
pub struct Diagram {
    /// Diagram name.
    pub name: String,
    /// Base period in seconds.
    pub period: f64,
    /// Free text shown by `ctrlgraph blocks`/`dot`.
    pub description: String,
    /// Named constants usable as `"$name"` in parameters.
    pub consts: Vec<(String, Value)>,
    /// Blocks in source order.
    pub blocks: Vec<BlockDecl>,
    /// Wires `(source, destination)`, e.g. `("ctrl.u", "map.u")`.
    pub wires: Vec<(String, String)>,
    /// Probed signals.
    pub probes: Vec<String>,
    /// Run metrics (`TrackingError(...)`, `MaxAbs(...)`), computed by the runtime.
    pub metrics: Vec<KindDecl>,
    /// How continuous states are integrated between ticks (`solver: Rk4(step: 0.001)`); `Auto` when not written.
    pub solver: SolverDecl,
    /// Bounds on tunable parameters (`tunable:`), in source order.
    pub tunable: Vec<(String, Bounds)>,
    /// The text it came from.
    pub source: SourceFile,
    /// Where names appear in the text.
    pub locations: Locations,
}

impl Diagram {
    /// Parses a diagram from its text. A syntax or structure error is returned located; a file that is not RON text
    /// at all (a binary, `/etc/passwd`: see [`not_ron_text`](crate::diag::not_ron_text)) gives a diagnostic that
    /// names the file and has no location, so none of the file's text is shown.
    pub fn parse(source: SourceFile) -> Result<Diagram, Diagnostic> {
        let opts = ron::Options::default().with_recursion_limit(crate::diag::MAX_RON_DEPTH);
        let raw: RawDiagram = match opts.from_str(&source.text) {
            Ok(r) => r,
            Err(e) => return Err(syntax_diagnostic(&source, &e)),
        };
        let locations = Locations::scan(&source.text);
        Ok(Diagram {
            name: raw.name,
            period: raw.period,
            description: raw.description,
            consts: raw.consts.0,
            blocks: raw
                .blocks
                .0
                .into_iter()
                .map(|(id, decl)| BlockDecl { id, decl })
                .collect(),
            wires: raw.wires,
            probes: raw.probes,
            metrics: raw.metrics,
            solver: raw.solver,
            tunable: raw.tunable.0,
            source,
            locations,
        })
    }

    /// Span of block `id`'s declaration.
    pub fn block_span(&self, id: &str) -> Option<Span> {
        self.locations.block(id).map(|b| b.id_span)
    }
}

fn syntax_diagnostic(source: &SourceFile, e: &ron::error::SpannedError) -> Diagnostic {
    if let Some(why) = crate::diag::not_ron_text(&source.text) {
        return Diagnostic::new(
            Code::Syntax,
            format!("`{}` is not a RON diagram: {why}", source.path.display()),
        )
        .hint("a diagram is a RON text file that begins with `Diagram(`; see docs/diagram-language.md");
    }
    let pos = e.span.start;
    let offset = source.offset_of(pos.line, pos.col);
    let msg = crate::diag::ron_message(&e.code);
    let at_end = offset >= source.text.trim_end().len();
    let hint = if at_end {
        "the file ends early: check for a missing `)`, `]` or `}` (or a truncated file)".to_string()
    } else if msg.contains("missing field") || msg.contains("Unexpected missing field") {
        "a diagram needs at least `name`, `period` and `blocks`; see docs/diagram-language.md"
            .to_string()
    } else if msg.contains("unknown field") || msg.contains("Unexpected field") {
        "diagram fields are: name, period, description, consts, blocks, wires, probes, metrics, solver, tunable"
            .to_string()
    } else if msg.contains("Unexpected end") || msg.contains("Eof") {
        "the file ends early: check for a missing `)` `]` or `}`".to_string()
    } else {
        "check the RON syntax near this position (strings in double quotes, `,` between items, `key: value` in parentheses)".to_string()
    };
    Diagnostic::new(Code::Syntax, format!("RON syntax error: {msg}"))
        .hint(hint)
        .at(source, Some(Span { offset, len: 1 }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_kinds_generically() {
        let text = r#"Diagram(name: "d", period: 0.01,
            blocks: { "a": Constant(value: [1.0, 2]), "b": Probe(), "a": Foo(x: Bar(y: 1), z: "$k") },
            wires: [("a.y", "b.u")])"#;
        let d = Diagram::parse(SourceFile::new("d.ron", text)).unwrap();
        assert_eq!(d.blocks.len(), 3);
        assert_eq!(d.blocks[0].decl.kind, "Constant");
        assert_eq!(d.blocks[1].decl.params.entries.len(), 0);
        assert_eq!(d.blocks[2].decl.kind, "Foo");
        assert_eq!(
            d.blocks[2].decl.params.entries[1].1,
            Value::String("$k".into())
        );
    }

    #[test]
    fn syntax_errors_are_located() {
        let text =
            "Diagram(name: \"d\", period: 0.01,\n  blocks: { \"a\": Constant(value: [1.0,, ]) })";
        let e = Diagram::parse(SourceFile::new("d.ron", text)).unwrap_err();
        assert_eq!(e.code, "syntax");
        assert_eq!(e.line_col().unwrap().0, 2);
    }
}
