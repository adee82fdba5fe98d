"""ctrlgraph from Python: load, simulate, run, sweep and inspect RON control diagrams, with numpy arrays.

The numbers are the CLI's: ``ctrlgraph.run`` calls the same runtime as ``ctrlgraph run`` and returns the same
``summary.json``. Long calls release the GIL and stop on Ctrl-C (``KeyboardInterrupt``). See docs/python.md.

>>> import ctrlgraph
>>> d = ctrlgraph.load("graphs/standalone/rlqr.ron")
>>> sim = d.sim(scenario="gusts", seed=0)
>>> sim.run(500)
>>> sim.signal("drone.pose")           # doctest: +SKIP
array([...])
"""

from __future__ import annotations

import csv as _csv
import io as _io
import numbers as _numbers
import os as _os
import shutil as _shutil
import tempfile as _tempfile
import json as _json

import numpy as _np

from . import _ctrlgraph
from ._ctrlgraph import (  # noqa: F401  (re-exported)
    BlockError,
    Diagnostic,
    DiagramError,
    InternalError,
    SimulationError,
)

__all__ = [
    "BlockError",
    "Diagnostic",
    "Diagram",
    "DiagramError",
    "InternalError",
    "RunResult",
    "Sim",
    "SimulationError",
    "SweepResult",
    "blocks",
    "load",
    "nn_info",
    "register_block",
    "reproduce",
    "run",
    "sweep",
    "validate",
]

__version__ = "0.1.0"


# ---------------------------------------------------------------------------------------------------------------
# Argument checks: a wrong type is a TypeError and a bad value a ValueError, each naming the argument.


def _path(name, v):
    if not isinstance(v, (str, _os.PathLike)):
        raise TypeError(f"{name}= must be a path (str or os.PathLike), got {type(v).__name__}")
    return _os.fspath(v)


def _int(name, v, lo=0, hi=None):
    if isinstance(v, bool) or not isinstance(v, _numbers.Integral):
        raise TypeError(f"{name}= must be an int, got {type(v).__name__}")
    v = int(v)
    if v < lo or (hi is not None and v > hi):
        raise ValueError(f"{name}={v} must be {'≥ ' + str(lo) if hi is None else f'in {lo}..={hi}'}")
    return v


def _opt_str(name, v):
    if v is not None and not isinstance(v, (str, _os.PathLike)):
        raise TypeError(f"{name}= must be a str or None, got {type(v).__name__}")
    return None if v is None else _os.fspath(v)


def _ron(name, v):
    """A Python value as RON text for a ``--set`` override."""
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, _numbers.Integral):
        return str(int(v))
    if isinstance(v, _numbers.Real):
        f = float(v)
        if f != f or f in (float("inf"), float("-inf")):
            raise ValueError(f"set[{name!r}]={f}: a parameter must be finite")
        return repr(f)
    if isinstance(v, _np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_ron(name, x) for x in v) + "]"
    raise TypeError(
        f"set[{name!r}]: {type(v).__name__} is not a number, bool, list, numpy array or RON text (str)"
    )


def _sets(v):
    """``set=`` as the CLI's ``--set`` strings: a dict ``{"ctrl.mu": 1e10}`` or a list of ``"ctrl.mu=1e10"``."""
    if v is None:
        return []
    if isinstance(v, dict):
        out = []
        for k, x in v.items():
            if not isinstance(k, str):
                raise TypeError(f"set= keys must be str (`block.param` or `$const`), got {type(k).__name__}")
            out.append(f"{k}={_ron(k, x)}")
        return out
    if isinstance(v, (list, tuple)):
        for s in v:
            if not isinstance(s, str):
                raise TypeError(f"set= as a list holds 'name=value' strings, got {type(s).__name__}")
        return list(v)
    raise TypeError(f"set= must be a dict or a list of 'name=value' strings, got {type(v).__name__}")


def _array(rows, width, buf):
    return _np.frombuffer(buf, dtype=_np.float64).reshape(rows, width)


# ---------------------------------------------------------------------------------------------------------------


def validate(path):
    """Every problem of a diagram file as a list of :class:`Diagnostic` (``code``, ``message``, ``file``,
    ``line``, ``column``, ``hint``); ``[]`` when it loads. ``str(d)`` is the CLI's text with the snippet."""
    return _ctrlgraph.validate(_path("path", path))


