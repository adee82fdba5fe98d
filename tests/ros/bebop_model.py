"""The simulated Parrot Bebop 2 of the control spec, shared by the ROS 1 node (tests/ros/sim_bebop.py) and the
ROS 2 stand-in (tests/ros2/standin.py): the S1 plant and its RK4 step, and the S10 wind, each written to follow
blocks/src/quad/model.rs and blocks/src/quad/world.rs line by line (see sim_bebop.py's docstring for the model).

No ROS import here, so any Python 3 can load it.
"""

import json
import math
import random

# ---------------------------------------------------------------------------------------------------------------
# Model constants: blocks/src/quad/model.rs
# ---------------------------------------------------------------------------------------------------------------

# model.rs:25-27 GAMMA (seed §6.1, S1). Odd entries (g1, g3, g5, g7) = command gains, even = damping; g8 < 0 kept.
GAMMA = (4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980)
MASS = 0.5  # model.rs:29
IZ = 0.0078  # model.rs:31
# model.rs:71-76 GUSTS_S10: (t_k [s], tau_k [s], A_k [N], beta_k [deg])
GUSTS_S10 = (
    (4.0, 2.0, 0.12, 90.0),
    (8.5, 1.5, 0.10, 0.0),
    (13.0, 3.0, 0.15, 90.0),
    (19.0, 2.0, 0.12, 90.0),
)
SIGMA_W = 0.015  # model.rs:78 (the node's default is 0 = off; --sigma-w or the gust file turns it on)
TAU_W = 0.5  # model.rs:80
TURB_DT = 0.001  # model.rs:82


def clip_cmd(nu):
    """model.rs:269-271 clip_cmd, plus: a non-finite entry becomes 0 (Rust's clamp would keep NaN)."""
    return tuple(min(1.0, max(-1.0, v)) if math.isfinite(v) else 0.0 for v in nu)


def plant_accel(q, dq, nu, d, gamma, xi):
    """model.rs:293-295 plant_accel: q'' = Gamma(psi) nu - D(psi) q' + Xi d, with psi = q[3].

    Gamma(psi) nu = R(psi) [g1 nu0, g3 nu1, g5 nu2, g7 nu3]             (model.rs:118-120, rot at 106-114)
    D(psi) q'     = R(psi) diag(g2, g4, g6, g8) R(psi)^T q'             (model.rs:131-134)
    Xi d          = [d0/m, d1/m, d2/m, d3/Iz] (component-wise, xi = 1/.)  (model.rs:138-140)
    """
    s, c = math.sin(q[3]), math.cos(q[3])
    # Gamma(psi) nu
    a0, a1 = gamma[0] * nu[0], gamma[2] * nu[1]
    gx = c * a0 - s * a1
    gy = s * a0 + c * a1
    gz = gamma[4] * nu[2]
    gp = gamma[6] * nu[3]
    # D(psi) q' = R diag(g2, g4, g6, g8) R^T q'
    b0 = c * dq[0] + s * dq[1]
    b1 = -s * dq[0] + c * dq[1]
    e0, e1 = gamma[1] * b0, gamma[3] * b1
    dx = c * e0 - s * e1
    dy = s * e0 + c * e1
    dz = gamma[5] * dq[2]
    dp = gamma[7] * dq[3]
    return (
        gx - dx + xi[0] * d[0],
        gy - dy + xi[1] * d[1],
        gz - dz + xi[2] * d[2],
        gp - dp + xi[3] * d[3],
    )


def _axpy(x, a, y):
    """x + a*y for 4-tuples."""
    return (x[0] + a * y[0], x[1] + a * y[1], x[2] + a * y[2], x[3] + a * y[3])


def rk4_step(q, dq, nu, t, h, gamma, xi, d):
    """model.rs:300-325 rk4_step: classical RK4 over h from t, nu held, d(tau) at t, t+h/2, t+h/2, t+h."""
    h2 = 0.5 * h
    k1q = dq
    k1v = plant_accel(q, dq, nu, d(t), gamma, xi)
    q2 = _axpy(q, h2, k1q)
    k2q = _axpy(dq, h2, k1v)
    k2v = plant_accel(q2, k2q, nu, d(t + h2), gamma, xi)
    q3 = _axpy(q, h2, k2q)
    k3q = _axpy(dq, h2, k2v)
    k3v = plant_accel(q3, k3q, nu, d(t + h2), gamma, xi)
    q4 = _axpy(q, h, k3q)
    k4q = _axpy(dq, h, k3v)
    k4v = plant_accel(q4, k4q, nu, d(t + h), gamma, xi)
    h6 = h / 6.0
    qn = tuple(q[j] + (k1q[j] + k2q[j] * 2.0 + k3q[j] * 2.0 + k4q[j]) * h6 for j in range(4))
    dqn = tuple(dq[j] + (k1v[j] + k2v[j] * 2.0 + k3v[j] * 2.0 + k4v[j]) * h6 for j in range(4))
    return qn, dqn


# ---------------------------------------------------------------------------------------------------------------
# Wind: blocks/src/quad/world.rs (S10)
# ---------------------------------------------------------------------------------------------------------------


class Gust(object):
    """One 1 - cos gust. `peak` is the 4-vector [Fx, Fy, Fz, tau_psi] reached at mid-gust.

    The Rust form (world.rs Gust: t0, tau, amp, beta_deg) has peak = amp * [cos b, sin b, 0, 0].
    """

    __slots__ = ("t0", "tau", "peak")

    def __init__(self, t0, tau, peak):
        self.t0 = float(t0)
        self.tau = float(tau)
        self.peak = tuple(float(v) for v in peak)

    def shape(self, t):
        """world.rs:44-50 gust_shape divided by A: 1/2 (1 - cos(2 pi (t - t0)/tau)) on [t0, t0 + tau], else 0."""
        if self.t0 <= t <= self.t0 + self.tau and self.tau > 0.0:
            return 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - self.t0) / self.tau))
        return 0.0


