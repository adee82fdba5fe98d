//! The interface between the search loop and its algorithms ([`Optimizer`]: ask for a batch, tell its values), the
//! budget and the loop itself ([`drive`]). Everything here works in normalised coordinates, the unit box [0, 1]ⁿ;
//! [`crate::campaign::optimize::file`] maps them to parameter values (linear or log).
//!
//! The loop evaluates one batch at a time and hands the values back in candidate order, so an algorithm sees the
//! same numbers whatever the number of threads that computed them: a run is a function of the optimiser seed.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A minimiser over [0, 1]ⁿ that proposes batches of points.
pub trait Optimizer {
    /// The next batch to evaluate: at least one point, each inside [0, 1]ⁿ.
    fn ask(&mut self) -> Vec<Vec<f64>>;
    /// The values of the last batch, in the order [`Optimizer::ask`] gave the points.
    fn tell(&mut self, values: &[f64]);
    /// Whether the search has collapsed onto a point (more evaluations would not move it).
    fn converged(&self) -> bool {
        false
    }
}

/// How long a search may run.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// Most evaluations (≥ 1).
    pub evaluations: usize,
    /// Most wall time in seconds, checked between batches.
    pub wall_s: Option<f64>,
}

/// Why a search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ended {
    /// The evaluation budget is spent.
    Budget,
    /// The wall-time budget is spent.
    WallTime,
    /// The algorithm converged.
    Converged,
    /// Stopped from outside (Ctrl-C).
    Interrupted,
}

impl Ended {
    /// The word summary.json uses.
    pub fn name(self) -> &'static str {
        match self {
            Ended::Budget => "budget",
            Ended::WallTime => "wall-time",
            Ended::Converged => "converged",
            Ended::Interrupted => "interrupted",
        }
    }
}

/// Runs `opt` until the budget is spent, it converges, or `stop` is set. `eval(generation, batch)` returns the
/// batch's values in order, or `None` when it was interrupted (the batch is then dropped: nothing half-evaluated
/// reaches the algorithm). The last batch is cut to the evaluations left, and not told (the algorithm stops).
pub fn drive(
    opt: &mut dyn Optimizer,
    budget: &Budget,
    stop: &AtomicBool,
    mut eval: impl FnMut(usize, &[Vec<f64>]) -> Option<Vec<f64>>,
) -> Ended {
    let start = Instant::now();
    let (mut done, mut generation) = (0usize, 0usize);
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ended::Interrupted;
        }
        if done >= budget.evaluations {
            return Ended::Budget;
        }
        // At least one batch runs, whatever the wall-time budget: a search always has a best to report.
        if done > 0
            && budget
                .wall_s
                .is_some_and(|w| start.elapsed().as_secs_f64() >= w)
        {
            return Ended::WallTime;
        }
        if opt.converged() {
            return Ended::Converged;
        }
        let mut batch = opt.ask();
        let cut = batch.len() > budget.evaluations - done;
        batch.truncate(budget.evaluations - done);
        let Some(values) = eval(generation, &batch) else {
            return Ended::Interrupted;
        };
        done += batch.len();
        if cut {
            return Ended::Budget;
        }
        opt.tell(&values);
        generation += 1;
    }
}

/// Folds a coordinate back into [0, 1] by mirroring at the faces (x = 1.2 → 0.8, x = −0.3 → 0.3): a step that
/// leaves the box lands inside it at the same distance from the face, so a sampler keeps its spread near a bound.
pub fn reflect(x: f64) -> f64 {
    if !x.is_finite() {
        return 0.5;
    }
    let r = x.rem_euclid(2.0);
    if r > 1.0 {
        2.0 - r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Asks for a simplex-sized first batch (3 points in 2-D), then one point per step.
    struct Counting(usize);
    impl Optimizer for Counting {
        fn ask(&mut self) -> Vec<Vec<f64>> {
            vec![vec![0.5, 0.5]; if self.0 == 0 { 3 } else { 1 }]
        }
        fn tell(&mut self, _: &[f64]) {
            self.0 += 1;
        }
    }

    fn count(budget: Budget, stop: bool) -> (usize, Ended) {
        let mut n = 0;
        let ended = drive(&mut Counting(0), &budget, &AtomicBool::new(stop), |_, b| {
            n += b.len();
            Some(vec![0.0; b.len()])
        });
        (n, ended)
    }

    #[test]
    fn the_budget_cuts_the_last_batch_and_the_wall_time_allows_one_batch() {
        let b = |evaluations, wall_s| Budget {
            evaluations,
            wall_s,
        };
        assert_eq!(count(b(2, None), false), (2, Ended::Budget));
        assert_eq!(count(b(5, None), false), (5, Ended::Budget));
        assert_eq!(count(b(1000, Some(1e-12)), false), (3, Ended::WallTime));
        assert_eq!(count(b(1000, None), true), (0, Ended::Interrupted));
        // An interrupted batch is not counted.
        let mut c = Counting(0);
        let ended = drive(&mut c, &b(10, None), &AtomicBool::new(false), |_, _| None);
        assert_eq!((ended, c.0), (Ended::Interrupted, 0));
    }

    #[test]
    fn reflect_mirrors_into_the_unit_interval() {
        for (x, r) in [
            (0.3, 0.3),
            (1.2, 0.8),
            (-0.3, 0.3),
            (2.5, 0.5),
            (-1.25, 0.75),
            (1.0, 1.0),
        ] {
            assert!((reflect(x) - r).abs() < 1e-12, "{x} → {}", reflect(x));
        }
        assert_eq!(reflect(f64::NAN), 0.5);
    }
}
