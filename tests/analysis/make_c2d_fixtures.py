#!/usr/bin/env python3
"""Reference models of continuous plants under discrete control (tests/tests/c2d.rs), computed with SciPy's
`cont2discrete` and python-control's `dlqr` and `stability_margins`, written to tests/fixtures/c2d.json. Not run
in CI: SciPy and python-control are not installed there; rerun it after changing a plant here.

    python3 -m venv /tmp/anvenv && /tmp/anvenv/bin/pip install -r bench/peers/requirements.txt
    /tmp/anvenv/bin/python tests/analysis/make_c2d_fixtures.py

- `dc_motor`: graphs/parts/dc_motor.ron (a continuous StateSpace, states [θ, ω, i]) at T = 0.02 s: its
  zero-order-hold model (Ad, Bd), the LQR gain `dlqr(Ad, Bd, Q, R)` of graphs/analysis/dc_motor_lqr.ron with the
  closed loop Ad − Bd K, and, for the same gain re-evaluated at every solver stage (no hold), exp((A − B K) T).
- `tf_loop`: a continuous TransferFunction 1/(s (s + 1)) sampled at T = 0.1 s behind a proportional gain and a
  hold: the margins of L(z) = kp · ZOH{P}(z) by both of python-control's methods.
- `mass_spring_pid`: graphs/examples/mass_spring_cont_pid.ron, a continuous mass-spring-damper at 100 Hz under a
  PID part run `every: 2` (a multi-rate diagram, lifted over 2 ticks): the closed loop of the PID (forward-Euler
  integrator at T = 0.02 s, derivative on the measured rate) on the plant's zero-order hold at 0.02 s, and the
  margins of the loop broken where the position enters the PID's error (`pid/err.in1`).
- `pendulum`: a damped pendulum written as an `Ode` (θ'' = −(g/l) sin θ − c θ' + u/(m l²)) linearised at rest
  and at θ = 0.5 rad with the torque that holds it there; the zero-order hold of the analytic Jacobians.
"""
import json
import pathlib

import control
import numpy as np
import scipy.linalg
import scipy.signal

OUT = pathlib.Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "c2d.json"


def zoh(a, b, dt):
    n, m = b.shape
    ad, bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(n), np.zeros((n, m))), dt, method="zoh")
    return ad, bd


def rows(x):
    return np.asarray(x, dtype=float).tolist()


def dc_motor():
    J, b, K, R, L = 0.01, 0.1, 0.01, 1.0, 0.5
    dt = 0.02
    a = np.array([[0.0, 1.0, 0.0], [0.0, -b / J, K / J], [0.0, -K / L, -R / L]])
    bm = np.array([[0.0], [0.0], [1.0 / L]])
    ad, bd = zoh(a, bm, dt)
    q, r = [100.0, 1.0, 1.0], 0.01
    k, _, e = control.dlqr(ad, bd, np.diag(q), r)
    cont = scipy.linalg.expm((a - bm @ k) * dt)
    return {
        "dt": dt,
        "a": rows(a),
        "b": rows(bm),
        "ad": rows(ad),
        "bd": rows(bd),
        "q": q,
        "r": r,
        "k": rows(k),
        "closed_loop": rows(ad - bd @ k),
        "closed_loop_eig_abs": sorted(np.abs(e).tolist(), reverse=True),
        "continuous_feedback": rows(cont),
    }


def tf_loop():
    dt, kp = 0.1, 2.0
    num, den = [1.0], [1.0, 1.0, 0.0]
    pd = control.sample_system(control.tf(num, den), dt, method="zoh")
    loop = kp * pd
    out = {"dt": dt, "kp": kp, "num": num, "den": den}
    for method in ["poly", "frd"]:
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(loop, returnall=False, method=method)
        out[method] = {"gm": float(gm), "pm": float(pm), "wpc": float(wpc), "wgc": float(wgc)}
    return out


def mass_spring_pid():
    m, k, c = 1.0, 4.0, 0.4
    kp, ki, kd = 16.0, 16.0, 6.0
    dt = 0.02
    a = np.array([[0.0, 1.0], [-k / m, -c / m]])
    bm = np.array([[0.0], [1.0 / m]])
    ad, bd = zoh(a, bm, dt)
    # States [x, v, I]: u = kp (r − x) + I − kd v, I⁺ = I + ki T (r − x), r = 0 (the step comes later).
    acl = np.zeros((3, 3))
    acl[:2, :2] = ad - bd @ np.array([[kp, kd]])
    acl[:2, 2:] = bd
    acl[2] = [-ki * dt, 0.0, 1.0]
    # Broken at pid/err.in1: w replaces the measured position in the error; L = −(position)/w.
    aol = np.zeros((3, 3))
    aol[:2, :2] = ad - bd @ np.array([[0.0, kd]])
    aol[:2, 2:] = bd
    aol[2, 2] = 1.0
    bol = np.vstack([-kp * bd, [[-ki * dt]]])
    col = np.array([[1.0, 0.0, 0.0]])
    loop = -control.ss(aol, bol, col, np.zeros((1, 1)), dt)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(loop, method="poly")
    return {
        "dt": dt,
        "closed_loop": rows(acl),
        "margins": {"gm": float(gm), "pm": float(pm), "wpc": float(wpc), "wgc": float(wgc)},
    }


def pendulum():
    g, l, c, m, dt = 9.81, 1.0, 0.5, 1.0, 0.01
    out = {"dt": dt, "g": g, "l": l, "c": c, "m": m, "points": []}
    for theta in [0.0, 0.5]:
        u0 = m * l * l * (g / l) * np.sin(theta)
        a = np.array([[0.0, 1.0], [-(g / l) * np.cos(theta), -c]])
        b = np.array([[0.0], [1.0 / (m * l * l)]])
        ad, bd = zoh(a, b, dt)
        out["points"].append({"theta": theta, "u0": u0, "ad": rows(ad), "bd": rows(bd)})
    return out


def main():
    data = {
        "generator": "tests/analysis/make_c2d_fixtures.py",
        "scipy": scipy.__version__,
        "control": control.__version__,
        "dc_motor": dc_motor(),
        "tf_loop": tf_loop(),
        "mass_spring_pid": mass_spring_pid(),
        "pendulum": pendulum(),
    }
    OUT.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
