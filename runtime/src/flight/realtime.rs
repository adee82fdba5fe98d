//! Real-time flight: a diagram ticked by the monotonic clock at its period against a real vehicle link (the ROS 1
//! adapter, [`crate::flight::ros1`], or a test double), with the safety state machine of docs/adapters.md:
//!
//! ```text
//! WaitPose ──first pose──▶ Takeoff ──takeoff_s──▶ Flying ──duration──▶ Landing ──land_s──▶ Done (exit 0)
//!                                                    │
//!        pose stale > pose_timeout_s, pose frozen > frozen_pose_s, non-finite pose or signal in the plan,
//!        speed > max_speed_mps or distance from takeoff > max_distance_m (divergence), link (master) lost
//!                                                    ▼
//!                                     Failsafe: ν = 0 for hold_s ──▶ Landing ──▶ Done (exit ≠ 0)
//! SIGINT / SIGTERM (any state): ν = 0, land at once, ν = 0 for min(land_s, 1 s), flush the log ──▶ Done (exit ≠ 0)
//! ```
//!
//! The link's receive side (pose) is written by another thread into a [`Latest`] seqlock, so a tick reads it
//! without a lock and without allocating. Velocity comes from the link when it has one, from a
//! [`VelocityFilter`] on the pose otherwise. The log is written as the run goes and flushed every second, so a
//! crash loses at most the last second; `summary.json` holds latency, jitter and missed deadlines.
//!
//! The loop reads time from a [`Clock`]: the wall clock for a real flight, or a virtual clock that jumps to each
//! deadline, so that the simulated flight of [`crate::flight::simflight`] (faults injected into a simulated Bebop) runs
//! the very same state machine deterministically and as fast as the CPU allows.

use crate::episode::{self, Stop, Timing};
use crate::record::{Metrics, Recorder};
use crate::scenario::Safety;
use crate::stats::LogHistogram;
use crate::world::Adapter;
use ctrlgraph_blocks::quad::velocity::VelocityFilter;
use ctrlgraph_core::{Plan, Slot};
use serde_json::{json, Value};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where the flight loop's time comes from.
#[derive(Clone, Debug)]
pub enum Clock {
    /// The monotonic wall clock: the loop sleeps until each deadline (a real flight, or a simulated one paced in
    /// real time).
    Wall,
    /// A virtual clock shared with a simulated link: waiting for a deadline sets the time to it at once.
    Virtual(Rc<Cell<Instant>>),
}

impl Clock {
    /// A virtual clock starting now.
    pub fn new_virtual() -> Clock {
        Clock::Virtual(Rc::new(Cell::new(Instant::now())))
    }

    /// The current time.
    pub fn now(&self) -> Instant {
        match self {
            Clock::Wall => Instant::now(),
            Clock::Virtual(c) => c.get(),
        }
    }

    /// Returns at `deadline` (at once if it has passed).
    pub fn wait_until(&self, deadline: Instant) {
        match self {
            Clock::Wall => {
                let now = Instant::now();
                if deadline > now {
                    let d = deadline - now;
                    // Sleep most of the wait, spin the last 200 µs: the kernel's wake-up is late by tens of µs.
                    if d > Duration::from_micros(300) {
                        std::thread::sleep(d - Duration::from_micros(200));
                    }
                    while Instant::now() < deadline {
                        std::hint::spin_loop();
                    }
                }
            }
            Clock::Virtual(c) => {
                if deadline > c.get() {
                    c.set(deadline);
                }
            }
        }
    }
}

/// A single-writer, many-reader latest value of `N` floats plus its receive time, without locks: the writer bumps
/// a sequence number to odd, stores, bumps it to even; a reader retries while the number is odd or changed.
pub struct Latest<const N: usize> {
    seq: AtomicU64,
    vals: [AtomicU64; N],
    /// Nanoseconds since `epoch` of the last write, 0 before the first.
    stamp: AtomicU64,
    epoch: Instant,
}

