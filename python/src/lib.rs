//! `ctrlgraph._ctrlgraph`: the native half of the Python package (docs/python.md). The pure-Python half
//! (`python/ctrlgraph/__init__.py`) checks arguments, turns raw buffers into numpy arrays and wraps results; this
//! module calls the runtime.
//!
//! * Long calls (`run`, `sweep`, `reproduce`) run on a worker thread with the GIL released while the calling thread
//!   looks at Python's signals every [`POLL`]; on Ctrl-C it calls `ctrlgraph::episode::interrupt`, waits for the
//!   worker (it stops within `episode::INTERRUPT_EVERY` ticks) and raises `KeyboardInterrupt`. `Sim.run` runs in
//!   chunks of [`CHUNK`] ticks with the GIL released and the signals checked between chunks.
//! * A Rust panic becomes `ctrlgraph.InternalError`, never an abort.
//! * Python blocks ([`pyblock`]) are registered into every later load through `ctrlgraph::load::extend_registry`.

mod pyblock;

use ctrlgraph::episode::{self, Observer};
use ctrlgraph::run::{RunError, RunOptions};
use ctrlgraph_core::{Diagnostic as RustDiagnostic, Diagnostics, Plan};
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList};
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

create_exception!(
    _ctrlgraph,
    DiagramError,
    PyValueError,
    "A diagram, scenario or sweep file did not load. `diagnostics` lists every problem; str() is the CLI's text."
);
create_exception!(
    _ctrlgraph,
    SimulationError,
    PyRuntimeError,
    "A run stopped: a signal became NaN or infinite, or a log could not be written."
);
create_exception!(
    _ctrlgraph,
    BlockError,
    SimulationError,
    "A Python block raised or returned a bad value; the run stopped. The block's exception is the __cause__."
);
create_exception!(
    _ctrlgraph,
    InternalError,
    PyRuntimeError,
    "A bug in ctrlgraph (a Rust panic), reported instead of aborting the interpreter."
);

/// How often a long call looks at Python's signals.
const POLL: Duration = Duration::from_millis(10);

/// Ticks `Sim.run` and `Sim.trace` run between two looks at Python's signals.
const CHUNK: u64 = 256;

/// One problem of a diagram, as `ctrlgraph.validate` returns it.
#[pyclass(frozen, get_all, module = "ctrlgraph")]
struct Diagnostic {
    /// Stable code (`unknown-kind`, `algebraic-loop`…; docs/diagram-language.md).
    code: String,
    /// What is wrong, naming the block, port or parameter.
    message: String,
    /// The file the problem is in, when located.
    file: Option<String>,
    /// 1-based line, when located.
    line: Option<usize>,
    /// 1-based column, when located.
    column: Option<usize>,
    /// What to do about it.
    hint: Option<String>,
    /// The CLI's rendering, with the source snippet.
    rendered: String,
}

#[pymethods]
impl Diagnostic {
    fn __str__(&self) -> String {
        self.rendered.clone()
    }
    fn __repr__(&self) -> String {
        let at = match (&self.file, self.line, self.column) {
            (Some(f), Some(l), Some(c)) => format!(" at {f}:{l}:{c}"),
            _ => String::new(),
        };
        format!("<Diagnostic {}{at}: {}>", self.code, self.message)
    }
}

impl From<&RustDiagnostic> for Diagnostic {
    fn from(d: &RustDiagnostic) -> Self {
        let (line, column) = match d.line_col() {
            Some((l, c)) => (Some(l), Some(c)),
            None => (None, None),
        };
        Diagnostic {
            code: d.code.to_string(),
            message: d.message.clone(),
            file: d.at.as_ref().map(|(f, _)| f.path.display().to_string()),
            line,
            column,
            hint: d.hint.clone(),
            rendered: d.render(false),
        }
    }
}

fn diagnostics_list<'py>(py: Python<'py>, d: &Diagnostics) -> PyResult<Bound<'py, PyList>> {
    let items: Vec<Diagnostic> = d.0.iter().map(Diagnostic::from).collect();
    PyList::new(py, items)
}

