//! The real-time loop and its safety state machine (docs/adapters.md), against in-process stand-ins for the vehicle.
//! Each test asserts the command stream the "vehicle" saw.
//!
//! Most run on the loop's virtual clock ([`Clock::new_virtual`]) against [`VirtualVehicle`], which steps the
//! simulated Bebop and publishes its pose every 10 ms of that clock: deterministic, so every limit is stated in
//! ticks, derived from the safety settings (issue 14: the wall-clock versions failed on a loaded 2-core machine).
//! Two run on the wall clock, because real time is their point: a short flight against [`FakeVehicle`], a thread
//! that steps the Bebop by the wall clock and publishes through the same lock-free [`Latest`] slot the ROS adapter
//! uses, and the (ignored) 10-minute soak. (The same scenarios through real ROS topics are in `tests/ros1.rs`.)

use ctrlgraph::flight::{fly, Clock, Flight, FlightOptions, FlightReport, Latest, Link, LogFull};
use ctrlgraph::scenario::Safety;
use ctrlgraph_blocks::quad::world::BebopWorld;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Real-time tests share the two cores badly: run them one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[derive(Clone, Copy, PartialEq)]
enum Fault {
    None,
    /// The tracker stops publishing after this many seconds.
    TrackerDies(f64),
    /// NaN poses after this many seconds.
    NanAfter(f64),
}

/// What the wall-clock vehicle saw (times in s since its start).
#[derive(Default)]
struct Record {
    cmds: Vec<(f64, [f64; 4])>,
    takeoff: Option<f64>,
    land: Option<f64>,
}

struct FakeVehicle {
    pose: Arc<Latest<4>>,
    cmd: Arc<Latest<4>>,
    /// 0 on the ground, 1 flying, 2 landed.
    phase: Arc<AtomicU8>,
    healthy: Arc<AtomicBool>,
    record: Arc<Mutex<Record>>,
    epoch: Instant,
    stop: Arc<AtomicBool>,
    world: Option<std::thread::JoinHandle<BebopWorld>>,
    /// Keep every command (off for the soak, whose memory must stay flat).
    keep_cmds: bool,
}