impl<const N: usize> Latest<N> {
    /// An empty slot; times are measured from `epoch`.
    pub fn new(epoch: Instant) -> Self {
        Latest {
            seq: AtomicU64::new(0),
            vals: std::array::from_fn(|_| AtomicU64::new(0)),
            stamp: AtomicU64::new(0),
            epoch,
        }
    }

    /// Stores a new value, received now. Only one thread may write.
    pub fn write(&self, v: [f64; N]) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s + 1, Ordering::Release);
        std::sync::atomic::fence(Ordering::Release);
        for (a, x) in self.vals.iter().zip(v) {
            a.store(x.to_bits(), Ordering::Relaxed);
        }
        let ns = self.epoch.elapsed().as_nanos().max(1) as u64;
        self.stamp.store(ns, Ordering::Relaxed);
        self.seq.store(s + 2, Ordering::Release);
    }

    /// The latest value and when it was received, or `None` before the first write.
    pub fn read(&self) -> Option<([f64; N], Instant)> {
        loop {
            let s0 = self.seq.load(Ordering::Acquire);
            if s0 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let v: [f64; N] =
                std::array::from_fn(|i| f64::from_bits(self.vals[i].load(Ordering::Relaxed)));
            let ns = self.stamp.load(Ordering::Relaxed);
            std::sync::atomic::fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s0 {
                return (ns > 0).then(|| (v, self.epoch + Duration::from_nanos(ns)));
            }
        }
    }
}

/// After SIGINT/SIGTERM the zero command is sent for at most this long after the land request (or `land_s`, if
/// shorter) before the process exits: whoever pressed Ctrl-C wants it to end within 2 s, whatever `land_s` says.
pub const INTERRUPTED_LAND_MAX_S: f64 = 1.0;

/// What a vehicle link offers the real-time loop.
pub trait Link {
    /// The latest pose [x, y, z, ψ] and its receive time.
    fn pose(&self) -> Option<([f64; 4], Instant)>;
    /// The latest velocity, when the link measures one (otherwise it is estimated from the pose).
    fn velocity(&self) -> Option<[f64; 4]> {
        None
    }
    /// Sends a velocity command ν (already saturated to [−1, 1]).
    fn send_cmd(&mut self, nu: [f64; 4]);
    /// Asks the vehicle to take off.
    fn takeoff(&mut self);
    /// Asks the vehicle to land.
    fn land(&mut self);
    /// `Err(why)` once the link is lost (e.g. the ROS master died).
    fn health(&self) -> Result<(), String>;
    /// Messages to the vehicle (commands, takeoff, land) the link failed to send so far: in the log and the
    /// summary, as the vehicle may have missed them.
    fn send_errors(&self) -> u64 {
        0
    }
    /// One line for the summary.
    fn describe(&self) -> String;
}

/// The states of docs/adapters.md.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Waiting for the first pose.
    WaitPose,
    /// Took off, waiting `takeoff_s`.
    Takeoff,
    /// The diagram is in control.
    Flying,
    /// Zero command, then land.
    Failsafe,
    /// Land requested, zero command.
    Landing,
}

impl State {
    fn code(self) -> u8 {
        self as u8
    }
    fn name(self) -> &'static str {
        match self {
            State::WaitPose => "wait_pose",
            State::Takeoff => "takeoff",
            State::Flying => "flying",
            State::Failsafe => "failsafe",
            State::Landing => "landing",
        }
    }
}

/// How a flight ended.
#[derive(Debug)]
pub struct FlightReport {
    /// `summary.json`.
    pub summary: Value,
    /// Why the flight left `Flying` early, if it did.
    pub failsafe: Option<String>,
    /// Interrupted by a signal.
    pub interrupted: bool,
    /// The output folder.
    pub out_dir: PathBuf,
}

/// The flight log's own columns, between `t` and the probes (`send_errors`: the link's failed sends so far).
const FLIGHT_COLUMNS: [&str; 8] = [
    "wall_s",
    "state",
    "pose_age_s",
    "sent.cmd[0]",
    "sent.cmd[1]",
    "sent.cmd[2]",
    "sent.cmd[3]",
    "send_errors",
];

