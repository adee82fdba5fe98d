//! `Onnx`: runs an ONNX network once per tick (S7.6), `y = denorm(net(norm(u)))`, with tract (pure Rust).
//!
//! The model is read, checked and optimised when the block is built (i.e. when the diagram is validated), for a
//! fixed input shape `[1, inputs]`. Each tick copies `u` into a preallocated input tensor, runs the plan through a
//! state created once, and copies the output back. [`OnnxModel`] and [`Runner`] are the same machinery without the
//! block around it (used by `ctrlgraph nn`).

use super::dense::DenseChain;
use super::export::{parse_list, KEY_IN_MEAN, KEY_IN_STD, KEY_OUT_MEAN, KEY_OUT_STD};
use crate::ports::ports;
use crate::validate::at_least_one;
use ctrlgraph_core::{
    Block, BlockSpec, BuildCtx, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use prost::Message;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::prelude::*;

ctrlgraph_core::params! {
    /// Parameters of `Onnx`.
    pub struct OnnxParams {
        /// The `.onnx` file, relative to the folder of the diagram file that declares the block.
        model: String,
        /// Size of the input `u` (must equal the model's input width).
        inputs: usize,
        /// Size of the output `y` (must equal the model's output width).
        outputs: usize,
        /// Expected element type of the model, `"f32"` or `"f64"` (checked when given; the block reads and writes
        /// f64 signals either way).
        dtype: Option<String> = None,
        /// Apply the normalisation stored in the model's metadata (`ctrlgraph.in_mean`…), when it has one.
        normalize: bool = true,
        /// `"auto"`: a plain chain of dense layers (Gemm or MatMul+Add, Relu) runs on ctrlgraph's direct
        /// evaluator, anything else on tract; `"tract"`: always tract.
        engine: String = "auto".to_string(),
    }
}

/// Element type of a model's input and output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// 32-bit floats (`FLOAT`), what PyTorch and [`mlp_to_onnx`](super::export::mlp_to_onnx) write.
    F32,
    /// 64-bit floats (`DOUBLE`).
    F64,
}

impl Dtype {
    fn parse(s: &str) -> Option<Dtype> {
        match s {
            "f32" | "float32" | "float" => Some(Dtype::F32),
            "f64" | "float64" | "double" => Some(Dtype::F64),
            _ => None,
        }
    }
    fn datum(self) -> DatumType {
        match self {
            Dtype::F32 => DatumType::F32,
            Dtype::F64 => DatumType::F64,
        }
    }
}

impl fmt::Display for Dtype {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(match self {
            Dtype::F32 => "f32",
            Dtype::F64 => "f64",
        })
    }
}

/// One dimension of a declared tensor shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Dim {
    /// A fixed size.
    Fixed(usize),
    /// A named dynamic size (`N`, `batch_size`).
    Symbol(String),
    /// Not given.
    Unknown,
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            Dim::Fixed(n) => write!(f, "{n}"),
            Dim::Symbol(s) => f.write_str(s),
            Dim::Unknown => f.write_str("?"),
        }
    }
}

/// A declared graph input or output.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorDecl {
    /// Name in the graph.
    pub name: String,
    /// Element type as the ONNX enum name (`FLOAT`, `DOUBLE`…).
    pub elem: String,
    /// Declared shape (empty when the model gives none).
    pub dims: Vec<Dim>,
}

impl TensorDecl {
    /// `[N, 8]`.
    pub fn shape_text(&self) -> String {
        let d: Vec<String> = self.dims.iter().map(|d| d.to_string()).collect();
        format!("[{}]", d.join(", "))
    }
    /// The last dimension when it is fixed (the feature width of a `[batch, width]` tensor).
    pub fn width(&self) -> Option<usize> {
        match self.dims.last() {
            Some(Dim::Fixed(n)) => Some(*n),
            _ => None,
        }
    }
}

/// Normalisation read from a model's metadata, in f64.
#[derive(Clone, Debug, PartialEq)]
pub struct Norm {
    /// Input mean.
    pub in_mean: Vec<f64>,
    /// Input standard deviation.
    pub in_std: Vec<f64>,
    /// Output mean.
    pub out_mean: Vec<f64>,
    /// Output standard deviation.
    pub out_std: Vec<f64>,
}

