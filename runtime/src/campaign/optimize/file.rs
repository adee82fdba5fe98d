//! The optimisation file (`ctrlgraph optimize FILE`, docs/optimize.md): its fields, and [`load`], which reads it
//! and checks everything that can be checked before the first evaluation: bounds, seeds, budget, metric names,
//! every parameter against the diagram. Errors are located at the offending key or field (file:line:col), and
//! nothing is written before they pass.

use crate::scenario::{self, Scenario};
use ctrlgraph_core::source::{Locations, SourceFile, Span};
use ctrlgraph_core::{Code, Diagnostic, Diagnostics, SourceFileExt};
use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The code of every problem of an optimisation file itself (a parameter the diagram lacks keeps the loader's
/// `unknown-param` / `bad-set`).
pub const CODE: Code = Code::BadOptimize;

/// Most CMA-ES candidates per generation: a generation is asked for, and held, at once.
pub const MAX_POPULATION: usize = 100_000;

/// A parameter's search interval: `(lower, upper)` or `(lower, upper, Log)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Searched on a log scale (uniform in ln x).
    pub log: bool,
}

#[derive(Deserialize)]
enum Scale {
    Linear,
    Log,
}

impl<'de> Deserialize<'de> for Bounds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Bounds, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Bounds;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("bounds `(lower, upper)` or `(lower, upper, Log)`")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> Result<Bounds, A::Error> {
                let lower = s
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let upper = s
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(1, &self))?;
                let log = matches!(s.next_element::<Scale>()?, Some(Scale::Log));
                if s.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(Bounds { lower, upper, log })
            }
        }
        d.deserialize_tuple(3, V)
    }
}

impl Bounds {
    /// The value at normalised coordinate `u` ∈ [0, 1].
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            (self.lower.ln() + u * (self.upper.ln() - self.lower.ln())).exp()
        } else {
            self.lower + u * (self.upper - self.lower)
        }
    }
    /// The normalised coordinate of `x` (inverse of [`Bounds::value`]).
    pub fn unit(&self, x: f64) -> f64 {
        if self.log {
            (x.ln() - self.lower.ln()) / (self.upper.ln() - self.lower.ln())
        } else {
            (x - self.lower) / (self.upper - self.lower)
        }
    }
    /// Why these bounds cannot be searched, if they cannot.
    fn problem(&self) -> Option<String> {
        let (lo, hi) = (self.lower, self.upper);
        if !(lo.is_finite() && hi.is_finite()) {
            Some(format!("bounds ({lo}, {hi}) are not finite numbers"))
        } else if lo == hi {
            Some(format!(
                "bounds ({lo}, {hi}) are empty: lower = upper (to fix a value, put it in `sets`)"
            ))
        } else if lo > hi {
            Some(format!("bounds ({lo}, {hi}) are inverted: lower > upper"))
        } else if !(hi - lo).is_finite() {
            Some(format!(
                "bounds ({lo}, {hi}): upper − lower is larger than the largest number"
            ))
        } else if self.log && lo <= 0.0 {
            Some(format!(
                "bounds ({lo}, {hi}, Log): a log scale needs 0 < lower"
            ))
        } else {
            None
        }
    }
}

/// What is minimised: a metric of the run's summary.json, or a weighted sum of metrics.
#[derive(Clone, Debug, Deserialize)]
pub enum Objective {
    /// One metric, e.g. `Metric("mae_m")`.
    Metric(String),
    /// Σ weight × metric, e.g. `Weighted({"mae_m": 1.0, "max_abs_cmd": 0.01})`.
    Weighted(BTreeMap<String, f64>),
}

impl Objective {
    /// (metric, weight) pairs.
    pub fn terms(&self) -> Vec<(String, f64)> {
        match self {
            Objective::Metric(m) => vec![(m.clone(), 1.0)],
            Objective::Weighted(w) => w.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        }
    }
}

/// The search algorithm.
#[derive(Clone, Debug, Deserialize)]
pub enum Algorithm {
    /// Nelder–Mead simplex; `step`: the first simplex's edge in unit-box units.
    NelderMead {
        #[serde(default = "default_step")]
        step: f64,
    },
    /// CMA-ES; `sigma`: the first step size in unit-box units; `population`: candidates per generation
    /// (default 4 + ⌊3 ln n⌋).
    CmaEs {
        #[serde(default = "default_sigma")]
        sigma: f64,
        #[serde(default)]
        population: Option<usize>,
    },
}

