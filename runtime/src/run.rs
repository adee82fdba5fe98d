//! Running a diagram: load and check it, bind its `Io` block to a world, tick it, record the probes to
//! `log.csv`, compute the metrics and write `summary.json`.
//!
//! Memory does not depend on the run's length: the log is streamed to disk, one run's metrics are accumulated as
//! it goes and the tick times go into a fixed histogram. Only `--runs N > 1` keeps something per tick (one `f64`
//! per tick per `TrackingError`, to average the runs as S9 asks), and it is refused before running when that does
//! not fit in the memory the system reports available (docs/scaling.md).

use crate::episode::{self, NoWorld, Observer, Stop, Timing};
use crate::load::{load, locate_io, Loaded};
use crate::record::summary::{SolverSummary, TickTiming};
use crate::record::{DiagramSource, McapRecorder, Metrics, Recorder, Summary};
use crate::scenario::{self, Scenario};
use crate::stats::LogHistogram;
use crate::world::SimBebop;
use ctrlgraph_core::fault::FaultKind;
use ctrlgraph_core::flatten::Flat;
use ctrlgraph_core::Plan;
use ctrlgraph_core::{Code, Diagnostic, Diagnostics};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Longest run accepted, in ticks: 10⁹ ticks at 100 Hz is about four months simulated. One run needs no memory
/// per tick; `--runs N > 1` needs 8 bytes per tick per `TrackingError` (8 GB at this limit).
pub const MAX_TICKS: f64 = 1e9;

/// What to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Diagram file.
    pub file: PathBuf,
    /// Scenario name or path (default: `gusts_turbulence`) — only used when the diagram has an `Io` block.
    pub scenario: Option<String>,
    /// Seed of the first run.
    pub seed: u64,
    /// Number of runs (seeds `seed`, `seed+1`, …); metrics are aggregated as in spec S9.
    pub runs: u32,
    /// Run length in seconds (overrides the scenario's).
    pub duration: Option<f64>,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// Output folder (default `runs/<diagram name>`).
    pub out: Option<PathBuf>,
    /// Write `log.csv` (off for benchmarks).
    pub record: bool,
    /// Extra probes from the command line.
    pub probes: Vec<String>,
    /// A file of timed parameter changes (`--changes`, docs/tuning.md).
    pub changes: Option<PathBuf>,
}

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// The diagram (or scenario, or a metric) did not load.
    Load(Diagnostics),
    /// Writing the outputs failed.
    Io(String),
    /// A signal became NaN or infinite; the log up to that tick was written.
    NonFinite {
        /// What happened.
        message: String,
        /// A signal, a derivative, or the solver (whose message says what to change).
        kind: FaultKind,
        /// Folder holding the partial log and the summary.
        out_dir: PathBuf,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Load(d) => write!(f, "{}", d.render(false)),
            RunError::Io(e) => write!(f, "{e}"),
            RunError::NonFinite {
                message,
                kind,
                out_dir,
            } => {
                write!(
                    f,
                    "error[{code}]: {message}\n  hint: the log up to that tick is in {}",
                    out_dir.display(),
                    code = Code::NonFinite,
                )?;
                match kind {
                    FaultKind::Signal | FaultKind::Derivative => f.write_str(
                        "; look at the blocks feeding that signal (an unstable loop, a division by zero, a bad \
                         parameter)",
                    ),
                    // The solver's own message says what to change.
                    // The solver's or the block's own message says what to change.
                    FaultKind::StepUnderflow
                    | FaultKind::StepBudget
                    | FaultKind::Chattering
                    | FaultKind::Block => Ok(()),
                }
            }
        }
    }
}

/// The outcome of a run.
#[derive(Debug)]
pub struct RunResult {
    /// `summary.json` content.
    pub summary: Summary,
    /// Output folder.
    pub out_dir: PathBuf,
    /// The one-line result printed by the CLI.
    pub line: String,
}

