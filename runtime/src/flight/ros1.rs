//! The ROS 1 adapter (`ctrlgraph run FILE --io ros1`, cargo feature `ros1`): the Bebop 2 as the paper flew it,
//! pose from a motion-capture tracker (`geometry_msgs/TransformStamped`), commands to bebop_autonomy
//! (`geometry_msgs/Twist` on `/bebop/cmd_vel`, `std_msgs/Empty` on `/bebop/takeoff` and `/bebop/land`), through
//! rosrust (pure Rust; the message definitions are vendored in `runtime/msg`). The diagram is the same file that
//! flies the simulated Bebop; [`crate::flight::realtime`] paces it, and [`crate::flight::supervisor`] is its safety
//! state machine.

use super::FlightOutcome;
use crate::flight::realtime::{self, fly, Flight};
use crate::flight::{Clock, FlightOptions, Latest, Link};
use crate::scenario::Safety;
use ctrlgraph_blocks::quad::velocity::yaw_of_quaternion;
use ctrlgraph_core::Code;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

mod master;
use master::{master_addr, master_error, master_pid, MasterError};

mod msg {
    rosrust::rosmsg_include!(
        geometry_msgs / TransformStamped,
        geometry_msgs / Twist,
        std_msgs / Empty
    );
}

/// The adapter file (`--adapter FILE.ron`, docs/adapters.md); every field has the lab default.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros1Config {
    /// Master URI; `--master` overrides it, `ROS_MASTER_URI` is used when both are absent.
    pub master: Option<String>,
    /// Node name.
    pub node_name: String,
    /// Tracker pose (`geometry_msgs/TransformStamped`).
    pub pose_topic: String,
    /// Velocity command (`geometry_msgs/Twist`: ν → linear.x/y/z, angular.z).
    pub cmd_topic: String,
    /// Takeoff (`std_msgs/Empty`).
    pub takeoff_topic: String,
    /// Land (`std_msgs/Empty`).
    pub land_topic: String,
    /// Timing and safety.
    pub safety: Safety,
    /// The file it was read from, fingerprinted as it was parsed (the summary's `inputs`).
    #[serde(skip)]
    pub source: Option<ctrlgraph_core::files::Input>,
}

impl Default for Ros1Config {
    fn default() -> Self {
        Ros1Config {
            master: None,
            node_name: "ctrlgraph".into(),
            pose_topic: "/vicon/bebop/bebop".into(),
            cmd_topic: "/bebop/cmd_vel".into(),
            takeoff_topic: "/bebop/takeoff".into(),
            land_topic: "/bebop/land".into(),
            safety: Safety::default(),
            source: None,
        }
    }
}

/// Reads an adapter file.
pub fn load_config(path: &Path) -> Result<Ros1Config, String> {
    let text = ctrlgraph_core::files::read_text(path)
        .map_err(|e| format!("cannot read adapter file {}: {e}", path.display()))?;
    let src = ctrlgraph_core::source::SourceFile::new(path, text);
    let mut cfg = ron::Options::default()
        .from_str::<Ros1Config>(&src.text)
        .map_err(|e| {
            use ctrlgraph_core::SourceFileExt;
            src.ron_error(&e, "see docs/adapters.md for the adapter file's fields")
                .to_string()
        })?;
    cfg.source = Some(super::adapter_input(path, &src.text));
    Ok(cfg)
}

/// How long the master has to answer one `getPid` call, at start-up and in the watchdog (s). rosmaster answers in
/// well under a millisecond; a second leaves room for a loaded machine without flying blind for long.
const MASTER_ANSWER: Duration = Duration::from_secs(1);
/// How often the watchdog asks the master (between the end of one answer and the next call).
const WATCH_EVERY: Duration = Duration::from_millis(200);
/// How long the node's registration may take: rosrust's own XML-RPC calls (`/use_sim_time`, registering the
/// subscriber and the publishers) have no timeout, so they run on a helper thread that is abandoned after this.
const REGISTER_TIMEOUT: Duration = Duration::from_secs(5);
/// How long the end of a flight waits for rosrust to unregister from the master (also without a timeout).
const TEARDOWN_TIMEOUT: Duration = Duration::from_millis(500);
/// How often a wait on a helper thread looks at the stop flag.
const STOP_POLL: Duration = Duration::from_millis(20);