fn default_step() -> f64 {
    0.2
}
fn default_sigma() -> f64 {
    0.3
}
fn default_penalty() -> f64 {
    100.0
}

/// An optimisation file (docs/optimize.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(rename = "Optimize")]
pub struct OptFile {
    /// Name.
    pub name: String,
    /// Diagram file, relative to this file.
    pub diagram: String,
    /// Scenarios (names or paths) for a diagram with an `Io` block; none for a diagram without a world.
    #[serde(default)]
    pub scenarios: Vec<String>,
    /// Run length in seconds (default: the scenario's; 10 s without a world).
    #[serde(default)]
    pub duration: Option<f64>,
    /// Seeds the search evaluates every candidate on.
    pub seeds: Vec<u64>,
    /// Seeds the best candidate is re-evaluated on at the end, never seen by the search.
    pub held_out_seeds: Vec<u64>,
    /// Parameter (a `--set` target) → bounds.
    pub params: BTreeMap<String, Bounds>,
    /// Starting values (default: the middle of each interval, in its scale).
    #[serde(default)]
    pub start: BTreeMap<String, f64>,
    /// What is minimised, averaged over scenarios × seeds.
    pub objective: Objective,
    /// Constraints `"metric <= bound"` / `"metric >= bound"`, on each run's metric.
    #[serde(default)]
    pub constraints: Vec<String>,
    /// Penalty per unit of constraint violation added to the objective.
    #[serde(default = "default_penalty")]
    pub penalty: f64,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Most evaluations (candidates; each runs scenarios × seeds simulations).
    pub max_evaluations: u32,
    /// Most wall time, seconds (checked between batches).
    #[serde(default)]
    pub max_wall_s: Option<f64>,
    /// Seed of the optimiser's own random stream (CMA-ES samples).
    #[serde(default)]
    pub seed: u64,
    /// `--set` overrides applied to every run.
    #[serde(default)]
    pub sets: Vec<String>,
}

/// A constraint on a metric of every run.
#[derive(Clone, Debug, PartialEq)]
pub struct Constraint {
    /// The metric.
    pub metric: String,
    /// `true`: metric ≤ bound; `false`: metric ≥ bound.
    pub at_most: bool,
    /// The bound.
    pub bound: f64,
}

impl Constraint {
    /// Parses `"max_abs_cmd <= 1"` (also `≤`, `>=`, `≥`).
    pub fn parse(s: &str) -> Result<Constraint, String> {
        let ops = [("<=", true), ("≤", true), (">=", false), ("≥", false)];
        let (i, op, at_most) = ops
            .iter()
            .find_map(|(op, le)| s.find(op).map(|i| (i, *op, *le)))
            .ok_or_else(|| {
                format!("constraint `{s}`: expected `metric <= bound` or `metric >= bound`")
            })?;
        let metric = s[..i].trim().to_string();
        let bound: f64 = s[i + op.len()..].trim().parse().map_err(|_| {
            format!(
                "constraint `{s}`: the bound `{}` is not a number",
                s[i + op.len()..].trim()
            )
        })?;
        if metric.is_empty() || !bound.is_finite() {
            return Err(format!(
                "constraint `{s}`: expected `metric <= bound` with a finite bound"
            ));
        }
        Ok(Constraint {
            metric,
            at_most,
            bound,
        })
    }
    /// How far `v` is on the wrong side of the bound (0 when satisfied; ∞ for a non-finite value).
    pub fn violation(&self, v: f64) -> f64 {
        if !v.is_finite() {
            return f64::INFINITY;
        }
        if self.at_most {
            (v - self.bound).max(0.0)
        } else {
            (self.bound - v).max(0.0)
        }
    }
}

