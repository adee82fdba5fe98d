//! Experiments: many simulated runs described in one RON file (diagrams × scenarios × seeds), run in parallel, and
//! aggregated as spec S9 asks. `ctrlgraph reproduce` runs `graphs/experiments/paper.ron` and writes the paper's
//! tables and figures ([`crate::campaign::report`]); `ctrlgraph sweep` ([`crate::campaign::sweep`]) reuses the same job runner.
//!
//! Every job is independent and seeded on its own (the seed goes to the diagram's random blocks and to the
//! simulated world), and results are joined in job order, never in completion order, so the numbers are identical
//! whatever the thread count. Only the measured tick times (Table 7) vary from run to run.

use crate::episode::{self, Stop, Timing};
use crate::record::Metrics;
use crate::scenario::{self, Scenario};
use crate::world::SimBebop;
use ctrlgraph_core::source::SourceFile;
use ctrlgraph_core::{Code, Diagnostic, Diagnostics, Plan, SourceFileExt};
use rayon::prelude::*;
use serde::Deserialize;
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One configuration: a diagram, labelled by its controller and architecture (the tables' columns and rows).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Controller label, e.g. `"RLQR"`.
    pub controller: String,
    /// Architecture label, e.g. `"standalone"`, `"arch1"`, `"arch2"`, `"arch12"`.
    pub arch: String,
    /// Diagram file, relative to the experiment file.
    pub diagram: String,
    /// `--set` overrides for this configuration.
    #[serde(default)]
    pub sets: Vec<String>,
}

/// The smaller campaign `--quick` runs.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quick {
    /// Scenarios (names or paths).
    pub scenarios: Vec<String>,
    /// Number of seeds.
    pub seeds: u32,
}

/// Signals recorded for the figures, in every diagram of the experiment.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trace {
    /// Measured pose [x, y, z, ψ].
    #[serde(default = "default_pose")]
    pub pose: String,
    /// Desired pose [x, y, z, ψ].
    #[serde(default = "default_reference")]
    pub reference: String,
}

fn default_pose() -> String {
    "drone.pose".into()
}
fn default_reference() -> String {
    "traj.qd_exact".into()
}

impl Default for Trace {
    fn default() -> Self {
        Trace {
            pose: default_pose(),
            reference: default_reference(),
        }
    }
}

/// A figure of the report, drawn from the first seed of the first scenario (box plots: every seed).
#[derive(Clone, Debug, Deserialize)]
pub enum Figure {
    /// 3-D trajectories of every controller of one architecture, with the reference (paper Figs 8, 11, 14).
    Trajectory3d {
        /// Architecture label.
        arch: String,
    },
    /// x, y, z, ψ against time (Figs 9, 12, 15).
    Signals {
        /// Architecture label.
        arch: String,
    },
    /// ℓ1 tracking error against time (Figs 10, 13, 16).
    ErrorL1 {
        /// Architecture label.
        arch: String,
    },
    /// Control composition, controller share vs disturbance compensation (Fig 17).
    Composition {
        /// Architecture label.
        arch: String,
    },
    /// Per-run MAE of every configuration (Fig 18).
    MaeBox,
}

/// An experiment file (`graphs/experiments/*.ron`, docs/experiments.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Name, used in the report's title.
    pub name: String,
    /// What the experiment is for.
    #[serde(default)]
    pub description: String,
    /// The configurations.
    pub configs: Vec<Config>,
    /// Scenarios (names or paths); the first one is the main one (figures).
    pub scenarios: Vec<String>,
    /// Number of seeds per configuration and scenario.
    pub seeds: u32,
    /// First seed.
    #[serde(default)]
    pub first_seed: u64,
    /// Architecture that I% is measured against (`I% = 100 (E_ref − E) / E_ref`, spec S9), per controller.
    pub reference: String,
    /// Signals recorded for the figures.
    #[serde(default)]
    pub trace: Trace,
    /// Figures to draw.
    #[serde(default)]
    pub figures: Vec<Figure>,
    /// The paper's printed values to show beside ours (a `PaperValues` file, relative to this one).
    #[serde(default)]
    pub paper: Option<String>,
    /// What `--quick` runs.
    pub quick: Quick,
}

