//! The ROS 1 adapter (`ctrlgraph run FILE --io ros1`, cargo feature `ros1`): the Bebop 2 as the paper flew it,
//! pose from a motion-capture tracker (`geometry_msgs/TransformStamped`), commands to bebop_autonomy
//! (`geometry_msgs/Twist` on `/bebop/cmd_vel`, `std_msgs/Empty` on `/bebop/takeoff` and `/bebop/land`), through
//! rosrust (pure Rust; the message definitions are vendored in `runtime/msg`). The diagram is the same file that
//! flies the simulated Bebop; [`crate::flight::realtime`] paces it and runs the safety state machine.

use super::FlightOutcome;
use crate::flight::realtime::{self, Latest, Link};
use crate::scenario::Safety;
use ctrlgraph_blocks::quad::velocity::yaw_of_quaternion;
use ctrlgraph_core::Code;
use serde::Deserialize;
use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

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
        }
    }
}

/// Reads an adapter file.
pub fn load_config(path: &Path) -> Result<Ros1Config, String> {
    let text = ctrlgraph_core::files::read_text(path)
        .map_err(|e| format!("cannot read adapter file {}: {e}", path.display()))?;
    let src = ctrlgraph_core::source::SourceFile::new(path, text);
    ron::Options::default()
        .from_str::<Ros1Config>(&src.text)
        .map_err(|e| {
            use ctrlgraph_core::SourceFileExt;
            src.ron_error(&e, "see docs/adapters.md for the adapter file's fields")
                .to_string()
        })
}

/// `host:port` of a master URI `http://host:port/`.
fn master_addr(uri: &str) -> Result<String, String> {
    let rest = uri
        .strip_prefix("http://")
        .ok_or_else(|| format!("master URI `{uri}` must look like http://HOST:PORT"))?;
    let hp = rest.trim_end_matches('/');
    if !hp.contains(':') {
        return Err(format!(
            "master URI `{uri}` has no port (the default is 11311)"
        ));
    }
    Ok(hp.to_string())
}

/// Can a TCP connection to the master be opened within `timeout`?
fn reachable(addr: &str, timeout: Duration) -> Result<(), String> {
    let sa = addr
        .to_socket_addrs()
        .map_err(|e| format!("cannot resolve {addr}: {e}"))?
        .next()
        .ok_or_else(|| format!("cannot resolve {addr}"))?;
    TcpStream::connect_timeout(&sa, timeout)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// The live link: subscribers and publishers, and a thread watching the master.
pub struct RosLink {
    pose: Arc<Latest<4>>,
    master_lost: Arc<AtomicBool>,
    cmd: rosrust::Publisher<msg::geometry_msgs::Twist>,
    takeoff: rosrust::Publisher<msg::std_msgs::Empty>,
    land: rosrust::Publisher<msg::std_msgs::Empty>,
    _sub: rosrust::Subscriber,
    uri: String,
    cfg: Ros1Config,
    cmd_errors: u64,
}

impl RosLink {
    /// Connects to the master (a clear error within 2 s if it is not there), subscribes and advertises.
    pub fn connect(cfg: &Ros1Config, master: Option<&str>) -> Result<RosLink, String> {
        let uri = master
            .map(String::from)
            .or_else(|| cfg.master.clone())
            .or_else(|| std::env::var("ROS_MASTER_URI").ok())
            .unwrap_or_else(|| "http://127.0.0.1:11311".into());
        let addr = master_addr(&uri)?;
        reachable(&addr, Duration::from_secs(2)).map_err(|e| {
            format!(
                "error[{code}]: the ROS master at {uri} is unreachable ({e})\n  hint: start it (`roscore`, or \
                 `rosmaster --core -p PORT`), or pass `--master http://HOST:PORT`",
                code = Code::RosMaster,
            )
        })?;
        // rosrust reads its settings from the environment, before the node starts.
        std::env::set_var("ROS_MASTER_URI", &uri);
        let host = addr.rsplit_once(':').map_or("", |(h, _)| h);
        if std::env::var_os("ROS_IP").is_none()
            && std::env::var_os("ROS_HOSTNAME").is_none()
            && (host == "127.0.0.1" || host == "localhost")
        {
            std::env::set_var("ROS_IP", "127.0.0.1");
        }
        rosrust::try_init_with_options(&cfg.node_name, false).map_err(|e| {
            format!(
                "error[{code}]: cannot start the ROS node `{}` on {uri}: {e}",
                cfg.node_name,
                code = Code::RosInit,
            )
        })?;
        let epoch = Instant::now();
        let pose = Arc::new(Latest::<4>::new(epoch));
        let p = pose.clone();
        let sub = rosrust::subscribe(
            &cfg.pose_topic,
            4,
            move |m: msg::geometry_msgs::TransformStamped| {
                let t = &m.transform;
                let (tr, r) = (&t.translation, &t.rotation);
                p.write([tr.x, tr.y, tr.z, yaw_of_quaternion(r.x, r.y, r.z, r.w)]);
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
        // A message published before the driver has connected is lost: give it a moment.
        let wait = Instant::now();
        while wait.elapsed() < Duration::from_secs(2)
            && (cmd.subscriber_count() == 0
                || takeoff.subscriber_count() == 0
                || land.subscriber_count() == 0)
        {
            std::thread::sleep(Duration::from_millis(20));
        }
        let master_lost = Arc::new(AtomicBool::new(false));
        let lost = master_lost.clone();
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(200));
            if reachable(&addr, Duration::from_millis(300)).is_err() {
                lost.store(true, Ordering::Relaxed);
                return;
            }
        });
        Ok(RosLink {
            pose,
            master_lost,
            cmd,
            takeoff,
            land,
            _sub: sub,
            uri,
            cfg: cfg.clone(),
            cmd_errors: 0,
        })
    }
}

fn empty() -> msg::std_msgs::Empty {
    msg::std_msgs::Empty {}
}

impl Link for RosLink {
    fn pose(&self) -> Option<([f64; 4], Instant)> {
        self.pose.read()
    }
    fn send_cmd(&mut self, nu: [f64; 4]) {
        let mut m = msg::geometry_msgs::Twist::default();
        m.linear.x = nu[0];
        m.linear.y = nu[1];
        m.linear.z = nu[2];
        m.angular.z = nu[3];
        if self.cmd.send(m).is_err() {
            self.cmd_errors += 1;
        }
    }
    fn takeoff(&mut self) {
        let _ = self.takeoff.send(empty());
    }
    fn land(&mut self) {
        // Land is the one message that must arrive: send it a few times (bebop_autonomy ignores repeats).
        for _ in 0..3 {
            let _ = self.land.send(empty());
        }
    }
    fn health(&self) -> Result<(), String> {
        if self.master_lost.load(Ordering::Relaxed) {
            Err(format!("the ROS master at {} stopped answering", self.uri))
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
}

/// Exit status of a flight: 0 completed, 3 ended in failsafe, 130 interrupted.
pub fn run(r: &Ros1Run) -> Result<FlightOutcome, String> {
    let cfg = match &r.adapter {
        Some(p) => load_config(p)?,
        None => Ros1Config::default(),
    };
    let loaded = crate::load::load(&r.file, &r.sets, 0).map_err(|d| d.render(false))?;
    let stop = realtime::stop_on_signals()?;
    let mut link = RosLink::connect(&cfg, r.master.as_deref())?;
    let rep = realtime::fly(
        loaded.plan,
        &loaded.flat.metrics,
        &mut link,
        &cfg.safety,
        r.duration,
        &r.out,
        &stop,
    );
    rosrust::shutdown();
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
