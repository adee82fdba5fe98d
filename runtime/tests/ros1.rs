//! `--io ros1` end to end, through real ROS 1 topics: a `rosmaster` on a free loopback port, the simulated Bebop
//! node `tests/ros/sim_bebop.py` (rospy; tracker + bebop_autonomy stand-in) and the `ctrlgraph` binary built with
//! the `ros1` feature. Each test asserts the command stream the node logged.
//!
//! Needs the Debian ROS 1 packages (`.ci/run` installs them) and runs only when `CTRLGRAPH_ROS_TESTS=1`:
//!
//! ```sh
//! CTRLGRAPH_ROS_TESTS=1 cargo test -p ctrlgraph --test ros1
//! ```
//!
//! Without the variable every test returns at once and says so on stderr (a machine without ROS cannot run them).
#![cfg(feature = "ros1")]

use std::collections::HashMap;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

static SERIAL: Mutex<()> = Mutex::new(());

fn enabled() -> bool {
    let on = std::env::var("CTRLGRAPH_ROS_TESTS").is_ok_and(|v| v == "1");
    if !on {
        eprintln!("skipped: set CTRLGRAPH_ROS_TESTS=1 (and install the ROS 1 packages, see tests/ros/README.md)");
    }
    on
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ctrlgraph-ros-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Kills the child on drop, so a failing test leaves no process behind.
struct Proc(Child);
impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn signal(p: &Child, sig: &str) {
    let _ = Command::new("kill")
        .args([sig, &p.id().to_string()])
        .status();
}

struct Rig {
    uri: String,
    master: Option<Proc>,
    node: Proc,
    node_log: PathBuf,
    dir: PathBuf,
}

fn ros_env(c: &mut Command, uri: &str) {
    c.env("ROS_MASTER_URI", uri)
        .env("ROS_IP", "127.0.0.1")
        .env_remove("ROS_HOSTNAME")
        .env(
            "ROS_LOG_DIR",
            std::env::temp_dir().join("ctrlgraph-ros-logs"),
        );
}

/// A master on a free port and the simulated Bebop with `node_args`.
fn rig(name: &str, node_args: &[&str]) -> Rig {
    let dir = tmp(name);
    let port = free_port();
    let uri = format!("http://127.0.0.1:{port}");
    let mut m = Command::new("rosmaster");
    m.args(["--core", "-p", &port.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    ros_env(&mut m, &uri);
    let master = Proc(
        m.spawn()
            .expect("rosmaster (apt-get install python3-rosmaster)"),
    );
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "rosmaster did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let node_log = dir.join("node.csv");
    let mut n = Command::new("/usr/bin/python3");
    n.arg(root().join("tests/ros/sim_bebop.py"))
        .args(["--log", node_log.to_str().unwrap(), "--gusts", "s10"])
        .args(node_args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("node.err")).unwrap());
    ros_env(&mut n, &uri);
    let node = Proc(n.spawn().expect("sim_bebop.py"));
    Rig {
        uri,
        master: Some(master),
        node,
        node_log,
        dir,
    }
}

/// The adapter file of a test. The watchdog is 250 ms, not the 50 ms default: on a loaded 2-core CI machine the
/// Python node itself can pause for more than 50 ms (issue 14), and the tracker-loss test checks the watchdog's
/// logic against whatever limit it is given.
fn adapter_file(dir: &Path, pose_timeout_s: f64) -> PathBuf {
    let p = dir.join("adapter.ron");
    std::fs::write(
        &p,
        format!("Ros1Config(safety: (takeoff_s: 0.2, hold_s: 0.5, land_s: 0.5, pose_timeout_s: {pose_timeout_s}))"),
    )
    .unwrap();
    p
}

fn ctrlgraph(r: &Rig, diagram: &str, duration: f64) -> Command {
    ctrlgraph_with(r, diagram, duration, 0.25)
}

fn ctrlgraph_with(r: &Rig, diagram: &str, duration: f64, pose_timeout_s: f64) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"));
    c.current_dir(root())
        .args(["run", diagram, "--io", "ros1", "--master", &r.uri])
        .args([
            "--adapter",
            adapter_file(&r.dir, pose_timeout_s).to_str().unwrap(),
        ])
        .args([
            "--duration",
            &duration.to_string(),
            "--out",
            r.dir.join("out").to_str().unwrap(),
        ]);
    ros_env(&mut c, &r.uri);
    c
}

fn finish(mut r: Rig) -> Vec<HashMap<String, String>> {
    signal(&r.node.0, "-TERM");
    let t0 = Instant::now();
    while r.node.0.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(r.master.take());
    let text = std::fs::read_to_string(&r.node_log).unwrap_or_default();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(String::from)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn f(r: &HashMap<String, String>, k: &str) -> f64 {
    r.get(k).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
}

fn events<'a>(log: &'a [HashMap<String, String>], e: &str) -> Vec<&'a HashMap<String, String>> {
    log.iter()
        .filter(|r| r.get("event").is_some_and(|x| x == e))
        .collect()
}