fn load_err(d: Diagnostic) -> RunError {
    RunError::Load(Diagnostics(vec![d]))
}

/// Runs a diagram as described by `opts`.
pub fn run(opts: &RunOptions) -> Result<RunResult, RunError> {
    run_with(opts, false)
}

/// [`run`], also writing `log.mcap` (`log-seedK.mcap` with `--runs`) when `mcap` ([`crate::record::mcap`]; the
/// summary and the run's metrics go in as metadata at the end). `opts.record` still says whether `log.csv` is
/// written.
pub fn run_with(opts: &RunOptions, mcap: bool) -> Result<RunResult, RunError> {
    let Prepared {
        flat,
        mut plan,
        sha256,
        scenario,
        ticks,
        runs,
        mut metrics,
        changes,
    } = prepare(opts)?;
    let out_dir = opts
        .out
        .clone()
        .unwrap_or_else(|| crate::record::default_out_dir(&flat.name));
    let _lock = crate::record::lock::lock_out_dir(&out_dir).map_err(RunError::Io)?;
    let fresh = plan.clone();
    let source = DiagramSource::of(&flat, &sha256)
        .with(plan.inputs().iter().cloned())
        .with(scenario.as_ref().and_then(|s| s.source.clone()))
        .with(changes.as_ref().map(|c| c.input.clone()));
    let mut acc = Runs {
        mcaps: vec![],
        per_run: vec![],
        tick_ns: LogHistogram::new(),
        failure: None,
        ticks_done: ticks,
        solver: None,
        outcomes: None,
    };
    let wall = Instant::now();
    for r in 0..runs {
        let seed = opts.seed + u64::from(r);
        if r > 0 {
            plan = fresh.clone();
            // Blocks with their own random streams were seeded at load: reload for another seed.
            if seed != opts.seed {
                plan = load(&opts.file, &opts.sets, seed)
                    .map_err(RunError::Load)?
                    .plan;
                for p in &opts.probes {
                    let _ = plan.add_probe(p);
                }
            }
        }
        let one = One {
            opts,
            flat: &flat,
            scenario: scenario.as_ref(),
            source: &source,
            out_dir: &out_dir,
            seed,
            runs,
            ticks,
            mcap,
            changes: changes.as_ref().map_or(&[][..], |c| &c.changes[..]),
        };
        one.run(&mut plan, &mut metrics, &mut acc)?;
        if acc.failure.is_some() {
            break;
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let agg = metrics.aggregate();
    let changes_summary = match (&opts.changes, &acc.outcomes) {
        (Some(file), Some(outcomes)) => {
            std::fs::write(
                out_dir.join("changes.ron"),
                crate::tuning::record(outcomes, plan.period()),
            )
            .map_err(|e| RunError::Io(format!("cannot write changes.ron: {e}")))?;
            Some(crate::record::summary::ChangesSummary {
                applied: outcomes
                    .iter()
                    .filter(|o| matches!(o, crate::tuning::Outcome::Applied(_)))
                    .count(),
                file: file.display().to_string(),
                refused: outcomes
                    .iter()
                    .filter_map(|o| match o {
                        crate::tuning::Outcome::Refused(c, reason) => {
                            Some(format!("tick {}: {reason}", c.tick))
                        }
                        crate::tuning::Outcome::Applied(_) => None,
                    })
                    .collect(),
            })
        }
        _ => None,
    };
    let summary = Summary {
        changes: changes_summary,
        diagram: flat.name.clone(),
        file: opts.file.display().to_string(),
        diagram_sha256: sha256,
        inputs: source.inputs.clone(),
        scenario: scenario.as_ref().map(|s| s.name.clone()),
        io: if scenario.is_some() { "sim" } else { "none" }.into(),
        seed: opts.seed,
        runs,
        ticks: acc.ticks_done,
        period_s: plan.period(),
        duration_s: acc.ticks_done as f64 * plan.period(),
        sets: opts.sets.clone(),
        solver: acc.solver,
        wall_s,
        tick_us: TickTiming {
            mean: acc.tick_ns.mean() / 1e3,
            p50: acc.tick_ns.quantile(0.5) / 1e3,
            p99: acc.tick_ns.quantile(0.99) / 1e3,
            max: acc.tick_ns.max() / 1e3,
        },
        metrics: agg.clone(),
        per_run: (runs > 1).then_some(acc.per_run),
        error: acc.failure.as_ref().map(|f| f.0.clone()),
    };
    summary
        .write(&out_dir.join("summary.json"))
        .map_err(RunError::Io)?;
    let summary_json = serde_json::to_value(&summary).expect("a summary is plain data");
    for (mc, m) in acc.mcaps {
        mc.finish(&summary_json, &m).map_err(RunError::Io)?;
    }
    if let Some((message, kind)) = acc.failure {
        return Err(RunError::NonFinite {
            message,
            kind,
            out_dir,
        });
    }
    let line = one_line(
        &flat.name,
        scenario.as_ref(),
        opts.seed,
        runs,
        ticks,
        plan.period(),
        wall_s,
        &agg,
        &out_dir,
    );
    Ok(RunResult {
        summary,
        out_dir,
        line,
    })
}

/// A run's diagram loaded and checked, with its world, length and metrics, before anything is written.
struct Prepared {
    flat: Flat,
    plan: Plan,
    sha256: String,
    scenario: Option<Scenario>,
    ticks: usize,
    runs: u32,
    metrics: Metrics,
    changes: Option<LoadedChanges>,
}

/// A `--changes` file, checked against the plan, and its fingerprint.
struct LoadedChanges {
    changes: Vec<crate::tuning::Change>,
    input: ctrlgraph_core::files::Input,
}

/// Loads the diagram, adds the `--probe`s, loads the scenario (only for a diagram with an `Io` block) and checks
/// the duration and the memory the metrics of `--runs` need.
fn prepare(opts: &RunOptions) -> Result<Prepared, RunError> {
    let Loaded {
        flat,
        mut plan,
        sha256,
    } = load(&opts.file, &opts.sets, opts.seed).map_err(RunError::Load)?;
    for p in &opts.probes {
        plan.add_probe(p).map_err(|e| {
            load_err(Diagnostic::new(
                Code::UnknownPort,
                format!("--probe {p}: {e}"),
            ))
        })?;
    }
    let scenario: Option<Scenario> = if !plan.io().is_empty() {
        let name = opts
            .scenario
            .as_deref()
            .unwrap_or(scenario::DEFAULT_SCENARIO);
        Some(scenario::load(name, &opts.file).map_err(load_err)?)
    } else {
        if let Some(s) = &opts.scenario {
            return Err(load_err(
                Diagnostic::new(Code::IoBinding, format!("`--scenario {s}`: the diagram has no `Io` block, so there is no world to configure"))
                    .hint("scenarios configure the simulated Bebop bound to a diagram's `Io` block"),
            ));
        }
        None
    };
    let duration = opts
        .duration
        .or(scenario.as_ref().map(|s| s.duration))
        .unwrap_or(10.0);
    let ticks = ticks_of(duration, plan.period())?;
    let runs = opts.runs.max(1);
    let mut metrics =
        Metrics::streaming(&flat.metrics, &plan).map_err(|d| RunError::Load(Diagnostics(d)))?;
    if runs > 1 {
        // S9 averages the per-tick error over the runs before taking MAE and peak: keep that series.
        fits_in_memory(runs, ticks, metrics.series_bytes(ticks), mem_available())
            .map_err(load_err)?;
        metrics = Metrics::new(&flat.metrics, &plan, ticks)
            .map_err(|d| RunError::Load(Diagnostics(d)))?;
    }
    let changes = match &opts.changes {
        Some(path) => {
            let changes = crate::tuning::load(path, &plan).map_err(load_err)?;
            let bytes = std::fs::read(path).map_err(|e| RunError::Io(e.to_string()))?;
            Some(LoadedChanges {
                changes,
                input: ctrlgraph_core::files::Input::of(path, &bytes)
                    .as_role(ctrlgraph_core::files::Role::Changes),
            })
        }
        None => None,
    };
    Ok(Prepared {
        flat,
        plan,
        sha256,
        scenario,
        ticks,
        runs,
        metrics,
        changes,
    })
}

/// The ticks of `duration` seconds at `period`: positive, finite and within [`MAX_TICKS`].
fn ticks_of(duration: f64, period: f64) -> Result<usize, RunError> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(load_err(
            Diagnostic::new(
                Code::BadDuration,
                format!("--duration must be a positive, finite number of seconds, got {duration}"),
            )
            .hint("e.g. --duration 25"),
        ));
    }
    ticks_within_limit("--duration", duration, period).map_err(load_err)
}

