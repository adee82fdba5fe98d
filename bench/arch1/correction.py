"""Architecture 1 as a learnt correction: every table of docs/architectures.md, "Architecture 1 as a learnt
correction", and a check of the issue's targets.

Flies, on the evaluation seeds 0..4 (`--runs 5`; the correction networks were trained on seeds 100..104):

1. the S8 circle in gusts_turbulence, mismatch and latency: standalone, Architecture 1 with the literal network
   (graphs/arch1_literal/), with the correction network (graphs/arch1/), Architecture 2 with the trained DNN
   (graphs/arch2/<c>_dnn.ron) and Architecture 1+2 (graphs/arch12/);
2. the same on a figure-eight none of the networks saw (--set 'traj=Lissajous(…)', 0.6 m half-width, 0.3 rad/s,
   two laps);
3. calm air (nominal), on the circle and on that figure-eight;
4. the ablation: literal network vs correction network vs the ILC oracle (from runs/arch1_ilc/*/ilc.json when
   bench/arch1/measure.py has been run), with training time and test error from graphs/models/manifest.json.

    CTRLGRAPH=target/debug/ctrlgraph python3 bench/arch1/correction.py            # every table (~2 min)
    CTRLGRAPH=target/debug/ctrlgraph python3 bench/arch1/correction.py --check    # also: exit 1 if a target fails
    # 5. what each choice of the training set buys: Architecture 1 with networks trained otherwise, e.g.
    cargo run -p ctrlgraph-train -- correction --controller all --fixed-gusts --out runs/ablation/fixed \
        --data runs/ablation/fixed/data --no-meta
    CTRLGRAPH=target/debug/ctrlgraph python3 bench/arch1/correction.py --variant "gusts fixed=runs/ablation/fixed"

Standard library only; runs go to runs/arch1_correction/.
"""

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import CONTROLLERS, ROOT, SCENARIOS, improvement, run, table  # noqa: E402

OUT = "runs/arch1_correction"
# A figure-eight of another size and speed than the training one (0.4 m, 0.4 rad/s): 0.6 m, 0.3 rad/s, two laps.
EIGHT_SET = "traj=Lissajous(amplitude: [0.6, 0.3, 0.0], omega: [0.3, 0.6, 0.0])"
EIGHT_DURATION = "41.89"
ARCHS = [("standalone", "standalone/{c}.ron"), ("literal", "arch1_literal/{c}.ron"), ("arch1", "arch1/{c}.ron"),
         ("arch2", "arch2/{c}_dnn.ron"), ("arch12", "arch12/{c}.ron")]


def fly(arch, c, scenario, path):
    """MAE and peak (m) of one architecture, controller, world and path ("circle" or "eight")."""
    diagram = "graphs/" + dict(ARCHS)[arch].format(c=c)
    out = f"{OUT}/{path}/{scenario}/{arch}_{c}"
    if path == "eight":
        s = run(diagram, out, scenario, sets=[EIGHT_SET], extra=["--duration", EIGHT_DURATION])
    else:
        s = run(diagram, out, scenario)
    return s["metrics"]["mae_m"], s["metrics"]["peak_m"]


