//! Loading an FMU for the `Fmu` block: read and fingerprint the file, unpack it, read its description, choose
//! the interface, check `params` against the variables, lay out the ports, open the binary.

use super::api::Api;
use super::archive;
use super::model::{Model, VarType, Version};
use super::{fmi2, fmi3};
use ctrlgraph_core::files::Input;
use ctrlgraph_core::{BuildCtx, ParamError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// Largest `.fmu` file read (1 GiB).
pub const MAX_FMU_BYTES: u64 = 1 << 30;

/// Which FMI interface the block runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(try_from = "String", into = "String")]
pub enum Interface {
    /// Model exchange when the FMU has it with continuous states (the diagram's solver integrates it, events
    /// located), else co-simulation.
    #[default]
    Auto,
    /// Co-simulation: the FMU's own solver, one `doStep` per tick.
    Cs,
    /// Model exchange: the diagram's solver.
    Me,
}

impl TryFrom<String> for Interface {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        match s.as_str() {
            "auto" => Ok(Interface::Auto),
            "cs" => Ok(Interface::Cs),
            "me" => Ok(Interface::Me),
            _ => Err(format!(
                "unknown interface `{s}`: use \"auto\", \"cs\" or \"me\""
            )),
        }
    }
}

impl From<Interface> for String {
    fn from(i: Interface) -> String {
        match i {
            Interface::Auto => "auto",
            Interface::Cs => "cs",
            Interface::Me => "me",
        }
        .into()
    }
}

/// A start value given in `params`: a number (true/false for a Boolean) or a list (an FMI 3 array).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum StartValue {
    /// `0.8`, `3`.
    Num(f64),
    /// `true`.
    Bool(bool),
    /// `[1.0, 2.0]`.
    List(Vec<f64>),
}

impl StartValue {
    fn values(&self) -> Vec<f64> {
        match self {
            StartValue::Num(v) => vec![*v],
            StartValue::Bool(b) => vec![f64::from(u8::from(*b))],
            StartValue::List(v) => v.clone(),
        }
    }
}

/// One port: a variable's value reference, type and width.
#[derive(Clone, Debug)]
pub struct Port {
    /// Port name (the variable's, sanitised).
    pub name: String,
    /// The variable's name in the description.
    pub var: String,
    /// Its value reference (one: FMI 3 arrays are one reference).
    pub vr: [u32; 1],
    /// Its type.
    pub ty: VarType,
    /// Elements.
    pub len: usize,
    /// Unit tag.
    pub unit: Option<&'static str>,
}

/// What every instance of one `Fmu` block shares: the description as the block uses it, and the loaded library.
pub struct Shared {
    /// The FMU file, as named in messages.
    pub file: String,
    /// Co-simulation (else model exchange).
    pub cs: bool,
    /// FMI version.
    pub version: Version,
    pub inputs: Vec<Port>,
    pub outputs: Vec<Port>,
    /// Per input: some output depends on it (model exchange only; co-simulation has no feedthrough).
    pub feedthrough: Vec<bool>,
    /// The `params` to set before initialisation: type, value reference, values.
    pub starts: Vec<(VarType, [u32; 1], Vec<f64>)>,
    pub tolerance: Option<f64>,
    /// Continuous states and their names.
    pub nx: usize,
    pub state_names: Vec<String>,
    /// Event indicators.
    pub nz: usize,
    /// Get/SetFMUstate available.
    pub can_get_set_state: bool,
    /// A first instance, made and initialised at load (the block takes it; clones make their own).
    pub first: Mutex<Option<Box<dyn Api>>>,
}

/// Unit strings are `&'static str` in port specs: each distinct one is leaked once.
fn intern(s: &str) -> &'static str {
    static UNITS: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut u = UNITS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(k) = u.iter().find(|k| **k == s) {
        return k;
    }
    let k: &'static str = Box::leak(s.to_string().into_boxed_str());
    u.push(k);
    k
}

/// A port name from a variable name: every character other than an ASCII letter, digit or `_` becomes `_`
/// (`der(x)` → `der_x_`, `a.b[1]` → `a_b_1_`), a leading digit gets a `_` in front, and a name already taken gets
/// `_2`, `_3`, … appended.
pub fn port_name(var: &str, taken: &[String]) -> String {
    let mut s: String = var
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    let base = s.clone();
    let mut k = 2;
    while taken.contains(&s) {
        s = format!("{base}_{k}");
        k += 1;
    }
    s
}

