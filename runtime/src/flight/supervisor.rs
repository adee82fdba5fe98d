//! The flight's safety state machine (docs/adapters.md, "Safety state machine") as a plain value: told the time and
//! what the link reported this tick ([`Observation`]), it answers what to do ([`Action`]). It does no I/O and reads
//! no clock, so every transition is unit-tested below with made-up instants; the control loop of
//! [`super::realtime`] performs its actions through a [`super::link::Link`], the same for the real Bebop (ROS 1)
//! and the simulated one.
//!
//! ```text
//! WaitPose ──first pose──▶ Takeoff ──takeoff_s──▶ Flying ──duration──▶ Landing ──land_s──▶ Done (exit 0)
//!    │                                               │
//!    │ no pose within first_pose_timeout_s           │ pose stale > pose_timeout_s, pose frozen > frozen_pose_s,
//!    ▼                                               │ non-finite pose or signal in the plan, speed > max_speed_mps
//!  error (nothing sent)                              │ or distance from takeoff > max_distance_m, link lost
//!                                                    ▼
//!                                     Failsafe: ν = 0 for hold_s ──▶ Landing ──▶ Done (exit ≠ 0)
//! stop requested (any state): ν = 0, land at once, ν = 0 for min(land_s, 1 s) ──▶ Done (exit ≠ 0)
//! ```

use crate::scenario::Safety;
use ctrlgraph_blocks::quad::velocity::VelocityFilter;
use std::time::Instant;

/// After SIGINT/SIGTERM the zero command is sent for at most this long after the land request (or `land_s`, if
/// shorter) before the process exits: whoever pressed Ctrl-C wants it to end within 2 s, whatever `land_s` says.
pub const INTERRUPTED_LAND_MAX_S: f64 = 1.0;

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
    /// The state's number in the log's `state` column.
    pub fn code(self) -> u8 {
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

    /// The name in `summary.json`'s `states` and in `log.mcap`.
    pub fn name(self) -> &'static str {
        match self {
            State::WaitPose => "wait_pose",
            State::Takeoff => "takeoff",
            State::Flying => "flying",
            State::Failsafe => "failsafe",
            State::Landing => "landing",
        }
    }
}

/// What the link reported at the start of a tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// A stop was requested (SIGINT/SIGTERM, or a caller's flag).
    pub stop: bool,
    /// The latest pose [x, y, z, ψ] and when it was received; `None` before the first.
    pub pose: Option<([f64; 4], Instant)>,
    /// The link's measured velocity, when it has one (otherwise it is estimated from the pose).
    pub velocity: Option<[f64; 4]>,
    /// `Err(why)` once the link is lost (e.g. the ROS master died).
    pub health: Result<(), String>,
}

impl Observation {
    /// How old the pose is at `now` (s); infinite before the first.
    pub fn pose_age_s(&self, now: Instant) -> f64 {
        self.pose.map_or(f64::INFINITY, |(_, at)| {
            now.saturating_duration_since(at).as_secs_f64()
        })
    }
}

/// What the control loop does this tick through the link, in this order.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Nothing (no pose yet).
    Wait,
    /// Ask the vehicle to take off.
    Takeoff,
    /// Send the zero command.
    Zero,
    /// Run the diagram on this pose and velocity and send its command; then report how it went with
    /// [`Supervisor::controlled`].
    Control {
        /// The checked pose.
        pose: [f64; 4],
        /// The link's velocity, or the estimate.
        vel: [f64; 4],
    },
    /// Send the zero command, then ask the vehicle to land.
    Land,
    /// A stop was requested: send zero, ask the vehicle to land, then send zero again (the landing's first tick).
    Interrupt,
    /// Give up before anything was sent: no pose within `first_pose_timeout_s`.
    NoFirstPose,
}

/// The safety state machine of one flight; [`Supervisor::step`] once per tick.
#[derive(Debug)]
pub struct Supervisor {
    safety: Safety,
    period: f64,
    /// Control ticks to fly before landing.
    ticks: usize,
    start: Instant,
    state: State,
    since: Instant,
    /// The time of the current tick (as `step` was told).
    now: Instant,
    /// The current tick's index, from 0.
    k: u64,
    transitions: Vec<(f64, State)>,
    failsafe: Option<String>,
    interrupted: bool,
    finished: bool,
    control_ticks: usize,
    monitor: PoseMonitor,
}

impl Supervisor {
    /// A flight starting at `start` that flies `duration` seconds of control ticks of `period`.
    pub fn new(safety: &Safety, period: f64, duration: f64, start: Instant) -> Supervisor {
        Supervisor {
            safety: safety.clone(),
            period,
            ticks: (duration / period).round() as usize,
            start,
            state: State::WaitPose,
            since: start,
            now: start,
            k: 0,
            transitions: vec![(0.0, State::WaitPose)],
            failsafe: None,
            interrupted: false,
            finished: false,
            control_ticks: 0,
            monitor: PoseMonitor::new(safety.velocity_tau_s),
        }
    }

    /// The tick at `now`: what to do, given what the link reported.
    pub fn step(&mut self, now: Instant, obs: &Observation) -> Action {
        self.now = now;
        let action = self.decide(obs);
        self.k += 1;
        action
    }