/// An optimisation file read and checked.
pub struct Problem {
    /// The file.
    pub path: PathBuf,
    /// Its content.
    pub file: OptFile,
    /// The diagram, resolved against the file's folder.
    pub diagram: PathBuf,
    /// Parameter names and bounds, in key order (the history's columns).
    pub params: Vec<(String, Bounds)>,
    /// The start in unit-box coordinates.
    pub start: Vec<f64>,
    /// The scenarios; `[None]` for a diagram without a world.
    pub scenarios: Vec<Option<Scenario>>,
    /// The constraints, parsed.
    pub constraints: Vec<Constraint>,
}

/// Reads an optimisation file and checks it against its diagram; nothing is run.
pub fn load(path: &Path) -> Result<Problem, Diagnostics> {
    let one = |d: Diagnostic| Diagnostics(vec![d]);
    let text = ctrlgraph_core::files::read_text(path).map_err(|e| {
        one(Diagnostic::new(
            Code::FileUnreadable,
            format!("cannot read optimisation file `{}`: {e}", path.display()),
        )
        .hint("optimisation files are .ron files, e.g. graphs/experiments/pid_optimize.ron"))
    })?;
    let src = SourceFile::new(path, text);
    let file: OptFile = ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .with_recursion_limit(ctrlgraph_core::diag::MAX_RON_DEPTH)
        .from_str(&src.text)
        .map_err(|e| {
            one(src.ron_error(
                &e,
                "see docs/optimize.md for the optimisation file's fields",
            ))
        })?;
    let at = Locator::new(&src);
    check_fields(&file, &at).map_err(one)?;
    let diagram = path.parent().unwrap_or(Path::new("")).join(&file.diagram);
    let params: Vec<(String, Bounds)> = file.params.iter().map(|(k, b)| (k.clone(), *b)).collect();
    let start = start_point(&file, &params, &at).map_err(one)?;
    let constraints = file
        .constraints
        .iter()
        .map(|c| Constraint::parse(c).map_err(|m| at.string(c, m)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(one)?;
    let mut problem = Problem {
        path: path.to_path_buf(),
        file,
        diagram,
        params,
        start,
        scenarios: vec![],
        constraints,
    };
    check_against_diagram(&mut problem, &at)?;
    Ok(problem)
}

/// Finds keys and fields in the file's text, for located errors.
struct Locator<'a> {
    src: &'a SourceFile,
    fields: Locations,
}

impl<'a> Locator<'a> {
    fn new(src: &'a SourceFile) -> Self {
        Locator {
            src,
            fields: Locations::scan(&src.text),
        }
    }
    /// An error at top-level field `name` (the file's start when it is not written).
    fn field(&self, name: &str, message: String) -> Diagnostic {
        Diagnostic::new(CODE, message).at(self.src, self.fields.field(name))
    }
    /// An error at the first occurrence of the string literal `"s"` (a parameter, a metric, a constraint).
    fn string(&self, s: &str, message: String) -> Diagnostic {
        self.string_with(CODE, s, message)
    }
    fn string_with(&self, code: Code, s: &str, message: String) -> Diagnostic {
        let quoted = format!("{s:?}");
        let span = self.src.text.find(&quoted).map(|offset| Span {
            offset,
            len: quoted.len(),
        });
        Diagnostic::new(code, message).at(self.src, span)
    }
}

/// The checks that need only the file: budget, seeds, bounds, algorithm settings.
fn check_fields(f: &OptFile, at: &Locator) -> Result<(), Diagnostic> {
    if f.max_evaluations == 0 {
        return Err(at.field(
            "max_evaluations",
            "`max_evaluations` is 0: the search needs at least one evaluation".into(),
        ));
    }
    if let Some(w) = f.max_wall_s.filter(|w| !(w.is_finite() && *w > 0.0)) {
        return Err(at.field(
            "max_wall_s",
            format!("`max_wall_s: {w}` must be a positive number of seconds"),
        ));
    }
    if let Some(d) = f.duration.filter(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(at.field(
            "duration",
            format!("`duration: {d}` must be a positive number of seconds"),
        ));
    }
    check_seeds(f, at)?;
    if f.params.is_empty() {
        return Err(at.field(
            "params",
            "`params` is empty: name at least one parameter to search".into(),
        ));
    }
    for (k, b) in &f.params {
        if let Some(p) = b.problem() {
            return Err(at.string(k, format!("parameter `{k}`: {p}")));
        }
    }
    if !(f.penalty.is_finite() && f.penalty > 0.0) {
        return Err(at.field(
            "penalty",
            format!("`penalty: {}` must be a positive number", f.penalty),
        ));
    }
    if let Objective::Weighted(w) = &f.objective {
        if w.is_empty() {
            return Err(at.field("objective", "`Weighted({})` has no metric".into()));
        }
        if let Some((k, v)) = w.iter().find(|(_, v)| !v.is_finite()) {
            return Err(at.string(
                k,
                format!("objective weight of `{k}` is {v}, not a finite number"),
            ));
        }
    }
    check_algorithm(&f.algorithm, at)
}

/// Training and held-out seeds: at least one of each, none twice, none in both.
fn check_seeds(f: &OptFile, at: &Locator) -> Result<(), Diagnostic> {
    if f.seeds.is_empty() {
        return Err(at.field(
            "seeds",
            "`seeds` is empty: the search needs at least one training seed".into(),
        ));
    }
    if f.held_out_seeds.is_empty() {
        return Err(at.field(
            "held_out_seeds",
            "`held_out_seeds` is empty: the best candidate is re-evaluated on seeds the search never saw".into(),
        ));
    }
    for (name, seeds) in [("seeds", &f.seeds), ("held_out_seeds", &f.held_out_seeds)] {
        if let Some(s) = seeds
            .iter()
            .enumerate()
            .find(|(i, s)| seeds[..*i].contains(s))
        {
            return Err(at.field(name, format!("`{name}` lists seed {} twice", s.1)));
        }
    }
    let shared: Vec<String> = f
        .held_out_seeds
        .iter()
        .filter(|s| f.seeds.contains(s))
        .map(u64::to_string)
        .collect();
    if !shared.is_empty() {
        return Err(at.field(
            "held_out_seeds",
            format!("held-out seed{} {} also in `seeds`: held-out seeds must be ones the search never sees", if shared.len() > 1 { "s" } else { "" }, shared.join(", ")),
        ));
    }
    Ok(())
}

fn check_algorithm(a: &Algorithm, at: &Locator) -> Result<(), Diagnostic> {
    match a {
        Algorithm::NelderMead { step } if !(*step > 0.0 && *step <= 1.0) => Err(at.field(
            "algorithm",
            format!("NelderMead `step: {step}`: the first simplex's edge is a fraction of each interval, in (0, 1]"),
        )),
        Algorithm::CmaEs { sigma, .. } if !(*sigma > 0.0 && *sigma <= 1.0) => Err(at.field(
            "algorithm",
            format!("CmaEs `sigma: {sigma}`: the first step size is a fraction of each interval, in (0, 1]"),
        )),
        Algorithm::CmaEs { population: Some(p), .. } if !(2..=MAX_POPULATION).contains(p) => Err(at.field(
            "algorithm",
            format!("CmaEs `population: {p}`: from 2 to {MAX_POPULATION} candidates per generation"),
        )),
        _ => Ok(()),
    }
}

/// The start in unit coordinates: `start` values where given (inside the bounds), the middle elsewhere.
fn start_point(
    f: &OptFile,
    params: &[(String, Bounds)],
    at: &Locator,
) -> Result<Vec<f64>, Diagnostic> {
    if let Some(k) = f.start.keys().find(|k| !f.params.contains_key(*k)) {
        let hint = ctrlgraph_core::suggest::closest(k, f.params.keys().map(String::as_str));
        return Err(at
            .string(
                k,
                format!("`start` names `{k}`, which is not one of `params`"),
            )
            .hint(hint.map_or(
                "give start values only for searched parameters".into(),
                |s| format!("did you mean `{s}`?"),
            )));
    }
    params
        .iter()
        .map(|(k, b)| match f.start.get(k) {
            None => Ok(0.5),
            Some(&x) if x.is_finite() && x >= b.lower && x <= b.upper => Ok(b.unit(x)),
            Some(x) => Err(at.string(
                k,
                format!(
                    "`start` of `{k}` is {x}, outside its bounds [{}, {}]",
                    b.lower, b.upper
                ),
            )),
        })
        .collect()
}

/// Every parameter alone against the diagram (a name it lacks is the loader's error, located at the key here);
/// the scenarios; and the metric names of the objective and the constraints.
fn check_against_diagram(p: &mut Problem, at: &Locator) -> Result<(), Diagnostics> {
    let one = |d: Diagnostic| Diagnostics(vec![d]);
    let x = p.values(&p.start);
    for (i, (k, _)) in p.params.iter().enumerate() {
        let mut sets = p.file.sets.clone();
        sets.push(format!("{k}={:?}", x[i]));
        // Only a name the diagram lacks is the file's error: a value a block refuses at the start point is one
        // infeasible candidate, as anywhere else in the box.
        let named = |d: &&Diagnostic| matches!(d.code, Code::BadSet | Code::UnknownParam);
        if let Some(d) = crate::load::load(&p.diagram, &sets, 0)
            .err()
            .and_then(|ds| ds.0.iter().find(named).cloned())
        {
            let mut e = at.string_with(d.code, k, format!("parameter `{k}`: {}", d.message));
            e.hint = d.hint.clone();
            return Err(one(e));
        }
    }
    // The metrics and the world from the start point's diagram, or the diagram as written where that fails.
    let loaded = crate::load::load(&p.diagram, &p.sets_of(&x), 0)
        .or_else(|_| crate::load::load(&p.diagram, &p.file.sets, 0))?;
    if let Some(d) = p.file.duration {
        let (period, limit) = (loaded.plan.period(), crate::run::MAX_TICKS);
        let ticks = (d / period).round();
        if ticks > limit {
            return Err(one(at.field(
                "duration",
                format!("`duration: {d:?}` at the diagram's period of {period} s is {ticks:e} ticks per run, more than the limit of {limit:e}"),
            )));
        }
    }
    if loaded.plan.io().is_empty() {
        if let Some(s) = p.file.scenarios.first() {
            return Err(one(at.string(s, format!("scenario `{s}`: the diagram has no `Io` block, so there is no world to configure; leave `scenarios` out"))));
        }
        p.scenarios = vec![None];
    } else {
        if p.file.scenarios.is_empty() {
            return Err(one(at.field("scenarios", "`scenarios` is empty: the diagram has an `Io` block; name at least one scenario, e.g. [\"gusts_turbulence\"]".into())));
        }
        for s in &p.file.scenarios {
            p.scenarios
                .push(Some(scenario::load(s, &p.diagram).map_err(one)?));
        }
    }
    let metrics = metric_names(&loaded)?;
    let used = p
        .file
        .objective
        .terms()
        .into_iter()
        .map(|(m, _)| m)
        .chain(p.constraints.iter().map(|c| c.metric.clone()));
    for m in used {
        if !metrics.contains(&m) {
            let hint =
                match ctrlgraph_core::suggest::closest(&m, metrics.iter().map(String::as_str)) {
                    Some(s) => format!(
                        "did you mean `{s}`? the diagram's metrics: {}",
                        metrics.join(", ")
                    ),
                    None => format!("the diagram's metrics: {}", metrics.join(", ")),
                };
            return Err(one(at
                .string(
                    &m,
                    format!("metric `{m}` is not one of the diagram's metrics"),
                )
                .hint(hint)));
        }
    }
    Ok(())
}

/// The metric names a run of the diagram reports (its summary.json's `metrics`).
pub fn metric_names(l: &crate::load::Loaded) -> Result<Vec<String>, Diagnostics> {
    let mut m = crate::record::metrics::Metrics::streaming(&l.flat.metrics, &l.plan)
        .map_err(Diagnostics)?;
    Ok(m.finish_run().keys().cloned().collect())
}

impl Problem {
    /// Parameter values at unit-box point `u`.
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(u)
            .map(|((_, b), u)| b.value(*u))
            .collect()
    }
    /// The `--set` strings of parameter values `x` (the file's own `sets` first).
    pub fn sets_of(&self, x: &[f64]) -> Vec<String> {
        let mut v = self.file.sets.clone();
        v.extend(
            self.params
                .iter()
                .zip(x)
                .map(|((k, _), x)| format!("{k}={x:?}")),
        );
        v
    }
    /// The default output folder: `runs/<file stem>-optimize`.
    pub fn default_out(&self) -> PathBuf {
        let stem = self
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "opt".into());
        PathBuf::from("runs").join(format!("{stem}-optimize"))
    }
}
