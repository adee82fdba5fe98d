//! `ctrlgraph bench FILE`: median and p99 µs per tick, recording off.

use super::{Failure, Outcome};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Diagram file.
    file: PathBuf,
    /// Ticks per repetition.
    #[arg(long, default_value_t = 2513)]
    ticks: usize,
    /// Repetitions (each from a fresh copy of the plan and world).
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// Scenario of the simulated world (diagrams with an `Io` block).
    #[arg(long)]
    scenario: Option<String>,
    /// Print one JSON object instead of text (for scripts such as bench/peers/run.py).
    #[arg(long)]
    json: bool,
}

impl Args {
    pub fn execute(self) -> Outcome {
        let file = &self.file;
        // Before anything runs: the times of every tick are kept.
        if let Some(e) = ctrlgraph::tools::bench::too_many_ticks(self.ticks, self.repeats) {
            return Err(Failure::usage(e, "lower --ticks or --repeats"));
        }
        let b = ctrlgraph::tools::bench::bench(
            file,
            self.scenario.as_deref(),
            self.ticks,
            self.repeats,
        )
        .map_err(Failure::Error)?;
        if self.json {
            let pair = |(a, b): (f64, f64), x: &str, y: &str| serde_json::json!({ x: a, y: b });
            let v = serde_json::json!({
                "file": file.display().to_string(),
                "ticks": b.ticks,
                "repeats": b.repeats,
                "world": b.world,
                "tick_us": pair(b.tick_us, "median", "p99"),
                "diagram_us": pair(b.plan_us, "median", "p99"),
                "episode_us_per_tick": pair(b.episode_us, "median", "min"),
            });
            println!("{v}");
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "{}: {} ticks × {} runs, recording off{}",
            file.display(),
            b.ticks,
            b.repeats,
            if b.world {
                ", simulated world included in `tick`"
            } else {
                ""
            }
        );
        println!(
            "tick:    median {:.3} µs, p99 {:.3} µs",
            b.tick_us.0, b.tick_us.1
        );
        println!(
            "diagram: median {:.3} µs, p99 {:.3} µs (output + update phases)",
            b.plan_us.0, b.plan_us.1
        );
        println!(
            "episode: median {:.3} µs, min {:.3} µs per tick (whole episode timed as one, no per-tick clock)",
            b.episode_us.0, b.episode_us.1
        );
        Ok(ExitCode::SUCCESS)
    }
}
