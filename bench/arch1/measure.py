"""Why Architecture 1 fails here, measured (issue 15, item 1): every table of the section of that name in
docs/architectures.md, from the CLI.

1. The reference network's error on its deployment inputs (bench/arch1/network.py).
2. The ILC oracle: the best reference offset for each controller × scenario (bench/arch1/ilc.py), indexed by
   time, and restricted to a function of the phase on the circle (what the network's inputs can represent).
3. Per controller × scenario: standalone MAE, Architecture 1 (literal networks) MAE and the ILC oracle's, with I%
   of each over the standalone (docs/model.md S9), on the 5 evaluation seeds 0..4; and how the network's
   correction compares with the oracle's.

    CTRLGRAPH=target/debug/ctrlgraph python3 bench/arch1/measure.py     # ~8 min on two cores after `cargo build`
    python3 bench/arch1/measure.py                                      # the same through `cargo run -q --`

Standard library only; the runs go to runs/arch1_measure/ and runs/arch1_ilc/.
"""

import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ilc  # noqa: E402
import network  # noqa: E402
from common import CONTROLLERS, ROOT, SCENARIOS, improvement, logs, mean, run, table  # noqa: E402

OUT = "runs/arch1_measure"


# The initial transient (the drone starts at the origin, 0.3 m from the circle) is where the oracle's offset is
# largest; the same split as the metric's `peak_after` shows what is left once it is over.
SETTLED = 3.0


def mae_after(out, summary, t0=SETTLED):
    """The metric's MAE (S9: mean over ticks of ‖q − qᵈ‖₁ in x, y, z, then over runs) over t ≥ t0 only."""
    per = []
    for L in logs(out, summary):
        e = [sum(abs(L[f"drone.pose[{a}]"][i] - L[f"traj.qd_exact[{a}]"][i]) for a in range(3))
             for i, t in enumerate(L["t"]) if t >= t0 - 1e-9]
        per.append(mean(e))
    return mean(per)


def correction_vs_oracle(c):
    """Over t ≥ SETTLED, per axis x, y: RMS of the network's seed-averaged correction c̄(t) = mean(qʳ − qᵈ) (Arch 1,
    gusts_turbulence, seeds 0..4), RMS of the oracle's δ(t), and their correlation."""
    out = f"{network.OUT}/arch1_{c}"
    s = run(f"graphs/arch1_literal/{c}.ron", out, "gusts_turbulence", probes=["ref/dnn.y"])
    runs = logs(out, s)
    with open(os.path.join(ROOT, ilc.OUT, f"{c}_gusts_turbulence", "offset.csv")) as f:
        rows = [line.split(",") for line in f.read().split("\n")[1:] if line]
    keep = [i for i, t in enumerate(runs[0]["t"]) if t >= SETTLED - 1e-9 and i < len(rows)]
    rms = lambda v: math.sqrt(mean([x * x for x in v]))  # noqa: E731
    res = []
    for a in (0, 1):
        net = [mean([L[f"ref/dnn.y[{a}]"][i] - L[f"traj.qd[{a}]"][i] for L in runs]) for i in keep]
        delta = [float(rows[i][1 + a]) for i in keep]
        mn, md = mean(net), mean(delta)
        cov = mean([(x - mn) * (y - md) for x, y in zip(net, delta)])
        sn = math.sqrt(mean([(x - mn) ** 2 for x in net]))
        sd = math.sqrt(mean([(y - md) ** 2 for y in delta]))
        res.append((rms(net), rms(delta), cov / (sn * sd)))
    return res


def max_command(out, summary, t0):
    """Largest |ν| (the `drone.cmd` signal, probed as map.nu or ctrl.nu) over t ≥ t0, over the runs."""
    m = 0.0
    for L in logs(out, summary):
        cols = [k for k in L if k.startswith(("map.nu[", "ctrl.nu["))]
        m = max([m] + [abs(L[k][i]) for k in cols for i, t in enumerate(L["t"]) if t >= t0 - 1e-9])
    return m


