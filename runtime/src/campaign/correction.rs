//! The training data of Architecture 1's *correction* network (docs/training.md, "The correction network"): for each
//! training path and world, an iterative-learning (ILC) oracle learns the reference offset δ(t) that the standalone
//! controller (or the Architecture 2 controller, for Architecture 1+2) needs to follow the path; a sample pairs the
//! path's desired velocity and acceleration at a tick with the learnt offset there,
//!
//! ```text
//! inputs  (4): dqxd, dqyd, ddqxd, ddqyd        (traj.dqd, traj.ddqd in x and y)
//! targets (4): dx, dy, dvx, dvy                (δ and δ' of the offset, m and m/s)
//! ```
//!
//! The offset is flown through the very diagram the network will fly in (`graphs/arch1/<c>.ron` or
//! `graphs/arch12/<c>.ron` with the network replaced by zero, `--set 'ref/dnn=Gain(k: 0.0)'`, and the offset played by `ref.offset`), so
//! the labels are exactly what the network's output should be. The update is
//!
//! ```text
//! δ_{k+1}(t) = MA_w( P( δ_k(t) − L · ē_k(t + shift) ) ),   δ' = (δ(t + h) − δ(t − h)) / (2hT),   δ_0 = 0,
//! ```
//!
//! with ē_k the planar tracking error (q − qᵈ_exact) averaged over the training seeds, `P` the projection onto offsets
//! that repeat every lap (the mean over laps at the same point of the path, the initial transient left out: what a
//! function of the desired velocity and acceleration can represent), `MA_w` a centred moving average; it stops when
//! the training error stops falling and keeps the best offset. Deterministic: same configuration, same rows.

use super::dataset::{even_pick, share, split, Dataset, SplitMix64, CONTROLLERS};
use crate::episode::{self, Stop, Timing};
use crate::scenario;
use crate::world::SimBebop;
use ctrlgraph_core::Plan;
use serde::Serialize;
use serde_json::json;
use std::path::{Path, PathBuf};

/// The worlds of the shipped training set: calm air, gusts + turbulence, 0.1 s latency. Not `mismatch`: its
/// offsets correct a plant with 30 % less command gain, which the network, seeing only the path, then applies to the
/// nominal plant too (docs/architectures.md measures it: `--worlds nominal,gusts_turbulence,mismatch,latency`).
pub const SHIPPED_WORLDS: [&str; 3] = ["nominal", "gusts_turbulence", "latency"];

/// Training flights per path and world of the shipped set (the gusts are shifted per flight, so more flights
/// average their timing out better).
pub const SHIPPED_RUNS: u64 = 12;

/// The `--set` that replaces the correction part's network by zero: how the oracle flies the diagram (and why no
/// model file is needed to make the data that trains one).
const NO_NETWORK: &str = "ref/dnn=Gain(k: 0.0)";

/// First seed of the oracle's training flights: far from the evaluation seeds 0..4 of every table.
pub const FIRST_TRAINING_SEED: u64 = 100;

/// A desired path of the training set: a name, the `--set` lines that put it into the diagram, and its lap time.
#[derive(Clone, Debug, Serialize)]
pub struct TrainingPath {
    /// Short name (`circle_r0.3_w0.5`).
    pub name: String,
    /// `--set` lines applied to the diagram (`traj.radius=0.6`, `traj=Lissajous(…)`).
    pub sets: Vec<String>,
    /// Period of the path in s (the offset is made to repeat with it).
    pub lap_s: f64,
}

impl TrainingPath {
    /// The S8 circle with radius `r` (m) and rate `omega` (rad/s; negative: clockwise).
    pub fn circle(r: f64, omega: f64) -> TrainingPath {
        TrainingPath {
            name: format!("circle_r{r}_w{omega}"),
            sets: vec![format!("traj.radius={r}"), format!("traj.omega={omega}")],
            lap_s: 2.0 * std::f64::consts::PI / omega.abs(),
        }
    }

    /// A figure-eight (`Lissajous` with ω_y = 2ω_x) of half-width `a` and half-depth `a/2`, rate `omega` in x.
    pub fn figure_eight(a: f64, omega: f64) -> TrainingPath {
        TrainingPath {
            name: format!("eight_a{a}_w{omega}"),
            sets: vec![figure_eight_set(a, omega)],
            lap_s: 2.0 * std::f64::consts::PI / omega.abs(),
        }
    }

