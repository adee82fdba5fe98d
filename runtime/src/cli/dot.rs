//! `ctrlgraph dot FILE`: the diagram as Graphviz DOT on stdout.

use super::Outcome;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Diagram file.
    file: PathBuf,
}

impl Args {
    pub fn execute(self) -> Outcome {
        let l = ctrlgraph::load::load(&self.file, &[], 0)?;
        print!("{}", ctrlgraph::tools::dot::to_dot(&l.plan));
        Ok(ExitCode::SUCCESS)
    }
}
