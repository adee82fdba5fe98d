#!/usr/bin/env bash
# tests/fmi/run.sh PYTHON [CTRLGRAPH]
#
# Builds the test FMUs into target/fmi (tests/fmi/build.py), runs the FMPy
# reference checks with PYTHON (a venv python with tests/fmi/requirements.txt
# installed) and writes FMPy's Co-Simulation fixture to
# target/fmi/fmpy_cs_fixture.json.  CTRLGRAPH (the ctrlgraph binary), when
# given, runs the ctrlgraph-vs-FMPy co-simulation comparison (see below).
#
# Exits non-zero on any failure; the last line is a summary.
set -u
if [ $# -lt 1 ] || [ $# -gt 2 ]; then
    echo "usage: tests/fmi/run.sh PYTHON [CTRLGRAPH]" >&2
    exit 2
fi
PYTHON=$1
CTRLGRAPH=${2:-}
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
OUT=$ROOT/target/fmi
failed=()

step() { # name, command...
    local name=$1
    shift
    echo "== $name"
    if "$@"; then
        echo "== $name: ok"
    else
        echo "== $name: FAILED (exit $?)"
        failed+=("$name")
    fi
}

if ! "$PYTHON" -c 'import fmpy, scipy, numpy' 2>/dev/null; then
    echo "run.sh: $PYTHON cannot import fmpy, scipy and numpy; install tests/fmi/requirements.txt into it" >&2
    echo "fmi: FAILED (no FMPy in $PYTHON)"
    exit 1
fi

step "build FMUs into target/fmi" "$PYTHON" "$HERE/build.py" "$OUT"
if [ ${#failed[@]} -eq 0 ]; then
    step "FMPy reference checks" "$PYTHON" "$HERE/reference.py" "$OUT" --write-fixture "$OUT/fmpy_cs_fixture.json"
fi

# ---------------------------------------------------------------------------
# ctrlgraph-vs-FMPy checks: TO BE ADDED by the Rust side (the Fmu block).
# They get $CTRLGRAPH (the ctrlgraph binary), the FMUs in $OUT/fmi2, $OUT/fmi3
# and $OUT/bad, and FMPy's CS samples in $OUT/fmpy_cs_fixture.json (format in
# tests/fmi/README.md).  Add them as further `step "name" command...` lines.
# ---------------------------------------------------------------------------
# Co-Simulation: every good FMU as `Fmu(interface: "cs")` in a diagram run by $CTRLGRAPH, every output at every
# sample against FMPy's, bit for bit (tests/fmi/compare_ctrlgraph.py).
if [ -n "$CTRLGRAPH" ] && [ ${#failed[@]} -eq 0 ]; then
    step "ctrlgraph vs FMPy (co-simulation)" "$PYTHON" "$HERE/compare_ctrlgraph.py" "$CTRLGRAPH" "$OUT" \
        "$OUT/fmpy_cs_fixture.json" "$OUT/ctrlgraph_vs_fmpy"
fi

if [ ${#failed[@]} -eq 0 ]; then
    echo "fmi: all steps passed (FMUs in $OUT)"
    exit 0
fi
echo "fmi: FAILED: ${failed[*]}"
exit 1