    /// The same figure-eight turned by 90°: half-width `a` along y, rate `omega` in y.
    pub fn figure_eight_along_y(a: f64, omega: f64) -> TrainingPath {
        TrainingPath {
            name: format!("eight_y_a{a}_w{omega}"),
            sets: vec![lissajous_set([a / 2.0, a], [2.0 * omega, omega])],
            lap_s: 2.0 * std::f64::consts::PI / omega.abs(),
        }
    }
}

/// The `--set` line that replaces the diagram's trajectory by a figure-eight of half-width `a` (m), rate `omega`.
pub fn figure_eight_set(a: f64, omega: f64) -> String {
    lissajous_set([a, a / 2.0], [omega, 2.0 * omega])
}

/// `traj=Lissajous(…)` with amplitudes and rates in x, y (z held).
fn lissajous_set([ax, ay]: [f64; 2], [wx, wy]: [f64; 2]) -> String {
    format!("traj=Lissajous(amplitude: [{ax:?}, {ay:?}, 0.0], omega: [{wx:?}, {wy:?}, 0.0])")
}

/// Parameters of the iterative-learning oracle.
#[derive(Clone, Debug, Serialize)]
pub struct Ilc {
    /// Learning gain L.
    pub gain: f64,
    /// Look-ahead in ticks: the error `shift` ticks later is charged to the offset now (the loop's lag).
    pub shift: usize,
    /// Centred moving-average window in ticks (odd).
    pub window: usize,
    /// δ' is a difference over `h` ticks on either side.
    pub h: usize,
    /// At most this many updates.
    pub iterations: usize,
    /// The first `settle_s` of a flight (the initial transient) are left out of the lap mean and of the samples.
    pub settle_s: f64,
}

impl Default for Ilc {
    /// L = 0.5, shift 25 ticks, 11-tick window, h = 5, at most 8 updates, 3 s settling: the settings with which
    /// the per-lap oracle of docs/architectures.md did best for every controller.
    fn default() -> Self {
        Ilc {
            gain: 0.5,
            shift: 25,
            window: 11,
            h: 5,
            iterations: 8,
            settle_s: 3.0,
        }
    }
}

/// Configuration of a correction data set.
#[derive(Clone, Debug)]
pub struct CorrectionConfig {
    /// Controller: `rlqr`, `lqr`, `pid` or `fl`.
    pub controller: String,
    /// `false`: Architecture 1 (`graphs/arch1/<c>.ron`); `true`: Architecture 1+2 (`graphs/arch12/<c>.ron`).
    pub with_arch2: bool,
    /// Training paths.
    pub paths: Vec<TrainingPath>,
    /// Worlds (scenario names), each flown on every path.
    pub scenarios: Vec<String>,
    /// Shift every gust of a training flight in time, the whole table by one offset drawn per flight (cyclically
    /// within the flight; sizes, shapes and directions kept, turbulence as the scenario has it). The S10 gusts
    /// come at the same times in every flight of a scenario: learnt with them fixed, the oracle's offset records
    /// when the training flights were hit, which a network of (q̇ᵈ, q̈ᵈ) then replays at the wrong moments on any
    /// other path; shifted, only their mean push is common to the flights and learnt.
    pub shift_gusts: bool,
    /// First training seed; the oracle averages over seeds `seed .. seed + runs` (the evaluation uses 0..4).
    pub seed: u64,
    /// Training flights per path and world.
    pub runs: u64,
    /// Laps of each path per flight.
    pub laps: f64,
    /// Number of samples, shared evenly over the (path, world) cells.
    pub samples: usize,
    /// Fraction of the samples in the test split.
    pub test_fraction: f64,
    /// The oracle's settings.
    pub ilc: Ilc,
    /// The `graphs/` folder.
    pub graphs: PathBuf,
    /// Folder for the oracle's offset files (one per cell, kept for inspection).
    pub work: PathBuf,
}

