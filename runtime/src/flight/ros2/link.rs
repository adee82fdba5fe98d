//! The live ROS 2 link: a RustDDS participant, one reader thread per subscribed topic, and one sender thread
//! that publishes what the control thread posts. The control thread only stores into atomics and wakes the
//! sender (`Thread::unpark`): serialising CDR and handing it to the DDS event loop allocate and can block on a
//! reliable writer's history, so neither happens on the tick.

use super::config::{dds_topic, Discovery, Durability, InMsg, Qos, Reliability, Resolved};
use super::msg::{
    self, Empty, Odometry, PoseStamped, RosMsg, TransformStamped, Twist, TwistStamped,
};
use crate::flight::{Latest, Link};
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy;
use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, DataReaderStatus, DataWriterStatus,
    DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder, StatusEvented,
    TopicKind,
};
use serde::de::DeserializeOwned;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long a reader thread waits for data before it looks at its status and the stop flag.
const POLL: Duration = Duration::from_millis(5);
/// How long the sender sleeps when nothing is posted (it is woken at once when something is).
const SENDER_IDLE: Duration = Duration::from_millis(20);

/// What the reader threads found, read by the link and the summary.
#[derive(Default)]
pub struct Stats {
    /// Samples that did not decode as the configured type (dropped).
    pub malformed: AtomicU64,
    /// Pose samples with another `header.frame_id` than the adapter file's `frame_id` (dropped).
    pub wrong_frame: AtomicU64,
    /// Pose samples accepted (decoded, in the expected frame); a non-finite one is passed on for the supervisor's
    /// NaN check to trip on.
    pub pose_samples: AtomicU64,
    /// Writers currently matched on the pose topic.
    pub pose_writers: AtomicI64,
    /// Readers currently matched on the command, takeoff and land topics.
    pub readers: [AtomicI64; 3],
    /// The first QoS incompatibility seen, naming the topic (reader or writer side).
    pub qos_problem: OnceLock<String>,
    /// A reader or writer failed for good.
    pub lost: OnceLock<String>,
}

/// What the control thread posts for the sender.
#[derive(Default)]
struct Outbox {
    cmd: [AtomicU64; 4],
    cmd_seq: AtomicU64,
    takeoffs: AtomicU64,
    lands: AtomicU64,
    send_errors: AtomicU64,
}

/// The link `fly` drives.
pub struct DdsLink {
    pose: Arc<Latest<4>>,
    vel: Option<Arc<Latest<4>>>,
    pub(super) stats: Arc<Stats>,
    out: Arc<Outbox>,
    sender: Thread,
    done: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    pub(super) participant: DomainParticipant,
    pub(super) r: Resolved,
}

fn qos_of(q: &Qos) -> QosPolicies {
    let mut b = QosPolicyBuilder::new()
        .reliability(match q.reliability {
            Reliability::BestEffort => policy::Reliability::BestEffort,
            Reliability::Reliable => policy::Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            },
        })
        .durability(match q.durability {
            Durability::Volatile => policy::Durability::Volatile,
            Durability::TransientLocal => policy::Durability::TransientLocal,
        })
        .history(policy::History::KeepLast {
            depth: q.depth as i32,
        });
    if let Some(ms) = q.deadline_ms {
        b = b.deadline(policy::Deadline(rustdds::Duration::from_frac_seconds(
            ms / 1e3,
        )));
    }
    b.build()
}

/// The participant, with discovery restricted as the adapter file says.
fn participant(r: &Resolved) -> Result<DomainParticipant, String> {
    let b = DomainParticipantBuilder::new(r.cfg.domain_id);
    let b = match &r.cfg.discovery {
        Discovery::Standard => b,
        Discovery::Loopback => b
            .with_only_networks([std::net::IpAddr::from([127, 0, 0, 1])])
            .same_host_loopback(true),
        Discovery::Interfaces(list) => b.with_only_networks(
            list.iter()
                .filter_map(|a| a.parse::<std::net::IpAddr>().ok()),
        ),
    };
    b.build().map_err(|e| {
        format!(
            "cannot start the DDS participant on domain {}: {e}",
            r.cfg.domain_id
        )
    })
}