impl FakeVehicle {
    fn start(scenario: &str, fault: Fault) -> FakeVehicle {
        let epoch = Instant::now();
        let sc = ctrlgraph::scenario::load(scenario, &root().join("graphs/standalone/rlqr.ron"))
            .unwrap();
        let pose = Arc::new(Latest::<4>::new(epoch));
        let cmd = Arc::new(Latest::<4>::new(epoch));
        let phase = Arc::new(AtomicU8::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (p, c, ph, st) = (pose.clone(), cmd.clone(), phase.clone(), stop.clone());
        let world = std::thread::spawn(move || {
            let mut w = BebopWorld::new(&sc.world, 0.01, 0);
            let mut k = 0u32;
            while !st.load(Ordering::Relaxed) {
                let due = epoch + Duration::from_millis(10) * k;
                if let Some(d) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                let t = epoch.elapsed().as_secs_f64();
                if ph.load(Ordering::Relaxed) == 1 {
                    let nu = c.read().map_or([0.0; 4], |(v, _)| v);
                    w.step(&nu);
                }
                let publish = match fault {
                    Fault::TrackerDies(at) => t < at,
                    _ => true,
                };
                if publish {
                    let q = match fault {
                        Fault::NanAfter(at) if t >= at => [f64::NAN; 4],
                        _ => w.pose(),
                    };
                    p.write(q);
                }
                k += 1;
            }
            w
        });
        FakeVehicle {
            pose,
            cmd,
            phase,
            healthy: Arc::new(AtomicBool::new(true)),
            record: Arc::new(Mutex::new(Record::default())),
            epoch,
            stop,
            world: Some(world),
            keep_cmds: true,
        }
    }

    fn finish(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.world.take() {
            h.join().unwrap();
        }
    }
}

impl Link for FakeVehicle {
    fn pose(&self) -> Option<([f64; 4], Instant)> {
        self.pose.read()
    }
    fn send_cmd(&mut self, nu: [f64; 4]) {
        self.cmd.write(nu);
        if self.keep_cmds {
            let t = self.epoch.elapsed().as_secs_f64();
            self.record.lock().unwrap().cmds.push((t, nu));
        }
    }
    fn takeoff(&mut self) {
        self.phase.store(1, Ordering::Relaxed);
        self.record.lock().unwrap().takeoff = Some(self.epoch.elapsed().as_secs_f64());
    }
    fn land(&mut self) {
        self.phase.store(2, Ordering::Relaxed);
        let mut r = self.record.lock().unwrap();
        r.land.get_or_insert(self.epoch.elapsed().as_secs_f64());
    }
    fn health(&self) -> Result<(), String> {
        if self.healthy.load(Ordering::Relaxed) {
            Ok(())
        } else {
            Err("master unreachable".into())
        }
    }
    fn describe(&self) -> String {
        "in-process test vehicle".into()
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ctrlgraph-rt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn quick_safety() -> Safety {
    Safety {
        takeoff_s: 0.2,
        hold_s: 0.5,
        land_s: 0.3,
        ..Safety::default()
    }
}

fn load(file: &str) -> ctrlgraph::load::Loaded {
    ctrlgraph::load::load(&root().join(file), &[], 0).unwrap()
}

/// The tracker's (and the diagrams') period, 10 ms, in ns.
const T_NS: u64 = 10_000_000;

/// What the virtual vehicle saw, in ticks of 10 ms since the flight started.
#[derive(Default)]
struct TickRecord {
    cmds: Vec<(u64, [f64; 4])>,
    takeoff: Option<u64>,
    /// The first land request.
    land: Option<u64>,
    /// How many commands had been sent at the first land request.
    cmds_before_land: usize,
}

impl TickRecord {
    /// The commands sent from the first land request on.
    fn after_land(&self) -> &[(u64, [f64; 4])] {
        &self.cmds[self.cmds_before_land..]
    }
}

struct VirtualState {
    world: BebopWorld,
    /// 0 on the ground, 1 flying, 2 landed.
    phase: u8,
    /// Tracker instants processed (one every 10 ms from the epoch).
    instants: u64,
    published: Option<([f64; 4], Instant)>,
    /// The command the vehicle holds (the last one received).
    held: [f64; 4],
    record: TickRecord,
}

/// The Bebop on the loop's virtual clock: every call first catches up with the clock, stepping the world with the
/// held command and publishing the pose at each 10 ms instant (as `simflight`'s vehicle does, but with the faults
/// and the record the tests need).
struct VirtualVehicle {
    clock: Clock,
    epoch: Instant,
    fault: Fault,
    /// `health()` fails from this time on (s).
    link_lost_at: Option<f64>,
    /// The stop flag is set (as by SIGINT) at the first call at or after this time (s).
    stop_at: Option<(f64, Arc<AtomicBool>)>,
    /// Every send fails from this time on (s), as a publish with no connection does.
    fail_sends_at: Option<f64>,
    send_errors: u64,
    state: RefCell<VirtualState>,
}

impl VirtualVehicle {
    fn new(scenario: &str, fault: Fault, clock: &Clock) -> VirtualVehicle {
        let sc = ctrlgraph::scenario::load(scenario, &root().join("graphs/standalone/rlqr.ron"))
            .unwrap();
        VirtualVehicle {
            clock: clock.clone(),
            epoch: clock.now(),
            fault,
            link_lost_at: None,
            stop_at: None,
            fail_sends_at: None,
            send_errors: 0,
            state: RefCell::new(VirtualState {
                world: BebopWorld::new(&sc.world, 0.01, 0),
                phase: 0,
                instants: 0,
                published: None,
                held: [0.0; 4],
                record: TickRecord::default(),
            }),
        }
    }

    /// The current tick (the clock stands exactly on tick boundaries).
    fn tick(&self) -> u64 {
        let ns = (self.clock.now() - self.epoch).as_nanos() as u64;
        (ns + T_NS / 2) / T_NS
    }

    fn sync(&self) {
        let now = self.tick();
        let mut s = self.state.borrow_mut();
        while s.instants <= now {
            let n = s.instants;
            if n > 0 && s.phase == 1 {
                let nu = s.held;
                s.world.step(&nu);
            }
            // Fault times compared in whole instants, not as n·0.01 in floating point.
            let publish = match self.fault {
                Fault::TrackerDies(at) => n < ticks(at),
                _ => true,
            };
            if publish {
                let q = match self.fault {
                    Fault::NanAfter(at) if n >= ticks(at) => [f64::NAN; 4],
                    _ => s.world.pose(),
                };
                s.published = Some((q, self.epoch + Duration::from_nanos(n * T_NS)));
            }
            s.instants += 1;
        }
        if let Some((at, stop)) = &self.stop_at {
            if now >= ticks(*at) {
                stop.store(true, Ordering::Relaxed);
            }
        }
    }

    /// The tick of the last pose published.
    fn last_pose_tick(&self) -> u64 {
        let (_, at) = self.state.borrow().published.unwrap();
        ((at - self.epoch).as_nanos() as u64) / T_NS
    }
}

impl Link for VirtualVehicle {
    fn pose(&self) -> Option<([f64; 4], Instant)> {
        self.sync();
        self.state.borrow().published
    }
    fn send_cmd(&mut self, nu: [f64; 4]) {
        self.sync();
        let k = self.tick();
        if self.fail_sends_at.is_some_and(|at| k >= ticks(at)) {
            self.send_errors += 1;
            return;
        }
        let s = self.state.get_mut();
        s.held = nu;
        s.record.cmds.push((k, nu));
    }
    fn takeoff(&mut self) {
        self.sync();
        let k = self.tick();
        let s = self.state.get_mut();
        s.phase = 1;
        s.record.takeoff = Some(k);
    }
    fn land(&mut self) {
        self.sync();
        let k = self.tick();
        let s = self.state.get_mut();
        s.phase = 2;
        if s.record.land.is_none() {
            s.record.land = Some(k);
            s.record.cmds_before_land = s.record.cmds.len();
        }
    }
    fn health(&self) -> Result<(), String> {
        match self.link_lost_at {
            Some(at) if self.tick() >= ticks(at) => Err("master unreachable".into()),
            _ => Ok(()),
        }
    }
    fn send_errors(&self) -> u64 {
        self.send_errors
    }
    fn describe(&self) -> String {
        "in-process virtual vehicle".into()
    }
}

/// Flies `file` against `v` on its virtual clock.
fn fly_virtual(
    file: &str,
    v: &mut VirtualVehicle,
    safety: &Safety,
    duration: f64,
    out: &Path,
    stop: &AtomicBool,
) -> Result<FlightReport, String> {
    let l = load(file);
    let flight = Flight {
        plan: l.plan,
        metrics: &l.flat.metrics,
        safety: safety.clone(),
        duration,
        out: out.to_path_buf(),
        stop,
        clock: v.clock.clone(),
        options: FlightOptions::default(),
    };
    fly(flight, v)
}

/// Ticks of `s` seconds at 10 ms.
fn ticks(s: f64) -> u64 {
    (s / 0.01).round() as u64
}

/// The log's `state` column, one entry per row.
fn log_states(out: &Path) -> Vec<u8> {
    std::fs::read_to_string(out.join("log.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|r| r.split(',').nth(2).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn nominal_flight_tracks_like_the_simulated_adapter() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("gusts", Fault::None, &clock);
    let out = tmp("nominal");
    let safety = quick_safety();
    let stop = AtomicBool::new(false);
    let r = fly_virtual(
        "graphs/standalone/rlqr.ron",
        &mut v,
        &safety,
        6.0,
        &out,
        &stop,
    )
    .unwrap();
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    let s = &r.summary;
    assert_eq!(s["control_ticks"].as_u64(), Some(600));
    // The state machine's ticks: the first pose at tick 0 (takeoff), takeoff_s waiting, the duration flying,
    // land_s landing, and the tick that ends it.
    let expected = 1 + ticks(safety.takeoff_s) + ticks(6.0) + ticks(safety.land_s);
    assert_eq!(s["ticks"].as_u64(), Some(expected));
    let rec = &v.state.borrow().record;
    assert_eq!(rec.takeoff, Some(0));
    let land = rec.land.expect("landed");
    assert_eq!(land, ticks(safety.takeoff_s) + ticks(6.0));
    let mae = s["metrics"]["mae_m"].as_f64().unwrap();
    // The same 6 s in the simulated adapter (exact velocity, no takeoff): within 30 % (the flight estimates the
    // velocity from the pose).
    let sim = ctrlgraph::run::run(&ctrlgraph::run::RunOptions {
        file: root().join("graphs/standalone/rlqr.ron"),
        scenario: Some("gusts".into()),
        duration: Some(6.0),
        runs: 1,
        out: Some(tmp("nominal-sim")),
        ..Default::default()
    })
    .unwrap();
    let sim_mae = sim.summary.metric("mae_m").unwrap();
    assert!(
        (mae - sim_mae).abs() <= 0.3 * sim_mae,
        "virtual-clock flight MAE {mae} vs simulated {sim_mae}"
    );
    // Zeros from the land request on; the log has every tick; on the virtual clock no tick is late.
    assert!(rec.after_land().iter().all(|(_, c)| *c == [0.0; 4]));
    assert_eq!(log_states(&out).len() as u64, expected);
    assert_eq!(s["timing"]["missed_deadlines"].as_u64(), Some(0));
    assert_eq!(s["timing"]["start_late_us"]["max"].as_f64(), Some(0.0));
}

/// When the tracker dies, the command is zero at the first tick whose pose is older than the watchdog limit, and
/// the vehicle lands `hold_s` later.
#[test]
fn tracker_loss_zeroes_the_command_then_lands() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("gusts", Fault::TrackerDies(1.5), &clock);
    let stop = AtomicBool::new(false);
    let safety = quick_safety();
    let r = fly_virtual(
        "graphs/standalone/rlqr.ron",
        &mut v,
        &safety,
        10.0,
        &tmp("tracker"),
        &stop,
    )
    .unwrap();
    let why = r.failsafe.expect("failsafe");
    assert!(why.contains("pose stale"), "{why}");
    // The last pose is the tracker's last instant before 1.5 s.
    let last = v.last_pose_tick();
    assert_eq!(last, 149);
    let rec = &v.state.borrow().record;
    let first_zero = rec
        .cmds
        .iter()
        .find(|(k, c)| *k > last && *c == [0.0; 4])
        .map(|(k, _)| *k)
        .expect("a zero command after the tracker died");
    // Stale means older than pose_timeout_s (50 ms = 5 ticks): the 6th tick after the last pose.
    assert_eq!(first_zero - last, ticks(safety.pose_timeout_s) + 1);
    assert!(rec
        .cmds
        .iter()
        .filter(|(k, _)| *k >= first_zero)
        .all(|(_, c)| *c == [0.0; 4]));
    assert_eq!(
        rec.land.expect("land requested") - first_zero,
        ticks(safety.hold_s)
    );
}

#[test]
fn nan_pose_is_a_failsafe_naming_the_tick() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("nominal", Fault::NanAfter(1.0), &clock);
    let stop = AtomicBool::new(false);
    let r = fly_virtual(
        "graphs/standalone/pid.ron",
        &mut v,
        &quick_safety(),
        10.0,
        &tmp("nan"),
        &stop,
    )
    .unwrap();
    let why = r.failsafe.expect("failsafe");
    // NaN from the instant at 1.0 s, which tick 100 reads.
    assert!(
        why.contains("non-finite pose") && why.contains("(tick 100)"),
        "{why}"
    );
    let rec = &v.state.borrow().record;
    assert_eq!(rec.land, Some(100 + ticks(quick_safety().hold_s)));
    assert!(
        rec.cmds
            .iter()
            .all(|(_, c)| c.iter().all(|x| x.is_finite())),
        "a non-finite command was sent"
    );
}

#[test]
fn lost_link_is_a_failsafe() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("nominal", Fault::None, &clock);
    v.link_lost_at = Some(1.2);
    let stop = AtomicBool::new(false);
    let safety = quick_safety();
    let r = fly_virtual(
        "graphs/standalone/lqr.ron",
        &mut v,
        &safety,
        10.0,
        &tmp("link"),
        &stop,
    )
    .unwrap();
    let why = r.failsafe.expect("failsafe");
    assert!(
        why.contains("vehicle link lost: master unreachable"),
        "{why}"
    );
    let rec = &v.state.borrow().record;
    assert_eq!(rec.land, Some(120 + ticks(safety.hold_s)));
    let failsafe_t = r.summary["states"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["state"] == "failsafe")
        .and_then(|x| x["t"].as_f64());
    assert_eq!(failsafe_t, Some(1.2));
}

/// SIGINT/SIGTERM set the stop flag: zero command, land at the next tick, and a log complete up to the end.
#[test]
fn stop_flag_zeroes_lands_and_keeps_the_log() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("gusts", Fault::None, &clock);
    let stop = Arc::new(AtomicBool::new(false));
    v.stop_at = Some((1.5, stop.clone()));
    let out = tmp("stop");
    let safety = quick_safety();
    let r = fly_virtual(
        "graphs/standalone/rlqr.ron",
        &mut v,
        &safety,
        10.0,
        &out,
        &stop,
    )
    .unwrap();
    assert!(r.interrupted);
    let rec = &v.state.borrow().record;
    // The flag is set during tick 150; the loop reads it at the start of a tick: 151.
    let land = rec.land.expect("land");
    assert_eq!(land, 151);
    assert!(rec.after_land().iter().all(|(_, c)| *c == [0.0; 4]));
    let states = log_states(&out);
    assert_eq!(states.len() as u64, r.summary["ticks"].as_u64().unwrap());
    // land_s of landing (code 4) after the land request, then the end.
    assert_eq!(states.len() as u64, land + ticks(safety.land_s) + 1);
    assert!(states[land as usize..].iter().all(|s| *s == 4));
}

/// Issue 13: a signal in any state (waiting for the pose, taking off, flying, in failsafe) sends zero and land at
/// the next tick, and the flight ends at most 1 s later even when land_s is longer.
#[test]
fn a_signal_in_every_state_lands_and_ends_within_a_second() {
    let safety = Safety {
        takeoff_s: 1.0,
        hold_s: 3.0,
        land_s: 5.0,
        ..Safety::default()
    };
    // (state the signal finds, tracker fault, signal time s)
    let cases = [
        ("wait_pose", Fault::TrackerDies(0.0), 0.5),
        ("takeoff", Fault::None, 0.5),
        ("flying", Fault::None, 2.0),
        ("failsafe", Fault::TrackerDies(1.5), 2.5),
    ];
    for (state, fault, at) in cases {
        let clock = Clock::new_virtual();
        let mut v = VirtualVehicle::new("gusts", fault, &clock);
        let stop = Arc::new(AtomicBool::new(false));
        v.stop_at = Some((at, stop.clone()));
        let out = tmp(&format!("signal-{state}"));
        let r = fly_virtual(
            "graphs/standalone/rlqr.ron",
            &mut v,
            &safety,
            10.0,
            &out,
            &stop,
        )
        .unwrap_or_else(|e| panic!("{state}: {e}"));
        assert!(r.interrupted, "{state}");
        let seen = r.summary["states"].as_array().unwrap();
        assert_eq!(seen[seen.len() - 2]["state"], state, "{state}: {seen:?}");
        let rec = &v.state.borrow().record;
        let land = rec
            .land
            .unwrap_or_else(|| panic!("{state}: no land request"));
        assert_eq!(land, ticks(at) + 1, "{state}");
        assert!(rec.after_land().iter().all(|(_, c)| *c == [0.0; 4]));
        // INTERRUPTED_LAND_MAX_S = 1 s of landing, not land_s = 5 s.
        assert_eq!(
            log_states(&out).len() as u64,
            land + ticks(1.0) + 1,
            "{state}"
        );
    }
}

/// Issue 14: failed sends were counted and never reported. They reach summary.json, a log column (cumulative, so
/// the log tells when) and a warning for stderr.
#[test]
fn failed_sends_reach_the_summary_the_log_and_stderr() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("gusts", Fault::None, &clock);
    v.fail_sends_at = Some(1.0);
    let out = tmp("send-errors");
    let safety = quick_safety();
    let stop = AtomicBool::new(false);
    let r = fly_virtual(
        "graphs/standalone/rlqr.ron",
        &mut v,
        &safety,
        2.0,
        &out,
        &stop,
    )
    .unwrap();
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    // One command per tick from tick 1 (takeoff) to the last, tick takeoff + 2 s + land, and a second one at the
    // tick the landing starts (the diagram's, then the zero): all of those from tick 100 (1.0 s) on fail.
    let last = ticks(safety.takeoff_s) + ticks(2.0) + ticks(safety.land_s);
    assert_eq!(v.send_errors, (last - 100 + 1) + 1);
    assert!(v.state.borrow().record.cmds.iter().all(|(k, _)| *k < 100));
    assert_eq!(r.summary["send_errors"].as_u64(), Some(v.send_errors));
    let text = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = head
        .iter()
        .position(|c| *c == "send_errors")
        .expect("a send_errors column");
    let column: Vec<u64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert!(
        column[..100].iter().all(|n| *n == 0),
        "no failure before tick 100"
    );
    assert!(column[100] >= 1 && column.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(column.last().copied(), Some(v.send_errors));
    let o = ctrlgraph::flight::FlightOutcome::new(&r, String::new(), safety.hold_s);
    let m = o.message().expect("a warning");
    assert!(
        m.contains(&format!(
            "warning: {} message(s) to the vehicle could not be sent",
            v.send_errors
        )),
        "{m}"
    );
}

/// The log's rows as numbers, with the header.
fn log_table(out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

/// The nominal 3 s flight on the virtual clock with `options`.
fn fly_logged(name: &str, options: &FlightOptions) -> (FlightReport, PathBuf, u64) {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("gusts", Fault::None, &clock);
    let out = tmp(name);
    let safety = quick_safety();
    let l = load("graphs/standalone/rlqr.ron");
    let flight = Flight {
        plan: l.plan,
        metrics: &l.flat.metrics,
        safety: safety.clone(),
        duration: 3.0,
        out: out.clone(),
        stop: &AtomicBool::new(false),
        clock,
        options: options.clone(),
    };
    let r = fly(flight, &mut v).unwrap();
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    // Takeoff at tick 0, takeoff_s waiting, 3 s flying, land_s landing, and the tick that ends it.
    let ticks = 1 + ticks(safety.takeoff_s) + ticks(3.0) + ticks(safety.land_s);
    assert_eq!(r.summary["ticks"].as_u64(), Some(ticks));
    assert_eq!(r.summary["control_ticks"].as_u64(), Some(300));
    (r, out, ticks)
}

/// Item 11 of issue 13: the rows go through the writer thread's ring. On the virtual clock none is lost, with the
/// default ring or one of 2 rows that fills every few ticks (a virtual-clock tick waits for the writer): row k is
/// tick k (its `wall_s` is k × 10 ms, where the virtual clock stands), and the probe columns are where the header
/// says (the command sent is the diagram's `map.nu` clamped to ±1).
#[test]
fn a_virtual_clock_flight_logs_every_tick_in_order() {
    for (name, rows) in [("log-default", None), ("log-tiny-wait", Some(2))] {
        let mut o = FlightOptions::default();
        if let Some(n) = rows {
            o.log_queue_rows = n;
        }
        let (r, out, ticks) = fly_logged(name, &o);
        assert_eq!(r.summary["log_rows_dropped"].as_u64(), Some(0), "{name}");
        assert_eq!(
            r.summary["log_rows_written"].as_u64(),
            Some(ticks),
            "{name}"
        );
        let (head, table) = log_table(&out);
        assert_eq!(table.len() as u64, ticks, "{name}");
        let col = |c: &str| head.iter().position(|h| h == c).unwrap();
        let mut flying = 0;
        for (k, row) in table.iter().enumerate() {
            assert_eq!(row.len(), head.len());
            assert!(
                (row[col("wall_s")] - k as f64 * 0.01).abs() < 1e-9,
                "{name}: row {k} has wall_s {}",
                row[col("wall_s")]
            );
            if row[col("state")] == 2.0 {
                flying += 1;
                for i in 0..4 {
                    let nu = row[col(&format!("map.nu[{i}]"))];
                    assert_eq!(row[col(&format!("sent.cmd[{i}]"))], nu.clamp(-1.0, 1.0));
                }
            }
        }
        // The flying rows: the tick that enters `Flying` (after takeoff_s), then the 300 control ticks less the
        // last, which starts the landing and is logged as `landing`.
        assert_eq!(flying, 1 + 300 - 1, "{name}");
    }
}

/// A ring of one row that the control loop may not wait on (as on the wall clock): rows are dropped and counted,
/// the rows that are written are still whole and in order, and the flight has all its ticks.
#[test]
fn a_full_log_ring_drops_and_counts_rows_without_losing_ticks() {
    let o = FlightOptions {
        log_queue_rows: 1,
        log_full: Some(LogFull::Drop),
        ..FlightOptions::default()
    };
    let (r, out, ticks) = fly_logged("log-tiny-drop", &o);
    let dropped = r.summary["log_rows_dropped"].as_u64().unwrap();
    let written = r.summary["log_rows_written"].as_u64().unwrap();
    assert!(dropped > 0, "{}", r.summary);
    assert_eq!(written + dropped, ticks);
    let (head, table) = log_table(&out);
    assert_eq!(table.len() as u64, written);
    let w = head.iter().position(|h| h == "wall_s").unwrap();
    let ks: Vec<f64> = table.iter().map(|row| row[w] / 0.01).collect();
    assert!(ks.iter().all(|k| (k - k.round()).abs() < 1e-6), "{ks:?}");
    assert!(
        ks.windows(2).all(|p| p[1] > p[0]),
        "rows out of order: {ks:?}"
    );
    assert!(table.iter().all(|row| row.len() == head.len()));
    let o = ctrlgraph::flight::FlightOutcome::new(&r, String::new(), 0.5);
    let m = o.message().expect("a warning");
    assert!(
        m.contains(&format!("warning: {dropped} tick(s) have no row in")),
        "{m}"
    );
}

#[test]
fn oracle_diagrams_are_refused_for_a_real_vehicle() {
    let clock = Clock::new_virtual();
    let mut v = VirtualVehicle::new("nominal", Fault::None, &clock);
    let stop = AtomicBool::new(false);
    let e = fly_virtual(
        "graphs/arch2/rlqr.ron",
        &mut v,
        &quick_safety(),
        1.0,
        &tmp("oracle"),
        &stop,
    )
    .unwrap_err();
    assert!(e.contains("force") && e.contains("simulation only"), "{e}");
}

/// The loop on the wall clock (sleeping to each deadline) against a vehicle thread on the wall clock: the flight
/// completes and logs every tick. Real time is the point here, so the limits are loose: a 1 s pose watchdog (a
/// paused or loaded VM can hold the vehicle thread for hundreds of ms) and no assertion on lateness.
#[test]
fn wall_clock_flight_completes_and_logs_every_tick() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let l = load("graphs/standalone/rlqr.ron");
    let mut v = FakeVehicle::start("gusts", Fault::None);
    let out = tmp("wall");
    let safety = Safety {
        pose_timeout_s: 1.0,
        frozen_pose_s: 0.0,
        ..quick_safety()
    };
    let stop = AtomicBool::new(false);
    let flight = Flight {
        plan: l.plan,
        metrics: &l.flat.metrics,
        safety: safety.clone(),
        duration: 2.0,
        out: out.clone(),
        stop: &stop,
        clock: Clock::Wall,
        options: FlightOptions::default(),
    };
    let r = fly(flight, &mut v).unwrap();
    v.finish();
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    let s = &r.summary;
    assert_eq!(s["control_ticks"].as_u64(), Some(200));
    // At least the state machine's ticks (more if the first pose came late).
    let ticks_run = s["ticks"].as_u64().unwrap();
    assert!(
        ticks_run > 200 + ticks(safety.takeoff_s) + ticks(safety.land_s),
        "{ticks_run}"
    );
    assert_eq!(log_states(&out).len() as u64, ticks_run);
    let rec = v.record.lock().unwrap();
    let land = rec.land.expect("landed");
    assert!(rec
        .cmds
        .iter()
        .filter(|(t, _)| *t > land)
        .all(|(_, c)| *c == [0.0; 4]));
    for k in ["p50", "p99", "max"] {
        assert!(
            s["timing"]["tick_work_us"][k]
                .as_f64()
                .is_some_and(|x| x > 0.0),
            "{s}"
        );
    }
    // The streaming start-lateness statistics against the log: tick k started at wall_s, its deadline was k·10 ms,
    // so sorting those differences gives the exact quantiles (nearest rank, as `stats::pct`); the histogram's are
    // within 1/128 of them (±1 ns of truncation), its maximum exact.
    let text = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let mut late_us: Vec<f64> = text
        .lines()
        .skip(1)
        .enumerate()
        .map(|(k, l)| {
            let wall: f64 = l.split(',').nth(1).unwrap().parse().unwrap();
            (wall - k as f64 * 0.01) * 1e6
        })
        .collect();
    late_us.sort_by(f64::total_cmp);
    let exact = |p: f64| late_us[((late_us.len() - 1) as f64 * p).round() as usize];
    let got = |k: &str| s["timing"]["start_late_us"][k].as_f64().unwrap();
    assert!(
        (got("max") - exact(1.0)).abs() < 1e-3,
        "max {} vs {}",
        got("max"),
        exact(1.0)
    );
    for (k, p) in [("p50", 0.5), ("p99", 0.99)] {
        let (g, e) = (got(k), exact(p));
        assert!(
            (g - e).abs() <= e / 128.0 + 2e-3,
            "{k}: {g} µs vs {e} µs from the log"
        );
    }
}

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// Ten minutes of real-time flight (RLQR, gusts + turbulence): zero missed deadlines and flat memory. Not run by
/// default (it takes 10 minutes); docs/adapters.md gives its last result:
/// `cargo test --release -p ctrlgraph --test realtime soak -- --ignored --nocapture`.
#[test]
#[ignore = "10 minutes of real time"]
fn soak_ten_minutes() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // CTRLGRAPH_SOAK_RT_PRIORITY=N and CTRLGRAPH_SOAK_MLOCKALL=1: the same soak as `--rt-priority N --mlockall`.
    let options = FlightOptions {
        rt_priority: std::env::var("CTRLGRAPH_SOAK_RT_PRIORITY").ok().map(|v| {
            v.parse()
                .expect("CTRLGRAPH_SOAK_RT_PRIORITY: a priority 1–99")
        }),
        mlockall: std::env::var("CTRLGRAPH_SOAK_MLOCKALL").is_ok_and(|v| v == "1"),
        ..FlightOptions::default()
    };
    let l = load("graphs/standalone/rlqr.ron");
    let mut v = FakeVehicle::start("gusts_turbulence", Fault::None);
    v.keep_cmds = false;
    let stop = Arc::new(AtomicBool::new(false));
    let done = Arc::new(AtomicBool::new(false));
    let d2 = done.clone();
    let sampler = std::thread::spawn(move || {
        let mut samples = vec![];
        let t0 = Instant::now();
        while !d2.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_secs(10));
            samples.push((t0.elapsed().as_secs(), rss_kib()));
        }
        samples
    });
    let out = tmp("soak");
    let flight = Flight {
        plan: l.plan,
        metrics: &l.flat.metrics,
        safety: quick_safety(),
        duration: 600.0,
        out: out.clone(),
        stop: &stop,
        clock: Clock::Wall,
        options,
    };
    let r = fly(flight, &mut v).unwrap();
    done.store(true, Ordering::Relaxed);
    let samples = sampler.join().unwrap();
    v.finish();
    let t = &r.summary["timing"];
    eprintln!(
        "soak: {} ticks, timing {t}, MAE {}, log rows dropped {}, control thread {}",
        r.summary["ticks"],
        r.summary["metrics"]["mae_m"],
        r.summary["log_rows_dropped"],
        r.summary["control_thread"]
    );
    eprintln!("RSS (s, KiB): {samples:?}");
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    assert_eq!(t["missed_deadlines"].as_u64(), Some(0), "{t}");
    let after_warmup = samples.iter().find(|(s, _)| *s >= 60).map(|x| x.1).unwrap();
    let end = samples.last().unwrap().1;
    assert!(
        end <= after_warmup + 1024,
        "RSS grew from {after_warmup} KiB at 1 min to {end} KiB"
    );
}