def cell(mae, base):
    return f"{mae:.4f} ({improvement(mae, base):+.1f} %)"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 when a target of the issue is not met")
    ap.add_argument("--variant", action="append", default=[], metavar="LABEL=DIR",
                    help="also fly Architecture 1 with the arch1c_<c>.onnx of DIR (an ablation); repeatable")
    a = ap.parse_args()
    failed = []
    results = {}
    for path in ("circle", "eight"):
        for sc in SCENARIOS + ["nominal"]:
            for c in CONTROLLERS:
                for arch, _ in ARCHS:
                    results[(path, sc, c, arch)] = fly(arch, c, sc, path)

    def mae(path, sc, c, arch):
        return results[(path, sc, c, arch)][0]

    for path, title in (("circle", "the S8 circle (the paper's path)"),
                        ("eight", "a figure-eight no network saw (0.6 m, 0.3 rad/s)")):
        print(f"\n### {title}: MAE (m) and I% over the standalone controller, seeds 0..4\n")
        rows = []
        for sc in SCENARIOS + ["nominal"]:
            for c in CONTROLLERS:
                b = mae(path, sc, c, "standalone")
                rows.append([f"`{sc}`", c.upper(), f"{b:.4f}"]
                            + [cell(mae(path, sc, c, arch), b) for arch, _ in ARCHS[1:]]
                            + [f"{improvement(mae(path, sc, c, 'arch12'), mae(path, sc, c, 'arch2')):+.1f} %"])
        print(table(["world", "controller", "standalone", "Arch 1, literal network", "Arch 1, correction network",
                     "Arch 2 (trained DNN)", "Arch 1+2", "Arch 1+2 over Arch 2"], rows))

    # The targets (circle: the three windy worlds; figure-eight: gusts_turbulence).
    for sc in SCENARIOS:
        for c in CONTROLLERS:
            b, a1 = mae("circle", sc, c, "standalone"), mae("circle", sc, c, "arch1")
            a2, a12 = mae("circle", sc, c, "arch2"), mae("circle", sc, c, "arch12")
            if improvement(a1, b) < -1.0:
                failed.append(f"circle {sc} {c}: Architecture 1 {improvement(a1, b):+.1f} % (< -1 %)")
            if (c == "pid" or sc == "mismatch") and not a1 < b:
                failed.append(f"circle {sc} {c}: Architecture 1 does not improve")
            if improvement(a12, b) < improvement(a2, b) - 1.0:
                failed.append(f"circle {sc} {c}: Architecture 1+2 {improvement(a12, b):+.1f} % below Architecture 2 "
                              f"{improvement(a2, b):+.1f} % minus 1 point")
            if (c == "pid" or sc == "mismatch") and not a12 < min(a1, a2):
                failed.append(f"circle {sc} {c}: Architecture 1+2 is not better than both parts")
    for c in CONTROLLERS:
        b, a1 = mae("eight", "gusts_turbulence", c, "standalone"), mae("eight", "gusts_turbulence", c, "arch1")
        if improvement(a1, b) < -2.0:
            failed.append(f"figure-eight gusts_turbulence {c}: Architecture 1 {improvement(a1, b):+.1f} % (< -2 %)")

    print("\n### Ablation, the circle: literal vs correction network vs the ILC oracle (MAE m, I%)\n")
    manifest = json.load(open(os.path.join(ROOT, "graphs/models/manifest.json")))["models"]
    rows = []
    for sc in SCENARIOS:
        for c in CONTROLLERS:
            b = mae("circle", sc, c, "standalone")
            oracle = []
            for suffix in ("", "_phase"):
                p = os.path.join(ROOT, "runs/arch1_ilc", f"{c}_{sc}{suffix}", "ilc.json")
                oracle.append(cell(json.load(open(p))["eval_mae_m"], b) if os.path.exists(p) else "(run measure.py)")
            lit, cor = manifest[f"arch1_{c}"], manifest[f"arch1c_{c}"]
            rows.append([f"`{sc}`", c.upper(), f"{b:.4f}", cell(mae("circle", sc, c, "literal"), b),
                         cell(mae("circle", sc, c, "arch1"), b)] + oracle
                        + [f"{sum(lit['seconds'].values()):.0f} s / {sum(cor['seconds'].values()):.0f} s",
                           f"{lit['final']['test']['mae']:.4f} / {cor['final']['test']['mae']:.4f}"])
    print(table(["world", "controller", "standalone", "literal network", "correction network",
                 "ILC oracle (per tick)", "ILC oracle (per lap)", "data + training time: literal / correction",
                 "network test MAE: literal / correction"], rows))

    if a.variant:
        print("\n### What each choice buys: Architecture 1 with networks trained otherwise (I% over standalone)\n")
        rows = []
        variants = [("shipped", None)] + [tuple(v.split("=", 1)) for v in a.variant]
        for label, folder in variants:
            for c in CONTROLLERS:
                cells = []
                for path, sc in [("circle", s) for s in SCENARIOS + ["nominal"]] + [("eight", "gusts_turbulence")]:
                    b = mae(path, sc, c, "standalone")
                    if folder is None:
                        m = mae(path, sc, c, "arch1")
                    else:
                        model = os.path.abspath(os.path.join(ROOT, folder, f"arch1c_{c}.onnx"))
                        out = f"{OUT}/variant/{label}/{path}/{sc}/{c}"
                        sets = [f'ref.model="{model}"'] + ([EIGHT_SET] if path == "eight" else [])
                        extra = ["--duration", EIGHT_DURATION] if path == "eight" else []
                        m = run(f"graphs/arch1/{c}.ron", out, sc, sets=sets, extra=extra)["metrics"]["mae_m"]
                    cells.append(f"{improvement(m, b):+.1f} %")
                rows.append([label, c.upper()] + cells)
        print(table(["training set", "controller"] + [f"circle, `{s}`" for s in SCENARIOS + ["nominal"]]
                    + ["figure-eight, `gusts_turbulence`"], rows))

    print("\n### Targets\n")
    if failed:
        print("Not met:\n" + "\n".join(f"* {f}" for f in failed))
    else:
        print("Every target is met.")
    if a.check and failed:
        sys.exit(1)


if __name__ == "__main__":
    main()