/// A QoS incompatibility as a line naming the topic (ROS and DDS names) and both sides' settings.
fn incompatible(
    topic: &str,
    side: &str,
    policy: impl std::fmt::Debug,
    ours: &QosPolicies,
    theirs: &QosPolicies,
) -> String {
    format!(
        "QoS mismatch on {topic} (DDS topic {}): {side} (policy {policy:?}; ours: {}; theirs: {}); no sample can \
         flow until the adapter file's `qos` matches the other side",
        dds_topic(topic),
        qos_words(ours),
        qos_words(theirs),
    )
}

/// Reliability and durability as ROS 2 users say them.
fn qos_words(q: &QosPolicies) -> String {
    let rel = match q.reliability() {
        Some(policy::Reliability::Reliable { .. }) => "reliable",
        Some(policy::Reliability::BestEffort) => "best effort",
        None => "reliability unset",
    };
    let dur = match q.durability() {
        Some(policy::Durability::Volatile) | None => "volatile",
        Some(policy::Durability::TransientLocal) => "transient local",
        Some(policy::Durability::Transient) => "transient",
        Some(policy::Durability::Persistent) => "persistent",
    };
    format!("{rel}, {dur}")
}

/// What every reader thread shares: the participant, the counters, the stop flag.
struct Ctx<'a> {
    dp: &'a DomainParticipant,
    stats: &'a Arc<Stats>,
    done: &'a Arc<AtomicBool>,
}

