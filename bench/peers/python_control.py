"""Peer 2: python-control (``control``) with the diagram's blocks as I/O systems and ``interconnect``.

Model, block for block as in graphs/bench/lqr_euler.ron:

* ``plant``: ``control.ss(Ad, Bd, I8, 0, dt=T)``, a discrete-time linear system (the diagram's literal
  ``DiscreteStateSpace``; no D term, so no algebraic loop);
* ``err``: ``control.nlsys`` with no state, x = [dq - dqd; q - qd] with the yaw error wrapped, as the
  diagram's ``ErrorState`` (the wrap is a nonlinearity, so this is a nonlinear I/O system like a user
  would write it);
* ``ctrl``: a static gain ``control.ss([], [], [], K, dt=T)``;
* ``map``: eq 4 at psi = 0, nu = Gamma^-1 (u + ddqd + Lambda dqd), a static linear system;
* the four are wired by signal name with ``control.interconnect``.

Why the reference is an exogenous input: python-control has no source blocks; time-varying signals enter a
simulation as the input array ``U`` over the time grid ``T`` of ``input_output_response``.  The circle is
evaluated (vectorised) on the grid inside the timed function.

Index alignment: for a discrete system ``input_output_response`` loops ``for t in t_eval``: store x, output
y = h(t, x, u(t)), then x = f(t, x, u(t)).  With t_eval = the N = 6000 tick times t_i = i T, the stored
output at index i is the plant output s_i before the update and nu_i computed from it and the reference at
t_i, which is exactly ctrlgraph's tick order; no sample is dropped or shifted.  (``u(t)`` is a linear
interpolation of ``U`` that returns ``U[:, i]`` exactly at t = t_i.)
"""

from __future__ import annotations

import control as ct
import numpy as np

from common import Problem, T, metrics_from_series, reference, tick_times, wrap_angle


def build(p: Problem):
    """The interconnected closed loop, inputs qd, dqd, ddqd (12), outputs q (4) and nu (4)."""
    plant = ct.ss(
        p.ad, p.bd, np.eye(8), np.zeros((8, 4)), dt=T, name="plant",
        inputs=[f"nu[{i}]" for i in range(4)],
        outputs=[f"q[{i}]" for i in range(4)] + [f"dq[{i}]" for i in range(4)],
    )

    def err_out(t, x, u, params):
        # u = [q(4), dq(4), qd(4), dqd(4)]
        e = np.concatenate([u[4:8] - u[12:16], u[0:4] - u[8:12]])
        e[7] = wrap_angle(e[7])
        return e

    err = ct.nlsys(
        None, err_out, dt=T, name="err",
        inputs=[f"q[{i}]" for i in range(4)] + [f"dq[{i}]" for i in range(4)]
        + [f"qd[{i}]" for i in range(4)] + [f"dqd[{i}]" for i in range(4)],
        outputs=[f"x[{i}]" for i in range(8)],
    )
    ctrl = ct.ss(
        np.zeros((0, 0)), np.zeros((0, 8)), np.zeros((4, 0)), p.k, dt=T, name="ctrl",
        inputs=[f"x[{i}]" for i in range(8)], outputs=[f"u[{i}]" for i in range(4)],
    )
    gi = np.diag(p.gamma_inv)
    imap = ct.ss(
        np.zeros((0, 0)), np.zeros((0, 12)), np.zeros((4, 0)),
        np.hstack([gi, gi @ np.diag(p.lam), gi]), dt=T, name="map",
        inputs=[f"u[{i}]" for i in range(4)] + [f"dqd[{i}]" for i in range(4)]
        + [f"ddqd[{i}]" for i in range(4)],
        outputs=[f"nu[{i}]" for i in range(4)],
    )
    return ct.interconnect(
        [plant, err, ctrl, imap], name="loop", dt=T,
        inplist=[f"qd[{i}]" for i in range(4)] + [f"dqd[{i}]" for i in range(4)]
        + [f"ddqd[{i}]" for i in range(4)],
        inputs=[f"qd[{i}]" for i in range(4)] + [f"dqd[{i}]" for i in range(4)]
        + [f"ddqd[{i}]" for i in range(4)],
        outlist=[f"q[{i}]" for i in range(4)] + [f"nu[{i}]" for i in range(4)],
        outputs=[f"q[{i}]" for i in range(4)] + [f"nu[{i}]" for i in range(4)],
    )


def simulate(p: Problem) -> tuple[float, float, float]:
    """Build the interconnection and simulate 60 s; returns (MAE, peak after 3 s, max |nu|)."""
    loop = build(p)
    t = tick_times()
    qd, dqd, ddqd = reference(t)
    u = np.hstack([qd, dqd, ddqd]).T  # 12 x N
    resp = ct.input_output_response(loop, t, u, X0=np.zeros(loop.nstates), t_eval=t)
    y = resp.outputs  # 8 x N
    return metrics_from_series(resp.time, y[:3].T, y[4:8].T)


if __name__ == "__main__":
    import time

    from common import N, load_problem

    prob = load_problem()
    t0 = time.perf_counter()
    print(simulate(prob), f"{(time.perf_counter() - t0) / N * 1e6:.2f} us/tick")
