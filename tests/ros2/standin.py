#!/usr/bin/env python3
"""A stand-in Bebop 2 on ROS 2, written on Eclipse Cyclone DDS (the `cyclonedds` package), a different DDS
implementation than ctrlgraph's RustDDS: the tracker and the driver in one process.

It integrates the S1 model of docs/model.md (tests/ros/bebop_model.py, the same code as the ROS 1 node) at
--rate-sim (1 kHz) in real time, publishes the pose at --rate-pose (100 Hz) as geometry_msgs/msg/PoseStamped (or
TransformStamped) with the ROS 2 type names, takes geometry_msgs/msg/Twist commands and std_msgs/msg/Empty
takeoff/land, and logs every command and event to --log (CSV). Faults on cue: --stop-pose-after S stops the pose;
--pose-reliability reliable|best_effort and --pose-type wrong make the mismatches the tests check; --malformed-every N
adds, on a second participant, a sample on the pose topic every N poses that does not decode as a pose.

Discovery is whatever CYCLONEDDS_URI says (tests/ros2/run.sh: 127.0.0.1 only, no multicast).
"""

import argparse
import csv
import os
import signal
import sys
import time
from dataclasses import dataclass

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "ros"))
from bebop_model import GAMMA, IZ, MASS, clip_cmd, rk4_step  # noqa: E402

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, int32, uint8, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


# The .msg files of common_interfaces, as rosidl maps them to IDL (field order and types are what CDR encodes).
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class Empty(IdlStruct, typename="std_msgs::msg::dds_::Empty_"):
    structure_needs_at_least_one_member: uint8


@dataclass
class Wrong(IdlStruct, typename="geometry_msgs::msg::dds_::PointStamped_"):
    """A pose publisher of the wrong type: DDS matches it with no PoseStamped reader."""

    header: Header
    point: Point


