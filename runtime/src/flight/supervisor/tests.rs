//! The supervisor, one test per edge of the machine, on made-up instants 10 ms apart (no clock, no threads, no
//! sleeping).

use super::*;
use std::time::Duration;

const ZERO: [f64; 4] = [0.0; 4];
const HOVER: [f64; 4] = [0.0, 0.0, 1.0, 0.0];

/// The settings of the tests: 0.2 s takeoff, 0.5 s hold, 0.3 s landing, 1 s for the first pose, the
/// defaults' 50 ms pose timeout, 0.3 s frozen limit, 3 m/s and 5 m guards.
fn safety() -> Safety {
    Safety {
        takeoff_s: 0.2,
        hold_s: 0.5,
        land_s: 0.3,
        first_pose_timeout_s: 1.0,
        ..Safety::default()
    }
}

/// A flight of 10 ms ticks; `at(k)` is tick k's instant.
struct Fixture {
    sup: Supervisor,
    t0: Instant,
}

impl Fixture {
    fn new(safety: &Safety, duration: f64) -> Fixture {
        let t0 = Instant::now();
        Fixture {
            sup: Supervisor::new(safety, 0.01, duration, t0),
            t0,
        }
    }
    fn at(&self, k: u64) -> Instant {
        self.t0 + Duration::from_millis(10 * k)
    }
    /// Steps tick `k` with the pose `q` received at that tick.
    fn fresh(&mut self, k: u64, q: [f64; 4]) -> Action {
        let o = obs(Some((q, self.at(k))));
        self.sup.step(self.at(k), &o)
    }
    /// Steps tick `k` with `o`.
    fn step(&mut self, k: u64, o: &Observation) -> Action {
        self.sup.step(self.at(k), o)
    }
    /// Ticks 0..: the first pose (takeoff), then zeros until `Flying` is entered at tick 20 (0.2 s).
    fn airborne(safety: &Safety, duration: f64) -> Fixture {
        let mut f = Fixture::new(safety, duration);
        assert_eq!(f.fresh(0, HOVER), Action::Takeoff);
        for k in 1..=20 {
            assert_eq!(f.fresh(k, HOVER), Action::Zero, "tick {k}");
        }
        assert_eq!(f.sup.state(), State::Flying);
        f
    }
}

fn obs(pose: Option<([f64; 4], Instant)>) -> Observation {
    Observation {
        stop: false,
        pose,
        velocity: None,
        health: Ok(()),
    }
}

fn stopped(pose: Option<([f64; 4], Instant)>) -> Observation {
    Observation {
        stop: true,
        ..obs(pose)
    }
}

fn control(pose: [f64; 4]) -> Action {
    Action::Control { pose, vel: ZERO }
}

fn names(s: &Supervisor) -> Vec<(f64, &'static str)> {
    s.transitions()
        .iter()
        .map(|(t, s)| (*t, s.name()))
        .collect()
}

#[test]
fn waits_for_the_first_pose_then_takes_off_there() {
    let mut f = Fixture::new(&safety(), 1.0);
    assert_eq!(f.sup.state(), State::WaitPose);
    assert_eq!(f.step(0, &obs(None)), Action::Wait);
    assert_eq!(f.step(1, &obs(None)), Action::Wait);
    assert_eq!(f.sup.state(), State::WaitPose);
    // The first pose: takeoff at once (nothing else is sent that tick), and that pose is home.
    assert_eq!(f.fresh(2, [1.0, 2.0, 0.0, 0.0]), Action::Takeoff);
    assert_eq!(f.sup.state(), State::Takeoff);
    assert_eq!(f.sup.monitor.home, Some([1.0, 2.0, 0.0, 0.0]));
    assert_eq!(names(&f.sup), [(0.0, "wait_pose"), (0.02, "takeoff")]);
    assert!(!f.sup.finished());
}

#[test]
fn no_first_pose_within_the_timeout_gives_up_without_taking_off() {
    let mut f = Fixture::new(&safety(), 1.0);
    // 1 s of waiting is allowed (the limit is "more than first_pose_timeout_s").
    for k in 0..=100 {
        assert_eq!(f.step(k, &obs(None)), Action::Wait, "tick {k}");
    }
    assert_eq!(f.step(101, &obs(None)), Action::NoFirstPose);
    assert_eq!(f.sup.state(), State::WaitPose);
    assert_eq!(names(&f.sup), [(0.0, "wait_pose")]);
    assert_eq!(f.sup.failsafe(), None);
}

