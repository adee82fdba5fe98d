#!/usr/bin/env python3
"""Reference gain and phase margins of discrete loops (tests/tests/margins.rs), computed with
python-control's `stability_margins`, written to tests/fixtures/margins.json. Not run in CI: python-control is
not installed there; rerun it after changing a loop here.

    python3 -m venv /tmp/anvenv && /tmp/anvenv/bin/pip install -r bench/peers/requirements.txt
    /tmp/anvenv/bin/python tests/analysis/make_margins_fixtures.py

Each loop is L(z) = kp · C (zI − A)⁻¹ B, a proportional gain on a discrete plant: the plant is written out (rows)
so the Rust test builds the same loop in a diagram and breaks it at each of its input ports. For every loop the
file holds

- python-control's margins by both its methods: `"poly"` (roots of the polynomials |L|² = 1 and Im L = 0, exact
  up to root-finding) and `"frd"` (a frequency grid, then its own refinement; about 1e-6 relative), and
- the same crossings refined here to machine precision with Brent's method on the exact response
  L(e^{jωT}) (python-control's grid answer is good to about 1e-7 relative), together with every crossing, so a
  test can see which one python-control chose when the phase crosses −180° several times.

The loops cover a phase crossover between 0 and Nyquist, several phase crossovers, one exactly at Nyquist
(L real and negative at z = −1), one at ω = 0 (L real and negative at z = 1), and an integrator (a pole on the unit
circle at z = 1).
"""
import json
import pathlib

import control
import numpy as np
import scipy.optimize

OUT = pathlib.Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "margins.json"


def rows(m):
    return [[float(x) for x in r] for r in np.atleast_2d(m)]


def loops():
    """(name, why, A, B, C, kp, dt)."""
    out = []
    # Third-order plant of graphs/analysis/margins_loop.ron: one phase crossover inside (0, π/T).
    a = [[1.0, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 0.8]]
    out.append(("third_order", "a phase crossover inside (0, π/T) and one at Nyquist; an integrator at z = 1", a,
                [[0.0], [0.0], [0.1]], [[1.0, 0.0, 0.0]], 2.0, 0.1))
    # A lightly damped resonance (poles 0.95 e^{±j0.6}) behind a lag and a one-tick delay: the phase crosses
    # −180° twice and |L| crosses 1 twice; the smallest of each is reported. gm < 1: the closed loop is unstable,
    # the margins are still defined.
    r, th = 0.95, 0.6
    a = [[2 * r * np.cos(th), -r * r, 0.0, 0.0],
         [1.0, 0.0, 0.0, 0.0],
         [0.0, 1.0, 0.5, 0.0],
         [0.0, 0.0, 1.0, 0.0]]
    out.append(("resonance", "two phase and two gain crossovers", a,
                [[1.0], [0.0], [0.0], [0.0]], [[0.0, 0.0, 0.0, 0.05]], 1.0, 0.05))
    # k/z: L(−1) = −k is real and negative at Nyquist only (the phase reaches −180° exactly at ω = π/T).
    out.append(("delay", "phase crossover exactly at Nyquist (z = −1)", [[0.0]], [[1.0]], [[1.0]], 0.3, 0.02))
    # L = −0.25/(z − 0.5) (the sign in C): L(1) = −0.5, real and negative at ω = 0 only.
    out.append(("dc", "phase crossover at ω = 0 (z = 1)", [[0.5]], [[1.0]], [[-0.25]], 1.0, 0.02))
    # An integrator and a lag, L = 3 · 0.04/((z − 1)(z − 0.6)): a pole on the unit circle at z = 1.
    out.append(("integrator", "a pole on the unit circle (z = 1); gain and phase crossover inside",
                [[1.0, 0.4], [0.0, 0.6]], [[0.0], [1.0]], [[0.1, 0.0]], 3.0, 0.1))
    return out


def exact(a, b, c, kp, dt):
    """L(ω) on the exact response."""
    a, b, c = (np.array(x, dtype=float) for x in (a, b, c))
    n = a.shape[0]

    def lw(w):
        z = np.exp(1j * w * dt)
        return complex(kp * (c @ np.linalg.solve(z * np.eye(n) - a, b))[0, 0])

    return lw


def crossings(lw, dt):
    """Every phase crossover (Im L = 0 with Re L < 0, including ω = 0 and π/T) and gain crossover (|L| = 1) on
    (0, π/T], refined with Brent's method; each (ω, value)."""
    nyq = np.pi / dt
    grid = np.geomspace(nyq * 1e-6, nyq * (1 - 1e-12), 20001)
    vals = np.array([lw(w) for w in grid])
    phase, gain = [], []
    for k in range(1, len(grid)):
        a, b = grid[k - 1], grid[k]
        if np.sign(vals[k - 1].imag) != np.sign(vals[k].imag) and min(vals[k - 1].real, vals[k].real) < 0:
            w = scipy.optimize.brentq(lambda w: lw(w).imag, a, b, xtol=1e-15, rtol=1e-15)
            if lw(w).real < 0:
                phase.append((w, 1.0 / abs(lw(w))))
        if (abs(vals[k - 1]) > 1) != (abs(vals[k]) > 1):
            w = scipy.optimize.brentq(lambda w: abs(lw(w)) - 1.0, a, b, xtol=1e-15, rtol=1e-15)
            p = 180.0 + np.degrees(np.angle(lw(w)))
            gain.append((w, p - 360.0 if p > 180.0 else p))
    for w in (0.0, nyq):
        try:
            v = lw(w)
        except np.linalg.LinAlgError:
            continue  # a pole at z = 1: L(1) is infinite
        if np.isfinite(v.real) and v.real < 0 and abs(v.imag) <= 1e-9 * abs(v):
            phase.append((w, 1.0 / abs(v)))
    return phase, gain


def main():
    fx = {"python_control": control.__version__, "numpy": np.__version__, "scipy": scipy.__version__, "loops": []}
    for name, why, a, b, c, kp, dt in loops():
        sys = kp * control.ss(a, b, c, [[0.0]], dt)
        by = {}
        for method in ("poly", "frd"):
            gm, pm, _, wpc, wgc, _ = control.stability_margins(sys, method=method)
            fin = lambda x: float(x) if np.isfinite(x) else None
            by[method] = {"gm": fin(gm), "pm": fin(pm), "wpc": fin(wpc), "wgc": fin(wgc)}
        lw = exact(a, b, c, kp, dt)
        phase, gain = crossings(lw, dt)
        # The smallest margins, as stability_margins reports them.
        gm_x = min(phase, key=lambda p: p[1]) if phase else None
        pm_x = min(gain, key=lambda p: abs(p[1])) if gain else None
        fx["loops"].append({
            "name": name, "why": why, "a": rows(a), "b": rows(b), "c": rows(c), "kp": kp, "dt": dt,
            "control_poly": by["poly"], "control_frd": by["frd"],
            "exact": {
                "gm": gm_x and gm_x[1], "wpc": gm_x and gm_x[0],
                "pm": pm_x and float(pm_x[1]), "wgc": pm_x and pm_x[0],
            },
            "phase_crossovers": [[w, g] for w, g in phase],
            "gain_crossovers": [[w, float(p)] for w, p in gain],
        })
        print(f"{name}: python-control {by}; {len(phase)} phase / {len(gain)} gain crossovers; "
              f"exact {fx['loops'][-1]['exact']}")
    OUT.write_text(json.dumps(fx, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