class Diagram:
    """A loaded, checked diagram (:func:`load`). ``name``, ``path``, ``period`` (s), ``blocks`` (ids), ``kinds``,
    ``signals`` (``{"block.port": width}``), ``sets``, ``seed``."""

    def __init__(self, native):
        self._d = native

    name = property(lambda self: self._d.name)
    path = property(lambda self: self._d.path)
    period = property(lambda self: self._d.period)
    blocks = property(lambda self: list(self._d.blocks))
    kinds = property(lambda self: list(self._d.kinds))
    signals = property(lambda self: self._d.signals)
    sets = property(lambda self: list(self._d.sets))
    seed = property(lambda self: self._d.seed)

    def sim(self, scenario=None, seed=None):
        """A :class:`Sim` of this diagram against the simulated Bebop of ``scenario`` (default
        ``gusts_turbulence``; a name from graphs/scenarios or a path), seeded with ``seed`` (default: the load's)."""
        scenario = _opt_str("scenario", scenario)
        seed = None if seed is None else _int("seed", seed)
        return Sim(self._d.sim(scenario, seed))

    def run(self, **kwargs):
        """:func:`run` on this diagram with its ``set=`` and seed (keywords as :func:`run`)."""
        kwargs.setdefault("set", self.sets)
        kwargs.setdefault("seed", self.seed)
        return run(self.path, **kwargs)

    def __repr__(self):
        return repr(self._d)


def load(path, set=None, seed=0):
    """Loads and checks a diagram. ``set`` overrides parameters like ``--set`` (a dict ``{"ctrl.mu": 1e10}``,
    numbers and lists converted to RON, strings taken as RON text, or a list of ``"name=value"``). Raises
    :class:`DiagramError` carrying every diagnostic (``e.diagnostics``)."""
    return Diagram(_ctrlgraph.load(_path("path", path), _sets(set), _int("seed", seed)))


class Sim:
    """A diagram stepped tick by tick against its world. ``step()`` runs one tick, ``run(n)`` n ticks (GIL released,
    Ctrl-C honoured), ``time`` is the simulated time of the next tick, ``signal(name)`` a copy of a signal's current
    value, ``trace(names, n)`` runs n ticks and returns ``{name: array (n, width)}``."""

    def __init__(self, native):
        self._s = native
        # Bound natively: no Python frame per tick.
        self.step = native.step

    def run(self, n):
        """Runs ``n`` ticks."""
        self._s.run(_int("n", n))

    @property
    def time(self):
        """Simulated time of the next tick, s."""
        return self._s.time

    @property
    def ticks(self):
        """Ticks run so far."""
        return self._s.ticks

    @property
    def scenario(self):
        return self._s.scenario

    @property
    def seed(self):
        return self._s.seed

    @property
    def signals(self):
        """``{"block.port": width}`` of every signal ``signal`` and ``trace`` accept (``[i]`` and ``[a..b]``
        select elements)."""
        return dict(self._s.signals)

    @property
    def tunables(self):
        """``{"block.param": float64 array}`` of every parameter ``set`` accepts, at its current value."""
        return {n: _np.array(v, dtype=_np.float64) for n, v in self._s.tunables}

    def set(self, name, value):
        """Sets tunable parameter ``name`` (``"ctrl.kp"``) before the next tick, with the checks of a
        ``--changes`` file: the name, the length, finite values and the block's own check (``ValueError``
        naming the parameter otherwise; the old value stays). A number sets a one-element parameter. Returns
        the value applied, as a float64 array."""
        if not isinstance(name, str):
            raise TypeError(f"name= must be a str, got {type(name).__name__}")
        if isinstance(value, bool):
            raise TypeError("value= must be a number or a sequence of numbers, got bool")
        if isinstance(value, _numbers.Real):
            value = [value]
        try:
            value = [float(v) for v in _np.asarray(value, dtype=_np.float64).ravel()]
        except (TypeError, ValueError):
            raise TypeError("value= must be a number or a sequence of numbers") from None
        return _np.array(self._s.set(name, value), dtype=_np.float64)

    def get(self, name):
        """The current value of tunable parameter ``name``, as a float64 array."""
        if not isinstance(name, str):
            raise TypeError(f"name= must be a str, got {type(name).__name__}")
        return _np.array(self._s.get(name), dtype=_np.float64)

    def signal(self, name):
        """The current value of a signal as a new float64 array (a copy: later ticks do not change it)."""
        if not isinstance(name, str):
            raise TypeError(f"name= must be a str, got {type(name).__name__}")
        return _np.array(self._s.signal(name), dtype=_np.float64)

    def trace(self, names, n):
        """Runs ``n`` ticks and returns ``{name: float64 array of shape (n, width)}``: each signal's value after
        every tick's output phase. ``names`` is a signal name or a list of them."""
        if isinstance(names, str):
            names = [names]
        if not isinstance(names, (list, tuple)) or not all(isinstance(s, str) for s in names):
            raise TypeError("names= must be a signal name or a list of them")
        n = _int("n", n)
        return {name: _array(n, w, buf) for name, w, buf in self._s.trace(list(names), n)}

    def __repr__(self):
        return f"<Sim scenario={self.scenario!r} seed={self.seed} t={self.time}>"