/// `DiagramError` carrying every diagnostic; `str()` is what the CLI prints.
fn diagram_error(py: Python<'_>, d: &Diagnostics) -> PyErr {
    let err = DiagramError::new_err(d.render(false));
    match diagnostics_list(py, d) {
        Ok(list) => match err.value(py).setattr("diagnostics", list) {
            Ok(()) => err,
            Err(e) => e,
        },
        Err(e) => e,
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".into()
    }
}

fn internal(p: &(dyn std::any::Any + Send)) -> PyErr {
    InternalError::new_err(format!(
        "ctrlgraph panicked (a bug; please report it with the diagram): {}",
        panic_message(p)
    ))
}

/// Runs `f` on a worker thread with the GIL released, looking at Python's signals every [`POLL`]. On a signal
/// handler's exception (Ctrl-C: `KeyboardInterrupt`) it interrupts every episode, waits for the worker and raises
/// that exception. A panic in `f` becomes `InternalError`.
fn interruptible<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    episode::clear_interrupt();
    let done = (Mutex::new(false), Condvar::new());
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = std::panic::catch_unwind(AssertUnwindSafe(f));
            *done.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
            done.1.notify_all();
            r
        });
        loop {
            let finished = py.detach(|| {
                let g = done.0.lock().unwrap_or_else(|e| e.into_inner());
                let (g, _) = done
                    .1
                    .wait_timeout_while(g, POLL, |d| !*d)
                    .unwrap_or_else(|e| e.into_inner());
                *g
            });
            if finished {
                break;
            }
            if let Err(e) = py.check_signals() {
                episode::interrupt();
                let _ = py.detach(|| worker.join());
                episode::clear_interrupt();
                pyblock::take_error(py);
                return Err(e);
            }
        }
        match py.detach(|| worker.join()) {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(p)) | Err(p) => Err(internal(&*p)),
        }
    })
}

/// Catches a panic of `f` (run with the GIL held) as `InternalError`.
fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(internal(&*p)),
    }
}

/// Every signal a probe, `signal` or `trace` can name: each block's outputs, as `block.port`, with its width.
fn probeable(plan: &Plan) -> Vec<(String, usize)> {
    let mut out = vec![];
    for (id, spec) in plan.block_ids().iter().zip(plan.block_specs()) {
        for p in &spec.outputs {
            let width = match p.shape {
                ctrlgraph_core::block::PortShape::Fixed(s) => s.len(),
                ctrlgraph_core::block::PortShape::Inferred => 0,
            };
            out.push((format!("{id}.{}", p.name), width));
        }
    }
    out
}

fn unknown_signal(plan: &Plan, name: &str, why: &str) -> PyErr {
    let names: Vec<String> = probeable(plan)
        .into_iter()
        .map(|(n, w)| format!("{n} [{w}]"))
        .collect();
    PyValueError::new_err(format!(
        "signal `{name}`: {why}\nprobeable signals: {}",
        names.join(", ")
    ))
}

/// `validate(path)`: every problem of a diagram file, `[]` when it loads.
#[pyfunction]
fn validate(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyList>> {
    guarded(|| match ctrlgraph::load::load(&path, &[], 0) {
        Ok(_) => Ok(PyList::empty(py).unbind()),
        Err(d) => Ok(diagnostics_list(py, &d)?.unbind()),
    })
}

/// A loaded, checked diagram.
#[pyclass(frozen, module = "ctrlgraph")]
struct Diagram {
    #[pyo3(get)]
    path: PathBuf,
    #[pyo3(get)]
    sets: Vec<String>,
    #[pyo3(get)]
    seed: u64,
    #[pyo3(get)]
    name: String,
    #[pyo3(get)]
    period: f64,
    #[pyo3(get)]
    blocks: Vec<String>,
    #[pyo3(get)]
    kinds: Vec<String>,
    signals: Vec<(String, usize)>,
    #[pyo3(get)]
    has_io: bool,
}

#[pymethods]
impl Diagram {
    /// `{"block.port": width}` of every signal that can be probed, traced or read.
    #[getter]
    fn signals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, w) in &self.signals {
            d.set_item(n, *w)?;
        }
        Ok(d)
    }

    /// A simulation of this diagram, bound to the simulated Bebop of `scenario` when it has an `Io` block.
    #[pyo3(signature = (scenario=None, seed=None))]
    fn sim(&self, scenario: Option<String>, seed: Option<u64>) -> PyResult<Sim> {
        let seed = seed.unwrap_or(self.seed);
        Python::attach(|py| {
            guarded(|| {
                let sets: Vec<&str> = self.sets.iter().map(String::as_str).collect();
                let sim = ctrlgraph::testing::Sim::with_sets(
                    &self.path,
                    scenario.as_deref(),
                    seed,
                    &sets,
                )
                .map_err(|d| diagram_error(py, &d))?;
                if scenario.is_some() && !self.has_io {
                    return Err(diagram_error(py, &Diagnostics(vec![RustDiagnostic::new(
                        ctrlgraph_core::Code::IoBinding,
                        format!("scenario {:?}: the diagram has no `Io` block, so there is no world to configure", scenario.as_deref().unwrap_or_default()),
                    )])));
                }
                Ok(Sim {
                    inner: Mutex::new(sim),
                    scenario: if self.has_io {
                        Some(
                            scenario.unwrap_or_else(|| {
                                ctrlgraph::scenario::DEFAULT_SCENARIO.to_string()
                            }),
                        )
                    } else {
                        None
                    },
                    seed,
                })
            })
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "<Diagram {} ({}, {} blocks, period {} s)>",
            self.name,
            self.path.display(),
            self.blocks.len(),
            self.period
        )
    }
}