@dataclass
class Garbage(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    """Claims the pose's type name, carries 5 bytes: a malformed pose sample."""

    a: int32
    b: uint8


LANDED, FLYING, LANDING = "landed", "flying", "landing"
ZERO4 = (0.0, 0.0, 0.0, 0.0)
COLUMNS = ["t", "event", "nu_x", "nu_y", "nu_z", "nu_psi", "applied", "state", "x", "y", "z", "psi"]


def quat_of_yaw(psi):
    import math

    return Quaternion(0.0, 0.0, math.sin(psi / 2.0), math.cos(psi / 2.0))


class StandIn:
    def __init__(self, a):
        self.a = a
        self.h = 1.0 / a.rate_sim
        self.q, self.dq, self.nu = tuple(a.start), ZERO4, ZERO4
        self.gamma = GAMMA
        self.xi = (1.0 / MASS, 1.0 / MASS, 1.0 / MASS, 1.0 / IZ)
        self.state = LANDED
        self.k = 0
        self.land_t0 = 0.0
        self.land_z0 = 0.0
        self.stopping = False
        self.log_file = open(a.log, "w", newline="") if a.log else None
        self.log = csv.writer(self.log_file) if self.log_file else None
        if self.log:
            self.log.writerow(COLUMNS)
        dp = DomainParticipant(a.domain)
        reliable = Policy.Reliability.Reliable(duration(milliseconds=100))
        best_effort = Policy.Reliability.BestEffort
        pose_rel = reliable if a.pose_reliability == "reliable" else best_effort
        pose_qos = Qos(pose_rel, Policy.History.KeepLast(5))
        cmd_qos = Qos(reliable, Policy.History.KeepLast(10))
        pose_type = {"PoseStamped": PoseStamped, "TransformStamped": TransformStamped, "wrong": Wrong}[a.pose_type]
        self.pose_type = pose_type
        self.pose_w = DataWriter(dp, Topic(dp, "rt" + a.pose_topic, pose_type), pose_qos)
        self.cmd_r = DataReader(dp, Topic(dp, "rt" + a.cmd_topic, Twist), cmd_qos)
        self.takeoff_r = DataReader(dp, Topic(dp, "rt" + a.takeoff_topic, Empty), cmd_qos)
        self.land_r = DataReader(dp, Topic(dp, "rt" + a.land_topic, Empty), cmd_qos)
        self.garbage_w = None
        if a.malformed_every:
            dp2 = DomainParticipant(a.domain)
            self.garbage_w = DataWriter(dp2, Topic(dp2, "rt" + a.pose_topic, Garbage), pose_qos)

    def now(self):
        return time.monotonic() - self.t0

    def write(self, t, event, nu=None, applied=""):
        if not self.log:
            return
        vals = ["%.17g" % v for v in nu] if nu is not None else ["", "", "", ""]
        self.log.writerow(["%.6f" % t, event] + vals + [applied, self.state] + ["%.17g" % v for v in self.q])
        self.log_file.flush()

    def events(self, t):
        # A writer that goes away reaches a reader as an InvalidSample (the instance's new state), not as a message.
        def valid(samples, ty):
            return [m for m in samples if isinstance(m, ty)]

        for _ in valid(self.takeoff_r.take(N=100), Empty):
            ok = self.state == LANDED
            if ok:
                self.state, self.dq, self.nu = FLYING, ZERO4, ZERO4
            self.write(t, "takeoff", None, "1" if ok else "0")
        for m in valid(self.cmd_r.take(N=1000), Twist):
            nu = (m.linear.x, m.linear.y, m.linear.z, m.angular.z)
            ok = self.state == FLYING
            if ok:
                self.nu = clip_cmd(nu)
            self.write(t, "cmd", nu, "1" if ok else "0")
        for _ in valid(self.land_r.take(N=100), Empty):
            ok = self.state == FLYING
            if ok:
                self.state, self.nu = LANDING, ZERO4
                self.land_t0, self.land_z0 = self.k * self.h, self.q[2]
                self.dq = (0.0, 0.0, -self.land_z0 / self.a.land_time, 0.0)
            self.write(t, "land", None, "1" if ok else "0")

    def step(self):
        t = self.k * self.h
        if self.state == FLYING:
            self.q, self.dq = rk4_step(self.q, self.dq, self.nu, t, self.h, self.gamma, self.xi, lambda _t: ZERO4)
        elif self.state == LANDING:
            frac = min(1.0, (t + self.h - self.land_t0) / self.a.land_time)
            self.q = (self.q[0], self.q[1], self.land_z0 * (1.0 - frac), self.q[3])
            if frac >= 1.0:
                self.state, self.dq = LANDED, ZERO4
        self.k += 1

    def pose(self, t):
        sec = int(t)
        hdr = Header(Time(sec, int((t - sec) * 1e9)), self.a.frame)
        x, y, z, psi = self.q
        if self.pose_type is PoseStamped:
            return PoseStamped(hdr, Pose(Point(x, y, z), quat_of_yaw(psi)))
        if self.pose_type is TransformStamped:
            return TransformStamped(hdr, "bebop", Transform(Vector3(x, y, z), quat_of_yaw(psi)))
        return Wrong(hdr, Point(x, y, z))

    def run(self):
        a = self.a
        self.t0 = time.monotonic()
        self.write(0.0, "start")
        n_pose, stopped = 0, False
        pose_every = max(1, int(round(a.rate_sim / a.rate_pose)))
        while not self.stopping:
            now = self.now()
            self.events(now)
            # Real time: catch up on every step due, so a stalled interpreter does not slow the plant down.
            while self.k * self.h <= now:
                self.step()
                if self.k % pose_every == 0:
                    if a.stop_pose_after is not None and now >= a.stop_pose_after:
                        if not stopped:
                            stopped = True
                            self.write(now, "pose_stop")
                    else:
                        self.pose_w.write(self.pose(now))
                        n_pose += 1
                        if self.garbage_w is not None and n_pose % a.malformed_every == 0:
                            self.garbage_w.write(Garbage(7, 1))
                            self.write(now, "malformed")
            time.sleep(0.0002)
        self.write(self.now(), "shutdown")
        if self.log_file:
            self.log_file.flush()
            os.fsync(self.log_file.fileno())
            self.log_file.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--log", metavar="FILE.csv")
    p.add_argument("--rate-sim", type=float, default=1000.0)
    p.add_argument("--rate-pose", type=float, default=100.0)
    p.add_argument("--pose-topic", default="/vicon/bebop/bebop")
    p.add_argument("--pose-type", choices=["PoseStamped", "TransformStamped", "wrong"], default="PoseStamped")
    p.add_argument("--pose-reliability", choices=["best_effort", "reliable"], default="best_effort")
    p.add_argument("--cmd-topic", default="/bebop/cmd_vel")
    p.add_argument("--takeoff-topic", default="/bebop/takeoff")
    p.add_argument("--land-topic", default="/bebop/land")
    p.add_argument("--frame", default="world")
    p.add_argument("--start", nargs=4, type=float, default=[0.0, 0.0, 0.0, 0.0])
    p.add_argument("--stop-pose-after", type=float, metavar="SECONDS")
    p.add_argument("--malformed-every", type=int, metavar="N")
    p.add_argument("--land-time", type=float, default=1.0)
    s = StandIn(p.parse_args())

    def stop(_sig, _frame):
        s.stopping = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    s.run()


if __name__ == "__main__":
    main()
