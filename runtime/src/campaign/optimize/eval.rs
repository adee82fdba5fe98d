//! Evaluating candidates: each candidate's diagram is loaded with its `--set` values (the same override mechanism
//! as `run --set` and sweeps) and run on every scenario × seed, through the one tick loop ([`crate::episode`]).
//! The runs of a whole batch go to the thread pool at once and come back in order, then each candidate's runs
//! are reduced in scenario → seed order, so the numbers do not depend on the thread count.
//!
//! A candidate whose diagram does not build, whose run turns non-finite, or whose objective is not a number is
//! *failed*: it gets [`FAILED`] as its value, and the first error is kept for the history.

use super::file::Problem;
use crate::episode::{self, NoWorld, Stop, Timing};
use crate::record::Metrics;
use crate::scenario::Scenario;
use crate::world::SimBebop;
use rayon::prelude::*;
use serde_json::{Map, Value};

/// The value a failed candidate gets: worse than any number a metric gives, finite so that an algorithm's
/// arithmetic on values stays finite.
pub const FAILED: f64 = 1e300;

/// One evaluated candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Unit-box coordinates.
    pub u: Vec<f64>,
    /// Parameter values.
    pub x: Vec<f64>,
    /// The objective averaged over the runs (`None` when failed).
    pub objective: Option<f64>,
    /// What the algorithm saw: objective + penalty × violation, or [`FAILED`].
    pub value: f64,
    /// Total constraint violation (the worst run's, per constraint, summed).
    pub violation: f64,
    /// Why it failed, or which constraint it violates.
    pub error: Option<String>,
}

impl Evaluation {
    /// Built, finite, and within every constraint.
    pub fn feasible(&self) -> bool {
        self.objective.is_some() && self.violation == 0.0
    }
    /// Did not build or gave no finite objective.
    pub fn failed(&self) -> bool {
        self.objective.is_none()
    }
}

/// Runs one simulation: the diagram with `sets`, on `scenario` (none: no world), with `seed`; its metrics.
pub fn run_once(
    p: &Problem,
    sets: &[String],
    scenario: Option<&Scenario>,
    seed: u64,
) -> Result<Map<String, Value>, String> {
    let loaded = crate::load::load(&p.diagram, sets, seed).map_err(|d| messages(&d.0))?;
    let mut plan = loaded.plan;
    let duration = p
        .file
        .duration
        .or(scenario.map(|s| s.duration))
        .unwrap_or(10.0);
    let ticks = (duration / plan.period()).round() as usize;
    let mut metrics = Metrics::streaming(&loaded.flat.metrics, &plan).map_err(|d| messages(&d))?;
    let mut observe = |_k: usize, plan: &ctrlgraph_core::Plan| -> Result<(), String> {
        metrics.record(plan);
        Ok(())
    };
    let ran = match scenario {
        Some(s) => {
            let mut world = SimBebop::bind(&plan, s, seed)
                .map_err(|d| messages(&[d]))?
                .ok_or("the diagram has no `Io` block for the simulated world")?;
            episode::run(&mut plan, &mut world, ticks, &mut observe, Timing::Off)
        }
        None => episode::run(&mut plan, &mut NoWorld, ticks, &mut observe, Timing::Off),
    };
    match ran.stop {
        Some(Stop::NonFinite { error, .. }) => Err(format!(
            "error[{}]: {error}",
            ctrlgraph_core::Code::NonFinite
        )),
        Some(Stop::Observer { message, .. }) => Err(message),
        None => Ok(metrics.finish_run()),
    }
}

/// Diagnostics on one line, for a CSV field: `error[code]: message`, joined with "; " (no source snippets).
fn messages(ds: &[ctrlgraph_core::Diagnostic]) -> String {
    ds.iter()
        .map(|d| format!("error[{}]: {}", d.code, d.message))
        .collect::<Vec<_>>()
        .join("; ")
}