impl CorrectionConfig {
    /// The shipped training set for `controller`: eight paths (circles of radius 0.2–0.6 m at 0.15–0.3 m/s, one
    /// of them clockwise, and three figure-eights, one of them along y), the [`SHIPPED_WORLDS`] with the gusts
    /// shifted in time per flight, [`SHIPPED_RUNS`] training seeds from 100, two laps each, 10 000 samples.
    pub fn shipped(controller: &str, with_arch2: bool) -> Self {
        CorrectionConfig {
            controller: controller.to_string(),
            with_arch2,
            paths: vec![
                TrainingPath::circle(0.3, 0.5),
                TrainingPath::circle(0.6, 0.5),
                TrainingPath::circle(0.3, -0.5),
                TrainingPath::circle(0.5, 0.3),
                TrainingPath::circle(0.2, 0.8),
                TrainingPath::figure_eight(0.4, 0.4),
                TrainingPath::figure_eight(0.25, 0.6),
                TrainingPath::figure_eight_along_y(0.5, 0.35),
            ],
            scenarios: SHIPPED_WORLDS.map(String::from).to_vec(),
            shift_gusts: true,
            seed: FIRST_TRAINING_SEED,
            runs: SHIPPED_RUNS,
            laps: 2.0,
            samples: 10_000,
            test_fraction: 0.1,
            ilc: Ilc::default(),
            graphs: super::dataset::default_graphs_dir(),
            work: PathBuf::from("target/datasets/ilc"),
        }
    }

    /// Data set and model name: `arch1c_<c>` or `arch12c_<c>`.
    pub fn name(&self) -> String {
        let arch = if self.with_arch2 { "arch12c" } else { "arch1c" };
        format!("{arch}_{}", self.controller)
    }

    fn diagram(&self) -> PathBuf {
        let arch = if self.with_arch2 { "arch12" } else { "arch1" };
        self.graphs
            .join(arch)
            .join(format!("{}.ron", self.controller))
    }
}

/// Command-line overrides of the shipped training set (`ctrlgraph dataset correction`, `ctrlgraph-train
/// correction`): the ablations of docs/architectures.md.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct CorrectionOverrides {
    /// Training worlds, comma-separated scenario names (default: nominal,gusts_turbulence,latency).
    #[arg(long, value_delimiter = ',')]
    pub worlds: Option<Vec<String>>,
    /// Training flights per path and world (default 12).
    #[arg(long)]
    pub runs: Option<u64>,
    /// Keep every gust at its scenario's time instead of shifting the table per flight.
    #[arg(long)]
    pub fixed_gusts: bool,
}

impl CorrectionOverrides {
    /// Applies the overrides to `cfg`.
    pub fn apply(&self, cfg: &mut CorrectionConfig) {
        if let Some(w) = &self.worlds {
            cfg.scenarios = w.clone();
        }
        if let Some(r) = self.runs {
            cfg.runs = r;
        }
        if self.fixed_gusts {
            cfg.shift_gusts = false;
        }
    }
}

/// What the oracle did on one (path, world) cell.
#[derive(Clone, Debug, Serialize)]
pub struct CellReport {
    /// Path name.
    pub path: String,
    /// World.
    pub scenario: String,
    /// Mean planar tracking error (m) of the training flights without offset, after the settling time.
    pub standalone_m: f64,
    /// The same with the best offset.
    pub oracle_m: f64,
    /// Updates after which the best offset was found.
    pub iteration: usize,
}

/// One cell's oracle: the desired (q̇ᵈ, q̈ᵈ) in x, y and the learnt offset (δ, δ') at every tick, and its report.
struct Cell {
    features: Vec<[f64; 4]>,
    offset: Vec<[f64; 4]>,
    report: CellReport,
}