/// Runs `f` on a helper thread and waits for it at most `timeout`, returning at once when `stop` is set. `None`
/// when it timed out or was stopped; the thread is then abandoned (it can be stuck in a call without a timeout,
/// and the process exits soon after).
fn bounded<T: Send + 'static>(
    timeout: Duration,
    stop: &AtomicBool,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Waited> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    let t0 = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(Waited::Stopped);
        }
        match rx.recv_timeout(STOP_POLL) {
            Ok(v) => return Ok(v),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) if t0.elapsed() < timeout => {}
            Err(_) => return Err(Waited::TimedOut),
        }
    }
}

/// Why [`bounded`] gave up.
#[derive(Debug, PartialEq)]
enum Waited {
    TimedOut,
    Stopped,
}

/// How connecting failed: an error to report, or a signal (SIGINT/SIGTERM) before anything was sent.
#[derive(Debug)]
pub enum ConnectError {
    /// The message for stderr.
    Error(String),
    /// Stopped by a signal while connecting; nothing was sent to the vehicle.
    Interrupted,
}

/// The rosrust objects the node holds, made on the registration thread.
struct Endpoints {
    cmd: rosrust::Publisher<msg::geometry_msgs::Twist>,
    takeoff: rosrust::Publisher<msg::std_msgs::Empty>,
    land: rosrust::Publisher<msg::std_msgs::Empty>,
    /// Held for its registration: dropping it unsubscribes.
    _sub: rosrust::Subscriber,
}

/// The live link: subscribers and publishers, and a thread watching the master.
pub struct RosLink {
    pose: Arc<Latest<4>>,
    /// Set once by the watchdog: why the master is lost.
    master_lost: Arc<OnceLock<String>>,
    /// Tells the watchdog to end.
    watch_done: Arc<AtomicBool>,
    ends: Option<Endpoints>,
    uri: String,
    cfg: Ros1Config,
    /// Publishes that failed (commands, takeoff, land).
    send_errors: u64,
}

impl RosLink {
    /// Connects to the master (a clear error within 2 s if it is not there or does not answer), subscribes and
    /// advertises (given up after [`REGISTER_TIMEOUT`]). Returns early with [`ConnectError::Interrupted`] once
    /// `stop` is set.
    pub fn connect(
        cfg: &Ros1Config,
        master: Option<&str>,
        stop: &AtomicBool,
    ) -> Result<RosLink, ConnectError> {
        let uri = master
            .map(String::from)
            .or_else(|| cfg.master.clone())
            .or_else(|| std::env::var("ROS_MASTER_URI").ok())
            .unwrap_or_else(|| "http://127.0.0.1:11311".into());
        let addr = master_addr(&uri).map_err(ConnectError::Error)?;
        let interrupted = |w: Waited, timed_out: String| match w {
            Waited::Stopped => ConnectError::Interrupted,
            Waited::TimedOut => ConnectError::Error(timed_out),
        };
        // Our own bounded call first: rosrust's would wait forever on a master that accepts and never answers.
        let a = addr.clone();
        let check = Duration::from_secs(2);
        bounded(check + Duration::from_millis(500), stop, move || {
            master_pid(&a, check)
        })
        .map_err(|w| {
            interrupted(
                w,
                master_error(&uri, &MasterError::NoAnswer("timed out".into())),
            )
        })?
        .map_err(|e| ConnectError::Error(master_error(&uri, &e)))?;
        // rosrust reads its settings from the environment, before the node starts.
        std::env::set_var("ROS_MASTER_URI", &uri);
        let host = addr.rsplit_once(':').map_or("", |(h, _)| h);
        if std::env::var_os("ROS_IP").is_none()
            && std::env::var_os("ROS_HOSTNAME").is_none()
            && (host == "127.0.0.1" || host == "localhost")
        {
            std::env::set_var("ROS_IP", "127.0.0.1");
        }
        let epoch = Instant::now();
        let pose = Arc::new(Latest::<4>::new(epoch));
        let (p, c, u) = (pose.clone(), cfg.clone(), uri.clone());
        let ends = bounded(REGISTER_TIMEOUT, stop, move || register(&c, &u, p))
            .map_err(|w| {
                interrupted(
                    w,
                    format!(
                        "error[{code}]: the ROS master at {uri} answered, then did not complete the node's \
                         registration within {} s (it stopped or is overloaded)\n  hint: check it with \
                         `rosnode list`; restart it (`roscore`, or `rosmaster --core -p PORT`) and try again",
                        REGISTER_TIMEOUT.as_secs(),
                        code = Code::RosMaster,
                    ),
                )
            })?
            .map_err(ConnectError::Error)?;
        // A message published before the driver has connected is lost: give it a moment.
        let wait = Instant::now();
        while wait.elapsed() < Duration::from_secs(2)
            && (ends.cmd.subscriber_count() == 0
                || ends.takeoff.subscriber_count() == 0
                || ends.land.subscriber_count() == 0)
        {
            if stop.load(Ordering::Relaxed) {
                return Err(ConnectError::Interrupted);
            }
            std::thread::sleep(STOP_POLL);
        }
        let (master_lost, watch_done) = watch_master(addr, uri.clone());
        Ok(RosLink {
            pose,
            master_lost,
            watch_done,
            ends: Some(ends),
            uri,
            cfg: cfg.clone(),
            send_errors: 0,
        })
    }

