#!/usr/bin/python3
"""End-to-end check of tests/ros/sim_bebop.py against the S1 model, over a real ROS 1 master.

Starts `rosmaster --core` on a free loopback port, runs the node twice and drives it over ROS:

Run 1 (start pose 0.5 -0.3 1.0 0, no wind):
  * commands before takeoff are ignored (pose stays at the start pose, log applied=0);
  * after takeoff it hovers; nu = [0.2, 0, 0, 0] for 2 s then nu = 0: x follows the closed-form solution of
    x'' = g1 nu - g2 x' (S1 at psi = 0), y, z, psi stay put; pose rate ~ 100 Hz; message fields/frames right;
  * land: z goes to 0 in ~1 s, later commands are ignored; SIGINT: exits 0, log ends with a shutdown row.
Signals: 6 more starts, each stopped with SIGTERM or SIGINT while commands stream in: exit 0, final shutdown row.
Run 2 (--airborne, start 0 0 1 pi/2, gust file, --nan-after, --stop-pose-after):
  * nu = [0.1, 0, 0, 0] at psi = pi/2 moves the drone along world +y (Gamma(psi) = R(psi) diag(..));
  * a gust along +x (beta 0) moves it along world x as x'' = F(t)/m - g4 x' (D(pi/2) swaps g2 and g4);
    both predicted by an independent fine-step integration written here;
  * NaN poses after --nan-after, no poses after --stop-pose-after (node still alive);
  * the master is killed: the node notices and exits 0, log ends with "master gone".

The expected values use only the formulas and the parameters of blocks/src/quad/model.rs (copied below), not the
node's code. Exit 0 on success, 1 on a failed check, 2 when ROS 1 is not installed. The work directory (node
logs, CSV records) is removed on success unless --keep is given.
"""

import csv
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
NODE = os.path.join(HERE, "sim_bebop.py")

# blocks/src/quad/model.rs:25-31
G = (4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980)
M = 0.5

FAILS = []


def check(ok, what):
    print("  [%s] %s" % ("ok" if ok else "FAIL", what))
    if not ok:
        FAILS.append(what)
    return ok


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def setup_env(tmp):
    port = free_port()
    os.environ["ROS_MASTER_URI"] = "http://127.0.0.1:%d" % port
    os.environ["ROS_IP"] = "127.0.0.1"
    os.environ["ROS_HOSTNAME"] = "127.0.0.1"
    os.environ["ROS_LOG_DIR"] = os.path.join(tmp, "roslog")
    os.environ["ROS_HOME"] = os.path.join(tmp, "roshome")
    return port


def master_online():
    import rosgraph

    try:
        rosgraph.Master("/check_probe").getPid()
        return True
    except Exception:
        return False


def start_master(tmp):
    for _ in range(5):
        port = setup_env(tmp)
        out = open(os.path.join(tmp, "master_%d.out" % port), "w")
        p = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], stdout=out, stderr=subprocess.STDOUT)
        t_end = time.monotonic() + 15
        while time.monotonic() < t_end and p.poll() is None:
            if master_online():
                print("master on %s (pid %d)" % (os.environ["ROS_MASTER_URI"], p.pid))
                return p
            time.sleep(0.1)
        stop(p)
    raise RuntimeError("could not start rosmaster")


def stop(p, sig=signal.SIGTERM, timeout=5.0):
    if p is None or p.poll() is not None:
        return None if p is None else p.returncode
    p.send_signal(sig)
    try:
        return p.wait(timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        return p.wait()


def start_node(tmp, name, extra):
    log = os.path.join(tmp, name + ".csv")
    out = open(os.path.join(tmp, name + ".out"), "w")
    cmd = [sys.executable, NODE, "--log", log] + extra
    print("node: " + " ".join(cmd))
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT), log


def read_log(path):
    with open(path) as f:
        return list(csv.DictReader(f))


