"""Peer of the continuous-plant loop (graphs/bench/lqr_cont*.ron, continuous_peers.py) in pycollimator.

The blocks of collimator_peer.py (circle, error state, K, eq 4, the in-model metric) with the plant as a
continuous ``library.LTISystem(A, B, I8, 0)`` fed through ``library.ZeroOrderHold(dt=T)``, integrated by
collimator's own ODE solver (``ode_solver_method="auto"``) between the 100 Hz major steps, compiled with
``jax.jit(advance_to)`` as in collimator_peer.py; only the in-model metric mode (nothing recorded).

Tolerance: collimator's MAE approaches the exact zero-order-hold solution linearly in rtol (6.5e-4 relative at
rtol 1e-8, 6.5e-6 at 1e-10, 6.5e-8 at 1e-12), so it runs at rtol 1e-12, atol 1e-14 to agree with the others to
1e-6; that is what it costs to get the same answer from it, and what is timed.

    /tmp/collimator-venv/bin/python bench/peers/collimator_cont_peer.py --json DIAGRAM REPEATS
"""

from __future__ import annotations

import time

import numpy as np

import collimator_peer as cp
from collimator_peer import Simulator, SimulatorOptions, collimator, estimate_max_major_steps, jax, jnp, lib
from common import DURATION, N, T

RTOL, ATOL = 1e-12, 1e-14


def make_runner(p):
    b = collimator.DiagramBuilder()
    traj = b.add(cp.Circle(name="traj"))
    err = b.add(cp.ErrorState(name="err"))
    kj = jnp.asarray(p.k)
    ctrl = b.add(lib.FeedthroughBlock(lambda x: kj @ x, name="ctrl"))
    imap = b.add(cp.InputMap(p.gamma_inv, p.lam, name="map"))
    hold = b.add(lib.ZeroOrderHold(dt=T, name="hold"))
    plant = b.add(lib.LTISystem(p.a, p.b, np.eye(8), np.zeros((8, 4)), name="plant"))
    met = b.add(cp.Metric(name="metric"))
    b.connect(plant.output_ports[0], err.input_ports[0])
    b.connect(traj.output_ports[0], err.input_ports[1])
    b.connect(traj.output_ports[1], err.input_ports[2])
    b.connect(err.output_ports[0], ctrl.input_ports[0])
    b.connect(ctrl.output_ports[0], imap.input_ports[0])
    b.connect(traj.output_ports[1], imap.input_ports[1])
    b.connect(traj.output_ports[2], imap.input_ports[2])
    b.connect(imap.output_ports[0], hold.input_ports[0])
    b.connect(hold.output_ports[0], plant.input_ports[0])
    b.connect(plant.output_ports[0], met.input_ports[0])
    b.connect(traj.output_ports[0], met.input_ports[1])
    b.connect(imap.output_ports[0], met.input_ports[2])
    diagram = b.build()
    ctx = diagram.create_context()
    opts = SimulatorOptions(
        max_major_steps=estimate_max_major_steps(diagram, (0.0, DURATION)),
        rtol=RTOL,
        atol=ATOL,
        ode_solver_method="auto",
        return_context=True,
    )
    sim = Simulator(diagram, options=opts)
    compiled = jax.jit(lambda: sim.advance_to(DURATION, ctx).context)

    def run():
        final = compiled()
        m = np.asarray(jax.block_until_ready(final[met.system_id].discrete_state))
        return float(m[0]) / N, float(m[1]), float(m[2])

    return run


def measure(p, repeats: int) -> dict:
    t0 = time.perf_counter()
    run = make_runner(p)
    first = run()
    build_s = time.perf_counter() - t0
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        samples.append(time.perf_counter() - t0)
    return {"first": list(first), "build_s": build_s, "samples_s": samples}


if __name__ == "__main__":
    import json
    import sys
    from pathlib import Path

    import continuous_peers

    prob = continuous_peers.load_problem(Path(sys.argv[2]))
    res = measure(prob, int(sys.argv[3]))
    if sys.argv[1] == "--json":
        print(json.dumps({"results": {"in-model": res}, "versions": cp.versions()}))
    else:
        print(res)