    /// Ends the node: the publishers and the subscriber unregister from the master and rosrust shuts down, on a
    /// helper thread given [`TEARDOWN_TIMEOUT`] (a stopped master would hold an unregister call forever).
    pub fn close(&mut self) {
        self.watch_done.store(true, Ordering::Relaxed);
        if let Some(ends) = self.ends.take() {
            let never = AtomicBool::new(false);
            let _ = bounded(TEARDOWN_TIMEOUT, &never, move || {
                drop(ends);
                rosrust::shutdown();
            });
        }
    }
}

/// The in-flight watchdog: a thread that asks the master at `addr` for its pid every [`WATCH_EVERY`] and, the first
/// time it gets no answer within [`MASTER_ANSWER`], sets the returned reason (the link's `health`) and ends. The
/// flag stops it.
fn watch_master(addr: String, uri: String) -> (Arc<OnceLock<String>>, Arc<AtomicBool>) {
    let master_lost = Arc::new(OnceLock::new());
    let watch_done = Arc::new(AtomicBool::new(false));
    let (lost, done) = (master_lost.clone(), watch_done.clone());
    std::thread::spawn(move || {
        while !done.load(Ordering::Relaxed) {
            std::thread::sleep(WATCH_EVERY);
            if let Err(e) = master_pid(&addr, MASTER_ANSWER) {
                let _ = lost.set(format!(
                    "the ROS master at {uri} stopped answering: getPid {e} (checked every {} ms, {} ms to answer)",
                    WATCH_EVERY.as_millis(),
                    MASTER_ANSWER.as_millis()
                ));
                return;
            }
        }
    });
    (master_lost, watch_done)
}

/// Starts the node, subscribes to the pose and advertises the commands: rosrust's calls to the master, which
/// can block forever (run by [`RosLink::connect`] on a helper thread).
fn register(cfg: &Ros1Config, uri: &str, pose: Arc<Latest<4>>) -> Result<Endpoints, String> {
    rosrust::try_init_with_options(&cfg.node_name, false).map_err(|e| {
        format!(
            "error[{code}]: cannot start the ROS node `{}` on {uri}: {e}",
            cfg.node_name,
            code = Code::RosInit,
        )
    })?;
    let sub = rosrust::subscribe(
        &cfg.pose_topic,
        4,
        move |m: msg::geometry_msgs::TransformStamped| {
            let t = &m.transform;
            let (tr, r) = (&t.translation, &t.rotation);
            pose.write([tr.x, tr.y, tr.z, yaw_of_quaternion(r.x, r.y, r.z, r.w)]);
        },
    )
    .map_err(|e| format!("cannot subscribe to {}: {e}", cfg.pose_topic))?;
    let advertise = |topic: &str| format!("cannot advertise {topic}");
    let cmd = rosrust::publish(&cfg.cmd_topic, 4)
        .map_err(|e| format!("{}: {e}", advertise(&cfg.cmd_topic)))?;
    let takeoff = rosrust::publish(&cfg.takeoff_topic, 2)
        .map_err(|e| format!("{}: {e}", advertise(&cfg.takeoff_topic)))?;
    // Room for the three land requests sent back to back (a queue of 2 dropped the third).
    let land = rosrust::publish(&cfg.land_topic, 8)
        .map_err(|e| format!("{}: {e}", advertise(&cfg.land_topic)))?;
    Ok(Endpoints {
        cmd,
        takeoff,
        land,
        _sub: sub,
    })
}