/// An ONNX file read and checked, not yet optimised for a shape.
#[derive(Clone, Debug)]
pub struct OnnxModel {
    /// Where it was read from.
    pub path: PathBuf,
    /// The one graph input.
    pub input: TensorDecl,
    /// The one graph output.
    pub output: TensorDecl,
    /// Element type (of the input; the output must have the same).
    pub dtype: Dtype,
    /// Operator types of the graph nodes, in graph order.
    pub ops: Vec<String>,
    /// `metadata_props`, in file order.
    pub metadata: Vec<(String, String)>,
    /// Normalisation from the metadata, if all four keys are present.
    pub norm: Option<Norm>,
    /// `producer_name producer_version`.
    pub producer: String,
    /// Opset of the default domain.
    pub opset: i64,
    proto: pb::ModelProto,
}

fn elem_name(t: i32) -> String {
    DataType::try_from(t)
        .map(|d| d.as_str_name().to_string())
        .unwrap_or_else(|_| format!("type {t}"))
}

fn decl(v: &pb::ValueInfoProto) -> TensorDecl {
    use pb::tensor_shape_proto::dimension::Value;
    let mut elem = "?".to_string();
    let mut dims = Vec::new();
    if let Some(pb::type_proto::Value::TensorType(t)) =
        v.r#type.as_ref().and_then(|t| t.value.as_ref())
    {
        elem = elem_name(t.elem_type);
        if let Some(s) = &t.shape {
            dims = s
                .dim
                .iter()
                .map(|d| match &d.value {
                    Some(Value::DimValue(n)) if *n >= 0 => Dim::Fixed(*n as usize),
                    Some(Value::DimParam(s)) if !s.is_empty() => Dim::Symbol(s.clone()),
                    _ => Dim::Unknown,
                })
                .collect();
        }
    }
    TensorDecl {
        name: v.name.clone(),
        elem,
        dims,
    }
}

/// Largest model file read (1 GiB): the paper's networks are a few kB.
pub const MAX_MODEL_BYTES: u64 = 1 << 30;

/// The first field tag of an ONNX file, (field number, wire type), as a `ModelProto` may begin: ir_version,
/// producer name and version, domain, model_version, doc_string, graph, opset_import, metadata_props,
/// training_info, functions, configuration.
const MODEL_FIELDS: &[(u64, u64)] = &[
    (1, 0),
    (2, 2),
    (3, 2),
    (4, 2),
    (5, 0),
    (6, 2),
    (7, 2),
    (8, 2),
    (14, 2),
    (20, 2),
    (25, 2),
    (26, 2),
];

/// Reads the first bytes of a regular file at `path` (not the whole file, which may be up to [`MAX_MODEL_BYTES`]
/// of anything) and refuses it when they cannot begin an ONNX protobuf. Devices, FIFOs and unreadable paths are
/// left to the bounded read, which names them.
fn check_header(path: &Path) -> Result<(), String> {
    use std::io::Read;
    let regular = std::fs::metadata(path).is_ok_and(|m| m.is_file());
    let Some(mut f) = regular.then(|| std::fs::File::open(path).ok()).flatten() else {
        return Ok(());
    };
    let mut head = [0u8; 10];
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return Ok(()),
        }
    }
    if n == 0 {
        return Ok(());
    }
    // The first tag, a varint of at most 5 bytes.
    let mut tag = 0u64;
    for (i, b) in head[..n.min(5)].iter().enumerate() {
        tag |= u64::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            break;
        }
    }
    if MODEL_FIELDS.contains(&(tag >> 3, tag & 7)) {
        return Ok(());
    }
    Err(format!(
        "{} is not an ONNX model: it begins with byte {:#04x}, which begins no ONNX protobuf (the file was not \
         read further); give a model exported to ONNX, e.g. by torch.onnx.export",
        path.display(),
        head[0]
    ))
}

impl OnnxModel {
    /// Reads `path` and checks that it is an ONNX model with one f32 or f64 input of rank 2 (`[batch, inputs]`) and
    /// one output of rank 2. Every error names the file.
    pub fn load(path: &Path) -> Result<OnnxModel, String> {
        Self::load_into(path, &Default::default())
    }

