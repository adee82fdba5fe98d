#!/usr/bin/env python3
"""Independent reader check of `ctrlgraph linearize --format mat`: SciPy's loadmat reads the MAT-file and finds
the same matrices, bit for bit, as the JSON form of the same model (docs/analysis.md). Run by .ci/run:

    python tests/analysis/check_mat.py --ctrlgraph target/debug/ctrlgraph
"""
import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
import scipy.io

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASES = [
    ["graphs/analysis/pendulum.ron", "--input", "torque.u", "--output", "theta.y"],
    ["graphs/analysis/margins_loop.ron", "--input", "plant.u", "--output", "plant.y", "--open"],
    ["graphs/analysis/lqr_loop.ron", "--output", "ctrl.u"],
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ctrlgraph", default=str(ROOT / "target/debug/ctrlgraph"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            mat = pathlib.Path(tmp) / "model.mat"
            cmd = [args.ctrlgraph, "linearize", *case]
            subprocess.run(cmd + ["--format", "mat", "--out", str(mat)], check=True, cwd=ROOT,
                           stderr=subprocess.DEVNULL, timeout=120)
            js = json.loads(subprocess.run(cmd + ["--format", "json"], check=True, cwd=ROOT, capture_output=True,
                                           text=True, timeout=120).stdout)
            m = scipy.io.loadmat(mat)
            for key, name in [("a", "A"), ("b", "B"), ("c", "C"), ("d", "D")]:
                want = np.array(js[key], dtype=float).reshape(m[name].shape)
                if not np.array_equal(m[name], want):
                    sys.exit(f"{case[0]}: {name} in the MAT-file differs from the JSON model:\n{m[name]}\n{want}")
            for key in ["dt", "t"]:
                if m[key][0, 0] != js[key]:
                    sys.exit(f"{case[0]}: {key} = {m[key][0, 0]} in the MAT-file, {js[key]} in the JSON model")
            for key in ["x0", "u0", "y0"]:
                if not np.array_equal(m[key].ravel(), np.array(js[key], dtype=float)):
                    sys.exit(f"{case[0]}: {key} differs")
            print(f"{case[0]}: MAT-file = JSON model ({m['A'].shape[0]} states, {m['B'].shape[1]} inputs, "
                  f"{m['C'].shape[0]} outputs)")


if __name__ == "__main__":
    main()