/// Generates the correction data set of `cfg`; also writes each cell's learnt offset to `cfg.work`.
pub fn correction(cfg: &CorrectionConfig) -> Result<Dataset, String> {
    if !CONTROLLERS.contains(&cfg.controller.as_str()) {
        return Err(format!(
            "unknown controller `{}` (expected one of {})",
            cfg.controller,
            CONTROLLERS.join(", ")
        ));
    }
    if cfg.paths.is_empty() || cfg.scenarios.is_empty() || cfg.runs == 0 {
        return Err("a correction data set needs at least one path, one world and one run".into());
    }
    let work = cfg.work.join(cfg.name());
    std::fs::create_dir_all(&work).map_err(|e| format!("cannot create {}: {e}", work.display()))?;
    let cells: Vec<(&TrainingPath, &String)> = cfg
        .paths
        .iter()
        .flat_map(|p| cfg.scenarios.iter().map(move |s| (p, s)))
        .collect();
    let mut inputs = Vec::with_capacity(cfg.samples);
    let mut targets = Vec::with_capacity(cfg.samples);
    let mut reports = Vec::with_capacity(cells.len());
    // The diagram's own base period (a path or a world does not change it).
    let period = crate::load::load(&cfg.diagram(), &[NO_NETWORK.into()], cfg.seed)
        .map_err(|d| d.render(false))?
        .plan
        .period();
    let first = ticks_of(cfg.ilc.settle_s, period);
    for (&(path, sc), n) in cells.iter().zip(share(cfg.samples, cells.len())) {
        let cell = learn(cfg, path, sc, &work, period)?;
        let usable = cell.features.len().saturating_sub(first);
        for i in even_pick(usable, n) {
            inputs.push(cell.features[first + i].to_vec());
            targets.push(cell.offset[first + i].to_vec());
        }
        reports.push(cell.report);
    }
    let n = inputs.len();
    let name = cfg.name();
    let arch = if cfg.with_arch2 { "arch12" } else { "arch1" };
    Ok(Dataset {
        name,
        input_names: ["dqxd", "dqyd", "ddqxd", "ddqyd"]
            .map(String::from)
            .to_vec(),
        target_names: ["dx", "dy", "dvx", "dvy"].map(String::from).to_vec(),
        inputs,
        targets,
        test: split(n, cfg.test_fraction, cfg.seed),
        info: json!({
            "architecture": if cfg.with_arch2 { "1+2" } else { "1" },
            "definition": "(dqd_xy, ddqd_xy) at tick i -> (delta_xy, delta'_xy) at tick i: the reference offset learnt by the ILC oracle on the diagram with the network replaced by zero",
            "controller": cfg.controller,
            "diagram": format!("graphs/{arch}/{}.ron --set ref/dnn=Gain(k: 0.0) --set ref.offset=<learnt offset>", cfg.controller),
            "paths": cfg.paths,
            "scenarios": cfg.scenarios,
            "shift_gusts": cfg.shift_gusts,
            "seed": cfg.seed,
            "training_seeds": [cfg.seed, cfg.seed + cfg.runs - 1],
            "laps": cfg.laps,
            "ilc": cfg.ilc,
            "cells": reports,
            "test_fraction": cfg.test_fraction,
        }),
    })
}

fn ticks_of(seconds: f64, period: f64) -> usize {
    (seconds / period).round() as usize
}

/// Runs the oracle on one cell.
fn learn(
    cfg: &CorrectionConfig,
    path: &TrainingPath,
    sc: &str,
    work: &Path,
    period: f64,
) -> Result<Cell, String> {
    let diagram = cfg.diagram();
    let scenario = scenario::load(sc, &diagram).map_err(|d| d.render(false))?;
    let ticks = ticks_of(cfg.laps * path.lap_s, period);
    let settle = ticks_of(cfg.ilc.settle_s, period);
    let lap = ticks_of(path.lap_s, period).max(1);
    let file = work.join(format!("{}_{sc}.csv", path.name));
    let mut delta = [vec![0.0; ticks], vec![0.0; ticks]];
    let mut best: Option<(f64, usize, [Vec<f64>; 2])> = None;
    let mut first_err = None;
    let mut prev = f64::INFINITY;
    let mut features = Vec::new();
    for k in 0..=cfg.ilc.iterations {
        write_offset(&file, &delta, cfg.ilc.h, period)?;
        let mut mean_e = [vec![0.0; ticks], vec![0.0; ticks]];
        let mut err_sum = 0.0;
        for r in 0..cfg.runs {
            let seed = cfg.seed + r;
            let mut sc = scenario.clone();
            if cfg.shift_gusts {
                shift_gusts(&mut sc, seed, ticks as f64 * period);
            }
            let flight = fly(&diagram, path, &file, &sc, seed, ticks)?;
            for (i, e) in flight.error.iter().enumerate() {
                mean_e[0][i] += e[0] / cfg.runs as f64;
                mean_e[1][i] += e[1] / cfg.runs as f64;
                if i >= settle {
                    err_sum += e[0].hypot(e[1]);
                }
            }
            if features.is_empty() {
                features = flight.features;
            }
        }
        let err = err_sum / (cfg.runs as f64 * ticks.saturating_sub(settle).max(1) as f64);
        first_err.get_or_insert(err);
        if best.as_ref().is_none_or(|b| err < b.0) {
            best = Some((err, k, delta.clone()));
        }
        if err >= prev || k == cfg.ilc.iterations {
            break;
        }
        prev = err;
        for a in 0..2 {
            let stepped: Vec<f64> = (0..ticks)
                .map(|i| delta[a][i] - cfg.ilc.gain * mean_e[a][(i + cfg.ilc.shift).min(ticks - 1)])
                .collect();
            delta[a] = moving_average(&per_lap(&stepped, lap, settle), cfg.ilc.window);
        }
    }
    let (oracle_m, iteration, delta) = best.expect("at least one flight");
    write_offset(&file, &delta, cfg.ilc.h, period)?;
    let offset = (0..ticks)
        .map(|i| {
            let [dx, dy] = [&delta[0], &delta[1]].map(|d| d[i]);
            let [vx, vy] = [&delta[0], &delta[1]].map(|d| rate(d, i, cfg.ilc.h, period));
            [dx, dy, vx, vy]
        })
        .collect();
    Ok(Cell {
        features,
        offset,
        report: CellReport {
            path: path.name.clone(),
            scenario: sc.to_string(),
            standalone_m: first_err.unwrap_or(f64::NAN),
            oracle_m,
            iteration,
        },
    })
}

