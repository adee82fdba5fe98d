"""Bad arguments: TypeError or ValueError naming the argument, never a crash."""

import pytest

import ctrlgraph

RLQR = "graphs/standalone/rlqr.ron"


@pytest.mark.parametrize(
    "call,exc,name",
    [
        (lambda: ctrlgraph.run(RLQR, bogus=1), TypeError, "bogus"),
        (lambda: ctrlgraph.run(RLQR, runs="3"), TypeError, "runs"),
        (lambda: ctrlgraph.run(RLQR, runs=0), ValueError, "runs"),
        (lambda: ctrlgraph.run(RLQR, seed=-1), ValueError, "seed"),
        (lambda: ctrlgraph.run(RLQR, seed=1.5), TypeError, "seed"),
        (lambda: ctrlgraph.run(RLQR, duration="5"), TypeError, "duration"),
        (lambda: ctrlgraph.run(RLQR, duration=-1), ValueError, "duration"),
        (lambda: ctrlgraph.run(RLQR, set=3), TypeError, "set"),
        (lambda: ctrlgraph.run(RLQR, set={"ctrl.mu": float("nan")}), ValueError, "ctrl.mu"),
        (lambda: ctrlgraph.run(RLQR, set={"ctrl.mu": object()}), TypeError, "ctrl.mu"),
        (lambda: ctrlgraph.run(42), TypeError, "path"),
        (lambda: ctrlgraph.load(RLQR, seed=None), TypeError, "seed"),
        (lambda: ctrlgraph.load(RLQR, sed=1), TypeError, "sed"),
        (lambda: ctrlgraph.load(RLQR).sim(scenario=3), TypeError, "scenario"),
        (lambda: ctrlgraph.load(RLQR).sim().run(-5), ValueError, "n"),
        (lambda: ctrlgraph.load(RLQR).sim().run("5"), TypeError, "n"),
        (lambda: ctrlgraph.load(RLQR).sim().trace(5, 10), TypeError, "names"),
        (lambda: ctrlgraph.sweep("graphs/experiments/rlqr_sweep.ron", shard=(2, 2)), ValueError, "shard"),
        (lambda: ctrlgraph.sweep("graphs/experiments/rlqr_sweep.ron", shard="0/2"), TypeError, "shard"),
        (lambda: ctrlgraph.sweep("graphs/experiments/rlqr_sweep.ron", threads=-1), ValueError, "threads"),
        (lambda: ctrlgraph.reproduce(quick="yes"), TypeError, "quick"),
        (lambda: ctrlgraph.register_block("Law", inputs=[], outputs={"y": 1}, output=len), TypeError, "inputs"),
        (lambda: ctrlgraph.register_block("Law", inputs={}, outputs={"y": 0}, output=len), ValueError, "outputs"),
        (lambda: ctrlgraph.register_block("Gain", inputs={}, outputs={"y": 1}, output=len), ValueError, "name"),
        (lambda: ctrlgraph.register_block("law", inputs={}, outputs={"y": 1}, output=len), ValueError, "name"),
        (lambda: ctrlgraph.register_block("Law", inputs={}, outputs={"y": 1}, output=3), TypeError, "output"),
    ],
)
def test_bad_argument_is_named(call, exc, name):
    with pytest.raises(exc) as e:
        call()
    assert name in str(e.value), str(e.value)


def test_unknown_scenario_is_a_diagram_error():
    with pytest.raises(ctrlgraph.DiagramError, match="windy"):
        ctrlgraph.run(RLQR, scenario="windy")


def test_a_rust_panic_is_a_python_exception():
    with pytest.raises(ctrlgraph.InternalError, match="a panic on purpose"):
        ctrlgraph._ctrlgraph._panic_for_tests()


def test_help_is_readable():
    for f in [ctrlgraph.run, ctrlgraph.load, ctrlgraph.validate, ctrlgraph.sweep, ctrlgraph.register_block]:
        assert f.__doc__ and len(f.__doc__) > 60
    assert "Sim" in ctrlgraph.Sim.__doc__ or "tick" in ctrlgraph.Sim.__doc__