#[test]
fn takeoff_holds_zero_for_takeoff_s_then_flies() {
    let mut f = Fixture::new(&safety(), 1.0);
    assert_eq!(f.fresh(0, HOVER), Action::Takeoff);
    for k in 1..20 {
        assert_eq!(f.fresh(k, HOVER), Action::Zero, "tick {k}");
        assert_eq!(f.sup.state(), State::Takeoff, "tick {k}");
    }
    // takeoff_s (20 ticks) after the takeoff tick: still a zero this tick, the diagram from the next.
    assert_eq!(f.fresh(20, HOVER), Action::Zero);
    assert_eq!(f.sup.state(), State::Flying);
    assert_eq!(f.fresh(21, HOVER), control(HOVER));
    assert_eq!(
        names(&f.sup),
        [(0.0, "wait_pose"), (0.0, "takeoff"), (0.2, "flying")]
    );
}

#[test]
fn flying_the_duration_lands_then_ends_after_land_s() {
    // 3 control ticks.
    let mut f = Fixture::airborne(&safety(), 0.03);
    for k in 21..23 {
        assert_eq!(f.fresh(k, HOVER), control(HOVER));
        assert_eq!(f.sup.controlled(Ok(())), None);
    }
    assert_eq!(f.fresh(23, HOVER), control(HOVER));
    assert_eq!(f.sup.controlled(Ok(())), Some(Action::Land));
    assert_eq!(f.sup.state(), State::Landing);
    assert_eq!(f.sup.control_ticks(), 3);
    // land_s = 0.3 s of zeros after the land request, then the flight is over.
    for k in 24..53 {
        assert_eq!(f.fresh(k, HOVER), Action::Zero, "tick {k}");
        assert!(!f.sup.finished(), "tick {k}");
    }
    assert_eq!(f.fresh(53, HOVER), Action::Zero);
    assert!(f.sup.finished());
    assert_eq!(f.sup.failsafe(), None);
    assert!(!f.sup.interrupted());
    assert_eq!(names(&f.sup).last(), Some(&(0.23, "landing")));
}

#[test]
fn a_stale_pose_trips_the_failsafe() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    let last = f.at(20);
    // 50 ms old is still fresh (the limit is "older than pose_timeout_s").
    assert_eq!(f.step(25, &obs(Some((HOVER, last)))), control(HOVER));
    assert_eq!(f.sup.controlled(Ok(())), None);
    assert_eq!(f.step(26, &obs(Some((HOVER, last)))), Action::Zero);
    assert_eq!(f.sup.state(), State::Failsafe);
    assert_eq!(
        f.sup.failsafe(),
        Some("pose stale: last one 60 ms old (limit 50 ms), last value [0.0, 0.0, 1.0, 0.0]")
    );
    assert_eq!(names(&f.sup).last(), Some(&(0.26, "failsafe")));
}

#[test]
fn a_frozen_pose_trips_the_failsafe() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    // The same value with advancing stamps, frozen since tick 21's sample (the first the guard sees, in
    // `Flying`): 0.3 s later, at tick 51, it trips.
    for k in 21..51 {
        assert_eq!(f.fresh(k, HOVER), control(HOVER), "tick {k}");
        assert_eq!(f.sup.controlled(Ok(())), None);
    }
    assert_eq!(f.fresh(51, HOVER), Action::Zero);
    assert_eq!(f.sup.state(), State::Failsafe);
    let why = f.sup.failsafe().unwrap();
    assert!(why.starts_with("pose frozen: the tracker has sent the same pose [0.0, 0.0, 1.0, 0.0] for 300 ms (limit 300 ms"), "{why}");
}

#[test]
fn a_changing_pose_is_not_frozen() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    for k in 21..80 {
        let q = [0.0, 0.0, 1.0 + k as f64 * 1e-4, 0.0];
        assert!(matches!(f.fresh(k, q), Action::Control { .. }), "tick {k}");
        assert_eq!(f.sup.controlled(Ok(())), None);
    }
    assert_eq!(f.sup.state(), State::Flying);
}