    /// [`OnnxModel::load`], recording the file into `inputs` (a block's build context: the run's fingerprint).
    pub fn load_into(
        path: &Path,
        inputs: &ctrlgraph_core::files::InputLog,
    ) -> Result<OnnxModel, String> {
        let p = path.display();
        check_header(path)?;
        let bytes = inputs
            .read_bounded(path, MAX_MODEL_BYTES)
            .map_err(|e| format!("cannot read model {p}: {e}"))?;
        let proto = pb::ModelProto::decode(bytes.as_slice()).map_err(|e| {
            format!("{p} is not an ONNX model (cannot decode it as an ONNX protobuf: {e})")
        })?;
        let graph = proto
            .graph
            .as_ref()
            .ok_or_else(|| format!("{p} is not an ONNX model (it has no graph)"))?;
        let inits: Vec<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
        let ins: Vec<&pb::ValueInfoProto> = graph
            .input
            .iter()
            .filter(|i| !inits.contains(&i.name.as_str()))
            .collect();
        if ins.len() != 1 || graph.output.len() != 1 {
            return Err(format!(
                "{p}: the model has {} inputs and {} outputs; the Onnx block needs exactly one of each",
                ins.len(),
                graph.output.len()
            ));
        }
        let input = decl(ins[0]);
        let output = decl(&graph.output[0]);
        for (what, d) in [("input", &input), ("output", &output)] {
            if d.dims.len() != 2 {
                return Err(format!(
                    "{p}: model {what} `{}` has rank {} (shape {}); expected rank 2, [batch, width]",
                    d.name,
                    d.dims.len(),
                    d.shape_text()
                ));
            }
        }
        let dtype = match input.elem.as_str() {
            "FLOAT" => Dtype::F32,
            "DOUBLE" => Dtype::F64,
            other => {
                return Err(format!(
                    "{p}: model input `{}` is {other}; only FLOAT (f32) and DOUBLE (f64) models are supported",
                    input.name
                ))
            }
        };
        if output.elem != input.elem {
            return Err(format!(
                "{p}: model output `{}` is {} but its input is {}; both must be the same float type",
                output.name, output.elem, input.elem
            ));
        }
        if let Some(Dim::Fixed(b)) = input.dims.first() {
            if *b != 1 {
                return Err(format!(
                    "{p}: model input `{}` has a fixed batch of {b} (shape {}); expected 1 or a dynamic batch",
                    input.name,
                    input.shape_text()
                ));
            }
        }
        let metadata: Vec<(String, String)> = proto
            .metadata_props
            .iter()
            .map(|e| (e.key.clone(), e.value.clone()))
            .collect();
        let norm = read_norm(&metadata).map_err(|e| format!("{p}: {e}"))?;
        let opset = proto
            .opset_import
            .iter()
            .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
            .map(|o| o.version)
            .unwrap_or(0);
        Ok(OnnxModel {
            path: path.to_path_buf(),
            ops: graph.node.iter().map(|n| n.op_type.clone()).collect(),
            producer: format!("{} {}", proto.producer_name, proto.producer_version)
                .trim()
                .to_string(),
            input,
            output,
            dtype,
            metadata,
            norm,
            opset,
            proto,
        })
    }

    /// Input width when the model fixes it.
    pub fn inputs(&self) -> Option<usize> {
        self.input.width()
    }

    /// Output width when the model fixes it.
    pub fn outputs(&self) -> Option<usize> {
        self.output.width()
    }

