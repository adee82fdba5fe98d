//! A small API for users' own tests of their diagrams: load and validate a file, step it against the simulated
//! world (or on its own), and read any signal. See `docs/testing-your-diagrams.md`.
//!
//! ```no_run
//! use ctrlgraph::testing::Sim;
//! let mut sim = Sim::new("graphs/standalone/rlqr.ron", Some("nominal"), 0).unwrap();
//! sim.run(500);
//! let pose = sim.signal("drone.pose").unwrap();
//! assert!(pose[2].abs() < 1.0);
//! ```

use crate::episode::{self, NoWorld, Nothing, Observer, Stop, Timing};
use crate::scenario;
use crate::world::SimBebop;
use ctrlgraph_core::{Diagnostic, Diagnostics, Plan};
use std::path::Path;

/// Loads and checks a diagram; on failure returns every diagnostic (render them with `.render(false)`).
pub fn load(path: impl AsRef<Path>) -> Result<Plan, Diagnostics> {
    Ok(crate::load::load(path.as_ref(), &[], 0)?.plan)
}

/// Loads with `--set` style overrides and a seed.
pub fn load_with(path: impl AsRef<Path>, sets: &[&str], seed: u64) -> Result<Plan, Diagnostics> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Ok(crate::load::load(path.as_ref(), &sets, seed)?.plan)
}

/// A diagram bound to the simulated world (when it has an `Io` block), stepped tick by tick.
pub struct Sim {
    /// The plan being run.
    pub plan: Plan,
    adapter: Option<SimBebop>,
}

impl Sim {
    /// Loads `path`, and binds its `Io` block to the scenario (default `gusts_turbulence`).
    pub fn new(
        path: impl AsRef<Path>,
        scenario: Option<&str>,
        seed: u64,
    ) -> Result<Sim, Diagnostics> {
        Sim::with_sets(path, scenario, seed, &[])
    }

    /// Like [`Sim::new`] with `--set` overrides.
    pub fn with_sets(
        path: impl AsRef<Path>,
        scenario: Option<&str>,
        seed: u64,
        sets: &[&str],
    ) -> Result<Sim, Diagnostics> {
        let path = path.as_ref();
        let plan = load_with(path, sets, seed)?;
        let adapter = if plan.io().is_empty() {
            None
        } else {
            let sc = scenario::load(scenario.unwrap_or(scenario::DEFAULT_SCENARIO), path)
                .map_err(|d| Diagnostics(vec![d]))?;
            SimBebop::bind(&plan, &sc, seed).map_err(|d: Diagnostic| Diagnostics(vec![d]))?
        };
        Ok(Sim { plan, adapter })
    }

    /// One tick: sense, outputs, act, updates. Returns an error naming the signal if anything became NaN/inf.
    pub fn step(&mut self) -> Result<(), String> {
        self.run(1)
    }

    /// `n` ticks.
    pub fn run(&mut self, n: u64) -> Result<(), String> {
        self.episode(n, &mut Nothing)
    }

    /// Runs `n` ticks and returns the value of `signal` after each tick's output phase.
    pub fn trace(&mut self, signal: &str, n: u64) -> Result<Vec<Vec<f64>>, String> {
        let slot = self.plan.probe_slot(signal)?;
        let mut out = Vec::with_capacity(n as usize);
        self.episode(n, &mut |_k: usize, plan: &Plan| {
            out.push(plan.read(slot).to_vec());
            Ok(())
        })?;
        Ok(out)
    }

    /// `n` ticks with `observer` seeing the signals of each (after the output phase and the world's act), for
    /// callers that record their own traces (the Python package's `Sim.trace`).
    pub fn observe(&mut self, n: u64, observer: &mut dyn Observer) -> Result<(), String> {
        self.episode(n, observer)
    }

    fn episode(&mut self, n: u64, observer: &mut dyn Observer) -> Result<(), String> {
        let n = usize::try_from(n)
            .map_err(|_| format!("{n} ticks is more than this machine can count"))?;
        let ran = match self.adapter.as_mut() {
            Some(w) => episode::run(&mut self.plan, w, n, observer, Timing::Off),
            None => episode::run(&mut self.plan, &mut NoWorld, n, observer, Timing::Off),
        };
        match ran.stop {
            None => Ok(()),
            Some(Stop::NonFinite { error, .. }) => Err(error.to_string()),
            Some(Stop::Observer { message, .. }) => Err(message),
        }
    }

    /// Current value of a signal (`block.port`, optionally `[i]`/`[a..b]`), as of the last output phase.
    pub fn signal(&self, name: &str) -> Result<&[f64], String> {
        Ok(self.plan.signal(name)?)
    }

    /// Simulated time of the next tick.
    pub fn time(&self) -> f64 {
        self.plan.time()
    }
}
