//! The ROS 2 adapter (`ctrlgraph run FILE --io ros2`, cargo feature `ros2`): pose in from a motion-capture node
//! (`geometry_msgs/msg/PoseStamped`, `TransformStamped` or `nav_msgs/msg/Odometry`), optionally a measured
//! velocity, `geometry_msgs/msg/Twist` out at the diagram's rate, takeoff and land as `std_msgs/msg/Empty`. It
//! speaks DDS/RTPS itself through RustDDS (pure Rust: no ROS 2 installation to build, test or fly), with the
//! message layouts of [`msg`], the topics and QoS of the adapter file ([`config`]), over the link of [`link`].
//! The diagram is the one that flies the simulated Bebop; [`crate::flight::supervisor`] is the same safety
//! state machine as over ROS 1.

pub mod config;
pub mod link;
pub mod msg;

use super::FlightOutcome;
use crate::flight::realtime::{self, fly, Flight};
use crate::flight::{Clock, FlightOptions, Link};
use config::Resolved;
use ctrlgraph_core::Code;
use link::DdsLink;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What `ctrlgraph run --io ros2` needs.
pub struct Ros2Run {
    /// Diagram file.
    pub file: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// Control duration (s).
    pub duration: f64,
    /// Output folder.
    pub out: PathBuf,
    /// `--adapter`.
    pub adapter: Option<PathBuf>,
    /// Logs, live view, real-time scheduling.
    pub options: FlightOptions,
}

/// How long the start-up waits for the driver's subscribers of cmd, takeoff and land before it warns (a sample
/// published before its subscriber matched is lost, as over ROS 1).
const CMD_MATCH_WAIT: Duration = Duration::from_secs(2);
/// How often the start-up looks at what discovery found.
const CHECK_EVERY: Duration = Duration::from_millis(20);

/// Why the start-up did not reach the flight.
#[derive(Debug)]
pub enum StartError {
    /// The message for stderr.
    Error(String),
    /// A signal before anything was sent.
    Interrupted,
}

/// Waits for the first pose, failing fast (and naming the topic) when the pose topic has a QoS mismatch or a
/// publisher of another type, and after `first_pose_timeout_s` when nothing arrives. Then gives the driver's
/// subscribers up to [`CMD_MATCH_WAIT`] to match; a missing one is a warning, returned.
pub fn start(link: &DdsLink, stop: &AtomicBool) -> Result<Vec<String>, StartError> {
    let r = &link.r;
    let t0 = Instant::now();
    let limit = Duration::from_secs_f64(r.cfg.safety.first_pose_timeout_s);
    let topic = |t: &str| format!("{t} (DDS topic {})", config::dds_topic(t));
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(StartError::Interrupted);
        }
        if let Some(q) = link.stats.qos_problem.get() {
            if q.contains(&r.pose) || link.pose().is_none() {
                return Err(StartError::Error(format!(
                    "error[{code}]: {q}\n  hint: set the topic's `qos` in the adapter file (docs/adapters.md, \"ROS 2\"); \
                     `ros2 topic info -v TOPIC` shows what the other side offers; nothing was sent to the vehicle",
                    code = Code::Ros2Topic
                )));
            }
        }
        if link.pose().is_some() {
            break;
        }
        let foreign = link.foreign_pose_types();
        if !foreign.is_empty() {
            return Err(StartError::Error(format!(
                "error[{code}]: the pose topic {} is published with type {}, but the adapter file reads {} ({}): DDS \
                 matches no publisher of another type, so no pose can arrive\n  hint: set `pose: (type: ...)` in \
                 the adapter file to what the tracker publishes (`ros2 topic info -v`); nothing was sent to the \
                 vehicle",
                topic(&r.pose),
                foreign.join(", "),
                r.pose_msg.ros_name(),
                r.pose_msg.type_name(),
                code = Code::Ros2Topic
            )));
        }
        if let Some(why) = link.stats.lost.get() {
            return Err(StartError::Error(format!(
                "error[{}]: {why}",
                Code::Ros2Topic
            )));
        }
        if t0.elapsed() > limit {
            let writers = link.stats.pose_writers.load(Ordering::Relaxed);
            let malformed = link.stats.malformed.load(Ordering::Relaxed);
            let frames = link.stats.wrong_frame.load(Ordering::Relaxed);
            let seen = if malformed > 0 {
                format!(
                    "{malformed} sample(s) arrived that do not decode as {}",
                    r.pose_msg.ros_name()
                )
            } else if frames > 0 {
                format!(
                    "{frames} sample(s) arrived in another frame than `{}`",
                    r.cfg.pose.frame_id.as_deref().unwrap_or("")
                )
            } else if writers > 0 {
                format!("{writers} publisher(s) matched but sent nothing")
            } else {
                "no publisher of this topic was discovered".into()
            };
            return Err(StartError::Error(format!(
                "error[{code}]: no pose on {} within {} s ({seen}); never took off, nothing was sent\n  hint: is the \
                 tracker running on ROS domain {} and reachable (the adapter file's `discovery`)? `ros2 topic hz {}` \
                 on the same network should show it",
                topic(&r.pose),
                r.cfg.safety.first_pose_timeout_s,
                r.cfg.domain_id,
                r.pose,
                code = Code::Ros2Topic
            )));
        }
        std::thread::sleep(CHECK_EVERY);
    }
    let mut warnings = Vec::new();
    let t1 = Instant::now();
    let unmatched = || -> Vec<&str> {
        [&r.cmd, &r.takeoff, &r.land]
            .into_iter()
            .zip(&link.stats.readers)
            .filter(|(_, n)| n.load(Ordering::Relaxed) == 0)
            .map(|(t, _)| t.as_str())
            .collect()
    };
    while !unmatched().is_empty() && t1.elapsed() < CMD_MATCH_WAIT {
        if stop.load(Ordering::Relaxed) {
            return Err(StartError::Interrupted);
        }
        std::thread::sleep(CHECK_EVERY);
    }
    for t in unmatched() {
        warnings.push(format!(
            "warning: no subscriber matched {} within {} s: the vehicle may miss what is sent there",
            topic(t),
            CMD_MATCH_WAIT.as_secs()
        ));
    }
    if let Some(q) = link.stats.qos_problem.get() {
        warnings.push(format!("warning: {q}"));
    }
    Ok(warnings)
}

