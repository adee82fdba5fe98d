//! `modelDescription.xml`: what the `Fmu` block needs of it, for FMI 2.0 and 3.0 alike. Parsed with roxmltree,
//! which refuses any DTD (so no entity can expand: an "XML bomb" is an error) and caps the node count.

use roxmltree::{Document, Node, ParsingOptions};

/// The FMI major version.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Version {
    /// FMI 2.0.
    V2,
    /// FMI 3.0.
    V3,
}

/// How a variable's values travel through the C API.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    /// fmi2Real / fmi3Float64.
    Real,
    /// fmi2Integer (and Enumeration) / fmi3Int32.
    Integer,
    /// fmi2Boolean / fmi3Boolean.
    Boolean,
}

/// One model variable the block can use.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Name as in the description.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// `parameter`, `input`, `output`, `local`, …
    pub causality: String,
    /// `constant`, `fixed`, `tunable`, `discrete`, `continuous`.
    pub variability: String,
    /// Type; `None`: a type the block does not support (String, Binary, Float32, Int64…), named in `type_name`.
    pub ty: Option<VarType>,
    /// The element name of the type (`Real`, `Float64`, `Int32`…), for messages.
    pub type_name: String,
    /// Start values (one per element; empty when none is given).
    pub start: Vec<f64>,
    /// Unit.
    pub unit: Option<String>,
    /// Number of elements (1 for a scalar; the product of the FMI 3 `<Dimension>`s).
    pub len: usize,
    /// A `<Dimension>` sized by another variable (a structural parameter): not supported.
    pub dynamic_size: bool,
}

/// One interface the FMU implements.
#[derive(Clone, Debug, PartialEq)]
pub struct Interface {
    /// Name of the shared library (without extension) and prefix of nothing (FMI functions are not prefixed).
    pub model_identifier: String,
    /// `canGetAndSetFMUstate` (FMI 2) / `canGetAndSetFMUState` (FMI 3).
    pub can_get_set_state: bool,
}

/// The parts of a model description the block uses.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// FMI version.
    pub version: Version,
    /// `guid` (FMI 2) / `instantiationToken` (FMI 3).
    pub token: String,
    /// Model exchange interface.
    pub me: Option<Interface>,
    /// Co-simulation interface.
    pub cs: Option<Interface>,
    /// Every variable, in document order.
    pub vars: Vec<Variable>,
    /// Outputs of ModelStructure: variable index and, when given, the variables it depends on.
    pub outputs: Vec<(usize, Option<Vec<usize>>)>,
    /// Per continuous state, in the order of the FMU's state vector: (state variable, derivative variable).
    pub states: Vec<(usize, usize)>,
    /// Number of event indicators.
    pub event_indicators: usize,
    /// DefaultExperiment tolerance.
    pub tolerance: Option<f64>,
}

/// Largest node count accepted (a generous bound for the largest real FMUs; a cap against exhausting memory).
const NODES_LIMIT: u32 = 5_000_000;

fn num(s: &str) -> Option<f64> {
    match s.trim() {
        "true" => Some(1.0),
        "false" => Some(0.0),
        t => t.parse().ok(),
    }
}

fn attr_bool(n: Node, name: &str) -> bool {
    n.attribute(name) == Some("true")
}