    /// Optimises the model for input `[1, inputs]` and creates its run state. Checks `inputs` against the model's
    /// input width, and the output width (and a stored normalisation) against what the model computes.
    pub fn runner(&self, inputs: usize) -> Result<Runner, String> {
        let p = self.path.display();
        if let Some(m) = self.inputs() {
            if m != inputs {
                return Err(format!("{p}: inputs: declared {inputs}, model has {m}"));
            }
        }
        let dir = self.path.parent().and_then(|d| d.to_str());
        let parsed = tract_onnx::onnx()
            .parse(&self.proto, dir)
            .map_err(|e| format!("{p}: tract cannot read the model: {e:#}"))?;
        if !parsed.unresolved_inputs.is_empty() {
            return Err(format!(
                "{p}: the model refers to undefined tensors {:?}",
                parsed.unresolved_inputs
            ));
        }
        let mut model = parsed.model;
        let fact = InferenceFact::dt_shape(self.dtype.datum(), tvec!(1, inputs));
        let typed = model
            .set_input_fact(0, fact)
            .and_then(|_| model.into_optimized())
            .map_err(|e| {
                format!("{p}: tract cannot optimise the model for input [1, {inputs}]: {e:#}")
            })?;
        let out = typed
            .output_fact(0)
            .map_err(|e| format!("{p}: {e:#}"))?
            .clone();
        let shape: Option<Vec<usize>> = out.shape.as_concrete().map(|s| s.to_vec());
        let outputs = match shape.as_deref() {
            Some([1, m]) => *m,
            Some(other) => {
                return Err(format!(
                    "{p}: for input [1, {inputs}] the model outputs shape {other:?}; expected [1, outputs]"
                ))
            }
            None => return Err(format!("{p}: the model's output shape is not fixed ({:?})", out.shape)),
        };
        if out.datum_type != self.dtype.datum() {
            return Err(format!(
                "{p}: the model outputs {:?} for a {} input",
                out.datum_type, self.dtype
            ));
        }
        if let Some(n) = &self.norm {
            for (k, v, want) in [
                (KEY_IN_MEAN, &n.in_mean, inputs),
                (KEY_IN_STD, &n.in_std, inputs),
                (KEY_OUT_MEAN, &n.out_mean, outputs),
                (KEY_OUT_STD, &n.out_std, outputs),
            ] {
                if v.len() != want {
                    return Err(format!(
                        "{p}: metadata {k} has {} numbers, the model has {want} {}",
                        v.len(),
                        if k.contains(".in_") {
                            "inputs"
                        } else {
                            "outputs"
                        }
                    ));
                }
            }
        }
        let plan = typed
            .into_runnable()
            .map_err(|e| format!("{p}: tract cannot plan the model: {e:#}"))?;
        let state = TypedSimpleState::new(&plan).map_err(|e| format!("{p}: {e:#}"))?;
        let input = match self.dtype {
            Dtype::F32 => Tensor::zero::<f32>(&[1, inputs]),
            Dtype::F64 => Tensor::zero::<f64>(&[1, inputs]),
        }
        .map_err(|e| format!("{e:#}"))?;
        // The dense fast path only where it computes exactly this model for this input width.
        let fast = DenseChain::from_proto(&self.proto, self.dtype)
            .filter(|c| c.inputs() == inputs && c.widths().last() == Some(&outputs));
        Ok(Runner {
            plan,
            state,
            fast,
            input: Arc::new(input),
            dtype: self.dtype,
            inputs,
            outputs,
            norm: self.norm.clone(),
            scratch: vec![0.0; inputs],
        })
    }
}

fn read_norm(meta: &[(String, String)]) -> Result<Option<Norm>, String> {
    let get = |k: &str| meta.iter().find(|(m, _)| m == k).map(|(_, v)| v.as_str());
    let keys = [KEY_IN_MEAN, KEY_IN_STD, KEY_OUT_MEAN, KEY_OUT_STD];
    let present: Vec<&str> = keys.iter().copied().filter(|k| get(k).is_some()).collect();
    if present.is_empty() {
        return Ok(None);
    }
    if present.len() != keys.len() {
        let missing: Vec<&str> = keys.iter().copied().filter(|k| get(k).is_none()).collect();
        return Err(format!(
            "incomplete normalisation metadata: has {}, lacks {}",
            present.join(", "),
            missing.join(", ")
        ));
    }
    let list = |k: &str| parse_list(get(k).unwrap_or("")).map_err(|e| format!("metadata {k}: {e}"));
    let n = Norm {
        in_mean: list(KEY_IN_MEAN)?,
        in_std: list(KEY_IN_STD)?,
        out_mean: list(KEY_OUT_MEAN)?,
        out_std: list(KEY_OUT_STD)?,
    };
    if n.in_std.contains(&0.0) {
        return Err(format!("metadata {KEY_IN_STD} has a zero"));
    }
    Ok(Some(n))
}

/// A model optimised for input `[1, inputs]` with its own run state. Cloning gives an independent runner that shares
/// the optimised plan.
#[derive(Debug)]
pub struct Runner {
    plan: Arc<TypedRunnableModel>,
    state: TypedSimpleState,
    fast: Option<DenseChain>,
    input: Arc<Tensor>,
    dtype: Dtype,
    inputs: usize,
    outputs: usize,
    norm: Option<Norm>,
    scratch: Vec<f64>,
}

impl Clone for Runner {
    fn clone(&self) -> Self {
        Runner {
            plan: Arc::clone(&self.plan),
            // A fresh session on the shared plan (tract gives a clone its own session id).
            state: self.state.clone(),
            fast: self.fast.clone(),
            // Own input tensor: sharing it would make the first write of either copy allocate.
            input: Arc::new((*self.input).clone()),
            dtype: self.dtype,
            inputs: self.inputs,
            outputs: self.outputs,
            norm: self.norm.clone(),
            scratch: self.scratch.clone(),
        }
    }
}