/// The lock-free pose slot under a concurrent writer: every value read is one the writer wrote whole (all four
/// elements from the same write), and reads never go backwards. Bounded: 200 000 writes.
#[test]
fn latest_slot_never_tears_under_a_concurrent_writer() {
    let slot = std::sync::Arc::new(Latest::<4>::new(std::time::Instant::now()));
    let w = std::sync::Arc::clone(&slot);
    let writer = std::thread::spawn(move || {
        for k in 1..=200_000u64 {
            let x = k as f64;
            // A checksum in the value itself: elements k, 2k, 3k, −6k.
            w.write([x, 2.0 * x, 3.0 * x, -6.0 * x]);
        }
    });
    let (mut reads, mut last) = (0u64, 0.0f64);
    while !writer.is_finished() || reads == 0 {
        if let Some((v, _)) = slot.read() {
            assert_eq!(v[1], 2.0 * v[0], "torn read {v:?}");
            assert_eq!(v[2], 3.0 * v[0], "torn read {v:?}");
            assert_eq!(v[3], -6.0 * v[0], "torn read {v:?}");
            assert!(v[0] >= last, "went backwards: {} after {last}", v[0]);
            last = v[0];
            reads += 1;
        }
    }
    writer.join().unwrap();
    assert_eq!(
        slot.read().unwrap().0[0],
        200_000.0,
        "the last write is what stays"
    );
    assert!(reads > 0);
}