/// What the flight loop tracks about the pose stream in `Flying`: the velocity estimate, the frozen-pose detector
/// and the divergence guards.
struct PoseMonitor {
    vel: VelocityFilter,
    /// Receive time and value of the last *new* sample.
    last: Option<(Instant, [f64; 4])>,
    /// Since when the samples have not changed.
    frozen_since: Option<Instant>,
    /// The first pose seen, where the vehicle took off.
    home: Option<[f64; 4]>,
}

impl PoseMonitor {
    fn new(safety: &Safety) -> Self {
        PoseMonitor {
            vel: VelocityFilter::new(safety.velocity_tau_s),
            last: None,
            frozen_since: None,
            home: None,
        }
    }

    /// Takes a finite, fresh pose `q` received at `at`; returns the velocity to feed the diagram (the link's, or
    /// the estimate), or why the flight must stop: a frozen tracker or a diverging vehicle.
    fn check(
        &mut self,
        q: [f64; 4],
        at: Instant,
        link_vel: Option<[f64; 4]>,
        safety: &Safety,
        period: f64,
        k: u64,
    ) -> Result<[f64; 4], String> {
        let mut frozen = None;
        // Differenced against the previous *sample*, not the previous tick: the tracker's 100 Hz does not beat
        // in step with the control period.
        if self.last.map(|(t, _)| t) != Some(at) {
            let dt = self.last.map_or(period, |(t, _)| (at - t).as_secs_f64());
            self.vel.push(&q, dt);
            match self.last {
                Some((t, p)) if p.map(f64::to_bits) == q.map(f64::to_bits) => {
                    let held = (at - *self.frozen_since.get_or_insert(t)).as_secs_f64();
                    if safety.frozen_pose_s > 0.0 && held >= safety.frozen_pose_s {
                        frozen = Some(format!(
                            "pose frozen: the tracker has sent the same pose {q:?} for {:.0} ms \
                             (limit {:.0} ms, frozen_pose_s) though its timestamps advance",
                            held * 1e3,
                            safety.frozen_pose_s * 1e3
                        ));
                    }
                }
                _ => self.frozen_since = None,
            }
            self.last = Some((at, q));
        }
        if let Some(f) = frozen {
            return Err(f);
        }
        let v = link_vel.unwrap_or_else(|| self.vel.current());
        let norm3 = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let speed = norm3([v[0], v[1], v[2]]);
        let h = self.home.unwrap_or(q);
        let dist = norm3([q[0] - h[0], q[1] - h[1], q[2] - h[2]]);
        if safety.max_speed_mps > 0.0 && (speed > safety.max_speed_mps || speed.is_nan()) {
            return Err(format!(
                "divergence: speed {speed:.2} m/s above the limit {} m/s (max_speed_mps), pose {q:?} (tick {k})",
                safety.max_speed_mps
            ));
        }
        if safety.max_distance_m > 0.0 && (dist > safety.max_distance_m || dist.is_nan()) {
            return Err(format!(
                "divergence: {dist:.2} m from the takeoff point, above the limit {} m (max_distance_m), \
                 pose {q:?} (tick {k})",
                safety.max_distance_m
            ));
        }
        Ok(v)
    }
}

/// Where the diagram's `Io` block is.
struct IoSlots {
    pose: Slot,
    vel: Option<Slot>,
    cmd: Slot,
}

/// The vehicle during one flying tick, as the episode's world: senses the checked pose (and velocity estimate),
/// acts by sending the command, clamped to the Bebop's ±1.
struct Vehicle<'a> {
    io: &'a IoSlots,
    pose: [f64; 4],
    vel: [f64; 4],
    link: &'a mut dyn Link,
    sent: [f64; 4],
}

impl Adapter for Vehicle<'_> {
    fn sense(&mut self, plan: &mut Plan) {
        plan.write(self.io.pose, &self.pose);
        if let Some(vs) = self.io.vel {
            plan.write(vs, &self.vel);
        }
    }
    fn act(&mut self, plan: &Plan) {
        let c = plan.read(self.io.cmd);
        self.sent = [c[0], c[1], c[2], c[3]].map(|v| v.clamp(-1.0, 1.0));
        self.link.send_cmd(self.sent);
    }
    fn describe(&self) -> String {
        self.link.describe()
    }
}

