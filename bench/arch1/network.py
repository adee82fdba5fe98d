"""Item 1 of the Architecture 1 measurement: the reference network's error on its deployment inputs.

For each controller c, flies graphs/arch1_literal/c.ron (scenario gusts_turbulence, the 5 evaluation seeds) with probes on
the network's output `ref/dnn.y` = [qʳ_x, qʳ_y, q̇ʳ_x, q̇ʳ_y] and on the desired reference `traj.qd`, `traj.dqd`, and
reports per axis the bias (mean of output − desired) and noise (std of output − desired) over all ticks of all
seeds, with the tick-to-tick part of the noise (std of what a 0.25 s moving average removes).

It also measures the input gap the network is given: at deployment the last four inputs are the desired state
q̄ᵈ_i, so the gap to the first four, |q̄ᵈ_i − q̄_i|, is the tracking error; in training (docs/training.md) they were
the next tick's measured state q̄_{i+1}, so the gap was one tick of motion, |q̄_{i+1} − q̄_i|, measured here on the
standalone flights of the same seeds.

    python3 bench/arch1/network.py            # prints two Markdown tables
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import CONTROLLERS, logs, mean, moving_average, run, std, table  # noqa: E402

SCENARIO = "gusts_turbulence"
AXES = [("x", "ref/dnn.y[0]", "traj.qd[0]"), ("y", "ref/dnn.y[1]", "traj.qd[1]"),
        ("ẋ", "ref/dnn.y[2]", "traj.dqd[0]"), ("ẏ", "ref/dnn.y[3]", "traj.dqd[1]")]
OUT = "runs/arch1_measure"


def network_error(c):
    """Per axis (bias, std, tick-to-tick std) of the network's output − desired, and the mean deployment gaps."""
    out = f"{OUT}/arch1_{c}"
    s = run(f"graphs/arch1_literal/{c}.ron", out, SCENARIO, probes=["ref/dnn.y", "traj.dqd", "drone.vel"])
    runs = logs(out, s)
    res = {}
    for name, y, d in AXES:
        err, fast = [], []
        for L in runs:
            e = [a - b for a, b in zip(L[y], L[d])]
            err += e
            fast += [a - b for a, b in zip(e, moving_average(e, 25))]
        res[name] = (mean(err), std(err), std(fast))
    gap_q = mean([math.hypot(L["traj.qd[0]"][i] - L["drone.pose[0]"][i], L["traj.qd[1]"][i] - L["drone.pose[1]"][i])
                  for L in runs for i in range(len(L["t"]))])
    gap_v = mean([math.hypot(L["traj.dqd[0]"][i] - L["drone.vel[0]"][i], L["traj.dqd[1]"][i] - L["drone.vel[1]"][i])
                  for L in runs for i in range(len(L["t"]))])
    return res, gap_q, gap_v, s["metrics"]["mae_m"]


def training_gap(c):
    """Mean one-tick gaps |q_{i+1} − q_i|, |q̇_{i+1} − q̇_i| of the standalone flights (the training inputs' gap)."""
    out = f"{OUT}/standalone_{c}"
    s = run(f"graphs/standalone/{c}.ron", out, SCENARIO, probes=["drone.vel"])
    gq, gv = [], []
    for L in logs(out, s):
        for i in range(len(L["t"]) - 1):
            gq.append(math.hypot(L["drone.pose[0]"][i + 1] - L["drone.pose[0]"][i],
                                 L["drone.pose[1]"][i + 1] - L["drone.pose[1]"][i]))
            gv.append(math.hypot(L["drone.vel[0]"][i + 1] - L["drone.vel[0]"][i],
                                 L["drone.vel[1]"][i + 1] - L["drone.vel[1]"][i]))
    return mean(gq), mean(gv), s["metrics"]["mae_m"]


def main():
    rows, gaps = [], []
    for c in CONTROLLERS:
        res, gq, gv, mae = network_error(c)
        tq, tv, mae0 = training_gap(c)
        cells = [c.upper()]
        for name, _, _ in AXES:
            b, sd, fast = res[name]
            cells.append(f"{b:+.4f} / {sd:.4f} / {fast:.4f}")
        rows.append(cells)
        gaps.append([c.upper(), f"{tq * 1000:.2f} mm", f"{gq * 1000:.1f} mm ({gq / tq:.0f}×)",
                     f"{tv * 1000:.2f} mm/s", f"{gv * 1000:.1f} mm/s ({gv / tv:.0f}×)"])
    print(f"Network output − desired reference, {SCENARIO}, seeds 0..4: bias / std / tick-to-tick std "
          "(m for x, y; m/s for ẋ, ẏ)\n")
    print(table(["controller"] + [a for a, _, _ in AXES], rows))
    print("\nInput gap of the network: training (one tick of motion) vs deployment (the tracking error)\n")
    print(table(["controller", "‖q_{i+1} − q_i‖ training", "‖qᵈ_i − q_i‖ deployment",
                 "‖q̇_{i+1} − q̇_i‖ training", "‖q̇ᵈ_i − q̇_i‖ deployment"], gaps))


if __name__ == "__main__":
    main()
