"""Python blocks: a Python gain equals the Rust Gain, an exception stops the run naming the block."""

import time

import numpy as np
import pytest

import ctrlgraph

GENERIC = "graphs/bench/lqr_generic.ron"
# The `map` block of lqr_generic.ron: an element-wise Gain.
MAP_K = [0.21776055049867166, 0.19172881875874762, 0.21726850041281015, 0.16838418535731126]


def gain_out(b, u):
    return {"y": np.asarray(b.params["k"]) * u["u"]}


ctrlgraph.register_block(
    "PyGain", inputs={"u": 4}, outputs={"y": 4}, params={"k": None}, output=gain_out, doc="k·u in Python"
)


def counter_out(b, u):
    return b.state["n"]


def counter_update(b, u):
    b.state["n"] += b.params["step"]


ctrlgraph.register_block(
    "PyCounter",
    inputs={},
    outputs={"y": 1},
    params={"step": 1.0},
    output=counter_out,
    update=counter_update,
    state={"n": 0.0},
    feedthrough=False,
)


def test_python_gain_equals_the_rust_gain_in_closed_loop():
    rust = ctrlgraph.run(GENERIC, duration=5)
    py = ctrlgraph.run(GENERIC, duration=5, set={"map": f"PyGain(k: {MAP_K})"})
    assert py.log.dtype.names == rust.log.dtype.names
    for n in rust.log.dtype.names:
        np.testing.assert_allclose(py.log[n], rust.log[n], rtol=0, atol=1e-12, err_msg=n)
    assert abs(py.metrics["mae_m"] - rust.metrics["mae_m"]) <= 1e-12


def test_python_block_state_params_and_catalog(tmp_path):
    p = tmp_path / "count.ron"
    p.write_text(
        'Diagram(name: "count", period: 0.1, blocks: { "c": PyCounter(step: 0.5), "d": PyCounter() }, '
        'wires: [], probes: ["c.y", "d.y"])'
    )
    sim = ctrlgraph.load(p).sim()
    tr = sim.trace(["c.y", "d.y"], 4)
    assert tr["c.y"][:, 0].tolist() == [0.0, 0.5, 1.0, 1.5]
    assert tr["d.y"][:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]
    # Each block and each run has its own state.
    again = ctrlgraph.load(p).sim().trace(["c.y"], 2)
    assert again["c.y"][:, 0].tolist() == [0.0, 0.5]
    cat = {b["name"]: b for b in ctrlgraph.blocks()}
    assert cat["PyGain"]["family"] == "python" and cat["PyGain"]["doc"] == "k·u in Python"


def test_unknown_and_missing_parameters_are_diagnostics(tmp_path):
    p = tmp_path / "bad.ron"
    p.write_text('Diagram(name: "bad", period: 0.1, blocks: { "c": PyCounter(stp: 1.0), "g": PyGain() }, wires: [])')
    codes = sorted(d.code for d in ctrlgraph.validate(p))
    assert "unknown-param" in codes and "missing-param" in codes, codes


def test_an_exception_stops_the_run_with_the_traceback_and_the_block_id():
    def bad_out(b, u):
        if b.t >= 0.5:
            return {"y": u["u"] / 0}  # numpy: inf, not an exception
        return {"y": [1.0, 2.0]}  # 2 values for 4: refused

    def raising(b, u):
        if b.t >= 0.5:
            raise ZeroDivisionError("boom at half a second")
        return {"y": u["u"]}

    ctrlgraph.register_block("PyRaise", inputs={"u": 4}, outputs={"y": 4}, output=raising)
    with pytest.raises(ctrlgraph.BlockError) as e:
        ctrlgraph.run(GENERIC, duration=5, set={"map": "PyRaise()"})
    text = str(e.value)
    assert "`map` (PyRaise)" in text and "output()" in text and "t = 0.5 s" in text
    assert "ZeroDivisionError: boom at half a second" in text and "in raising" in text, text
    assert isinstance(e.value.__cause__, ZeroDivisionError)

    ctrlgraph.register_block("PyShort", inputs={"u": 4}, outputs={"y": 4}, output=bad_out)
    sim = ctrlgraph.load(GENERIC, set={"map": "PyShort()"}).sim()
    with pytest.raises(ctrlgraph.BlockError, match="output `y`: expected 4 numbers, got 2"):
        sim.run(10)
    # After the error, nothing is pending: a new run works.
    assert ctrlgraph.run(GENERIC, duration=1).metrics["mae_m"] > 0


def test_cost_per_python_call():
    """Measured, printed (docs/python.md quotes it); bounded loosely so a slow CI machine passes."""
    n = 2000
    d_rust = ctrlgraph.load(GENERIC).sim()
    d_py = ctrlgraph.load(GENERIC, set={"map": f"PyGain(k: {MAP_K})"}).sim()
    calls0 = ctrlgraph._ctrlgraph.block_calls()
    t0 = time.perf_counter()
    d_rust.run(n)
    t1 = time.perf_counter()
    d_py.run(n)
    t2 = time.perf_counter()
    assert ctrlgraph._ctrlgraph.block_calls() - calls0 == n
    per_call_us = ((t2 - t1) - (t1 - t0)) / n * 1e6
    print(f"Python block: {per_call_us:.2f} µs per call more than the Rust Gain ({(t1 - t0) / n * 1e6:.2f} µs/tick)")
    assert per_call_us < 1000
