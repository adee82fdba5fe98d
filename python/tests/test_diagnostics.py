"""A broken diagram: every field of every diagnostic, and the CLI's text."""

import pytest

import ctrlgraph

BROKEN = """Diagram(
    name: "broken",
    period: 0.01,
    blocks: {
        "src": Sine(amplitude: 1.0, frequency_hz: 1.0),
        "g": Gian(k: 2.0),
        "h": Gain(kk: 2.0),
    },
    wires: [
        ("src.y", "h.u"),
    ],
)
"""


def where(text, needle):
    """1-based (line, column) of the first `needle` in `text`."""
    i = text.index(needle)
    line = text.count("\n", 0, i) + 1
    return line, i - (text.rfind("\n", 0, i) + 1) + 1


@pytest.fixture
def broken(tmp_path):
    p = tmp_path / "broken.ron"
    p.write_text(BROKEN)
    return p


def test_validate_gives_every_field(broken):
    ds = ctrlgraph.validate(broken)
    assert len(ds) == 2, ds
    by_code = {d.code: d for d in ds}
    assert set(by_code) == {"unknown-kind", "unknown-param"}
    kind = by_code["unknown-kind"]
    assert "Gian" in kind.message
    assert kind.file == str(broken)
    assert (kind.line, kind.column) == where(BROKEN, "Gian")
    assert "Gain" in kind.hint, "did you mean"
    param = by_code["unknown-param"]
    assert "kk" in param.message and param.file == str(broken)
    assert (param.line, param.column) == where(BROKEN, "kk")
    assert param.hint and "k" in param.hint
    for d in ds:
        assert f"{broken}:{d.line}:{d.column}" in d.rendered
        assert str(d) == d.rendered and d.code in repr(d)


def test_load_raises_with_every_diagnostic_rendered_like_the_cli(cli, broken):
    with pytest.raises(ctrlgraph.DiagramError) as e:
        ctrlgraph.load(broken)
    assert isinstance(e.value, ValueError)
    assert [d.code for d in e.value.diagnostics] == [d.code for d in ctrlgraph.validate(broken)]
    r = cli("validate", broken, check=False)
    assert r.returncode == 1
    # The CLI adds one closing line ("1 of 1 file invalid") after the same rendering.
    assert r.stderr.startswith(str(e.value)), (r.stderr, str(e.value))
    assert "2 problems found" in str(e.value)


def test_valid_diagram_and_missing_file(tmp_path):
    assert ctrlgraph.validate("graphs/standalone/rlqr.ron") == []
    ds = ctrlgraph.validate(tmp_path / "nope.ron")
    assert len(ds) == 1 and "nope.ron" in ds[0].message
    with pytest.raises(ctrlgraph.DiagramError, match="nope.ron"):
        ctrlgraph.run(tmp_path / "nope.ron")


def test_bad_set_is_a_diagram_error():
    with pytest.raises(ctrlgraph.DiagramError) as e:
        ctrlgraph.load("graphs/standalone/rlqr.ron", set={"ctrl.nope": 1.0})
    assert e.value.diagnostics and "nope" in str(e.value)


def test_the_example_diagram_is_valid():
    # examples/python/lqr_design.py needs python-control and matplotlib, which CI does not install.
    assert ctrlgraph.validate("examples/python/lqr_gain.ron") == []