/// `Err(why)` when the diagram's `Io` block is not one a vehicle link (ROS 1 or simulated flight) can bind: one
/// `Io` block with output `pose` [4], optional `vel` [4], input `cmd` [4], nothing else.
pub fn check_io(plan: &Plan) -> Result<(), String> {
    io_slots(plan).map(|_| ())
}

fn io_slots(plan: &Plan) -> Result<IoSlots, String> {
    let io = match plan.io() {
        [io] => io,
        other => {
            return Err(format!(
                "a real-time flight needs exactly one `Io` block, the diagram has {}",
                other.len()
            ))
        }
    };
    let find = |list: &[(String, Slot)], name: &str, len: usize| -> Result<Option<Slot>, String> {
        match list.iter().find(|(n, _)| n == name) {
            Some((_, s)) if s.len == len => Ok(Some(*s)),
            Some((_, s)) => Err(format!(
                "`{}.{name}` has {} elements; the vehicle link gives {len}",
                io.block, s.len
            )),
            None => Ok(None),
        }
    };
    let pose = find(&io.outputs, "pose", 4)?.ok_or_else(|| {
        format!(
            "`{}` has no output `pose` [4] for the tracker's pose",
            io.block
        )
    })?;
    let vel = find(&io.outputs, "vel", 4)?;
    let cmd = find(&io.inputs, "cmd", 4)?
        .ok_or_else(|| format!("`{}` has no input `cmd` [4] for the command", io.block))?;
    for (n, _) in &io.outputs {
        if !["pose", "vel"].contains(&n.as_str()) {
            return Err(format!(
                "`{}.{n}`: a real vehicle cannot provide this signal (only `pose` and `vel`); \
                 oracle diagrams (the true wind force) run in simulation only",
                io.block
            ));
        }
    }
    Ok(IoSlots { pose, vel, cmd })
}

/// Flies `plan` through `link` for `duration` seconds of control, paced by the monotonic clock. `stop` is set by
/// a signal handler (or a test) to interrupt. Writes `out/log.csv` as it goes and `out/summary.json` at the end.
pub fn fly(
    plan: Plan,
    metrics_decl: &[ctrlgraph_core::diagram::KindDecl],
    link: &mut dyn Link,
    safety: &Safety,
    duration: f64,
    out: &Path,
    stop: &AtomicBool,
) -> Result<FlightReport, String> {
    fly_with_clock(
        plan,
        metrics_decl,
        link,
        safety,
        duration,
        out,
        stop,
        &Clock::Wall,
    )
}

