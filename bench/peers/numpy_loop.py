"""Peer 1: the hand-written Python loop a controls engineer writes with numpy.

One Python iteration per tick, each tick vectorised with small numpy arrays (8-vectors, a 4x8 gain, an
8x8 plant matrix): reference from ``math.sin``/``math.cos`` (scalar maths is faster than numpy ufuncs on
scalars), error state, ``u = K x``, eq 4, metric, Euler update.  No numba or other compilation: this is the
"just write the loop" baseline.  The per-tick error e_i is accumulated inside the loop, as a user would,
and the whole trajectory is not stored.
"""

from __future__ import annotations

import math

import numpy as np

from common import N, OMEGA, PEAK_AFTER, RADIUS, T, Z_RATIO, Problem, wrap_angle


def simulate(p: Problem) -> tuple[float, float, float]:
    """Run the 60 s loop; returns (MAE, peak after 3 s, max |nu|)."""
    k, ad, bd, gamma_inv, lam = p.k, p.ad, p.bd, p.gamma_inv, p.lam
    r, w, zr = RADIUS, OMEGA, Z_RATIO
    s = np.zeros(8)
    x = np.empty(8)
    err_sum, peak, nu_max = 0.0, 0.0, 0.0
    for i in range(N):
        t = i * T
        sn, cs = math.sin(w * t), math.cos(w * t)
        qd = np.array([r * cs, r * sn, zr * r * sn, 0.0])
        dqd = np.array([-w * r * sn, w * r * cs, w * zr * r * cs, 0.0])
        ddqd = np.array([-w * w * r * cs, -w * w * r * sn, -w * w * zr * r * sn, 0.0])
        x[:4] = s[4:] - dqd
        x[4:] = s[:4] - qd
        x[7] = wrap_angle(x[7])
        u = k @ x
        nu = gamma_inv * (u + ddqd + lam * dqd)
        e = abs(s[0] - qd[0]) + abs(s[1] - qd[1]) + abs(s[2] - qd[2])
        err_sum += e
        if t >= PEAK_AFTER and e > peak:
            peak = e
        nu_max = max(nu_max, float(np.max(np.abs(nu))))
        s = ad @ s + bd @ nu
    return err_sum / N, peak, nu_max


if __name__ == "__main__":
    import time

    from common import load_problem

    prob = load_problem()
    t0 = time.perf_counter()
    print(simulate(prob), f"{(time.perf_counter() - t0) / N * 1e6:.2f} us/tick")