/// `load(path, sets, seed)`: loads and checks a diagram, or raises `DiagramError` with every diagnostic.
#[pyfunction]
#[pyo3(signature = (path, sets, seed))]
fn load(py: Python<'_>, path: PathBuf, sets: Vec<String>, seed: u64) -> PyResult<Diagram> {
    guarded(|| {
        let l = ctrlgraph::load::load(&path, &sets, seed).map_err(|d| diagram_error(py, &d))?;
        Ok(Diagram {
            name: l.flat.name.clone(),
            period: l.plan.period(),
            blocks: l.plan.block_ids().to_vec(),
            kinds: l.plan.block_kinds().to_vec(),
            signals: probeable(&l.plan),
            has_io: !l.plan.io().is_empty(),
            path,
            sets,
            seed,
        })
    })
}

/// A diagram stepped tick by tick against its world.
#[pyclass(module = "ctrlgraph")]
struct Sim {
    inner: Mutex<ctrlgraph::testing::Sim>,
    #[pyo3(get)]
    scenario: Option<String>,
    #[pyo3(get)]
    seed: u64,
}

/// The error of a stopped simulation: the Python block's own when one failed.
fn sim_error(py: Python<'_>, message: String) -> PyErr {
    match pyblock::take_error(py) {
        Some(e) => e,
        None => SimulationError::new_err(message),
    }
}

