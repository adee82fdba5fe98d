//! Block kinds written in Python (`ctrlgraph.register_block`), for prototyping a law before writing it in Rust.
//!
//! A kind is registered into every later load of the process (`ctrlgraph::load::extend_registry`). Each block of
//! that kind owns, for each input, a `bytearray` and a numpy float64 view of it, made once; a tick copies the
//! inputs into them and calls `output(block, inputs)` (and `update(block, inputs)`) with the GIL taken. `block` is
//! a `types.SimpleNamespace` with `id`, `kind`, `params` (dict), `state` (dict, the block's own), `t`, `dt`.
//!
//! A block cannot return an error to the executor, so a Python exception (or a bad return value) is kept here,
//! the block writes NaN to its outputs from then on, and the executor's finite check stops the run at that tick;
//! the caller then raises `BlockError` naming the block, with the Python exception as its `__cause__`.

use crate::BlockError;
use ctrlgraph_core::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use ctrlgraph_core::params::{FromParams, ParamDoc, ParamError, ParamMap};
use ctrlgraph_core::registry::BuildCtx;
use ctrlgraph_core::Shape;
use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Once};

/// A registered Python kind.
struct Kind {
    name: &'static str,
    doc: &'static str,
    inputs: Vec<(String, usize)>,
    outputs: Vec<(String, usize)>,
    /// Declared parameters and their defaults (`None`: required).
    params: Vec<(String, Option<Py<PyAny>>)>,
    state: Py<PyAny>,
    output: Py<PyAny>,
    update: Option<Py<PyAny>>,
    feedthrough: bool,
}

static KINDS: Mutex<Vec<Arc<Kind>>> = Mutex::new(Vec::new());

/// The first failure of a Python block since the last [`take_error`].
static ERROR: Mutex<Option<PyErr>> = Mutex::new(None);
static HAS_ERROR: AtomicBool = AtomicBool::new(false);

/// Python calls made by Python blocks (output and update), for measuring their cost.
static CALLS: AtomicU64 = AtomicU64::new(0);

/// Adds the registered kinds to every registry the runtime builds.
pub fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        ctrlgraph::load::extend_registry(|reg| {
            let kinds = KINDS.lock().unwrap_or_else(|e| e.into_inner()).clone();
            for k in kinds {
                let doc = k.doc;
                reg.register::<Raw, PyBlock, _>(k.name, "python", doc, "", move |p, ctx| {
                    build(&k, p.0, ctx)
                });
            }
        });
    });
}

/// Whether a Python block failed since the last [`take_error`].
pub fn has_error() -> bool {
    HAS_ERROR.load(Ordering::Relaxed)
}

/// The Python block failure kept since the last call, as the exception to raise.
pub fn take_error(_py: Python<'_>) -> Option<PyErr> {
    if !has_error() {
        return None;
    }
    HAS_ERROR.store(false, Ordering::Relaxed);
    ERROR.lock().unwrap_or_else(|e| e.into_inner()).take()
}

fn keep_error(e: PyErr) {
    let mut slot = ERROR.lock().unwrap_or_else(|e| e.into_inner());
    if slot.is_none() {
        *slot = Some(e);
    }
    HAS_ERROR.store(true, Ordering::Relaxed);
}

/// The parameters as written in the diagram, checked against the kind's declaration when the block is built.
struct Raw(ParamMap);

impl FromParams for Raw {
    fn from_params(p: &ParamMap) -> Result<Self, Vec<ParamError>> {
        Ok(Raw(p.clone()))
    }
    fn docs() -> Vec<ParamDoc> {
        Vec::new()
    }
}

/// One Python block of a plan.
struct PyBlock {
    kind: Arc<Kind>,
    id: String,
    /// The `block` argument of the callbacks.
    ns: Py<PyAny>,
    /// One bytearray per input, viewed by the arrays of `inputs`.
    bufs: Vec<Py<PyByteArray>>,
    /// `{input name: numpy view}`.
    inputs: Py<PyDict>,
    failed: bool,
}

