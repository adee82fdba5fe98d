//! `summary.json` of a run, as a type: written by `ctrlgraph run`, read back by `compare` (and by anyone's
//! scripts). Fields are declared in alphabetical order, the order serde_json's maps use, so the file reads the same
//! whether it was made from this struct or from a map. Reading is lenient (missing fields default, unknown fields
//! are ignored), so `compare` also reads a flight's or an older summary.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::Path;

/// Tick timing of a run, µs (the whole tick: world, diagram, metrics and the log row). `mean` and `max` are exact;
/// `p50` and `p99` come from a fixed-size histogram ([`crate::stats::LogHistogram`]), within 0.8 % of the exact
/// percentile, so that a long run keeps no sample per tick.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct TickTiming {
    /// Slowest tick.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
}

/// What the solver of a diagram with continuous states did (docs/diagram-language.md, "Continuous time").
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct SolverSummary {
    /// Derivative evaluations (stages).
    pub evals: u64,
    /// Zero crossings located.
    pub events: u64,
    /// `rk4` or `dopri5`.
    pub method: String,
    /// Rejected (adaptive) steps.
    pub rejected: u64,
    /// Accepted steps.
    pub steps: u64,
}

/// What a run's `--changes` did (docs/tuning.md).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct ChangesSummary {
    /// Changes applied (in the first run), as recorded in `changes.ron`.
    pub applied: usize,
    /// The changes file as given.
    pub file: String,
    /// Each change a block refused when its tick came, with the reason (the run went on with the old value).
    pub refused: Vec<String>,
}

/// The content of `summary.json` (docs/quickstart.md lists every key).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct Summary {
    /// With `--changes`: how many were applied and which were refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub changes: Option<ChangesSummary>,
    /// The diagram's `name`.
    pub diagram: String,
    /// SHA-256 of every file the diagram is made of, in load order.
    pub diagram_sha256: String,
    /// Simulated time per run (s): `ticks × period_s`.
    pub duration_s: f64,
    /// Why the run stopped early (a non-finite signal), if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The diagram file as given on the command line.
    pub file: String,
    /// Every file the run read, with the SHA-256 of its bytes: the diagram and its parts, the files its blocks
    /// read (models, tables, linearised diagrams), the scenario.
    pub inputs: Vec<ctrlgraph_core::files::Input>,
    /// The world: `sim` (the simulated Bebop) or `none` (a diagram without an `Io` block).
    pub io: String,
    /// Metrics, aggregated over the runs as docs/model.md S9 says (`mae_m`, `peak_m`, `max_abs_cmd`, …).
    pub metrics: Map<String, Value>,
    /// With `--runs N > 1`: each run's metrics and seed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_run: Option<Vec<Map<String, Value>>>,
    /// Base period of the diagram (s).
    pub period_s: f64,
    /// Number of runs (seeds `seed` … `seed + runs − 1`).
    pub runs: u32,
    /// Scenario name, `null` without a world.
    pub scenario: Option<String>,
    /// Seed of the first run.
    pub seed: u64,
    /// The `--set` overrides, as given.
    pub sets: Vec<String>,
    /// For a diagram with continuous states: the solver and its counters, summed over the runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<SolverSummary>,
    /// Tick timing.
    pub tick_us: TickTiming,
    /// Ticks per run (of the run that stopped, when one stopped early).
    pub ticks: usize,
    /// Wall-clock time of all runs (s).
    pub wall_s: f64,
}

impl Summary {
    /// Reads a `summary.json`.
    pub fn read(path: &Path) -> Result<Summary, String> {
        let t = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&t).map_err(|e| format!("{}: not a summary.json: {e}", path.display()))
    }

    /// Writes it, pretty-printed, with a final newline.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).expect("a summary is plain data") + "\n";
        super::write_fresh(path, text.as_bytes())
    }

    /// A metric by name, if it is a number.
    pub fn metric(&self, name: &str) -> Option<f64> {
        self.metrics.get(name).and_then(Value::as_f64)
    }

    /// The diagram's name with its overrides, so two `--set` variants of one diagram tell apart
    /// (`rlqr --set ctrl.mu=1e10`).
    pub fn label(&self) -> String {
        let mut s = if self.diagram.is_empty() {
            "?".to_string()
        } else {
            self.diagram.clone()
        };
        for set in &self.sets {
            s.push_str(" --set ");
            s.push_str(set);
        }
        s
    }
}
