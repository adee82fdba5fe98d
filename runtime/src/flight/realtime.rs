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
//! [`VelocityFilter`] on the pose otherwise. The control thread never writes the log itself: it pushes each tick's
//! row (`t`, the flight columns, the probes) into a bounded wait-free ring ([`rtrb`]), and a writer thread drains
//! it into `log.csv`, flushed every second so a crash loses at most the last second. A full ring drops the row
//! rather than delay the tick; the count is `log_rows_dropped` in `summary.json`, which also holds latency,
//! jitter and missed deadlines. [`FlightOptions`] can put the control thread on SCHED_FIFO and lock the process's
//! memory (`--rt-priority`, `--mlockall`).
//!
//! The loop reads time from a [`Clock`]: the wall clock for a real flight, or a virtual clock that jumps to each
//! deadline, so that the simulated flight of [`crate::flight::simflight`] (faults injected into a simulated Bebop) runs
//! the very same state machine deterministically and as fast as the CPU allows.

use crate::episode::{self, Stop, Timing};
use crate::record::live::{Live, SceneSlots};
use crate::record::{DiagramSource, Formats, McapRecorder, Metrics, Recorder};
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
use std::sync::{Arc, Mutex};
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
    /// The name of the state whose [`State::code`] is `code` (as the log's `state` column holds it).
    pub fn name_of(code: f64) -> &'static str {
        [
            State::WaitPose,
            State::Takeoff,
            State::Flying,
            State::Failsafe,
            State::Landing,
        ]
        .into_iter()
        .find(|s| f64::from(s.code()) == code)
        .map_or("?", State::name)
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

/// How the control thread runs, beyond the diagram and the safety settings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlightOptions {
    /// Put the control thread on SCHED_FIFO at this priority (1–99) for the flight (`--rt-priority`).
    pub rt_priority: Option<i32>,
    /// Lock all of the process's memory, now and future (`--mlockall`), so that no tick waits on a page fault.
    pub mlockall: bool,
    /// Rows the log ring holds before a tick's row is dropped (tests make it tiny to force drops).
    pub log_queue_rows: usize,
    /// What a tick does when the log ring is full; `None`: drop on the wall clock, wait on a virtual clock.
    pub log_full: Option<LogFull>,
    /// Which logs the writer thread writes: `log.csv`, `log.mcap` (`--record`).
    pub formats: Formats,
    /// The diagram's files and hash, attached to `log.mcap` (the flight runners set it after loading).
    pub source: Option<DiagramSource>,
    /// Keys the caller adds to `summary.json` (and to `log.mcap`'s `summary` metadata): scenario, seed, ….
    pub summary_extra: Vec<(String, Value)>,
    /// Serve the live view on this address (`--live`, [`crate::record::live`]).
    pub live: Option<String>,
}

/// What a tick does with its log row when the ring is full (the writer thread has fallen behind).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFull {
    /// Drop the row and count it (`log_rows_dropped`): a real-time tick never waits for the disk.
    Drop,
    /// Wait for the writer: a virtual-clock flight has no deadline to miss, and its log is to be complete.
    Wait,
}

impl FlightOptions {
    /// No real-time scheduling, no memory locking, a ring of [`LOG_QUEUE_ROWS`].
    pub const DEFAULT: FlightOptions = FlightOptions {
        rt_priority: None,
        mlockall: false,
        log_queue_rows: LOG_QUEUE_ROWS,
        log_full: None,
        formats: Formats::CSV,
        source: None,
        summary_extra: Vec::new(),
        live: None,
    };
}

impl Default for FlightOptions {
    fn default() -> Self {
        FlightOptions::DEFAULT
    }
}

/// The log ring's default size: 40 s of rows at 100 Hz, far more than a disk stall lasts, a few MB at most.
pub const LOG_QUEUE_ROWS: usize = 4096;

/// What [`fly`] and [`fly_with_clock`] use: the command line sets it once from `--rt-priority` / `--mlockall`
/// (the flight runners between it and the loop need not carry them).
static DEFAULT_OPTIONS: Mutex<FlightOptions> = Mutex::new(FlightOptions::DEFAULT);

/// Sets the options of the next flights flown through [`fly`] or [`fly_with_clock`].
pub fn set_default_options(o: FlightOptions) {
    *DEFAULT_OPTIONS.lock().unwrap_or_else(|e| e.into_inner()) = o;
}

/// The options [`set_default_options`] set (the flight runners add the diagram's source and summary keys).
pub fn default_options() -> FlightOptions {
    DEFAULT_OPTIONS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
}

