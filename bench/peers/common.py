"""Shared definition of the peer-benchmark closed loop (graphs/bench/lqr_euler.ron).

Every peer imports its numbers from here, so all of them simulate the *same* maths:

* the plant matrices ``AD``, ``BD`` are the literal ``a``/``b`` matrices of the diagram's
  ``plant: DiscreteStateSpace`` (parsed out of the RON file, not retyped), and are checked against
  ``I + T [[0, I], [0, -Lambda]]`` / ``T [[0], [Gamma]]`` built from the S1 gammas;
* the gain ``K`` is recomputed with scipy's DARE solver from the paper's Q, R and asserted equal to the
  diagram's ``ctrl: Gain`` matrix to 1e-9, so an edited diagram (or an edited design) is caught before any
  timing is reported;
* the reference, the error state, the eq-4 input map and the metric (MAE of the l1 position error over
  x, y, z, peak after 3 s, max |nu|) are defined once.

Tick order (identical to ctrlgraph's scheduler): at tick i (t_i = i T) read the plant output s_i, compute
nu_i from s_i and the reference at t_i, record e_i, then s_{i+1} = Ad s_i + Bd nu_i.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

REPO_ROOT = Path(__file__).resolve().parents[2]
DIAGRAM = REPO_ROOT / "graphs" / "bench" / "lqr_euler.ron"

T = 0.01  # s, the diagram's `period`
N = 6000  # ticks, 60 s
DURATION = N * T
PEAK_AFTER = 3.0  # s, TrackingError(peak_after: 3.0)

# S1 gammas: Gamma = diag(g1, g3, g5, g7) (input gains), Lambda = diag(g2, g4, g6, g8) (damping).
GAMMA_S1 = np.array([4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980])
GAMMA_DIAG = GAMMA_S1[0::2].copy()
LAMBDA_DIAG = GAMMA_S1[1::2].copy()
GAMMA_INV_DIAG = 1.0 / GAMMA_DIAG

# Circle reference (CircleTrajectory defaults; z_ratio 0.5, yaw 0, centre 0).
RADIUS = 0.3
OMEGA = 0.5
Z_RATIO = 0.5

# LQR design of the diagram header (paper §6.7).
Q_LQR = np.diag([1.2, 1.2, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0])
R_LQR = 0.15 * np.eye(4)

# Relative MAE tolerance a peer must meet against ctrlgraph / the numpy loop.
MAE_RTOL = 1e-6

_NUM = r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?"


def _strip_comments(text: str) -> str:
    return "\n".join(line.split("//", 1)[0] for line in text.splitlines())


def _matrix_after(text: str, anchor: str, rows: int, cols: int) -> np.ndarray:
    """The first bracketed matrix following the regex ``anchor`` (e.g. ``"ctrl"\\s*:\\s*Gain\\(\\s*k\\s*:``)."""
    m = re.search(anchor, text)
    if m is None:
        raise ValueError(f"pattern {anchor!r} not found in the diagram")
    start = text.index("[", m.end())
    depth, end = 0, start
    for end in range(start, len(text)):
        depth += {"[": 1, "]": -1}.get(text[end], 0)
        if depth == 0:
            break
    nums = [float(v) for v in re.findall(_NUM, text[start : end + 1])]
    if len(nums) != rows * cols:
        raise ValueError(f"{anchor!r} has {len(nums)} numbers, expected {rows}x{cols}")
    return np.array(nums).reshape(rows, cols)


def parse_diagram(path: Path = DIAGRAM) -> dict[str, np.ndarray | float]:
    """K, Ad, Bd, C and the period, read from the RON diagram with regexes (comments stripped)."""
    text = _strip_comments(path.read_text())
    period = float(re.search(r"period\s*:\s*(" + _NUM + ")", text).group(1))
    plant = text[re.search(r'"plant"\s*:\s*DiscreteStateSpace\(', text).end() :]
    # The generic-block variant (lqr_generic.ron) writes eq 4 as element-wise gains Λ (`lam`) and Γ⁻¹ (`map`).
    extra = {
        key: _matrix_after(text, rf'"{name}"\s*:\s*Gain\(\s*k\s*:', 1, 4).ravel()
        for key, name in (("lam", "lam"), ("gamma_inv", "map"))
        if re.search(rf'"{name}"\s*:\s*Gain\(', text)
    }
    return {
        **extra,
        "period": period,
        "k": _matrix_after(text, r'"ctrl"\s*:\s*Gain\(\s*k\s*:', 4, 8),
        "a": _matrix_after(plant, r"\ba\s*:", 8, 8),
        "b": _matrix_after(plant, r"\bb\s*:", 8, 4),
        "c": _matrix_after(plant, r"\bc\s*:", 8, 8),
    }


def dare_gain() -> np.ndarray:
    """K = -(R + G'PG)^-1 G'PF of the Euler error model x+ = F x + G u, x = [dq - dqd; q - qd]."""
    eye, zero = np.eye(4), np.zeros((4, 4))
    f = np.eye(8) + T * np.block([[-np.diag(LAMBDA_DIAG), zero], [eye, zero]])
    g = T * np.vstack([eye, zero])
    p = scipy.linalg.solve_discrete_are(f, g, Q_LQR, R_LQR)
    return -np.linalg.solve(R_LQR + g.T @ p @ g, g.T @ p @ f)


@dataclass(frozen=True)
class Problem:
    """The numbers of the loop, checked once; peers take them as their inputs."""

    k: np.ndarray  # 4x8 LQR gain (the diagram's, verified against the DARE)
    ad: np.ndarray  # 8x8 discrete plant matrix (the diagram's literal `a`)
    bd: np.ndarray  # 8x4 discrete input matrix (the diagram's literal `b`)
    gamma_inv: np.ndarray  # diag of Gamma^-1 (4)
    lam: np.ndarray  # diag of Lambda (4)


def load_problem(path: Path = DIAGRAM) -> Problem:
    """Parse the diagram and assert it is the loop described in this module."""
    d = parse_diagram(path)
    assert abs(d["period"] - T) < 1e-15, f"diagram period {d['period']} != {T}"
    k_dare = dare_gain()
    err = np.max(np.abs(k_dare - d["k"]))
    assert err <= 1e-9, f"diagram K differs from scipy's DARE gain by {err:.3e} (> 1e-9):\n{d['k']}\n{k_dare}"
    eye, zero = np.eye(4), np.zeros((4, 4))
    ad_model = np.eye(8) + T * np.block([[zero, eye], [zero, -np.diag(LAMBDA_DIAG)]])
    bd_model = T * np.vstack([zero, np.diag(GAMMA_DIAG)])
    assert np.max(np.abs(ad_model - d["a"])) <= 1e-12, "diagram `a` is not I + T[[0,I],[0,-Lambda]]"
    assert np.max(np.abs(bd_model - d["b"])) <= 1e-12, "diagram `b` is not T[[0],[Gamma]]"
    assert np.array_equal(d["c"], np.eye(8)), "diagram `c` is not the identity"
    if "lam" in d:
        assert np.max(np.abs(d["lam"] - LAMBDA_DIAG)) <= 1e-15, f"diagram `lam` {d['lam']} is not diag(Lambda)"
    if "gamma_inv" in d:
        err = np.max(np.abs(d["gamma_inv"] - GAMMA_INV_DIAG))
        assert err <= 1e-15, f"diagram `map` {d['gamma_inv']} is not diag(Gamma^-1) (off by {err:.1e})"
    return Problem(k=d["k"], ad=d["a"], bd=d["b"], gamma_inv=GAMMA_INV_DIAG, lam=LAMBDA_DIAG)


def reference(t: float | np.ndarray):
    """(qd, dqd, ddqd) of the S8 circle at t; t may be a scalar or an array (then shape (len(t), 4))."""
    t = np.asarray(t, dtype=float)
    s, c = np.sin(OMEGA * t), np.cos(OMEGA * t)
    r, w, zr = RADIUS, OMEGA, Z_RATIO
    zero = np.zeros_like(t)
    qd = np.stack([r * c, r * s, zr * r * s, zero], axis=-1)
    dqd = np.stack([-w * r * s, w * r * c, w * zr * r * c, zero], axis=-1)
    ddqd = np.stack([-w * w * r * c, -w * w * r * s, -w * w * zr * r * s, zero], axis=-1)
    return qd, dqd, ddqd


def wrap_angle(a):
    """Wrap to (-pi, pi] like ctrlgraph's ErrorState (the yaw error stays 0 here)."""
    return math.pi - np.mod(math.pi - a, 2.0 * math.pi)


def tick_times() -> np.ndarray:
    """t_i = i T, i = 0..N-1 (multiplied, not accumulated, as ctrlgraph does)."""
    return np.arange(N) * T


def metrics_from_series(t: np.ndarray, pos: np.ndarray, nu: np.ndarray) -> tuple[float, float, float]:
    """(MAE, peak after 3 s, max |nu|) from per-tick positions (N x 3, plant output before update) and nu."""
    t = np.asarray(t, dtype=float)
    assert t.shape == (N,), f"expected {N} ticks, got {t.shape}"
    qd, _, _ = reference(t)
    e = np.abs(np.asarray(pos)[:, :3] - qd[:, :3]).sum(axis=1)
    return float(e.mean()), float(e[t >= PEAK_AFTER].max()), float(np.max(np.abs(nu)))


def rel_diff(a: float, b: float) -> float:
    return abs(a - b) / abs(b)