def commands_table():
    """max |ν| of standalone, time-indexed and phase-only oracle flights (gusts_turbulence, seeds 0..4): whole
    flight / t ≥ 3 s / t ≥ 5 s."""
    rows = []
    for c in CONTROLLERS:
        cells = [c.upper()]
        for out in (f"{OUT}/gusts_turbulence/standalone_{c}", f"{ilc.OUT}/{c}_gusts_turbulence/eval",
                    f"{ilc.OUT}/{c}_gusts_turbulence_phase/eval"):
            s = run_summary(out)
            cells.append(" / ".join(f"{max_command(out, s, t0):.3f}" for t0 in (0.0, 3.0, 5.0)))
        rows.append(cells)
    return table(["controller", "standalone", "ILC oracle", "ILC oracle, phase only"], rows)


def run_summary(out):
    """The summary.json of a finished run."""
    with open(os.path.join(ROOT, out, "summary.json")) as f:
        return json.load(f)


def main():
    print("## 1. Network error on its deployment inputs\n")
    network.main()

    print("\n## 2–3. Standalone, Architecture 1 and the ILC oracle (MAE m, I% over standalone; seeds 0..4)\n")
    rows, settled = [], []
    for sc in SCENARIOS:
        for c in CONTROLLERS:
            cells = []
            for d in (f"graphs/standalone/{c}.ron", f"graphs/arch1_literal/{c}.ron"):
                out = f"{OUT}/{sc}/{os.path.basename(os.path.dirname(d))}_{c}"
                s = run(d, out, sc, probes=["traj.qd_exact"])
                cells.append((s["metrics"]["mae_m"], mae_after(out, s)))
            learnt = []
            for periodic in (False, True):
                o = ilc.learn(c, sc, periodic=periodic, quiet=True)
                ev = f"{ilc.OUT}/{c}_{sc}{'_phase' if periodic else ''}/eval"
                cells.append((o["eval_mae_m"], mae_after(ev, run_summary(ev))))
                learnt.append(f"{o['shift']} / {o['iteration']} / {o['train_mae_m']:.4f}")
            b, b3 = cells[0]
            rows.append([sc, c.upper(), f"{b:.4f}"] + [f"{m:.4f} ({improvement(m, b):+.1f} %)" for m, _ in cells[1:]]
                        + learnt)
            settled.append([sc, c.upper(), f"{b3:.4f}"]
                           + [f"{m:.4f} ({improvement(m, b3):+.1f} %)" for _, m in cells[1:]])
            print(f"  done {sc} {c}", file=sys.stderr)
    print(table(["scenario", "controller", "standalone", "Arch 1 (literal)", "ILC oracle", "ILC oracle, phase only",
                 "oracle: shift / updates / train MAE", "phase only: shift / updates / train MAE"], rows))
    print(f"\nThe same flights, MAE over t ≥ {SETTLED:g} s only (after the initial transient)\n")
    print(table(["scenario", "controller", "standalone", "Arch 1 (literal)", "ILC oracle", "ILC oracle, phase only"],
                settled))

    print(f"\nThe network's correction vs the oracle's, gusts_turbulence, t ≥ {SETTLED:g} s: RMS of the "
          "seed-averaged correction mean(qʳ − qᵈ), RMS of δ, correlation\n")
    crow = []
    for c in CONTROLLERS:
        (nx, dx, rx), (ny, dy, ry) = correction_vs_oracle(c)
        crow.append([c.upper(), f"{nx * 1000:.1f} / {dx * 1000:.1f} mm, ρ = {rx:+.2f}",
                     f"{ny * 1000:.1f} / {dy * 1000:.1f} mm, ρ = {ry:+.2f}"])
    print(table(["controller", "x: network / oracle", "y: network / oracle"], crow))

    print("\nLargest command max |ν|, gusts_turbulence: whole flight / t ≥ 3 s / t ≥ 5 s\n")
    print(commands_table())


if __name__ == "__main__":
    main()