class Poses(object):
    """Records every pose message: (header stamp, receive time, x, y, z, psi, msg)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.rows = []

    def cb(self, m):
        tr, r = m.transform.translation, m.transform.rotation
        psi = 2.0 * math.atan2(r.z, r.w)
        with self.lock:
            self.rows.append((m.header.stamp.to_sec(), time.time(), tr.x, tr.y, tr.z, psi, m))

    def snapshot(self):
        with self.lock:
            return list(self.rows)

    def clear(self):
        with self.lock:
            self.rows = []

    def last(self):
        with self.lock:
            return self.rows[-1] if self.rows else None


def wait_for(cond, timeout, what):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(0.02)
    return check(False, "timed out waiting for " + what)


def twist(nu):
    from geometry_msgs.msg import Twist

    m = Twist()
    m.linear.x, m.linear.y, m.linear.z, m.angular.z = nu
    return m


def stream(pub, nu, duration, rate=50.0):
    m = twist(nu)
    n = int(round(duration * rate))
    t0 = time.monotonic()
    for i in range(n):
        pub.publish(m)
        dt = t0 + (i + 1) / rate - time.monotonic()
        if dt > 0:
            time.sleep(dt)


# --- expected values, independent of the node ---------------------------------------------------------------


def x_closed_form(t, nu, x0):
    """x'' = g1 nu - g2 x', x(0) = x0, x'(0) = 0 (S1 at psi = 0): x = x0 + (g1 nu/g2)(t - (1 - e^{-g2 t})/g2)."""
    a, l = G[0] * nu, G[1]
    return x0 + a / l * (t - (1.0 - math.exp(-l * t)) / l)


def xdot_closed_form(t, nu):
    a, l = G[0] * nu, G[1]
    return a / l * (1.0 - math.exp(-l * t))


def coast(t, x1, v1):
    """x'' = -g2 x' from (x1, v1)."""
    l = G[1]
    return x1 + v1 * (1.0 - math.exp(-l * t)) / l


def interp(rows, t, col):
    for a, b in zip(rows, rows[1:]):
        if a[0] <= t <= b[0]:
            if b[0] == a[0]:
                return a[col]
            return a[col] + (b[col] - a[col]) * (t - a[0]) / (b[0] - a[0])
    return None


def reference_xy(psi, nu_fn, force_fn, t_end, h=1e-4):
    """Planar S1 model at a fixed yaw (nu_psi = 0), midpoint rule with a 0.1 ms step: returns f(t) -> (x, y).

    Written from the spec formulas: q'' = R(psi) diag(g1, g3) nu - R(psi) diag(g2, g4) R(psi)^T q' + F/m.
    """
    c, s = math.cos(psi), math.sin(psi)
    R = ((c, -s), (s, c))
    D = [[sum(R[i][k] * (G[1], G[3])[k] * R[j][k] for k in range(2)) for j in range(2)] for i in range(2)]

    def acc(t, v):
        nu = nu_fn(t)
        f = force_fn(t)
        u = (G[0] * nu[0], G[2] * nu[1])
        return [R[i][0] * u[0] + R[i][1] * u[1] - D[i][0] * v[0] - D[i][1] * v[1] + f[i] / M for i in range(2)]

    n = int(math.ceil(t_end / h)) + 1
    xs, p, v = [(0.0, 0.0)], [0.0, 0.0], [0.0, 0.0]
    for k in range(n):
        t = k * h
        a1 = acc(t, v)
        vm = [v[i] + 0.5 * h * a1[i] for i in range(2)]
        a2 = acc(t + 0.5 * h, vm)
        p = [p[i] + h * vm[i] for i in range(2)]
        v = [v[i] + h * a2[i] for i in range(2)]
        xs.append((p[0], p[1]))

    def at(t):
        if t <= 0:
            return (0.0, 0.0)
        i = min(int(t / h), n - 1)
        f = t / h - i
        return tuple(xs[i][j] + (xs[i + 1][j] - xs[i][j]) * f for j in range(2))

    return at


# --- runs ------------------------------------------------------------------------------------------------------


