//! The ROS 2 adapter file (`--adapter FILE.ron`, docs/adapters.md "ROS 2"): domain, node, discovery, and per
//! topic its name, message type and QoS. Everything is checked at load, before a socket is opened: a type the
//! adapter cannot speak, a name ROS 2 would reject, a QoS value out of range are errors at the file's line and
//! column.

use super::msg::{Odometry, PoseStamped, RosMsg, TransformStamped, TwistStamped};
use crate::scenario::Safety;
use ctrlgraph_core::source::{SourceFile, Span};
use ctrlgraph_core::{Code, Diagnostic, SourceFileExt};
use serde::Deserialize;
use std::path::Path;

/// The adapter file; every field has the default a Bebop 2 under bebop_autonomy (ROS 2 port) and a Vicon
/// bridge use.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// ROS domain id (`ROS_DOMAIN_ID`), 0–232.
    pub domain_id: u16,
    /// Node name: letters, digits, underscores, not starting with a digit.
    pub node_name: String,
    /// Namespace of relative topic names (`""` or `/a/b`).
    pub namespace: String,
    /// Which networks DDS discovers peers and sends on.
    pub discovery: Discovery,
    /// The tracker's pose.
    pub pose: PoseTopic,
    /// A measured velocity (optional; otherwise the flight estimates it from the pose). An `Odometry` pose topic
    /// gives both and needs none.
    pub velocity: Option<VelocityTopic>,
    /// Velocity command (`geometry_msgs/msg/Twist`: ν → linear.x/y/z, angular.z).
    pub cmd: Topic,
    /// Takeoff (`std_msgs/msg/Empty`).
    pub takeoff: Topic,
    /// Land (`std_msgs/msg/Empty`).
    pub land: Topic,
    /// Timing and safety (the same fields as ROS 1 and the simulated flight).
    pub safety: Safety,
    /// The file it was read from, fingerprinted as it was parsed (the summary's `inputs`).
    #[serde(skip)]
    pub source: Option<ctrlgraph_core::files::Input>,
}

/// Where DDS looks for peers.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub enum Discovery {
    /// The DDS default: SPDP multicast on every interface (a lab network with the robot on it).
    Standard,
    /// This host only: every interface but 127.0.0.1 is left out of multicast and of the locators announced, and
    /// discovery goes to 127.0.0.1 by unicast (a robot stack running on the same computer; the tests).
    Loopback,
    /// Only the interfaces with these addresses (e.g. `["192.168.42.10"]`, the Bebop's Wi-Fi).
    Interfaces(Vec<String>),
}

/// Reliability, as ROS 2 QoS profiles name it.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum Reliability {
    /// Samples may be lost; a best-effort reader matches every writer.
    BestEffort,
    /// Lost samples are resent; a reliable reader does not match a best-effort writer.
    Reliable,
}

/// Durability.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum Durability {
    /// Only samples written after a reader matched.
    Volatile,
    /// A late-joining reader gets the last `depth` samples.
    TransientLocal,
}

/// One topic's QoS (history is always KEEP_LAST `depth`).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Qos {
    pub reliability: Reliability,
    #[serde(default = "volatile")]
    pub durability: Durability,
    /// History depth, 1–10 000.
    pub depth: u32,
    /// Deadline (ms): the period within which a sample is expected; `None` for none.
    #[serde(default)]
    pub deadline_ms: Option<f64>,
}

fn volatile() -> Durability {
    Durability::Volatile
}

impl Qos {
    /// ROS 2's `SensorDataQoS`: best effort, volatile, a short history.
    pub const SENSOR: Qos = Qos {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        depth: 5,
        deadline_ms: None,
    };
    /// ROS 2's default publisher QoS: reliable, volatile, depth 10.
    pub const DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
        deadline_ms: None,
    };
}

/// A topic the adapter writes.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Topic {
    pub topic: String,
    #[serde(default = "default_qos")]
    pub qos: Qos,
}

fn default_qos() -> Qos {
    Qos::DEFAULT
}

fn sensor_qos() -> Qos {
    Qos::SENSOR
}

/// The pose topic.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseTopic {
    pub topic: String,
    /// `geometry_msgs/msg/PoseStamped`, `geometry_msgs/msg/TransformStamped` or `nav_msgs/msg/Odometry`.
    #[serde(rename = "type")]
    pub msg: String,
    #[serde(default = "sensor_qos")]
    pub qos: Qos,
    /// When set, a sample whose `header.frame_id` differs is dropped and counted (`pose_wrong_frame`).
    #[serde(default)]
    pub frame_id: Option<String>,
}

