#!/usr/bin/env python3
"""Writes tests/fixtures/continuous.json: SciPy's answers that tests/tests/continuous_scipy.rs checks ctrlgraph's
continuous-time solvers and blocks against, without Python at test time.

    target/peers-venv/bin/python bench/continuous/make_fixtures.py

(The venv: ``python3 -m venv target/peers-venv && target/peers-venv/bin/pip install -r bench/peers/requirements.txt``.)

What it writes, every series sampled at t = 0, 0.1, ..., 10:

* ``ode.<name>.reference``: ``solve_ivp`` RK45 at rtol 1e-10, atol 1e-12 (the brief's reference) of the Van der Pol
  oscillator (mu = 1, x0 = [2, 0]) and of a damped nonlinear pendulum theta'' = -(g/l) sin theta - c theta'.
  ``reference_vs_dop853`` is its largest distance from DOP853 at rtol 1e-13, atol 1e-14 (how good the reference
  itself is, part of the tolerance the test allows).
* ``ode.<name>.steps``: RK45 at (rtol 1e-6, atol 1e-9) and (1e-8, 1e-10) on [0, 10] without t_eval: the accepted
  step times ``sol.t`` (len - 1 = steps) and ``nfev``, for the Dopri5 step-count check.
* ``lti.<name>``: ``scipy.signal.step`` and ``impulse`` of omega^2 / (s^2 + 2 zeta omega s + omega^2) (omega = 3,
  zeta = 0.2) and of a 3rd-order TF, with ``tf2ss``'s realisation (the impulse response is its free response from
  x0 = B).
* ``c2d``: ``scipy.signal.cont2discrete`` zoh and bilinear of a TF at T = 0.01, as num/den in z.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import scipy
import scipy.integrate
import scipy.signal

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "tests" / "fixtures" / "continuous.json"

T_END = 10.0
T_EVAL = np.round(np.arange(0, 101) * 0.1, 12)

MU = 1.0
G, L, C = 9.81, 1.0, 0.3
PENDULUM_X0 = [2.5, 0.0]  # large angle: sin theta far from theta


def van_der_pol(_t, s):
    x, v = s
    return [v, MU * (1.0 - x * x) * v - x]


def pendulum(_t, s):
    th, w = s
    return [w, -(G / L) * math.sin(th) - C * w]


ODES = {
    "van_der_pol": (van_der_pol, [2.0, 0.0], {"mu": MU}),
    "pendulum": (pendulum, PENDULUM_X0, {"g": G, "l": L, "c": C}),
}


def ode_entry(f, x0, params):
    ref = scipy.integrate.solve_ivp(f, (0.0, T_END), x0, method="RK45", rtol=1e-10, atol=1e-12, t_eval=T_EVAL)
    assert ref.success, ref.message
    tight = scipy.integrate.solve_ivp(f, (0.0, T_END), x0, method="DOP853", rtol=1e-13, atol=1e-14, t_eval=T_EVAL)
    assert tight.success, tight.message
    steps = []
    for rtol, atol in [(1e-6, 1e-9), (1e-8, 1e-10)]:
        s = scipy.integrate.solve_ivp(f, (0.0, T_END), x0, method="RK45", rtol=rtol, atol=atol)
        assert s.success, s.message
        steps.append(
            {
                "rtol": rtol,
                "atol": atol,
                "t": s.t.tolist(),
                "steps": len(s.t) - 1,
                "nfev": int(s.nfev),
                "final": s.y[:, -1].tolist(),
            }
        )
    return {
        "params": params,
        "x0": list(x0),
        "t": T_EVAL.tolist(),
        "reference": ref.y.T.tolist(),
        "reference_nfev": int(ref.nfev),
        "reference_vs_dop853": float(np.max(np.abs(ref.y - tight.y))),
        "steps": steps,
    }


LTI = {
    # omega^2 / (s^2 + 2 zeta omega s + omega^2), omega = 3, zeta = 0.2
    "second_order": ([9.0], [1.0, 2 * 0.2 * 3.0, 9.0]),
    # (s + 3) / ((s + 1)(s^2 + 2 s + 2)): a zero and a complex pair
    "third_order": ([1.0, 3.0], [1.0, 3.0, 4.0, 2.0]),
}


def lti_entry(num, den):
    _, y_step = scipy.signal.step((num, den), T=T_EVAL)
    _, y_imp = scipy.signal.impulse((num, den), T=T_EVAL)
    a, b, c, d = scipy.signal.tf2ss(num, den)
    return {
        "num": num,
        "den": den,
        "t": T_EVAL.tolist(),
        "step": y_step.tolist(),
        "impulse": y_imp.tolist(),
        "ss": {"a": a.tolist(), "b": b.tolist(), "c": c.tolist(), "d": d.tolist()},
    }


C2D_T = 0.01
C2D_TF = ([2.0, 1.0], [1.0, 3.0, 4.0, 2.0])  # (2s + 1) / (s^3 + 3s^2 + 4s + 2)


def c2d_entry():
    out = {"num": C2D_TF[0], "den": C2D_TF[1], "dt": C2D_T}
    for name, method in [("zoh", "zoh"), ("tustin", "bilinear")]:
        numd, dend, _ = scipy.signal.cont2discrete(C2D_TF, C2D_T, method=method)
        numd = np.atleast_2d(numd)[0]
        # cont2discrete's zoh num keeps an exact-ish zero leading coefficient; keep the full length (degree of den).
        out[name] = {"num": numd.tolist(), "den": np.asarray(dend).tolist()}
    return out


def main() -> int:
    data = {
        "generator": "bench/continuous/make_fixtures.py",
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "ode": {name: ode_entry(f, x0, p) for name, (f, x0, p) in ODES.items()},
        "lti": {name: lti_entry(n, d) for name, (n, d) in LTI.items()},
        "c2d": c2d_entry(),
    }
    OUT.write_text(json.dumps(data, indent=1) + "\n")
    for name, e in data["ode"].items():
        counts = ", ".join(f"({s['rtol']:g}, {s['atol']:g}): {s['steps']} steps, {s['nfev']} nfev" for s in e["steps"])
        print(f"{name}: reference vs DOP853 {e['reference_vs_dop853']:.1e}; {counts}")
    print(f"wrote {OUT.relative_to(REPO)} (scipy {scipy.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
