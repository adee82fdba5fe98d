"""Sim.set / get / tunables and run(changes=...): the same log as the CLI's --changes, and clear refusals."""

import csv

import numpy as np
import pytest

import ctrlgraph

DIAGRAM = "graphs/standalone/pid.ron"
CHANGES = "graphs/tuning/pid_gains.ron"


def cli_log(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def test_sim_set_between_ticks_gives_the_cli_changes_log(cli, tmp_path):
    cli("run", DIAGRAM, "--scenario", "gusts", "--duration", 8, "--changes", CHANGES, "--out", tmp_path)
    names, values = cli_log(tmp_path / "log.csv")
    sim = ctrlgraph.load(DIAGRAM).sim(scenario="gusts", seed=0)
    parts = [sim.trace(["drone.pose", "ctrl.w"], 200)]
    assert np.array_equal(sim.set("ctrl.kp", [0.6, 0.6, 3.0, 1.0]), [0.6, 0.6, 3.0, 1.0])
    parts.append(sim.trace(["drone.pose", "ctrl.w"], 300))
    sim.set("ctrl.kp", [0.8, 0.8, 3.0, 1.0])
    sim.set("ctrl.kd", np.array([0.8, 0.8, 0.4, 1.0]))
    parts.append(sim.trace(["drone.pose", "ctrl.w"], 300))
    for sig in ["drone.pose", "ctrl.w"]:
        got = np.vstack([p[sig] for p in parts])
        for k in range(4):
            assert np.array_equal(got[:, k], values[:, names.index(f"{sig}[{k}]")]), (sig, k)
    assert np.array_equal(sim.get("ctrl.kd"), [0.8, 0.8, 0.4, 1.0])
    # Without the changes the log differs from tick 200 on.
    plain = ctrlgraph.run(DIAGRAM, scenario="gusts", duration=8)
    col = values[:, names.index("ctrl.w[0]")]
    assert np.array_equal(plain.log["ctrl.w[0]"][:200], col[:200])
    assert not np.array_equal(plain.log["ctrl.w[0]"][200:], col[200:])


def test_run_with_changes_records_and_replays(tmp_path):
    a = ctrlgraph.run(DIAGRAM, scenario="gusts", duration=8, changes=CHANGES, out=tmp_path / "a")
    assert a.summary["changes"] == {"applied": 3, "file": CHANGES, "refused": []}
    b = ctrlgraph.run(DIAGRAM, scenario="gusts", duration=8, changes=tmp_path / "a" / "changes.ron", out=tmp_path / "b")
    for n in a.log.dtype.names:
        assert np.array_equal(a.log[n], b.log[n]), n


def test_refusals_name_the_parameter_and_keep_the_value():
    sim = ctrlgraph.load(DIAGRAM).sim(scenario="gusts", seed=0)
    before = sim.get("ctrl.kp")
    with pytest.raises(ValueError, match=r"`ctrl.kq` is not a tunable parameter; did you mean `ctrl.kp`\?"):
        sim.set("ctrl.kq", [1, 1, 1, 1])
    with pytest.raises(ValueError, match=r"`ctrl.kp` has 4 elements but 2 were given"):
        sim.set("ctrl.kp", [1, 1])
    with pytest.raises(ValueError, match=r"`ctrl.kp` element 2 is nan: give finite values|element 2 is NaN"):
        sim.set("ctrl.kp", [1, 1, float("nan"), 1])
    with pytest.raises(ValueError, match=r"`ctrl.mode` is not a tunable parameter"):
        sim.set("ctrl.mode", 1.0)
    with pytest.raises(TypeError, match="value= must be a number or a sequence of numbers"):
        sim.set("ctrl.kp", "fast")
    assert np.array_equal(sim.get("ctrl.kp"), before)
    assert set(sim.tunables) == {"ctrl.kp", "ctrl.ki", "ctrl.kd"}
