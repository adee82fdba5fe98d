"""Shared fixtures: the repository root and the CLI binary the package is compared with."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def cli_path():
    p = os.environ.get("CTRLGRAPH_CLI") or str(ROOT / "target" / "debug" / "ctrlgraph")
    if not Path(p).exists():
        # A missing CLI fails the tests that compare with it (issue 35: no silent skip), unless the run says on
        # purpose that it has none.
        msg = f"the CLI is not built ({p}); build it with `cargo build -p ctrlgraph` or set CTRLGRAPH_CLI"
        if os.environ.get("CTRLGRAPH_SKIP_CLI") == "1":
            pytest.skip(msg + " (skipped on purpose: CTRLGRAPH_SKIP_CLI=1)")
        pytest.fail(msg + "; CTRLGRAPH_SKIP_CLI=1 skips these tests on purpose")
    return p


@pytest.fixture(scope="session")
def cli():
    """Runs the ctrlgraph CLI from the repository root; returns the CompletedProcess."""
    exe = cli_path()

    def call(*args, check=True):
        r = subprocess.run([exe, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=600)
        if check and r.returncode != 0:
            raise AssertionError(f"ctrlgraph {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
        return r

    return call


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    """The package resolves relative paths like the CLI: run every test from the repository root."""
    monkeypatch.chdir(ROOT)


def read_json(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)
