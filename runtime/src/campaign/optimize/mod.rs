//! `ctrlgraph optimize FILE` (docs/optimize.md): searches a diagram's parameters within bounds for the smallest
//! objective (a metric of the run, or a weighted sum, averaged over scenarios × training seeds, with penalised
//! constraints), with Nelder–Mead or CMA-ES, then re-evaluates the best candidate on held-out seeds the search
//! never saw.
//!
//! | module | what |
//! |---|---|
//! | [`file`] | the optimisation file and its checks |
//! | [`algo`] | the ask/tell interface, the budget and the search loop |
//! | [`nelder_mead`], [`cmaes`] | the two algorithms, in the unit box |
//! | [`eval`] | running candidates in parallel and reducing them in order |
//! | [`output`] | history.csv, best.sets, the patched diagram, summary.json, the convergence figure |
//! | [`patch`] | writing values into a diagram's text |
//!
//! The algorithms are implemented here rather than taken from a crate (checked 2026-12-22 with `cargo info`):
//! `cmaes` 0.2.2 needs nalgebra 0.33, rand 0.8 and rand_chacha 0.3 (a second copy of each beside the workspace's
//! 0.34 / 0.9 / 0.9), statrs, and plotters by default, and runs the objective through its own callback; `argmin`
//! 0.11 has Nelder–Mead but no CMA-ES, and brings argmin-math, anyhow, ctrlc (a second SIGINT handler beside
//! signal-hook), rand_xoshiro, web-time. The ask/tell loop here is ~500 lines with tests, needs nothing beyond
//! rand_chacha and rayon, and keeps the batch order (hence one history for any thread count) in our hands.

pub mod algo;
pub mod cmaes;
pub mod eval;
pub mod file;
pub mod nelder_mead;
pub mod output;
pub mod patch;

#[cfg(test)]
mod tests;

use algo::{Budget, Ended, Optimizer};
use eval::Evaluation;
use file::{Algorithm, Problem};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// One line of the history.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Evaluation index, from 0.
    pub index: usize,
    /// Batch (generation) it belonged to, from 0.
    pub generation: usize,
    /// The evaluation.
    pub eval: Evaluation,
}

/// What a search produced.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Every evaluation, in order.
    pub history: Vec<Record>,
    /// Index of the best one in `history` (`None` when every candidate failed).
    pub best: Option<usize>,
    /// Why the search ended.
    pub ended: Ended,
    /// The best candidate on the held-out seeds (not run when interrupted or without a best).
    pub held_out: Option<Evaluation>,
    /// The start point on the training and on the held-out seeds, for comparison (outside the budget and the
    /// history; not run when interrupted).
    pub start: Option<(Evaluation, Evaluation)>,
    /// Wall time of the search and the held-out runs, s.
    pub wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// The algorithm the file names, started at the file's start point.
pub fn optimizer(p: &Problem) -> Box<dyn Optimizer> {
    match p.file.algorithm {
        Algorithm::NelderMead { step } => Box::new(nelder_mead::NelderMead::new(&p.start, step)),
        Algorithm::CmaEs { sigma, population } => {
            Box::new(cmaes::CmaEs::new(&p.start, sigma, population, p.file.seed))
        }
    }
}

/// The best record: the lowest value among feasible ones, else among those that at least ran (constraints
/// violated); ties go to the earlier evaluation.
pub fn best_of(history: &[Record]) -> Option<usize> {
    let pick = |keep: &dyn Fn(&Evaluation) -> bool| {
        history
            .iter()
            .enumerate()
            .filter(|(_, r)| keep(&r.eval))
            .min_by(|a, b| a.1.eval.value.total_cmp(&b.1.eval.value))
            .map(|(i, _)| i)
    };
    pick(&|e| e.feasible()).or_else(|| pick(&|e| !e.failed()))
}

/// Runs the search of `p` on `threads` worker threads (0: one per core) until its budget is spent, it converges
/// or `stop` is set, then the held-out evaluation of the best candidate, and the start point's on both seed sets.
pub fn search(p: &Problem, threads: usize, stop: &AtomicBool) -> Result<Outcome, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    let wall = Instant::now();
    let budget = Budget {
        evaluations: p.file.max_evaluations as usize,
        wall_s: p.file.max_wall_s,
    };
    let mut history: Vec<Record> = vec![];
    let mut opt = optimizer(p);
    let ended = algo::drive(opt.as_mut(), &budget, stop, |generation, batch| {
        let evals = eval::evaluate(p, batch, &p.file.seeds, &pool)?;
        let values = evals.iter().map(|e| e.value).collect();
        for e in evals {
            history.push(Record {
                index: history.len(),
                generation,
                eval: e,
            });
        }
        Some(values)
    });
    let best = best_of(&history);
    let once = |u: &[f64], seeds: &[u64]| {
        eval::evaluate(p, &[u.to_vec()], seeds, &pool).map(|mut v| v.remove(0))
    };
    let (held_out, start) = match (ended, best) {
        (Ended::Interrupted, _) => (None, None),
        (_, b) => (
            b.and_then(|b| once(&history[b].eval.u, &p.file.held_out_seeds)),
            once(&p.start, &p.file.seeds).zip(once(&p.start, &p.file.held_out_seeds)),
        ),
    };
    Ok(Outcome {
        history,
        best,
        ended,
        held_out,
        start,
        wall_s: wall.elapsed().as_secs_f64(),
        threads: pool.current_num_threads(),
    })
}