def run1(tmp, pubs, poses):
    print("\n== run 1: takeoff, nu_x = 0.2 for 2 s, land, SIGINT ==")
    x0, y0, z0, p0 = 0.5, -0.3, 1.0, 0.0
    poses.clear()
    node, log = start_node(tmp, "run1", ["--start", str(x0), str(y0), str(z0), str(p0)])
    try:
        cmd, to, land = pubs
        ok = wait_for(lambda: len(poses.snapshot()) > 20, 20, "poses from the node")
        ok = ok and wait_for(
            lambda: all(p.get_num_connections() > 0 for p in pubs), 10, "node subscribed to cmd_vel/takeoff/land"
        )
        if not ok:
            return
        m = poses.last()[6]
        check(m.header.frame_id == "world" and m.child_frame_id == "bebop", "frame_id 'world', child_frame_id 'bebop'")
        r = m.transform.rotation
        check((r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 1.0), "rotation = identity quaternion at psi = 0")

        # Before takeoff: commands ignored.
        stream(cmd, (0.5, 0.5, 0.5, 0.5), 0.3)
        time.sleep(0.1)
        last = poses.last()
        check(last[2:6] == (x0, y0, z0, p0), "on the ground before takeoff, cmd_vel ignored: pose %s" % (last[2:6],))

        # Pose rate over 1 s.
        a = len(poses.snapshot())
        time.sleep(1.0)
        rate = len(poses.snapshot()) - a
        check(80 <= rate <= 120, "pose rate %d Hz (100 expected)" % rate)

        to.publish()
        time.sleep(0.4)
        last = poses.last()
        check(max(abs(u - v) for u, v in zip(last[2:6], (x0, y0, z0, p0))) < 1e-12, "hover after takeoff: %s" % (last[2:6],))

        stream(cmd, (0.2, 0.0, 0.0, 0.0), 2.0)
        stream(cmd, (0.0, 0.0, 0.0, 0.0), 0.5)
        land.publish()
        time.sleep(1.5)
        at_land = poses.last()
        check(abs(at_land[4]) < 1e-12, "after land + 1.5 s: z = %.6g (0 expected)" % at_land[4])
        stream(cmd, (0.3, 0.3, 0.3, 0.3), 0.3)
        time.sleep(0.1)
        after = poses.last()
        check(after[2:6] == at_land[2:6], "after landing cmd_vel ignored")
    finally:
        rc = stop(node, signal.SIGINT, 10)
    check(rc == 0, "SIGINT: node exits with 0 (rc %s)" % rc)

    rows = read_log(log)
    ev = [r["event"] for r in rows]
    check(ev[0] == "start" and ev[-1] == "shutdown" and rows[-1]["note"] == "signal 2",
          "log starts with 'start', ends with 'shutdown' / 'signal 2'")
    i_to = ev.index("takeoff") if "takeoff" in ev else -1
    check(i_to > 0 and rows[i_to]["applied"] == "1", "log: takeoff applied")
    pre = [r for r in rows[:i_to] if r["event"] == "cmd"]
    check(len(pre) >= 10 and all(r["applied"] == "0" for r in pre), "log: %d pre-takeoff commands, none applied" % len(pre))
    c02 = [r for r in rows if r["event"] == "cmd" and float(r["nu_x"]) == 0.2]
    check(95 <= len(c02) <= 100 and all(r["applied"] == "1" for r in c02), "log: %d commands nu_x = 0.2 applied" % len(c02))
    check("land" in ev and "landed" in ev and ev.index("land") < ev.index("landed"), "log: land then landed")
    if "land" in ev and "landed" in ev:
        dt = float(rows[ev.index("landed")]["t"]) - float(rows[ev.index("land")]["t"])
        check(0.9 <= dt <= 1.1, "landing took %.3f s (~1 s)" % dt)
    post = [r for r in rows[ev.index("landed"):] if r["event"] == "cmd"] if "landed" in ev else []
    check(len(post) >= 10 and all(r["applied"] == "0" for r in post), "log: %d post-landing commands, none applied" % len(post))

    # Motion along x against the closed form. Command window from the node's own reception stamps.
    if not c02:
        return
    s0 = float(c02[0]["stamp"])
    zeros = [r for r in rows if r["event"] == "cmd" and float(r["stamp"]) > s0 and float(r["nu_x"]) == 0.0]
    s1 = float(zeros[0]["stamp"])
    T = s1 - s0
    x1, v1 = x_closed_form(T, 0.2, x0), xdot_closed_form(T, 0.2)
    s_land = float(rows[ev.index("land")]["stamp"])
    P = [p for p in poses.snapshot() if s0 - 0.2 <= p[0] <= s_land - 0.02]
    worst = 0.0
    for st, _, x, y, z, psi, _m in P:
        tau = st - s0
        want = x0 if tau <= 0 else (x_closed_form(tau, 0.2, x0) if st <= s1 else coast(st - s1, x1, v1))
        worst = max(worst, abs(x - want))
        if abs(y - y0) > 1e-12 or abs(z - z0) > 1e-12 or abs(psi - p0) > 1e-12:
            check(False, "y, z, psi changed: %s" % ((y, z, psi),))
            break
    check(len(P) > 250, "%d poses over the command window" % len(P))
    check(worst < 0.02, "x(t) within 0.02 m of the closed form over the whole window (worst %.4f m)" % worst)
    x2 = interp(P, s0 + 2.0, 2)
    want2 = x_closed_form(min(2.0, T), 0.2, x0) if 2.0 <= T else coast(2.0 - T, x1, v1)
    print("  x(t0 + 2 s): measured %.4f m, expected %.4f m (command held %.3f s; closed form at exactly 2 s: %.4f m)"
          % (x2, want2, T, x_closed_form(2.0, 0.2, x0)))
    check(abs(x2 - want2) < 0.02, "x after 2 s matches (|err| %.4f m)" % abs(x2 - want2))
    check(x2 - x0 > 0.8, "moved +x (%.3f m)" % (x2 - x0))


