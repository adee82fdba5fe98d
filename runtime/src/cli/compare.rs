//! `ctrlgraph compare REFERENCE RUN…`: improvement I% (docs/model.md S9) of runs over a reference run.

use super::{Failure, Outcome};
use ctrlgraph::record::summary::Summary;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Reference run folder (or its summary.json).
    reference: PathBuf,
    /// Run folders to compare.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
}

/// A run's label and its MAE.
fn read(p: &Path) -> Result<(String, f64), Failure> {
    let f = if p.is_dir() {
        p.join("summary.json")
    } else {
        p.to_path_buf()
    };
    let s = Summary::read(&f).map_err(|e| Failure::Error(format!("error: {e}")))?;
    let mae = s.metric("mae_m").ok_or_else(|| {
        Failure::Error(format!(
            "error: {}: no metrics.mae_m (was the diagram run with a TrackingError metric?)",
            f.display()
        ))
    })?;
    Ok((s.label(), mae))
}

impl Args {
    pub fn execute(self) -> Outcome {
        let (rname, rmae) = read(&self.reference)?;
        println!("reference {rname}: MAE {rmae:.6} m");
        for r in &self.runs {
            let (n, m) = read(r)?;
            println!("{n}: MAE {m:.6} m, I% = {:.2}", (1.0 - m / rmae) * 100.0);
        }
        Ok(ExitCode::SUCCESS)
    }
}
