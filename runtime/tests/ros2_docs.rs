//! The adapter files that docs/adapters.md ("ROS 2") shows are real: every ```ron block of the section loads and
//! resolves as the adapter would at start-up (no DDS participant is made, so nothing is sent), and the first one,
//! which says "these are the defaults", is the defaults.
#![cfg(feature = "ros2")]

use ctrlgraph::flight::ros2::config::{self, Ros2Config};

fn blocks() -> Vec<String> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/adapters.md"))
        .unwrap();
    let sec = &doc[doc.find("\n## ROS 2\n").expect("a ROS 2 section")..];
    sec.split("```ron\n")
        .skip(1)
        .map(|b| b[..b.find("```").unwrap()].to_string())
        .collect()
}

#[test]
fn every_adapter_file_in_the_ros2_docs_loads() {
    let bs = blocks();
    assert!(bs.len() >= 3, "{} ron blocks", bs.len());
    let dir = std::env::temp_dir().join(format!("cg-ros2-docs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, b) in bs.iter().enumerate() {
        let p = dir.join(format!("block{i}.ron"));
        std::fs::write(&p, b).unwrap();
        if let Err(d) = config::load(&p) {
            panic!(
                "docs/adapters.md, ROS 2 block {i}:\n{b}\n{}",
                d.render(false)
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_documented_defaults_are_the_defaults() {
    let b = &blocks()[0];
    let documented: Ros2Config = ron::from_str(b).unwrap();
    let d = Ros2Config::default();
    assert_eq!(documented.domain_id, d.domain_id);
    assert_eq!(documented.node_name, d.node_name);
    assert_eq!(documented.namespace, d.namespace);
    assert_eq!(documented.discovery, d.discovery);
    assert_eq!(
        (
            &documented.pose.topic,
            &documented.pose.msg,
            documented.pose.qos,
            &documented.pose.frame_id
        ),
        (&d.pose.topic, &d.pose.msg, d.pose.qos, &d.pose.frame_id)
    );
    assert!(documented.velocity.is_none() && d.velocity.is_none());
    for (a, b) in [
        (&documented.cmd, &d.cmd),
        (&documented.takeoff, &d.takeoff),
        (&documented.land, &d.land),
    ] {
        assert_eq!((&a.topic, a.qos), (&b.topic, b.qos));
    }
    let (s, t) = (&documented.safety, &d.safety);
    assert_eq!(
        (
            s.pose_timeout_s,
            s.first_pose_timeout_s,
            s.takeoff_s,
            s.hold_s,
            s.land_s
        ),
        (
            t.pose_timeout_s,
            t.first_pose_timeout_s,
            t.takeoff_s,
            t.hold_s,
            t.land_s
        )
    );
    assert_eq!(
        (
            s.velocity_tau_s,
            s.frozen_pose_s,
            s.max_speed_mps,
            s.max_distance_m
        ),
        (
            t.velocity_tau_s,
            t.frozen_pose_s,
            t.max_speed_mps,
            t.max_distance_m
        )
    );
}