/// One training flight: the planar tracking error and the desired (q̇ᵈ, q̈ᵈ) in x, y at every tick.
struct Flight {
    error: Vec<[f64; 2]>,
    features: Vec<[f64; 4]>,
}

fn fly(
    diagram: &Path,
    path: &TrainingPath,
    offset: &Path,
    sc: &scenario::Scenario,
    seed: u64,
    ticks: usize,
) -> Result<Flight, String> {
    let mut sets = path.sets.clone();
    sets.push(NO_NETWORK.into());
    // TimeSeries resolves a relative file against the part's folder: pass the offset's absolute path.
    let offset = std::path::absolute(offset).map_err(|e| format!("{}: {e}", offset.display()))?;
    sets.push(format!("ref.offset={:?}", offset.display().to_string()));
    let mut plan = crate::load::load(diagram, &sets, seed)
        .map_err(|d| d.render(false))?
        .plan;
    let mut world = SimBebop::bind(&plan, sc, seed)
        .map_err(|d| d.render(false))?
        .ok_or("the diagram has no Io block")?;
    let slots = ["drone.pose", "traj.qd_exact", "traj.dqd", "traj.ddqd"]
        .map(|s| plan.probe_slot(s))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let mut f = Flight {
        error: Vec::with_capacity(ticks),
        features: Vec::with_capacity(ticks),
    };
    let mut observe = |_: usize, plan: &Plan| -> Result<(), String> {
        let [q, qd, dqd, ddqd] = [0, 1, 2, 3].map(|k| plan.read(slots[k]));
        f.error.push([q[0] - qd[0], q[1] - qd[1]]);
        f.features.push([dqd[0], dqd[1], ddqd[0], ddqd[1]]);
        Ok(())
    };
    if let Some(Stop::NonFinite { error, .. }) =
        episode::run(&mut plan, &mut world, ticks, &mut observe, Timing::Off).stop
    {
        return Err(format!(
            "{} ({}, {}): {error}",
            diagram.display(),
            path.name,
            sc.name
        ));
    }
    Ok(f)
}

/// Salt of the gust shifts' random stream (apart from the split's and the simulation's).
const SHIFT_SALT: u64 = 0x6057_5417_0000_0001;