impl Model {
    /// Parses the description text (`file` names the FMU in messages).
    pub fn parse(file: &str, text: &str) -> Result<Model, String> {
        let opts = ParsingOptions {
            allow_dtd: false,
            nodes_limit: NODES_LIMIT,
        };
        let doc = Document::parse_with_options(text, opts).map_err(|e| {
            let why = match e {
                roxmltree::Error::DtdDetected => {
                    "it declares a DTD, which an FMI description never needs (and a DTD's entities can expand \
                     without bound: an \"XML bomb\")"
                        .to_string()
                }
                e => e.to_string(),
            };
            format!("{file}: modelDescription.xml cannot be read: {why}")
        })?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(format!(
                "{file}: modelDescription.xml's root element is <{}>, not <fmiModelDescription>",
                root.tag_name().name()
            ));
        }
        let fv = root.attribute("fmiVersion").unwrap_or("");
        let version = if fv.starts_with("2.") {
            Version::V2
        } else if fv.starts_with("3.") {
            Version::V3
        } else {
            return Err(format!(
                "{file} is an FMI {fv} FMU; the Fmu block runs FMI 2.0 and 3.0 FMUs only (export it again as \
                 FMI 2.0 or 3.0 from the modelling tool)"
            ));
        };
        let token = root
            .attribute(if version == Version::V2 {
                "guid"
            } else {
                "instantiationToken"
            })
            .unwrap_or("")
            .to_string();
        let state_attr = if version == Version::V2 {
            "canGetAndSetFMUstate"
        } else {
            "canGetAndSetFMUState"
        };
        let iface = |tag: &str| {
            root.children()
                .find(|c| c.has_tag_name(tag))
                .map(|c| Interface {
                    model_identifier: c.attribute("modelIdentifier").unwrap_or("").to_string(),
                    can_get_set_state: attr_bool(c, state_attr),
                })
        };
        let me = iface("ModelExchange");
        let cs = iface("CoSimulation");
        if me.is_none() && cs.is_none() {
            return Err(format!(
                "{file}: the description declares neither <ModelExchange> nor <CoSimulation>"
            ));
        }
        let tolerance = root
            .children()
            .find(|c| c.has_tag_name("DefaultExperiment"))
            .and_then(|d| d.attribute("tolerance"))
            .and_then(num);
        let units = declared_units(root);
        let mv = root
            .children()
            .find(|c| c.has_tag_name("ModelVariables"))
            .ok_or_else(|| format!("{file}: the description has no <ModelVariables>"))?;
        let mut vars = Vec::new();
        // FMI 2: `derivative` (1-based variable index); FMI 3: `derivative` (a value reference).
        let mut derivative_of: Vec<Option<u64>> = Vec::new();
        for v in mv.children().filter(Node::is_element) {
            let bad = |what: &str| {
                format!(
                    "{file}: variable {} {what}",
                    v.attribute("name").unwrap_or("?")
                )
            };
            let (tn, elem) = match version {
                Version::V2 => {
                    let e = v
                        .children()
                        .find(Node::is_element)
                        .ok_or_else(|| bad("has no type element"))?;
                    (e.tag_name().name().to_string(), e)
                }
                Version::V3 => (v.tag_name().name().to_string(), v),
            };
            let ty = match tn.as_str() {
                "Real" | "Float64" => Some(VarType::Real),
                "Integer" | "Enumeration" | "Int32" => Some(VarType::Integer),
                "Boolean" => Some(VarType::Boolean),
                _ => None,
            };
            let name = v
                .attribute("name")
                .ok_or_else(|| bad("has no name"))?
                .to_string();
            let vr: u32 = v
                .attribute("valueReference")
                .and_then(|s| s.trim().parse().ok())
                .ok_or_else(|| bad("has no valid valueReference"))?;
            let start: Vec<f64> = match elem.attribute("start") {
                Some(s) => s
                    .split_whitespace()
                    .map(|t| {
                        num(t).ok_or_else(|| {
                            bad(&format!("has a start value `{t}` that is not a number"))
                        })
                    })
                    .collect::<Result<_, _>>()
                    .unwrap_or_default(),
                None => Vec::new(),
            };
            let unit = elem.attribute("unit").map(str::to_string).or_else(|| {
                elem.attribute("declaredType")
                    .and_then(|d| units.iter().find(|(n, _)| n == d))
                    .map(|(_, u)| u.clone())
            });
            let mut len = 1usize;
            let mut dynamic_size = false;
            for d in v.children().filter(|c| c.has_tag_name("Dimension")) {
                match d
                    .attribute("start")
                    .and_then(|s| s.trim().parse::<usize>().ok())
                {
                    Some(n) => len = len.saturating_mul(n),
                    None => dynamic_size = true,
                }
            }
            derivative_of.push(
                elem.attribute("derivative")
                    .and_then(|s| s.trim().parse().ok()),
            );
            vars.push(Variable {
                name,
                vr,
                causality: v.attribute("causality").unwrap_or("local").to_string(),
                variability: v
                    .attribute("variability")
                    .unwrap_or(if ty == Some(VarType::Real) {
                        "continuous"
                    } else {
                        "discrete"
                    })
                    .to_string(),
                ty,
                type_name: tn,
                start,
                unit,
                len,
                dynamic_size,
            });
        }
        // A reference to a variable: a 1-based index (FMI 2) or a value reference (FMI 3).
        let resolve = |r: u64| -> Option<usize> {
            match version {
                Version::V2 => (r as usize).checked_sub(1).filter(|&i| i < vars.len()),
                Version::V3 => vars.iter().position(|v| u64::from(v.vr) == r),
            }
        };
        let ms = root.children().find(|c| c.has_tag_name("ModelStructure"));
        let mut outputs = Vec::new();
        let mut states = Vec::new();
        let mut indicators_v3 = 0;
        let refs = |n: Node| -> Result<Option<u64>, String> {
            let key = if version == Version::V2 {
                "index"
            } else {
                "valueReference"
            };
            match n.attribute(key) {
                None => Ok(None),
                Some(s) => s
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("{file}: ModelStructure has a bad {key} `{s}`")),
            }
        };
        let deps = |n: Node| -> Result<Option<Vec<usize>>, String> {
            let Some(d) = n.attribute("dependencies") else {
                return Ok(None);
            };
            d.split_whitespace()
                .map(|t| {
                    t.parse::<u64>().ok().and_then(resolve).ok_or_else(|| {
                        format!(
                            "{file}: ModelStructure names a dependency `{t}` that is no variable"
                        )
                    })
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some)
        };
        if let Some(ms) = ms {
            let mut push_out = |n: Node| -> Result<(), String> {
                if let Some(r) = refs(n)? {
                    let i = resolve(r).ok_or_else(|| {
                        format!("{file}: ModelStructure names an output `{r}` that is no variable")
                    })?;
                    outputs.push((i, deps(n)?));
                }
                Ok(())
            };
            let mut push_state = |n: Node| -> Result<(), String> {
                if let Some(r) = refs(n)? {
                    let d = resolve(r).ok_or_else(|| {
                        format!(
                            "{file}: ModelStructure names a derivative `{r}` that is no variable"
                        )
                    })?;
                    let s = derivative_of[d].and_then(resolve).ok_or_else(|| {
                        format!("{file}: derivative `{}` does not name its state (`derivative` attribute)", vars[d].name)
                    })?;
                    states.push((s, d));
                }
                Ok(())
            };
            for c in ms.children().filter(Node::is_element) {
                match (version, c.tag_name().name()) {
                    (Version::V2, "Outputs") => {
                        for u in c.children().filter(|u| u.has_tag_name("Unknown")) {
                            push_out(u)?;
                        }
                    }
                    (Version::V2, "Derivatives") => {
                        for u in c.children().filter(|u| u.has_tag_name("Unknown")) {
                            push_state(u)?;
                        }
                    }
                    (Version::V3, "Output") => push_out(c)?,
                    (Version::V3, "ContinuousStateDerivative") => push_state(c)?,
                    (Version::V3, "EventIndicator") => indicators_v3 += 1,
                    _ => {}
                }
            }
        }
        let event_indicators = match version {
            Version::V2 => root
                .attribute("numberOfEventIndicators")
                .and_then(|s| s.trim().parse().ok())
                .unwrap_or(0),
            Version::V3 => indicators_v3,
        };
        Ok(Model {
            version,
            token,
            me,
            cs,
            vars,
            outputs,
            states,
            event_indicators,
            tolerance,
        })
    }

    /// The variable called `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.vars.iter().position(|v| v.name == name)
    }
}