/// What the real-time settings came to, for the summary; undone by [`RealTime::restore`].
#[derive(Default)]
struct RealTime {
    /// The control thread's scheduling before SCHED_FIFO (policy, priority), to restore after the flight.
    previous: Option<(i32, i32)>,
    locked: bool,
    warnings: Vec<String>,
}

impl RealTime {
    /// Applies `o` to the calling (control) thread. Not permitted is a warning, not an error: the flight goes on
    /// with the normal scheduler (a real-time priority narrows the tail of the tick timing, it is not what keeps the
    /// vehicle safe; the watchdogs are), and the summary says what was applied.
    fn apply(o: &FlightOptions) -> RealTime {
        let mut rt = RealTime::default();
        if o.mlockall {
            match lock_memory() {
                Ok(()) => rt.locked = true,
                Err(e) => rt.warnings.push(format!(
                    "warning: --mlockall: {e}; it needs CAP_IPC_LOCK (root) or a locked-memory limit as large as \
                     the process (`ulimit -l unlimited`, or `memlock` in /etc/security/limits.conf); flying \
                     with unlocked memory"
                )),
            }
        }
        if let Some(p) = o.rt_priority {
            match set_fifo(p) {
                Ok(prev) => rt.previous = Some(prev),
                Err(e) => rt.warnings.push(format!(
                    "warning: --rt-priority {p}: {e}; SCHED_FIFO needs CAP_SYS_NICE (root) or a real-time \
                     priority limit of at least {p} (`ulimit -r {p}`, or `rtprio` in /etc/security/limits.conf); \
                     flying with the normal scheduler"
                )),
            }
        }
        for w in &rt.warnings {
            eprintln!("{w}");
        }
        rt
    }

    fn summary(&self, o: &FlightOptions) -> Value {
        json!({
            "rt_priority": o.rt_priority,
            "rt_priority_applied": self.previous.is_some(),
            "mlockall": o.mlockall,
            "mlockall_applied": self.locked,
            "warnings": self.warnings,
        })
    }

    /// Puts the control thread back on its scheduler and unlocks memory: in-process callers (tests, campaigns)
    /// go on as before the flight.
    fn restore(&self) {
        #[cfg(target_os = "linux")]
        {
            if let Some((policy, prio)) = self.previous {
                let p = libc::sched_param {
                    sched_priority: prio,
                };
                // SAFETY: `p` is a valid sched_param; 0 names the calling thread. Lowering never needs a privilege.
                unsafe { libc::sched_setscheduler(0, policy, &p) };
            }
            if self.locked {
                // SAFETY: no arguments; undoes mlockall.
                unsafe { libc::munlockall() };
            }
        }
    }
}

/// mlockall(MCL_CURRENT | MCL_FUTURE), or why not.
fn lock_memory() -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: flags only; no memory is passed.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    }
    #[cfg(not(target_os = "linux"))]
    Err("only supported on Linux".into())
}

/// Puts the calling thread on SCHED_FIFO at `prio`; returns its previous policy and priority, or why not.
fn set_fifo(prio: i32) -> Result<(i32, i32), String> {
    #[cfg(target_os = "linux")]
    {
        let mut old = libc::sched_param { sched_priority: 0 };
        // SAFETY: 0 names the calling thread; `old` and `p` are valid sched_params.
        let policy = unsafe { libc::sched_getscheduler(0) };
        if policy < 0 || unsafe { libc::sched_getparam(0, &mut old) } != 0 {
            return Err(format!(
                "cannot read the thread's scheduler ({})",
                std::io::Error::last_os_error()
            ));
        }
        let p = libc::sched_param {
            sched_priority: prio,
        };
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } == 0 {
            Ok((policy, old.sched_priority))
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = prio;
        Err("only supported on Linux".into())
    }
}

/// The live view's messages of one log row (on the writer thread): every probe, `/flight`, and the 3-D scene from
/// `scene` (the pose's and the reference's offsets in `buf`), all at the row's wall time.
fn publish_row(
    live: &Live,
    channels: &[crate::record::mcap::ChannelSpec],
    head: &[f64],
    buf: &[f64],
    scene: Option<&SceneSlots>,
    json: &mut Vec<u8>,
) {
    use crate::record::{live as lv, mcap as mc};
    if !live.has_clients() {
        return;
    }
    let log_ns = mc::ns(head[1]);
    let n_probes = channels.len() - 2;
    for (i, c) in channels[..n_probes].iter().enumerate() {
        mc::encode_probe(json, head[0], &c.offsets, buf);
        live.publish(i as u32, log_ns, json);
    }
    let own: &[f64; FLIGHT_COLUMNS.len()] = head[1..].try_into().expect("the flight columns");
    mc::encode_flight(json, head[0], own, State::name_of(own[1]));
    live.publish(n_probes as u32, log_ns, json);
    let Some(scene) = scene else { return };
    let (q, r) = scene.read(buf);
    let base = live.scene_base();
    lv::encode_pose(json, log_ns, &q);
    live.publish(base + lv::POSE, log_ns, json);
    if let Some(r) = &r {
        lv::encode_pose(json, log_ns, &[r[0], r[1], r[2], 0.0]);
        live.publish(base + lv::REFERENCE, log_ns, json);
    }
    lv::encode_scene(json, log_ns, &q, r.as_ref().map(|r| &r[..]));
    live.publish(base + lv::SCENE, log_ns, json);
}

