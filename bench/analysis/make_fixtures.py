#!/usr/bin/env python3
"""Reference numbers for ctrlgraph's design blocks and analysis commands (tests/tests/analysis.rs), computed with
python-control and SciPy, written to tests/fixtures/analysis.json.

    python3 -m venv /tmp/an && /tmp/an/bin/pip install -r bench/peers/requirements.txt
    /tmp/an/bin/python bench/analysis/make_fixtures.py

Every system here is also written out in the fixture (matrices as rows), so the Rust test builds its diagrams from
the same numbers; nothing in the fixture comes from ctrlgraph.
"""
import json
import pathlib

import control
import numpy as np
import scipy
import scipy.linalg
import scipy.optimize

OUT = pathlib.Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "analysis.json"

# The Bebop 2 error model of the spec (S1, S2.1, S2.3): gamma, A(psi = 0) = [[-D, 0], [I, 0]], B = [I; 0],
# Euler discretisation F = I + T A, G = T B with T = 0.01.
GAMMA = [4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980]
T = 0.01
D = np.diag([GAMMA[1], GAMMA[3], GAMMA[5], GAMMA[7]])
A_BEBOP = np.block([[-D, np.zeros((4, 4))], [np.eye(4), np.zeros((4, 4))]])
B_BEBOP = np.vstack([np.eye(4), np.zeros((4, 4))])
F = np.eye(8) + T * A_BEBOP
G = T * B_BEBOP
Q = np.diag([1.2, 1.2, 1, 1, 1, 1, 5, 5])
R = 0.15 * np.eye(4)


def rows(m):
    return np.atleast_2d(np.asarray(m, dtype=float)).tolist()