/// An experiment with its paths resolved.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its content.
    pub exp: Experiment,
}

impl Loaded {
    /// A configuration's diagram path.
    pub fn diagram(&self, c: &Config) -> PathBuf {
        self.dir().join(&c.diagram)
    }
    /// The folder of the experiment file.
    pub fn dir(&self) -> PathBuf {
        self.path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default()
    }
}

/// Reads and checks an experiment file: syntax (with line:column), every diagram and scenario exists and loads.
pub fn load(path: &Path) -> Result<Loaded, Diagnostics> {
    let text = ctrlgraph_core::files::read_text(path).map_err(|e| {
        Diagnostics(vec![Diagnostic::new(
            Code::FileUnreadable,
            format!("cannot read experiment `{}`: {e}", path.display()),
        )
        .hint("experiments are .ron files, e.g. graphs/experiments/paper.ron")])
    })?;
    let src = SourceFile::new(path, text);
    let exp: Experiment = ron::Options::default()
        .with_recursion_limit(ctrlgraph_core::diag::MAX_RON_DEPTH)
        .from_str(&src.text)
        .map_err(|e| {
            Diagnostics(vec![
                src.ron_error(&e, "see docs/experiments.md for the experiment fields")
            ])
        })?;
    let loaded = Loaded {
        path: path.to_path_buf(),
        exp,
    };
    let e = &loaded.exp;
    let mut diags = vec![];
    if e.configs.is_empty() {
        diags.push(Diagnostic::new(Code::BadExperiment, "`configs` is empty").at(&src, None));
    }
    if e.scenarios.is_empty() || e.quick.scenarios.is_empty() {
        diags.push(
            Diagnostic::new(
                Code::BadExperiment,
                "`scenarios` and `quick.scenarios` need at least one scenario",
            )
            .at(&src, None),
        );
    }
    if e.seeds == 0 || e.quick.seeds == 0 {
        diags.push(
            Diagnostic::new(
                Code::BadExperiment,
                "`seeds` and `quick.seeds` must be at least 1",
            )
            .at(&src, None),
        );
    }
    if !e.configs.iter().any(|c| c.arch == e.reference) {
        diags.push(
            Diagnostic::new(
                Code::BadExperiment,
                format!(
                    "`reference: \"{}\"` is not the `arch` of any configuration",
                    e.reference
                ),
            )
            .at(&src, None),
        );
    }
    for (i, c) in e.configs.iter().enumerate() {
        if e.configs[..i]
            .iter()
            .any(|d| d.controller == c.controller && d.arch == c.arch)
        {
            diags.push(
                Diagnostic::new(
                    Code::BadExperiment,
                    format!("configuration {} / {} appears twice", c.controller, c.arch),
                )
                .at(&src, None),
            );
        }
        let d = loaded.diagram(c);
        if let Err(ds) = crate::load::load(&d, &c.sets, 0) {
            for mut x in ds.0 {
                x.message = format!("configuration {} / {}: {}", c.controller, c.arch, x.message);
                diags.push(x);
            }
        }
    }
    let first = e
        .configs
        .first()
        .map(|c| loaded.diagram(c))
        .unwrap_or_default();
    for s in e.scenarios.iter().chain(&e.quick.scenarios) {
        if let Err(d) = scenario::load(s, &first) {
            diags.push(d);
        }
    }
    if diags.is_empty() {
        Ok(loaded)
    } else {
        Err(Diagnostics(diags))
    }
}

/// One simulation to make.
#[derive(Clone, Debug)]
pub struct Job {
    /// Index of the configuration.
    pub config: usize,
    /// Index of the scenario (in the list being run).
    pub scenario: usize,
    /// Seed.
    pub seed: u64,
    /// Record the figure signals.
    pub trace: bool,
}