/// The control thread's end of the logs: pushes a tick's row (and, for `log.mcap`, its timing) into a ring, or
/// drops and counts it when full.
struct LogQueue {
    tx: rtrb::Producer<f64>,
    /// Tick timing for `log.mcap`'s `/timing`: wall_s, start late (µs), work (µs), missed (0/1), missed so far.
    timing: Option<rtrb::Producer<f64>>,
    /// One row, reused every tick: `t`, the flight columns, the probed elements.
    row: Vec<f64>,
    /// Buffer offsets of the probed elements, in column order.
    offsets: Vec<usize>,
    dropped: u64,
    full: LogFull,
    writer: std::thread::JoinHandle<Written>,
}

/// What the writer thread leaves: rows written, the MCAP log to finish with the summary, the first write error.
type Written = (u64, Option<McapRecorder>, Option<String>);

/// Values per tick on the timing ring.
const TIMING_WIDTH: usize = 5;

impl LogQueue {
    /// Creates the logs in `dir` (errors now, before takeoff) and starts the writer thread.
    fn start(
        dir: &Path,
        plan: &Plan,
        rows: usize,
        full: LogFull,
        formats: Formats,
        source: Option<&DiagramSource>,
        live: Option<Arc<Live>>,
    ) -> Result<LogQueue, String> {
        let mut csv = if formats.csv {
            Some(Recorder::with_columns(
                &dir.join("log.csv"),
                plan,
                &FLIGHT_COLUMNS,
                Some(Duration::from_secs(1)),
            )?)
        } else {
            None
        };
        let mut mcap = if formats.mcap {
            let empty = DiagramSource::default();
            Some(
                McapRecorder::create(&dir.join("log.mcap"), plan, source.unwrap_or(&empty), true)?
                    .with_flush(Duration::from_secs(1)),
            )
        } else {
            None
        };
        let mut offsets: Vec<usize> = plan
            .probes()
            .iter()
            .flat_map(|p| p.columns.iter().map(|c| c.offset))
            .collect();
        // The 3-D scene's pose (4) and reference (3, if any) ride along after the probes, for log.mcap's and the
        // live view's `/pose`, `/reference`, `/scene` (read out of the shadow buffer below).
        let scene = if formats.mcap || live.is_some() {
            crate::record::live::scene_slots(plan)
        } else {
            None
        };
        if let Some(sc) = &scene {
            offsets.extend(sc.offsets());
        }
        let live_channels = crate::record::mcap::channels(plan, true);
        let width = 1 + FLIGHT_COLUMNS.len() + offsets.len();
        let (tx, mut rx) = rtrb::RingBuffer::<f64>::new(rows.max(1) * width);
        let (timing, mut timing_rx) = if formats.mcap || live.is_some() {
            let (t, r) = rtrb::RingBuffer::<f64>::new(rows.max(1) * TIMING_WIDTH);
            (Some(t), Some(r))
        } else {
            (None, None)
        };
        // The recorders read the probes out of a plan's buffer: the writer keeps a copy of the plan whose buffer
        // it fills from each row (its blocks never run).
        let mut shadow = plan.clone();
        let cols = offsets.clone();
        let writer = std::thread::Builder::new()
            .name("ctrlgraph-log".into())
            .spawn(move || -> Written {
                let mut row = vec![0.0; width];
                let mut trow = [0.0; TIMING_WIDTH];
                let mut json = Vec::with_capacity(512);
                let mut written = 0u64;
                let mut error: Option<String> = None;
                let own_n = FLIGHT_COLUMNS.len();
                let fail = |e: String, error: &mut Option<String>| {
                    if error.is_none() {
                        eprintln!(
                            "warning: {e}; the flight goes on without its log (summary.json says so at the end)"
                        );
                        *error = Some(e);
                    }
                };
                loop {
                    // Read before draining: once the control thread is gone, the drain below sees every row.
                    let abandoned = rx.is_abandoned();
                    while rx.pop_entire_slice(&mut row).is_ok() {
                        if error.is_some() {
                            continue; // keep draining, so the ring never fills behind a failed disk
                        }
                        for (&o, &v) in cols.iter().zip(&row[1 + own_n..]) {
                            shadow.write(ctrlgraph_core::Slot { offset: o, len: 1 }, &[v]);
                        }
                        let own: &[f64; FLIGHT_COLUMNS.len()] =
                            row[1..1 + own_n].try_into().expect("the flight columns");
                        let mut r = Ok(());
                        if let Some(c) = csv.as_mut() {
                            r = c.row_with(row[0], own, &shadow);
                        }
                        if let (Ok(()), Some(m)) = (&r, mcap.as_mut()) {
                            r = m
                                .probes(row[1], row[0], shadow.buffer())
                                .and_then(|()| m.flight(row[0], own, State::name_of(own[1])));
                        }
                        match r {
                            Ok(()) => written += 1,
                            Err(e) => fail(e, &mut error),
                        }
                        if let Some(live) = &live {
                            publish_row(
                                live,
                                &live_channels,
                                &row[..1 + own_n],
                                shadow.buffer(),
                                scene.as_ref(),
                                &mut json,
                            );
                        }
                    }
                    if let Some(trx) = timing_rx.as_mut() {
                        while trx.pop_entire_slice(&mut trow).is_ok() {
                            if let Some(live) = &live {
                                if live.has_clients() {
                                    crate::record::mcap::encode_timing(&mut json, &trow);
                                    let timing = live_channels.len() as u32 - 1;
                                    live.publish(timing, crate::record::mcap::ns(trow[0]), &json);
                                }
                            }
                            let Some(m) = mcap.as_mut() else { continue };
                            if error.is_none() {
                                if let Err(e) =
                                    m.timing(&trow)
                                {
                                    fail(e, &mut error);
                                }
                            }
                        }
                    }
                    if let (Some(m), None) = (mcap.as_mut(), &error) {
                        if let Err(e) = m.tick_flush() {
                            fail(e, &mut error);
                        }
                    }
                    if abandoned {
                        break;
                    }
                    // A few ms of rows at a time: cheap for the writer, and far inside the ring's size.
                    std::thread::sleep(Duration::from_millis(2));
                }
                if error.is_none() {
                    if let Some(c) = csv {
                        if let Err(e) = c.finish() {
                            error = Some(e);
                        }
                    }
                }
                (written, mcap, error)
            })
            .map_err(|e| format!("cannot start the log writer thread: {e}"))?;
        Ok(LogQueue {
            tx,
            timing,
            row: vec![0.0; width],
            offsets,
            dropped: 0,
            full,
            writer,
        })
    }

