"""sweep, reproduce, blocks, nn_info: the CLI's results."""

import json
import os

import pytest

import ctrlgraph
from conftest import read_json

SWEEP = "graphs/experiments/rlqr_sweep.ron"


def test_sweep_shard_equals_the_cli(cli, tmp_path):
    cli("sweep", SWEEP, "--shard", "3/16", "--threads", 2, "--out", tmp_path / "cli")
    expected = (tmp_path / "cli" / "results.csv").read_text()
    one = ctrlgraph.sweep(SWEEP, shard=(3, 16), threads=1)
    two = ctrlgraph.sweep(SWEEP, shard=(3, 16), threads=2, out=tmp_path / "py")
    assert one.csv == expected and two.csv == expected
    assert one.jobs == 144 and one.jobs_run == 9 == len(one.rows)
    assert [r["job"] for r in one.rows] == [float(j) for j in range(3, 144, 16)]
    assert one.meta == read_json(tmp_path / "cli" / "sweep.json")
    assert two.out == str(tmp_path / "py") and (tmp_path / "py" / "results.csv").read_text() == expected
    assert all(r["mae_m"] > 0 for r in one.rows)


def test_bad_sweep_file_is_a_diagram_error(tmp_path):
    p = tmp_path / "s.ron"
    p.write_text('Sweep(name: "x", diagram: "nope.ron", scenarios: ["gusts"], bogus: 1)')
    with pytest.raises(ctrlgraph.DiagramError):
        ctrlgraph.sweep(p)


def test_blocks_is_the_catalog(cli):
    cat = {b["name"]: b for b in ctrlgraph.blocks()}
    listed = [l.split()[0] for l in cli("blocks").stdout.splitlines() if l and not l.startswith((" ", "`"))]
    assert sorted(n for n, b in cat.items() if b["family"] != "python") == sorted(listed)
    gain = cat["Gain"]
    assert gain["family"] == "generic" and [p["name"] for p in gain["params"]] == ["k"]
    assert gain["inputs"][0]["name"] == "u" and gain["outputs"][0]["name"] == "y"
    lqr = cat["RecursiveLqr"]
    assert [p["name"] for p in lqr["outputs"]] == ["u", "k"] and lqr["outputs"][1]["shape"] == (4, 8)


def test_nn_info_is_the_cli_report(cli):
    model = "graphs/models/arch1_lqr.onnx"
    info = ctrlgraph.nn_info(model)
    assert info["text"] == cli("nn", "info", model).stdout
    assert info["ops"] and info["input"]["dims"] and info["opset"] > 0
    with pytest.raises(ValueError, match="nope.onnx"):
        ctrlgraph.nn_info("nope.onnx")


@pytest.mark.skipif(os.environ.get("CTRLGRAPH_SKIP_SLOW") == "1", reason="CTRLGRAPH_SKIP_SLOW=1")
def test_reproduce_quick_writes_the_report(tmp_path):
    w = ctrlgraph.reproduce(quick=True, out=tmp_path / "rep")
    assert w["report"] == str(tmp_path / "rep" / "report.md")
    assert os.path.getsize(w["report"]) > 1000
    assert w["csv"] and all(os.path.exists(p) for p in w["csv"] + w["figures"])
    assert any(p.endswith(".png") for p in w["figures"])
