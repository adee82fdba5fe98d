#!/usr/bin/python3
"""Simulated Parrot Bebop 2 as a ROS 1 node: a Vicon tracker (pose only) plus bebop_autonomy (commands).

The plant is the S1 model of the control spec, written to follow blocks/src/quad/model.rs line by line:

    q = [x, y, z, psi],  q'' = Gamma(psi) nu - D(psi) q' + Xi d
    Gamma(psi) = R(psi) diag(g1, g3, g5, g7)
    D(psi)     = Lambda(psi) R(psi)^T = R(psi) diag(g2, g4, g6, g8) R(psi)^T
    Xi         = diag(1/m, 1/m, 1/m, 1/Iz)
    nu         = clip(cmd, -1, 1), held between commands

integrated by classical RK4 at --rate-sim (default 1 kHz), the disturbance evaluated at every RK4 stage time
(t, t+h/2, t+h/2, t+h) like model::rk4_step, and the S10 wind d = sum_k g_k(t) [cos b_k, sin b_k, 0, 0] + w(t)
(blocks/src/quad/world.rs: gust_shape, Wind::gust_force, Turbulence).

Run with the Debian interpreter (/usr/bin/python3): the Debian ROS packages live in /usr/lib/python3/dist-packages.
See tests/ros/README.md.
"""

import argparse
import collections
import csv
import json
import math
import os
import random
import signal
import sys
import threading
import time

try:
    import rospy
    import rosgraph
    from geometry_msgs.msg import TransformStamped, Twist
    from std_msgs.msg import Empty
except ImportError as e:  # pragma: no cover - environment problem, not a bug
    sys.stderr.write(
        "sim_bebop: cannot import ROS 1 Python modules (%s).\n"
        "Install: apt-get install -y python3-rosmaster python3-rospy python3-rostopic "
        "python3-geometry-msgs ros-geometry-msgs python3-std-msgs ros-std-msgs\n"
        "and run with /usr/bin/python3 (not a pyenv/venv python).\n" % e
    )
    sys.exit(2)

from bebop_model import GAMMA, IZ, MASS, TAU_W, Wind, clip_cmd, load_wind, rk4_step  # noqa: E402


# ---------------------------------------------------------------------------------------------------------------
# The node
# ---------------------------------------------------------------------------------------------------------------

LANDED, FLYING, LANDING = "landed", "flying", "landing"
LOG_COLUMNS = ["t", "stamp", "event", "nu_x", "nu_y", "nu_z", "nu_psi", "applied", "state", "x", "y", "z", "psi", "note"]
ZERO4 = (0.0, 0.0, 0.0, 0.0)


def fmt(v):
    return repr(float(v))