def main():
    fx = {"versions": {"control": control.__version__, "scipy": scipy.__version__, "numpy": np.__version__}}

    # dlqr of the paper's LQR (u = -K x), and its closed-loop spectral radius (spec S11: 0.99048).
    K, P, E = control.dlqr(F, G, Q, R)
    fx["dlqr_bebop"] = {"k": rows(K), "p": rows(P), "rho": float(max(abs(np.linalg.eigvals(F - G @ K))))}

    # dlqr with a cross weight on a small system.
    a = np.array([[1.0, 0.1, 0.0], [0.0, 0.95, 0.1], [0.02, 0.0, 0.9]])
    b = np.array([[0.0, 0.01], [0.1, 0.0], [0.0, 0.2]])
    q = np.diag([2.0, 1.0, 0.5])
    r = np.array([[1.0, 0.1], [0.1, 0.5]])
    n = np.array([[0.1, 0.0], [0.0, 0.05], [0.02, 0.0]])
    K, P, _ = control.dlqr(a, b, q, r, n)
    fx["dlqr_cross"] = {"a": rows(a), "b": rows(b), "q": rows(q), "r": rows(r), "n": rows(n), "k": rows(K), "p": rows(P)}

    # Continuous lqr of the Bebop error model and of a small system with a cross weight.
    K, S, _ = control.lqr(A_BEBOP, B_BEBOP, Q, R)
    fx["lqr_bebop"] = {"k": rows(K), "p": rows(S)}
    ac = np.array([[0.0, 1.0, 0.0], [0.0, -0.5, 1.0], [1.0, 0.0, -2.0]])
    bc = np.array([[0.0], [0.0], [1.0]])
    qc = np.diag([10.0, 1.0, 0.1])
    rc = np.array([[0.2]])
    nc = np.array([[0.1], [0.0], [0.05]])
    K, S, _ = control.lqr(ac, bc, qc, rc, nc)
    fx["lqr_cross"] = {"a": rows(ac), "b": rows(bc), "q": rows(qc), "r": rows(rc), "n": rows(nc), "k": rows(K), "p": rows(S)}

    # dlqe (steady Kalman predictor gain L = A P C' (C P C' + R)^-1) of a position/velocity model.
    ae = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    ge = np.array([[0.0], [0.0], [1.0]])
    ce = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    qe = np.array([[0.5]])
    re = np.diag([1e-4, 4e-4])
    L, P, _ = control.dlqe(ae, ge, ce, qe, re)
    fx["dlqe"] = {"a": rows(ae), "g": rows(ge), "c": rows(ce), "q": rows(qe), "r": rows(re), "l": rows(L), "p": rows(P)}

    # place: single input (the gain is unique) and several inputs (only the poles are).
    ap = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]])
    bp = np.array([[0.0], [0.005], [0.1]])
    poles = [0.9, 0.85 + 0.05j, 0.85 - 0.05j]
    K = control.place(ap, bp, poles)
    fx["place_siso"] = {"a": rows(ap), "b": rows(bp), "poles": [[p.real, p.imag] for p in np.asarray(poles, complex)], "k": rows(K)}
    bm = np.array([[0.0, 0.01], [0.005, 0.0], [0.1, 0.02]])
    fx["place_mimo"] = {"a": rows(ap), "b": rows(bm), "poles": [[0.7, 0.0], [0.8, 0.0], [0.6, 0.0]]}

    # A discrete pendulum (forward Euler, as graphs/analysis/pendulum.ron):
    # th+ = th + T w, w+ = w + T (-(g/l) sin th - b w + u/(m l^2)), at th0 = pi/6 with the balancing torque.
    g_, l_, m_, b_, tp = 9.81, 1.0, 1.0, 0.5, 0.01
    th0 = np.pi / 6
    u0 = m_ * g_ * l_ * np.sin(th0)

    def upd(t, x, u, params):
        th, w = x
        return [th + tp * w, w + tp * (-(g_ / l_) * np.sin(th) - b_ * w + u[0] / (m_ * l_ ** 2))]

    sys = control.nlsys(upd, lambda t, x, u, params: x[:1], dt=tp, states=2, inputs=1, outputs=1)
    lin = control.linearize(sys, [th0, 0.0], [u0])
    analytic_a = [[1.0, tp], [-tp * (g_ / l_) * np.cos(th0), 1.0 - tp * b_]]
    analytic_b = [[0.0], [tp / (m_ * l_ ** 2)]]
    fx["pendulum"] = {
        "theta0": th0, "u0": u0, "g": g_, "l": l_, "m": m_, "b": b_, "dt": tp,
        "a_analytic": analytic_a, "b_analytic": analytic_b,
        "a_control": rows(lin.A), "b_control": rows(lin.B),
    }

    # Margins of a loop: proportional gain kp on a third-order discrete plant, L = kp P.
    apl = np.array([[1.0, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 0.8]])
    bpl = np.array([[0.0], [0.0], [0.1]])
    cpl = np.array([[1.0, 0.0, 0.0]])
    kp = 2.0
    plant = control.ss(apl, bpl, cpl, [[0.0]], 0.1)
    loop = kp * plant
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(loop, method="frd")
    closed = control.feedback(loop, 1)

    # python-control evaluates this loop on a frequency grid; the crossings refined to machine precision by Brent's
    # method on the exact response L(e^{jwT}) = kp C (zI - A)^-1 B are the numbers to compare at 1e-9.
    def lw(w):
        z = np.exp(1j * w * 0.1)
        return (kp * cpl @ np.linalg.solve(z * np.eye(3) - apl, bpl))[0, 0]

    wpc_x = scipy.optimize.brentq(lambda w: lw(w).imag, 0.8 * wpc, 1.2 * wpc, xtol=1e-15, rtol=1e-15)
    wgc_x = scipy.optimize.brentq(lambda w: abs(lw(w)) - 1.0, 0.8 * wgc, 1.2 * wgc, xtol=1e-15, rtol=1e-15)
    fx["margins"] = {
        "a": rows(apl), "b": rows(bpl), "c": rows(cpl), "kp": kp, "dt": 0.1,
        "gm_control": float(gm), "pm_control": float(pm), "wpc_control": float(wpc), "wgc_control": float(wgc),
        "gm": float(1.0 / abs(lw(wpc_x))), "wpc": float(wpc_x),
        "pm": float(180.0 + np.degrees(np.angle(lw(wgc_x)))), "wgc": float(wgc_x),
        "closed_eigenvalues": sorted([[float(z.real), float(z.imag)] for z in np.linalg.eigvals(closed.A)],
                                     key=lambda z: (-abs(complex(*z)), -z[0], -z[1])),
    }

    OUT.write_text(json.dumps(fx, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