def run_sigterm(tmp, pubs, poses, n):
    """SIGTERM (and SIGINT) while commands stream in and poses go out: clean exit, log closed. Repeated n times."""
    print("\n== signals: %d starts, stopped with SIGTERM / SIGINT while busy ==" % n)
    bad = []
    for i in range(n):
        sig = signal.SIGTERM if i % 2 == 0 else signal.SIGINT
        poses.clear()
        node, log = start_node(tmp, "sig%d" % i, ["--airborne"])
        try:
            if not wait_for(lambda: pubs[0].get_num_connections() > 0 and len(poses.snapshot()) > 5, 20, "node"):
                continue
            stream(pubs[0], (0.01, 0.0, 0.0, 0.0), 0.2 + 0.037 * i, rate=200.0)
            node.send_signal(sig)
            stream(pubs[0], (0.01, 0.0, 0.0, 0.0), 0.05, rate=200.0)
            try:
                rc = node.wait(5)
            except subprocess.TimeoutExpired:
                rc = "hung"
        finally:
            stop(node, signal.SIGKILL, 5)
        rows = read_log(log)
        if rc != 0 or rows[-1]["event"] != "shutdown" or rows[-1]["note"] != "signal %d" % sig:
            bad.append((i, sig, rc, rows[-1]["event"], rows[-1]["note"]))
    check(not bad, "%d/%d clean exits with 0 and a final shutdown row %s" % (n - len(bad), n, bad or ""))