fn ron_to_py(py: Python<'_>, v: &ron::Value) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| PyValueError::new_err(format!("parameter not representable: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

fn build(kind: &Arc<Kind>, p: ParamMap, ctx: &BuildCtx) -> Result<PyBlock, Vec<ParamError>> {
    let mut errs = vec![];
    let known: Vec<&str> = kind.params.iter().map(|(n, _)| n.as_str()).collect();
    p.check_unknown(&known, &mut errs);
    for (name, default) in &kind.params {
        if default.is_none() && p.get(name).is_none() {
            errs.push(ParamError::missing(name));
        }
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    Python::attach(|py| {
        let made = (|| -> PyResult<PyBlock> {
            let params = PyDict::new(py);
            for (name, default) in &kind.params {
                match p.get(name) {
                    Some(v) => params.set_item(name, ron_to_py(py, v)?)?,
                    None => {
                        if let Some(d) = default {
                            params.set_item(name, d.bind(py))?
                        }
                    }
                }
            }
            let state = deepcopy(py, kind.state.bind(py))?;
            let ns = py.import("types")?.getattr("SimpleNamespace")?.call0()?;
            ns.setattr("id", &ctx.block_id)?;
            ns.setattr("kind", kind.name)?;
            ns.setattr("params", params)?;
            ns.setattr("state", state)?;
            ns.setattr("t", 0.0)?;
            ns.setattr("dt", ctx.period)?;
            PyBlock::with_namespace(py, kind.clone(), ctx.block_id.clone(), ns.unbind())
        })();
        made.map_err(|e| {
            vec![ParamError::block(format!(
                "building the Python block failed: {e}"
            ))]
        })
    })
}

fn deepcopy<'py>(py: Python<'py>, v: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    py.import("copy")?.call_method1("deepcopy", (v,))
}

impl PyBlock {
    fn with_namespace(
        py: Python<'_>,
        kind: Arc<Kind>,
        id: String,
        ns: Py<PyAny>,
    ) -> PyResult<PyBlock> {
        let np = py.import("numpy")?;
        let inputs = PyDict::new(py);
        let mut bufs = vec![];
        for (name, width) in &kind.inputs {
            let ba = PyByteArray::new(py, &vec![0u8; width * 8]);
            let view = np.call_method1("frombuffer", (&ba, "float64"))?;
            inputs.set_item(name, view)?;
            bufs.push(ba.unbind());
        }
        Ok(PyBlock {
            kind,
            id,
            ns,
            bufs,
            inputs: inputs.unbind(),
            failed: false,
        })
    }

    /// Copies the inputs into the numpy views and sets `block.t`.
    fn fill(&self, py: Python<'_>, tick: &Tick, u: &Inputs) -> PyResult<()> {
        for (i, b) in self.bufs.iter().enumerate() {
            let b = b.bind(py);
            // SAFETY: the bytearray is ours and not resized; no Python code runs while the slice lives.
            let bytes = unsafe { b.as_bytes_mut() };
            for (k, v) in u.get(i).iter().enumerate() {
                bytes[k * 8..k * 8 + 8].copy_from_slice(&v.to_ne_bytes());
            }
        }
        self.ns.bind(py).setattr("t", tick.t)
    }

    fn fail(&mut self, py: Python<'_>, phase: &str, tick: &Tick, e: PyErr) {
        self.failed = true;
        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
            keep_error(e);
            return;
        }
        let tb = py
            .import("traceback")
            .and_then(|m| {
                m.call_method1(
                    "format_exception",
                    (e.get_type(py), e.value(py), e.traceback(py)),
                )
            })
            .and_then(|l| l.extract::<Vec<String>>())
            .map(|l| l.concat())
            .unwrap_or_else(|_| e.to_string());
        let err = BlockError::new_err(format!(
            "Python block `{}` ({}) failed in {phase}() at t = {} s (tick {}):\n{}",
            self.id,
            self.kind.name,
            tick.t,
            tick.index,
            tb.trim_end()
        ));
        err.set_cause(py, Some(e));
        keep_error(err);
    }

    /// One output value as `width` floats.
    fn values(py: Python<'_>, v: &Bound<'_, PyAny>, width: usize) -> PyResult<Vec<f64>> {
        let flat: Vec<f64> = match v.extract::<f64>() {
            Ok(x) => vec![x],
            Err(_) => match v.extract::<Vec<f64>>() {
                Ok(x) => x,
                Err(_) => py
                    .import("numpy")?
                    .call_method1("ravel", (v,))?
                    .call_method1("astype", ("float64",))?
                    .call_method0("tolist")?
                    .extract::<Vec<f64>>()
                    .map_err(|_| {
                        PyTypeError::new_err(format!(
                            "expected {width} numbers, got {}",
                            v.get_type()
                                .name()
                                .map(|n| n.to_string())
                                .unwrap_or_default()
                        ))
                    })?,
            },
        };
        if flat.len() != width {
            return Err(PyValueError::new_err(format!(
                "expected {width} numbers, got {}",
                flat.len()
            )));
        }
        Ok(flat)
    }

    fn call_output(
        &self,
        py: Python<'_>,
        tick: &Tick,
        u: &Inputs,
        y: &mut Outputs,
    ) -> PyResult<()> {
        self.fill(py, tick, u)?;
        CALLS.fetch_add(1, Ordering::Relaxed);
        let ret = self
            .kind
            .output
            .bind(py)
            .call1((self.ns.bind(py), self.inputs.bind(py)))?;
        let outs = &self.kind.outputs;
        if let Ok(d) = ret.cast::<PyDict>() {
            for (i, (name, width)) in outs.iter().enumerate() {
                let v = d.get_item(name)?.ok_or_else(|| {
                    PyValueError::new_err(format!("the returned dict has no output `{name}`"))
                })?;
                let vals = Self::values(py, &v, *width).map_err(|e| {
                    PyValueError::new_err(format!("output `{name}`: {}", e.value(py)))
                })?;
                y.set(i, &vals);
            }
        } else if outs.len() == 1 {
            let (name, width) = &outs[0];
            let vals = Self::values(py, &ret, *width)
                .map_err(|e| PyValueError::new_err(format!("output `{name}`: {}", e.value(py))))?;
            y.set(0, &vals);
        } else {
            return Err(PyTypeError::new_err(format!(
                "output() must return a dict of the outputs {}",
                outs.iter()
                    .map(|(n, _)| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        Ok(())
    }
}

impl Clone for PyBlock {
    fn clone(&self) -> Self {
        Python::attach(|py| {
            let copy = (|| -> PyResult<PyBlock> {
                let ns = py
                    .import("copy")?
                    .call_method1("copy", (self.ns.bind(py),))?;
                ns.setattr("state", deepcopy(py, &self.ns.bind(py).getattr("state")?)?)?;
                let mut b =
                    PyBlock::with_namespace(py, self.kind.clone(), self.id.clone(), ns.unbind())?;
                b.failed = self.failed;
                Ok(b)
            })();
            copy.unwrap_or_else(|e| panic!("copying Python block `{}`: {e}", self.id))
        })
    }
}

impl Block for PyBlock {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: self
                .kind
                .inputs
                .iter()
                .map(|(n, w)| {
                    let p = PortSpec::input(n, Shape::vector(*w));
                    if self.kind.feedthrough {
                        p
                    } else {
                        p.no_feedthrough()
                    }
                })
                .collect(),
            outputs: self
                .kind
                .outputs
                .iter()
                .map(|(n, w)| PortSpec::output(n, Shape::vector(*w)))
                .collect(),
        }
    }

    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        if !self.failed {
            Python::attach(|py| {
                if let Err(e) = self.call_output(py, tick, u, y) {
                    self.fail(py, "output", tick, e);
                }
            });
        }
        if self.failed {
            for i in 0..self.kind.outputs.len() {
                y.get(i).fill(f64::NAN);
            }
        }
    }

    fn update(&mut self, tick: &Tick, u: &Inputs) {
        if self.failed {
            return;
        }
        let kind = self.kind.clone();
        let Some(f) = &kind.update else { return };
        Python::attach(|py| {
            let r = self.fill(py, tick, u).and_then(|()| {
                CALLS.fetch_add(1, Ordering::Relaxed);
                f.bind(py)
                    .call1((self.ns.bind(py), self.inputs.bind(py)))
                    .map(|_| ())
            });
            if let Err(e) = r {
                self.fail(py, "update", tick, e);
            }
        });
    }

    fn has_update(&self) -> bool {
        self.kind.update.is_some()
    }

    fn reset(&mut self) {
        Python::attach(|py| {
            if let Ok(s) = deepcopy(py, self.kind.state.bind(py)) {
                let _ = self.ns.bind(py).setattr("state", s);
            }
        });
        self.failed = false;
    }
}

fn ports(what: &str, d: &Bound<'_, PyDict>) -> PyResult<Vec<(String, usize)>> {
    let mut out = vec![];
    for (k, v) in d.iter() {
        let name: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{what}: port names must be str")))?;
        if name.is_empty() || !name.chars().all(|c| c.is_alphanumeric() || c == '_') {
            return Err(PyValueError::new_err(format!(
                "{what}: port name {name:?} must be letters, digits and _"
            )));
        }
        let w: usize = v.extract().map_err(|_| {
            PyTypeError::new_err(format!("{what}[{name:?}]: the width must be an int ≥ 1"))
        })?;
        if w == 0 || w > ctrlgraph_core::block::MAX_WIDTH {
            return Err(PyValueError::new_err(format!(
                "{what}[{name:?}]: width {w} is outside 1..={}",
                ctrlgraph_core::block::MAX_WIDTH
            )));
        }
        out.push((name, w));
    }
    Ok(out)
}

/// `register_block(name, inputs, outputs, params, output, update, state, feedthrough, doc)`.
#[pyfunction]
#[pyo3(signature = (name, inputs, outputs, params, output, update, state, feedthrough, doc))]
#[allow(clippy::too_many_arguments)]
pub fn register_block(
    py: Python<'_>,
    name: String,
    inputs: &Bound<'_, PyDict>,
    outputs: &Bound<'_, PyDict>,
    params: &Bound<'_, PyDict>,
    output: Py<PyAny>,
    update: Option<Py<PyAny>>,
    state: Py<PyAny>,
    feedthrough: bool,
    doc: String,
) -> PyResult<()> {
    let valid = name.chars().next().is_some_and(|c| c.is_ascii_uppercase())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid {
        return Err(PyValueError::new_err(format!(
            "name={name:?}: a block kind is a word starting with a capital letter (like `MyLaw`)"
        )));
    }
    if ctrlgraph_blocks::registry().get(&name).is_some() {
        return Err(PyValueError::new_err(format!(
            "name={name:?}: the block library already has a kind `{name}`; choose another name"
        )));
    }
    if !output.bind(py).is_callable() {
        return Err(PyTypeError::new_err("output= must be callable"));
    }
    if let Some(u) = &update {
        if !u.bind(py).is_callable() {
            return Err(PyTypeError::new_err("update= must be callable or None"));
        }
    }
    let inputs = ports("inputs", inputs)?;
    let outputs = ports("outputs", outputs)?;
    if outputs.is_empty() {
        return Err(PyValueError::new_err(
            "outputs= must declare at least one output",
        ));
    }
    let mut ps = vec![];
    for (k, v) in params.iter() {
        let n: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err("params: names must be str"))?;
        ps.push((n, if v.is_none() { None } else { Some(v.unbind()) }));
    }
    let kind = Kind {
        name: Box::leak(name.clone().into_boxed_str()),
        doc: Box::leak(doc.into_boxed_str()),
        inputs,
        outputs,
        params: ps,
        state,
        output,
        update,
        feedthrough,
    };
    let mut kinds = KINDS.lock().unwrap_or_else(|e| e.into_inner());
    kinds.retain(|k| k.name != name);
    kinds.push(Arc::new(kind));
    Ok(())
}

/// Python calls made by Python blocks since the process started.
#[pyfunction]
pub fn block_calls() -> u64 {
    CALLS.load(Ordering::Relaxed)
}
