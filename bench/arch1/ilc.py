"""Item 2 of the Architecture 1 measurement: an oracle bound on what a reference offset can give, by iterative
learning control (ILC).

For controller c and a scenario, flies graphs/arch1/c.ron with its network replaced by zero and the offset played by
the part's `offset` table (--set 'ref/dnn=Gain(k: 0.0)' --set ref.offset=FILE: the standalone controller with a
reference offset δ(t) added to qᵈ and δ'(t) to q̇ᵈ in x and y, exactly where Architecture 1's network acts) on the training seeds, and
updates the offset from the tracking error averaged over those seeds,

    δ_{k+1}(t) = MA_w( δ_k(t) − L · ē_k(t + shift) ),   ē_k = mean over training seeds of q_xy − qᵈ_xy (qd_exact),
    δ'(t)      = (δ(t + h) − δ(t − h)) / (2 h T)        (a difference over h ticks on either side, T = 0.01 s),

from δ_0 = 0, until the training MAE stops improving (at most `--iters` updates), for each shift of `--shifts`;
the offset with the best training MAE is then flown on the 5 evaluation seeds (0..4, those of every table in
docs/architectures.md; the training seeds 100..104 are distinct from them). The offset is the same for every
seed: it can learn the repeatable part of the error (the reference lag, the deterministic gusts of S10, the plant
mismatch, the latency) but not the turbulence, which changes from seed to seed.

With --phase-only each update is projected onto offsets that depend only on the point of the circle (the phase
ωt mod 2π, the same in both laps): Architecture 1's network sees that point (qᵈ, q̇ᵈ) but not the time, so such
an offset is one it can represent exactly, while the time-indexed one also knows when each gust comes.

    python3 bench/arch1/ilc.py --controller rlqr --scenario gusts_turbulence      # one cell
    python3 bench/arch1/ilc.py --controller rlqr --phase-only                     # the phase-only offset
    python3 bench/arch1/measure.py                                                # every table

Writes runs/arch1_ilc/<c>_<scenario>[_phase]/offset.csv (the learnt δ, δ') and ilc.json (the iterations).
"""

import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import EVAL_RUNS, EVAL_SEED, ROOT, logs, mean, moving_average, run  # noqa: E402

TRAIN_SEED, TRAIN_RUNS = 100, 5
OUT = "runs/arch1_ilc"
PERIOD = 0.01
# The circle of every diagram here: ω = 0.5 rad/s, so one lap is 2π/ω = 12.57 s and a flight two laps.
OMEGA = 0.5
PHASE_BINS = 1257
# Ticks of the initial transient (3 s, the metric's `peak_after`), left out of the phase-only offset's mean.
SETTLED_TICKS = 300


def phase_only(d, settled):
    """The offset made a function of the point on the circle alone: per phase ωt mod 2π (PHASE_BINS bins), a
    weighted mean over the ticks at that phase (both laps), then played at every tick of that phase.
    Architecture 1's network sees that point (qᵈ, q̇ᵈ), not the time, so such an offset is one it can represent
    exactly. The initial transient is left out of the mean (weight 0 before `settled` ticks, ramping to 1 over the
    next `settled` ticks so the mean has no step where lap 1 starts to count): it is one lap's start only, and the
    network tells it apart by the drone's state, not by the reference."""
    n = len(d)
    b = [int((OMEGA * i * PERIOD) % (2 * math.pi) / (2 * math.pi) * PHASE_BINS) % PHASE_BINS for i in range(n)]
    total, weight = [0.0] * PHASE_BINS, [0.0] * PHASE_BINS
    for i in range(n):
        w = min(1.0, max(0.0, (i - settled) / settled))
        total[b[i]] += w * d[i]
        weight[b[i]] += w
    return [total[b[i]] / weight[b[i]] if weight[b[i]] > 0 else d[i] for i in range(n)]


def write_offset(path, dx, dy, h):
    """Writes δ and its difference quotient δ' as the CSV graphs/parts/arch1_correction.ron plays (row k at tick k)."""
    n = len(dx)

    def rate(d, i):
        a, b = max(0, i - h), min(n - 1, i + h)
        return (d[b] - d[a]) / ((b - a) * PERIOD) if b > a else 0.0

    with open(path, "w") as f:
        f.write("t,dx,dy,dvx,dvy\n")
        for i in range(n):
            f.write(f"{i * PERIOD:.2f},{dx[i]!r},{dy[i]!r},{rate(dx, i)!r},{rate(dy, i)!r}\n")