fn empty() -> msg::std_msgs::Empty {
    msg::std_msgs::Empty {}
}

impl Link for RosLink {
    fn pose(&self) -> Option<([f64; 4], Instant)> {
        self.pose.read()
    }
    fn send_cmd(&mut self, nu: [f64; 4]) {
        let Some(e) = &self.ends else { return };
        let mut m = msg::geometry_msgs::Twist::default();
        m.linear.x = nu[0];
        m.linear.y = nu[1];
        m.linear.z = nu[2];
        m.angular.z = nu[3];
        if e.cmd.send(m).is_err() {
            self.send_errors += 1;
        }
    }
    fn takeoff(&mut self) {
        if let Some(e) = &self.ends {
            if e.takeoff.send(empty()).is_err() {
                self.send_errors += 1;
            }
        }
    }
    fn land(&mut self) {
        // Land is the one message that must arrive: send it a few times (bebop_autonomy ignores repeats).
        if let Some(e) = &self.ends {
            for _ in 0..3 {
                if e.land.send(empty()).is_err() {
                    self.send_errors += 1;
                }
            }
        }
    }
    fn send_errors(&self) -> u64 {
        self.send_errors
    }
    fn health(&self) -> Result<(), String> {
        if let Some(why) = self.master_lost.get() {
            Err(why.clone())
        } else if !rosrust::is_ok() {
            Err("the ROS node was shut down".into())
        } else {
            Ok(())
        }
    }
    fn describe(&self) -> String {
        format!(
            "ros1 (master {}, pose {}, cmd {}, takeoff {}, land {})",
            self.uri,
            self.cfg.pose_topic,
            self.cfg.cmd_topic,
            self.cfg.takeoff_topic,
            self.cfg.land_topic
        )
    }
}

/// What `ctrlgraph run --io ros1` needs.
pub struct Ros1Run {
    /// Diagram file.
    pub file: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// Control duration (s).
    pub duration: f64,
    /// Output folder.
    pub out: PathBuf,
    /// `--master`.
    pub master: Option<String>,
    /// `--adapter`.
    pub adapter: Option<PathBuf>,
    /// Logs, live view, real-time scheduling (`--record`, `--live`, `--rt-priority`, `--mlockall`); the
    /// diagram's source is set here.
    pub options: FlightOptions,
}

