//! The `ctrlgraph` command line: one file per command, each an args struct with an `execute`, and one mapping
//! from what went wrong ([`Failure`]) to the message on stderr and the exit code.

mod analyze;
mod bench;
mod blocks;
mod compare;
mod dataset;
mod dot;
mod linearize;
mod merge;
mod optimize;
mod reproduce;
pub mod run;
mod sweep;
mod validate;

use clap::{Parser, Subcommand};
use ctrlgraph_core::Diagnostics;
use std::io::IsTerminal;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ctrlgraph",
    version,
    about = "Describe a control architecture as a RON block diagram and run it"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Check diagram files; prints every problem with file:line:col and a hint. Exit 0 all valid, 1 any invalid.
    Validate(validate::Args),
    /// Run a diagram (against the simulated Bebop when it has an `Io` block) and write log.csv + summary.json.
    Run(Box<run::Args>),
    /// Print the diagram as Graphviz DOT (subsystems as clusters): `ctrlgraph dot f.ron | dot -Tsvg > f.svg`.
    Dot(dot::Args),
    /// List every block kind with its ports and parameters.
    Blocks(blocks::Args),
    /// Improvement I% (docs/model.md S9) of a run over a reference run: (1 − MAE/MAE_ref) × 100.
    Compare(compare::Args),
    /// Check or evaluate an ONNX network for the `Onnx` block: `nn info MODEL`, `nn eval MODEL --input FILE.csv`.
    Nn {
        #[command(subcommand)]
        cmd: ctrlgraph::tools::nn::NnCmd,
    },
    /// Regenerate the paper's evaluation: run an experiment file (default graphs/experiments/paper.ron) and write
    /// report.md, one CSV per table and the figures (PNG + SVG); docs/experiments.md.
    Reproduce(reproduce::Args),
    /// Run a parameter sweep / Monte Carlo file (grid and seeded random samples × scenarios × seeds), or one
    /// deterministic shard of it; writes results.csv + sweep.json (docs/scaling.md).
    Sweep(sweep::Args),
    /// Search a diagram's parameters within bounds (Nelder–Mead or CMA-ES) for the smallest objective over
    /// scenarios × training seeds, then re-evaluate the best on held-out seeds (docs/optimize.md).
    Optimize(optimize::Args),
    /// Time one tick of a diagram, recording off: median and p99 µs per tick over repeated runs.
    Bench(bench::Args),
    /// Join the output folders of `sweep --shard` runs into one results.csv, identical to an unsharded run.
    Merge(merge::Args),
    /// Generate a training data set from the simulator (CSV + meta.json; docs/training.md).
    Dataset {
        #[command(subcommand)]
        which: dataset::Args,
    },
    /// The discrete linear model (A, B, C, D) of the diagram around an operating point, states named by block:
    /// exact for linear blocks, central differences for the others (docs/analysis.md).
    Linearize(Box<linearize::Args>),
    /// Closed-loop eigenvalues and spectral radius, gain and phase margins of a loop broken at a port, Bode plots
    /// (docs/analysis.md).
    Analyze(Box<analyze::Args>),
}

/// Why a command failed, and so what it prints and which exit code it returns.
pub enum Failure {
    /// Diagrams, scenarios or experiment files that did not load: rendered with their source snippets; exit 1.
    Diagnostics(Diagnostics),
    /// Something went wrong while running (a message already naming the file or signal); exit 1.
    Error(String),
    /// The command line asks for something impossible: `error: …` and a hint; exit 2.
    Usage {
        /// What is wrong.
        message: String,
        /// What to do.
        hint: String,
    },
}

impl Failure {
    fn usage(message: impl Into<String>, hint: impl Into<String>) -> Failure {
        Failure::Usage {
            message: message.into(),
            hint: hint.into(),
        }
    }

    fn report(self) -> ExitCode {
        match self {
            Failure::Diagnostics(d) => {
                eprint!("{}", d.render(color()));
                ExitCode::from(1)
            }
            // Every message and hint passes the one sanitiser (`diag::printable`) on its way to the terminal.
            Failure::Error(e) => {
                eprintln!("{}", ctrlgraph_core::diag::printable(&e));
                ExitCode::from(1)
            }
            Failure::Usage { message, hint } => {
                eprintln!(
                    "error: {}\n  hint: {}",
                    ctrlgraph_core::diag::printable(&message),
                    ctrlgraph_core::diag::printable(&hint)
                );
                ExitCode::from(2)
            }
        }
    }
}

impl From<Diagnostics> for Failure {
    fn from(d: Diagnostics) -> Self {
        Failure::Diagnostics(d)
    }
}

/// What a successful command returns: exit 0, or the exit code of a flight (3 failsafe, 130 interrupted).
pub type Outcome = Result<ExitCode, Failure>;

/// Colours on stderr only for a terminal, and never with `NO_COLOR`.
fn color() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

/// Parses the command line and runs the command.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let outcome = match cli.cmd {
        Cmd::Validate(a) => a.execute(),
        Cmd::Run(a) => a.execute(),
        Cmd::Dot(a) => a.execute(),
        Cmd::Blocks(a) => a.execute(),
        Cmd::Compare(a) => a.execute(),
        Cmd::Nn { cmd } => Ok(ctrlgraph::tools::nn::main(cmd)),
        Cmd::Reproduce(a) => a.execute(),
        Cmd::Sweep(a) => a.execute(),
        Cmd::Optimize(a) => a.execute(),
        Cmd::Bench(a) => a.execute(),
        Cmd::Merge(a) => a.execute(),
        Cmd::Dataset { which } => which.execute(),
        Cmd::Linearize(a) => a.execute(),
        Cmd::Analyze(a) => a.execute(),
    };
    outcome.unwrap_or_else(Failure::report)
}