/// The runs of one candidate: every scenario × seed, in that order.
fn runs(p: &Problem, seeds: &[u64]) -> Vec<(usize, u64)> {
    (0..p.scenarios.len())
        .flat_map(|s| seeds.iter().map(move |&k| (s, k)))
        .collect()
}

/// Evaluates the unit-box points `batch` on `seeds`, on `pool`. `None` when a run was interrupted
/// ([`crate::episode::interrupt`]): the batch is then incomplete and dropped.
pub fn evaluate(
    p: &Problem,
    batch: &[Vec<f64>],
    seeds: &[u64],
    pool: &rayon::ThreadPool,
) -> Option<Vec<Evaluation>> {
    let runs = runs(p, seeds);
    let jobs: Vec<(usize, usize, u64)> = (0..batch.len())
        .flat_map(|c| runs.iter().map(move |&(s, k)| (c, s, k)))
        .collect();
    let sets: Vec<Vec<String>> = batch.iter().map(|u| p.sets_of(&p.values(u))).collect();
    let outs: Vec<Result<Map<String, Value>, String>> = pool.install(|| {
        jobs.par_iter()
            .map(|&(c, s, k)| run_once(p, &sets[c], p.scenarios[s].as_ref(), k))
            .collect()
    });
    if outs
        .iter()
        .any(|o| matches!(o, Err(e) if e == episode::INTERRUPTED))
    {
        return None;
    }
    let per = runs.len();
    Some(
        batch
            .iter()
            .enumerate()
            .map(|(c, u)| reduce(p, u, &outs[c * per..(c + 1) * per], &runs))
            .collect(),
    )
}

/// One candidate's runs → its evaluation: the mean objective, the penalty of the worst run per constraint.
fn reduce(
    p: &Problem,
    u: &[f64],
    outs: &[Result<Map<String, Value>, String>],
    runs: &[(usize, u64)],
) -> Evaluation {
    let x = p.values(u);
    let failed = |error: String| Evaluation {
        u: u.to_vec(),
        x: x.clone(),
        objective: None,
        value: FAILED,
        violation: 0.0,
        error: Some(error),
    };
    let terms = p.file.objective.terms();
    let metric =
        |m: &Map<String, Value>, k: &str| m.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let mut sum = 0.0;
    let mut worst = vec![0.0f64; p.constraints.len()];
    for (o, (s, seed)) in outs.iter().zip(runs) {
        let m = match o {
            Ok(m) => m,
            Err(e) => return failed(format!("{}seed {seed}: {e}", scenario_name(p, *s))),
        };
        sum += terms.iter().map(|(k, w)| w * metric(m, k)).sum::<f64>();
        for (w, c) in worst.iter_mut().zip(&p.constraints) {
            *w = w.max(c.violation(metric(m, &c.metric)));
        }
    }
    let objective = sum / outs.len() as f64;
    if !objective.is_finite() {
        return failed(format!("the objective is {objective}, not a finite number"));
    }
    let violation: f64 = worst.iter().sum();
    if !violation.is_finite() {
        return failed("a constrained metric is not a finite number".into());
    }
    let broken: Vec<String> = p
        .constraints
        .iter()
        .zip(&worst)
        .filter(|(_, w)| **w > 0.0)
        .map(|(c, w)| {
            format!(
                "constraint `{} {} {}` violated by {w:.4e}",
                c.metric,
                if c.at_most { "<=" } else { ">=" },
                c.bound
            )
        })
        .collect();
    Evaluation {
        u: u.to_vec(),
        x,
        objective: Some(objective),
        value: objective + p.file.penalty * violation,
        violation,
        error: (!broken.is_empty()).then(|| broken.join("; ")),
    }
}

/// `"<scenario>, "` before a run's error; nothing for a diagram without a world.
fn scenario_name(p: &Problem, s: usize) -> String {
    p.scenarios[s]
        .as_ref()
        .map_or_else(String::new, |sc| format!("{}, ", sc.name))
}
