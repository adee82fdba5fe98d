//! Real-time flight: a diagram ticked by a [`Clock`] at its period against a vehicle [`Link`] (the ROS 1 adapter,
//! [`crate::flight::ros1`], the simulated vehicle of [`crate::flight::simflight`], or a test double). [`fly`] is
//! the one entry point: it binds the diagram's `Io` block, starts the log writer ([`super::log_queue`]), applies the
//! real-time settings ([`super::settings`]), then runs the control loop, which each tick reads what the link
//! reports, asks the safety [`Supervisor`] what to do, does it through the link, and queues the tick's log row.
//! `summary.json` at the end holds the states, latency, jitter and missed deadlines.
//!
//! Velocity comes from the link when it has one, from the supervisor's estimate on the pose otherwise. On the
//! wall clock the loop sleeps to each deadline; on a virtual clock waiting sets the time, so a simulated flight
//! runs the very same loop and state machine deterministically and as fast as the CPU allows.

use super::clock::Clock;
use super::link::Link;
use super::log_queue::{FlightRow, LogQueue, TIMING_WIDTH};
use super::settings::{FlightOptions, LogFull, RealTime};
use super::supervisor::{Action, Observation, Supervisor};
use crate::episode::{self, Stop, Timing};
use crate::record::live::Live;
use crate::record::Metrics;
use crate::scenario::Safety;
use crate::stats::LogHistogram;
use crate::world::Adapter;
use ctrlgraph_core::diagram::KindDecl;
use ctrlgraph_core::{Plan, Slot};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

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

/// One flight, everything but the vehicle link: what [`fly`] takes.
pub struct Flight<'a> {
    /// The diagram, with one `Io` block a vehicle can bind ([`check_io`]).
    pub plan: Plan,
    /// The diagram's metric declarations (streamed into `summary.json`'s `metrics`).
    pub metrics: &'a [KindDecl],
    /// The safety state machine's settings.
    pub safety: Safety,
    /// Control duration (s): the diagram's ticks between takeoff and landing.
    pub duration: f64,
    /// The output folder: `log.csv` as the flight goes, `summary.json` at the end.
    pub out: PathBuf,
    /// Set by a signal handler (or a test) to interrupt: zero command, land.
    pub stop: &'a AtomicBool,
    /// The wall clock for a real flight, a virtual one for a simulated flight.
    pub clock: Clock,
    /// Logs, live view, summary keys, real-time scheduling.
    pub options: FlightOptions,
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

/// Flies `flight` through `link`: takeoff, `flight.duration` seconds of control, landing (or the failsafe, or a
/// stop), paced by `flight.clock`. Writes `out/log.csv` as it goes and `out/summary.json` at the end.
pub fn fly(flight: Flight<'_>, link: &mut dyn Link) -> Result<FlightReport, String> {
    let Flight {
        plan,
        metrics,
        safety,
        duration,
        out,
        stop,
        clock,
        options,
    } = flight;
    let io = io_slots(&plan)?;
    let _lock = crate::record::lock::lock_out_dir(&out)?;
    // Streaming: a flight's memory does not grow with its duration (one run, so no per-tick series is needed).
    let metrics = Metrics::streaming(metrics, &plan)
        .map_err(|d| ctrlgraph_core::Diagnostics(d).render(false))?;
    let full = options.log_full.unwrap_or(match clock {
        Clock::Wall => LogFull::Drop,
        Clock::Virtual(_) => LogFull::Wait,
    });
    let live = bind_live(&options, &plan)?;
    let mut log = LogQueue::start(&out, &plan, &options, full, live.clone())?;
    // After the writer thread started, so that it stays on the normal scheduler (threads inherit the policy).
    let rt = RealTime::apply(&options);
    let mut pilot = Pilot {
        plan,
        metrics,
        io,
        link,
        log: &mut log,
    };
    let result = pilot.fly(&safety, duration, stop, &clock);
    rt.restore();
    // The writer is joined (every queued row written and flushed) on every path, an early error's too.
    let logged = log.finish();
    let (mut summary, failsafe, interrupted) = result?;
    let (written, dropped, mcap) = logged?;
    summary["log_rows_dropped"] = json!(dropped);
    summary["log_rows_written"] = json!(written);
    summary["control_thread"] = rt.summary(&options);
    if let Some(l) = &live {
        summary["live"] = l.finish();
    }
    for (k, v) in &options.summary_extra {
        summary[k.as_str()] = v.clone();
    }
    if let Some(s) = &options.source {
        summary["inputs"] = json!(s.inputs);
    }
    if let Some((k, v)) = link.summary() {
        summary[k] = v;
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
        out_dir: out,
    })
}