class SimBebop(object):
    def __init__(self, args):
        self.args = args
        self.gamma = GAMMA
        self.xi = (1.0 / MASS, 1.0 / MASS, 1.0 / MASS, 1.0 / IZ)  # model.rs:138-140 xi_diag(MASS, IZ)
        gusts, sigma, tau, seed = ([], None, None, None)
        if args.gusts:
            gusts, sigma, tau, seed = load_wind(args.gusts)
        sigma_w = args.sigma_w if args.sigma_w is not None else (float(sigma) if sigma is not None else 0.0)
        tau_w = args.tau_w if args.tau_w is not None else (float(tau) if tau is not None else TAU_W)
        wseed = args.seed if args.seed is not None else (int(seed) if seed is not None else 0)
        self.wind = Wind(gusts, sigma_w, tau_w, wseed)
        self.h = 1.0 / args.rate_sim
        self.start = tuple(float(v) for v in args.start)
        self.q = self.start
        self.dq = ZERO4
        self.nu = ZERO4
        self.state = LANDED
        self.k = 0  # sim step index; sim time = k * h (s since node start)
        self.t_flight0 = 0.0  # sim time of the last takeoff (wind clock origin by default)
        self.land_t0 = 0.0
        self.land_z0 = 0.0
        self.lock = threading.Lock()
        self.events = collections.deque()  # (t_arrival, stamp, kind, values)
        self.log_file = None
        self.log = None
        self.nan_active = False
        self.pose_stopped = False
        self.shutdown_note = ""
        # Set by the signal handlers and the master watchdog; the main loop then shuts rospy down itself. A plain
        # attribute, not a threading.Event: Event.set() takes a non-reentrant lock, unsafe in a signal handler.
        self.stopping = False

    # -- logging (main thread only) ----------------------------------------------------------------------------

    def open_log(self):
        if self.args.log:
            self.log_file = open(self.args.log, "w", newline="")
            self.log = csv.writer(self.log_file)
            self.log.writerow(LOG_COLUMNS)
            self.log_file.flush()

    def write_log(self, t, stamp, event, nu=None, applied="", note=""):
        if self.log is None:
            return
        vals = [fmt(v) for v in nu] if nu is not None else ["", "", "", ""]
        row = [
            "%.6f" % t,
            "%.6f" % stamp,
            event,
        ] + vals + [applied, self.state] + [fmt(v) for v in self.q] + [note]
        self.log.writerow(row)
        self.log_file.flush()

    def close_log(self):
        if self.log_file is not None:
            try:
                self.log_file.flush()
                os.fsync(self.log_file.fileno())
            except (OSError, ValueError):
                pass
            self.log_file.close()
            self.log_file = None
            self.log = None

    # -- ROS callbacks (rospy threads): only queue, time-stamped on arrival ------------------------------------

    def now(self):
        return time.monotonic() - self.t0

    def _queue(self, kind, values=None):
        stamp = rospy.Time.now().to_sec()
        with self.lock:
            self.events.append((self.now(), stamp, kind, values))

    def on_cmd(self, msg):
        self._queue("cmd", (msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.z))

    def on_takeoff(self, _msg):
        self._queue("takeoff")

    def on_land(self, _msg):
        self._queue("land")

    # -- events, applied in arrival order at the first sim step at or after arrival ----------------------------

    def apply_event(self, t, stamp, kind, values):
        t_step = self.k * self.h
        if kind == "cmd":
            applied = self.state == FLYING
            if applied:
                self.nu = clip_cmd(values)
            self.write_log(t, stamp, "cmd", values, "1" if applied else "0")
        elif kind == "takeoff":
            applied = self.state == LANDED
            if applied:
                self.takeoff(t_step)
            self.write_log(t, stamp, "takeoff", None, "1" if applied else "0")
        elif kind == "land":
            applied = self.state == FLYING
            if applied:
                self.state = LANDING
                self.land_t0 = t_step
                self.land_z0 = self.q[2]
                self.nu = ZERO4
                self.dq = (0.0, 0.0, -self.land_z0 / self.args.land_time if self.args.land_time > 0 else 0.0, 0.0)
            self.write_log(t, stamp, "land", None, "1" if applied else "0")

    def takeoff(self, t_step):
        # Immediate takeoff: hover at the current ground pose (the start pose before the first flight), at rest,
        # held command reset to zero (commands sent before takeoff are ignored, like bebop_autonomy).
        self.state = FLYING
        self.dq = ZERO4
        self.nu = ZERO4
        self.t_flight0 = t_step
        if not self.args.wind_clock_start:
            self.wind.reset()

    def wind_time(self, t):
        return t if self.args.wind_clock_start else t - self.t_flight0

    # -- integration ---------------------------------------------------------------------------------------------

    def step(self):
        """One sim step from t = k h to (k + 1) h."""
        t = self.k * self.h
        if self.state == FLYING:
            wt0 = self.wind_time(t)
            wind = self.wind

            def d(tau):
                return wind.force(wt0 + (tau - t))

            self.q, self.dq = rk4_step(self.q, self.dq, self.nu, t, self.h, self.gamma, self.xi, d)
        elif self.state == LANDING:
            t1 = t + self.h
            T = self.args.land_time
            frac = 1.0 if T <= 0 else min(1.0, (t1 - self.land_t0) / T)
            self.q = (self.q[0], self.q[1], self.land_z0 * (1.0 - frac), self.q[3])
            if frac >= 1.0:
                self.q = (self.q[0], self.q[1], 0.0, self.q[3])
                self.dq = ZERO4
                self.state = LANDED
                self.k += 1
                self.write_log(t1, self.stamp0 + t1, "landed", None, "1")
                return
        self.k += 1

    def advance_to(self, now):
        with self.lock:
            pending = []
            while self.events and self.events[0][0] <= now:
                pending.append(self.events.popleft())
        i = 0
        # Steps whose start time is <= now; events apply before the first step starting at or after their arrival.
        while (self.k + 1) * self.h <= now:
            t_step = self.k * self.h
            while i < len(pending) and pending[i][0] <= t_step:
                self.apply_event(*pending[i])
                i += 1
            self.step()
        # Events that arrived after the last step start: re-queue at the front, in order.
        if i < len(pending):
            with self.lock:
                for ev in reversed(pending[i:]):
                    self.events.appendleft(ev)

    # -- pose -----------------------------------------------------------------------------------------------------

    def make_pose(self):
        m = TransformStamped()
        m.header.stamp = rospy.Time.now()
        m.header.frame_id = self.args.frame
        m.child_frame_id = self.args.child
        tr, rot = m.transform.translation, m.transform.rotation
        if self.nan_active:
            nan = float("nan")
            tr.x = tr.y = tr.z = nan
            rot.x = rot.y = rot.z = rot.w = nan
        else:
            x, y, z, psi = self.q
            tr.x, tr.y, tr.z = x, y, z
            rot.x, rot.y = 0.0, 0.0
            rot.z, rot.w = math.sin(0.5 * psi), math.cos(0.5 * psi)
        return m

    # -- master watchdog ------------------------------------------------------------------------------------------

    def watch_master(self):
        master = rosgraph.Master(rospy.get_name())
        last_ok = time.monotonic()
        while not self.stopping and not rospy.is_shutdown():
            try:
                master.getPid()
                last_ok = time.monotonic()
            except Exception:  # connection refused, timeout, ...: the master is gone
                if time.monotonic() - last_ok > self.args.master_timeout:
                    self.request_stop("master gone")
                    return
            time.sleep(0.25)

    def request_stop(self, note):
        if not self.stopping:
            self.shutdown_note = note
            self.stopping = True

    def on_signal(self, signum, _frame):
        # Only flag it: calling rospy.signal_shutdown() inside a signal handler can deadlock when the main thread
        # was interrupted inside Publisher.publish() (rospy's own handler does exactly that; seen with SIGINT).
        self.request_stop("signal %d" % signum)

    # -- main loop ------------------------------------------------------------------------------------------------

    def run(self):
        a = self.args
        self.open_log()
        # Node clock origin: monotonic time for the simulation, the matching ROS (wall) time for log stamps.
        self.t0 = time.monotonic()
        self.stamp0 = rospy.Time.now().to_sec()
        pub = rospy.Publisher(a.pose_topic, TransformStamped, queue_size=10)
        rospy.Subscriber(a.cmd_topic, Twist, self.on_cmd, queue_size=100, tcp_nodelay=True)
        rospy.Subscriber(a.takeoff_topic, Empty, self.on_takeoff, queue_size=10, tcp_nodelay=True)
        rospy.Subscriber(a.land_topic, Empty, self.on_land, queue_size=10, tcp_nodelay=True)
        self.write_log(0.0, self.stamp0, "start", None, "", "start pose")
        if a.airborne:
            self.takeoff(0.0)
            self.write_log(0.0, self.stamp0, "airborne", None, "1")
        threading.Thread(target=self.watch_master, name="master-watchdog", daemon=True).start()
        period = 1.0 / a.rate_pose
        n_pub = 0
        try:
            while not self.stopping and not rospy.is_shutdown():
                now = self.now()
                self.advance_to(now)
                if a.nan_after is not None and not self.nan_active and now >= a.nan_after:
                    self.nan_active = True
                    self.write_log(now, self.stamp0 + now, "nan_start", None, "1")
                if a.stop_pose_after is not None and not self.pose_stopped and now >= a.stop_pose_after:
                    self.pose_stopped = True
                    self.write_log(now, self.stamp0 + now, "pose_stop", None, "1")
                if not self.pose_stopped:
                    pub.publish(self.make_pose())
                n_pub += 1
                # Next publication on the fixed grid; resynchronise after a stall longer than one period.
                t_next = n_pub * period
                now = self.now()
                if t_next < now - period:
                    n_pub = int(now / period) + 1
                    t_next = n_pub * period
                dt = t_next - now
                if dt > 0:
                    time.sleep(dt)
        except rospy.ROSException:
            pass
        finally:
            note = self.shutdown_note or "shutdown"
            t_end = self.now()
            self.write_log(t_end, self.stamp0 + t_end, "shutdown", None, "", note)
            self.close_log()
            rospy.signal_shutdown(note)


