//! Fault injection in the simulated world (docs/scenarios.md, "Faults"): each shipped fault scenario, flown
//! through the real-flight loop on a virtual clock, ends in the documented failsafe (or rides the fault out), never
//! in a panic or a log of garbage: the reason, the time it fired, the zero command after it and the completeness
//! of the log are asserted here.

use ctrlgraph::flight::simflight::{run, SimFlightRun};
use ctrlgraph::scenario::Fault;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scenario(name: &str) -> ctrlgraph::scenario::Scenario {
    ctrlgraph::scenario::load(name, &root().join("graphs/standalone/rlqr.ron")).unwrap()
}

struct Flight {
    code: i32,
    line: String,
    summary: serde_json::Value,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
    log: String,
}

impl Flight {
    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }
    /// Time the loop entered `state` (s from the start of the flight).
    fn entered(&self, state: &str) -> Option<f64> {
        self.summary["states"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["state"] == state)
            .map(|s| s["t"].as_f64().unwrap())
    }
    fn failsafe(&self) -> String {
        self.summary["failsafe"].as_str().unwrap_or("").to_string()
    }
}

fn fly_with(diagram: &str, sc: ctrlgraph::scenario::Scenario, tag: &str) -> Flight {
    // Tests run in parallel and may fly the same scenario: one folder per flight.
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let out = std::env::temp_dir().join(format!(
        "ctrlgraph-simflight-{}-{tag}-{}-{}",
        sc.name,
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let duration = sc.duration;
    let outcome = run(&SimFlightRun {
        file: root().join(diagram),
        sets: vec![],
        scenario: sc,
        seed: 0,
        duration,
        out: out.clone(),
        realtime: false,
        options: Default::default(),
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let (code, line) = (i32::from(outcome.exit_code()), outcome.to_string());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let mut lines = log.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    std::fs::remove_dir_all(&out).ok();
    Flight {
        code,
        line,
        summary,
        header,
        rows,
        log,
    }
}

fn fly(name: &str) -> Flight {
    fly_with("graphs/standalone/rlqr.ron", scenario(name), "")
}

/// Every row is complete and finite; from the failsafe on, the command sent is exactly zero; the flight ends landed.
fn assert_clean_failsafe(f: &Flight) {
    assert_eq!(f.code, 3, "{}", f.line);
    assert_eq!(
        f.rows.len() as u64,
        f.summary["ticks"].as_u64().unwrap(),
        "one log row per tick"
    );
    let (st, c0) = (f.col("state"), f.col("sent.cmd[0]"));
    let mut seen_failsafe = false;
    for r in &f.rows {
        assert_eq!(r.len(), f.header.len(), "complete row");
        assert!(r.iter().all(|v| v.is_finite()), "finite log row {r:?}");
        // States: 0 wait_pose, 1 takeoff, 2 flying, 3 failsafe, 4 landing.
        if r[st] >= 3.0 {
            seen_failsafe |= r[st] == 3.0;
            assert_eq!(&r[c0..c0 + 4], &[0.0; 4], "zero command after the failsafe");
        }
    }
    assert!(seen_failsafe);
    let states: Vec<&str> = f.summary["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["state"].as_str().unwrap())
        .collect();
    assert_eq!(
        states,
        ["wait_pose", "takeoff", "flying", "failsafe", "landing"]
    );
    let hold = f.entered("landing").unwrap() - f.entered("failsafe").unwrap();
    assert!(
        (hold - 2.0).abs() < 0.011,
        "ν = 0 held hold_s = 2 s before landing, got {hold}"
    );
    assert!(f.line.contains("error[failsafe]"), "{}", f.line);
}

#[test]
fn short_dropout_is_ridden_through_long_dropout_is_a_failsafe() {
    let f = fly("fault_dropout");
    assert_clean_failsafe(&f);
    assert!(f.failsafe().starts_with("pose stale"), "{}", f.failsafe());
    // The 30 ms gap at 3 s is under the 50 ms timeout; the 0.5 s one at 6 s trips it once the last pose
    // (published at 5.99 s) is more than 50 ms old, at the tick of 6.05 s (one tick of rounding either way).
    let t = f.entered("failsafe").unwrap();
    assert!((6.04..=6.07).contains(&t), "failsafe at {t}");
    // During the short gap the pose age column shows the stale pose being used.
    let (tc, age) = (f.col("wall_s"), f.col("pose_age_s"));
    let max_age = f
        .rows
        .iter()
        .filter(|r| (3.0..3.1).contains(&r[tc]))
        .map(|r| r[age])
        .fold(0.0f64, f64::max);
    assert!(
        (0.025..0.05).contains(&max_age),
        "pose age in the short gap {max_age}"
    );
}

#[test]
fn frozen_pose_is_a_failsafe() {
    let f = fly("fault_freeze");
    assert_clean_failsafe(&f);
    assert!(f.failsafe().starts_with("pose frozen"), "{}", f.failsafe());
    let t = f.entered("failsafe").unwrap();
    assert!(
        (6.29..=6.32).contains(&t),
        "frozen for frozen_pose_s = 0.3 s from 6.0 s: {t}"
    );
}

#[test]
fn nan_burst_is_a_failsafe_before_any_nan_reaches_the_diagram() {
    let f = fly("fault_nan");
    assert_clean_failsafe(&f);
    assert!(
        f.failsafe().starts_with("non-finite pose"),
        "{}",
        f.failsafe()
    );
    let t = f.entered("failsafe").unwrap();
    assert!(
        (5.99..=6.02).contains(&t),
        "failsafe at the first NaN pose, 6.0 s: {t}"
    );
    // The diagram's probed pose never held a NaN (checked row by row in assert_clean_failsafe).
    assert!(f.log.to_lowercase().matches("nan").count() == 0);
}

#[test]
fn latency_spike_is_ridden_out_and_costs_tracking() {
    let f = fly("fault_latency");
    assert_eq!(f.code, 0, "{}", f.line);
    assert!(f.summary["failsafe"].is_null());
    let mut calm = scenario("fault_latency");
    calm.faults.clear();
    let g = fly_with("graphs/standalone/rlqr.ron", calm, "nofault");
    assert_eq!(g.code, 0);
    let (m_fault, m_calm) = (
        f.summary["metrics"]["mae_m"].as_f64().unwrap(),
        g.summary["metrics"]["mae_m"].as_f64().unwrap(),
    );
    assert_eq!(
        f.summary["control_ticks"], g.summary["control_ticks"],
        "both fly the whole duration"
    );
    assert!(
        m_fault < m_calm * 1.5,
        "ridden out: MAE {m_fault} vs {m_calm}"
    );
    // What the spike costs: the mean tracking error over 6–10 s (from the log) rises well above the calm flight's.
    let window_err = |f: &Flight| {
        let (tc, p, r) = (f.col("wall_s"), f.col("drone.pose[0]"), f.col("traj.qd[0]"));
        let e: Vec<f64> = f
            .rows
            .iter()
            .filter(|row| (6.0..10.0).contains(&row[tc]))
            .map(|row| (0..3).map(|j| (row[p + j] - row[r + j]).abs()).sum())
            .collect();
        e.iter().sum::<f64>() / e.len() as f64
    };
    let (e_fault, e_calm) = (window_err(&f), window_err(&g));
    assert!(
        e_fault > 1.3 * e_calm,
        "6–10 s error {e_fault} vs {e_calm} without the spike"
    );
    // Outside the spike's influence (the first 6 s) the two flights are identical.
    let (tc, c0) = (f.col("wall_s"), f.col("sent.cmd[0]"));
    for (a, b) in f.rows.iter().zip(&g.rows).take_while(|(a, _)| a[tc] < 6.0) {
        assert_eq!(a[c0], b[c0]);
    }
}

#[test]
fn divergence_is_caught_by_the_guard() {
    let f = fly("fault_diverge");
    assert_clean_failsafe(&f);
    assert!(f.failsafe().starts_with("divergence"), "{}", f.failsafe());
    let t = f.entered("failsafe").unwrap();
    assert!(t > 6.0 && t < 12.0, "caught at {t}");
    // It is caught before the vehicle leaves the 5 m fence.
    let x = f.col("drone.pose[0]");
    let y = f.col("drone.pose[1]");
    let far = f
        .rows
        .iter()
        .map(|r| (r[x] * r[x] + r[y] * r[y]).sqrt())
        .fold(0.0f64, f64::max);
    assert!(far < 5.0, "max distance {far}");
}

#[test]
fn every_controller_family_ends_in_the_failsafe() {
    // The Architecture 2 diagram (DNN + Kalman filter + compensator) meets the same guard.
    for d in ["graphs/standalone/pid.ron", "graphs/arch2/rlqr_dnn.ron"] {
        let f = fly_with(d, scenario("fault_nan"), "family");
        assert_clean_failsafe(&f);
    }
}

#[test]
fn simulated_flights_are_deterministic() {
    let a = fly("fault_dropout");
    let b = fly("fault_dropout");
    assert_eq!(a.log, b.log, "bit-identical logs on the virtual clock");
}

#[test]
fn nominal_simulated_flight_tracks_like_the_plain_run() {
    let mut sc = scenario("nominal");
    // Start control at once; a noise-free pose needs no low-pass (τ = 0: the raw difference, one tick behind).
    sc.safety.takeoff_s = 0.0;
    sc.safety.velocity_tau_s = 0.0;
    let f = fly_with("graphs/standalone/rlqr.ron", sc, "nominal");
    assert_eq!(f.code, 0, "{}", f.line);
    let flight = f.summary["metrics"]["mae_m"].as_f64().unwrap();
    // The plain simulation's RLQR MAE without wind is 0.0227 m (spec S11); the flight estimates the velocity from
    // the pose by differencing, as on the real vehicle, which costs a little.
    assert!((flight - 0.0227).abs() < 0.0227 * 0.05, "MAE {flight}");
}

#[test]
fn bad_faults_are_clear_errors() {
    let mut sc = scenario("fault_dropout");
    sc.faults = vec![Fault::Dropout {
        at: 1.0,
        duration: -0.5,
    }];
    let e = run(&SimFlightRun {
        file: root().join("graphs/standalone/rlqr.ron"),
        sets: vec![],
        scenario: sc,
        seed: 0,
        duration: 1.0,
        out: std::env::temp_dir().join("ctrlgraph-simflight-bad"),
        realtime: false,
        options: Default::default(),
    })
    .unwrap_err();
    assert!(
        e.contains("fault_dropout") && e.contains("`duration` must be"),
        "{e}"
    );
    // A misspelt fault is a RON error with the scenario file's line and column.
    let bad = std::env::temp_dir().join(format!("ctrlgraph-badfault-{}.ron", std::process::id()));
    std::fs::write(
        &bad,
        "Scenario(\n    name: \"x\",\n    faults: [Dropuot(at: 1.0, duration: 1.0)],\n)\n",
    )
    .unwrap();
    let d = ctrlgraph::scenario::load(bad.to_str().unwrap(), &root()).unwrap_err();
    let msg = d.to_string();
    std::fs::remove_file(&bad).ok();
    assert!(msg.contains("Dropuot") || msg.contains("Dropout"), "{msg}");
    assert_eq!(
        d.line_col(),
        Some((3, 14)),
        "at `Dropuot`, line 3 column 14: {msg}"
    );
}

#[test]
fn latency_fault_delays_commands_in_order() {
    use ctrlgraph::flight::{Clock, Link};
    use ctrlgraph_blocks::quad::world::BebopWorld;
    let sc = scenario("nominal");
    let clock = Clock::new_virtual();
    let t0 = clock.now();
    let world = BebopWorld::new(&sc.world, 0.01, 0);
    let faults = vec![Fault::Latency {
        at: 0.0,
        duration: 0.02,
        delay: 0.05,
    }];
    let mut link =
        ctrlgraph::flight::simflight::SimLink::new(world, faults, clock.clone(), 0.01, "test");
    let at = |k: u32| t0 + std::time::Duration::from_millis(10) * k;
    link.takeoff();
    // Ticks 0 and 1 fall in the fault window: their commands arrive 50 ms late. Tick 2's is sent after the window
    // but queues behind them (in-order delivery).
    let mut vx = vec![];
    for k in 0..12u32 {
        clock.wait_until(at(k));
        let _ = link.pose();
        vx.push(link.world().true_vel()[0]);
        link.send_cmd([0.1 * (k + 1) as f64, 0.0, 0.0, 0.0]);
    }
    // Nothing moves until the first command arrives at 50 ms (applied over the step from 50 to 60 ms).
    assert!(vx[..6].iter().all(|&v| v == 0.0), "{vx:?}");
    assert!(vx[6] > 0.0, "{vx:?}");
    // After the queue drains, the vehicle applies each command on arrival: the acceleration keeps rising.
    assert!(vx.windows(2).skip(6).all(|w| w[1] > w[0]), "{vx:?}");
}