fn is_zero(r: &HashMap<String, String>) -> bool {
    ["nu_x", "nu_y", "nu_z", "nu_psi"]
        .iter()
        .all(|k| f(r, k) == 0.0)
}

fn show(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn flies_rlqr_like_the_simulated_adapter() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = rig("e2e", &[]);
    let o = ctrlgraph(&r, "graphs/standalone/rlqr.ron", 20.0)
        .output()
        .unwrap();
    let out = r.dir.join("out");
    let log = finish(r);
    assert!(o.status.success(), "{}", show(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let mae = s["metrics"]["mae_m"].as_f64().unwrap();
    let on_time = s["timing"]["on_time_pct"].as_f64().unwrap();
    // The simulated adapter on the same gust profile (S10 gusts, no turbulence: the `gusts` scenario), 20 s.
    let sim = ctrlgraph::run::run(&ctrlgraph::run::RunOptions {
        file: root().join("graphs/standalone/rlqr.ron"),
        scenario: Some("gusts".into()),
        duration: Some(20.0),
        runs: 1,
        out: Some(tmp("e2e-sim")),
        ..Default::default()
    })
    .unwrap();
    let sim_mae = sim.summary.metric("mae_m").unwrap();
    eprintln!("ROS 1: MAE {mae:.4} m (simulated adapter {sim_mae:.4} m), {on_time:.2} % on time, timing {}", s["timing"]);
    assert!(
        (mae - sim_mae).abs() <= 0.3 * sim_mae,
        "ROS MAE {mae} vs simulated {sim_mae}"
    );
    // Lateness (`on_time`) is printed, not asserted: on a shared machine it measures the machine, not the loop
    // (the soak in tests/realtime.rs is the real-time measurement). That every tick ran and was logged is asserted.
    assert_eq!(s["control_ticks"].as_u64(), Some(2000));
    let rows = std::fs::read_to_string(out.join("log.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(Some(rows as u64), s["ticks"].as_u64(), "log rows vs ticks");
    assert_eq!(events(&log, "takeoff").len(), 1);
    assert_eq!(
        events(&log, "land").len(),
        3,
        "each of the three land requests reaches the vehicle"
    );
    assert!(
        events(&log, "cmd").len() >= 1990,
        "{} commands received",
        events(&log, "cmd").len()
    );
}

/// ctrlgraph's own flight log: the columns `wall_s`, `state`, `pose_age_s` of every row.
fn flight_log(out: &Path) -> Vec<(f64, u8, f64)> {
    let text = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|c| *c == n).unwrap();
    let (w, s, a) = (col("wall_s"), col("state"), col("pose_age_s"));
    lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            // Before the first pose the age is infinite.
            let age = v[a].parse().unwrap_or(f64::INFINITY);
            (v[w].parse().unwrap(), v[s].parse().unwrap(), age)
        })
        .collect()
}

/// The tracker stops: the failsafe trips at the first tick whose pose is older than the watchdog limit, zero
/// commands reach the vehicle, and the land request comes `hold_s` later. The exact timing is read from
/// ctrlgraph's log, in the loop's own clock; only the end-to-end check (node to ctrlgraph and back, two processes
/// on a shared machine) has a margin. The limit is 0.25 s, not the 50 ms default, so that a loaded machine pausing
/// the Python node does not trip it before the tracker stops; the logic tested is the same.
#[test]
fn tracker_loss_trips_at_the_watchdog_limit_and_lands_after_the_hold() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (limit, hold) = (0.25, 0.5);
    let r = rig("tracker", &["--stop-pose-after", "4"]);
    let o = ctrlgraph_with(&r, "graphs/standalone/rlqr.ron", 20.0, limit)
        .output()
        .unwrap();
    let out = r.dir.join("out");
    let log = finish(r);
    assert_eq!(o.status.code(), Some(3), "{}", show(&o));
    assert!(show(&o).contains("pose stale"), "{}", show(&o));
    let rows = flight_log(&out);
    let fs = rows.iter().position(|r| r.1 == 3).expect("a failsafe row");
    assert_eq!(rows[fs - 1].1, 2, "flying before the failsafe");
    assert!(
        rows[fs - 1].2 <= limit && rows[fs].2 > limit,
        "{:?} {:?}",
        rows[fs - 1],
        rows[fs]
    );
    let landing = rows.iter().position(|r| r.1 == 4).expect("a landing row");
    let held = |i: usize| rows[i].0 - rows[fs].0;
    assert!(
        held(landing - 1) < hold && held(landing) >= hold,
        "{} {}",
        held(landing - 1),
        held(landing)
    );
    // End to end: zero commands reach the vehicle after the tracker stopped, and nothing else from then on.
    let stop = f(events(&log, "pose_stop")[0], "t");
    let cmds = events(&log, "cmd");
    let first_zero = cmds
        .iter()
        .find(|c| f(c, "t") > stop && is_zero(c))
        .map(|c| f(c, "t"))
        .expect("a zero command");
    // limit + 1 s: the node and ctrlgraph each can be held off the CPU for hundreds of ms on a loaded machine.
    assert!(
        first_zero - stop <= limit + 1.0,
        "zero {:.0} ms after the tracker stopped",
        (first_zero - stop) * 1e3
    );
    assert!(cmds
        .iter()
        .filter(|c| f(c, "t") >= first_zero)
        .all(|c| is_zero(c)));
    assert!(!events(&log, "land").is_empty(), "no land request");
}

