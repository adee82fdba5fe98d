//! The real-time loop and its safety state machine (docs/adapters.md), against an in-process stand-in for the
//! vehicle: a thread that steps the simulated Bebop by the wall clock and publishes its pose at 100 Hz through the
//! same lock-free [`Latest`] slot the ROS adapter uses. Each test asserts the command stream the "vehicle" saw.
//! (The same scenarios through real ROS topics are in `tests/ros1.rs`, behind the `ros1` feature.)

use ctrlgraph::flight::realtime::{fly, Latest, Link};
use ctrlgraph::scenario::Safety;
use ctrlgraph_blocks::quad::world::BebopWorld;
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

/// What the vehicle saw.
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

#[test]
fn nominal_flight_tracks_like_the_simulated_adapter() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let l = load("graphs/standalone/rlqr.ron");
    let mut v = FakeVehicle::start("gusts", Fault::None);
    let out = tmp("nominal");
    let stop = AtomicBool::new(false);
    let r = fly(
        l.plan,
        &l.flat.metrics,
        &mut v,
        &quick_safety(),
        6.0,
        &out,
        &stop,
    )
    .unwrap();
    v.finish();
    assert!(r.failsafe.is_none(), "{:?}", r.failsafe);
    let s = &r.summary;
    assert_eq!(s["control_ticks"].as_u64(), Some(600));
    let mae = s["metrics"]["mae_m"].as_f64().unwrap();
    // The same 6 s in the simulated adapter (no pacing, exact velocity): within 30 %.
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
        "real-time MAE {mae} vs simulated {sim_mae}"
    );
    // The command stream ended with zeros after the land request, and the log has every tick.
    let rec = v.record.lock().unwrap();
    let land = rec.land.expect("landed");
    assert!(rec
        .cmds
        .iter()
        .filter(|(t, _)| *t > land)
        .all(|(_, c)| *c == [0.0; 4]));
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(
        log.lines().count() - 1,
        s["ticks"].as_u64().unwrap() as usize
    );
    eprintln!(
        "real-time MAE {mae:.4} m vs simulated {sim_mae:.4} m; timing {}",
        s["timing"]
    );
}

/// When the tracker dies, the command is zero within 100 ms of the last pose, and the vehicle lands after the hold.
#[test]
fn tracker_loss_zeroes_the_command_then_lands() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let l = load("graphs/standalone/rlqr.ron");
    let mut v = FakeVehicle::start("gusts", Fault::TrackerDies(1.5));
    let stop = AtomicBool::new(false);
    let safety = quick_safety();
    let r = fly(
        l.plan,
        &l.flat.metrics,
        &mut v,
        &safety,
        10.0,
        &tmp("tracker"),
        &stop,
    )
    .unwrap();
    v.finish();
    let why = r.failsafe.expect("failsafe");
    assert!(why.contains("pose stale"), "{why}");
    let (_, last_pose_at) = v.pose.read().unwrap();
    let last = (last_pose_at - v.epoch).as_secs_f64();
    let rec = v.record.lock().unwrap();
    let first_zero_after = rec
        .cmds
        .iter()
        .filter(|(t, _)| *t > last)
        .find(|(_, c)| *c == [0.0; 4])
        .map(|(t, _)| *t)
        .expect("a zero command after the tracker died");
    assert!(
        first_zero_after - last <= 0.100,
        "zero command {:.0} ms after the last pose",
        (first_zero_after - last) * 1e3
    );
    // Nothing but zeros from then on, and a land request after the hold.
    assert!(rec
        .cmds
        .iter()
        .filter(|(t, _)| *t >= first_zero_after)
        .all(|(_, c)| *c == [0.0; 4]));
    let land = rec.land.expect("land requested");
    assert!(
        land - first_zero_after >= safety.hold_s - 0.02,
        "landed {:.2} s after the failsafe",
        land - first_zero_after
    );
    assert!(land - first_zero_after <= safety.hold_s + 0.1);
}