#[test]
fn too_fast_is_divergence() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    let mut o = obs(Some((HOVER, f.at(21))));
    o.velocity = Some([3.0, 0.0, 0.0, 0.0]);
    // 3 m/s is at the limit, not above it: the link's velocity goes to the diagram.
    assert_eq!(
        f.step(21, &o),
        Action::Control {
            pose: HOVER,
            vel: [3.0, 0.0, 0.0, 0.0]
        }
    );
    assert_eq!(f.sup.controlled(Ok(())), None);
    o.pose = Some(([0.0, 0.0, 1.001, 0.0], f.at(22)));
    o.velocity = Some([3.0, 0.0, 0.1, 0.0]);
    assert_eq!(f.step(22, &o), Action::Zero);
    assert_eq!(f.sup.state(), State::Failsafe);
    assert_eq!(
        f.sup.failsafe(),
        Some("divergence: speed 3.00 m/s above the limit 3 m/s (max_speed_mps), pose [0.0, 0.0, 1.001, 0.0] (tick 22)")
    );
}

#[test]
fn far_from_the_takeoff_point_is_divergence() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    let mut o = obs(Some(([5.0, 0.0, 0.0, 0.0], f.at(21))));
    o.velocity = Some(ZERO);
    // Home is [0, 0, 1]: 5.10 m away.
    assert_eq!(f.step(21, &o), Action::Zero);
    assert_eq!(f.sup.state(), State::Failsafe);
    assert_eq!(
        f.sup.failsafe(),
        Some("divergence: 5.10 m from the takeoff point, above the limit 5 m (max_distance_m), pose [5.0, 0.0, 0.0, 0.0] (tick 21)")
    );
}

#[test]
fn a_nan_pose_trips_the_failsafe_naming_the_tick() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    assert_eq!(f.fresh(21, [f64::NAN; 4]), Action::Zero);
    assert_eq!(f.sup.state(), State::Failsafe);
    assert_eq!(
        f.sup.failsafe(),
        Some("non-finite pose from the tracker: [NaN, NaN, NaN, NaN] (tick 21)")
    );
}

#[test]
fn a_fault_in_the_diagram_trips_the_failsafe() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    assert_eq!(f.fresh(21, HOVER), control(HOVER));
    assert_eq!(
        f.sup.controlled(Err("ctrl.u[2] is NaN at tick 0".into())),
        Some(Action::Zero)
    );
    assert_eq!(f.sup.state(), State::Failsafe);
    assert_eq!(f.sup.control_ticks(), 0);
    assert_eq!(f.sup.failsafe(), Some("ctrl.u[2] is NaN at tick 0"));
}

#[test]
fn a_lost_link_trips_the_failsafe() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    let mut o = obs(Some((HOVER, f.at(21))));
    o.health = Err("master unreachable".into());
    assert_eq!(f.step(21, &o), Action::Zero);
    assert_eq!(f.sup.state(), State::Failsafe);
    assert_eq!(
        f.sup.failsafe(),
        Some("vehicle link lost: master unreachable")
    );
    assert_eq!(names(&f.sup).last(), Some(&(0.21, "failsafe")));
}

#[test]
fn failsafe_holds_zero_for_hold_s_then_lands_then_ends() {
    let mut f = Fixture::airborne(&safety(), 10.0);
    assert_eq!(f.fresh(21, [f64::NAN; 4]), Action::Zero);
    // Zero for hold_s (50 ticks) whatever the pose does (it is fine again), then zero and land.
    for k in 22..71 {
        assert_eq!(f.fresh(k, HOVER), Action::Zero, "tick {k}");
        assert_eq!(f.sup.state(), State::Failsafe, "tick {k}");
    }
    assert_eq!(f.fresh(71, HOVER), Action::Land);
    assert_eq!(f.sup.state(), State::Landing);
    for k in 72..101 {
        assert_eq!(f.fresh(k, HOVER), Action::Zero, "tick {k}");
        assert!(!f.sup.finished());
    }
    assert_eq!(f.fresh(101, HOVER), Action::Zero);
    assert!(f.sup.finished());
    assert!(!f.sup.interrupted());
    assert!(f.sup.failsafe().unwrap().starts_with("non-finite pose"));
    assert_eq!(names(&f.sup)[3..], [(0.21, "failsafe"), (0.71, "landing")]);
}