/// `(name, unit)` of the FMI 2 `<TypeDefinitions><SimpleType>` (a `<Real unit>` inside) and FMI 3 `<Float64Type>`s.
fn declared_units(root: Node) -> Vec<(String, String)> {
    let mut out = Vec::new();
    if let Some(td) = root.children().find(|c| c.has_tag_name("TypeDefinitions")) {
        for t in td.children().filter(Node::is_element) {
            let name = t.attribute("name").unwrap_or("");
            let unit = t.attribute("unit").or_else(|| {
                t.children()
                    .find(Node::is_element)
                    .and_then(|c| c.attribute("unit"))
            });
            if let Some(u) = unit {
                out.push((name.to_string(), u.to_string()));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const V2: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="m" canGetAndSetFMUstate="true"/>
  <TypeDefinitions><SimpleType name="Len"><Real unit="m"/></SimpleType></TypeDefinitions>
  <DefaultExperiment tolerance="1e-6"/>
  <ModelVariables>
    <ScalarVariable name="h" valueReference="0" causality="output"><Real start="1" declaredType="Len"/></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="1"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="5" causality="input"><Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="6" causality="parameter" variability="fixed"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/></Outputs>
    <Derivatives><Unknown index="2" dependencies="1 3"/></Derivatives>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_an_fmi2_description() {
        let m = Model::parse("m.fmu", V2).unwrap();
        assert_eq!(m.version, Version::V2);
        assert_eq!(m.token, "{g}");
        assert!(m.me.as_ref().unwrap().can_get_set_state && m.cs.is_none());
        assert_eq!(m.vars.len(), 4);
        assert_eq!(m.vars[0].unit.as_deref(), Some("m"));
        assert_eq!(m.vars[2].unit.as_deref(), Some("N"));
        assert_eq!(m.vars[3].start, vec![1.0]);
        assert_eq!(m.vars[3].ty, Some(VarType::Boolean));
        assert_eq!(m.outputs, vec![(0, Some(vec![]))]);
        assert_eq!(m.states, vec![(0, 1)]);
        assert_eq!(m.event_indicators, 1);
        assert_eq!(m.tolerance, Some(1e-6));
    }

    #[test]
    fn reads_fmi3_arrays_and_structure() {
        let x = r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="t">
  <CoSimulation modelIdentifier="c" canGetAndSetFMUState="true"/>
  <ModelVariables>
    <Float64 name="x" valueReference="3" causality="output" start="1 2 3" unit="m"><Dimension start="3"/></Float64>
    <Float64 name="der(x)" valueReference="4" derivative="3"><Dimension start="3"/></Float64>
    <Int32 name="n" valueReference="7" causality="parameter" variability="fixed" start="2"/>
    <String name="s" valueReference="8"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="3"/><ContinuousStateDerivative valueReference="4"/>
  <EventIndicator valueReference="3"/><EventIndicator valueReference="3"/></ModelStructure>
</fmiModelDescription>"#;
        let m = Model::parse("c.fmu", x).unwrap();
        assert_eq!(m.version, Version::V3);
        assert_eq!(m.vars[0].len, 3);
        assert_eq!(m.vars[0].start, vec![1.0, 2.0, 3.0]);
        assert_eq!(m.vars[2].ty, Some(VarType::Integer));
        assert_eq!(m.vars[3].ty, None);
        assert_eq!(m.outputs, vec![(0, None)]);
        assert_eq!(m.states, vec![(0, 1)]);
        assert_eq!(m.event_indicators, 2);
    }

    #[test]
    fn refuses_fmi1_and_dtds() {
        let e = Model::parse("old.fmu", r#"<fmiModelDescription fmiVersion="1.0"/>"#).unwrap_err();
        assert!(e.contains("old.fmu is an FMI 1.0 FMU"), "{e}");
        let bomb = r#"<?xml version="1.0"?><!DOCTYPE l [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;">]>
<fmiModelDescription fmiVersion="2.0">&b;</fmiModelDescription>"#;
        let e = Model::parse("bomb.fmu", bomb).unwrap_err();
        assert!(e.contains("bomb.fmu") && e.contains("XML bomb"), "{e}");
    }
}
