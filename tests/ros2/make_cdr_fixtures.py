#!/usr/bin/env python3
"""Writes tests/fixtures/ros2_cdr.json: the ROS 2 messages the adapter speaks, serialised by Eclipse Cyclone DDS
(`cyclonedds` package, the stand-in's types in tests/ros2/standin.py), with the exact values that
runtime/tests/ros2_cdr.rs builds on the Rust side. That test checks both ways: RustDDS's CDR of the Rust
structs equals these bytes, and these bytes decode to the Rust values.

    python3 tests/ros2/make_cdr_fixtures.py            # rewrite the fixture
    python3 tests/ros2/make_cdr_fixtures.py --check    # fail if the committed fixture differs (tests/ros2/run.sh)
"""

import json
import os
import sys
from dataclasses import dataclass

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from standin import (  # noqa: E402
    Empty, Header, Point, Pose, PoseStamped, Quaternion, Time, Transform, TransformStamped, Twist, Vector3,
)
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import array, float64  # noqa: E402


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header
    twist: Twist


def samples():
    hdr = Header(Time(12, 345678901), "world")
    pose = Pose(Point(1.5, -2.25, 0.75), Quaternion(0.0, 0.0, 0.3826834323650898, 0.9238795325112867))
    tw = Twist(Vector3(0.1, -0.2, 0.3), Vector3(0.0, 0.0, -0.4))
    return [
        ("PoseStamped", PoseStamped(hdr, pose)),
        ("TransformStamped", TransformStamped(hdr, "bebop", Transform(Vector3(1.5, -2.25, 0.75), pose.orientation))),
        ("Twist", tw),
        ("TwistStamped", TwistStamped(Header(Time(-3, 7), "odom"), tw)),
        ("Empty", Empty(0)),
        (
            "Odometry",
            Odometry(
                Header(Time(1, 2), "odom"),
                "base_link",
                PoseWithCovariance(pose, [i * 0.5 for i in range(36)]),
                TwistWithCovariance(tw, [-i * 0.25 for i in range(36)]),
            ),
        ),
    ]


def main():
    out = {name: {"type_name": type(m).__idl_typename__, "cdr": m.serialize().hex()} for name, m in samples()}
    text = json.dumps(out, indent=1, sort_keys=True) + "\n"
    path = os.path.join(HERE, "..", "fixtures", "ros2_cdr.json")
    if "--check" in sys.argv:
        with open(path) as f:
            if f.read() != text:
                sys.exit("tests/fixtures/ros2_cdr.json differs from what Cyclone DDS makes now: rerun "
                         "tests/ros2/make_cdr_fixtures.py and look at the change")
        print("ros2_cdr.json: Cyclone DDS makes the committed bytes")
        return
    with open(path, "w") as f:
        f.write(text)
    print("wrote", os.path.normpath(path))


if __name__ == "__main__":
    main()