/// Issue 33 items 1 and 8: 100 live-view clients that each subscribe to 20 000 channel ids and never read cost a
/// wall-clock flight no log row. The log ring is shrunk to 128 rows (1.28 s of slack), so a writer thread that a
/// viewer holds up for more than that loses rows, counted in `log_rows_dropped`: the assertion is on that count.
/// (The subscribe scan used to hold the lock the writer's `publish` takes, quadratically in the ids.)
#[test]
fn live_clients_subscribing_to_everything_and_never_reading_cost_no_log_row() {
    use std::io::Write as _;
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let done = Arc::new(AtomicBool::new(false));
    let subscribe = {
        let subs: Vec<String> = (0..20_000)
            .map(|i| format!("{{\"id\":{i},\"channelId\":{i}}}"))
            .collect();
        Arc::new(format!(
            "{{\"op\":\"subscribe\",\"subscriptions\":[{}]}}",
            subs.join(",")
        ))
    };
    let clients = {
        let (addr, done, subscribe) = (addr.clone(), done.clone(), subscribe.clone());
        std::thread::spawn(move || {
            // The server binds before takeoff; wait for it.
            let t0 = Instant::now();
            while std::net::TcpStream::connect(&addr).is_err() {
                assert!(t0.elapsed() < Duration::from_secs(30), "no live view");
                std::thread::sleep(Duration::from_millis(5));
            }
            let threads: Vec<_> = (0..100)
                .map(|_| {
                    let (addr, done, subscribe) = (addr.clone(), done.clone(), subscribe.clone());
                    std::thread::spawn(move || {
                        let Ok(s) = std::net::TcpStream::connect(&addr) else {
                            return;
                        };
                        let mut req = tungstenite::client::IntoClientRequest::into_client_request(
                            format!("ws://{addr}/"),
                        )
                        .unwrap();
                        req.headers_mut().insert(
                            "Sec-WebSocket-Protocol",
                            "foxglove.websocket.v1".parse().unwrap(),
                        );
                        let Ok((mut ws, _)) = tungstenite::client(req, s) else {
                            return;
                        };
                        let _ = ws.send(tungstenite::Message::text(subscribe.as_str()));
                        let _ = ws.get_mut().flush();
                        // Never read; hold the connection until the flight is over.
                        while !done.load(Ordering::Relaxed) {
                            std::thread::sleep(Duration::from_millis(20));
                        }
                    })
                })
                .collect();
            for t in threads {
                let _ = t.join();
            }
        })
    };
    let l = load("graphs/standalone/rlqr.ron");
    let mut v = FakeVehicle::start("gusts", Fault::None);
    let out = tmp("live-hostile");
    let safety = Safety {
        pose_timeout_s: 1.0,
        frozen_pose_s: 0.0,
        ..quick_safety()
    };
    let options = FlightOptions {
        log_queue_rows: 128,
        log_full: Some(LogFull::Drop),
        live: Some(addr),
        ..FlightOptions::default()
    };
    let stop = AtomicBool::new(false);
    let flight = Flight {
        plan: l.plan,
        metrics: &l.flat.metrics,
        safety,
        duration: 3.0,
        out: out.clone(),
        stop: &stop,
        clock: Clock::Wall,
        options,
    };
    let r = fly(flight, &mut v).unwrap();
    done.store(true, Ordering::Relaxed);
    v.finish();
    clients.join().unwrap();
    let s = &r.summary;
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    assert_eq!(s["control_ticks"].as_u64(), Some(300), "{s}");
    assert_eq!(s["log_rows_dropped"].as_u64(), Some(0), "{}", s);
    assert_eq!(s["log_rows_written"].as_u64(), s["ticks"].as_u64(), "{s}");
    assert_eq!(log_states(&out).len() as u64, s["ticks"].as_u64().unwrap());
}
