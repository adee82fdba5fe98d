"""Speed of the Python package against the CLI (docs/performance.md, "Python"):

    python bench/python/speed.py [--ctrlgraph target/release/ctrlgraph] [--diagram graphs/standalone/rlqr.ron]

* Sim.run(6000) per tick vs `ctrlgraph bench --ticks 6000` "episode" per tick (both: the whole episode timed as
  one, recording off, simulated world included), median of `--repeats` fresh simulations;
* the overhead of one Sim.step() call: (6000 step() calls − Sim.run(6000)) / 6000.

Compare like with like: the extension and the CLI built with the same profile.
"""

import argparse
import json
import statistics
import subprocess
import time

import ctrlgraph

ap = argparse.ArgumentParser()
ap.add_argument("--ctrlgraph", default="target/debug/ctrlgraph")
ap.add_argument("--diagram", default="graphs/standalone/rlqr.ron")
ap.add_argument("--scenario", default="gusts_turbulence")
ap.add_argument("--ticks", type=int, default=6000)
ap.add_argument("--repeats", type=int, default=20)
a = ap.parse_args()

cli = json.loads(
    subprocess.run(
        [a.ctrlgraph, "bench", a.diagram, "--scenario", a.scenario, "--ticks", str(a.ticks),
         "--repeats", str(a.repeats), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
)
d = ctrlgraph.load(a.diagram)
run_us, step_us = [], []
for _ in range(a.repeats):
    s = d.sim(scenario=a.scenario)
    t0 = time.perf_counter()
    s.run(a.ticks)
    run_us.append((time.perf_counter() - t0) / a.ticks * 1e6)
    s = d.sim(scenario=a.scenario)
    step = s.step
    t0 = time.perf_counter()
    for _ in range(a.ticks):
        step()
    step_us.append((time.perf_counter() - t0) / a.ticks * 1e6)
run_med, step_med = statistics.median(run_us), statistics.median(step_us)
bench_med = cli["episode_us_per_tick"]["median"]
print(f"{a.diagram} [{a.scenario}], {a.ticks} ticks × {a.repeats}")
print(f"ctrlgraph bench episode: {bench_med:.3f} µs/tick (median)")
print(f"Sim.run({a.ticks}):        {run_med:.3f} µs/tick (median), {100 * (run_med / bench_med - 1):+.1f} % vs bench")
print(f"Sim.step() loop:         {step_med:.3f} µs/tick (median)")
print(f"Sim.step() overhead:     {step_med - run_med:.3f} µs per call")