def fly(c, scenario, offset, out, seed, runs):
    """Summary and logs of the oracle diagram flown with the offset file `offset` (an absolute path)."""
    s = run(f"graphs/arch1/{c}.ron", out, scenario, seed=seed, runs=runs, probes=["traj.qd_exact"],
            sets=["ref/dnn=Gain(k: 0.0)", f'ref.offset="{offset}"'])
    return s, logs(out, s)


def mean_error(runs):
    """ē(t) per axis x, y: the tracking error averaged over the runs."""
    n = len(runs[0]["t"])
    return [[mean([L[f"drone.pose[{a}]"][i] - L[f"traj.qd_exact[{a}]"][i] for L in runs]) for i in range(n)]
            for a in (0, 1)]


def learn(c, scenario, gain=0.5, shifts=(0, 10, 25), window=11, h=5, iters=10, periodic=False, quiet=False):
    """Runs the ILC for each shift; returns the record of the best offset (by training MAE) and writes it. With
    `periodic`, each update is projected onto offsets that depend on the phase on the circle only."""
    name = f"{c}_{scenario}" + ("_phase" if periodic else "")
    folder = os.path.join(ROOT, OUT, name)
    os.makedirs(folder, exist_ok=True)
    trial = os.path.join(folder, "trial.csv")
    out = f"{OUT}/{name}/flights"
    history, best = [], None
    for shift in shifts:
        delta = None
        prev = None
        for k in range(iters + 1):
            if delta is None:
                # δ_0 = 0 (one row, held): the standalone controller.
                write_offset(trial, [0.0], [0.0], h)
            else:
                write_offset(trial, delta[0], delta[1], h)
            s, runs = fly(c, scenario, trial, out, TRAIN_SEED, TRAIN_RUNS)
            mae = s["metrics"]["mae_m"]
            history.append({"shift": shift, "iteration": k, "train_mae_m": mae})
            if not quiet:
                print(f"  {c} {scenario} shift {shift:2d} it {k:2d}: train MAE {mae:.4f} m", file=sys.stderr)
            if best is None or mae < best["train_mae_m"]:
                with open(trial) as f:
                    text = f.read()
                best = {"shift": shift, "iteration": k, "train_mae_m": mae, "csv": text}
            if prev is not None and mae >= prev:
                break
            prev = mae
            e = mean_error(runs)
            n = len(e[0])
            if delta is None:
                delta = [[0.0] * n, [0.0] * n]
            delta = [[delta[a][i] - gain * e[a][min(n - 1, i + shift)] for i in range(n)] for a in (0, 1)]
            if periodic:
                delta = [phase_only(d, SETTLED_TICKS) for d in delta]
            delta = [moving_average(d, window) for d in delta]
    path = os.path.join(folder, "offset.csv")
    with open(path, "w") as f:
        f.write(best.pop("csv"))
    os.remove(trial)
    s, _ = fly(c, scenario, path, f"{OUT}/{name}/eval", EVAL_SEED, EVAL_RUNS)
    best.update({"eval_mae_m": s["metrics"]["mae_m"], "eval_peak_m": s["metrics"]["peak_m"], "gain": gain,
                 "window": window, "h": h, "phase_only": periodic,
                 "train_seeds": [TRAIN_SEED, TRAIN_SEED + TRAIN_RUNS - 1], "offset": os.path.relpath(path, ROOT),
                 "history": history})
    with open(os.path.join(folder, "ilc.json"), "w") as f:
        json.dump(best, f, indent=2)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", required=True, choices=["rlqr", "lqr", "pid", "fl"])
    ap.add_argument("--scenario", default="gusts_turbulence")
    ap.add_argument("--gain", type=float, default=0.5, help="learning gain L")
    ap.add_argument("--shifts", default="0,10,25", help="look-ahead shifts in ticks, comma-separated")
    ap.add_argument("--window", type=int, default=11, help="moving-average window in ticks (odd)")
    ap.add_argument("--iters", type=int, default=10, help="at most this many updates per shift")
    ap.add_argument("--phase-only", action="store_true",
                    help="offset a function of the phase on the circle only (what the network can represent)")
    a = ap.parse_args()
    r = learn(a.controller, a.scenario, a.gain, [int(x) for x in a.shifts.split(",")], a.window, iters=a.iters,
              periodic=a.phase_only)
    print(f"{a.controller} {a.scenario}: best shift {r['shift']} after {r['iteration']} updates, "
          f"train MAE {r['train_mae_m']:.4f} m, evaluation MAE {r['eval_mae_m']:.4f} m → {r['offset']}")


if __name__ == "__main__":
    main()