    fn decide(&mut self, obs: &Observation) -> Action {
        if obs.stop && !self.interrupted {
            self.interrupted = true;
            self.failsafe
                .get_or_insert_with(|| "interrupted by a signal".into());
            self.enter(State::Landing);
            self.landing();
            return Action::Interrupt;
        }
        let elapsed = (self.now - self.since).as_secs_f64();
        match self.state {
            State::WaitPose => match obs.pose {
                Some((q, _)) => {
                    self.monitor.home = Some(q);
                    self.enter(State::Takeoff);
                    Action::Takeoff
                }
                None if (self.now - self.start).as_secs_f64()
                    > self.safety.first_pose_timeout_s =>
                {
                    Action::NoFirstPose
                }
                None => Action::Wait,
            },
            State::Takeoff => {
                if elapsed >= self.safety.takeoff_s {
                    self.enter(State::Flying);
                }
                Action::Zero
            }
            State::Flying => match self.check(obs) {
                Ok((pose, vel)) => Action::Control { pose, vel },
                Err(why) => {
                    self.trip(why);
                    Action::Zero
                }
            },
            State::Failsafe => {
                if elapsed >= self.safety.hold_s {
                    self.enter(State::Landing);
                    Action::Land
                } else {
                    Action::Zero
                }
            }
            State::Landing => {
                self.landing();
                Action::Zero
            }
        }
    }

    /// After [`Action::Control`]: how the diagram's tick went (`Err(why)`: a non-finite signal, a failed
    /// observer). Returns what else to do this tick: the zero command (failsafe), or land (the duration is flown).
    pub fn controlled(&mut self, result: Result<(), String>) -> Option<Action> {
        match result {
            Err(why) => {
                self.trip(why);
                Some(Action::Zero)
            }
            Ok(()) => {
                self.control_ticks += 1;
                (self.control_ticks >= self.ticks).then(|| {
                    self.enter(State::Landing);
                    Action::Land
                })
            }
        }
    }

    /// The pose checks of `Flying`, in order: the link, a pose at all, its age, its values, then the frozen-pose
    /// and divergence guards. `Ok` gives the pose and velocity to fly on.
    fn check(&mut self, obs: &Observation) -> Result<([f64; 4], [f64; 4]), String> {
        if let Err(e) = &obs.health {
            return Err(format!("vehicle link lost: {e}"));
        }
        let Some((q, at)) = obs.pose else {
            return Err("no pose".to_string());
        };
        let age = obs.pose_age_s(self.now);
        let s = &self.safety;
        if age > s.pose_timeout_s {
            return Err(format!(
                "pose stale: last one {:.0} ms old (limit {:.0} ms), last value {q:?}",
                age * 1e3,
                s.pose_timeout_s * 1e3
            ));
        }
        if q.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "non-finite pose from the tracker: {q:?} (tick {})",
                self.k
            ));
        }
        let v = self
            .monitor
            .check(q, at, obs.velocity, s, self.period, self.k)?;
        Ok((q, v))
    }

    /// Leaves `Flying` for `Failsafe`, for `why`.
    fn trip(&mut self, why: String) {
        self.failsafe = Some(why);
        self.enter(State::Failsafe);
    }

    /// A `Landing` tick: the flight is over once the landing has lasted `land_s` (at most 1 s after a stop).
    fn landing(&mut self) {
        let land_s = if self.interrupted {
            self.safety.land_s.min(INTERRUPTED_LAND_MAX_S)
        } else {
            self.safety.land_s
        };
        self.finished = (self.now - self.since).as_secs_f64() >= land_s;
    }

    fn enter(&mut self, s: State) {
        self.state = s;
        self.since = self.now;
        self.transitions
            .push(((self.now - self.start).as_secs_f64(), s));
    }

    /// The current state (after the last step).
    pub fn state(&self) -> State {
        self.state
    }

    /// Every state entered, with its time since the start (s); the first is `WaitPose` at 0.
    pub fn transitions(&self) -> &[(f64, State)] {
        &self.transitions
    }

    /// Why the flight left `Flying` early (or `"interrupted by a signal"`), if it did.
    pub fn failsafe(&self) -> Option<&str> {
        self.failsafe.as_deref()
    }

    /// A stop was requested.
    pub fn interrupted(&self) -> bool {
        self.interrupted
    }

    /// The landing is over: the last tick has been stepped.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Ticks the diagram ran without fault.
    pub fn control_ticks(&self) -> usize {
        self.control_ticks
    }
}

/// What the supervisor tracks about the pose stream in `Flying`: the velocity estimate, the frozen-pose detector
/// and the divergence guards.
#[derive(Debug)]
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
    fn new(velocity_tau_s: f64) -> Self {
        PoseMonitor {
            vel: VelocityFilter::new(velocity_tau_s),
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
        // Differenced against the previous *sample*, not the previous tick: the tracker's 100 Hz does not beat
        // in step with the control period.
        if self.last.map(|(t, _)| t) != Some(at) {
            let dt = self.last.map_or(period, |(t, _)| (at - t).as_secs_f64());
            self.vel.push(&q, dt);
            let frozen = match self.last {
                Some((t, p)) if p.map(f64::to_bits) == q.map(f64::to_bits) => {
                    let held = (at - *self.frozen_since.get_or_insert(t)).as_secs_f64();
                    (safety.frozen_pose_s > 0.0 && held >= safety.frozen_pose_s).then(|| {
                        format!(
                            "pose frozen: the tracker has sent the same pose {q:?} for {:.0} ms \
                             (limit {:.0} ms, frozen_pose_s) though its timestamps advance",
                            held * 1e3,
                            safety.frozen_pose_s * 1e3
                        )
                    })
                }
                _ => {
                    self.frozen_since = None;
                    None
                }
            };
            self.last = Some((at, q));
            if let Some(f) = frozen {
                return Err(f);
            }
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

#[cfg(test)]
mod tests;