_GUST_KEYS_RUST = {"t0", "tau", "amp", "beta_deg"}
_GUST_KEYS_VEC = {"t0", "duration", "peak"}
_WIND_KEYS = {"gusts", "sigma_w", "tau_w", "amplitude_scale", "seed"}


def parse_gust(obj, scale):
    if not isinstance(obj, dict):
        raise ValueError("a gust must be a JSON object, got %r" % (obj,))
    keys = set(obj)
    if keys == _GUST_KEYS_RUST:
        # world.rs:160-166 Wind::new: amp *= amplitude_scale, direction pre-resolved to (cos b, sin b).
        amp = float(obj["amp"]) * scale
        b = math.radians(float(obj["beta_deg"]))
        return Gust(obj["t0"], obj["tau"], (amp * math.cos(b), amp * math.sin(b), 0.0, 0.0))
    if keys == _GUST_KEYS_VEC:
        peak = obj["peak"]
        if not isinstance(peak, list) or len(peak) != 4:
            raise ValueError("gust 'peak' must be a list of 4 numbers [Fx, Fy, Fz, tau_psi]")
        return Gust(obj["t0"], obj["duration"], [float(v) * scale for v in peak])
    raise ValueError(
        "gust keys must be exactly %s or %s, got %s" % (sorted(_GUST_KEYS_RUST), sorted(_GUST_KEYS_VEC), sorted(keys))
    )


def load_wind(spec):
    """Returns (gusts, sigma_w or None, tau_w or None, seed or None) from --gusts.

    spec: "s10" / "default" (the S10 table, model.rs:71-76), or a JSON file holding either a list of gusts or an
    object {"gusts": [...], "sigma_w": .., "tau_w": .., "amplitude_scale": .., "seed": ..} (the names of the Rust
    WindConfig; every key optional, unknown keys rejected).
    """
    if spec in ("s10", "default"):
        return [parse_gust({"t0": a, "tau": b, "amp": c, "beta_deg": d}, 1.0) for a, b, c, d in GUSTS_S10], None, None, None
    with open(spec) as f:
        data = json.load(f)
    sigma = tau = seed = None
    scale = 1.0
    if isinstance(data, dict):
        unknown = set(data) - _WIND_KEYS
        if unknown:
            raise ValueError("unknown wind keys %s (allowed: %s)" % (sorted(unknown), sorted(_WIND_KEYS)))
        scale = float(data.get("amplitude_scale", 1.0))
        sigma = data.get("sigma_w")
        tau = data.get("tau_w")
        seed = data.get("seed")
        raw = data.get("gusts", [])
    elif isinstance(data, list):
        raw = data
    else:
        raise ValueError("gust file must hold a JSON list or object")
    return [parse_gust(g, scale) for g in raw], sigma, tau, seed


class Turbulence(object):
    """world.rs:88-143: per-axis (x, y) first-order Gauss-Markov on the 1 ms grid, held between grid points.

    w_{k+1} = a w_k + sigma sqrt(1 - a^2) n_k, a = exp(-delta/tau_w), w_0 ~ N(0, sigma^2). Python's random, so not
    bit-identical to the Rust ChaCha8 stream (the spec's cross-checks are gusts-only anyway).
    """

    def __init__(self, sigma, tau, seed):
        self.rng = random.Random(seed)
        self.sigma = sigma
        self.a = math.exp(-TURB_DT / tau) if tau > 0.0 else 0.0
        self.b = sigma * math.sqrt(1.0 - self.a * self.a)
        self.k = 0
        self.w = [0.0, 0.0]
        if sigma > 0.0:
            self.w = [sigma * self.rng.gauss(0.0, 1.0), sigma * self.rng.gauss(0.0, 1.0)]

    @staticmethod
    def index(t):
        """world.rs:121-128 Turbulence::index."""
        k = math.floor(t / TURB_DT + 1e-6)
        return int(k) if k > 0.0 else 0

    def advance_to(self, t):
        if self.sigma <= 0.0:
            return
        target = self.index(t)
        while self.k < target:
            nx = self.rng.gauss(0.0, 1.0)
            ny = self.rng.gauss(0.0, 1.0)
            self.w[0] = self.a * self.w[0] + self.b * nx
            self.w[1] = self.a * self.w[1] + self.b * ny
            self.k += 1


class Wind(object):
    """world.rs:148-210 Wind: d(t) = sum_k g_k(t) peak_k + [w_x, w_y, 0, 0]."""

    def __init__(self, gusts, sigma_w, tau_w, seed):
        self.gusts = list(gusts)
        self.sigma_w, self.tau_w, self.seed = sigma_w, tau_w, seed
        self.reset()

    def reset(self):
        self.turb = Turbulence(self.sigma_w, self.tau_w, self.seed)

    def gust_force(self, t):
        d = [0.0, 0.0, 0.0, 0.0]
        for g in self.gusts:
            m = g.shape(t)
            if m != 0.0:
                for j in range(4):
                    d[j] += m * g.peak[j]
        return d

    def force(self, t):
        """Force at wind time t, advancing the turbulence (t must not decrease between resets)."""
        self.turb.advance_to(t)
        d = self.gust_force(t)
        d[0] += self.turb.w[0]
        d[1] += self.turb.w[1]
        return tuple(d)