impl Sim {
    fn lock(&self) -> std::sync::MutexGuard<'_, ctrlgraph::testing::Sim> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// `n` ticks in chunks, the GIL released, signals checked between chunks; `observe` sees every tick.
    fn chunked(
        &self,
        py: Python<'_>,
        n: u64,
        mut observe: Option<&mut (dyn Observer + Send)>,
    ) -> PyResult<()> {
        let mut guard = self.lock();
        let sim: &mut ctrlgraph::testing::Sim = &mut guard;
        let mut left = n;
        while left > 0 {
            let k = left.min(CHUNK);
            let ran = guarded(|| {
                Ok(py.detach(|| match observe.as_deref_mut() {
                    Some(o) => sim.observe(k, o),
                    None => sim.run(k),
                }))
            })?;
            ran.map_err(|m| sim_error(py, m))?;
            left -= k;
            if left > 0 {
                py.check_signals()?;
            }
        }
        match pyblock::take_error(py) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[pymethods]
impl Sim {
    /// One tick: sense, outputs, act, updates.
    fn step(&self, py: Python<'_>) -> PyResult<()> {
        let r = guarded(|| Ok(self.lock().step()))?;
        match r {
            Ok(()) if !pyblock::has_error() => Ok(()),
            Ok(()) => Err(sim_error(py, String::new())),
            Err(m) => Err(sim_error(py, m)),
        }
    }

    /// `n` ticks (the GIL released; Ctrl-C stops within a few milliseconds).
    fn run(&self, py: Python<'_>, n: u64) -> PyResult<()> {
        self.chunked(py, n, None)
    }

    /// Simulated time of the next tick, s.
    #[getter]
    fn time(&self) -> f64 {
        self.lock().time()
    }

    /// Ticks run so far.
    #[getter]
    fn ticks(&self) -> u64 {
        self.lock().plan.tick()
    }

    /// `[(name, width)]` of every signal `signal` and `trace` accept.
    #[getter]
    fn signals(&self) -> Vec<(String, usize)> {
        probeable(&self.lock().plan)
    }

    /// `[(name, value)]` of every tunable parameter (`block.param`), at its current value.
    #[getter]
    fn tunables(&self) -> Vec<(String, Vec<f64>)> {
        self.lock()
            .plan
            .tunables()
            .into_iter()
            .map(|p| (p.name, p.value))
            .collect()
    }

    /// Sets tunable parameter `name` before the next tick, with the checks of a `--changes` file (name, length,
    /// finite values, the block's own); returns the value applied. `ValueError` names the parameter and why.
    fn set(&self, name: &str, value: Vec<f64>) -> PyResult<Vec<f64>> {
        let mut sim = self.lock();
        sim.plan
            .tune(name, &value)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        sim.plan
            .tunable(name)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The current value of tunable parameter `name`.
    fn get(&self, name: &str) -> PyResult<Vec<f64>> {
        self.lock()
            .plan
            .tunable(name)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The current value of a signal (`block.port`, `[i]` or `[a..b]`), as a list of floats.
    fn signal(&self, name: &str) -> PyResult<Vec<f64>> {
        let sim = self.lock();
        sim.signal(name)
            .map(<[f64]>::to_vec)
            .map_err(|e| unknown_signal(&sim.plan, name, &e))
    }

    /// Runs `n` ticks and returns `[(name, width, bytearray)]`, each bytearray `n × width` float64 values, row
    /// by row (the signal's value after each tick's output phase).
    fn trace<'py>(
        &self,
        py: Python<'py>,
        names: Vec<String>,
        n: u64,
    ) -> PyResult<Vec<(String, usize, Bound<'py, PyByteArray>)>> {
        let slots = {
            let sim = self.lock();
            names
                .iter()
                .map(|s| {
                    sim.plan
                        .probe_slot(s)
                        .map_err(|e| unknown_signal(&sim.plan, s, &e.to_string()))
                })
                .collect::<PyResult<Vec<_>>>()?
        };
        let rows = usize::try_from(n)
            .map_err(|_| PyValueError::new_err(format!("n = {n} ticks is too many")))?;
        let mut data: Vec<Vec<f64>> = slots
            .iter()
            .map(|s| Vec::with_capacity(rows.saturating_mul(s.len).min(1 << 28)))
            .collect();
        {
            let mut obs = |_k: usize, plan: &Plan| -> Result<(), String> {
                for (d, s) in data.iter_mut().zip(&slots) {
                    d.extend_from_slice(plan.read(*s));
                }
                Ok(())
            };
            self.chunked(py, n, Some(&mut obs))?;
        }
        let mut out = vec![];
        for ((name, s), d) in names.into_iter().zip(&slots).zip(&data) {
            let mut bytes = Vec::with_capacity(d.len() * 8);
            for v in d {
                bytes.extend_from_slice(&v.to_ne_bytes());
            }
            out.push((name, s.len, PyByteArray::new(py, &bytes)));
        }
        Ok(out)
    }
}

/// `run(...)`: what `ctrlgraph run` does; returns `(summary.json text, out dir, the CLI's one-line result)`.
#[pyfunction]
#[pyo3(signature = (path, scenario, seed, runs, sets, duration, out, record, probes, changes))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    path: PathBuf,
    scenario: Option<String>,
    seed: u64,
    runs: u32,
    sets: Vec<String>,
    duration: Option<f64>,
    out: PathBuf,
    record: bool,
    probes: Vec<String>,
    changes: Option<PathBuf>,
) -> PyResult<(String, String, String)> {
    // `..default()`: fields added to RunOptions later keep their defaults here.
    #[allow(clippy::needless_update)]
    let opts = RunOptions {
        file: path,
        scenario,
        seed,
        runs,
        duration,
        sets,
        out: Some(out),
        record,
        probes,
        changes,
        ..RunOptions::default()
    };
    let r = interruptible(py, || ctrlgraph::run::run(&opts))?;
    match r {
        Ok(r) => {
            if let Some(e) = pyblock::take_error(py) {
                return Err(e);
            }
            let text = serde_json::to_string(&r.summary)
                .map_err(|e| InternalError::new_err(e.to_string()))?;
            Ok((text, r.out_dir.display().to_string(), r.line))
        }
        Err(RunError::Load(d)) => Err(diagram_error(py, &d)),
        Err(RunError::Io(m)) => Err(match pyblock::take_error(py) {
            Some(e) => e,
            None => PyOSError::new_err(m),
        }),
        Err(e @ RunError::NonFinite { .. }) => Err(sim_error(py, e.to_string())),
    }
}

/// Reads a `log.csv` (or any all-number CSV with a header): `(column names, rows, bytearray of rows × columns
/// float64 values, row by row)`.
#[pyfunction]
fn read_log<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Vec<String>, usize, Bound<'py, PyByteArray>)> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| PyOSError::new_err(format!("cannot read {}: {e}", path.display())))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let mut bytes = vec![];
    let mut rows = 0;
    for (i, line) in lines.enumerate() {
        let mut cols = 0;
        for cell in line.split(',') {
            let v: f64 = cell.parse().map_err(|_| {
                PyValueError::new_err(format!(
                    "{}:{}: `{cell}` is not a number",
                    path.display(),
                    i + 2
                ))
            })?;
            bytes.extend_from_slice(&v.to_ne_bytes());
            cols += 1;
        }
        if cols != header.len() {
            return Err(PyValueError::new_err(format!(
                "{}:{}: {cols} cells, the header has {}",
                path.display(),
                i + 2,
                header.len()
            )));
        }
        rows += 1;
    }
    Ok((header, rows, PyByteArray::new(py, &bytes)))
}

/// `sweep(file, shard, threads, out)`: what `ctrlgraph sweep` does; returns the number of jobs run.
#[pyfunction]
#[pyo3(signature = (file, shard, threads, out))]
fn sweep(
    py: Python<'_>,
    file: PathBuf,
    shard: Option<(usize, usize)>,
    threads: usize,
    out: PathBuf,
) -> PyResult<(usize, usize)> {
    let plan =
        guarded(|| ctrlgraph::campaign::sweep::load(&file).map_err(|d| diagram_error(py, &d)))?;
    let shard = match shard {
        Some((k, n)) => Some(
            ctrlgraph::campaign::sweep::Shard::parse(&format!("{k}/{n}"))
                .map_err(|e| PyValueError::new_err(format!("shard=({k}, {n}): {e}")))?,
        ),
        None => None,
    };
    let r = interruptible(py, || {
        ctrlgraph::campaign::sweep::run(&plan, shard, threads, &out)
    })?;
    match r {
        Ok(n) => Ok((n, plan.jobs())),
        Err(m) => Err(match pyblock::take_error(py) {
            Some(e) => e,
            None => SimulationError::new_err(m),
        }),
    }
}

/// `reproduce(experiment, out, quick, threads)`: what `ctrlgraph reproduce` does; returns the files written.
#[pyfunction]
#[pyo3(signature = (experiment, out, quick, threads))]
fn reproduce(
    py: Python<'_>,
    experiment: PathBuf,
    out: PathBuf,
    quick: bool,
    threads: usize,
) -> PyResult<(String, Vec<String>, Vec<String>)> {
    let mut command = format!(
        "ctrlgraph reproduce --experiment {} --out {}",
        experiment.display(),
        out.display()
    );
    if quick {
        command.push_str(" --quick");
    }
    let r = interruptible(py, || {
        ctrlgraph::campaign::report::reproduce(&experiment, &out, quick, threads, &command)
    })?;
    let w = r.map_err(SimulationError::new_err)?;
    let s = |p: &PathBuf| p.display().to_string();
    Ok((
        s(&w.report),
        w.csv.iter().map(s).collect(),
        w.figures.iter().map(s).collect(),
    ))
}

fn port_dict<'py>(
    py: Python<'py>,
    p: &ctrlgraph_core::block::PortSpec,
    input: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &p.name)?;
    match p.shape {
        ctrlgraph_core::block::PortShape::Fixed(s) => d.set_item("shape", (s.rows, s.cols))?,
        ctrlgraph_core::block::PortShape::Inferred => d.set_item("shape", py.None())?,
    }
    d.set_item("unit", p.unit)?;
    d.set_item("doc", p.doc)?;
    if input {
        d.set_item("feedthrough", p.feedthrough)?;
        d.set_item("optional", p.optional)?;
    }
    Ok(d)
}

