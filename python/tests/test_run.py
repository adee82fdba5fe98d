"""ctrlgraph.run and Sim give the CLI's numbers, to the last digit."""

import csv

import numpy as np
import pytest

import ctrlgraph
from conftest import read_json

# Timing fields differ between any two runs; `file` is the path as given.
VOLATILE = {"wall_s", "tick_us"}


def cli_log(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


@pytest.mark.parametrize(
    "diagram,scenario,seed",
    [("graphs/standalone/rlqr.ron", "gusts", 3), ("graphs/standalone/pid.ron", "gusts_turbulence", 0)],
)
def test_run_equals_the_cli_summary_and_log(cli, tmp_path, diagram, scenario, seed):
    cli("run", diagram, "--scenario", scenario, "--seed", seed, "--out", tmp_path / "cli")
    expected = read_json(tmp_path / "cli" / "summary.json")
    r = ctrlgraph.run(diagram, scenario=scenario, seed=seed)
    got = {k: v for k, v in r.summary.items() if k not in VOLATILE}
    assert got == {k: v for k, v in expected.items() if k not in VOLATILE}
    # Floats compared with ==: the same f64 bits, not approximately.
    assert r.metrics == expected["metrics"] and r.metrics["mae_m"] > 0
    names, values = cli_log(tmp_path / "cli" / "log.csv")
    assert r.log.dtype.names == tuple(names)
    assert r.log.shape == (expected["ticks"],)
    assert all(r.log.dtype[n] == np.float64 for n in names)
    for i, n in enumerate(names):
        assert np.array_equal(r.log[n], values[:, i]), n
    assert r.out is None and r.line.startswith(expected["diagram"])


def test_runs_sets_and_duration_equal_the_cli(cli, tmp_path):
    args = ["--runs", 3, "--seed", 5, "--duration", 4, "--set", "ctrl.mu=1e12", "--set", "traj.radius=0.5"]
    cli("run", "graphs/standalone/rlqr.ron", *args, "--out", tmp_path / "cli")
    expected = read_json(tmp_path / "cli" / "summary.json")
    r = ctrlgraph.run(
        "graphs/standalone/rlqr.ron",
        runs=3,
        seed=5,
        duration=4,
        set={"ctrl.mu": 1e12, "traj.radius": 0.5},
        out=tmp_path / "py",
    )
    assert r.summary["sets"] == ["ctrl.mu=1e12", "traj.radius=0.5"] or r.summary["sets"] == [
        "ctrl.mu=1000000000000.0",
        "traj.radius=0.5",
    ]
    assert r.metrics == expected["metrics"]
    assert r.summary["per_run"] == expected["per_run"]
    assert sorted(r.logs) == [5, 6, 7] and all(len(v) == 400 for v in r.logs.values())
    assert read_json(tmp_path / "py" / "summary.json")["metrics"] == expected["metrics"]
    assert r.out == str(tmp_path / "py")


def test_sim_trace_equals_the_cli_log(cli, tmp_path):
    cli("run", "graphs/standalone/lqr.ron", "--scenario", "gusts", "--seed", 2, "--duration", 3, "--out", tmp_path)
    names, values = cli_log(tmp_path / "log.csv")
    sim = ctrlgraph.load("graphs/standalone/lqr.ron").sim(scenario="gusts", seed=2)
    tr = sim.trace(["drone.pose", "ctrl.u", "err.x[0..2]"], 300)
    assert tr["drone.pose"].shape == (300, 4) and tr["drone.pose"].dtype == np.float64
    assert tr["ctrl.u"].shape == (300, 4)
    assert tr["err.x[0..2]"].shape == (300, 2)
    for k in range(4):
        assert np.array_equal(tr["drone.pose"][:, k], values[:, names.index(f"drone.pose[{k}]")])
        assert np.array_equal(tr["ctrl.u"][:, k], values[:, names.index(f"ctrl.u[{k}]")])
    assert np.array_equal(tr["err.x[0..2]"], values[:, [names.index("err.x[0]"), names.index("err.x[1]")]])
    assert sim.ticks == 300 and sim.time == pytest.approx(3.0, abs=1e-12)


def test_step_run_and_signal():
    d = ctrlgraph.load("graphs/standalone/rlqr.ron")
    a, b = d.sim(scenario="nominal", seed=1), d.sim(scenario="nominal", seed=1)
    for _ in range(250):
        a.step()
    b.run(250)
    assert a.ticks == b.ticks == 250
    assert np.array_equal(a.signal("drone.pose"), b.signal("drone.pose"))
    x = a.signal("drone.pose")
    a.step()
    assert not np.array_equal(x, a.signal("drone.pose")), "signal() is a copy"
    assert a.signal("drone.pose[2]").shape == (1,)
    assert d.signals["ctrl.u"] == 4 and "drone.pose" in a.signals


def test_unknown_signal_lists_the_probeable_ones():
    sim = ctrlgraph.load("graphs/standalone/rlqr.ron").sim()
    with pytest.raises(ValueError) as e:
        sim.signal("ctrl.nope")
    text = str(e.value)
    assert "ctrl.nope" in text and "probeable signals:" in text
    for s in ["drone.pose [4]", "ctrl.u [4]", "err.x [8]", "map.nu [4]"]:
        assert s in text
    with pytest.raises(ValueError, match="probeable signals"):
        sim.trace(["drone.pose", "nope.x"], 10)
    assert sim.ticks == 0, "a bad name runs nothing"


def test_diagram_without_world_and_a_scenario_is_refused():
    with pytest.raises(ctrlgraph.DiagramError, match="no `Io` block"):
        ctrlgraph.load("graphs/bench/lqr_generic.ron").sim(scenario="gusts")
    sim = ctrlgraph.load("graphs/bench/lqr_generic.ron").sim()
    sim.run(100)
    assert sim.scenario is None and sim.ticks == 100


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    r = ctrlgraph.run("graphs/standalone/pid.ron", duration=1)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 100 and list(df.columns) == list(r.log.dtype.names)