#[test]
fn nan_pose_is_a_failsafe() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = rig("nan", &["--nan-after", "4"]);
    let o = ctrlgraph(&r, "graphs/standalone/pid.ron", 20.0)
        .output()
        .unwrap();
    let log = finish(r);
    assert_eq!(o.status.code(), Some(3), "{}", show(&o));
    assert!(show(&o).contains("non-finite pose"), "{}", show(&o));
    assert!(!events(&log, "land").is_empty());
    assert!(events(&log, "cmd")
        .iter()
        .all(|c| ["nu_x", "nu_y", "nu_z", "nu_psi"]
            .iter()
            .all(|k| f(c, k).is_finite())));
}

#[test]
fn master_killed_is_a_failsafe_and_a_clean_exit() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut r = rig("master", &[]);
    let mut child = ctrlgraph(&r, "graphs/standalone/lqr.ron", 30.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    drop(r.master.take());
    // Detection within 1.2 s, hold 0.5 s, land 0.5 s: under 3 s here; 10 s is the margin for a paused VM.
    let exited = wait_exit(&mut child, Duration::from_secs(10), "the master died");
    let o = child.wait_with_output().unwrap();
    let log = finish(r);
    assert_eq!(o.status.code(), Some(3), "{}\n(after {exited:?})", show(&o));
    assert!(show(&o).contains("master"), "{}", show(&o));
    // The commands that still reached the vehicle after the failsafe are zeros.
    let cmds = events(&log, "cmd");
    let last_nonzero = cmds
        .iter()
        .rev()
        .find(|c| !is_zero(c))
        .map(|c| f(c, "t"))
        .unwrap_or(0.0);
    assert!(
        cmds.iter().filter(|c| f(c, "t") > last_nonzero).count() > 5,
        "no zero commands after the master died"
    );
}