/// The ticks of `seconds` (finite, ≥ 0) at `period`, refused (`bad-duration`, naming `flag`) beyond
/// [`MAX_TICKS`]: every command that runs a diagram for a time given on the command line (`run --duration`,
/// `linearize`/`analyze --at`) has the same bound, so none of them runs for ever.
pub fn ticks_within_limit(flag: &str, seconds: f64, period: f64) -> Result<usize, Diagnostic> {
    let ticks_f = (seconds / period).round();
    if ticks_f > MAX_TICKS {
        // 1e300 as `1e300`, not three hundred digits; ordinary times as written (2e7 as 20000000).
        let seconds = if seconds < 1e15 {
            format!("{seconds}")
        } else {
            format!("{seconds:e}")
        };
        return Err(Diagnostic::new(
            Code::BadDuration,
            format!(
                "{flag} {seconds}: {seconds} s at a period of {period} s is {ticks_f:e} ticks, more than the \
                 limit of {MAX_TICKS:e}"
            ),
        )
        .hint(format!("shorten {flag} or lengthen the diagram's period")));
    }
    Ok(ticks_f as usize)
}

/// What the runs of one command gather: MCAP files awaiting the summary, per-run metrics, tick timing, the first
/// failure, and the solver's counters.
struct Runs {
    mcaps: Vec<(McapRecorder, Map<String, Value>)>,
    per_run: Vec<Map<String, Value>>,
    tick_ns: LogHistogram,
    failure: Option<(String, FaultKind)>,
    /// Ticks per run, as written to the summary: the failing run's count when a signal became non-finite.
    ticks_done: usize,
    solver: Option<SolverSummary>,
    /// With `--changes`: what happened to each change in the first run.
    outcomes: Option<Vec<crate::tuning::Outcome>>,
}

