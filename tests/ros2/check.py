#!/usr/bin/env python3
"""The `--io ros2` checks, run by tests/ros2/run.sh inside a network namespace holding only `lo`:

1. closed loop: 30 s of graphs/standalone/rlqr.ron over ROS 2 against the Cyclone DDS stand-in; MAE within 10 % of
   the same diagram in `--io simflight` (same S1 model, no wind); every tick logged; the real-time timing printed;
   every socket of the ctrlgraph process bound to loopback or to the wildcard of this lo-only namespace, and no
   peer outside 127.0.0.0/8;
2. the pose stops: the first all-zero command reaches the vehicle within 150 ms, then three land requests;
   exit 3;
3. the stand-in is killed (SIGKILL): failsafe, exit 3;
4. SIGINT in flight: land requested, exit 130 within 1 s;
5. a QoS mismatch on the pose topic (best-effort publisher, reliable subscriber): an error naming the topic
   within 2 s, nothing sent;
6. a publisher of another type on the pose topic: an error naming the topic and the type within 2 s;
7. malformed samples on the pose topic: dropped and counted in summary.json, the flight completes;
8. no tracker at all: an error naming the topic after first_pose_timeout_s, no takeoff.

Usage: check.py CTRLGRAPH TMPDIR (CYCLONEDDS_URI set by run.sh).
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time

B, D = sys.argv[1], sys.argv[2]
ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
STANDIN = os.path.join(ROOT, "tests", "ros2", "standin.py")
DIAGRAM = "graphs/standalone/rlqr.ron"
failures = []


def adapter(name, pose_reliability="BestEffort", pose_timeout=0.1, first_pose_timeout=5.0, land_s=0.5):
    p = os.path.join(D, name + ".adapter.ron")
    with open(p, "w") as f:
        f.write(
            "Ros2Config(\n"
            "    discovery: Loopback,\n"
            '    pose: (topic: "/vicon/bebop/bebop", type: "geometry_msgs/msg/PoseStamped", frame_id: Some("world"),\n'
            "           qos: (reliability: %s, depth: 5)),\n"
            "    safety: (takeoff_s: 0.2, hold_s: 0.5, land_s: %s, pose_timeout_s: %s, first_pose_timeout_s: %s,\n"
            "             frozen_pose_s: 0.0),\n"
            ")\n" % (pose_reliability, land_s, pose_timeout, first_pose_timeout)
        )
    return p


def standin(name, *args):
    log = os.path.join(D, name + ".standin.csv")
    err = open(os.path.join(D, name + ".standin.err"), "w")
    p = subprocess.Popen([sys.executable, STANDIN, "--log", log, *args], stdout=subprocess.DEVNULL, stderr=err)
    # Until it logged its start (its participant exists).
    t0 = time.monotonic()
    while not (os.path.exists(log) and "start" in open(log).read()):
        if p.poll() is not None or time.monotonic() - t0 > 20:
            sys.exit("FAIL: the stand-in did not start:\n" + open(err.name).read())
        time.sleep(0.05)
    return p, log


def ctrlgraph(name, adapter_file, duration):
    out = os.path.join(D, name)
    cmd = [B, "run", DIAGRAM, "--io", "ros2", "--adapter", adapter_file, "--duration", str(duration), "--out", out]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), out


def finish(p, timeout=120):
    try:
        o, e = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        o, e = p.communicate()
        e += "\n(killed: timed out)"
    return p.returncode, o, e


def stop(p):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def rows(log):
    with open(log) as f:
        return list(csv.DictReader(f))


def check(ok, what, detail=""):
    print(("ok   " if ok else "FAIL ") + what + (("\n     " + detail.replace("\n", "\n     ")) if detail and not ok else ""))
    if not ok:
        failures.append(what)


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def sockets(pid):
    """(proto, local ip, remote ip) of every inet socket the process holds."""
    inodes = set()
    for fd in os.listdir("/proc/%d/fd" % pid):
        try:
            t = os.readlink("/proc/%d/fd/%s" % (pid, fd))
        except OSError:
            continue
        if t.startswith("socket:["):
            inodes.add(t[8:-1])
    found = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        with open("/proc/%d/net/%s" % (pid, proto)) as f:
            next(f)
            for line in f:
                c = line.split()
                if c[9] in inodes:
                    found.append((proto, ip_of(c[1]), ip_of(c[2])))
    return found


def ip_of(hexaddr):
    a = hexaddr.split(":")[0]
    if len(a) == 8:
        return ".".join(str(int(a[i:i + 2], 16)) for i in (6, 4, 2, 0))
    return "ipv6:" + a


def loopback_or_any(ip):
    return ip.startswith("127.") or ip in ("0.0.0.0", "ipv6:" + "0" * 32, "ipv6:" + "0" * 31 + "1", "ipv6:00000000000000000000000001000000")


# 1. Closed loop against the simulated adapter.
sp, slog = standin("e2e")
a = adapter("e2e")
p, out = ctrlgraph("e2e", a, 30)
socks = []
t0 = time.monotonic()
while p.poll() is None and time.monotonic() - t0 < 20:
    time.sleep(0.5)
    if time.monotonic() - t0 > 8 and not socks:
        socks = sockets(p.pid)
rc, o, e = finish(p)
stop(sp)
check(rc == 0, "1. the 30 s ROS 2 flight completes (exit 0)", o + e)
if rc == 0:
    s = summary(out)
    sim = os.path.join(D, "e2e-sim")
    subprocess.run([B, "run", DIAGRAM, "--io", "simflight", "--scenario", "nominal", "--duration", "30", "--out", sim],
                   cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    mae, sim_mae = s["metrics"]["mae_m"], summary(sim)["metrics"]["mae_m"]
    t = s["timing"]
    print("     ROS 2 MAE %.4f m, simflight %.4f m; %.2f %% on time, %s missed deadlines, start late p50 %.0f / p99 %.0f us"
          % (mae, sim_mae, t["on_time_pct"], t["missed_deadlines"], t["start_late_us"]["p50"], t["start_late_us"]["p99"]))
    print("     received %s" % json.dumps(s["ros2"]))
    check(abs(mae - sim_mae) <= 0.10 * sim_mae, "1. MAE within 10 % of the simulated flight", "%s vs %s" % (mae, sim_mae))
    check(s["control_ticks"] == 3000, "1. 3000 control ticks", str(s["control_ticks"]))
    n_rows = sum(1 for _ in open(os.path.join(out, "log.csv"))) - 1
    check(n_rows == s["ticks"], "1. one log row per tick", "%d rows, %s ticks" % (n_rows, s["ticks"]))
    ev = rows(slog)
    cmds = [r for r in ev if r["event"] == "cmd"]
    check(len(cmds) >= 2990, "1. the vehicle received the commands", "%d" % len(cmds))
    n_take, n_land = sum(r["event"] == "takeoff" for r in ev), sum(r["event"] == "land" for r in ev)
    check(n_take == 1 and n_land == 3, "1. one takeoff and three land requests arrived",
          "%d takeoff(s), %d land request(s); last events %s" % (n_take, n_land, [r["event"] for r in ev[-5:]]))
    check(bool(socks), "1. the ctrlgraph process's sockets were listed", "none found")
    bad = [x for x in socks if not (loopback_or_any(x[1]) and (x[2].startswith("127.") or x[2] in ("0.0.0.0", "ipv6:" + "0" * 32)))]
    print("     %d sockets: %s" % (len(socks), sorted(set(socks))))
    check(not bad, "1. every socket is on loopback (or the wildcard of this lo-only namespace)", str(bad))

# 2. The pose stops: zero command within 150 ms, then land.
sp, slog = standin("stale", "--stop-pose-after", "6")
p, out = ctrlgraph("stale", adapter("stale", pose_timeout=0.05), 20)
rc, o, e = finish(p)
stop(sp)
ev = rows(slog)
check(rc == 3, "2. pose stops: failsafe exit 3", o + e)
stops = [float(r["t"]) for r in ev if r["event"] == "pose_stop"]
if stops:
    ts = stops[0]
    zero = [float(r["t"]) for r in ev if r["event"] == "cmd" and float(r["t"]) >= ts
            and all(float(r[k]) == 0.0 for k in ("nu_x", "nu_y", "nu_z", "nu_psi"))]
    lands = [float(r["t"]) for r in ev if r["event"] == "land"]
    dt = (zero[0] - ts) if zero else float("inf")
    print("     first zero command %.0f ms after the pose stopped; land requests at +%s s" % (dt * 1e3, [round(x - ts, 3) for x in lands]))
    check(dt <= 0.150, "2. the zero command reaches the vehicle within 150 ms", "%.3f s" % dt)
    check(len(lands) == 3 and lands[0] - ts >= 0.5, "2. three land requests after the 0.5 s hold", str(lands))
else:
    check(False, "2. the stand-in stopped its pose")

# 3. The stand-in is killed.
sp, slog = standin("killed")
p, out = ctrlgraph("killed", adapter("killed"), 20)
t0 = time.monotonic()
while "takeoff" not in open(slog).read() and time.monotonic() - t0 < 15:
    time.sleep(0.1)
time.sleep(2.0)
sp.kill()
sp.wait()
rc, o, e = finish(p)
check(rc == 3 and "pose stale" in e, "3. stand-in killed: failsafe on the stale pose, exit 3", o + e)

# 4. SIGINT: land, exit 130 within 1 s.
sp, slog = standin("sigint")
p, out = ctrlgraph("sigint", adapter("sigint", land_s=0.2), 20)
t0 = time.monotonic()
while "takeoff" not in open(slog).read() and time.monotonic() - t0 < 15:
    time.sleep(0.1)
time.sleep(2.0)
ts = time.monotonic()
p.send_signal(signal.SIGINT)
rc, o, e = finish(p, timeout=10)
dt = time.monotonic() - ts
time.sleep(0.3)
stop(sp)
lands = [r for r in rows(slog) if r["event"] == "land"]
print("     exited %.2f s after SIGINT" % dt)
check(rc == 130 and dt <= 1.0, "4. SIGINT: exit 130 within 1 s", "rc %s after %.2f s\n%s" % (rc, dt, o + e))
check(len(lands) == 3, "4. SIGINT: the land requests reached the vehicle", str(len(lands)))

# 5. QoS mismatch: best-effort publisher, reliable subscriber.
sp, slog = standin("qos", "--pose-reliability", "best_effort")
t0 = time.monotonic()
p, out = ctrlgraph("qos", adapter("qos", pose_reliability="Reliable"), 5)
rc, o, e = finish(p)
dt = time.monotonic() - t0
stop(sp)
print("     %.2f s: %s" % (dt, e.strip().splitlines()[0] if e.strip() else ""))
check(rc != 0 and "rt/vicon/bebop/bebop" in e and "QoS mismatch" in e and "best effort" in e and dt <= 2.0,
      "5. QoS mismatch: an error naming the topic within 2 s", "rc %s after %.2f s\n%s" % (rc, dt, e))
check(not any(r["event"] in ("takeoff", "cmd") for r in rows(slog)), "5. QoS mismatch: nothing sent")

# 6. A publisher of another type on the pose topic.
sp, slog = standin("type", "--pose-type", "wrong")
t0 = time.monotonic()
p, out = ctrlgraph("type", adapter("type"), 5)
rc, o, e = finish(p)
dt = time.monotonic() - t0
stop(sp)
print("     %.2f s: %s" % (dt, e.strip().splitlines()[0] if e.strip() else ""))
check(rc != 0 and "/vicon/bebop/bebop" in e and "PointStamped" in e and dt <= 2.0,
      "6. wrong type: an error naming the topic and the type within 2 s", "rc %s after %.2f s\n%s" % (rc, dt, e))

# 7. Malformed samples: dropped, counted, the flight goes on.
sp, slog = standin("malformed", "--malformed-every", "10")
p, out = ctrlgraph("malformed", adapter("malformed"), 5)
rc, o, e = finish(p)
stop(sp)
sent = sum(r["event"] == "malformed" for r in rows(slog))
check(rc == 0, "7. malformed samples: the flight completes", o + e)
if rc == 0:
    r2 = summary(out)["ros2"]
    print("     %s malformed sample(s) sent, %s counted; %s poses" % (sent, r2["malformed_samples"], r2["pose_samples"]))
    check(r2["malformed_samples"] >= 0.9 * sent - 5 and r2["malformed_samples"] <= sent,
          "7. malformed samples: counted in summary.json", "%s counted, %s sent" % (r2["malformed_samples"], sent))

# 8. No tracker at all.
t0 = time.monotonic()
p, out = ctrlgraph("none", adapter("none", first_pose_timeout=1.0), 5)
rc, o, e = finish(p)
dt = time.monotonic() - t0
check(rc != 0 and "no pose on /vicon/bebop/bebop" in e and "never took off" in e and dt < 4,
      "8. no tracker: an error naming the topic after the start-up timeout", "rc %s after %.2f s\n%s" % (rc, dt, e))

if failures:
    print("\n%d check(s) failed" % len(failures))
    sys.exit(1)
print("\nall ROS 2 checks passed")
