//! The ROS 2 message layouts against an independent implementation: `tests/fixtures/ros2_cdr.json` holds the CDR
//! that Eclipse Cyclone DDS makes of each message the adapter speaks (`tests/ros2/make_cdr_fixtures.py`, which
//! `tests/ros2/run.sh` reruns with `--check`). Each message built here with the script's values must encode to
//! those bytes through RustDDS, and those bytes must decode to it; the DDS type names must agree too.
#![cfg(feature = "ros2")]

use ctrlgraph::flight::ros2::msg::*;
use rustdds::no_key::{DeserializerAdapter, SerializerAdapter};
use rustdds::{CDRDeserializerAdapter, CDRSerializerAdapter, RepresentationIdentifier};
use serde::{de::DeserializeOwned, Serialize};
use std::fmt::Debug;

fn fixture() -> serde_json::Value {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/fixtures/ros2_cdr.json"
    );
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

/// Both directions for one message; `type_name` is checked where the type has one of its own.
fn check<M: Serialize + DeserializeOwned + PartialEq + Debug>(
    name: &str,
    m: &M,
    type_name: Option<&str>,
) {
    let f = fixture();
    let entry = &f[name];
    let theirs = unhex(
        entry["cdr"]
            .as_str()
            .unwrap_or_else(|| panic!("{name} not in the fixture")),
    );
    // Cyclone's payload: the 4-byte encapsulation header (CDR little endian, XCDR1, as rmw uses) and the body.
    assert_eq!(&theirs[..4], &[0, 1, 0, 0], "{name}: encapsulation");
    assert_eq!(
        <CDRSerializerAdapter<M> as SerializerAdapter<M>>::output_encoding(),
        RepresentationIdentifier::CDR_LE
    );
    let ours = <CDRSerializerAdapter<M> as SerializerAdapter<M>>::to_bytes(m).unwrap();
    assert_eq!(
        hex(&ours),
        hex(&theirs[4..]),
        "{name}: RustDDS's CDR differs from Cyclone's"
    );
    let back: M = <CDRDeserializerAdapter<M> as DeserializerAdapter<M>>::from_bytes(
        &theirs[4..],
        RepresentationIdentifier::CDR_LE,
    )
    .unwrap();
    assert_eq!(&back, m, "{name}: Cyclone's bytes decode to other values");
    if let Some(t) = type_name {
        assert_eq!(
            entry["type_name"].as_str(),
            Some(t),
            "{name}: DDS type name"
        );
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 12,
            nanosec: 345678901,
        },
        frame_id: "world".into(),
    }
}

fn pose() -> Pose {
    Pose {
        position: Vector3 {
            x: 1.5,
            y: -2.25,
            z: 0.75,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.3826834323650898,
            w: 0.9238795325112867,
        },
    }
}

fn twist() -> Twist {
    Twist {
        linear: Vector3 {
            x: 0.1,
            y: -0.2,
            z: 0.3,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: -0.4,
        },
    }
}

#[test]
fn pose_stamped_matches_cyclone() {
    let m = PoseStamped {
        header: header(),
        pose: pose(),
    };
    check("PoseStamped", &m, Some(PoseStamped::TYPE_NAME));
    // The adapter's pose: yaw of a 45° rotation about z.
    let q = pose4(&m.pose.position, &m.pose.orientation);
    assert_eq!(&q[..3], &[1.5, -2.25, 0.75]);
    assert!(
        (q[3] - std::f64::consts::FRAC_PI_4).abs() < 1e-15,
        "{}",
        q[3]
    );
}

#[test]
fn transform_stamped_matches_cyclone() {
    let p = pose();
    let m = TransformStamped {
        header: header(),
        child_frame_id: "bebop".into(),
        transform: Transform {
            translation: p.position,
            rotation: p.orientation,
        },
    };
    check("TransformStamped", &m, Some(TransformStamped::TYPE_NAME));
}

#[test]
fn twist_and_twist_stamped_match_cyclone() {
    check("Twist", &twist(), Some(Twist::TYPE_NAME));
    let m = TwistStamped {
        header: Header {
            stamp: Time {
                sec: -3,
                nanosec: 7,
            },
            frame_id: "odom".into(),
        },
        twist: twist(),
    };
    check("TwistStamped", &m, Some(TwistStamped::TYPE_NAME));
}

#[test]
fn empty_matches_cyclone() {
    check("Empty", &Empty::default(), Some(Empty::TYPE_NAME));
}

#[test]
fn odometry_with_its_fixed_covariance_arrays_matches_cyclone() {
    let m = Odometry {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "odom".into(),
        },
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: pose(),
            covariance: Covariance(std::array::from_fn(|i| i as f64 * 0.5)),
        },
        twist: TwistWithCovariance {
            twist: twist(),
            covariance: Covariance(std::array::from_fn(|i| f64::from(-(i as i32)) * 0.25)),
        },
    };
    check("Odometry", &m, Some(Odometry::TYPE_NAME));
}

#[test]
fn a_truncated_sample_is_an_error_not_a_pose() {
    let f = fixture();
    let b = unhex(f["PoseStamped"]["cdr"].as_str().unwrap());
    let r = <CDRDeserializerAdapter<PoseStamped> as DeserializerAdapter<PoseStamped>>::from_bytes(
        &b[4..b.len() - 8],
        RepresentationIdentifier::CDR_LE,
    );
    assert!(r.is_err(), "{r:?}");
}
