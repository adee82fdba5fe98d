//! Parameter sweeps and Monte Carlo campaigns (`ctrlgraph sweep FILE`, `ctrlgraph merge`): one diagram, a grid of
//! `--set`-style parameter values and/or seeded random samples, × scenarios × seeds. Every job has a fixed index;
//! `--shard K/N` runs the jobs whose index is K mod N, so N machines (a Slurm job array, a Kubernetes Indexed Job)
//! each run a deterministic slice, and `merge` joins the slices into exactly the file one machine would have
//! written (docs/scaling.md).

use crate::campaign::experiment::{run_job, Job, Trace};
use crate::scenario::{self, Scenario};
use ctrlgraph_core::source::SourceFile;
use ctrlgraph_core::{Code, Diagnostic, Diagnostics, SourceFileExt};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Most jobs one sweep may have, all shards together (points × scenarios × seeds): every job is listed in memory,
/// in the job fingerprint of sweep.json and as a row of results.csv. Checked by multiplication before anything is
/// expanded; a larger campaign is several sweep files.
pub const MAX_JOBS: usize = 1_000_000;

/// Most worker threads `--threads` may ask for: results do not depend on the count, and far more threads than cores
/// only fail (the OS refuses them) after the earlier ones started.
pub const MAX_THREADS: usize = 1024;

/// How one parameter is drawn in the random part of a sweep.
#[derive(Clone, Debug, Deserialize)]
pub enum Dist {
    /// Uniform on [low, high].
    Uniform(f64, f64),
    /// Log-uniform on [low, high] (both > 0): uniform exponent.
    LogUniform(f64, f64),
    /// One of the listed values, equally likely.
    Choice(Vec<ron::Value>),
}

/// Seeded random samples.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Random {
    /// Number of samples.
    pub samples: u32,
    /// Seed of the sampler (independent of the simulation seeds).
    pub seed: u64,
    /// Parameter → distribution.
    pub params: BTreeMap<String, Dist>,
}

/// A sweep file (docs/scaling.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// Name.
    pub name: String,
    /// Diagram file, relative to the sweep file.
    pub diagram: String,
    /// Scenarios (names or paths).
    pub scenarios: Vec<String>,
    /// Seeds per point and scenario.
    #[serde(default = "one")]
    pub seeds: u32,
    /// First seed.
    #[serde(default)]
    pub first_seed: u64,
    /// Parameter (`id.param` or a constant) → values; every combination is a point.
    #[serde(default)]
    pub grid: BTreeMap<String, Vec<ron::Value>>,
    /// Random samples, combined with every grid point.
    #[serde(default)]
    pub random: Option<Random>,
    /// `--set` overrides applied to every job.
    #[serde(default)]
    pub sets: Vec<String>,
}

fn one() -> u32 {
    1
}

/// A deterministic slice: jobs with `index % n == k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This slice, 0-based.
    pub k: usize,
    /// Number of slices.
    pub n: usize,
}

