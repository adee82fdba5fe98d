#!/usr/bin/env bash
# CI of the Python package (called by .ci/run after the main command, so target/debug/ctrlgraph and the dev build's
# dependencies exist): format and lint the extension crate (a workspace of its own, python/Cargo.toml), install
# it the way a user does (`pip install ./python`) but with the dev profile and the shared target dir, so the
# compiled dependencies of `cargo test --workspace` are reused, then run the pytest suite against the CLI.
# Every step is bounded; pytest's own summary line ends the output.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="$PWD/target"
t0=$(date +%s)
# The extension's lock starts from the main one (cargo keeps its versions and adds pyo3's crates), so a dependency
# the main workspace added or bumped since python/Cargo.lock was committed is the same version here, built once.
cp Cargo.lock python/Cargo.lock
cargo fmt --manifest-path python/Cargo.toml -- --check
timeout -k 10 900 cargo clippy --manifest-path python/Cargo.toml --all-targets -- -D warnings
t1=$(date +%s)
rm -rf target/py-ci
python3 -m venv target/py-ci
timeout -k 10 600 target/py-ci/bin/pip install -q --disable-pip-version-check pytest pandas
# MATURIN_PEP517_ARGS: the arguments maturin's build backend passes on (dev profile; strip the 600 MB of debug info).
MATURIN_PEP517_ARGS="--profile dev --strip" timeout -k 10 1200 \
    target/py-ci/bin/pip install -q --disable-pip-version-check ./python
t2=$(date +%s)
target/py-ci/bin/python -c "import ctrlgraph; assert ctrlgraph.validate('graphs/standalone/rlqr.ron') == []"
CTRLGRAPH_CLI="$PWD/target/debug/ctrlgraph" timeout -k 10 900 \
    target/py-ci/bin/python -m pytest -q -p no:cacheprovider python/tests
t3=$(date +%s)
echo "python/ci.sh: clippy $((t1 - t0)) s, pip install ./python $((t2 - t1)) s, pytest $((t3 - t2)) s"
