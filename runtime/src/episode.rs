//! The one tick loop. Every run, replay, experiment job, dataset flight, test simulation and the flying state of
//! a real-time flight go through [`tick`]: sense (the world writes the `Io` block's outputs) → output phase →
//! check that every signal is finite → act (the world reads the commands and advances one period) → observe
//! (record, metrics, traces) → update phase.
//! What a caller does with the signals lives in its [`Observer`], so a new kind of output never touches the loop.
//! `tools::bench` keeps one timed copy of the loop with a clock reading between the phases; the real-time flight
//! loop (`flight::realtime`) calls [`tick`] from its safety state machine.
//!
//! [`interrupt`] asks every [`run`] in the process to stop (the Python package's Ctrl-C): each checks the flag
//! every [`INTERRUPT_EVERY`] ticks (one relaxed atomic load, no allocation) and ends with [`Stop::Observer`] and the
//! message [`INTERRUPTED`], so callers that already stop on an observer's error stop on it too.

use crate::stats::LogHistogram;
use crate::world::Adapter;
use ctrlgraph_core::fault::{FaultKind, NonFinite};
use ctrlgraph_core::Plan;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by [`interrupt`], cleared by [`clear_interrupt`].
static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// [`run`] looks at the interrupt flag on tick 0 and every this many ticks after (a few ms of simulation at most).
pub const INTERRUPT_EVERY: usize = 64;

/// The message of the [`Stop::Observer`] that ends an interrupted episode.
pub const INTERRUPTED: &str = "interrupted";

/// Asks every episode running in this process to stop at its next check (and every one started until
/// [`clear_interrupt`]).
pub fn interrupt() {
    INTERRUPT.store(true, Ordering::Relaxed);
}

/// Lets episodes run again after [`interrupt`].
pub fn clear_interrupt() {
    INTERRUPT.store(false, Ordering::Relaxed);
}

/// Whether [`interrupt`] was called and not cleared since.
pub fn interrupted() -> bool {
    INTERRUPT.load(Ordering::Relaxed)
}

/// What sees the signals of every tick, after the output phase and the world's act, before the update phase.
pub trait Observer {
    /// Tick `k` (0-based) passed the finite check. An `Err` ends the episode after this tick's observation.
    fn observe(&mut self, k: usize, plan: &Plan) -> Result<(), String>;
    /// Tick `k` produced a non-finite signal; the episode ends after this call (the CSV log records that row,
    /// so the user sees the bad values).
    fn non_finite(&mut self, _k: usize, _plan: &Plan) -> Result<(), String> {
        Ok(())
    }
}

/// An observer that looks at nothing.
pub struct Nothing;

impl Observer for Nothing {
    fn observe(&mut self, _k: usize, _plan: &Plan) -> Result<(), String> {
        Ok(())
    }
}

impl<F: FnMut(usize, &Plan) -> Result<(), String>> Observer for F {
    fn observe(&mut self, k: usize, plan: &Plan) -> Result<(), String> {
        self(k, plan)
    }
}

/// A diagram with no `Io` block has no world: sensing and acting do nothing.
pub struct NoWorld;

impl Adapter for NoWorld {
    fn sense(&mut self, _plan: &mut Plan) {}
    fn act(&mut self, _plan: &Plan) {}
    fn describe(&self) -> String {
        "none".into()
    }
}

/// Why an episode stopped before its last tick.
#[derive(Debug)]
pub enum Stop {
    /// A signal became NaN or infinite at tick `tick` (0-based).
    NonFinite {
        /// The tick.
        tick: usize,
        /// Which signal.
        error: NonFinite,
    },
    /// The observer failed (e.g. the log could not be written) at tick `tick`.
    Observer {
        /// The tick.
        tick: usize,
        /// Why.
        message: String,
    },
}

/// How an episode ended.
#[derive(Debug)]
pub struct Ran {
    /// Ticks whose output phase ran (including the one that stopped the episode).
    pub ticks: usize,
    /// `None` when all the requested ticks ran.
    pub stop: Option<Stop>,
}