#[test]
fn nan_pose_is_a_failsafe_naming_the_tick() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let l = load("graphs/standalone/pid.ron");
    let mut v = FakeVehicle::start("nominal", Fault::NanAfter(1.0));
    let stop = AtomicBool::new(false);
    let r = fly(
        l.plan,
        &l.flat.metrics,
        &mut v,
        &quick_safety(),
        10.0,
        &tmp("nan"),
        &stop,
    )
    .unwrap();
    v.finish();
    let why = r.failsafe.expect("failsafe");
    assert!(
        why.contains("non-finite pose") && why.contains("tick"),
        "{why}"
    );
    let rec = v.record.lock().unwrap();
    assert!(rec.land.is_some());
    assert!(
        rec.cmds
            .iter()
            .all(|(_, c)| c.iter().all(|x| x.is_finite())),
        "a non-finite command was sent"
    );
}

#[test]
fn lost_link_is_a_failsafe() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let l = load("graphs/standalone/lqr.ron");
    let mut v = FakeVehicle::start("nominal", Fault::None);
    let healthy = v.healthy.clone();
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1200));
        healthy.store(false, Ordering::Relaxed);
    });
    let stop = AtomicBool::new(false);
    let r = fly(
        l.plan,
        &l.flat.metrics,
        &mut v,
        &quick_safety(),
        10.0,
        &tmp("link"),
        &stop,
    )
    .unwrap();
    t.join().unwrap();
    v.finish();
    let why = r.failsafe.expect("failsafe");
    assert!(
        why.contains("vehicle link lost: master unreachable"),
        "{why}"
    );
    assert!(v.record.lock().unwrap().land.is_some());
}

/// SIGINT/SIGTERM set the stop flag: zero command, land at once, and a log complete up to that tick.
#[test]
fn stop_flag_zeroes_lands_and_keeps_the_log() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let l = load("graphs/standalone/rlqr.ron");
    let mut v = FakeVehicle::start("gusts", Fault::None);
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let epoch = v.epoch;
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1500));
        s2.store(true, Ordering::Relaxed);
        epoch.elapsed().as_secs_f64()
    });
    let out = tmp("stop");
    let safety = quick_safety();
    let r = fly(l.plan, &l.flat.metrics, &mut v, &safety, 10.0, &out, &stop).unwrap();
    let signalled = t.join().unwrap();
    v.finish();
    assert!(r.interrupted);
    let rec = v.record.lock().unwrap();
    let land = rec.land.expect("land");
    assert!(
        land - signalled < 0.05,
        "land {:.0} ms after the signal",
        (land - signalled) * 1e3
    );
    assert!(rec
        .cmds
        .iter()
        .filter(|(t, _)| *t > land)
        .all(|(_, c)| *c == [0.0; 4]));
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let rows: Vec<&str> = log.lines().skip(1).collect();
    assert_eq!(rows.len(), r.summary["ticks"].as_u64().unwrap() as usize);
    // The last rows are the landing state (code 4), written after the signal.
    assert!(
        rows.last().unwrap().split(',').nth(2) == Some("4"),
        "{}",
        rows.last().unwrap()
    );
    let wall_last: f64 = rows
        .last()
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(wall_last >= signalled - 0.05 + safety.land_s - 0.05);
}

#[test]
fn oracle_diagrams_are_refused_for_a_real_vehicle() {
    let l = load("graphs/arch2/rlqr.ron");
    let mut v = FakeVehicle::start("nominal", Fault::None);
    let stop = AtomicBool::new(false);
    let e = fly(
        l.plan,
        &l.flat.metrics,
        &mut v,
        &quick_safety(),
        1.0,
        &tmp("oracle"),
        &stop,
    )
    .unwrap_err();
    v.finish();
    assert!(e.contains("force") && e.contains("simulation only"), "{e}");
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
    let r = fly(
        l.plan,
        &l.flat.metrics,
        &mut v,
        &quick_safety(),
        600.0,
        &out,
        &stop,
    )
    .unwrap();
    done.store(true, Ordering::Relaxed);
    let samples = sampler.join().unwrap();
    v.finish();
    let t = &r.summary["timing"];
    eprintln!(
        "soak: {} ticks, timing {t}, MAE {}",
        r.summary["ticks"], r.summary["metrics"]["mae_m"]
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
