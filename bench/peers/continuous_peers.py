"""Peers of the continuous-plant loop (graphs/bench/lqr_cont.ron, RK4 1 ms; lqr_cont_dopri.ron, Dopri5).

The loop is bench/peers' LQR loop (common.py: same K, circle, error state, eq 4, metric) with the S1 plant at
psi = 0 continuous, x' = A x + B nu, A = [[0, I], [0, -Lambda]], B = [[0], [Gamma]], driven by a zero-order hold
of nu over each 10 ms tick. ``load_problem`` reads K, A, B and the solver from the diagram and checks them.

* ``simulate_numpy_rk4``: the hand-written loop, integrating the plant with the diagram's own RK4 in 10 sub-steps
  of 1 ms per tick (the same stage order, so it matches ctrlgraph's RK4 to rounding).
* ``simulate_numpy_exact``: the same loop with the exact zero-order-hold discretisation (scipy expm), what
  an adaptive solver at a tight tolerance converges to; the peer of the Dopri5 diagram.
* ``simulate_bdsim``: bdsim in hybrid mode: a continuous ``LTI_SS`` plant, the controller as stateless
  ``FUNCTION``/``GAIN`` blocks and a clocked ``ZOH`` (100 Hz) holding nu; bdsim integrates the plant between clock
  events with scipy's ``solve_ivp`` (RK45) at the rtol/atol given (run.py: 1e-8 / 1e-10, the Dopri5 diagram's);
  its steps are its own, not RK4's, so it agrees with the others to its tolerance, not to rounding (the plant is
  linear with an input constant over each interval: even at rtol 1e-6 the MAE is within 3e-12). bdsim's clock fires first at
  t = T (see bdsim_peer.py), so as there the reference reads t - T and the run lasts 60 s + T: the plant is at
  rest with nu held at 0 over [0, T], and bdsim's [T, 60 + T] is ctrlgraph's [0, 60]. The plant output is
  recorded on the grid t = k T (``dt=T``); nu is recomputed from it (the same law) for max |nu|.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

import common
from common import DURATION, GAMMA_DIAG, LAMBDA_DIAG, N, T, metrics_from_series, reference, wrap_angle


@dataclass(frozen=True)
class ContProblem:
    k: np.ndarray  # 4x8 gain (the diagram's, checked against the DARE)
    a: np.ndarray  # 8x8 continuous A (the diagram's literal)
    b: np.ndarray  # 8x4 continuous B
    gamma_inv: np.ndarray
    lam: np.ndarray
    solver: str  # "rk4" or "dopri5"
    rk4_step: float | None


def is_continuous(path: Path) -> bool:
    text = common._strip_comments(path.read_text())
    return re.search(r'"plant"\s*:\s*StateSpace\(', text) is not None


def load_problem(path: Path) -> ContProblem:
    text = common._strip_comments(path.read_text())
    period = float(re.search(r"period\s*:\s*(" + common._NUM + ")", text).group(1))
    assert abs(period - T) < 1e-15, f"diagram period {period} != {T}"
    k = common._matrix_after(text, r'"ctrl"\s*:\s*Gain\(\s*k\s*:', 4, 8)
    err = np.max(np.abs(common.dare_gain() - k))
    assert err <= 1e-9, f"diagram K differs from scipy's DARE gain by {err:.3e}"
    plant = text[re.search(r'"plant"\s*:\s*StateSpace\(', text).end() :]
    a = common._matrix_after(plant, r"\ba\s*:", 8, 8)
    b = common._matrix_after(plant, r"\bb\s*:", 8, 4)
    c = common._matrix_after(plant, r"\bc\s*:", 8, 8)
    eye, zero = np.eye(4), np.zeros((4, 4))
    assert np.max(np.abs(a - np.block([[zero, eye], [zero, -np.diag(LAMBDA_DIAG)]]))) <= 1e-12, "`a` is not S1's"
    assert np.max(np.abs(b - np.vstack([zero, np.diag(GAMMA_DIAG)]))) <= 1e-12, "`b` is not S1's"
    assert np.array_equal(c, np.eye(8)), "`c` is not the identity"
    assert re.search(r'"hold"\s*:\s*ZeroOrderHold\(', text), "the plant input must be held (ZeroOrderHold)"
    m = re.search(r"solver\s*:\s*Rk4\(\s*step\s*:\s*(" + common._NUM + r")", text)
    if m:
        solver, step = "rk4", float(m.group(1))
    else:
        assert re.search(r"solver\s*:\s*Dopri5\(", text), "solver must be Rk4(step: ...) or Dopri5(...)"
        solver, step = "dopri5", None
    return ContProblem(k, a, b, common.GAMMA_INV_DIAG, LAMBDA_DIAG, solver, step)


def _law(p: ContProblem, s: np.ndarray, t: float):
    """(nu, l1 position error) of the controller at tick time t from plant output s."""
    r, w, zr = common.RADIUS, common.OMEGA, common.Z_RATIO
    sn, cs = math.sin(w * t), math.cos(w * t)
    qd = np.array([r * cs, r * sn, zr * r * sn, 0.0])
    dqd = np.array([-w * r * sn, w * r * cs, w * zr * r * cs, 0.0])
    ddqd = np.array([-w * w * r * cs, -w * w * r * sn, -w * w * zr * r * sn, 0.0])
    x = np.empty(8)
    x[:4] = s[4:] - dqd
    x[4:] = s[:4] - qd
    x[7] = wrap_angle(x[7])
    nu = p.gamma_inv * (p.k @ x + ddqd + p.lam * dqd)
    e = abs(s[0] - qd[0]) + abs(s[1] - qd[1]) + abs(s[2] - qd[2])
    return nu, e


def _loop(p: ContProblem, advance) -> tuple[float, float, float]:
    s = np.zeros(8)
    err_sum, peak, nu_max = 0.0, 0.0, 0.0
    for i in range(N):
        t = i * T
        nu, e = _law(p, s, t)
        err_sum += e
        if t >= common.PEAK_AFTER and e > peak:
            peak = e
        nu_max = max(nu_max, float(np.max(np.abs(nu))))
        s = advance(s, nu)
    return err_sum / N, peak, nu_max


def simulate_numpy_rk4(p: ContProblem) -> tuple[float, float, float]:
    """The loop with RK4 in ceil(T / step) sub-steps per tick, nu held (x' = A x + B nu)."""
    n = max(1, math.ceil((T / (p.rk4_step or 1e-3)) * (1 - 1e-12)))
    h = T / n
    a = p.a

    def advance(s, nu):
        bu = p.b @ nu
        for _ in range(n):
            k1 = a @ s + bu
            k2 = a @ (s + k1 * (h / 2)) + bu
            k3 = a @ (s + k2 * (h / 2)) + bu
            k4 = a @ (s + k3 * h) + bu
            s = s + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
        return s

    return _loop(p, advance)


def simulate_numpy_exact(p: ContProblem) -> tuple[float, float, float]:
    """The loop with the exact zero-order-hold discretisation (expm of [[A, B], [0, 0]] T)."""
    aug = np.zeros((12, 12))
    aug[:8, :8], aug[:8, 8:] = p.a * T, p.b * T
    e = scipy.linalg.expm(aug)
    ad, bd = e[:8, :8], e[:8, 8:]
    return _loop(p, lambda s, nu: ad @ s + bd @ nu)


BDSIM_RTOL, BDSIM_ATOL = 1e-10, 1e-12


def _vector_lti_ss():
    from bdsim.blocks.continuous import LTI_SS

    class VectorLTI_SS(LTI_SS):
        """``LTI_SS`` with one vector input and one vector output port: bdsim 1.4.0 declares one port per scalar
        of a MIMO ``LTI_SS`` (nin = B.shape[1], nout = C.shape[0]) yet outputs one vector, as ``LTI_SS_S`` (see
        bdsim_peer.py); ``output``/``deriv`` are bdsim's own."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.nin = 1
            self.nout = 1

    return VectorLTI_SS


def simulate_bdsim(p: ContProblem, rtol: float = BDSIM_RTOL, atol: float = BDSIM_ATOL):
    import bdsim

    with contextlib.redirect_stdout(io.StringIO()):
        sim = bdsim.BDSim(sysargs=False, graphics=False, animation=False, progress=False, quiet=True)
    bd = sim.blockdiagram()
    clock = bd.clock(T, "s")

    def traj(t):
        return reference(t - T)  # bdsim event k = ctrlgraph tick k - 1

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
    hold = bd.ZOH(clock, x0=np.zeros(4), name="hold")
    plant = _vector_lti_ss()(A=p.a, B=p.b, C=np.eye(8), x0=np.zeros(8), name="plant", bd=bd)
    bd.connect(time, ref)
    bd.connect(plant, es[0])
    bd.connect(ref[0], es[1])
    bd.connect(ref[1], es[2])
    bd.connect(es, ctrl)
    bd.connect(ctrl, mp[0])
    bd.connect(ref[1], mp[1])
    bd.connect(ref[2], mp[2])
    bd.connect(mp, hold)
    bd.connect(hold, plant)
    bd.compile(report=False, verbose=False)
    out = sim.run(bd, T=DURATION + T, dt=T, solver_args={"rtol": rtol, "atol": atol})
    # The state on the dt grid: sample k = i + 1 is tick i (the plant state is continuous across a clock event).
    t = np.asarray(out.t)[1 : N + 1] - T
    x = np.asarray(out.x)[1 : N + 1]
    assert len(t) == N and np.max(np.abs(t - np.arange(N) * T)) < 1e-9, "bdsim sample times are not (i+1) T"
    nu = np.array([_law(p, s, ti)[0] for s, ti in zip(x, t)])
    return metrics_from_series(t, x[:, :3], nu)


if __name__ == "__main__":
    import sys
    import time as _time

    path = Path(sys.argv[1] if len(sys.argv) > 1 else common.REPO_ROOT / "graphs/bench/lqr_cont.ron")
    prob = load_problem(path)
    for f in (simulate_numpy_rk4, simulate_numpy_exact):
        t0 = _time.perf_counter()
        print(f.__name__, f(prob), f"{(_time.perf_counter() - t0) / N * 1e6:.2f} us/tick")