/// Starts a reader thread for `M` on `ros_topic`, calling `on` with every decoded sample; `counts_writers` makes
/// it the one that counts the matched publishers (the pose topic's).
fn reader<M: DeserializeOwned + RosMsg + Send + 'static>(
    cx: &Ctx,
    ros_topic: &str,
    q: &Qos,
    counts_writers: bool,
    mut on: impl FnMut(M) + Send + 'static,
) -> Result<JoinHandle<()>, String> {
    let (dp, stats, done) = (cx.dp, cx.stats.clone(), cx.done.clone());
    let qos = qos_of(q);
    let topic = dp
        .create_topic(
            dds_topic(ros_topic),
            M::TYPE_NAME.to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| format!("cannot create the DDS topic for {ros_topic}: {e}"))?;
    let sub = dp
        .create_subscriber(&qos)
        .map_err(|e| format!("cannot subscribe to {ros_topic}: {e}"))?;
    let mut rd: DataReader<M, CDRDeserializerAdapter<M>> = sub
        .create_datareader_no_key(&topic, Some(qos.clone()))
        .map_err(|e| format!("cannot subscribe to {ros_topic}: {e}"))?;
    let name = ros_topic.to_string();
    std::thread::Builder::new()
        .name(format!("ros2 {name}"))
        .spawn(move || {
            let mut poll = match rustdds::mio1::Poll::new() {
                Ok(p) => p,
                Err(e) => {
                    let _ = stats.lost.set(format!("cannot poll {name}: {e}"));
                    return;
                }
            };
            let _ = poll.registry().register(
                &mut rd,
                rustdds::mio1::Token(0),
                rustdds::mio1::Interest::READABLE,
            );
            let mut events = rustdds::mio1::Events::with_capacity(4);
            while !done.load(Ordering::Relaxed) {
                let _ = poll.poll(&mut events, Some(POLL));
                loop {
                    match rd.take_next_sample() {
                        Ok(Some(s)) => on(s.into_value()),
                        Ok(None) => break,
                        // The read pointer moves past a sample that fails to decode: count it and go on.
                        Err(rustdds::dds::result::ReadError::Deserialization { .. }) => {
                            stats.malformed.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(e) => {
                            let _ = stats.lost.set(format!("reading {name} failed: {e}"));
                            return;
                        }
                    }
                }
                while let Some(st) = rd.try_recv_status() {
                    match st {
                        DataReaderStatus::RequestedIncompatibleQos {
                            last_policy_id,
                            requested_qos,
                            offered_qos,
                            ..
                        } => {
                            let _ = stats.qos_problem.set(incompatible(
                                &name,
                                "a publisher offers less than this subscriber requests",
                                last_policy_id,
                                &requested_qos,
                                &offered_qos,
                            ));
                        }
                        DataReaderStatus::SubscriptionMatched { current, .. } if counts_writers => {
                            stats
                                .pose_writers
                                .store(i64::from(current.count()), Ordering::Relaxed);
                        }
                        _ => {}
                    }
                }
            }
        })
        .map_err(|e| format!("cannot start the reader thread of {ros_topic}: {e}"))
}

struct Writers {
    cmd: DataWriter<Twist, CDRSerializerAdapter<Twist>>,
    takeoff: DataWriter<Empty, CDRSerializerAdapter<Empty>>,
    land: DataWriter<Empty, CDRSerializerAdapter<Empty>>,
}

fn writer<M: serde::Serialize + RosMsg>(
    dp: &DomainParticipant,
    ros_topic: &str,
    q: &Qos,
) -> Result<DataWriter<M, CDRSerializerAdapter<M>>, String> {
    let qos = qos_of(q);
    let topic = dp
        .create_topic(
            dds_topic(ros_topic),
            M::TYPE_NAME.to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| format!("cannot create the DDS topic for {ros_topic}: {e}"))?;
    let publisher = dp
        .create_publisher(&qos)
        .map_err(|e| format!("cannot publish on {ros_topic}: {e}"))?;
    publisher
        .create_datawriter_no_key(&topic, Some(qos))
        .map_err(|e| format!("cannot publish on {ros_topic}: {e}"))
}

/// The sender thread: publishes takeoffs, the latest command, then lands, in that order, whenever woken.
fn sender(
    w: Writers,
    out: Arc<Outbox>,
    stats: Arc<Stats>,
    done: Arc<AtomicBool>,
    names: [String; 3],
) -> std::io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("ros2 sender".into())
        .spawn(move || {
            let (mut takeoffs, mut cmds, mut lands) = (0u64, 0u64, 0u64);
            let fail = |n: u64| {
                out.send_errors.fetch_add(n, Ordering::Relaxed);
            };
            let empty = Empty::default();
            loop {
                let t = out.takeoffs.load(Ordering::Acquire);
                while takeoffs < t {
                    takeoffs += 1;
                    if w.takeoff.write(empty, None).is_err() {
                        fail(1);
                    }
                }
                let c = out.cmd_seq.load(Ordering::Acquire);
                if c != cmds {
                    cmds = c;
                    let nu: [f64; 4] =
                        std::array::from_fn(|i| f64::from_bits(out.cmd[i].load(Ordering::Relaxed)));
                    let mut m = Twist::default();
                    (m.linear.x, m.linear.y, m.linear.z, m.angular.z) =
                        (nu[0], nu[1], nu[2], nu[3]);
                    if w.cmd.write(m, None).is_err() {
                        fail(1);
                    }
                }
                let l = out.lands.load(Ordering::Acquire);
                while lands < l {
                    lands += 1;
                    if w.land.write(empty, None).is_err() {
                        fail(1);
                    }
                }
                let writers: [&dyn WriterStatus; 3] = [&w.cmd, &w.takeoff, &w.land];
                for (i, (wr, name)) in writers.into_iter().zip(&names).enumerate() {
                    while let Some(st) = wr.status() {
                        match st {
                            DataWriterStatus::OfferedIncompatibleQos {
                                last_policy_id,
                                requested_qos,
                                offered_qos,
                                ..
                            } => {
                                let _ = stats.qos_problem.set(incompatible(
                                    name,
                                    "a subscriber requests more than this publisher offers",
                                    last_policy_id,
                                    &offered_qos,
                                    &requested_qos,
                                ));
                            }
                            DataWriterStatus::PublicationMatched { current, .. } => {
                                stats.readers[i]
                                    .store(i64::from(current.count()), Ordering::Relaxed);
                            }
                            _ => {}
                        }
                    }
                }
                // Everything posted before `done` was set has been sent above.
                if done.load(Ordering::Acquire)
                    && out.takeoffs.load(Ordering::Acquire) == takeoffs
                    && out.lands.load(Ordering::Acquire) == lands
                    && out.cmd_seq.load(Ordering::Acquire) == cmds
                {
                    return;
                }
                std::thread::park_timeout(SENDER_IDLE);
            }
        })
}