/// Clock readings an episode takes, if any (each costs tens of nanoseconds).
pub enum Timing<'a> {
    /// None.
    Off,
    /// The whole tick, in ns, added per completed tick to a fixed-size histogram (memory independent of the
    /// episode's length).
    Ticks(&'a mut LogHistogram),
    /// The diagram's part (output + update phases, without the world and the observer), summed in seconds.
    Phases(&'a mut f64),
}

impl Timing<'_> {
    #[inline]
    fn tick_start(&self) -> Option<Instant> {
        matches!(self, Timing::Ticks(_)).then(Instant::now)
    }
    #[inline]
    fn tick_end(&mut self, t0: Option<Instant>) {
        if let (Timing::Ticks(ns), Some(t0)) = (self, t0) {
            ns.add(t0.elapsed().as_nanos() as f64);
        }
    }
    #[inline]
    fn phase_start(&self) -> Option<Instant> {
        matches!(self, Timing::Phases(_)).then(Instant::now)
    }
    #[inline]
    fn phase_end(&mut self, t0: Option<Instant>) {
        if let (Timing::Phases(s), Some(t0)) = (self, t0) {
            **s += t0.elapsed().as_secs_f64();
        }
    }
}

/// One tick (`k` is its 0-based index in the episode). `Err` when a signal is not finite (outputs computed,
/// world and updates not run) or the observer failed (everything run).
#[inline]
pub fn tick<W: Adapter + ?Sized, O: Observer + ?Sized>(
    k: usize,
    plan: &mut Plan,
    world: &mut W,
    observer: &mut O,
    timing: &mut Timing,
) -> Result<(), Stop> {
    let t0 = timing.tick_start();
    world.sense(plan);
    let p = timing.phase_start();
    plan.output_phase();
    timing.phase_end(p);
    if let Err(error) = plan.check_finite() {
        // A solver fault happened while integrating the previous tick: this tick's outputs come from a state the
        // solver never brought to this tick's time, so they are not recorded (the log ends at the last good tick).
        let recorded = match error.kind {
            FaultKind::Signal => observer.non_finite(k, plan),
            FaultKind::Derivative
            | FaultKind::StepUnderflow
            | FaultKind::StepBudget
            | FaultKind::Chattering
            // A failed block's outputs are NaN placeholders, not values: not recorded either.
            | FaultKind::Block => Ok(()),
        };
        return Err(match recorded {
            Ok(()) => Stop::NonFinite { tick: k, error },
            Err(message) => Stop::Observer { tick: k, message },
        });
    }
    // The world acts first: on a real vehicle the command leaves before anything is recorded. Acting reads the
    // plan and never writes it, so what the observer sees is the same either way.
    world.act(plan);
    let seen = observer.observe(k, plan);
    let p = timing.phase_start();
    plan.update_phase();
    timing.phase_end(p);
    timing.tick_end(t0);
    seen.map_err(|message| Stop::Observer { tick: k, message })
}

/// Runs `ticks` ticks, or until a signal is not finite, the observer fails or [`interrupt`] is called.
pub fn run<W: Adapter + ?Sized, O: Observer + ?Sized>(
    plan: &mut Plan,
    world: &mut W,
    ticks: usize,
    observer: &mut O,
    mut timing: Timing,
) -> Ran {
    for k in 0..ticks {
        if k % INTERRUPT_EVERY == 0 && interrupted() {
            return Ran {
                ticks: k,
                stop: Some(Stop::Observer {
                    tick: k,
                    message: INTERRUPTED.into(),
                }),
            };
        }
        if let Err(stop) = tick(k, plan, world, observer, &mut timing) {
            // A bad signal's tick ran and is recorded; a solver fault's is not (see `tick`).
            let solver_fault =
                matches!(&stop, Stop::NonFinite { error, .. } if error.kind != FaultKind::Signal);
            return Ran {
                ticks: if solver_fault { k } else { k + 1 },
                stop: Some(stop),
            };
        }
    }
    Ran { ticks, stop: None }
}
