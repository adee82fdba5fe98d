//! `ctrlgraph sweep FILE --out DIR [--shard K/N]`: a parameter sweep or Monte Carlo, or one shard of it.

use super::{Failure, Outcome};
use ctrlgraph::campaign::sweep::{self, Shard};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Sweep file (.ron).
    file: PathBuf,
    /// Run only the jobs whose index is K mod N (0 ≤ K < N), e.g. `--shard $SLURM_ARRAY_TASK_ID/8`.
    #[arg(long, value_name = "K/N", value_parser = Shard::parse)]
    shard: Option<Shard>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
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
        let plan = sweep::load(&self.file)?;
        let n = sweep::run(&plan, self.shard, self.threads, &self.out)
            .map_err(|e| Failure::Error(format!("error: {e}")))?;
        println!(
            "{}: {n} of {} jobs ({} points × {} scenarios × {} seeds) → {}",
            plan.sweep.name,
            plan.jobs(),
            plan.points.len(),
            plan.sweep.scenarios.len(),
            plan.sweep.seeds,
            self.out.join("results.csv").display()
        );
        Ok(ExitCode::SUCCESS)
    }
}