/// The velocity topic.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityTopic {
    pub topic: String,
    /// `geometry_msgs/msg/TwistStamped` or `nav_msgs/msg/Odometry`.
    #[serde(rename = "type")]
    pub msg: String,
    #[serde(default = "sensor_qos")]
    pub qos: Qos,
}

/// The message types a pose or velocity topic may carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InMsg {
    PoseStamped,
    TransformStamped,
    Odometry,
    TwistStamped,
}

impl InMsg {
    const POSE: [InMsg; 3] = [InMsg::PoseStamped, InMsg::TransformStamped, InMsg::Odometry];
    const VELOCITY: [InMsg; 2] = [InMsg::TwistStamped, InMsg::Odometry];

    /// `package/msg/Name`.
    pub fn ros_name(self) -> &'static str {
        match self {
            InMsg::PoseStamped => PoseStamped::ROS_NAME,
            InMsg::TransformStamped => TransformStamped::ROS_NAME,
            InMsg::Odometry => Odometry::ROS_NAME,
            InMsg::TwistStamped => TwistStamped::ROS_NAME,
        }
    }

    /// The DDS type name.
    pub fn type_name(self) -> &'static str {
        match self {
            InMsg::PoseStamped => PoseStamped::TYPE_NAME,
            InMsg::TransformStamped => TransformStamped::TYPE_NAME,
            InMsg::Odometry => Odometry::TYPE_NAME,
            InMsg::TwistStamped => TwistStamped::TYPE_NAME,
        }
    }

    /// Reads `package/msg/Name` (or the ROS 1 style `package/Name`) among `allowed`.
    fn parse(s: &str, allowed: &[InMsg]) -> Option<InMsg> {
        let full = match s.split('/').collect::<Vec<_>>()[..] {
            [pkg, name] => format!("{pkg}/msg/{name}"),
            _ => s.to_string(),
        };
        allowed.iter().copied().find(|m| m.ros_name() == full)
    }
}

impl Default for Ros2Config {
    fn default() -> Self {
        Ros2Config {
            domain_id: 0,
            node_name: "ctrlgraph".into(),
            namespace: String::new(),
            discovery: Discovery::Standard,
            pose: PoseTopic {
                topic: "/vicon/bebop/bebop".into(),
                msg: TransformStamped::ROS_NAME.into(),
                qos: Qos::SENSOR,
                frame_id: None,
            },
            velocity: None,
            cmd: Topic {
                topic: "/bebop/cmd_vel".into(),
                qos: Qos::DEFAULT,
            },
            takeoff: Topic {
                topic: "/bebop/takeoff".into(),
                qos: Qos::DEFAULT,
            },
            land: Topic {
                topic: "/bebop/land".into(),
                qos: Qos::DEFAULT,
            },
            safety: Safety::default(),
            source: None,
        }
    }
}

/// The adapter file, checked: topic names resolved to their DDS names (`rt/…`), message types known.
#[derive(Clone, Debug)]
pub struct Resolved {
    pub cfg: Ros2Config,
    /// Fully qualified ROS names of pose, velocity, cmd, takeoff, land.
    pub pose: String,
    pub pose_msg: InMsg,
    pub velocity: Option<(String, InMsg)>,
    pub cmd: String,
    pub takeoff: String,
    pub land: String,
}

/// The DDS topic of a fully qualified ROS 2 topic name (rmw's `rt` prefix for topics).
pub fn dds_topic(ros_name: &str) -> String {
    format!("rt{ros_name}")
}

const HINT: &str = "see docs/adapters.md (\"ROS 2\") for the adapter file's fields";

/// Reads and checks an adapter file.
pub fn load(path: &Path) -> Result<Resolved, Diagnostic> {
    let text = ctrlgraph_core::files::read_text(path).map_err(|e| {
        Diagnostic::new(
            Code::FileUnreadable,
            format!("cannot read adapter file {}: {e}", path.display()),
        )
    })?;
    let src = SourceFile::new(path, text);
    let mut cfg = ron::Options::default()
        .from_str::<Ros2Config>(&src.text)
        .map_err(|e| src.ron_error(&e, HINT))?;
    cfg.source = Some(crate::flight::adapter_input(path, &src.text));
    resolve(cfg, Some(&src))
}