/// Per-tick signals of a traced run.
#[derive(Clone, Debug, Default)]
pub struct TraceData {
    /// Time (s).
    pub t: Vec<f64>,
    /// Measured pose per tick.
    pub pose: Vec<[f64; 4]>,
    /// Desired pose per tick.
    pub reference: Vec<[f64; 4]>,
    /// ℓ1 tracking error per tick (the diagram's first `TrackingError`).
    pub error: Vec<f64>,
}

/// What one job produced.
pub struct JobOut {
    /// The job.
    pub job: Job,
    /// Its own metrics (`mae_m`, `peak_m`, …).
    pub metrics: Map<String, Value>,
    /// The accumulator holding this run, for the S9 average over seeds.
    pub acc: Metrics,
    /// Mean time of the diagram's part of a tick (output + update phases, not the simulated world), µs.
    pub tick_us: f64,
    /// Ticks run.
    pub ticks: usize,
    /// Figure signals, when asked.
    pub trace: Option<TraceData>,
}

/// Runs one job: loads the diagram with the job's seed, binds it to the simulated world of the scenario, ticks it
/// for the scenario's duration.
pub fn run_job(
    diagram: &Path,
    sets: &[String],
    scenario: &Scenario,
    job: &Job,
    trace: &Trace,
) -> Result<JobOut, String> {
    let shown = diagram.display();
    let loaded = crate::load::load(diagram, sets, job.seed).map_err(|d| d.render(false))?;
    let mut plan = loaded.plan;
    let mut world = SimBebop::bind(&plan, scenario, job.seed)
        .map_err(|d| d.to_string())?
        .ok_or_else(|| format!("{shown}: the diagram has no `Io` block for the simulated world"))?;
    let ticks = (scenario.duration / plan.period()).round() as usize;
    let mut metrics = Metrics::new(&loaded.flat.metrics, &plan, ticks)
        .map_err(|d| Diagnostics(d).render(false))?;
    let slots = if job.trace {
        let p = plan
            .probe_slot(&trace.pose)
            .map_err(|e| format!("{shown}: trace pose `{}`: {e}", trace.pose))?;
        let r = plan
            .probe_slot(&trace.reference)
            .map_err(|e| format!("{shown}: trace reference `{}`: {e}", trace.reference))?;
        if p.len != 4 || r.len != 4 {
            return Err(format!(
                "{shown}: the traced pose and reference must have 4 elements (x, y, z, ψ)"
            ));
        }
        Some((p, r))
    } else {
        None
    };
    let mut data = TraceData::default();
    let mut spent = 0.0f64;
    let mut observe = |_k: usize, plan: &Plan| -> Result<(), String> {
        metrics.record(plan);
        if let Some((p, r)) = slots {
            let four = |s: &[f64]| [s[0], s[1], s[2], s[3]];
            data.t.push(plan.time());
            data.pose.push(four(plan.read(p)));
            data.reference.push(four(plan.read(r)));
        }
        Ok(())
    };
    let ran = episode::run(
        &mut plan,
        &mut world,
        ticks,
        &mut observe,
        Timing::Phases(&mut spent),
    );
    match ran.stop {
        Some(Stop::NonFinite { error, .. }) => {
            return Err(format!("{shown} (seed {}): {error}", job.seed))
        }
        // Only `episode::interrupt` (the observer above never fails): the job did not finish.
        Some(Stop::Observer { message, .. }) => return Err(message),
        None => {}
    }
    if job.trace {
        data.error = metrics.error_series(0).to_vec();
    }
    let mut m = metrics.finish_run();
    m.insert("seed".into(), Value::from(job.seed));
    Ok(JobOut {
        job: job.clone(),
        metrics: m,
        acc: metrics,
        tick_us: if ticks == 0 {
            0.0
        } else {
            spent * 1e6 / ticks as f64
        },
        ticks,
        trace: job.trace.then_some(data),
    })
}

/// The campaign to run: which scenarios and how many seeds.
#[derive(Clone, Debug)]
pub struct Campaign {
    /// Scenario names or paths.
    pub scenarios: Vec<String>,
    /// Seeds `first_seed .. first_seed + seeds`.
    pub seeds: u32,
}