impl Shard {
    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || {
            format!("--shard `{s}`: expected K/N with 0 ≤ K < N, e.g. --shard 0/4 (Slurm: --shard $SLURM_ARRAY_TASK_ID/N)")
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || k >= n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// A sweep file read and expanded.
pub struct Plan {
    /// The file.
    pub path: PathBuf,
    /// Its content.
    pub sweep: Sweep,
    /// Parameter names, in column order.
    pub params: Vec<String>,
    /// Every point: one RON value text per parameter.
    pub points: Vec<Vec<String>>,
}

impl Plan {
    /// Number of jobs: points × scenarios × seeds.
    pub fn jobs(&self) -> usize {
        self.points.len() * self.sweep.scenarios.len() * self.sweep.seeds as usize
    }
    /// Job `j` → (point, scenario, seed), point-major.
    pub fn job(&self, j: usize) -> (usize, usize, u64) {
        let per_point = self.sweep.scenarios.len() * self.sweep.seeds as usize;
        let (p, r) = (j / per_point, j % per_point);
        let (s, k) = (r / self.sweep.seeds as usize, r % self.sweep.seeds as usize);
        (p, s, self.sweep.first_seed + k as u64)
    }
    fn diagram(&self) -> PathBuf {
        self.path
            .parent()
            .unwrap_or(Path::new(""))
            .join(&self.sweep.diagram)
    }
}

fn value_text(v: &ron::Value) -> Result<String, String> {
    ron::to_string(v).map_err(|e| format!("cannot write the value back as RON: {e}"))
}

/// Reads a sweep file, checks it, and expands its points.
pub fn load(path: &Path) -> Result<Plan, Diagnostics> {
    let one = |d: Diagnostic| Diagnostics(vec![d]);
    let text = ctrlgraph_core::files::read_text(path).map_err(|e| {
        one(Diagnostic::new(
            Code::FileUnreadable,
            format!("cannot read sweep `{}`: {e}", path.display()),
        )
        .hint("sweeps are .ron files, e.g. graphs/experiments/rlqr_mu_sweep.ron"))
    })?;
    let src = SourceFile::new(path, text);
    let sweep: Sweep = ron::Options::default()
        .with_recursion_limit(ctrlgraph_core::diag::MAX_RON_DEPTH)
        .from_str(&src.text)
        .map_err(|e| one(src.ron_error(&e, "see docs/scaling.md for the sweep fields")))?;
    let bad = |m: String| one(Diagnostic::new(Code::BadSweep, m).at(&src, None));
    if sweep.scenarios.is_empty() || sweep.seeds == 0 {
        return Err(bad(
            "a sweep needs at least one scenario and one seed".into()
        ));
    }
    // Everything that can be checked without expanding the points is checked first: the values, the ranges, the
    // seeds, the first point against the diagram, and the number of jobs.
    let mut grid: Vec<(String, Vec<String>)> = Vec::with_capacity(sweep.grid.len());
    for (k, vals) in &sweep.grid {
        if vals.is_empty() {
            return Err(bad(format!("grid parameter `{k}` has no values")));
        }
        let texts: Vec<String> = vals
            .iter()
            .map(value_text)
            .collect::<Result<_, _>>()
            .map_err(bad)?;
        grid.push((k.clone(), texts));
    }
    if let Some(r) = &sweep.random {
        if r.samples == 0 {
            return Err(bad("`random.samples` is 0".into()));
        }
        for (k, d) in &r.params {
            if sweep.grid.contains_key(k) {
                return Err(bad(format!(
                    "`{k}` is both in `grid` and in `random.params`"
                )));
            }
            check_dist(k, d).map_err(bad)?;
        }
    }
    if sweep
        .first_seed
        .checked_add(u64::from(sweep.seeds) - 1)
        .is_none()
    {
        return Err(one(Diagnostic::new(
            Code::BadSweep,
            format!(
                "`first_seed: {}` with `seeds: {}` goes past the largest seed ({})",
                sweep.first_seed,
                sweep.seeds,
                u64::MAX
            ),
        )
        .hint("lower `first_seed` so that first_seed + seeds − 1 fits in 64 bits")
        .at(&src, None)));
    }
    let mut params: Vec<String> = grid.iter().map(|(k, _)| k.clone()).collect();
    if let Some(r) = &sweep.random {
        params.extend(r.params.keys().cloned());
    }
    // The first point (every grid parameter's first value, the first random sample): a parameter the diagram lacks
    // is found here, before anything is expanded.
    let mut rng = sweep
        .random
        .as_ref()
        .map(|r| ChaCha8Rng::seed_from_u64(r.seed));
    let first_sample = match (&sweep.random, &mut rng) {
        (Some(r), Some(rng)) => draw(r, &mut rng.clone()).map_err(bad)?,
        _ => vec![],
    };
    let mut first: Vec<String> = grid.iter().map(|(_, v)| v[0].clone()).collect();
    first.extend(first_sample);
    let mut plan = Plan {
        path: path.to_path_buf(),
        sweep,
        params,
        points: vec![first],
    };
    // The diagram must load with the first point's values, and every scenario must exist.
    let d = plan.diagram();
    crate::load::load(&d, &plan.sets_of(0), 0)?;
    for s in &plan.sweep.scenarios {
        scenario::load(s, &d).map_err(one)?;
    }
    check_job_count(&plan.sweep, &grid).map_err(|m| {
        one(Diagnostic::new(Code::BadSweep, m)
            .hint(
                "split it into several sweep files, or give fewer grid values, samples or seeds (each shard of a \
                 sweep lists all of its jobs)",
            )
            .at(&src, None))
    })?;
    // Now bounded: expand the grid and draw the samples.
    let mut points: Vec<Vec<String>> = vec![vec![]];
    for (_, texts) in &grid {
        points = points
            .into_iter()
            .flat_map(|p| {
                texts.iter().map(move |t| {
                    let mut q = p.clone();
                    q.push(t.clone());
                    q
                })
            })
            .collect();
    }
    if let (Some(r), Some(rng)) = (&plan.sweep.random, &mut rng) {
        let samples: Vec<Vec<String>> = (0..r.samples)
            .map(|_| draw(r, rng))
            .collect::<Result<_, _>>()
            .map_err(bad)?;
        points = points
            .into_iter()
            .flat_map(|p| {
                samples.iter().map(move |s| {
                    let mut q = p.clone();
                    q.extend(s.iter().cloned());
                    q
                })
            })
            .collect();
    }
    plan.points = points;
    Ok(plan)
}

/// A distribution the sampler can draw from: finite bounds, low ≤ high, a width that is a number too (rand's
/// float ranges panic otherwise), and for `LogUniform` a positive low.
fn check_dist(k: &str, d: &Dist) -> Result<(), String> {
    match d {
        Dist::Uniform(a, b) | Dist::LogUniform(a, b) if !(a.is_finite() && b.is_finite()) => {
            Err(format!(
                "random parameter `{k}`: {d:?}: the bounds must be finite numbers with {}low ≤ high",
                if matches!(d, Dist::LogUniform(..)) {
                    "0 < "
                } else {
                    ""
                }
            ))
        }
        Dist::Uniform(a, b) if a <= b && !(b - a).is_finite() => Err(format!(
            "random parameter `{k}`: {d:?}: high − low is larger than the largest number; narrow the range"
        )),
        Dist::Uniform(a, b) if a <= b => Ok(()),
        Dist::LogUniform(a, b) if *a > 0.0 && a <= b => Ok(()),
        Dist::Choice(v) if !v.is_empty() => Ok(()),
        _ => Err(format!(
            "random parameter `{k}`: empty or reversed range {d:?}"
        )),
    }
}

/// One random sample: a value text per parameter of `r`, in key order (checked by [`check_dist`] first).
fn draw(r: &Random, rng: &mut ChaCha8Rng) -> Result<Vec<String>, String> {
    let mut s = Vec::with_capacity(r.params.len());
    for (k, d) in &r.params {
        check_dist(k, d)?;
        s.push(match d {
            Dist::Uniform(a, b) => format!("{:?}", rng.random_range(*a..=*b)),
            Dist::LogUniform(a, b) => format!("{:?}", rng.random_range(a.ln()..=b.ln()).exp()),
            Dist::Choice(v) => value_text(&v[rng.random_range(0..v.len())])?,
        });
    }
    Ok(s)
}

/// The number of jobs by checked multiplication, without expanding anything: an error above [`MAX_JOBS`], naming
/// the factors.
fn check_job_count(sweep: &Sweep, grid: &[(String, Vec<String>)]) -> Result<usize, String> {
    let plural = |n: usize, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
    let mut factors: Vec<(usize, String)> = vec![];
    if !grid.is_empty() {
        let sizes: Vec<String> = grid.iter().map(|(_, v)| v.len().to_string()).collect();
        let n = grid
            .iter()
            .try_fold(1usize, |acc, (_, v)| acc.checked_mul(v.len()));
        factors.push((
            n.unwrap_or(usize::MAX),
            format!("{} grid points", sizes.join(" × ")),
        ));
    }
    if let Some(r) = &sweep.random {
        factors.push((
            r.samples as usize,
            plural(r.samples as usize, "random sample"),
        ));
    }
    factors.push((
        sweep.scenarios.len(),
        plural(sweep.scenarios.len(), "scenario"),
    ));
    factors.push((sweep.seeds as usize, plural(sweep.seeds as usize, "seed")));
    let total = factors
        .iter()
        .try_fold(1usize, |acc, (n, _)| acc.checked_mul(*n));
    match total {
        Some(t) if t <= MAX_JOBS => Ok(t),
        _ => {
            let names: Vec<&str> = factors.iter().map(|(_, s)| s.as_str()).collect();
            Err(format!(
                "the sweep has {}: more than the limit of {MAX_JOBS} jobs per sweep ({} jobs)",
                names.join(" × "),
                total.map_or("more than 2⁶⁴".to_string(), |t| t.to_string())
            ))
        }
    }
}

impl Plan {
    /// The `--set` strings of point `p` (the sweep's own `sets` first).
    pub fn sets_of(&self, p: usize) -> Vec<String> {
        let mut v = self.sweep.sets.clone();
        for (k, t) in self.params.iter().zip(&self.points[p]) {
            v.push(format!("{k}={t}"));
        }
        v
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Runs the jobs of `shard` (all when `None`) on `threads` threads and writes `out/results.csv` and
/// `out/sweep.json`. Returns the number of jobs run.
pub fn run(plan: &Plan, shard: Option<Shard>, threads: usize, out: &Path) -> Result<usize, String> {
    if threads > MAX_THREADS {
        return Err(format!(
            "--threads {threads}: at most {MAX_THREADS} worker threads (0: one per core; results do not depend on it)"
        ));
    }
    // One writer per folder, as for `run`: a second sweep into it fails now instead of replacing this one's results.
    let _lock = lock(out)?;
    let d = plan.diagram();
    let scenarios: Vec<Scenario> = plan
        .sweep
        .scenarios
        .iter()
        .map(|s| scenario::load(s, &d).map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let mine: Vec<usize> = (0..plan.jobs())
        .filter(|j| shard.is_none_or(|s| j % s.n == s.k))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    let bar = indicatif::ProgressBar::new(mine.len() as u64);
    if let Ok(st) = indicatif::ProgressStyle::with_template(
        "{prefix} [{bar:40}] {pos}/{len} jobs, {elapsed} (eta {eta})",
    ) {
        bar.set_style(st.progress_chars("=> "));
    }
    bar.set_prefix(plan.sweep.name.clone());
    let trace = Trace::default();
    let rows: Vec<Result<Row, String>> = pool.install(|| {
        mine.par_iter()
            .map(|&j| {
                let (p, s, seed) = plan.job(j);
                let job = Job {
                    config: p,
                    scenario: s,
                    seed,
                    trace: false,
                };
                let r = run_job(&d, &plan.sets_of(p), &scenarios[s], &job, &trace)
                    .map(|o| (j, o.metrics))
                    .map_err(|e| format!("job {j} ({}): {e}", plan.sets_of(p).join(" ")));
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    let rows: Vec<Row> = rows.into_iter().collect::<Result<_, _>>()?;
    // Metric columns from the diagram's declarations: the same in every shard.
    let probe = crate::load::load(&d, &plan.sets_of(0), 0).map_err(|e| e.render(false))?;
    let metric_names = metric_columns(&probe)?;
    let mut text = header(plan, &metric_names);
    for (j, m) in &rows {
        let (p, s, seed) = plan.job(*j);
        let _ = write!(text, "{j},{},{seed}", csv_field(&plan.sweep.scenarios[s]));
        for v in &plan.points[p] {
            let _ = write!(text, ",{}", csv_field(v));
        }
        for k in &metric_names {
            let v = m.get(k).and_then(serde_json::Value::as_f64);
            let _ = write!(text, ",{}", v.map_or(String::new(), |v| format!("{v:?}")));
        }
        text.push('\n');
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    // sweep.json goes first and comes back last: a shard killed while writing results.csv (over an earlier run's
    // folder too) has no sweep.json, which `merge` refuses, naming the folder.
    match std::fs::remove_file(out.join("sweep.json")) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(format!(
                "cannot replace {}: {e}",
                out.join("sweep.json").display()
            ))
        }
        _ => {}
    }
    crate::record::write_fresh(&out.join("results.csv"), text.as_bytes())?;
    let sweep_text = std::fs::read(&plan.path)
        .map_err(|e| format!("cannot read {}: {e}", plan.path.display()))?;
    SweepMeta {
        sweep: plan.sweep.name.clone(),
        file: plan.path.display().to_string(),
        jobs: plan.jobs(),
        shard: shard.map(|s| format!("{}/{}", s.k, s.n)),
        sweep_sha256: crate::campaign::dataset::hex_sha256(&sweep_text),
        diagram_sha256: probe.sha256.clone(),
        inputs: probe
            .inputs()
            .iter()
            .cloned()
            .chain(scenarios.iter().filter_map(|s| s.source.clone()))
            .collect(),
        jobs_sha256: jobs_fingerprint(plan),
    }
    .write(out)?;
    Ok(rows.len())
}

/// How two shards' input files differ, naming the first file that does: its content, or one shard reading it and
/// the other not. `None` when they read the same.
fn inputs_differ(
    first: &[ctrlgraph_core::files::Input],
    other: &[ctrlgraph_core::files::Input],
) -> Option<String> {
    for a in other {
        match first.iter().find(|b| b.path == a.path) {
            Some(b) if b.sha256 != a.sha256 => {
                return Some(format!(
                    "`{}` differs (SHA-256 {} here, {} in the first shard: edited between shards)",
                    a.path,
                    &a.sha256[..12.min(a.sha256.len())],
                    &b.sha256[..12.min(b.sha256.len())]
                ))
            }
            None => return Some(format!("it read `{}`, the first shard did not", a.path)),
            _ => {}
        }
    }
    first
        .iter()
        .find(|b| !other.iter().any(|a| a.path == b.path))
        .map(|b| format!("the first shard read `{}`, this one did not", b.path))
}

/// `sweep.json` beside a shard's (or a whole sweep's) results.csv: which sweep, how many jobs in all, which shard.
/// Fields in alphabetical order, as serde_json writes a map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepMeta {
    /// The sweep file as given.
    pub file: String,
    /// Every file the jobs read (the diagram and what its blocks read, the scenarios), fingerprinted: `merge`
    /// refuses shards that read different content, naming the file.
    #[serde(default)]
    pub inputs: Vec<ctrlgraph_core::files::Input>,
    /// Jobs of the whole sweep (all shards).
    pub jobs: usize,
    /// `K/N` for a shard; `null` for a whole or merged sweep.
    pub shard: Option<String>,
    /// The sweep's name.
    pub sweep: String,
    /// SHA-256 of the diagram's files (as in a run's summary.json).
    #[serde(default)]
    pub diagram_sha256: String,
    /// SHA-256 of the whole job list (index, parameter values, scenario, seed of every job of every shard).
    #[serde(default)]
    pub jobs_sha256: String,
    /// SHA-256 of the sweep file.
    #[serde(default)]
    pub sweep_sha256: String,
}

/// The job list as one hash: shards agree on it exactly when they split the same jobs.
fn jobs_fingerprint(plan: &Plan) -> String {
    let mut text = String::new();
    for j in 0..plan.jobs() {
        let (p, sc, seed) = plan.job(j);
        let _ = writeln!(
            text,
            "{j}\t{}\t{}\t{seed}",
            plan.sets_of(p).join(" "),
            plan.sweep.scenarios[sc]
        );
    }
    crate::campaign::dataset::hex_sha256(text.as_bytes())
}

impl SweepMeta {
    /// Reads `dir/sweep.json`.
    pub fn read(dir: &Path) -> Result<SweepMeta, String> {
        std::fs::read_to_string(dir.join("sweep.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| {
                format!(
                    "{}: no readable sweep.json (is it a `ctrlgraph sweep` output folder?)",
                    dir.display()
                )
            })
    }

    fn write(&self, dir: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).expect("plain data") + "\n";
        crate::record::write_fresh(&dir.join("sweep.json"), text.as_bytes())
    }
}

/// Takes `out`'s output lock (record::lock), the message without its own `error: ` (the command adds one).
fn lock(out: &Path) -> Result<crate::record::lock::OutLock, String> {
    crate::record::lock::lock_out_dir(out)
        .map_err(|e| e.strip_prefix("error: ").map(str::to_string).unwrap_or(e))
}

/// Fields of one CSV line as [`csv_field`] writes them (a quoted field may hold commas and doubled quotes).
fn csv_fields(line: &str) -> usize {
    let (mut n, mut quoted) = (1, false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => n += 1,
            _ => {}
        }
    }
    n
}

/// A field of a file as an error quotes it: at most 20 characters, control characters escaped.
fn shown(s: &str) -> String {
    let mut t: String = s
        .chars()
        .take(20)
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect();
    if s.chars().count() > 20 {
        t.push('…');
    }
    t
}

/// A finished job: its index and metrics.
type Row = (usize, serde_json::Map<String, serde_json::Value>);

fn metric_columns(l: &crate::load::Loaded) -> Result<Vec<String>, String> {
    let m = crate::record::metrics::Metrics::new(&l.flat.metrics, &l.plan, 0)
        .map_err(|d| Diagnostics(d).render(false))?;
    let mut acc = m;
    let keys: Vec<String> = acc.finish_run().keys().cloned().collect();
    Ok(keys)
}

fn header(plan: &Plan, metrics: &[String]) -> String {
    let mut h = String::from("job,scenario,seed");
    for p in &plan.params {
        let _ = write!(h, ",{}", csv_field(p));
    }
    for m in metrics {
        let _ = write!(h, ",{m}");
    }
    h.push('\n');
    h
}

/// `ctrlgraph merge OUT SHARD_DIR…`: joins shard outputs into `OUT/results.csv` in job order, checking that they
/// come from the same sweep, share one header, and together hold every job exactly once.
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<usize, String> {
    // Writing into an input would replace the shard while it is read (and lose it if the merge fails).
    if let Ok(o) = std::fs::canonicalize(out) {
        if let Some(s) = shards
            .iter()
            .find(|s| std::fs::canonicalize(s).is_ok_and(|c| c == o))
        {
            return Err(format!(
                "--out {}: is also one of the shards merged ({}): the merge would overwrite its input\n  hint: give \
                 `--out` a folder of its own, e.g. --out {}-merged",
                out.display(),
                s.display(),
                s.display()
            ));
        }
    }
    let _lock = lock(out)?;
    let mut header: Option<String> = None;
    let mut meta: Option<SweepMeta> = None;
    // Job index → (row, index in `shards` of the folder it came from).
    let mut rows: BTreeMap<usize, (String, usize)> = BTreeMap::new();
    // Each folder's shard count N (`None`: a whole or merged sweep).
    let mut shard_counts: Vec<Option<usize>> = Vec::new();
    for (d, dir) in shards.iter().enumerate() {
        let f = dir.join("results.csv");
        let text =
            std::fs::read_to_string(&f).map_err(|e| format!("cannot read {}: {e}", f.display()))?;
        let m = SweepMeta::read(dir)?;
        let jobs = m.jobs;
        if jobs > MAX_JOBS {
            return Err(format!(
                "{}: claims {jobs} jobs, more than a sweep may have ({MAX_JOBS}): not a file `ctrlgraph sweep` wrote; \
                 re-run that shard",
                dir.join("sweep.json").display()
            ));
        }
        let shard = m.shard.as_deref().and_then(|s| Shard::parse(s).ok());
        shard_counts.push(shard.map(|s| s.n));
        if !text.is_empty() && !text.ends_with('\n') {
            return Err(format!(
                "{}: the last row is cut short (killed while writing?): re-run that shard",
                f.display()
            ));
        }
        let mut lines = text.lines();
        let h = lines
            .next()
            .ok_or_else(|| format!("{}: empty", f.display()))?;
        match &header {
            None => header = Some(h.to_string()),
            Some(x) if x != h => {
                return Err(format!(
                    "{}: its header differs from the first shard's: not the same sweep",
                    f.display()
                ))
            }
            _ => {}
        }
        if let Some(x) = &meta {
            if let Some(why) = inputs_differ(&x.inputs, &m.inputs) {
                return Err(format!(
                    "{}: not a shard of the same sweep as {}: {why}; re-run it from the same files",
                    dir.display(),
                    shards[0].display()
                ));
            }
        }
        match &meta {
            None => meta = Some(m),
            Some(x)
                if x.sweep_sha256 != m.sweep_sha256
                    || x.diagram_sha256 != m.diagram_sha256
                    || x.jobs_sha256 != m.jobs_sha256 =>
            {
                let what = if x.sweep_sha256 != m.sweep_sha256 {
                    "the sweep file differs (another file, or it was edited between shards)"
                } else if x.diagram_sha256 != m.diagram_sha256 {
                    "the diagram differs (edited between shards)"
                } else {
                    "the job list differs"
                };
                return Err(format!(
                    "{}: not a shard of the same sweep as {}: {what}; re-run it from the same files",
                    dir.display(),
                    shards[0].display()
                ));
            }
            Some(x) if x.sweep != m.sweep || x.jobs != m.jobs => {
                return Err(format!(
                    "{}: sweep \"{}\" with {} jobs, the first shard is \"{}\" with {}",
                    dir.display(),
                    m.sweep,
                    m.jobs,
                    x.sweep,
                    x.jobs
                ))
            }
            _ => {}
        }
        let width = csv_fields(h);
        for (i, l) in lines.enumerate().filter(|(_, l)| !l.is_empty()) {
            // Rows are copied as they are, so each is checked as `sweep` writes it: a plain job index, the header's
            // field count.
            let at = format!("{}:{}", f.display(), i + 2);
            let first = l.split(',').next().unwrap_or("");
            let plain = !first.is_empty()
                && first.bytes().all(|b| b.is_ascii_digit())
                && (first == "0" || !first.starts_with('0'));
            let j: usize = first.parse().ok().filter(|_| plain).ok_or_else(|| {
                format!(
                    "{at}: the job index `{}` is not a plain number (digits, no sign or leading zero): not a row \
                     `ctrlgraph sweep` wrote; re-run that shard",
                    shown(first)
                )
            })?;
            let n = csv_fields(l);
            if n != width {
                return Err(format!(
                    "{at}: {n} fields, the header has {width}: not a row `ctrlgraph sweep` wrote; re-run that shard"
                ));
            }
            if j >= jobs {
                return Err(format!(
                    "{}: job {j} is out of range: the sweep has {jobs} jobs (0..{jobs})",
                    f.display()
                ));
            }
            if let Some(s) = shard.filter(|s| j % s.n != s.k) {
                return Err(format!(
                    "{}: job {j} is not one of shard {}/{}'s jobs",
                    f.display(),
                    s.k,
                    s.n
                ));
            }
            if let Some((_, first)) = rows.insert(j, (l.to_string(), d)) {
                return Err(format!(
                    "job {j} appears in two shard folders, {} and {}: the same shard given twice \
                     (a re-run copied beside the first?); give one of them",
                    shards[first].display(),
                    dir.display()
                ));
            }
        }
    }
    let (header, mut meta) = match (header, meta) {
        (Some(h), Some(m)) => (h, m),
        _ => return Err("no shard folders given".into()),
    };
    let total = meta.jobs;
    let missing: Vec<usize> = (0..total).filter(|j| !rows.contains_key(j)).collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(10).map(usize::to_string).collect();
        // When every folder given is a shard of one N, the missing jobs name the shards to re-run.
        let n_shards = match shard_counts.split_first() {
            Some((first, rest)) if rest.iter().all(|n| n == first) => *first,
            _ => None,
        };
        let which = match n_shards {
            Some(n) if n > 0 => {
                let mut ks: Vec<usize> = missing.iter().map(|j| j % n).collect();
                ks.sort_unstable();
                ks.dedup();
                let named: Vec<String> = ks.iter().map(|k| format!("{k}/{n}")).collect();
                format!(
                    ": shard{} {} did not finish or was not given (re-run it with --shard K/N; \
                     a Slurm array task: sbatch --array=K)",
                    if named.len() > 1 { "s" } else { "" },
                    named.join(", ")
                )
            }
            _ => ": a shard did not finish or was not given".to_string(),
        };
        return Err(format!(
            "{} of {total} jobs missing (e.g. {}){which}",
            missing.len(),
            shown.join(", ")
        ));
    }
    let mut text = header + "\n";
    for (l, _) in rows.values() {
        text.push_str(l);
        text.push('\n');
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    crate::record::write_fresh(&out.join("results.csv"), text.as_bytes())?;
    meta.shard = None;
    meta.write(out)?;
    Ok(total)
}
