//! `ctrlgraph bench FILE`: how long one tick of a diagram takes, recording off. The plan (and its simulated world,
//! when it has an `Io` block) is cloned fresh for each repetition; every tick is timed on the monotonic clock, and
//! the median and 99th percentile are taken over all ticks of all repetitions, for the whole tick and for the
//! diagram's part of it (output + update phases, without the world).

use crate::stats::pct;
use crate::world::{Adapter, SimBebop};
use std::path::Path;
use std::time::Instant;

/// Result of a benchmark.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// Ticks timed (per repetition).
    pub ticks: usize,
    /// Repetitions.
    pub repeats: usize,
    /// Median and p99 of the whole tick, µs.
    pub tick_us: (f64, f64),
    /// Median and p99 of the diagram's part, µs.
    pub plan_us: (f64, f64),
    /// Median and fastest whole episode ÷ ticks, µs: each repetition is run a second time with one clock reading
    /// at each end (the per-tick clock readings above cost tens of nanoseconds, which matters for a sub-µs
    /// diagram; this is also how the Python peers of bench/peers are timed).
    pub episode_us: (f64, f64),
    /// Whether a simulated world was ticked too.
    pub world: bool,
}

/// Most ticks one `bench` times in all (`ticks × repeats`): each one's time is kept for the median and p99 (two
/// f64 per tick, 160 MB at the limit).
pub const MAX_TIMED_TICKS: usize = 10_000_000;

/// Why `ticks × repeats` cannot be timed (more than [`MAX_TIMED_TICKS`]), or `None`.
pub fn too_many_ticks(ticks: usize, repeats: usize) -> Option<String> {
    match ticks.max(1).checked_mul(repeats.max(1)) {
        Some(n) if n <= MAX_TIMED_TICKS => None,
        _ => Some(format!(
            "--ticks {ticks} × --repeats {repeats}: more than bench can keep, at most {MAX_TIMED_TICKS} timed ticks \
             in all (each one's time is kept for the median and p99)"
        )),
    }
}

/// Times `ticks` ticks, `repeats` times (at most [`MAX_TIMED_TICKS`] in all).
pub fn bench(
    file: &Path,
    scenario: Option<&str>,
    ticks: usize,
    repeats: usize,
) -> Result<BenchResult, String> {
    if let Some(e) = too_many_ticks(ticks, repeats) {
        return Err(format!("error: {e}"));
    }
    let loaded = crate::load::load(file, &[], 0).map_err(|d| d.render(false))?;
    let plan0 = loaded.plan;
    let world = !plan0.io().is_empty();
    let sc = if world {
        Some(
            crate::scenario::load(scenario.unwrap_or(crate::scenario::DEFAULT_SCENARIO), file)
                .map_err(|d| d.to_string())?,
        )
    } else {
        None
    };
    let (ticks, repeats) = (ticks.max(1), repeats.max(1));
    let mut whole = Vec::with_capacity(ticks * repeats);
    let mut part = Vec::with_capacity(ticks * repeats);
    let mut episode = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let mut plan = plan0.clone();
        let mut adapter = match &sc {
            Some(s) => SimBebop::bind(&plan, s, 0).map_err(|d| d.to_string())?,
            None => None,
        };
        for k in 0..ticks {
            let t0 = Instant::now();
            if let Some(a) = adapter.as_mut() {
                a.sense(&mut plan);
            }
            let t1 = Instant::now();
            plan.output_phase();
            let t2 = Instant::now();
            if let Some(a) = adapter.as_mut() {
                a.act(&plan);
            }
            let t3 = Instant::now();
            plan.update_phase();
            let t4 = Instant::now();
            whole.push((t4 - t0).as_secs_f64() * 1e6);
            part.push(((t2 - t1) + (t4 - t3)).as_secs_f64() * 1e6);
            if k == 0 {
                plan.check_finite().map_err(|e| e.to_string())?;
            }
        }
        plan.check_finite()
            .map_err(|e| format!("{e}: the benchmark ran into a non-finite signal"))?;
        let mut plan = plan0.clone();
        let mut adapter = match &sc {
            Some(s) => SimBebop::bind(&plan, s, 0).map_err(|d| d.to_string())?,
            None => None,
        };
        let t0 = Instant::now();
        for _ in 0..ticks {
            if let Some(a) = adapter.as_mut() {
                a.sense(&mut plan);
            }
            plan.output_phase();
            if let Some(a) = adapter.as_mut() {
                a.act(&plan);
            }
            plan.update_phase();
        }
        episode.push(t0.elapsed().as_secs_f64() * 1e6 / ticks as f64);
        // Keeps the episode's work observable, so it cannot be optimised away.
        plan.check_finite()
            .map_err(|e| format!("{e}: the benchmark ran into a non-finite signal"))?;
    }
    Ok(BenchResult {
        ticks,
        repeats,
        tick_us: (pct(&mut whole, 0.5), pct(&mut whole, 0.99)),
        plan_us: (pct(&mut part, 0.5), pct(&mut part, 0.99)),
        episode_us: (pct(&mut episode, 0.5), pct(&mut episode, 0.0)),
        world,
    })
}