/// [`fly`] with the time taken from `clock` (a virtual clock for simulated flights).
#[allow(clippy::too_many_arguments)]
pub fn fly_with_clock(
    mut plan: Plan,
    metrics_decl: &[ctrlgraph_core::diagram::KindDecl],
    link: &mut dyn Link,
    safety: &Safety,
    duration: f64,
    out: &Path,
    stop: &AtomicBool,
    clock: &Clock,
) -> Result<FlightReport, String> {
    let io = io_slots(&plan)?;
    let _lock = crate::record::lock::lock_out_dir(out)?;
    let period = plan.period();
    let ticks = (duration / period).round() as usize;
    // Streaming: a flight's memory does not grow with its duration (one run, so no per-tick series is needed).
    let mut metrics = Metrics::streaming(metrics_decl, &plan)
        .map_err(|d| ctrlgraph_core::Diagnostics(d).render(false))?;
    // Flushed every second: a crash loses at most the last second.
    let mut log = Recorder::with_columns(
        &out.join("log.csv"),
        &plan,
        &FLIGHT_COLUMNS,
        Some(Duration::from_secs(1)),
    )?;
    let mut monitor = PoseMonitor::new(safety);
    let t_period = Duration::from_secs_f64(period);
    let start = clock.now();
    let mut state = State::WaitPose;
    let mut state_since = start;
    let mut transitions: Vec<Value> = vec![json!({"t": 0.0, "state": state.name()})];
    let mut failsafe: Option<String> = None;
    let mut interrupted = false;
    // Tick timing as streaming histograms: a fixed 30 KB each however long the flight (a Vec per tick grew with
    // it), p50/p99 within 0.8 %, max exact; adding neither allocates nor grows the resident set past those pages.
    let mut late_ns = LogHistogram::new();
    let mut work_ns = LogHistogram::new();
    let mut ticks_run = 0usize;
    let mut missed = 0usize;
    let mut flying_ticks = 0usize;
    let mut k: u64 = 0;
    let mut finished = false;
    let zero = [0.0; 4];
    let set = |s: State, now: Instant, st: &mut State, since: &mut Instant, tr: &mut Vec<Value>| {
        *st = s;
        *since = now;
        tr.push(json!({"t": (now - start).as_secs_f64(), "state": s.name()}));
    };
    loop {
        let deadline = start + t_period.mul_f64(k as f64);
        clock.wait_until(deadline);
        let t0 = clock.now();
        late_ns.add((t0 - deadline).as_secs_f64() * 1e9);
        ticks_run += 1;
        let wall = (t0 - start).as_secs_f64();
        if stop.load(Ordering::Relaxed) && !interrupted {
            interrupted = true;
            failsafe.get_or_insert_with(|| "interrupted by a signal".into());
            link.send_cmd(zero);
            link.land();
            set(
                State::Landing,
                t0,
                &mut state,
                &mut state_since,
                &mut transitions,
            );
        }
        let pose = link.pose();
        let age = pose.map_or(f64::INFINITY, |(_, at)| {
            t0.saturating_duration_since(at).as_secs_f64()
        });
        let mut sent = zero;
        match state {
            State::WaitPose => {
                if let Some((q, _)) = pose {
                    monitor.home = Some(q);
                    link.takeoff();
                    set(
                        State::Takeoff,
                        t0,
                        &mut state,
                        &mut state_since,
                        &mut transitions,
                    );
                } else if wall > safety.first_pose_timeout_s {
                    return Err(format!(
                        "no pose from the tracker within {} s ({}); is it publishing? (`rostopic hz` on the pose topic)",
                        safety.first_pose_timeout_s,
                        link.describe()
                    ));
                }
            }
            State::Takeoff => {
                link.send_cmd(zero);
                if (t0 - state_since).as_secs_f64() >= safety.takeoff_s {
                    set(
                        State::Flying,
                        t0,
                        &mut state,
                        &mut state_since,
                        &mut transitions,
                    );
                }
            }
            State::Flying => {
                let reason = if let Err(e) = link.health() {
                    Some(format!("vehicle link lost: {e}"))
                } else {
                    match pose {
                        None => Some("no pose".to_string()),
                        Some((q, _)) if age > safety.pose_timeout_s => Some(format!(
                            "pose stale: last one {:.0} ms old (limit {:.0} ms), last value {q:?}",
                            age * 1e3,
                            safety.pose_timeout_s * 1e3
                        )),
                        Some((q, _)) if q.iter().any(|v| !v.is_finite()) => Some(format!(
                            "non-finite pose from the tracker: {q:?} (tick {k})"
                        )),
                        Some((q, at)) => {
                            match monitor.check(q, at, link.velocity(), safety, period, k) {
                                Err(why) => Some(why),
                                Ok(v) => {
                                    let mut vehicle = Vehicle {
                                        io: &io,
                                        pose: q,
                                        vel: v,
                                        link: &mut *link,
                                        sent: zero,
                                    };
                                    let mut record = |_k: usize, p: &Plan| {
                                        metrics.record(p);
                                        Ok(())
                                    };
                                    let r = episode::tick(
                                        flying_ticks,
                                        &mut plan,
                                        &mut vehicle,
                                        &mut record,
                                        &mut Timing::Off,
                                    );
                                    sent = vehicle.sent;
                                    match r {
                                        Err(Stop::NonFinite { error, .. }) => {
                                            Some(format!("{error}"))
                                        }
                                        Err(Stop::Observer { message, .. }) => Some(message),
                                        Ok(()) => {
                                            flying_ticks += 1;
                                            None
                                        }
                                    }
                                }
                            }
                        }
                    }
                };
                if let Some(r) = reason {
                    failsafe = Some(r);
                    sent = zero;
                    link.send_cmd(zero);
                    set(
                        State::Failsafe,
                        t0,
                        &mut state,
                        &mut state_since,
                        &mut transitions,
                    );
                } else if flying_ticks >= ticks {
                    link.send_cmd(zero);
                    link.land();
                    set(
                        State::Landing,
                        t0,
                        &mut state,
                        &mut state_since,
                        &mut transitions,
                    );
                }
            }
            State::Failsafe => {
                link.send_cmd(zero);
                if (t0 - state_since).as_secs_f64() >= safety.hold_s {
                    link.land();
                    set(
                        State::Landing,
                        t0,
                        &mut state,
                        &mut state_since,
                        &mut transitions,
                    );
                }
            }
            State::Landing => {
                link.send_cmd(zero);
                let land_s = if interrupted {
                    safety.land_s.min(INTERRUPTED_LAND_MAX_S)
                } else {
                    safety.land_s
                };
                finished = (t0 - state_since).as_secs_f64() >= land_s;
            }
        }
        let own = [
            wall,
            f64::from(state.code()),
            age,
            sent[0],
            sent[1],
            sent[2],
            sent[3],
            link.send_errors() as f64,
        ];
        log.row_with(plan.time(), &own, &plan)?;
        let done = clock.now();
        work_ns.add((done - t0).as_secs_f64() * 1e9);
        if done > deadline + t_period {
            missed += 1;
        }
        k += 1;
        if finished {
            break;
        }
    }
    log.finish()?;
    let on_time = 100.0 * (ticks_run - missed) as f64 / ticks_run.max(1) as f64;
    let m = metrics.finish_run();
    let summary = json!({
        "diagram": plan.name(),
        "io": link.describe(),
        "period_s": period,
        "duration_s": duration,
        "control_ticks": flying_ticks,
        "ticks": ticks_run,
        "failsafe": failsafe,
        "interrupted": interrupted,
        "send_errors": link.send_errors(),
        "states": transitions,
        "timing": {
            "start_late_us": {"p50": late_ns.quantile(0.5) / 1e3, "p99": late_ns.quantile(0.99) / 1e3, "max": late_ns.max() / 1e3},
            "tick_work_us": {"p50": work_ns.quantile(0.5) / 1e3, "p99": work_ns.quantile(0.99) / 1e3, "max": work_ns.max() / 1e3},
            "missed_deadlines": missed,
            "on_time_pct": on_time,
        },
        "metrics": Value::Object(m),
        "safety": {
            "pose_timeout_s": safety.pose_timeout_s, "hold_s": safety.hold_s, "takeoff_s": safety.takeoff_s,
            "land_s": safety.land_s, "velocity_tau_s": safety.velocity_tau_s,
            "frozen_pose_s": safety.frozen_pose_s, "max_speed_mps": safety.max_speed_mps,
            "max_distance_m": safety.max_distance_m,
        },
    });
    crate::record::write_fresh(
        &out.join("summary.json"),
        (serde_json::to_string_pretty(&summary).expect("json") + "\n").as_bytes(),
    )?;
    Ok(FlightReport {
        summary,
        failsafe,
        interrupted,
        out_dir: out.to_path_buf(),
    })
}

/// A stop flag shared with a signal handler.
pub fn stop_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}

/// A stop flag that SIGINT and SIGTERM set, so that a flight ends in its documented landing, with its log.
#[cfg(feature = "ros1")]
pub fn stop_on_signals() -> Result<Arc<AtomicBool>, String> {
    let stop = stop_flag();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
    }
    Ok(stop)
}
