//! `ctrlgraph linearize FILE --input B.P… --output B.P… [--open] [--at T] [--format ron|json|mat]`: the discrete
//! linear model (A, B, C, D) of one base tick around an operating point (docs/analysis.md).

use super::{Failure, Outcome};
use ctrlgraph::tools::analysis::{self, AnalysisError};
use ctrlgraph_core::linearize::{linearize, LinearModel, Request};
use std::path::PathBuf;
use std::process::ExitCode;

/// The operating point and the diagram, shared by `linearize` and `analyze`.
#[derive(clap::Args)]
pub struct Point {
    /// Diagram file.
    pub file: PathBuf,
    /// Operating point: the diagram run for this many seconds first (against the scenario's simulated Bebop when
    /// it has an `Io` block).
    #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
    pub at: f64,
    /// Scenario of the run to the operating point (diagrams with an `Io` block; default gusts_turbulence).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Seed of that run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Parameter override `block.param=value` or block replacement `ID=Kind(…)`, as for `run` (repeatable).
    #[arg(long = "set", value_name = "BLOCK.PARAM=VALUE")]
    pub sets: Vec<String>,
    /// Then set these states: a JSON or RON file with `states` (names as a model lists them) and `x0` (values),
    /// such as a model written by `linearize --format json|ron`.
    #[arg(long, value_name = "FILE")]
    pub state: Option<PathBuf>,
}

/// The part of a model file `--state` reads.
#[derive(serde::Deserialize)]
struct StateFile {
    states: Vec<String>,
    x0: Vec<f64>,
}

impl Point {
    /// The linear model at this point.
    pub fn model(&self, req: &Request) -> Result<LinearModel, Failure> {
        let plan = analysis::operating_point(
            &self.file,
            &self.sets,
            self.at,
            self.scenario.as_deref(),
            self.seed,
        )
        .map_err(failure)?;
        let mut plan = plan;
        if let Some(f) = &self.state {
            let text = std::fs::read_to_string(f).map_err(|e| {
                Failure::Error(format!("--state {}: cannot read it: {e}", f.display()))
            })?;
            let st: StateFile = serde_json::from_str(&text)
                .map_err(|e| e.to_string())
                .or_else(|j| {
                    ron::from_str(&text).map_err(|r| {
                        format!(
                            "--state {}: neither JSON ({j}) nor RON ({r}); write {{\"states\": [...], \"x0\": [...]}} \
                             as linearize --format json does",
                            f.display()
                        )
                    })
                })
                .map_err(Failure::Error)?;
            ctrlgraph_core::linearize::set_states(&mut plan, &st.states, &st.x0)
                .map_err(|e| Failure::Error(format!("--state {}: {e}", f.display())))?;
        }
        linearize(&plan, req).map_err(|e| Failure::Error(format!("{}: {e}", self.file.display())))
    }
}

/// An analysis error as a command failure.
pub fn failure(e: AnalysisError) -> Failure {
    match e {
        AnalysisError::Load(d) => Failure::Diagnostics(d),
        AnalysisError::Other(s) => Failure::Error(s),
    }
}

/// Format of the model file.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// RON, with the names of states, inputs and outputs.
    Ron,
    /// JSON, the same fields.
    Json,
    /// MATLAB level-5 MAT-file (A, B, C, D, dt, t, x0, u0, y0); needs --out.
    Mat,
}

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    point: Point,
    /// A port that takes a perturbation: an input port (that block only) or an output port (every reader);
    /// `block.port`, `block.port[i]` or `block.port[a..b]` (repeatable).
    #[arg(long = "input", value_name = "BLOCK.PORT")]
    inputs: Vec<String>,
    /// A signal to measure: an output port, or an input port meaning the signal it reads (repeatable).
    #[arg(long = "output", value_name = "BLOCK.PORT")]
    outputs: Vec<String>,
    /// Cut the wires into the --input ports (open loop at those ports) instead of adding to them.
    #[arg(long)]
    open: bool,
    /// Output format.
    #[arg(long, value_enum, default_value = "ron")]
    format: Format,
    /// Write the model to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

impl Args {
    pub fn execute(self) -> Outcome {
        if matches!(self.format, Format::Mat) && self.out.is_none() {
            return Err(Failure::usage(
                "--format mat writes a binary MAT-file",
                "give the file with --out model.mat",
            ));
        }
        let m = self.point.model(&Request {
            inputs: self.inputs,
            outputs: self.outputs,
            open: self.open,
            label: "",
        })?;
        let bytes = match self.format {
            Format::Ron => analysis::to_ron(&m).into_bytes(),
            Format::Json => analysis::to_json(&m).into_bytes(),
            Format::Mat => analysis::to_mat(&m),
        };
        match &self.out {
            Some(p) => std::fs::write(p, &bytes)
                .map_err(|e| Failure::Error(format!("cannot write {}: {e}", p.display())))?,
            None => {
                print!("{}", String::from_utf8_lossy(&bytes));
                println!();
            }
        }
        eprintln!("{}", describe(&m));
        Ok(ExitCode::SUCCESS)
    }
}

/// What was differentiated how, and whether the point is an equilibrium (on stderr, beside the model).
pub fn describe(m: &LinearModel) -> String {
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let lifted = if m.ticks > 1 {
        format!(
            " ({} ticks of {} s: the multi-rate diagram lifted over the period of its rates)",
            m.ticks,
            m.dt / m.ticks as f64
        )
    } else {
        String::new()
    };
    let mut s = format!(
        "linear model at t = {} s, dt = {} s{lifted}: {} states, {} inputs, {} outputs\n  exact: {}\n  central \
         differences (step {:.3e}·max(1, |v|)): {}",
        m.t,
        m.dt,
        m.states.len(),
        m.inputs.len(),
        m.outputs.len(),
        list(&m.exact),
        ctrlgraph_core::linearize::FD_STEP,
        list(&m.numeric)
    );
    if !m.continuous.is_empty() {
        s += &format!(
            "\n  continuous, discretised over the tick by a zero-order hold (exp of [[F, G], [0, 0]]·dt): {}",
            list(&m.continuous)
        );
    }
    if !m.held.is_empty() {
        s += &format!(
            "\n  held at the operating point (state not shown to analysis): {}",
            list(&m.held)
        );
    }
    let r = m.residual.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if r > 1e-9 {
        let (i, v) = m
            .residual
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .unwrap_or((0, &0.0));
        s += &format!(
            "\n  note: not an equilibrium: |x⁺ − x| up to {r:.3e} (state {} moves by {v:.3e} per step of dt); the \
             model holds for perturbations around this moving point",
            m.states.get(i).map_or("?", |s| s.as_str())
        );
    }
    s
}
