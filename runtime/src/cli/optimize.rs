//! `ctrlgraph optimize FILE [--out DIR] [--threads N]`: searches a diagram's parameters (docs/optimize.md).
//! Ctrl-C (SIGINT, or SIGTERM) stops the search: the runs in flight end at their next interrupt check, their
//! batch is dropped, and the history and best-so-far are written before exiting 130.

use super::{Failure, Outcome};
use ctrlgraph::campaign::optimize::{self, algo::Ended, file};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[derive(clap::Args)]
pub struct Args {
    /// Optimisation file (.ron).
    file: PathBuf,
    /// Output folder (default runs/<file stem>-optimize).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (0: one per core). The result does not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

/// Sets `stop` on SIGINT / SIGTERM, and then asks the episodes in flight to end ([`ctrlgraph::episode::interrupt`])
/// so a long batch does not hold the exit up.
fn stop_on_signals() -> Result<Arc<AtomicBool>, String> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
    }
    let watched = stop.clone();
    std::thread::spawn(move || loop {
        if watched.load(Ordering::Relaxed) {
            ctrlgraph::episode::interrupt();
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    });
    Ok(stop)
}

impl Args {
    pub fn execute(self) -> Outcome {
        if self.threads > ctrlgraph::campaign::sweep::MAX_THREADS {
            return Err(Failure::usage(
                format!(
                    "--threads {}: at most {} worker threads",
                    self.threads,
                    ctrlgraph::campaign::sweep::MAX_THREADS
                ),
                "give 0 (one per core) or a smaller count; the result does not depend on it",
            ));
        }
        let problem = file::load(&self.file)?;
        let out = self.out.clone().unwrap_or_else(|| problem.default_out());
        let err = |e: String| Failure::Error(format!("error: {e}"));
        let _lock = ctrlgraph::record::lock::lock_out_dir(&out).map_err(Failure::Error)?;
        let stop = stop_on_signals().map_err(err)?;
        let o = optimize::search(&problem, self.threads, &stop).map_err(err)?;
        optimize::output::write(&problem, &o, &out).map_err(err)?;
        let interrupted = o.ended == Ended::Interrupted || stop.load(Ordering::Relaxed);
        let fmt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.6}"));
        let best = o.best.map(|b| &o.history[b]);
        let params = best.map_or("no candidate ran".to_string(), |b| {
            problem
                .params
                .iter()
                .zip(&b.eval.x)
                .map(|((k, _), x)| format!("{k}={x:.6}"))
                .collect::<Vec<_>>()
                .join(" ")
        });
        println!(
            "{}: {} evaluations ({} infeasible, {}) in {:.2} s — best {params}: train {}, held-out {} (start: {}, {}) → {}",
            problem.file.name,
            o.history.len(),
            o.history.iter().filter(|r| r.eval.failed()).count(),
            if interrupted { "interrupted" } else { o.ended.name() },
            o.wall_s,
            fmt(best.and_then(|b| b.eval.objective)),
            fmt(o.held_out.as_ref().and_then(|e| e.objective)),
            fmt(o.start.as_ref().and_then(|s| s.0.objective)),
            fmt(o.start.as_ref().and_then(|s| s.1.objective)),
            out.display()
        );
        if interrupted {
            return Ok(ExitCode::from(130));
        }
        if best.is_none() {
            let first = o
                .history
                .iter()
                .find_map(|r| r.eval.error.clone())
                .unwrap_or_default();
            return Err(err(format!(
                "every candidate failed (history in {}); the first: {first}",
                out.join("history.csv").display()
            )));
        }
        Ok(ExitCode::SUCCESS)
    }
}