    /// Queues one row without allocating; a full ring drops it ([`LogFull::Drop`], never blocking) or waits.
    #[inline]
    fn push(&mut self, t: f64, own: &[f64; FLIGHT_COLUMNS.len()], plan: &Plan) {
        let buf = plan.buffer();
        self.row[0] = t;
        self.row[1..1 + own.len()].copy_from_slice(own);
        for (d, &o) in self.row[1 + own.len()..].iter_mut().zip(&self.offsets) {
            *d = buf[o];
        }
        while self.tx.push_entire_slice(&self.row).is_err() {
            // (A writer that is gone cannot drain: drop then too, rather than wait forever.)
            if self.full == LogFull::Drop || self.tx.is_abandoned() {
                self.dropped += 1;
                return;
            }
            std::thread::yield_now();
        }
    }

    /// Queues a tick's timing for `log.mcap` (a full ring: as [`LogQueue::push`]).
    #[inline]
    fn timing(&mut self, t: [f64; TIMING_WIDTH]) {
        if let Some(tx) = self.timing.as_mut() {
            // As the rows: a virtual-clock flight waits for the writer, a real-time one never does.
            while tx.push_entire_slice(&t).is_err() {
                if self.full == LogFull::Drop || tx.is_abandoned() {
                    return;
                }
                std::thread::yield_now();
            }
        }
    }

