"""Shared helpers of the Architecture 1 measurements (docs/architectures.md, "Why Architecture 1 fails here:
measured"): run the ctrlgraph CLI, read its log-seedK.csv files and summary.json, and small statistics.

Standard library only. The CLI is `cargo run -q --` from the repository root; set CTRLGRAPH to a built binary
(e.g. CTRLGRAPH=target/debug/ctrlgraph) to skip cargo's start-up on each of the many runs.
"""

import csv
import json
import math
import os
import shlex
import subprocess
import sys

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
CONTROLLERS = ["rlqr", "lqr", "pid", "fl"]
SCENARIOS = ["gusts_turbulence", "mismatch", "latency"]
# The evaluation seeds are those of every table in docs/architectures.md (`--runs 5` from seed 0).
EVAL_SEED, EVAL_RUNS = 0, 5


def cli():
    """The command that starts the CLI, as a list."""
    env = os.environ.get("CTRLGRAPH")
    return shlex.split(env) if env else ["cargo", "run", "-q", "--"]


def run(diagram, out, scenario, seed=EVAL_SEED, runs=EVAL_RUNS, probes=(), sets=(), extra=()):
    """Runs `ctrlgraph run` (with `extra` arguments, e.g. ["--duration", "40"]) and returns its summary.json as a
    dict; stops the script on a failed run."""
    cmd = cli() + ["run", diagram, "--scenario", scenario, "--seed", str(seed), "--runs", str(runs),
                   "--out", out] + list(extra)
    for p in probes:
        cmd += ["--probe", p]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    with open(os.path.join(ROOT, out, "summary.json")) as f:
        return json.load(f)


def logs(out, summary):
    """The columns of each run's log, one dict name → list of floats per seed, in seed order."""
    seeds = [p["seed"] for p in summary["per_run"]] if summary["runs"] > 1 else [summary["seed"]]
    res = []
    for s in seeds:
        name = f"log-seed{s}.csv" if summary["runs"] > 1 else "log.csv"
        with open(os.path.join(ROOT, out, name), newline="") as f:
            rows = csv.reader(f)
            head = next(rows)
            cols = [[] for _ in head]
            for row in rows:
                for c, v in zip(cols, row):
                    c.append(float(v))
        res.append(dict(zip(head, cols)))
    return res


def mean(xs):
    return sum(xs) / len(xs)


def std(xs):
    m = mean(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs))


def moving_average(xs, w):
    """Centred moving average over `w` samples (odd), the window shrunk at the ends."""
    h = w // 2
    n = len(xs)
    pre = [0.0]
    for x in xs:
        pre.append(pre[-1] + x)
    return [(pre[min(n, i + h + 1)] - pre[max(0, i - h)]) / (min(n, i + h + 1) - max(0, i - h))
            for i in range(n)]


def improvement(mae, ref):
    """I% of docs/model.md S9: (1 − MAE/MAE_ref) × 100."""
    return (1.0 - mae / ref) * 100.0


def table(head, rows):
    """A Markdown table."""
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)
