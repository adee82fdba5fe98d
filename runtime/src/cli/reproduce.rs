//! `ctrlgraph reproduce [--quick]`: the paper's tables and figures from an experiment file.

use super::{Failure, Outcome};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "runs/reproduce")]
    out: PathBuf,
    /// The experiment's `quick` campaign (fewer seeds, one scenario; under a minute).
    #[arg(long)]
    quick: bool,
    /// Experiment file.
    #[arg(long, default_value = "graphs/experiments/paper.ron")]
    experiment: PathBuf,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

impl Args {
    pub fn execute(self) -> Outcome {
        // Up front: far more threads than cores only fail (EAGAIN) after the earlier ones started.
        if self.threads > ctrlgraph::campaign::sweep::MAX_THREADS {
            return Err(Failure::usage(
                format!(
                    "--threads {}: at most {} worker threads",
                    self.threads,
                    ctrlgraph::campaign::sweep::MAX_THREADS
                ),
                "give 0 (one per core) or a smaller count; results do not depend on it",
            ));
        }
        let mut command = format!(
            "ctrlgraph reproduce --experiment {} --out {}",
            self.experiment.display(),
            self.out.display()
        );
        if self.quick {
            command.push_str(" --quick");
        }
        let w = ctrlgraph::campaign::report::reproduce(
            &self.experiment,
            &self.out,
            self.quick,
            self.threads,
            &command,
        )
        .map_err(Failure::Error)?;
        println!(
            "wrote {} ({} tables as CSV, {} figure files) — open it in a Markdown viewer",
            w.report.display(),
            w.csv.len(),
            w.figures.len()
        );
        Ok(ExitCode::SUCCESS)
    }
}