/// Moves the whole gust table of `sc` by one offset drawn from `seed`, uniform in [0, duration), each start
/// wrapped into the flight.
fn shift_gusts(sc: &mut scenario::Scenario, seed: u64, duration: f64) {
    let u = (SplitMix64(seed ^ SHIFT_SALT).next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    for g in &mut sc.world.wind.gusts {
        g.t0 = (g.t0 + u * duration).rem_euclid(duration);
    }
}

/// δ' at tick `i`: the difference over `h` ticks on either side (one-sided at the ends).
fn rate(d: &[f64], i: usize, h: usize, period: f64) -> f64 {
    let (a, b) = (i.saturating_sub(h), (i + h).min(d.len() - 1));
    if b > a {
        (d[b] - d[a]) / ((b - a) as f64 * period)
    } else {
        0.0
    }
}

/// Writes δ and δ' as the CSV the `TimeSeries` of graphs/parts/arch1_correction.ron plays (row k at tick k).
fn write_offset(file: &Path, delta: &[Vec<f64>; 2], h: usize, period: f64) -> Result<(), String> {
    use std::fmt::Write as _;
    let n = delta[0].len();
    let mut s = String::with_capacity(n * 80 + 20);
    s.push_str("t,dx,dy,dvx,dvy\n");
    for i in 0..n {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            i as f64 * period,
            delta[0][i],
            delta[1][i],
            rate(&delta[0], i, h, period),
            rate(&delta[1], i, h, period)
        );
    }
    if n == 0 {
        s.push_str("0,0,0,0,0\n");
    }
    std::fs::write(file, s).map_err(|e| format!("cannot write {}: {e}", file.display()))
}

/// The offset made to repeat every `lap` ticks: at each point of the lap, the weighted mean over the laps, the
/// initial transient weighted out (0 before `settle` ticks, ramping to 1 over the next `settle`, so the mean has no
/// step where the first lap starts to count); a point no lap covers keeps its value.
fn per_lap(d: &[f64], lap: usize, settle: usize) -> Vec<f64> {
    let mut total = vec![0.0; lap];
    let mut weight = vec![0.0; lap];
    let ramp = settle.max(1) as f64;
    for (i, &x) in d.iter().enumerate() {
        let w = ((i as f64 - settle as f64) / ramp).clamp(0.0, 1.0);
        total[i % lap] += w * x;
        weight[i % lap] += w;
    }
    d.iter()
        .enumerate()
        .map(|(i, &x)| {
            let b = i % lap;
            if weight[b] > 0.0 {
                total[b] / weight[b]
            } else {
                x
            }
        })
        .collect()
}

/// Centred moving average over `w` samples, the window shrunk at the ends.
fn moving_average(d: &[f64], w: usize) -> Vec<f64> {
    let h = w / 2;
    let n = d.len();
    let mut pre = Vec::with_capacity(n + 1);
    pre.push(0.0);
    for &x in d {
        pre.push(pre.last().copied().unwrap_or(0.0) + x);
    }
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h + 1).min(n));
            (pre[b] - pre[a]) / (b - a) as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_lap_is_periodic_and_keeps_a_periodic_signal() {
        let lap = 50;
        let periodic: Vec<f64> = (0..200).map(|i| ((i % lap) as f64 * 0.3).sin()).collect();
        let p = per_lap(&periodic, lap, 20);
        for (a, b) in p.iter().zip(&periodic) {
            assert!((a - b).abs() < 1e-12);
        }
        // Noise that differs from lap to lap is averaged: the result repeats exactly.
        let noisy: Vec<f64> = (0..200)
            .map(|i| periodic[i] + if (i / lap) % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let q = per_lap(&noisy, lap, 20);
        for i in lap..200 {
            assert!((q[i] - q[i - lap]).abs() < 1e-12);
        }
    }

    #[test]
    fn moving_average_and_rate_of_a_ramp() {
        let ramp: Vec<f64> = (0..20).map(|i| 2.0 * i as f64).collect();
        let m = moving_average(&ramp, 5);
        // Inside, a centred average of a straight line is the line; at the ends the window is cut.
        assert_eq!(&m[2..18], &ramp[2..18]);
        assert_eq!(m[0], 2.0);
        assert!((rate(&ramp, 10, 5, 0.01) - 200.0).abs() < 1e-9);
        assert!((rate(&ramp, 0, 5, 0.01) - 200.0).abs() < 1e-9);
    }

    #[test]
    fn figure_eight_set_is_a_lissajous_declaration() {
        assert_eq!(
            figure_eight_set(0.5, 0.5),
            "traj=Lissajous(amplitude: [0.5, 0.25, 0.0], omega: [0.5, 1.0, 0.0])"
        );
    }
}
