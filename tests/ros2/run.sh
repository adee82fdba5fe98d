#!/usr/bin/env bash
# `--io ros2` end to end against an independent DDS implementation: the Cyclone DDS stand-in Bebop 2
# (tests/ros2/standin.py) and the ctrlgraph binary, in a private network namespace that holds only `lo`, with
# both sides discovering each other by unicast on 127.0.0.1 (no multicast; not one packet can leave the machine).
# tests/ros2/check.py runs the flights and asserts (docs/adapters.md "ROS 2" lists what it checks); the CDR fixture
# of runtime/tests/ros2_cdr.rs is remade with Cyclone and compared first.
# Usage: tests/ros2/run.sh CTRLGRAPH [PYTHON]   (PYTHON with the `cyclonedds` package; needs root for unshare -n)
set -euo pipefail
cd "$(dirname "$0")/../.."
B=$(realpath "$1")
PY=${2:-python3}
if [ "${CTRLGRAPH_IN_NETNS:-0}" != 1 ]; then
    [ "$(id -u)" = 0 ] || { echo "tests/ros2/run.sh needs root for its private network namespace (unshare -n)"; exit 1; }
    exec unshare -n env CTRLGRAPH_IN_NETNS=1 "$0" "$@"
fi
ip link set lo up
# The namespace must hold nothing but loopback, or the test could reach a network.
if ip -o link | grep -v ': lo:' | grep -q .; then echo "FAIL: the namespace has more than lo:"; ip -o link; exit 1; fi
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
cat > "$d/cyclonedds.xml" <<'XML'
<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces><AllowMulticast>false</AllowMulticast></General>
  <Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers></Discovery>
</Domain></CycloneDDS>
XML
export CYCLONEDDS_URI="file://$d/cyclonedds.xml"
"$PY" tests/ros2/make_cdr_fixtures.py --check
exec "$PY" tests/ros2/check.py "$B" "$d"
