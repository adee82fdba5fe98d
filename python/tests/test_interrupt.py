"""Ctrl-C during a long call: KeyboardInterrupt within 100 ms, nothing half-written."""

import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT

CHILD = r"""
import sys, time, ctrlgraph
what, out = sys.argv[1], sys.argv[2]
print("ready", flush=True)
try:
    if what == "run":
        ctrlgraph.run("graphs/standalone/rlqr.ron", duration=1e6, out=out)
    elif what == "sim":
        ctrlgraph.load("graphs/standalone/rlqr.ron").sim().run(10**9)
    elif what == "trace":
        ctrlgraph.load("graphs/standalone/rlqr.ron").sim().trace(["drone.pose"], 10**8)
    elif what == "sweep":
        ctrlgraph.sweep("graphs/experiments/rlqr_sweep.ron", threads=2, out=out)
    print("finished", flush=True)
except KeyboardInterrupt:
    print(f"interrupted {time.monotonic()!r}", flush=True)
    sys.exit(130)
"""


@pytest.mark.parametrize("what", ["run", "sim", "trace", "sweep"])
def test_ctrl_c_raises_keyboard_interrupt_within_100_ms(tmp_path, what):
    out = tmp_path / "out"
    p = subprocess.Popen(
        [sys.executable, "-c", CHILD, what, str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(0.5)  # inside the long call (the sweep takes ~4 s, the others far longer)
        assert p.poll() is None, p.stderr.read()
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, (stdout, stderr)
    line = stdout.strip().splitlines()[-1]
    assert line.startswith("interrupted"), (stdout, stderr)
    latency = float(line.split()[1]) - sent
    print(f"{what}: KeyboardInterrupt {latency * 1e3:.1f} ms after SIGINT")
    assert latency < 0.1, f"{what}: {latency * 1e3:.0f} ms"
    if what == "run":
        assert not (out / "summary.json").exists(), "an interrupted run writes no summary"
    if what == "sweep":
        assert not (out / "sweep.json").exists() and not (out / "results.csv").exists()