/// A writer's status stream, whatever its message type.
trait WriterStatus {
    fn status(&self) -> Option<DataWriterStatus>;
}

impl<M: serde::Serialize> WriterStatus for DataWriter<M, CDRSerializerAdapter<M>> {
    fn status(&self) -> Option<DataWriterStatus> {
        self.try_recv_status()
    }
}

/// The pose topic's reader: decodes the configured type, drops samples of another frame (counted), writes the
/// pose (and, from odometry, the velocity into `vel`).
fn pose_reader(
    cx: &Ctx,
    r: &Resolved,
    pose: Arc<Latest<4>>,
    vel: Option<Arc<Latest<4>>>,
) -> Result<JoinHandle<()>, String> {
    let frame = r.cfg.pose.frame_id.clone();
    let s = cx.stats.clone();
    // Every accepted sample is counted, the others are counted as in the wrong frame.
    let accept = move |h: &msg::Header| -> bool {
        let ok = frame.as_ref().is_none_or(|f| *f == h.frame_id);
        let c = if ok { &s.pose_samples } else { &s.wrong_frame };
        c.fetch_add(1, Ordering::Relaxed);
        ok
    };
    let (topic, q) = (r.pose.as_str(), &r.cfg.pose.qos);
    match r.pose_msg {
        InMsg::PoseStamped => reader::<PoseStamped>(cx, topic, q, true, move |m| {
            if accept(&m.header) {
                pose.write(msg::pose4(&m.pose.position, &m.pose.orientation));
            }
        }),
        InMsg::TransformStamped => reader::<TransformStamped>(cx, topic, q, true, move |m| {
            if accept(&m.header) {
                pose.write(msg::pose4(&m.transform.translation, &m.transform.rotation));
            }
        }),
        InMsg::Odometry | InMsg::TwistStamped => reader::<Odometry>(cx, topic, q, true, move |m| {
            if accept(&m.header) {
                pose.write(msg::pose4(&m.pose.pose.position, &m.pose.pose.orientation));
                if let Some(v) = &vel {
                    v.write(odom_twist(&m));
                }
            }
        }),
    }
}

impl DdsLink {
    /// Starts the participant, the readers and the writers. Nothing is published until the flight posts.
    pub fn open(r: &Resolved) -> Result<DdsLink, String> {
        let dp = participant(r)?;
        let epoch = Instant::now();
        let stats = Arc::new(Stats::default());
        let done = Arc::new(AtomicBool::new(false));
        let pose = Arc::new(Latest::<4>::new(epoch));
        let odom_vel = matches!(r.pose_msg, InMsg::Odometry) && r.velocity.is_none();
        let vel = (r.velocity.is_some() || odom_vel).then(|| Arc::new(Latest::<4>::new(epoch)));
        let cx = Ctx {
            dp: &dp,
            stats: &stats,
            done: &done,
        };
        let mut threads = vec![pose_reader(
            &cx,
            r,
            pose.clone(),
            vel.clone().filter(|_| odom_vel),
        )?];
        if let (Some((vt, vm)), Some(v)) = (&r.velocity, vel.clone()) {
            let vq = r.cfg.velocity.as_ref().map_or(Qos::SENSOR, |x| x.qos);
            threads.push(match vm {
                InMsg::TwistStamped => reader::<TwistStamped>(&cx, vt, &vq, false, move |m| {
                    let t = &m.twist;
                    v.write([t.linear.x, t.linear.y, t.linear.z, t.angular.z]);
                })?,
                _ => reader::<Odometry>(&cx, vt, &vq, false, move |m| v.write(odom_twist(&m)))?,
            });
        }
        let w = Writers {
            cmd: writer::<Twist>(&dp, &r.cmd, &r.cfg.cmd.qos)?,
            takeoff: writer::<Empty>(&dp, &r.takeoff, &r.cfg.takeoff.qos)?,
            land: writer::<Empty>(&dp, &r.land, &r.cfg.land.qos)?,
        };
        let out = Arc::new(Outbox::default());
        let h = sender(
            w,
            out.clone(),
            stats.clone(),
            done.clone(),
            [r.cmd.clone(), r.takeoff.clone(), r.land.clone()],
        )
        .map_err(|e| format!("cannot start the ROS 2 sender thread: {e}"))?;
        let sender = h.thread().clone();
        threads.push(h);
        Ok(DdsLink {
            pose,
            vel,
            stats,
            out,
            sender,
            done,
            threads,
            participant: dp,
            r: r.clone(),
        })
    }