/// Exit status of a flight: 0 completed, 3 ended in failsafe, 130 interrupted (also while connecting).
pub fn run(r: &Ros1Run) -> Result<FlightOutcome, String> {
    let cfg = match &r.adapter {
        Some(p) => load_config(p)?,
        None => Ros1Config::default(),
    };
    let loaded = crate::load::load(&r.file, &r.sets, 0).map_err(|d| d.render(false))?;
    let stop = realtime::stop_on_signals()?;
    let mut link = match RosLink::connect(&cfg, r.master.as_deref(), &stop) {
        Ok(l) => l,
        Err(ConnectError::Error(e)) => return Err(e),
        Err(ConnectError::Interrupted) => {
            return Ok(FlightOutcome::interrupted_before_flight(format!(
                "{}: interrupted while connecting to the ROS master; nothing was sent to the vehicle",
                loaded.flat.name
            )))
        }
    };
    let mut options = r.options.clone();
    options.source =
        Some(crate::record::DiagramSource::of_loaded(&loaded).with(cfg.source.clone()));
    let flight = Flight {
        plan: loaded.plan,
        metrics: &loaded.flat.metrics,
        safety: cfg.safety.clone(),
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
        "{}: {} control ticks over ROS 1 ({}), {:.2} % on time, {} missed deadlines, start late p50 {:.0} µs / p99 {:.0} µs",
        loaded.flat.name,
        rep.summary["control_ticks"],
        link.uri,
        t["on_time_pct"].as_f64().unwrap_or(0.0),
        t["missed_deadlines"],
        t["start_late_us"]["p50"].as_f64().unwrap_or(0.0),
        t["start_late_us"]["p99"].as_f64().unwrap_or(0.0),
    );
    if let Some(m) = rep.summary["metrics"]["mae_m"].as_f64() {
        line.push_str(&format!(", MAE {m:.4} m"));
    }
    line.push_str(&format!(" → {}", rep.out_dir.display()));
    Ok(FlightOutcome::new(&rep, line, cfg.safety.hold_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_returns_the_value_times_out_or_stops() {
        let never = AtomicBool::new(false);
        assert_eq!(bounded(Duration::from_secs(5), &never, || 7), Ok(7));
        let t0 = Instant::now();
        let r = bounded(Duration::from_millis(100), &never, || {
            std::thread::sleep(Duration::from_secs(3))
        });
        assert_eq!(r, Err(Waited::TimedOut));
        assert!(t0.elapsed() < Duration::from_secs(2));
        let stop = AtomicBool::new(true);
        let r = bounded(Duration::from_secs(60), &stop, || {
            std::thread::sleep(Duration::from_secs(3))
        });
        assert_eq!(r, Err(Waited::Stopped));
    }

    fn adapter(name: &str, text: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("ctrlgraph-adapter-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn an_adapter_file_sets_what_it_names_and_keeps_the_documented_defaults() {
        let c = load_config(&adapter(
            "some.ron",
            "Ros1Config(\n    master: Some(\"http://lab-pc:11311\"),\n    cmd_topic: \"/b2/cmd_vel\",\n    \
             safety: (pose_timeout_s: 0.1, hold_s: 1.5),\n)\n",
        ))
        .unwrap();
        assert_eq!(c.master.as_deref(), Some("http://lab-pc:11311"));
        assert_eq!(c.cmd_topic, "/b2/cmd_vel");
        assert_eq!((c.safety.pose_timeout_s, c.safety.hold_s), (0.1, 1.5));
        // The rest as docs/adapters.md lists the defaults.
        assert_eq!(c.node_name, "ctrlgraph");
        assert_eq!(c.pose_topic, "/vicon/bebop/bebop");
        assert_eq!(c.takeoff_topic, "/bebop/takeoff");
        assert_eq!(c.land_topic, "/bebop/land");
        assert_eq!(
            (
                c.safety.first_pose_timeout_s,
                c.safety.takeoff_s,
                c.safety.land_s
            ),
            (5.0, 3.0, 1.0)
        );
        assert_eq!(
            (
                c.safety.frozen_pose_s,
                c.safety.max_speed_mps,
                c.safety.max_distance_m
            ),
            (0.3, 3.0, 5.0)
        );
        let empty = load_config(&adapter("empty.ron", "Ros1Config()")).unwrap();
        assert_eq!((empty.master, empty.safety.pose_timeout_s), (None, 0.05));
    }

    #[test]
    fn a_bad_adapter_file_is_an_error_naming_the_file_line_and_the_docs() {
        let p = adapter(
            "typo.ron",
            "Ros1Config(\n    node_name: \"x\",\n    pose_topik: \"/p\",\n)\n",
        );
        let e = load_config(&p).unwrap_err();
        assert!(
            e.contains("pose_topik") && e.contains("docs/adapters.md"),
            "{e}"
        );
        assert!(e.contains(&format!("{}:3:", p.display())), "{e}");
        let e = load_config(&adapter(
            "bad_safety.ron",
            "Ros1Config(safety: (hold_s: \"long\"))",
        ))
        .unwrap_err();
        assert!(e.contains(":1:") && e.contains("docs/adapters.md"), "{e}");
        let missing = p.with_file_name("absent.ron");
        let e = load_config(&missing).unwrap_err();
        assert!(
            e.starts_with(&format!("cannot read adapter file {}", missing.display())),
            "{e}"
        );
    }
}