/// The live view's address is taken before anything flies: a bad one is an error now, not after takeoff.
fn bind_live(options: &FlightOptions, plan: &Plan) -> Result<Option<Arc<Live>>, String> {
    let Some(addr) = &options.live else {
        return Ok(None);
    };
    let l = Arc::new(Live::bind(
        addr,
        &crate::record::mcap::channels(plan, true),
    )?);
    eprintln!(
        "live view on ws://{} (Foxglove/Lichtblick: Open connection → Foxglove WebSocket)",
        l.addr()
    );
    Ok(Some(l))
}

/// The zero command: taking off, in failsafe, landing.
const ZERO: [f64; 4] = [0.0; 4];

/// What the control loop works with besides the supervisor: the diagram and its metrics, the link, the log.
struct Pilot<'a> {
    plan: Plan,
    metrics: Metrics,
    io: IoSlots,
    link: &'a mut dyn Link,
    log: &'a mut LogQueue,
}

impl Pilot<'_> {
    /// The flight itself, from the first tick to the end of landing: each tick waits for its deadline, asks the
    /// supervisor what to do, does it, and logs. Returns the summary without the log's counts, the failsafe
    /// reason, and whether a stop ended it.
    fn fly(
        &mut self,
        safety: &Safety,
        duration: f64,
        stop: &AtomicBool,
        clock: &Clock,
    ) -> Result<(Value, Option<String>, bool), String> {
        let period = self.plan.period();
        let t_period = Duration::from_secs_f64(period);
        let start = clock.now();
        let mut sup = Supervisor::new(safety, period, duration, start);
        let mut stats = TickStats::new();
        for k in 0u64.. {
            let deadline = start + t_period.mul_f64(k as f64);
            clock.wait_until(deadline);
            let t0 = clock.now();
            // The stop flag first: a stop that comes while this tick talks to the link is the next tick's.
            let obs = Observation {
                stop: stop.load(Ordering::Relaxed),
                pose: self.link.pose(),
                health: self.link.health(),
                velocity: self.link.velocity(),
            };
            let sent = match sup.step(t0, &obs) {
                Action::NoFirstPose => return Err(no_first_pose(safety, &*self.link)),
                action => self.perform(action, &mut sup),
            };
            let wall = (t0 - start).as_secs_f64();
            let own: FlightRow = [
                wall,
                f64::from(sup.state().code()),
                obs.pose_age_s(t0),
                sent[0],
                sent[1],
                sent[2],
                sent[3],
                self.link.send_errors() as f64,
            ];
            self.log.push(self.plan.time(), &own, &self.plan);
            let timing = stats.add(wall, deadline, t0, clock.now(), t_period);
            self.log.timing(timing);
            if sup.finished() {
                break;
            }
        }
        let summary = self.summary(&sup, &stats, safety, duration);
        Ok((
            summary,
            sup.failsafe().map(str::to_string),
            sup.interrupted(),
        ))
    }

    /// Does `action` through the link; returns the command this tick sent, for the log (zero unless the diagram
    /// ran and its tick stood).
    fn perform(&mut self, action: Action, sup: &mut Supervisor) -> [f64; 4] {
        let Action::Control { pose, vel } = action else {
            self.send(&action);
            return ZERO;
        };
        let (sent, result) = self.control(pose, vel, sup.control_ticks());
        match sup.controlled(result) {
            None => sent,
            Some(then) => {
                self.send(&then);
                // The failsafe's zero replaces the diagram's command; landing after the last tick keeps it.
                if then == Action::Zero {
                    ZERO
                } else {
                    sent
                }
            }
        }
    }

    /// The link's part of an action other than [`Action::Control`].
    fn send(&mut self, action: &Action) {
        match action {
            Action::Wait | Action::NoFirstPose | Action::Control { .. } => {}
            Action::Takeoff => self.link.takeoff(),
            Action::Zero => self.link.send_cmd(ZERO),
            Action::Land => {
                self.link.send_cmd(ZERO);
                self.link.land();
            }
            Action::Interrupt => {
                self.link.send_cmd(ZERO);
                self.link.land();
                self.link.send_cmd(ZERO);
            }
        }
    }

    /// One tick of the diagram on `pose` and `vel` (control tick `k`), sending its command: the command sent and
    /// whether the tick stood (`Err`: a non-finite signal or a failed observer).
    fn control(
        &mut self,
        pose: [f64; 4],
        vel: [f64; 4],
        k: usize,
    ) -> ([f64; 4], Result<(), String>) {
        let mut vehicle = Vehicle {
            io: &self.io,
            pose,
            vel,
            link: &mut *self.link,
            sent: ZERO,
        };
        let metrics = &mut self.metrics;
        let mut record = |_k: usize, p: &Plan| {
            metrics.record(p);
            Ok(())
        };
        let r = episode::tick(
            k,
            &mut self.plan,
            &mut vehicle,
            &mut record,
            &mut Timing::Off,
        );
        let result = match r {
            Err(Stop::NonFinite { error, .. }) => Err(format!("{error}")),
            Err(Stop::Observer { message, .. }) => Err(message),
            Ok(()) => Ok(()),
        };
        (vehicle.sent, result)
    }

    /// `summary.json` as the loop knows it (the log's counts, the control thread and the caller's keys are added
    /// by [`fly`]).
    fn summary(
        &mut self,
        sup: &Supervisor,
        stats: &TickStats,
        safety: &Safety,
        duration: f64,
    ) -> Value {
        let states: Vec<Value> = sup
            .transitions()
            .iter()
            .map(|(t, s)| json!({"t": t, "state": s.name()}))
            .collect();
        let (late_ns, work_ns) = (&stats.late_ns, &stats.work_ns);
        let on_time = 100.0 * (stats.ticks - stats.missed) as f64 / stats.ticks.max(1) as f64;
        let m = self.metrics.finish_run();
        json!({
            "diagram": self.plan.name(),
            "io": self.link.describe(),
            "period_s": self.plan.period(),
            "duration_s": duration,
            "control_ticks": sup.control_ticks(),
            "ticks": stats.ticks,
            "failsafe": sup.failsafe(),
            "interrupted": sup.interrupted(),
            "send_errors": self.link.send_errors(),
            "states": states,
            "timing": {
                "start_late_us": {"p50": late_ns.quantile(0.5) / 1e3, "p99": late_ns.quantile(0.99) / 1e3, "max": late_ns.max() / 1e3},
                "tick_work_us": {"p50": work_ns.quantile(0.5) / 1e3, "p99": work_ns.quantile(0.99) / 1e3, "max": work_ns.max() / 1e3},
                "missed_deadlines": stats.missed,
                "on_time_pct": on_time,
            },
            "metrics": Value::Object(m),
            "safety": {
                "pose_timeout_s": safety.pose_timeout_s, "hold_s": safety.hold_s, "takeoff_s": safety.takeoff_s,
                "land_s": safety.land_s, "velocity_tau_s": safety.velocity_tau_s,
                "frozen_pose_s": safety.frozen_pose_s, "max_speed_mps": safety.max_speed_mps,
                "max_distance_m": safety.max_distance_m,
            },
        })
    }
}

