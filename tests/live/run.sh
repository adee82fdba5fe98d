#!/usr/bin/env bash
# The live view (`--live`, docs/monitoring.md) against a Node.js client on @foxglove/ws-protocol (tests/live/client.mjs):
# a bad or taken address is refused before takeoff; a reading client gets every probe, /flight, /timing and the 3-D
# scene at the tick rate (100 Hz); a client that stops reading costs the flight nothing (its messages are dropped,
# counted). Prints the on-time % of real-time flights without a client and with a stalled one (30 s each, with
# --rt-priority 50, a warning where not permitted), and of the 8 s one with a reading client.
# Usage: tests/live/run.sh CTRLGRAPH   (node_modules installed in tests/live: npm ci)
set -euo pipefail
cd "$(dirname "$0")/../.."
B=$(realpath "$1")
d=$(mktemp -d)
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
    rm -rf "$d"
}
trap cleanup EXIT
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
fly() { # fly NAME SECONDS [ARGS...]: a real-time simulated flight in the background
    local name=$1 secs=$2; shift 2
    "$B" run graphs/standalone/rlqr.ron --io simflight --realtime --duration "$secs" --out "$d/$name" "$@" \
        >"$d/$name.out" 2>"$d/$name.err" &
    pids+=($!)
}
wait_live() { # until the flight says it serves (it binds before takeoff), at most 30 s
    for _ in $(seq 300); do grep -q "live view on" "$d/$1.err" 2>/dev/null && return 0; sleep 0.1; done
    echo "FAIL: $1 never served its live view"; cat "$d/$1.err"; exit 1
}
on_time() { python3 -c "import json,sys; s=json.load(open(sys.argv[1])); t=s['timing']; l=s.get('live',{}); print(f\"{t['on_time_pct']:.2f} % on time, {t['missed_deadlines']} missed, live {l}\")" "$d/$1/summary.json"; }

# Refusals, before anything flies.
rc=0; "$B" run graphs/standalone/rlqr.ron --io simflight --live 127.0.0.1:1 --out "$d/norealtime" 2>"$d/e1" || rc=$?
[ "$rc" = 2 ] && grep -q -- "--realtime" "$d/e1" || { echo "FAIL: --live without --realtime: exit $rc"; cat "$d/e1"; exit 1; }
rc=0; "$B" run graphs/standalone/rlqr.ron --io simflight --realtime --live nowhere --out "$d/bad" 2>"$d/e2" || rc=$?
[ "$rc" = 1 ] && grep -q "not an IP:PORT" "$d/e2" && [ ! -e "$d/bad/log.csv" ] || { echo "FAIL: --live nowhere: exit $rc"; cat "$d/e2"; exit 1; }
fly first 8 --live "127.0.0.1:$port"
wait_live first
rc=0; "$B" run graphs/standalone/rlqr.ron --io simflight --realtime --live "127.0.0.1:$port" --out "$d/taken" 2>"$d/e3" || rc=$?
[ "$rc" = 1 ] && grep -q "cannot serve the live view" "$d/e3" && [ ! -e "$d/taken/log.csv" ] \
    || { echo "FAIL: an address in use: exit $rc"; cat "$d/e3"; exit 1; }
echo "ok: refused before takeoff: $(head -c 160 "$d/e3")"

# A reading client, on the flight already flying.
LAYOUT=docs/monitoring-layout.json timeout 60 node tests/live/client.mjs "ws://127.0.0.1:$port" 4 100
wait "${pids[0]}"
echo "with a reading client: $(on_time first)"

# No client, then a client that stops reading.
fly alone 30 --rt-priority 50
wait "${pids[1]}"
echo "without a client:      $(on_time alone)"
fly stalled 30 --rt-priority 50 --live "127.0.0.1:$port"
wait_live stalled
timeout 60 node tests/live/client.mjs "ws://127.0.0.1:$port" 28 --stall
wait "${pids[2]}"
echo "with a stalled client: $(on_time stalled)"
python3 - "$d" <<'PY'
import json, sys
d = sys.argv[1]
s = json.load(open(f"{d}/stalled/summary.json"))
live, t = s["live"], s["timing"]
assert live["connections"] == 1, live
assert live["messages_dropped"] > 0, f"a stalled client dropped nothing: {live}"
assert s["log_rows_dropped"] == 0, s["log_rows_dropped"]
assert s["control_ticks"] == 3000, s["control_ticks"]
# The flight's timing does not depend on the viewer: against the flight without one just before (both on
# SCHED_FIFO where permitted), at most 1 % of the ticks more missed (slack for a loaded 2-core machine).
alone = json.load(open(f"{d}/alone/summary.json"))["timing"]
assert t["missed_deadlines"] <= alone["missed_deadlines"] + 0.01 * s["ticks"], (t, alone)
print(f"ok: the stalled client lost {live['messages_dropped']} messages, the flight none of its 3000 control ticks")
PY
echo "3 passed, 0 failed"
