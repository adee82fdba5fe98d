//! Simulated flight: a diagram flown through the real-flight loop of [`crate::flight::realtime`] (takeoff, the safety
//! state machine, failsafe, landing, the flight log) against a simulated Bebop 2 whose tracker and command link
//! fail on a schedule given in the scenario (`faults: [...]`, docs/scenarios.md). It answers "what does my
//! architecture do when the tracker drops out, freezes or sends NaN, when commands arrive late, or when the plant
//! diverges?" with the same code that flies the real robot, on a virtual clock: deterministic and as fast as the
//! CPU allows, or paced by the wall clock (`--realtime`, the soak test).
//!
//! The simulated vehicle behaves like the real one seen through ROS: the tracker publishes the pose at every
//! period boundary (no velocity: the loop estimates it, as in flight), commands travel in order (TCP) and are held
//! by the vehicle until the next one arrives, and the world steps only between takeoff and landing. Times in a
//! scenario (gusts and faults) are the world's, counted from takeoff.

use super::FlightOutcome;
use crate::flight::realtime::{self, fly, Flight, FlightReport};
use crate::flight::{Clock, FlightOptions, Link};
use crate::scenario::Scenario;
use crate::scenario::{Fault, Safety};
use ctrlgraph_blocks::quad::world::BebopWorld;
use ctrlgraph_core::Code;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

struct SimState {
    world: BebopWorld,
    /// 0 on the ground, 1 airborne, 2 landed.
    phase: u8,
    /// Sample instants processed (the tracker publishes at n·period after the epoch).
    instants: u64,
    /// Last published pose and its time.
    published: Option<([f64; 4], Instant)>,
    /// Commands in flight: (arrival time in world seconds, ν).
    queue: VecDeque<(f64, [f64; 4])>,
    /// The command the vehicle holds.
    applied: [f64; 4],
}

/// The simulated vehicle as a [`Link`].
pub struct SimLink {
    state: RefCell<SimState>,
    faults: Vec<Fault>,
    clock: Clock,
    epoch: Instant,
    period: f64,
    name: String,
}

impl SimLink {
    /// A vehicle on the ground at the world's initial pose; `clock` must be the one the flight loop uses.
    pub fn new(
        world: BebopWorld,
        faults: Vec<Fault>,
        clock: Clock,
        period: f64,
        name: &str,
    ) -> SimLink {
        let epoch = clock.now();
        SimLink {
            state: RefCell::new(SimState {
                world,
                phase: 0,
                instants: 0,
                published: None,
                queue: VecDeque::with_capacity(4096),
                applied: [0.0; 4],
            }),
            faults,
            clock,
            epoch,
            period,
            name: name.to_string(),
        }
    }

    /// The world as it is now (for tests).
    pub fn world(&self) -> BebopWorld {
        self.state.borrow().world.clone()
    }

    fn active(&self, t: f64, f: impl Fn(&Fault) -> bool) -> Option<&Fault> {
        self.faults.iter().find(|x| f(x) && x.active(t))
    }

    /// Processes every sample instant up to now: steps the world with the held command and publishes the pose.
    fn sync(&self) {
        let now = self.clock.now();
        let elapsed = now.saturating_duration_since(self.epoch).as_secs_f64();
        let mut s = self.state.borrow_mut();
        // Instant n is at n·period; a small tolerance keeps the virtual clock's exact multiples on the boundary.
        let due = (elapsed / self.period + 1e-6).floor() as u64;
        while s.instants <= due {
            let n = s.instants;
            if n > 0 && s.phase == 1 {
                let t = s.world.time();
                while let Some(&(arrival, nu)) = s.queue.front() {
                    if arrival > t + 1e-9 {
                        break;
                    }
                    s.applied = nu;
                    s.queue.pop_front();
                }
                let mut nu = s.applied;
                if self
                    .active(t, |f| matches!(f, Fault::Diverge { .. }))
                    .is_some()
                {
                    nu = nu.map(|v| -v);
                }
                s.world.step(&nu);
            }
            let t = s.world.time();
            let stamp = self.epoch + Duration::from_secs_f64(n as f64 * self.period);
            match self.active(t, |f| {
                matches!(
                    f,
                    Fault::Dropout { .. } | Fault::Freeze { .. } | Fault::NanBurst { .. }
                )
            }) {
                Some(Fault::Dropout { .. }) => {}
                Some(Fault::Freeze { .. }) => {
                    let q = s.published.map_or(s.world.pose(), |(q, _)| q);
                    s.published = Some((q, stamp));
                }
                Some(_) => s.published = Some(([f64::NAN; 4], stamp)),
                None => s.published = Some((s.world.pose(), stamp)),
            }
            s.instants += 1;
        }
    }
}

impl Link for SimLink {
    fn pose(&self) -> Option<([f64; 4], Instant)> {
        self.sync();
        self.state.borrow().published
    }

    fn send_cmd(&mut self, nu: [f64; 4]) {
        self.sync();
        let t = self.state.get_mut().world.time();
        let delay = match self.active(t, |f| matches!(f, Fault::Latency { .. })) {
            Some(Fault::Latency { delay, .. }) => *delay,
            _ => 0.0,
        };
        let s = self.state.get_mut();
        // In order, as over TCP: never before the command queued ahead of it.
        let arrival = s.queue.back().map_or(t + delay, |&(a, _)| a.max(t + delay));
        s.queue.push_back((arrival, nu));
    }

