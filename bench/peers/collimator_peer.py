"""Peer 4: pycollimator (Collimator's block-diagram simulator) on its compiled JAX backend.

Model, block for block as in graphs/bench/lqr_euler.ron:

* ``plant``: ``library.LTISystemDiscrete(Ad, Bd, I8, 0, dt=T)``, collimator's discrete state space
  (periodic update x+ = A x + B u at t = k T, offset 0, output C x sampled at the same ticks);
* ``traj``: a ``LeafSystem`` with three time-only output ports qd, dqd, ddqd (``CircleTrajectory``);
* ``err``: a ``LeafSystem`` x = [dq - dqd; q - qd], yaw error wrapped (``ErrorState``);
* ``ctrl``: ``library.FeedthroughBlock(lambda x: K @ x)`` (``Gain``; ``library.Gain`` is element-wise);
* ``map``: a ``LeafSystem`` for eq 4 at psi = 0, nu = Gamma^-1 (u + ddqd + Lambda dqd) (``InputMap``).

Tick order: collimator performs all periodic updates of a major step at once from the values *before* the
step, and records a major step's signals before its updates, so the sample at t_i is s_i and nu_i from it
(checked: the recorded times are i T, and the MAE matches the numpy loop).  ``advance_to(60)`` stops at
the t = 60 boundary without performing its update, so exactly N = 6000 updates run.

Two ways of getting the metric out, both timed (they differ a lot):

* ``recorded``: the plant output and nu are ``recorded_signals`` (the documented way), and the metric is
  computed from the trajectory in numpy afterwards.  Collimator's JAX results buffer calls a host
  ``io_callback`` at *every* major step, which dominates the run time.
* ``in-model``: a fifth discrete block ``metric`` (state [sum e, peak after 3 s, max |nu|], periodic update
  at T) accumulates the metric inside the compiled loop, like ctrlgraph's metric accumulators; nothing is
  recorded and only the final context comes back.

Compile vs run: ``collimator.simulate`` JIT-compiles on every call (its docstring says so), so the compiled
run is timed the way the docstring recommends, with a ``Simulator`` and ``jax.jit`` of ``advance_to``: the
first call (trace + XLA compile + one run) is reported as ``build_s`` (model construction included), the
following calls of the same compiled function as the run time.  The context is closed over rather than
passed as a jit argument: collimator's ``LTISystemDiscrete`` stores its (then traced) parameters on the
block during tracing and ``__repr__``s them in a debug log, which fails with a traced context.  For the same
reason each compiled runner gets a freshly built diagram.

JAX runs on CPU with 64-bit floats (``jax_enable_x64``), so the arithmetic is the same IEEE double maths.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from common import DURATION, N, OMEGA, PEAK_AFTER, RADIUS, T, Z_RATIO, Problem, metrics_from_series

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_platforms", "cpu")
import jax.numpy as jnp  # noqa: E402
import collimator  # noqa: E402
from collimator import library as lib  # noqa: E402
from collimator.framework import LeafSystem  # noqa: E402
from collimator.simulation import Simulator, SimulatorOptions, estimate_max_major_steps  # noqa: E402

logging.getLogger("collimator").setLevel(logging.WARNING)


def _circle(time):
    r, w, zr = RADIUS, OMEGA, Z_RATIO
    s, c = jnp.sin(w * time), jnp.cos(w * time)
    qd = jnp.array([r * c, r * s, zr * r * s, 0.0])
    dqd = jnp.array([-w * r * s, w * r * c, w * zr * r * c, 0.0])
    ddqd = jnp.array([-w * w * r * c, -w * w * r * s, -w * w * zr * r * s, 0.0])
    return qd, dqd, ddqd


class Circle(LeafSystem):
    """CircleTrajectory: outputs qd, dqd, ddqd, functions of time only."""

    def __init__(self, **kw):
        super().__init__(**kw)
        for j, n in enumerate(("qd", "dqd", "ddqd")):
            self.declare_output_port(
                lambda time, state, _j=j, **p: _circle(time)[_j], name=n, requires_inputs=False
            )


class ErrorState(LeafSystem):
    """x = [dq - dqd; q - qd], yaw error wrapped to (-pi, pi]."""

    def __init__(self, **kw):
        super().__init__(**kw)
        for n in ("y", "qd", "dqd"):
            self.declare_input_port(name=n)

        def out(time, state, y, qd, dqd, **p):
            x = jnp.concatenate([y[4:8] - dqd, y[0:4] - qd])
            return x.at[7].set(jnp.pi - jnp.mod(jnp.pi - x[7], 2.0 * jnp.pi))

        self.declare_output_port(out, name="x")


class InputMap(LeafSystem):
    """Eq 4 at psi = 0: nu = Gamma^-1 (u + ddqd + Lambda dqd)."""

    def __init__(self, gamma_inv, lam, **kw):
        super().__init__(**kw)
        for n in ("u", "dqd", "ddqd"):
            self.declare_input_port(name=n)
        gi, la = jnp.asarray(gamma_inv), jnp.asarray(lam)
        self.declare_output_port(lambda time, state, u, dqd, ddqd, **p: gi * (u + ddqd + la * dqd), name="nu")


class Metric(LeafSystem):
    """Discrete accumulator [sum e_i, max e_i for t_i >= 3 s, max |nu_i|], updated every tick."""

    def __init__(self, **kw):
        super().__init__(**kw)
        for n in ("y", "qd", "nu"):
            self.declare_input_port(name=n)
        self.declare_discrete_state(default_value=jnp.zeros(3))

        def update(time, state, y, qd, nu, **p):
            m = state.discrete_state
            e = jnp.sum(jnp.abs(y[0:3] - qd[0:3]))
            peak = jnp.where(time >= PEAK_AFTER, jnp.maximum(m[1], e), m[1])
            return jnp.array([m[0] + e, peak, jnp.maximum(m[2], jnp.max(jnp.abs(nu)))])

        self.declare_periodic_update(update, period=T, offset=0.0)


def build(p: Problem, with_metric: bool):
    """(diagram, {name: block}) of the closed loop."""
    b = collimator.DiagramBuilder()
    traj = b.add(Circle(name="traj"))
    err = b.add(ErrorState(name="err"))
    kj = jnp.asarray(p.k)
    ctrl = b.add(lib.FeedthroughBlock(lambda x: kj @ x, name="ctrl"))
    imap = b.add(InputMap(p.gamma_inv, p.lam, name="map"))
    plant = b.add(lib.LTISystemDiscrete(p.ad, p.bd, np.eye(8), np.zeros((8, 4)), T, name="plant"))
    b.connect(plant.output_ports[0], err.input_ports[0])
    b.connect(traj.output_ports[0], err.input_ports[1])
    b.connect(traj.output_ports[1], err.input_ports[2])
    b.connect(err.output_ports[0], ctrl.input_ports[0])
    b.connect(ctrl.output_ports[0], imap.input_ports[0])
    b.connect(traj.output_ports[1], imap.input_ports[1])
    b.connect(traj.output_ports[2], imap.input_ports[2])
    b.connect(imap.output_ports[0], plant.input_ports[0])
    blocks = {"plant": plant, "map": imap, "traj": traj}
    if with_metric:
        met = b.add(Metric(name="metric"))
        b.connect(plant.output_ports[0], met.input_ports[0])
        b.connect(traj.output_ports[0], met.input_ports[1])
        b.connect(imap.output_ports[0], met.input_ports[2])
        blocks["metric"] = met
    return b.build(), blocks


def make_runner(p: Problem, mode: str):
    """Build the model and its compiled runner; returns a function () -> (MAE, peak, max|nu|).

    mode is ``"recorded"`` or ``"in-model"`` (see the module docstring).
    """
    recorded = mode == "recorded"
    diagram, blocks = build(p, with_metric=not recorded)
    ctx = diagram.create_context()
    signals = {"y": blocks["plant"].output_ports[0], "nu": blocks["map"].output_ports[0]} if recorded else None
    steps = estimate_max_major_steps(diagram, (0.0, DURATION))
    opts = SimulatorOptions(
        max_major_steps=steps,
        buffer_length=steps,  # one buffer for the whole run: no mid-run dumps to numpy
        recorded_signals=signals,
        save_time_series=recorded,
        return_context=True,
    )
    sim = Simulator(diagram, options=opts)

    def advance():
        st = sim.advance_to(DURATION, ctx)
        return st.results_data, st.context

    compiled = jax.jit(advance)
    metric_id = None if recorded else blocks["metric"].system_id

    def run() -> tuple[float, float, float]:
        results, final = compiled()
        if recorded:
            t, out = results.finalize()
            t, y, nu = np.asarray(t)[:N], np.asarray(out["y"])[:N], np.asarray(out["nu"])[:N]
            assert np.max(np.abs(t - np.arange(N) * T)) < 1e-9, "collimator sample times are not i*T"
            return metrics_from_series(t, y[:, :3], nu)
        m = np.asarray(jax.block_until_ready(final[metric_id].discrete_state))
        assert abs(float(final.time) - DURATION) < 1e-9
        return float(m[0]) / N, float(m[1]), float(m[2])

    return run


def build_and_first_run(p: Problem, mode: str):
    """(runner, build_s, first-call result): model build + JIT compile + one run, timed as one."""
    t0 = time.perf_counter()
    run = make_runner(p, mode)
    res = run()
    return run, time.perf_counter() - t0, res


def measure(p: Problem, repeats: dict[str, int]) -> dict:
    """For each mode: first-call result, build_s and the timed compiled runs (used by run.py)."""
    out = {}
    for mode, reps in repeats.items():
        run, build_s, first = build_and_first_run(p, mode)
        samples = []
        for _ in range(reps):
            t0 = time.perf_counter()
            run()
            samples.append(time.perf_counter() - t0)
        out[mode] = {"first": [float(v) for v in first], "build_s": build_s, "samples_s": samples}
    return out


def versions() -> dict:
    from importlib.metadata import version

    return {k: version(k) for k in ("pycollimator", "jax", "jaxlib", "numpy", "scipy")}


if __name__ == "__main__":
    # `python collimator_peer.py --json R_INMODEL R_RECORDED` is how run.py --collimator-python runs this peer
    # in its own environment (pycollimator 2.2.0 needs numpy ~= 1.26, bdsim 1.4.0 needs numpy >= 2).
    import json
    import sys

    from common import load_problem

    prob = load_problem()
    if len(sys.argv) == 4 and sys.argv[1] == "--json":
        res = measure(prob, {"in-model": int(sys.argv[2]), "recorded": int(sys.argv[3])})
        print(json.dumps({"results": res, "versions": versions()}))
    else:
        for mode, r in measure(prob, {"in-model": 3, "recorded": 2}).items():
            us = sorted(r["samples_s"])[len(r["samples_s"]) // 2] / N * 1e6
            print(mode, r["first"], f"build+jit+first {r['build_s']:.2f} s, run {us:.3f} us/tick")