/// Checks a configuration; errors point into `src` when there is one (the value's first occurrence).
pub fn resolve(cfg: Ros2Config, src: Option<&SourceFile>) -> Result<Resolved, Diagnostic> {
    let bad = |msg: String, hint: &str, needle: &str| {
        let d = Diagnostic::new(Code::BadAdapter, msg).hint(hint.to_string());
        match src {
            Some(f) => d.at(f, locate(f, needle)),
            None => d,
        }
    };
    if cfg.domain_id > 232 {
        return Err(bad(
            format!("domain_id {} is out of range", cfg.domain_id),
            "ROS 2 domain ids are 0-232 (the DDS port formula), 0-101 being safe on every OS",
            "domain_id",
        ));
    }
    if let Err(why) = check_token(&cfg.node_name) {
        return Err(bad(
            format!(
                "node_name `{}` is not a valid ROS 2 node name: {why}",
                cfg.node_name
            ),
            "a node name is letters, digits and underscores, not starting with a digit",
            &format!("\"{}\"", cfg.node_name),
        ));
    }
    if !cfg.namespace.is_empty() {
        if let Err(why) = check_absolute(&cfg.namespace) {
            return Err(bad(
                format!(
                    "namespace `{}` is not a valid ROS 2 namespace: {why}",
                    cfg.namespace
                ),
                "write it as `/a/b` (or \"\" for none)",
                &format!("\"{}\"", cfg.namespace),
            ));
        }
    }
    if let Discovery::Interfaces(list) = &cfg.discovery {
        if list.is_empty() {
            return Err(bad(
                "discovery: Interfaces([]) names no interface".into(),
                "give the addresses of the interfaces to use, e.g. Interfaces([\"192.168.42.10\"]), or Loopback",
                "Interfaces",
            ));
        }
        for a in list {
            if a.parse::<std::net::IpAddr>().is_err() {
                return Err(bad(
                    format!("discovery: `{a}` is not an IP address"),
                    "give an interface's address, e.g. \"192.168.42.10\"",
                    &format!("\"{a}\""),
                ));
            }
        }
    }
    let resolve_topic = |field: &str, topic: &str, qos: &Qos| -> Result<String, Diagnostic> {
        let fq = qualify(topic, &cfg.namespace, &cfg.node_name).map_err(|why| {
            bad(
                format!("{field}: `{topic}` is not a valid ROS 2 topic name: {why}"),
                "a topic name is `/`-separated tokens of letters, digits and underscores (not starting with a \
                 digit, no `__`), absolute (`/bebop/cmd_vel`), relative to the namespace, or `~/…`",
                &format!("\"{topic}\""),
            )
        })?;
        check_qos(qos).map_err(|why| {
            bad(
                format!("{field}: QoS {why}"),
                "history depth is 1-10000; deadline_ms is positive and finite, or None",
                field,
            )
        })?;
        Ok(fq)
    };
    let pose = resolve_topic("pose", &cfg.pose.topic, &cfg.pose.qos)?;
    let pose_msg = InMsg::parse(&cfg.pose.msg, &InMsg::POSE).ok_or_else(|| {
        bad(
            format!("pose: unknown message type `{}`", cfg.pose.msg),
            "the pose topic takes geometry_msgs/msg/PoseStamped, geometry_msgs/msg/TransformStamped or \
             nav_msgs/msg/Odometry",
            &format!("\"{}\"", cfg.pose.msg),
        )
    })?;
    let velocity = match &cfg.velocity {
        None => None,
        Some(v) => {
            let fq = resolve_topic("velocity", &v.topic, &v.qos)?;
            let m = InMsg::parse(&v.msg, &InMsg::VELOCITY).ok_or_else(|| {
                bad(
                    format!("velocity: unknown message type `{}`", v.msg),
                    "the velocity topic takes geometry_msgs/msg/TwistStamped or nav_msgs/msg/Odometry",
                    &format!("\"{}\"", v.msg),
                )
            })?;
            Some((fq, m))
        }
    };
    let cmd = resolve_topic("cmd", &cfg.cmd.topic, &cfg.cmd.qos)?;
    let takeoff = resolve_topic("takeoff", &cfg.takeoff.topic, &cfg.takeoff.qos)?;
    let land = resolve_topic("land", &cfg.land.topic, &cfg.land.qos)?;
    Ok(Resolved {
        cfg,
        pose,
        pose_msg,
        velocity,
        cmd,
        takeoff,
        land,
    })
}