    fn takeoff(&mut self) {
        self.sync();
        self.state.get_mut().phase = 1;
    }

    fn land(&mut self) {
        self.sync();
        self.state.get_mut().phase = 2;
    }

    fn health(&self) -> Result<(), String> {
        Ok(())
    }

    fn describe(&self) -> String {
        self.name.clone()
    }
}

/// What `ctrlgraph run --io simflight` needs.
pub struct SimFlightRun {
    /// Diagram file.
    pub file: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// The scenario (world, faults, safety).
    pub scenario: Scenario,
    /// Seed of the world's random streams.
    pub seed: u64,
    /// Control duration (s).
    pub duration: f64,
    /// Output folder.
    pub out: PathBuf,
    /// Pace by the wall clock instead of the virtual clock.
    pub realtime: bool,
    /// Logs, live view, real-time scheduling (`--record`, `--live`, `--rt-priority`, `--mlockall`); the
    /// diagram's source and the summary's scenario keys are set here.
    pub options: FlightOptions,
}

/// Flies a simulated flight. Exit status as a real flight: 0 completed, 3 ended in failsafe, 130 interrupted;
/// the outcome owns its exit code and messages.
pub fn run(r: &SimFlightRun) -> Result<FlightOutcome, String> {
    let loaded = crate::load::load(&r.file, &r.sets, r.seed).map_err(|d| d.render(false))?;
    for f in &r.scenario.faults {
        f.check().map_err(|e| {
            format!(
                "error[{code}]: scenario `{}`, fault {f:?}: {e}",
                r.scenario.name,
                code = Code::BadFault,
            )
        })?;
    }
    let safety: Safety = r.scenario.safety.clone();
    let clock = if r.realtime {
        Clock::Wall
    } else {
        Clock::new_virtual()
    };
    let period = loaded.plan.period();
    let world = BebopWorld::new(&r.scenario.world, period, r.seed);
    let mut link = SimLink::new(
        world,
        r.scenario.faults.clone(),
        clock.clone(),
        period,
        &describe(&r.scenario),
    );
    // SIGINT/SIGTERM end a simulated flight as they end a real one: zero command, land, the log and summary.json
    // complete (on the virtual clock too: a long flight there still takes seconds of CPU).
    let stop = realtime::stop_on_signals()?;
    let mut options = r.options.clone();
    options.source =
        Some(crate::record::DiagramSource::of_loaded(&loaded).with(r.scenario.source.clone()));
    // Into summary.json (and log.mcap's summary) as the flight loop writes it.
    options.summary_extra = summary_keys(r, &loaded.sha256);
    let flight = Flight {
        plan: loaded.plan,
        metrics: &loaded.flat.metrics,
        safety: safety.clone(),
        duration: r.duration,
        out: r.out.clone(),
        stop: &stop,
        clock,
        options,
    };
    let rep = fly(flight, &mut link)?;
    let line = result_line(r, &loaded.flat.name, &rep);
    Ok(FlightOutcome::new(&rep, line, safety.hold_s))
}

/// The link's line in the summary: the scenario and its faults.
fn describe(sc: &Scenario) -> String {
    format!(
        "simflight: simulated Bebop 2, scenario `{}`, {}",
        sc.name,
        if sc.faults.is_empty() {
            "no faults".to_string()
        } else {
            sc.faults
                .iter()
                .map(Fault::describe)
                .collect::<Vec<_>>()
                .join(", ")
        }
    )
}

/// The keys a simulated flight adds to `summary.json`: scenario, seed, pacing, faults, the diagram's hash.
fn summary_keys(r: &SimFlightRun, sha256: &str) -> Vec<(String, serde_json::Value)> {
    vec![
        ("scenario".into(), serde_json::json!(r.scenario.name)),
        ("seed".into(), serde_json::json!(r.seed)),
        ("realtime".into(), serde_json::json!(r.realtime)),
        (
            "faults".into(),
            serde_json::json!(r
                .scenario
                .faults
                .iter()
                .map(Fault::describe)
                .collect::<Vec<_>>()),
        ),
        ("diagram_sha256".into(), serde_json::json!(sha256)),
    ]
}

/// The one-line result: ticks, MAE, timing on the wall clock, the output folder.
fn result_line(r: &SimFlightRun, diagram: &str, rep: &FlightReport) -> String {
    let summary = &rep.summary;
    let mut line = format!(
        "{} [{}, seed {}, simulated flight{}]: {} control ticks",
        diagram,
        r.scenario.name,
        r.seed,
        if r.realtime { ", real time" } else { "" },
        summary["control_ticks"],
    );
    if let Some(m) = summary["metrics"]["mae_m"].as_f64() {
        line.push_str(&format!(", MAE {m:.4} m"));
    }
    if r.realtime {
        let t = &summary["timing"];
        line.push_str(&format!(
            ", {:.2} % on time, {} missed deadlines",
            t["on_time_pct"].as_f64().unwrap_or(0.0),
            t["missed_deadlines"]
        ));
    }
    line.push_str(&format!(" → {}", rep.out_dir.display()));
    line
}