/// One seed's run.
struct One<'a> {
    opts: &'a RunOptions,
    flat: &'a Flat,
    scenario: Option<&'a Scenario>,
    source: &'a DiagramSource,
    out_dir: &'a Path,
    seed: u64,
    runs: u32,
    ticks: usize,
    mcap: bool,
    /// Timed parameter changes (none without `--changes`).
    changes: &'a [crate::tuning::Change],
}

impl One<'_> {
    /// Binds the world, opens the recorders, runs the episode and adds its results to `acc`.
    fn run(&self, plan: &mut Plan, metrics: &mut Metrics, acc: &mut Runs) -> Result<(), RunError> {
        let seed = self.seed;
        let mut world: Option<SimBebop> = match self.scenario {
            Some(s) => {
                SimBebop::bind(plan, s, seed).map_err(|d| load_err(locate_io(self.flat, d)))?
            }
            None => None,
        };
        let log_name = if self.runs == 1 {
            "log.csv".to_string()
        } else {
            format!("log-seed{seed}.csv")
        };
        let mut rec = if self.opts.record {
            Some(Recorder::create(&self.out_dir.join(&log_name), plan).map_err(RunError::Io)?)
        } else {
            None
        };
        let mut mc = if self.mcap {
            let name = log_name.replace(".csv", ".mcap");
            Some(
                McapRecorder::create(&self.out_dir.join(name), plan, self.source, false)
                    .map_err(RunError::Io)?,
            )
        } else {
            None
        };
        let mut observer = Record {
            metrics,
            rec: rec.as_mut(),
            mcap: mc.as_mut(),
        };
        let timing = Timing::Ticks(&mut acc.tick_ns);
        let (ran, outcomes) = match (world.as_mut(), self.opts.changes.is_some()) {
            (Some(w), false) => (
                episode::run(plan, w, self.ticks, &mut observer, timing),
                None,
            ),
            (None, false) => (
                episode::run(plan, &mut NoWorld, self.ticks, &mut observer, timing),
                None,
            ),
            (w, true) => {
                let mut none = NoWorld;
                let inner: &mut dyn crate::world::Adapter = match w {
                    Some(w) => w,
                    None => &mut none,
                };
                let mut tuned = crate::tuning::Tuned::new(inner, self.changes);
                let ran = episode::run(plan, &mut tuned, self.ticks, &mut observer, timing);
                (ran, Some(tuned.outcomes))
            }
        };
        if let (Some(mc), Some(outcomes)) = (mc.as_mut(), &outcomes) {
            let events: Vec<crate::record::mcap::ParameterEvent> = outcomes
                .iter()
                .map(|o| {
                    let (c, refused) = match o {
                        crate::tuning::Outcome::Applied(c) => (c, None),
                        crate::tuning::Outcome::Refused(c, r) => (c, Some(r.as_str())),
                    };
                    crate::record::mcap::ParameterEvent {
                        tick: c.tick,
                        name: &c.name,
                        value: &c.value,
                        refused,
                    }
                })
                .collect();
            mc.parameters(&events, plan.period())
                .map_err(RunError::Io)?;
        }
        if let Some(o) = outcomes {
            acc.outcomes.get_or_insert(o);
        }
        match ran.stop {
            None => {}
            Some(Stop::NonFinite { error, .. }) => {
                acc.failure = Some((format!("{error} (seed {seed})"), error.kind));
                acc.ticks_done = ran.ticks;
            }
            Some(Stop::Observer { message, .. }) => return Err(RunError::Io(message)),
        }
        if let Some(r) = rec {
            r.finish().map_err(RunError::Io)?;
        }
        if let (Some(st), Some(method)) = (plan.solver_stats(), plan.solver_method()) {
            let s = acc.solver.get_or_insert_with(|| SolverSummary {
                method: method.into(),
                ..Default::default()
            });
            s.steps += st.steps;
            s.rejected += st.rejected;
            s.evals += st.evals;
            s.events += st.events;
        }
        let mut m = metrics.finish_run();
        if let Some(mc) = mc {
            acc.mcaps.push((mc, m.clone()));
        }
        m.insert("seed".into(), json!(seed));
        acc.per_run.push(m);
        Ok(())
    }
}