/// Every job of a campaign, in the fixed order config → scenario → seed; the first seed of the first scenario is
/// traced.
pub fn jobs(exp: &Experiment, c: &Campaign) -> Vec<Job> {
    let mut v = vec![];
    for config in 0..exp.configs.len() {
        for scenario in 0..c.scenarios.len() {
            for k in 0..c.seeds {
                v.push(Job {
                    config,
                    scenario,
                    seed: exp.first_seed + u64::from(k),
                    trace: scenario == 0 && k == 0,
                });
            }
        }
    }
    v
}

/// Aggregate of one configuration in one scenario over its seeds.
pub struct Cell {
    /// S9 metrics over the seeds (E(i) averaged over runs, then MAE and peak).
    pub metrics: Map<String, Value>,
    /// Each seed's own metrics, in seed order.
    pub per_run: Vec<Map<String, Value>>,
    /// Mean tick time of the diagram over all its runs, µs.
    pub tick_us: f64,
}

/// All results of a campaign.
pub struct Results {
    /// The campaign.
    pub campaign: Campaign,
    /// `cells[config][scenario]`.
    pub cells: Vec<Vec<Cell>>,
    /// Traces of the first seed of the first scenario, per configuration.
    pub traces: Vec<Option<TraceData>>,
    /// Wall time of the whole campaign, s.
    pub wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// Runs a campaign on `threads` worker threads (0: one per core), with a progress bar on stderr.
pub fn run(loaded: &Loaded, campaign: &Campaign, threads: usize) -> Result<Results, String> {
    let exp = &loaded.exp;
    let first = loaded.diagram(&exp.configs[0]);
    let scenarios: Vec<Scenario> = campaign
        .scenarios
        .iter()
        .map(|s| scenario::load(s, &first).map_err(|d| d.to_string()))
        .collect::<Result<_, _>>()?;
    let jobs = jobs(exp, campaign);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    let bar = indicatif::ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} runs, {elapsed} (eta {eta})",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    bar.set_prefix(exp.name.clone());
    let wall = Instant::now();
    let outs: Vec<Result<JobOut, String>> = pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                let c = &exp.configs[j.config];
                let r = run_job(
                    &loaded.diagram(c),
                    &c.sets,
                    &scenarios[j.scenario],
                    j,
                    &exp.trace,
                );
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    let wall_s = wall.elapsed().as_secs_f64();
    let mut outs: Vec<JobOut> = outs.into_iter().collect::<Result<_, _>>()?;
    // `collect` kept the job order; group it config → scenario → seed.
    let mut cells = vec![];
    let mut traces = vec![None; exp.configs.len()];
    let per_cell = campaign.seeds as usize;
    let mut it = outs.drain(..);
    for trace_slot in traces.iter_mut() {
        let mut row = vec![];
        for _ in 0..campaign.scenarios.len() {
            let runs: Vec<JobOut> = it.by_ref().take(per_cell).collect();
            let mut acc = runs[0].acc.empty_like();
            let mut ticks = 0usize;
            let mut spent = 0.0;
            for r in &runs {
                acc.absorb(&r.acc);
                ticks += r.ticks;
                spent += r.tick_us * r.ticks as f64;
            }
            let per_run = runs.iter().map(|r| r.metrics.clone()).collect();
            for r in runs {
                if r.trace.is_some() {
                    *trace_slot = r.trace;
                }
            }
            row.push(Cell {
                metrics: acc.aggregate(),
                per_run,
                tick_us: if ticks == 0 {
                    0.0
                } else {
                    spent / ticks as f64
                },
            });
        }
        cells.push(row);
    }
    Ok(Results {
        campaign: campaign.clone(),
        cells,
        traces,
        wall_s,
        threads: pool.current_num_threads(),
    })
}

/// `I% = 100 (E_ref − E) / E_ref` (spec S9).
pub fn improvement(reference: f64, value: f64) -> f64 {
    100.0 * (reference - value) / reference
}