/// `blocks()`: the catalog (`ctrlgraph blocks --markdown`) as dicts, Python blocks included.
#[pyfunction]
fn blocks(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    guarded(|| {
        let reg = ctrlgraph::load::registry();
        let mut out = vec![];
        for k in reg.kinds() {
            let d = PyDict::new(py);
            d.set_item("name", k.name)?;
            d.set_item("family", k.family)?;
            d.set_item("doc", k.doc.trim())?;
            d.set_item("example", k.example)?;
            let params = PyList::empty(py);
            for p in (k.params)() {
                let pd = PyDict::new(py);
                pd.set_item("name", p.name)?;
                pd.set_item("type", p.ty)?;
                pd.set_item("default", p.default)?;
                pd.set_item("doc", p.doc)?;
                params.append(pd)?;
            }
            d.set_item("params", params)?;
            let (ins, outs) = match k.example_spec() {
                Ok(spec) => (
                    spec.inputs
                        .iter()
                        .map(|p| port_dict(py, p, true))
                        .collect::<PyResult<Vec<_>>>()?,
                    spec.outputs
                        .iter()
                        .map(|p| port_dict(py, p, false))
                        .collect::<PyResult<Vec<_>>>()?,
                ),
                Err(_) => (vec![], vec![]),
            };
            d.set_item("inputs", ins)?;
            d.set_item("outputs", outs)?;
            out.push(d);
        }
        Ok(out)
    })
}