#[test]
fn sigint_zeroes_lands_and_keeps_the_log() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = rig("sigint", &[]);
    let mut child = ctrlgraph(&r, "graphs/standalone/rlqr.ron", 30.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    signal(&child, "-INT");
    // Issue 13: in flight, SIGINT ends the process within 2 s (land_s 0.5 s here, at most 1 s after a signal).
    wait_exit(&mut child, Duration::from_secs(2), "SIGINT in flight");
    let o = child.wait_with_output().unwrap();
    let out = r.dir.join("out");
    let log = finish(r);
    assert_eq!(o.status.code(), Some(130), "{}", show(&o));
    let land = events(&log, "land");
    assert!(!land.is_empty(), "no land request after SIGINT");
    let t_land = f(land[0], "t");
    let cmds = events(&log, "cmd");
    assert!(cmds
        .iter()
        .filter(|c| f(c, "t") > t_land)
        .all(|c| is_zero(c)));
    // Sent in the same tick as the land request; they travel on two connections, so the node can see them apart
    // by as much as a loaded machine delays one of them: 0.5 s.
    assert!(
        cmds.iter()
            .any(|c| is_zero(c) && (f(c, "t") - t_land).abs() < 0.5),
        "no zero command with the land"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["interrupted"].as_bool(), Some(true));
    let rows = std::fs::read_to_string(out.join("log.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(
        rows as u64,
        s["ticks"].as_u64().unwrap(),
        "log rows vs ticks"
    );
}

/// Nothing listens on the port: needs no ROS (the error comes before rosrust starts), so not gated.
#[test]
fn unreachable_master_is_a_clear_error_within_seconds() {
    let port = free_port();
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .current_dir(root())
        .args([
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            "ros1",
            "--master",
            &format!("http://127.0.0.1:{port}"),
        ])
        .output()
        .unwrap();
    // Refused at once (the check's deadline is 2 s); 8 s is the margin for a loaded VM starting the process.
    assert!(
        t0.elapsed() < Duration::from_secs(8),
        "took {:?}",
        t0.elapsed()
    );
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("unreachable") && err.contains(&port.to_string()) && err.contains("roscore"),
        "{err}"
    );
}

/// A `rosmaster` on a free port, answering; its URI.
fn master_only(name: &str) -> (Proc, String) {
    let port = free_port();
    let uri = format!("http://127.0.0.1:{port}");
    let mut m = Command::new("rosmaster");
    m.args(["--core", "-p", &port.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    ros_env(&mut m, &uri);
    let master = Proc(
        m.spawn()
            .expect("rosmaster (apt-get install python3-rosmaster)"),
    );
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{name}: rosmaster did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    (master, uri)
}

fn ctrlgraph_bare(uri: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"));
    c.current_dir(root())
        .args([
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            "ros1",
            "--master",
            uri,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    ros_env(&mut c, uri);
    c
}

/// Waits for `child` at most `limit`; how long it took, or a failure naming `what`.
fn wait_exit(child: &mut Child, limit: Duration, what: &str) -> Duration {
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("ctrlgraph still running {limit:?} after {what}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    t0.elapsed()
}

/// Issue 13: a master that accepts TCP but never answers (`kill -STOP`) hung the process. Now the start-up check
/// (`getPid`, 2 s to answer) gives a clear error naming the master and what to do.
#[test]
fn stopped_master_at_start_is_a_clear_error_within_the_timeout() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (master, uri) = master_only("stopped-start");
    signal(&master.0, "-STOP");
    let t0 = Instant::now();
    let o = ctrlgraph_bare(&uri).output().unwrap();
    let took = t0.elapsed();
    drop(master);
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("the ROS master at {uri} did not answer"))
            && err.contains("kill -CONT"),
        "{err}"
    );
    // The check gives up after 2 s; the margin is for a paused or loaded VM (start-up and loading the diagram).
    assert!(took < Duration::from_secs(8), "took {took:?}");
}

/// A stand-in master on a free port that accepts every connection and answers nothing, or (`get_pid`) only `getPid`,
/// as rosmaster does: a stopped master, or one that answers the start-up check and then blocks rosrust's
/// registration (which has no timeout of its own). Returns its URI and the number of calls it holds unanswered.
/// Needs no ROS.
fn fake_master(get_pid: bool) -> (String, Arc<AtomicUsize>) {
    use std::io::{Read, Write};
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let held = Arc::new(AtomicUsize::new(0));
    let h = held.clone();
    std::thread::spawn(move || {
        let mut keep = vec![];
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            let mut req = vec![];
            let mut buf = [0u8; 4096];
            // The headers and the body (Content-Length).
            let complete = |r: &[u8]| {
                let t = String::from_utf8_lossy(r);
                let Some(end) = t.find("\r\n\r\n") else {
                    return false;
                };
                let len = t[..end]
                    .lines()
                    .find_map(|l| {
                        l.to_ascii_lowercase()
                            .strip_prefix("content-length:")
                            .map(|v| v.trim().parse().unwrap_or(0))
                    })
                    .unwrap_or(0usize);
                r.len() >= end + 4 + len
            };
            s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
            while !complete(&req) {
                match s.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => req.extend_from_slice(&buf[..n]),
                }
            }
            if get_pid && String::from_utf8_lossy(&req).contains("<methodName>getPid</methodName>")
            {
                let body = "<?xml version='1.0'?>\n<methodResponse>\n<params>\n<param>\n<value><array><data>\n\
                            <value><int>1</int></value>\n<value><string></string></value>\n\
                            <value><int>4242</int></value>\n</data></array></value>\n</param>\n</params>\n\
                            </methodResponse>\n";
                let _ = write!(
                    s,
                    "HTTP/1.0 200 OK\r\nContent-Type: text/xml\r\nContent-Length: {}\r\n\r\n{body}",
                    body.len()
                );
            } else {
                keep.push(s);
                h.fetch_add(1, Ordering::SeqCst);
            }
        }
    });
    (format!("http://127.0.0.1:{port}"), held)
}