impl Runner {
    /// Input width.
    pub fn inputs(&self) -> usize {
        self.inputs
    }
    /// Output width.
    pub fn outputs(&self) -> usize {
        self.outputs
    }
    /// Normalisation stored in the model, if any.
    pub fn norm(&self) -> Option<&Norm> {
        self.norm.as_ref()
    }

    /// Which engine [`Runner::run`] uses: `"dense"` (the model is a plain dense chain, see
    /// [`dense`](super::dense)) or `"tract"`.
    pub fn engine(&self) -> &'static str {
        if self.fast.is_some() {
            "dense"
        } else {
            "tract"
        }
    }

    /// Layer widths when the dense path recognised the model, e.g. `[8, 80, 50, 30, 4]`.
    pub fn dense_widths(&self) -> Option<Vec<usize>> {
        self.fast.as_ref().map(DenseChain::widths)
    }

    /// Drops the dense path: every call goes through tract.
    pub fn tract_only(mut self) -> Self {
        self.fast = None;
        self
    }

    /// Evaluates the model on one sample: `y = net(u)`, or with `normalize` (and a stored normalisation)
    /// `y = net((u − in_mean)/in_std)·out_std + out_mean`. `u` has `inputs` and `y` `outputs` elements. Uses the
    /// dense path when the model is a dense chain, tract otherwise.
    pub fn run(&mut self, u: &[f64], y: &mut [f64], normalize: bool) -> Result<(), String> {
        self.run_with(u, y, normalize, false)
    }

    /// [`Runner::run`] through tract, whatever the model (what the dense path is tested against).
    pub fn run_tract(&mut self, u: &[f64], y: &mut [f64], normalize: bool) -> Result<(), String> {
        self.run_with(u, y, normalize, true)
    }

    fn run_with(
        &mut self,
        u: &[f64],
        y: &mut [f64],
        normalize: bool,
        tract: bool,
    ) -> Result<(), String> {
        assert_eq!(u.len(), self.inputs, "input width");
        assert_eq!(y.len(), self.outputs, "output width");
        let norm = if normalize { self.norm.as_ref() } else { None };
        self.scratch.copy_from_slice(u);
        if let Some(n) = norm {
            for ((x, m), s) in self.scratch.iter_mut().zip(&n.in_mean).zip(&n.in_std) {
                *x = (*x - m) / s;
            }
        }
        if let Some(f) = self.fast.as_mut().filter(|_| !tract) {
            f.run(&self.scratch, y);
            self.denormalize(y, normalize);
            return Ok(());
        }
        // Unique again since the last `reset_turn`: no copy, no allocation.
        let t = Arc::make_mut(&mut self.input);
        let mut view = t.try_as_plain_ram_mut().map_err(|e| format!("{e:#}"))?;
        match self.dtype {
            Dtype::F32 => {
                let s = view.as_slice_mut::<f32>().map_err(|e| format!("{e:#}"))?;
                for (d, x) in s.iter_mut().zip(&self.scratch) {
                    *d = *x as f32;
                }
            }
            Dtype::F64 => view
                .as_slice_mut::<f64>()
                .map_err(|e| format!("{e:#}"))?
                .copy_from_slice(&self.scratch),
        }
        let r = self.exec(y);
        // Drop every value of the turn (the input's second reference included), whatever happened.
        let _ = self.state.reset_turn();
        r?;
        self.denormalize(y, normalize);
        Ok(())
    }

    fn denormalize(&self, y: &mut [f64], normalize: bool) {
        if let Some(n) = self.norm.as_ref().filter(|_| normalize) {
            for ((v, m), s) in y.iter_mut().zip(&n.out_mean).zip(&n.out_std) {
                *v = *v * s + m;
            }
        }
    }

    fn exec(&mut self, y: &mut [f64]) -> Result<(), String> {
        let e = |e: TractError| format!("{e:#}");
        self.state
            .set_input(0, TValue::from_const(Arc::clone(&self.input)))
            .map_err(e)?;
        self.state.exec().map_err(e)?;
        let out = self.state.output(0).map_err(e)?;
        let view = out.try_as_plain_ram().map_err(e)?;
        match self.dtype {
            Dtype::F32 => {
                for (d, x) in y.iter_mut().zip(view.as_slice::<f32>().map_err(e)?) {
                    *d = f64::from(*x);
                }
            }
            Dtype::F64 => y.copy_from_slice(view.as_slice::<f64>().map_err(e)?),
        }
        Ok(())
    }
}

/// The `Onnx` block.
#[derive(Clone, Debug)]
pub struct Onnx {
    runner: Runner,
    normalize: bool,
}