/// The start-up check's error: no pose within `first_pose_timeout_s`, nothing sent.
fn no_first_pose(safety: &Safety, link: &dyn Link) -> String {
    format!(
        "no pose from the tracker within {} s ({}); is it publishing? (`rostopic hz` on the pose topic)",
        safety.first_pose_timeout_s,
        link.describe()
    )
}

/// Tick timing as streaming histograms: a fixed 30 KB each however long the flight (a Vec per tick grew with it),
/// p50/p99 within 0.8 %, max exact; adding neither allocates nor grows the resident set past those pages.
struct TickStats {
    late_ns: LogHistogram,
    work_ns: LogHistogram,
    ticks: usize,
    missed: usize,
}

impl TickStats {
    fn new() -> TickStats {
        TickStats {
            late_ns: LogHistogram::new(),
            work_ns: LogHistogram::new(),
            ticks: 0,
            missed: 0,
        }
    }

    /// A tick due at `deadline` that started at `t0` and finished at `done`; returns its `log.mcap` timing row.
    fn add(
        &mut self,
        wall: f64,
        deadline: Instant,
        t0: Instant,
        done: Instant,
        period: Duration,
    ) -> [f64; TIMING_WIDTH] {
        self.late_ns.add((t0 - deadline).as_secs_f64() * 1e9);
        self.ticks += 1;
        let work = (done - t0).as_secs_f64() * 1e9;
        self.work_ns.add(work);
        let late_miss = done > deadline + period;
        if late_miss {
            self.missed += 1;
        }
        [
            wall,
            (t0 - deadline).as_secs_f64() * 1e9 / 1e3,
            work / 1e3,
            f64::from(u8::from(late_miss)),
            self.missed as f64,
        ]
    }
}

/// A stop flag shared with a signal handler.
pub fn stop_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}

/// A stop flag that SIGINT and SIGTERM set while it lives, so that a flight ends in its documented landing, with
/// its log. Dropping it removes the handlers again: a library caller (Python, a test) gets its own signal handling
/// back after the flight, and repeated flights do not pile up handlers.
pub struct SignalStop {
    flag: Arc<AtomicBool>,
    ids: Vec<signal_hook::SigId>,
}

impl std::ops::Deref for SignalStop {
    type Target = AtomicBool;
    fn deref(&self) -> &AtomicBool {
        &self.flag
    }
}

impl Drop for SignalStop {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Installs the handlers of a [`SignalStop`].
pub fn stop_on_signals() -> Result<SignalStop, String> {
    let mut stop = SignalStop {
        flag: stop_flag(),
        ids: Vec::new(),
    };
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let id = signal_hook::flag::register(sig, stop.flag.clone())
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
        stop.ids.push(id);
    }
    Ok(stop)
}