/// The memory the system reports available (`MemAvailable` of /proc/meminfo), bytes; `None` where there is no
/// such file (not Linux) or it cannot be read.
pub fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line["MemAvailable:".len()..]
        .trim()
        .strip_suffix("kB")?
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024)
}

/// `--runs N` keeps `need` bytes of per-tick series: refuse before running when that exceeds `avail` (unknown
/// `avail`: go ahead).
fn fits_in_memory(
    runs: u32,
    ticks: usize,
    need: u64,
    avail: Option<u64>,
) -> Result<(), Diagnostic> {
    match avail {
        Some(avail) if need > avail => Err(Diagnostic::new(
            Code::BadDuration,
            format!(
                "--runs {runs} over {ticks:e} ticks keeps each TrackingError's per-tick error to average the runs (docs/model.md S9): {:.1} GB, more than the {:.1} GB available (MemAvailable in /proc/meminfo)",
                need as f64 / 1e9,
                avail as f64 / 1e9
            ),
        )
        .hint("shorten --duration, or run the seeds one at a time (`--runs 1 --seed K`, whose memory does not grow with the duration) and average their summary.json")),
        _ => Ok(()),
    }
}

#[allow(clippy::too_many_arguments)]
fn one_line(
    name: &str,
    scenario: Option<&Scenario>,
    seed: u64,
    runs: u32,
    ticks: usize,
    period: f64,
    wall_s: f64,
    m: &Map<String, Value>,
    out: &Path,
) -> String {
    let mut s = name.to_string();
    if let Some(sc) = scenario {
        if runs > 1 {
            s.push_str(&format!(
                " [{}, seeds {seed}..{}]",
                sc.name,
                seed + u64::from(runs) - 1
            ));
        } else {
            s.push_str(&format!(" [{}, seed {seed}]", sc.name));
        }
    }
    s.push_str(&format!(
        ": {ticks} ticks ({:.2} s simulated) in {wall_s:.3} s",
        ticks as f64 * period
    ));
    let get = |k: &str| m.get(k).and_then(Value::as_f64);
    let mut parts = vec![];
    if let Some(v) = get("mae_m") {
        parts.push(format!("MAE {v:.4} m"));
    }
    if let Some(v) = get("peak_m") {
        parts.push(format!("peak {v:.4} m"));
    }
    if let Some(v) = get("max_abs_cmd") {
        parts.push(format!("max|ν| {v:.3}"));
    }
    for (k, v) in m {
        if !["mae_m", "peak_m", "max_abs_cmd"].contains(&k.as_str()) {
            if let Some(f) = v.as_f64() {
                parts.push(format!("{k} {f:.4}"));
            }
        }
    }
    if !parts.is_empty() {
        s.push_str(&format!(" — {}", parts.join(", ")));
    }
    s.push_str(&format!(" → {}", out.display()));
    s
}