fn err(param: &str, msg: String, hint: &str) -> Vec<ParamError> {
    vec![ParamError::new(param, msg).hint(hint.to_string())]
}

/// Loads `path` (relative to the diagram) for a block.
pub fn load(
    path: &str,
    interface: Interface,
    params: &BTreeMap<String, StartValue>,
    tolerance: Option<f64>,
    ctx: &BuildCtx,
) -> Result<Shared, Vec<ParamError>> {
    let full = ctx.dir.join(path);
    let file = full.display().to_string();
    let bytes = ctrlgraph_core::files::read_bounded(&full, MAX_FMU_BYTES).map_err(|e| {
        err("path", format!("cannot read the FMU {file}: {e}"), "give the path of a .fmu file, relative to the diagram (build the test FMUs with `python3 tests/fmi/build.py target/fmi`)")
    })?;
    ctx.inputs.record(Input::of(&full, &bytes));
    let dir = Arc::new(
        archive::unpack(&full, &bytes)
            .map_err(|e| err("path", e, "export the FMU again from its tool"))?,
    );
    let text = std::fs::read_to_string(dir.dir().join("modelDescription.xml")).map_err(|e| {
        err(
            "path",
            format!("{file} is not an FMU: it has no readable modelDescription.xml ({e})"),
            "export the FMU again from its tool",
        )
    })?;
    let model = Model::parse(&file, &text)
        .map_err(|e| err("path", e, "export the FMU as FMI 2.0 or 3.0 from its tool"))?;
    // Auto: model exchange when the FMU has it with continuous states (the diagram's solver then integrates it
    // and locates its events), else co-simulation.
    let me_ok = model.me.is_some() && !model.states.is_empty();
    let cs = match (interface, &model.me, &model.cs) {
        (Interface::Me, Some(_), _) => false,
        (Interface::Auto, Some(_), _) if me_ok || model.cs.is_none() => false,
        (Interface::Cs | Interface::Auto, _, Some(_)) => true,
        (Interface::Me, None, _) => {
            return Err(err(
                "interface",
                format!("{file} has no model-exchange interface"),
                "use interface: \"cs\" (or \"auto\")",
            ))
        }
        (_, _, _) => {
            return Err(err(
                "interface",
                format!("{file} has no co-simulation interface"),
                "use interface: \"me\" (or \"auto\")",
            ))
        }
    };
    let iface = if cs {
        model.cs.clone()
    } else {
        model.me.clone()
    }
    .unwrap_or_else(|| unreachable!("chosen above"));
    // Ports.
    let mut taken = Vec::new();
    let (mut inputs, mut outputs) = (Vec::new(), Vec::new());
    for v in &model.vars {
        let is_in = v.causality == "input";
        if !is_in && v.causality != "output" {
            continue;
        }
        let Some(ty) = v.ty else {
            return Err(err("path", format!("{file}: {} `{}` is of type {}, which the Fmu block does not support yet (Real/Float64, Integer/Int32, Boolean)", v.causality, v.name, v.type_name), "export the FMU with Real/Float64 inputs and outputs"));
        };
        if v.dynamic_size || (ty != VarType::Real && v.len > 64) {
            return Err(err("path", format!("{file}: {} `{}` is an array of a size the block does not support (sized by a structural parameter, or an Int32/Boolean array of more than 64)", v.causality, v.name), "export the FMU with fixed-size Float64 arrays"));
        }
        let name = port_name(&v.name, &taken);
        taken.push(name.clone());
        let p = Port {
            name,
            var: v.name.clone(),
            vr: [v.vr],
            ty,
            len: v.len,
            unit: v.unit.as_deref().map(intern),
        };
        if is_in {
            inputs.push(p)
        } else {
            outputs.push(p)
        }
    }
    // Feedthrough (model exchange): an input feeds through when an output depends on it; an output without a
    // `dependencies` list (or missing from ModelStructure) depends on everything.
    let mut feedthrough = vec![false; inputs.len()];
    if !cs {
        for o in &outputs {
            let i = model.find(&o.var).unwrap_or(usize::MAX);
            match model.outputs.iter().find(|(k, _)| *k == i) {
                Some((_, Some(deps))) => {
                    for d in deps {
                        if let Some(k) = inputs.iter().position(|p| Some(*d) == model.find(&p.var))
                        {
                            feedthrough[k] = true;
                        }
                    }
                }
                _ => feedthrough.iter_mut().for_each(|f| *f = true),
            }
        }
    }
    // Start values.
    let mut starts = Vec::new();
    let mut errs = Vec::new();
    let settable: Vec<&str> = model
        .vars
        .iter()
        .filter(|v| {
            v.ty.is_some()
                && matches!(v.causality.as_str(), "parameter" | "input")
                && v.variability != "constant"
        })
        .map(|v| v.name.as_str())
        .collect();
    for (name, value) in params {
        let Some(v) = model.find(name).map(|i| &model.vars[i]) else {
            errs.push(
                ParamError::new("params", format!("{file} has no variable `{name}`")).hint(
                    format!("the parameters and inputs it has: {}", settable.join(", ")),
                ),
            );
            continue;
        };
        if !settable.contains(&name.as_str()) {
            errs.push(
                ParamError::new(
                    "params",
                    format!(
                        "`{name}` of {file} is a {} {} variable{}, whose start value cannot be set",
                        v.variability,
                        v.causality,
                        v.ty.map_or(format!(" of type {}", v.type_name), |_| String::new())
                    ),
                )
                .hint(format!("set one of: {}", settable.join(", "))),
            );
            continue;
        }
        let vals = value.values();
        if vals.len() != v.len {
            errs.push(
                ParamError::new(
                    "params",
                    format!(
                        "`{name}` of {file} has {} elements; {} given",
                        v.len,
                        vals.len()
                    ),
                )
                .hint("give one number per element"),
            );
            continue;
        }
        if v.ty == Some(VarType::Integer)
            && vals
                .iter()
                .any(|x| x.fract() != 0.0 || x.abs() > i32::MAX as f64)
        {
            errs.push(
                ParamError::new(
                    "params",
                    format!("`{name}` of {file} is an integer; {vals:?} given"),
                )
                .hint("give a whole number"),
            );
            continue;
        }
        starts.push((v.ty.unwrap_or(VarType::Real), [v.vr], vals));
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    let mut state_names = Vec::new();
    let mut nx = 0;
    for &(s, _) in &model.states {
        let v = &model.vars[s];
        nx += v.len;
        if v.len == 1 {
            state_names.push(v.name.clone());
        } else {
            state_names.extend((0..v.len).map(|k| format!("{}[{k}]", v.name)));
        }
    }
    if !cs && nx == 0 {
        return Err(err("interface", format!("{file}: its model-exchange interface has no continuous states, which the Fmu block does not run yet"), "use interface: \"cs\" when the FMU has co-simulation"));
    }
    // The binary.
    let so = dir
        .dir()
        .join("binaries")
        .join(if model.version == Version::V2 {
            "linux64"
        } else {
            "x86_64-linux"
        })
        .join(format!("{}.so", iface.model_identifier));
    if !so.is_file() {
        let have: Vec<String> = std::fs::read_dir(dir.dir().join("binaries"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        return Err(err("path", format!("{file} has no binary for Linux x86-64 ({} is missing; it has binaries for: {})", so.strip_prefix(dir.dir()).unwrap_or(&so).display(), if have.is_empty() { "none".into() } else { have.join(", ") }), "export the FMU with a Linux x86-64 binary (or build it from its sources for this platform)"));
    }
    let first: Box<dyn Api> = match model.version {
        Version::V2 => {
            let lib = fmi2::open(&so, dir, cs, &model.token, &ctx.block_id)
                .map_err(|e| err("path", format!("{file}: {e}"), "export the FMU again"))?;
            Box::new(fmi2::instantiate(&lib).map_err(|e| {
                err(
                    "path",
                    format!("{file}: {e}"),
                    "check the FMU with FMPy or its tool's checker",
                )
            })?)
        }
        Version::V3 => {
            let lib = fmi3::open(&so, dir, cs, &model.token, &ctx.block_id)
                .map_err(|e| err("path", format!("{file}: {e}"), "export the FMU again"))?;
            Box::new(fmi3::instantiate(&lib).map_err(|e| {
                err(
                    "path",
                    format!("{file}: {e}"),
                    "check the FMU with FMPy or its tool's checker",
                )
            })?)
        }
    };
    Ok(Shared {
        file,
        cs,
        version: model.version,
        inputs,
        outputs,
        feedthrough,
        starts,
        tolerance: tolerance.or(model.tolerance),
        nx,
        state_names,
        nz: if cs { 0 } else { model.event_indicators },
        can_get_set_state: iface.can_get_set_state,
        first: Mutex::new(Some(first)),
    })
}