def parse_args(argv):
    p = argparse.ArgumentParser(description="Simulated Bebop 2 (Vicon pose + bebop_autonomy commands), ROS 1.")
    p.add_argument("--gusts", metavar="FILE.json", help="wind file (JSON), or 's10' for the spec's default table")
    p.add_argument("--rate-pose", type=float, default=100.0, help="pose publication rate in Hz (100)")
    p.add_argument("--rate-sim", type=float, default=1000.0, help="RK4 step rate in Hz (1000)")
    p.add_argument("--log", metavar="FILE.csv", help="CSV record of every command and event")
    p.add_argument("--pose-topic", default="/vicon/bebop/bebop")
    p.add_argument("--cmd-topic", default="/bebop/cmd_vel")
    p.add_argument("--takeoff-topic", default="/bebop/takeoff")
    p.add_argument("--land-topic", default="/bebop/land")
    p.add_argument("--frame", default="world", help="header.frame_id of the pose")
    p.add_argument("--child", default="bebop", help="child_frame_id of the pose")
    p.add_argument("--start", nargs=4, type=float, default=[0.0, 0.0, 0.0, 0.0], metavar=("X", "Y", "Z", "PSI"))
    p.add_argument("--nan-after", type=float, metavar="SECONDS", help="fault: NaN poses from this time on")
    p.add_argument("--stop-pose-after", type=float, metavar="SECONDS", help="fault: no poses from this time on")
    p.add_argument("--airborne", action="store_true", help="start flying at the start pose (no takeoff needed)")
    p.add_argument("--land-time", type=float, default=1.0, help="landing descent duration in s (1.0)")
    p.add_argument("--sigma-w", type=float, help="turbulence sigma in N (default 0 = off; spec: 0.015)")
    p.add_argument("--tau-w", type=float, help="turbulence correlation time in s (0.5)")
    p.add_argument("--seed", type=int, help="turbulence seed (0)")
    p.add_argument(
        "--wind-clock-start",
        action="store_true",
        help="gust times count from node start (default: from the last takeoff)",
    )
    p.add_argument("--master-timeout", type=float, default=2.0, help="exit after the master is unreachable this long")
    p.add_argument("--name", default="sim_bebop", help="ROS node name")
    a = p.parse_args(argv)
    if a.rate_pose <= 0 or a.rate_sim <= 0:
        p.error("rates must be positive")
    if not all(math.isfinite(v) for v in a.start):
        p.error("--start must be finite")
    return a


def main():
    args = parse_args(rospy.myargv(argv=sys.argv)[1:])
    try:
        node = SimBebop(args)  # parses the wind file before touching ROS, so a bad file fails fast
    except (OSError, ValueError, TypeError, KeyError) as e:
        sys.stderr.write("sim_bebop: bad --gusts %r: %s\n" % (args.gusts, e))
        return 2
    # disable_signals: rospy's handlers call signal_shutdown() from the signal context, which can deadlock (above).
    rospy.init_node(args.name, anonymous=False, disable_signals=True)
    signal.signal(signal.SIGINT, node.on_signal)
    signal.signal(signal.SIGTERM, node.on_signal)
    node.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
