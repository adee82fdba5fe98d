#!/usr/bin/env bash
# The MCAP logs of `--record both`, read by an independent reader (the Python `mcap` package, tests/mcap/check.py)
# and compared with log.csv and summary.json number for number: a run, a diagram made of parts with extra probes,
# a run stopped by an infinite signal, a simulated flight ending in failsafe, a real-time flight, a run with
# timed parameter changes (its /parameters channel against changes.ron), and a real-time
# flight killed with SIGKILL (read up to its last complete chunk).
# Usage: tests/mcap/run.sh CTRLGRAPH PYTHON   (from anywhere; PYTHON has `mcap` installed)
set -euo pipefail
cd "$(dirname "$0")/../.."
B=$(realpath "$1")
PY=$2
d=$(mktemp -d)
pid=""
cleanup() {
    if [ -n "$pid" ]; then kill -9 "$pid" 2>/dev/null || true; fi
    rm -rf "$d"
}
trap cleanup EXIT
"$B" run graphs/standalone/rlqr.ron --record both --duration 5 --out "$d/run"
"$B" run graphs/arch1/rlqr.ron --record both --duration 3 --probe drone.vel --probe drone.cmd --out "$d/parts"
rc=0; "$B" run tests/mcap/unstable.ron --record both --duration 20 --out "$d/inf" 2>/dev/null || rc=$?
[ "$rc" = 1 ] || { echo "tests/mcap/unstable.ron: exit $rc, expected 1 (non-finite signal)"; exit 1; }
rc=0; "$B" run graphs/standalone/rlqr.ron --io simflight --scenario fault_nan --record both --out "$d/failsafe" 2>/dev/null || rc=$?
[ "$rc" = 3 ] || { echo "fault_nan flight: exit $rc, expected 3 (failsafe)"; exit 1; }
"$B" run graphs/standalone/rlqr.ron --io simflight --realtime --duration 3 --record both --out "$d/realtime"
"$B" run graphs/standalone/pid.ron --scenario gusts --duration 8 --changes graphs/tuning/pid_gains.ron --record both \
    --out "$d/tuned"
"$PY" tests/mcap/check.py "$d/run" "$d/parts" "$d/inf" "$d/failsafe" "$d/realtime" "$d/tuned"

# kill -9 in the middle of a real-time flight: the file reads up to its last complete chunk.
"$B" run graphs/standalone/rlqr.ron --io simflight --realtime --duration 120 --record both --out "$d/killed" \
    >/dev/null 2>&1 &
pid=$!
sleep 4
kill -9 "$pid"
wait "$pid" 2>/dev/null || true
pid=""
"$PY" tests/mcap/check.py --cut "$d/killed"