/// Where `needle` first occurs in the file outside a `//` comment (a value or a field name), for a located error.
fn locate(f: &SourceFile, needle: &str) -> Option<Span> {
    f.text
        .match_indices(needle)
        .map(|(offset, _)| offset)
        .find(|&o| {
            let line_start = f.text[..o].rfind('\n').map_or(0, |i| i + 1);
            !f.text[line_start..o].contains("//")
        })
        .map(|offset| Span {
            offset,
            len: needle.len(),
        })
}

fn check_qos(q: &Qos) -> Result<(), String> {
    if !(1..=10_000).contains(&q.depth) {
        return Err(format!("depth {} is out of range", q.depth));
    }
    if let Some(d) = q.deadline_ms {
        if !(d.is_finite() && d > 0.0 && d <= 1e9) {
            return Err(format!("deadline_ms {d} is not a positive, finite time"));
        }
    }
    Ok(())
}

/// One name token: `[A-Za-z_][A-Za-z0-9_]*`, no `__` (rcl's rules).
fn check_token(t: &str) -> Result<(), String> {
    let Some(first) = t.chars().next() else {
        return Err("it is empty".into());
    };
    if first.is_ascii_digit() {
        return Err(format!("`{t}` starts with a digit"));
    }
    if let Some(c) = t
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(format!(
            "`{c}` is not allowed (letters, digits and `_` only)"
        ));
    }
    if t.contains("__") {
        return Err("`__` (a repeated underscore) is reserved".into());
    }
    Ok(())
}

/// An absolute name: `/` then tokens separated by single `/`, no trailing `/`.
fn check_absolute(n: &str) -> Result<(), String> {
    let Some(rest) = n.strip_prefix('/') else {
        return Err("it does not start with `/`".into());
    };
    if rest.is_empty() {
        return Ok(());
    }
    if n.len() > 200 {
        return Err(format!(
            "it is {} characters long (rmw's limit leaves about 200)",
            n.len()
        ));
    }
    for tok in rest.split('/') {
        check_token(tok).map_err(|e| {
            if tok.is_empty() {
                "it has an empty token (`//` or a trailing `/`)".into()
            } else {
                e
            }
        })?;
    }
    Ok(())
}

/// The fully qualified name of `topic`: absolute as is, `~/x` under the node, relative under the namespace.
fn qualify(topic: &str, namespace: &str, node: &str) -> Result<String, String> {
    let ns = namespace.trim_end_matches('/');
    let fq = if topic.starts_with('/') {
        topic.to_string()
    } else if topic == "~" {
        format!("{ns}/{node}")
    } else if let Some(rest) = topic.strip_prefix("~/") {
        format!("{ns}/{node}/{rest}")
    } else {
        format!("{ns}/{topic}")
    };
    if fq == "/" {
        return Err("it names no topic".into());
    }
    check_absolute(&fq)?;
    Ok(fq)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_as_rcl_does() {
        assert_eq!(
            qualify("/bebop/cmd_vel", "/x", "n").unwrap(),
            "/bebop/cmd_vel"
        );
        assert_eq!(qualify("cmd_vel", "/bebop", "n").unwrap(), "/bebop/cmd_vel");
        assert_eq!(qualify("cmd_vel", "", "n").unwrap(), "/cmd_vel");
        assert_eq!(qualify("~/pose", "/lab", "ctrl").unwrap(), "/lab/ctrl/pose");
        assert_eq!(dds_topic("/bebop/cmd_vel"), "rt/bebop/cmd_vel");
        for bad in ["/bebop//cmd", "/bebop/", "/2cmd", "/a b", "/a__b", "/é", ""] {
            assert!(qualify(bad, "", "n").is_err(), "{bad}");
        }
    }

    #[test]
    fn message_types_take_both_spellings_and_only_their_topics() {
        assert_eq!(
            InMsg::parse("geometry_msgs/PoseStamped", &InMsg::POSE),
            Some(InMsg::PoseStamped)
        );
        assert_eq!(
            InMsg::parse("nav_msgs/msg/Odometry", &InMsg::VELOCITY),
            Some(InMsg::Odometry)
        );
        assert_eq!(
            InMsg::parse("geometry_msgs/msg/TwistStamped", &InMsg::POSE),
            None
        );
        assert_eq!(
            InMsg::TransformStamped.type_name(),
            "geometry_msgs::msg::dds_::TransformStamped_"
        );
    }
}
