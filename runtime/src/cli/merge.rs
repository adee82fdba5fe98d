//! `ctrlgraph merge --out DIR SHARD…`: join the shards of a sweep.

use super::{Failure, Outcome};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Shard output folders.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

impl Args {
    pub fn execute(self) -> Outcome {
        let n = ctrlgraph::campaign::sweep::merge(&self.out, &self.shards)
            .map_err(|e| Failure::Error(format!("error: {e}")))?;
        println!(
            "merged {n} jobs from {} shards → {}",
            self.shards.len(),
            self.out.join("results.csv").display()
        );
        Ok(ExitCode::SUCCESS)
    }
}