/// The run's observer: metrics of every finite tick, and the CSV row and MCAP messages of every tick (the
/// non-finite one too, so the log shows the bad values).
struct Record<'a> {
    metrics: &'a mut Metrics,
    rec: Option<&'a mut Recorder>,
    mcap: Option<&'a mut McapRecorder>,
}

impl Record<'_> {
    /// This tick's CSV row and MCAP messages, when they are written.
    fn row(&mut self, plan: &Plan) -> Result<(), String> {
        if let Some(r) = self.rec.as_mut() {
            r.row(plan)?;
        }
        match self.mcap.as_mut() {
            Some(m) => m.probes(plan.time(), plan.time(), plan.buffer()),
            None => Ok(()),
        }
    }
}

impl Observer for Record<'_> {
    fn observe(&mut self, _k: usize, plan: &Plan) -> Result<(), String> {
        self.metrics.record(plan);
        self.row(plan)
    }
    fn non_finite(&mut self, _k: usize, plan: &Plan) -> Result<(), String> {
        self.row(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_are_refused_only_when_their_series_exceeds_the_available_memory() {
        assert!(fits_in_memory(2, 1000, 8000, Some(8000)).is_ok());
        assert!(fits_in_memory(2, 1000, 8000, None).is_ok());
        let e = fits_in_memory(3, 100_000_000, 1_600_000_000, Some(1_200_000_000)).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("--runs 3 over 1e8 ticks"), "{text}");
        assert!(
            text.contains("1.6 GB, more than the 1.2 GB available"),
            "{text}"
        );
    }

    #[test]
    fn mem_available_reads_proc_meminfo() {
        if let Ok(text) = std::fs::read_to_string("/proc/meminfo") {
            let kib: u64 = text
                .lines()
                .find_map(|l| l.strip_prefix("MemAvailable:"))
                .and_then(|v| v.split_whitespace().next()?.parse().ok())
                .unwrap();
            // It moves between the two reads; within 1 GiB.
            let got = mem_available().unwrap() as i64;
            assert!(
                (got - (kib * 1024) as i64).abs() < 1 << 30,
                "{got} vs {kib} KiB"
            );
        }
    }
}