    /// Writers on the pose topic whose type is not the configured one: `(type name, count)`.
    pub fn foreign_pose_types(&self) -> Vec<String> {
        let want = dds_topic(&self.r.pose);
        let mut v: Vec<String> = self
            .participant
            .discovered_writers()
            .into_iter()
            .filter(|w| w.publication_topic_data.topic_name == want)
            .map(|w| w.publication_topic_data.type_name)
            .filter(|t| t != self.r.pose_msg.type_name())
            .collect();
        v.sort();
        v.dedup();
        v
    }

    /// Sends what is posted, then stops the threads (the participant goes with the link).
    pub fn close(&mut self) {
        self.done.store(true, Ordering::Release);
        self.sender.unpark();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for DdsLink {
    fn drop(&mut self) {
        self.close();
    }
}

/// The velocity of an odometry sample, as the diagram's `vel` [ẋ, ẏ, ż, ψ̇].
fn odom_twist(m: &Odometry) -> [f64; 4] {
    let t = &m.twist.twist;
    [t.linear.x, t.linear.y, t.linear.z, t.angular.z]
}

impl Link for DdsLink {
    fn pose(&self) -> Option<([f64; 4], Instant)> {
        self.pose.read()
    }
    fn velocity(&self) -> Option<[f64; 4]> {
        self.vel.as_ref().and_then(|v| v.read()).map(|(v, _)| v)
    }
    fn send_cmd(&mut self, nu: [f64; 4]) {
        for (a, v) in self.out.cmd.iter().zip(nu) {
            a.store(v.to_bits(), Ordering::Relaxed);
        }
        self.out.cmd_seq.fetch_add(1, Ordering::Release);
        self.sender.unpark();
    }
    fn takeoff(&mut self) {
        self.out.takeoffs.fetch_add(1, Ordering::Release);
        self.sender.unpark();
    }
    fn land(&mut self) {
        // As over ROS 1: land is the message that must arrive, so it goes three times (drivers ignore repeats).
        self.out.lands.fetch_add(3, Ordering::Release);
        self.sender.unpark();
    }
    fn health(&self) -> Result<(), String> {
        match self.stats.lost.get() {
            Some(why) => Err(why.clone()),
            None => Ok(()),
        }
    }
    fn send_errors(&self) -> u64 {
        self.out.send_errors.load(Ordering::Relaxed)
    }
    fn summary(&self) -> Option<(&'static str, serde_json::Value)> {
        let s = &self.stats;
        Some((
            "ros2",
            serde_json::json!({
                "domain_id": self.r.cfg.domain_id,
                "pose_topic": self.r.pose,
                "pose_type": self.r.pose_msg.ros_name(),
                "pose_samples": s.pose_samples.load(Ordering::Relaxed),
                "malformed_samples": s.malformed.load(Ordering::Relaxed),
                "pose_wrong_frame": s.wrong_frame.load(Ordering::Relaxed),
                "qos_problem": s.qos_problem.get(),
            }),
        ))
    }
    fn describe(&self) -> String {
        format!(
            "ros2 (domain {}, pose {} [{}], cmd {}, takeoff {}, land {})",
            self.r.cfg.domain_id,
            self.r.pose,
            self.r.pose_msg.ros_name(),
            self.r.cmd,
            self.r.takeoff,
            self.r.land
        )
    }
}