/// Waits until the fake master holds a call: ctrlgraph is then blocked on it, with its signal handlers installed.
fn wait_held(held: &AtomicUsize, what: &str) {
    let t0 = Instant::now();
    while held.load(Ordering::SeqCst) == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "ctrlgraph never called the master ({what})"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// SIGINT while the start-up check waits on a master that does not answer: exit 130 within 2 s of the signal,
/// nothing sent. No ROS needed, so not gated.
#[test]
fn sigint_while_connecting_exits_within_2_s() {
    let (uri, held) = fake_master(false);
    let mut child = ctrlgraph_bare(&uri).spawn().unwrap();
    wait_held(&held, "start-up check");
    signal(&child, "-INT");
    let took = wait_exit(
        &mut child,
        Duration::from_secs(2),
        "SIGINT while connecting",
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}\n(after {took:?})", show(&o));
    assert!(show(&o).contains("nothing was sent"), "{}", show(&o));
}

/// A master that answers the start-up check but then never completes rosrust's registration: a clear error naming
/// it once the registration's 5 s are up (rosrust's calls have no timeout; they run on a helper thread). No ROS
/// needed, so not gated.
#[test]
fn registration_that_never_completes_is_a_clear_error() {
    let (uri, _) = fake_master(true);
    let t0 = Instant::now();
    let o = ctrlgraph_bare(&uri).output().unwrap();
    let took = t0.elapsed();
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("the ROS master at {uri} answered, then did not complete the node's registration within 5 s"))
            && err.contains("hint:"),
        "{err}"
    );
    // 5 s of registration; the margin is for a loaded VM (loading the diagram, starting the process).
    assert!(
        took >= Duration::from_secs(5) && took < Duration::from_secs(12),
        "took {took:?}"
    );
}

/// SIGINT during the registration (blocked on the half-dead master): exit 130 within 2 s of the signal.
#[test]
fn sigint_during_registration_exits_within_2_s() {
    let (uri, held) = fake_master(true);
    let mut child = ctrlgraph_bare(&uri).spawn().unwrap();
    wait_held(&held, "registration");
    signal(&child, "-INT");
    let took = wait_exit(
        &mut child,
        Duration::from_secs(2),
        "SIGINT during the registration",
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}\n(after {took:?})", show(&o));
}

/// Issue 13: a master stopped mid-flight (accepts TCP, never answers) went unnoticed, as the watchdog only
/// connected. Now its `getPid` must come back within 1 s: failsafe naming the master, in stderr and summary.json,
/// then a clean exit (unregistering from the stopped master is given up after 0.5 s).
#[test]
fn master_stopped_mid_flight_is_a_failsafe_naming_it() {
    if !enabled() {
        return;
    }
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut r = rig("master-stop", &[]);
    let mut child = ctrlgraph(&r, "graphs/standalone/lqr.ron", 30.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    signal(&r.master.as_ref().unwrap().0, "-STOP");
    // Detection within 1.2 s, hold 0.5 s, land 0.5 s, teardown ≤ 0.5 s: under 3 s; the margin is for a paused VM.
    let took = wait_exit(
        &mut child,
        Duration::from_secs(15),
        "the master was stopped",
    );
    let o = child.wait_with_output().unwrap();
    let out = r.dir.join("out");
    drop(r.master.take());
    let _ = finish(r);
    assert_eq!(o.status.code(), Some(3), "{}\n(after {took:?})", show(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("stopped answering") && err.contains("getPid"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let why = s["failsafe"].as_str().unwrap_or_default();
    assert!(
        why.contains("vehicle link lost") && why.contains("stopped answering"),
        "{why}"
    );
}