/// Exit status of a flight: 0 completed, 3 ended in failsafe, 130 interrupted (also while starting).
pub fn run(r: &Ros2Run) -> Result<FlightOutcome, String> {
    let resolved: Resolved = match &r.adapter {
        Some(p) => config::load(p).map_err(|d| d.render(false))?,
        None => {
            config::resolve(config::Ros2Config::default(), None).map_err(|d| d.render(false))?
        }
    };
    let loaded = crate::load::load(&r.file, &r.sets, 0).map_err(|d| d.render(false))?;
    realtime::check_io(&loaded.plan).map_err(|e| format!("error[{}]: {e}", Code::IoBinding))?;
    let stop = realtime::stop_on_signals()?;
    let mut link = DdsLink::open(&resolved)?;
    match start(&link, &stop) {
        Ok(warnings) => {
            for w in warnings {
                eprintln!("{}", ctrlgraph_core::diag::printable(&w));
            }
        }
        Err(StartError::Error(e)) => return Err(e),
        Err(StartError::Interrupted) => {
            return Ok(FlightOutcome::interrupted_before_flight(format!(
                "{}: interrupted while waiting for the first pose on {}; nothing was sent to the vehicle",
                loaded.flat.name, resolved.pose
            )))
        }
    }
    let mut options = r.options.clone();
    options.source =
        Some(crate::record::DiagramSource::of_loaded(&loaded).with(resolved.cfg.source.clone()));
    let flight = Flight {
        plan: loaded.plan,
        metrics: &loaded.flat.metrics,
        safety: resolved.cfg.safety.clone(),
        duration: r.duration,
        out: r.out.clone(),
        stop: &stop,
        clock: Clock::Wall,
        options,
    };
    let rep = fly(flight, &mut link);
    link.close();
    let rep = rep?;
    let t = &rep.summary["timing"];
    let mut line = format!(
        "{}: {} control ticks over ROS 2 (domain {}), {:.2} % on time, {} missed deadlines, start late p50 {:.0} µs / p99 {:.0} µs",
        loaded.flat.name,
        rep.summary["control_ticks"],
        resolved.cfg.domain_id,
        t["on_time_pct"].as_f64().unwrap_or(0.0),
        t["missed_deadlines"],
        t["start_late_us"]["p50"].as_f64().unwrap_or(0.0),
        t["start_late_us"]["p99"].as_f64().unwrap_or(0.0),
    );
    if let Some(m) = rep.summary["metrics"]["mae_m"].as_f64() {
        line.push_str(&format!(", MAE {m:.4} m"));
    }
    let malformed = link.stats.malformed.load(Ordering::Relaxed);
    if malformed > 0 {
        line.push_str(&format!(", {malformed} malformed pose sample(s) dropped"));
    }
    line.push_str(&format!(" → {}", rep.out_dir.display()));
    Ok(FlightOutcome::new(&rep, line, resolved.cfg.safety.hold_s))
}