/// A stop in state `s` (reached by `to`): zero, land, zero at once, then at most 1 s of landing.
fn stop_in(to: impl Fn(&mut Fixture) -> u64, land_s: f64, expect: State) -> Fixture {
    let safety = Safety { land_s, ..safety() };
    let mut f = Fixture::new(&safety, 10.0);
    let k = to(&mut f);
    assert_eq!(f.sup.state(), expect);
    let q = Some((HOVER, f.at(k)));
    assert_eq!(f.step(k, &stopped(q)), Action::Interrupt);
    assert_eq!(f.sup.state(), State::Landing);
    assert!(f.sup.interrupted());
    let end = k + (land_s.min(INTERRUPTED_LAND_MAX_S) * 100.0).round() as u64;
    for j in k + 1..end {
        assert_eq!(f.step(j, &stopped(q)), Action::Zero, "tick {j}");
        assert!(!f.sup.finished(), "tick {j}");
    }
    assert_eq!(f.step(end, &stopped(q)), Action::Zero);
    assert!(f.sup.finished());
    let t = Duration::from_millis(10 * k).as_secs_f64();
    assert_eq!(f.sup.transitions().last(), Some(&(t, State::Landing)));
    f
}

#[test]
fn a_stop_while_waiting_for_the_pose_lands_within_a_second() {
    let f = stop_in(
        |f| {
            assert_eq!(f.step(0, &obs(None)), Action::Wait);
            1
        },
        5.0,
        State::WaitPose,
    );
    assert_eq!(f.sup.failsafe(), Some("interrupted by a signal"));
}

#[test]
fn a_stop_in_takeoff_lands_within_a_second() {
    let f = stop_in(
        |f| {
            assert_eq!(f.fresh(0, HOVER), Action::Takeoff);
            5
        },
        5.0,
        State::Takeoff,
    );
    assert_eq!(f.sup.failsafe(), Some("interrupted by a signal"));
}

#[test]
fn a_stop_in_flight_lands_after_land_s_when_shorter() {
    let f = stop_in(
        |f| {
            *f = Fixture::airborne(&f.sup.safety, 10.0);
            21
        },
        0.3,
        State::Flying,
    );
    assert_eq!(f.sup.failsafe(), Some("interrupted by a signal"));
}

#[test]
fn a_stop_in_failsafe_lands_within_a_second_and_keeps_the_reason() {
    let f = stop_in(
        |f| {
            *f = Fixture::airborne(&f.sup.safety, 10.0);
            assert_eq!(f.fresh(21, [f64::NAN; 4]), Action::Zero);
            30
        },
        5.0,
        State::Failsafe,
    );
    assert!(f.sup.failsafe().unwrap().starts_with("non-finite pose"));
}

#[test]
fn a_stop_while_landing_restarts_a_shorter_landing_and_a_second_stop_is_ignored() {
    let mut f = stop_in(
        |f| {
            *f = Fixture::airborne(&f.sup.safety, 0.01);
            assert_eq!(f.fresh(21, HOVER), control(HOVER));
            assert_eq!(f.sup.controlled(Ok(())), Some(Action::Land));
            40
        },
        5.0,
        State::Landing,
    );
    assert_eq!(f.sup.failsafe(), Some("interrupted by a signal"));
    // The stop is still set: nothing more happens than the zero command.
    let q = Some((HOVER, f.at(200)));
    assert_eq!(f.step(200, &stopped(q)), Action::Zero);
    assert_eq!(f.sup.transitions().len(), 5);
}

#[test]
fn the_start_up_timeout_is_off_once_airborne() {
    // After takeoff a missing pose is the watchdog's business, not the start-up check's.
    let mut f = Fixture::airborne(&safety(), 10.0);
    assert_eq!(f.step(200, &obs(None)), Action::Zero);
    assert_eq!(f.sup.failsafe(), Some("no pose"));
}