    /// Ends the rings, waits for the writer to write and flush every queued row; returns (written, dropped, the
    /// MCAP log to finish).
    fn finish(self) -> Result<(u64, u64, Option<McapRecorder>), String> {
        let LogQueue {
            tx,
            timing,
            dropped,
            writer,
            ..
        } = self;
        // The timing ring first: the writer drains it after the rows, once it sees the rows' ring abandoned.
        drop(timing);
        drop(tx);
        let (written, mcap, error) = writer
            .join()
            .map_err(|_| "the log writer thread panicked".to_string())?;
        match error {
            Some(e) => Err(e),
            None => Ok((written, dropped, mcap)),
        }
    }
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

/// [`fly`] with the time taken from `clock` (a virtual clock for simulated flights), with the options of
/// [`set_default_options`].
#[allow(clippy::too_many_arguments)]
pub fn fly_with_clock(
    plan: Plan,
    metrics_decl: &[ctrlgraph_core::diagram::KindDecl],
    link: &mut dyn Link,
    safety: &Safety,
    duration: f64,
    out: &Path,
    stop: &AtomicBool,
    clock: &Clock,
) -> Result<FlightReport, String> {
    fly_with_options(
        plan,
        metrics_decl,
        link,
        safety,
        duration,
        out,
        stop,
        clock,
        &default_options(),
    )
}

/// [`fly_with_clock`] with explicit [`FlightOptions`].
#[allow(clippy::too_many_arguments)]
pub fn fly_with_options(
    plan: Plan,
    metrics_decl: &[ctrlgraph_core::diagram::KindDecl],
    link: &mut dyn Link,
    safety: &Safety,
    duration: f64,
    out: &Path,
    stop: &AtomicBool,
    clock: &Clock,
    options: &FlightOptions,
) -> Result<FlightReport, String> {
    let io = io_slots(&plan)?;
    let _lock = crate::record::lock::lock_out_dir(out)?;
    // Streaming: a flight's memory does not grow with its duration (one run, so no per-tick series is needed).
    let metrics = Metrics::streaming(metrics_decl, &plan)
        .map_err(|d| ctrlgraph_core::Diagnostics(d).render(false))?;
    let full = options.log_full.unwrap_or(match clock {
        Clock::Wall => LogFull::Drop,
        Clock::Virtual(_) => LogFull::Wait,
    });
    // The live view's address is taken before anything flies: a bad one is an error now, not after takeoff.
    let live = match &options.live {
        Some(addr) => {
            let l = Arc::new(Live::bind(
                addr,
                &crate::record::mcap::channels(&plan, true),
            )?);
            eprintln!(
                "live view on ws://{} (Foxglove/Lichtblick: Open connection → Foxglove WebSocket)",
                l.addr()
            );
            Some(l)
        }
        None => None,
    };
    let mut log = LogQueue::start(
        out,
        &plan,
        options.log_queue_rows,
        full,
        options.formats,
        options.source.as_ref(),
        live.clone(),
    )?;
    // After the writer thread started, so that it stays on the normal scheduler (threads inherit the policy).
    let rt = RealTime::apply(options);
    let result = control_loop(
        plan, metrics, link, safety, duration, stop, clock, &io, &mut log,
    );
    rt.restore();
    // The writer is joined (every queued row written and flushed) on every path, an early error's too.
    let logged = log.finish();
    let (mut summary, failsafe, interrupted) = result?;
    let (written, dropped, mcap) = logged?;
    summary["log_rows_dropped"] = json!(dropped);
    summary["log_rows_written"] = json!(written);
    summary["control_thread"] = rt.summary(options);
    if let Some(l) = &live {
        summary["live"] = l.finish();
    }
    for (k, v) in &options.summary_extra {
        summary[k.as_str()] = v.clone();
    }
    if let Some(m) = mcap {
        let metrics = summary["metrics"].as_object().cloned().unwrap_or_default();
        m.finish(&summary, &metrics)?;
    }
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

/// The flight itself, from the first tick to the end of landing; the summary without the log's counts.
#[allow(clippy::too_many_arguments)]
fn control_loop(
    mut plan: Plan,
    mut metrics: Metrics,
    link: &mut dyn Link,
    safety: &Safety,
    duration: f64,
    stop: &AtomicBool,
    clock: &Clock,
    io: &IoSlots,
    log: &mut LogQueue,
) -> Result<(Value, Option<String>, bool), String> {
    let period = plan.period();
    let ticks = (duration / period).round() as usize;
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
                                        io,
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
        log.push(plan.time(), &own, &plan);
        let done = clock.now();
        let work = (done - t0).as_secs_f64() * 1e9;
        work_ns.add(work);
        let late_miss = done > deadline + t_period;
        if late_miss {
            missed += 1;
        }
        log.timing([
            wall,
            (t0 - deadline).as_secs_f64() * 1e9 / 1e3,
            work / 1e3,
            f64::from(u8::from(late_miss)),
            missed as f64,
        ]);
        k += 1;
        if finished {
            break;
        }
    }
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
    Ok((summary, failsafe, interrupted))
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