impl Onnx {
    /// Loads, checks and optimises the model (`ctx.dir.join(model)`).
    pub fn new(p: &OnnxParams, ctx: &BuildCtx) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        at_least_one("inputs", p.inputs as u64, None, &mut errs);
        at_least_one("outputs", p.outputs as u64, None, &mut errs);
        let want = match p.dtype.as_deref().map(|s| (s, Dtype::parse(s))) {
            Some((_, Some(d))) => Some(d),
            Some((s, None)) => {
                errs.push(
                    ParamError::new("dtype", format!("unknown dtype `{s}`"))
                        .hint("use \"f32\" or \"f64\""),
                );
                None
            }
            None => None,
        };
        let tract_only = match p.engine.as_str() {
            "auto" => false,
            "tract" => true,
            other => {
                errs.push(
                    ParamError::new("engine", format!("unknown engine `{other}`"))
                        .hint("use \"auto\" (dense fast path when the model allows) or \"tract\""),
                );
                false
            }
        };
        if !errs.is_empty() {
            return Err(errs);
        }
        let path = ctx.dir.join(&p.model);
        let model = OnnxModel::load_into(&path, &ctx.inputs).map_err(|e| {
            vec![ParamError::new("model", e)
                .hint("`model` is a path to an .onnx file, relative to the diagram file's folder")]
        })?;
        let shown = path.display();
        if let Some(d) = want {
            if d != model.dtype {
                errs.push(ParamError::new(
                    "dtype",
                    format!("{shown}: dtype: declared {d}, model has {}", model.dtype),
                ));
            }
        }
        if let Some(m) = model.inputs() {
            if m != p.inputs {
                errs.push(
                    ParamError::new(
                        "inputs",
                        format!("{shown}: inputs: declared {}, model has {m}", p.inputs),
                    )
                    // A width-0 model takes no input and cannot be used at all (the block needs inputs ≥ 1).
                    .hint(if m == 0 {
                        "the model takes no input: this block needs a network with at least one input".to_string()
                    } else {
                        format!("set `inputs: {m}`")
                    }),
                );
            }
        }
        if let Some(m) = model.outputs() {
            if m != p.outputs {
                errs.push(
                    ParamError::new(
                        "outputs",
                        format!("{shown}: outputs: declared {}, model has {m}", p.outputs),
                    )
                    .hint(format!("set `outputs: {m}`")),
                );
            }
        }
        if !errs.is_empty() {
            return Err(errs);
        }
        let mut runner = model
            .runner(p.inputs)
            .map_err(|e| vec![ParamError::new("model", e)])?;
        if tract_only {
            runner = runner.tract_only();
        }
        if runner.outputs() != p.outputs {
            return Err(vec![ParamError::new(
                "outputs",
                format!(
                    "{shown}: outputs: declared {}, model has {}",
                    p.outputs,
                    runner.outputs()
                ),
            )
            .hint(format!("set `outputs: {}`", runner.outputs()))]);
        }
        Ok(Onnx {
            runner,
            normalize: p.normalize,
        })
    }

    /// The runner inside (its sizes and normalisation).
    pub fn runner(&self) -> &Runner {
        &self.runner
    }
}

/// Port indices (see [`crate::ports`]).
impl Onnx {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Onnx {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![
                Self::IN_U => PortSpec::input("u", Shape::vector(self.runner.inputs()))
                    .doc("network input"),
            ],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::vector(self.runner.outputs()))
                    .doc("network output"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        if self
            .runner
            .run(u.get(Self::IN_U), out, self.normalize)
            .is_err()
        {
            // The executor's NaN guard stops the run and names this block.
            out.fill(f64::NAN);
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Onnx`.
pub fn register(r: &mut Registry) {
    r.register::<OnnxParams, Onnx, _>(
        "Onnx",
        "neural",
        "A neural network from an ONNX file (S7.6), e.g. the DNN reference generator (8 → 4) or disturbance \
         estimator (2 → 2): y = net(u), run with tract (pure Rust) once per tick. With `normalize` and the \
         model's `ctrlgraph.*` metadata, y = net((u − in_mean)/in_std)·out_std + out_mean. The model is loaded and \
         checked when the diagram is validated; f32 and f64 models. Check a model with `ctrlgraph nn info`.",
        "model: \"tests/fixtures/models/mlp_2_5_3.onnx\", inputs: 2, outputs: 3",
        |p, ctx| Onnx::new(&p, ctx),
    );
}