/// `nn_info(model)`: what `ctrlgraph nn info` reports, as a dict (`text` is the CLI's report).
#[pyfunction]
fn nn_info(py: Python<'_>, model: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    guarded(|| {
        let text = ctrlgraph::tools::nn::info(&model).map_err(PyValueError::new_err)?;
        let m = ctrlgraph_blocks::neural::onnx::OnnxModel::load(&model)
            .map_err(PyValueError::new_err)?;
        let d = PyDict::new(py);
        d.set_item("path", model.display().to_string())?;
        d.set_item("opset", m.opset)?;
        d.set_item("producer", &m.producer)?;
        d.set_item("dtype", m.dtype.to_string())?;
        for (key, t) in [("input", &m.input), ("output", &m.output)] {
            let td = PyDict::new(py);
            td.set_item("name", &t.name)?;
            td.set_item("elem", &t.elem)?;
            td.set_item(
                "dims",
                t.dims.iter().map(|x| x.to_string()).collect::<Vec<_>>(),
            )?;
            d.set_item(key, td)?;
        }
        d.set_item("ops", &m.ops)?;
        let meta = PyDict::new(py);
        for (k, v) in &m.metadata {
            meta.set_item(k, v)?;
        }
        d.set_item("metadata", meta)?;
        match &m.norm {
            Some(n) => {
                let nd = PyDict::new(py);
                nd.set_item("in_mean", &n.in_mean)?;
                nd.set_item("in_std", &n.in_std)?;
                nd.set_item("out_mean", &n.out_mean)?;
                nd.set_item("out_std", &n.out_std)?;
                d.set_item("norm", nd)?;
            }
            None => d.set_item("norm", py.None())?,
        }
        d.set_item("text", text)?;
        Ok(d)
    })
}

/// A panic on purpose, to test that it becomes `InternalError` (not part of the API).
#[pyfunction]
fn _panic_for_tests() -> PyResult<()> {
    guarded(|| -> PyResult<()> { panic!("a panic on purpose") })
}

#[pymodule]
fn _ctrlgraph(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("DiagramError", py.get_type::<DiagramError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("BlockError", py.get_type::<BlockError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add_class::<Diagnostic>()?;
    m.add_class::<Diagram>()?;
    m.add_class::<Sim>()?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(read_log, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(blocks, m)?)?;
    m.add_function(wrap_pyfunction!(nn_info, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(pyblock::register_block, m)?)?;
    m.add_function(wrap_pyfunction!(pyblock::block_calls, m)?)?;
    pyblock::install();
    Ok(())
}
