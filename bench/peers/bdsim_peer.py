"""Peer 3: bdsim (Peter Corke's block-diagram simulator) with a clocked, purely discrete diagram.

Model, block for block as in graphs/bench/lqr_euler.ron:

* ``clock = bd.clock(T)``: one 100 Hz clock (offset 0, so ticks at t = k T);
* ``plant``: ``LTI_SS_S(clock, Ad, Bd, C = I8)``, bdsim's sampled state-space block
  (x_{k+1} = A x_k + B u_k, y_k = C x_k, no feedthrough, so no algebraic loop);
* ``traj``: ``TIME`` -> ``FUNCTION`` with three outputs (qd, dqd, ddqd), as ``CircleTrajectory``;
* ``err``: ``FUNCTION`` x = [dq - dqd; q - qd] with the yaw error wrapped, as ``ErrorState``;
* ``ctrl``: ``GAIN(K, premul=True)`` (K @ x), as ``Gain``;
* ``map``: ``FUNCTION`` eq 4 at psi = 0, nu = Gamma^-1 (u + ddqd + Lambda dqd), as ``InputMap``;
* the plant output and nu are logged with ``watch=[...]``.

How bdsim steps it (bdsim/run_sim.py and components.py, 1.4.0): with no continuous states solve_ivp is
never called.  The run loop evaluates the whole diagram once at t = 0 (the initial outputs, recorded), then
for every clock event at t_k = k T, *k >= 1* (``ClockState.tick`` starts at 1, and a t = 0 event would be
discarded by ``eventq.pop_until(0)``), it evaluates the diagram at t_k, records the watched signals, and
calls the clocked blocks' ``next`` with the inputs of that evaluation.  So bdsim's first state update happens
at t = T with the inputs evaluated at T, and the command computed at t = 0 is never applied: run naively, the
loop lags ctrlgraph's by one tick (MAE 0.0090197 instead of 0.0089277, 1 % off).

The fix keeps bdsim's own stepping and shifts time by one period: ctrlgraph's tick i is bdsim's event
k = i + 1, so the reference block reads the time as t - T, the run lasts 60 s + T, and the recorded samples
k = 1..N (plant output before that event's update, and nu from it) are ticks i = 0..N-1; the t = 0 pre-pass
sample (initial state, reference at -T) is dropped.  Their times are checked against (i + 1) T.

Graphics, animation and the progress bar are switched off (``BDSim(sysargs=False, graphics=False,
animation=False, progress=False, quiet=True)``), so the timing is the simulation alone.
"""

from __future__ import annotations

import contextlib
import io

import bdsim
from bdsim.blocks.sampled import LTI_SS_S
import numpy as np

from common import DURATION, N, T, Problem, metrics_from_series, reference, wrap_angle


class VectorLTI_SS_S(LTI_SS_S):
    """``LTI_SS_S`` with one vector input port and one vector output port.

    bdsim 1.4.0's ``LTI_SS_S`` declares ``nin = B.shape[1]`` and ``nout = C.shape[0]`` ports, but its
    ``output`` returns a single vector and its ``next`` flattens its inputs, so a MIMO instance fails with
    "output has incorrect length: 1 instead of 8".  Declaring one port each way (the block's documented
    ``:inputs: 1 / :outputs: 1``) is the smallest fix; ``output``/``next`` are bdsim's own.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.nin = 1
        self.nout = 1


def build(p: Problem):
    """(sim, diagram, watched plugs) of the closed loop, compiled."""
    # BDSim() scans sys.path for optional block toolboxes and prints a line for each one it lacks.
    with contextlib.redirect_stdout(io.StringIO()):
        sim = bdsim.BDSim(sysargs=False, graphics=False, animation=False, progress=False, quiet=True)
    bd = sim.blockdiagram()
    clock = bd.clock(T, "s")

    def traj(t):
        qd, dqd, ddqd = reference(t - T)  # bdsim event k = ctrlgraph tick k - 1 (see module docstring)
        return qd, dqd, ddqd

    def err(y, qd, dqd):
        x = np.concatenate([y[4:8] - dqd, y[0:4] - qd])
        x[7] = wrap_angle(x[7])
        return x

    gi, lam = p.gamma_inv, p.lam

    def imap(u, dqd, ddqd):
        return gi * (u + ddqd + lam * dqd)

    time = bd.TIME()
    ref = bd.FUNCTION(traj, nin=1, nout=3, name="traj")
    es = bd.FUNCTION(err, nin=3, nout=1, name="err")
    ctrl = bd.GAIN(p.k, premul=True, name="ctrl")
    mp = bd.FUNCTION(imap, nin=3, nout=1, name="map")
    plant = VectorLTI_SS_S(clock, A=p.ad, B=p.bd, C=np.eye(8), x0=np.zeros(8), name="plant", bd=bd)

    bd.connect(time, ref)
    bd.connect(plant, es[0])
    bd.connect(ref[0], es[1])
    bd.connect(ref[1], es[2])
    bd.connect(es, ctrl)
    bd.connect(ctrl, mp[0])
    bd.connect(ref[1], mp[1])
    bd.connect(ref[2], mp[2])
    bd.connect(mp, plant)
    bd.compile(report=False, verbose=False)
    return sim, bd, [plant[0], mp[0]]


def simulate(p: Problem) -> tuple[float, float, float]:
    """Build, compile and run 60 s; returns (MAE, peak after 3 s, max |nu|)."""
    sim, bd, watch = build(p)
    out = sim.run(bd, T=DURATION + T, watch=watch)
    t = np.asarray(out.t)[1 : N + 1] - T
    y = np.asarray(out[".ywatch"][0])[1 : N + 1]
    nu = np.asarray(out[".ywatch"][1])[1 : N + 1]
    assert len(t) == N and np.max(np.abs(t - np.arange(N) * T)) < 1e-9, "bdsim sample times are not (i+1) T"
    return metrics_from_series(t, y[:, :3], nu)


if __name__ == "__main__":
    import time as _time

    from common import load_problem

    prob = load_problem()
    t0 = _time.perf_counter()
    print(simulate(prob), f"{(_time.perf_counter() - t0) / N * 1e6:.2f} us/tick")