class RunResult:
    """What :func:`run` returns: ``metrics`` (dict), ``summary`` (dict, as summary.json), ``log`` (numpy
    structured array, one field per column of log.csv; ``logs[seed]`` for every run), ``line`` (the CLI's
    one-line result), ``out`` (the output folder, ``None`` when it was a temporary one)."""

    def __init__(self, summary, logs, line, out):
        self.summary = summary
        self.metrics = summary.get("metrics", {})
        self.logs = logs
        self.log = next(iter(logs.values())) if logs else None
        self.line = line
        self.out = out

    def to_pandas(self):
        """The first run's log as a pandas DataFrame (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("to_pandas() needs pandas: pip install pandas") from e
        if self.log is None:
            raise ValueError("the run kept no log (log=False)")
        return pd.DataFrame(self.log)

    def __repr__(self):
        return f"<RunResult {self.line}>"


def _read_log(path):
    names, rows, buf = _ctrlgraph.read_log(path)
    flat = _array(rows, len(names), buf)
    dtype = _np.dtype([(n, _np.float64) for n in names])
    return _np.ascontiguousarray(flat).view(dtype).reshape(rows)


def run(path, scenario=None, runs=1, set=None, duration=None, seed=0, out=None, probes=None, log=True, changes=None):
    """Runs a diagram as ``ctrlgraph run`` does (same numbers, same summary.json) and returns a :class:`RunResult`.

    ``scenario``: name or path (default ``gusts_turbulence``); ``runs``: seeds ``seed .. seed+runs-1``, metrics
    aggregated as the CLI; ``duration`` (s) overrides the scenario's; ``out``: the output folder (default: a
    temporary one, removed after the log is read); ``probes``: extra signals to log; ``log=False`` writes no log;
    ``changes``: a file of timed parameter changes, as ``--changes`` (docs/tuning.md)."""
    path = _path("path", path)
    scenario = _opt_str("scenario", scenario)
    runs = _int("runs", runs, 1, 2**32 - 1)
    seed = _int("seed", seed)
    sets = _sets(set)
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, _numbers.Real):
            raise TypeError(f"duration= must be a number of seconds, got {type(duration).__name__}")
        duration = float(duration)
        if not (duration > 0 and duration != float("inf")):
            raise ValueError(f"duration={duration} must be a positive, finite number of seconds")
    if probes is None:
        probes = []
    if isinstance(probes, str) or not all(isinstance(p, str) for p in probes):
        raise TypeError("probes= must be a list of signal names")
    if not isinstance(log, bool):
        raise TypeError(f"log= must be a bool, got {type(log).__name__}")
    if changes is not None:
        changes = _path("changes", changes)
    tmp = None
    if out is None:
        tmp = _tempfile.mkdtemp(prefix="ctrlgraph-run-")
        out_dir = tmp
    else:
        out_dir = _path("out", out)
    try:
        text, out_dir, line = _ctrlgraph.run(
            path, scenario, seed, runs, sets, duration, out_dir, log, list(probes), changes
        )
        summary = _json.loads(text)
        logs = {}
        if log:
            for k in range(runs):
                s = seed + k
                name = "log.csv" if runs == 1 else f"log-seed{s}.csv"
                logs[s] = _read_log(_os.path.join(out_dir, name))
    finally:
        if tmp is not None:
            _shutil.rmtree(tmp, ignore_errors=True)
    return RunResult(summary, logs, line, None if tmp else out_dir)


class SweepResult:
    """What :func:`sweep` returns: ``jobs_run``, ``jobs`` (all jobs of the sweep), ``columns``, ``rows`` (one dict
    per job of results.csv, numbers as float), ``csv`` (the results.csv text), ``out`` (folder, ``None`` when
    temporary), ``meta`` (sweep.json as a dict)."""

    def __init__(self, jobs_run, jobs, text, meta, out):
        self.jobs_run = jobs_run
        self.jobs = jobs
        self.csv = text
        self.meta = meta
        self.out = out
        reader = _csv.reader(_io.StringIO(text))
        self.columns = next(reader, [])
        self.rows = [{c: _num(v) for c, v in zip(self.columns, r)} for r in reader]

    def to_pandas(self):
        """results.csv as a pandas DataFrame (needs pandas)."""
        import pandas as pd

        return pd.read_csv(_io.StringIO(self.csv))

    def __repr__(self):
        return f"<SweepResult {self.jobs_run} of {self.jobs} jobs>"


def _num(v):
    try:
        return float(v)
    except ValueError:
        return v


def sweep(file, shard=None, threads=0, out=None):
    """Runs a sweep file as ``ctrlgraph sweep`` does (``shard=(k, n)``: jobs ``j`` with ``j % n == k``;
    ``threads=0``: one per core; results do not depend on it). ``out`` default: a temporary folder."""
    file = _path("file", file)
    if shard is not None:
        if not (isinstance(shard, tuple) and len(shard) == 2):
            raise TypeError(f"shard= must be a tuple (k, n), got {shard!r}")
        k, n = _int("shard[0]", shard[0]), _int("shard[1]", shard[1], 1)
        if k >= n:
            raise ValueError(f"shard=({k}, {n}): k must be below n")
        shard = (k, n)
    threads = _int("threads", threads)
    tmp = None
    if out is None:
        tmp = _tempfile.mkdtemp(prefix="ctrlgraph-sweep-")
        out_dir = tmp
    else:
        out_dir = _path("out", out)
    try:
        jobs_run, jobs = _ctrlgraph.sweep(file, shard, threads, out_dir)
        with open(_os.path.join(out_dir, "results.csv"), encoding="utf-8") as f:
            text = f.read()
        with open(_os.path.join(out_dir, "sweep.json"), encoding="utf-8") as f:
            meta = _json.load(f)
    finally:
        if tmp is not None:
            _shutil.rmtree(tmp, ignore_errors=True)
    return SweepResult(jobs_run, jobs, text, meta, None if tmp else out_dir)


def reproduce(quick=True, out="runs/reproduce", experiment="graphs/experiments/paper.ron", threads=0):
    """``ctrlgraph reproduce``: runs the experiment (``quick``: its small campaign) and writes report.md, the
    tables as CSV and the figures into ``out``. Returns ``{"report": path, "csv": [...], "figures": [...]}``."""
    if not isinstance(quick, bool):
        raise TypeError(f"quick= must be a bool, got {type(quick).__name__}")
    report, csvs, figures = _ctrlgraph.reproduce(
        _path("experiment", experiment), _path("out", out), quick, _int("threads", threads)
    )
    return {"report": report, "csv": csvs, "figures": figures}


def blocks():
    """The block catalog as dicts: ``name``, ``family``, ``doc``, ``example``, ``params`` (``name``, ``type``,
    ``default``, ``doc``), ``inputs`` and ``outputs`` (``name``, ``shape``, ``unit``, ``doc``; inputs also
    ``feedthrough``, ``optional``) of the catalog example. Python blocks are listed under family ``python``."""
    return _ctrlgraph.blocks()


def nn_info(model):
    """``ctrlgraph nn info MODEL`` as a dict: ``opset``, ``producer``, ``dtype``, ``input``/``output`` (``name``,
    ``elem``, ``dims``), ``ops``, ``metadata``, ``norm`` (or None) and ``text`` (the CLI's report)."""
    return _ctrlgraph.nn_info(_path("model", model))


def register_block(name, inputs, outputs, output, params=None, update=None, state=None, feedthrough=True, doc=""):
    """Makes ``name`` a block kind of every diagram loaded later in this process.

    ``inputs``/``outputs``: ``{"port": width}``; ``params``: ``{"name": default}`` (``None``: required);
    ``output(block, u)`` returns ``{"port": values}`` (or the values, with one output); ``update(block, u)``
    advances ``block.state``. ``u`` maps each input to a float64 array that is overwritten every call (copy it to
    keep it). ``block`` has ``id``, ``kind``, ``params``, ``state`` (a deep copy of ``state`` per block), ``t``,
    ``dt``. An exception stops the run with :class:`BlockError` naming the block (the exception as ``__cause__``).
    ``feedthrough=False`` when ``output`` reads no input (the block may then close a loop)."""
    if not isinstance(name, str):
        raise TypeError(f"name= must be a str, got {type(name).__name__}")
    for arg, v in (("inputs", inputs), ("outputs", outputs)):
        if not isinstance(v, dict):
            raise TypeError(f"{arg}= must be a dict {{port: width}}, got {type(v).__name__}")
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise TypeError(f"params= must be a dict {{name: default}}, got {type(params).__name__}")
    if not callable(output):
        raise TypeError("output= must be callable: output(block, u) -> {port: values}")
    if update is not None and not callable(update):
        raise TypeError("update= must be callable or None")
    if state is None:
        state = {}
    if not isinstance(feedthrough, bool):
        raise TypeError(f"feedthrough= must be a bool, got {type(feedthrough).__name__}")
    if not isinstance(doc, str):
        raise TypeError(f"doc= must be a str, got {type(doc).__name__}")
    _ctrlgraph.register_block(name, inputs, outputs, params, output, update, state, feedthrough, doc)