def run2(tmp, pubs, poses, master):
    print("\n== run 2: airborne at psi = pi/2, gust along +x, nu_x = 0.1, NaN fault, pose stop, master killed ==")
    psi0 = math.pi / 2
    gust = {"t0": 0.3, "tau": 1.0, "amp": 0.12, "beta_deg": 0.0}
    gfile = os.path.join(tmp, "gusts.json")
    with open(gfile, "w") as f:
        json.dump({"gusts": [gust], "sigma_w": 0.0}, f)
    poses.clear()
    node, log = start_node(
        tmp,
        "run2",
        ["--airborne", "--start", "0", "0", "1", repr(psi0), "--gusts", gfile, "--nan-after", "3.5",
         "--stop-pose-after", "4.5", "--master-timeout", "1.0"],
    )
    cmd = pubs[0]
    try:
        if not wait_for(lambda: cmd.get_num_connections() > 0 and poses.snapshot(), 20, "node (run 2)"):
            return
        stream(cmd, (0.1, 0.0, 0.0, 0.0), 1.5)
        stream(cmd, (0.0, 0.0, 0.0, 0.0), 0.3)
        wait_for(lambda: poses.last() is not None and math.isnan(poses.last()[2]), 5, "NaN poses")
        n_nan = len(poses.snapshot())
        time.sleep(1.5)
        rows = read_log(log)
        ev = [r["event"] for r in rows]
        check("pose_stop" in ev, "log: pose_stop")
        s_stop = float(rows[ev.index("pose_stop")]["stamp"]) if "pose_stop" in ev else 0
        late = [p for p in poses.snapshot() if p[0] > s_stop + 1e-3]
        check(not late, "no poses after --stop-pose-after (%d seen)" % len(late))
        check(node.poll() is None, "node still alive without pose output")
        check(len(poses.snapshot()) >= n_nan, "NaN poses received")
        t_kill = time.monotonic()
        rc_m = stop(master, signal.SIGINT, 10)
        print("  master stopped (rc %s)" % rc_m)
        try:
            rc = node.wait(15)
        except subprocess.TimeoutExpired:
            rc = None
        check(rc == 0, "node exits with 0 once the master is gone (rc %s after %.1f s)" % (rc, time.monotonic() - t_kill))
    finally:
        stop(node, signal.SIGTERM, 5)

    rows = read_log(log)
    ev = [r["event"] for r in rows]
    check(ev[-1] == "shutdown" and rows[-1]["note"] == "master gone", "log ends with shutdown 'master gone'")
    check("airborne" in ev and "nan_start" in ev, "log: airborne, nan_start")
    s_fly = float(rows[ev.index("airborne")]["stamp"])
    s_nan = float(rows[ev.index("nan_start")]["stamp"])
    P = poses.snapshot()
    nanp = [p for p in P if p[0] > s_nan + 1e-3]
    check(nanp and all(all(math.isnan(v) for v in (p[2], p[3], p[4])) and math.isnan(p[6].transform.rotation.w) for p in nanp),
          "%d poses after --nan-after, all NaN" % len(nanp))
    good = [p for p in P if p[0] < s_nan - 1e-3]
    check(all(not math.isnan(p[2]) for p in good), "no NaN before --nan-after")
    # Commands from the log, gust in wind time (since the 'airborne' instant).
    cmds = [(float(r["stamp"]) - s_fly, float(r["nu_x"])) for r in rows if r["event"] == "cmd"]

    def nu_fn(t):
        v = 0.0
        for tc, n in cmds:
            if tc <= t:
                v = n
            else:
                break
        return (v, 0.0)

    def force_fn(t):
        if gust["t0"] <= t <= gust["t0"] + gust["tau"]:
            g = 0.5 * gust["amp"] * (1 - math.cos(2 * math.pi * (t - gust["t0"]) / gust["tau"]))
            b = math.radians(gust["beta_deg"])
            return (g * math.cos(b), g * math.sin(b))
        return (0.0, 0.0)

    t_end = s_nan - s_fly
    ref = reference_xy(psi0, nu_fn, force_fn, t_end + 0.1)
    worst = [0.0, 0.0]
    for p in good:
        want = ref(p[0] - s_fly)
        worst = [max(worst[0], abs(p[2] - want[0])), max(worst[1], abs(p[3] - want[1]))]
    xe, ye = ref(t_end)
    last = good[-1]
    print("  at t = %.2f s: x %.4f (ref %.4f), y %.4f (ref %.4f), z %.6f, psi %.6f"
          % (last[0] - s_fly, last[2], ref(last[0] - s_fly)[0], last[3], ref(last[0] - s_fly)[1], last[4], last[5]))
    check(xe > 0.05, "gust along +x pushed the drone +x (ref %.3f m)" % xe)
    check(ye > 0.3 and last[3] > 0.3, "nu_x at psi = pi/2 moved it along +y")
    check(worst[0] < 0.005, "x(t) within 5 mm of the reference (worst %.4f m)" % worst[0])
    check(worst[1] < 0.02, "y(t) within 0.02 m of the reference (worst %.4f m)" % worst[1])
    check(max(abs(p[4] - 1.0) for p in good) < 1e-9 and max(abs(p[5] - psi0) for p in good) < 1e-9, "z and psi held")


def main():
    try:
        import rospy  # noqa: F401
        from geometry_msgs.msg import TransformStamped  # noqa: F401
        from std_msgs.msg import Empty  # noqa: F401
    except ImportError as e:
        print("ROS 1 Python modules missing (%s): see tests/ros/README.md; run with /usr/bin/python3" % e)
        return 2
    tmp = tempfile.mkdtemp(prefix="sim_bebop_check_")
    print("work dir " + tmp)
    master = None
    try:
        master = start_master(tmp)
        import rospy
        from geometry_msgs.msg import TransformStamped, Twist
        from std_msgs.msg import Empty

        rospy.init_node("check_node", disable_signals=True)
        poses = Poses()
        rospy.Subscriber("/vicon/bebop/bebop", TransformStamped, poses.cb, queue_size=1000, tcp_nodelay=True)
        pubs = (
            rospy.Publisher("/bebop/cmd_vel", Twist, queue_size=100, tcp_nodelay=True),
            rospy.Publisher("/bebop/takeoff", Empty, queue_size=10, latch=False),
            rospy.Publisher("/bebop/land", Empty, queue_size=10, latch=False),
        )
        run1(tmp, pubs, poses)
        run_sigterm(tmp, pubs, poses, 6)
        run2(tmp, pubs, poses, master)
        rospy.signal_shutdown("done")
    finally:
        stop(master, signal.SIGINT, 10)
    keep = bool(FAILS) or "--keep" in sys.argv[1:]
    print("\n%s (%d failed check(s))%s" % ("FAIL" if FAILS else "PASS", len(FAILS), "; logs in " + tmp if keep else ""))
    for f in FAILS:
        print("  failed: " + f)
    if not keep:
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
