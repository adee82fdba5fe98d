//! `ctrlgraph validate FILE… [--scenario S] [--io WORLD]`: load and check diagrams without running them; with
//! `--scenario` or `--io`, also check that the diagram's `Io` block binds to that world.

use super::run::Io;
use super::{color, Failure, Outcome};
use ctrlgraph::load::{locate_io, Loaded};
use ctrlgraph_core::{Code, Diagnostic, Diagnostics};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Diagram files (.ron).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Also check the `Io` block against this scenario's simulated Bebop (implies `--io sim`).
    #[arg(long)]
    scenario: Option<String>,
    /// Also check the `Io` block against this world: `sim`, `simflight`, `replay:DIR` or `ros1`.
    #[arg(long, value_name = "sim|simflight|replay:DIR|ros1")]
    io: Option<Io>,
}

/// Binds the diagram to the world as `run` would, without ticking it.
fn check_binding(
    l: &Loaded,
    file: &Path,
    io: &Io,
    scenario: Option<&str>,
) -> Result<(), Diagnostic> {
    if l.plan.io().is_empty() {
        return Err(Diagnostic::new(
            Code::IoBinding,
            format!("--io {io}: the diagram has no `Io` block, so there is no world to bind"),
        )
        .hint("validate it without --io / --scenario; it runs on its own"));
    }
    let binding = |why: String| Diagnostic::new(Code::IoBinding, why);
    match io {
        Io::Sim | Io::SimFlight => {
            let name = scenario.unwrap_or(ctrlgraph::scenario::DEFAULT_SCENARIO);
            let sc = ctrlgraph::scenario::load(name, file)?;
            ctrlgraph::world::SimBebop::bind(&l.plan, &sc, 0)?;
            if *io == Io::SimFlight || !sc.faults.is_empty() {
                ctrlgraph::flight::realtime::check_io(&l.plan).map_err(binding)?;
            }
        }
        Io::Replay(dir) => {
            let log = if dir.is_file() {
                dir.clone()
            } else {
                dir.join("log.csv")
            };
            ctrlgraph::world::replay::LogFeed::bind(&l.plan, &log).map_err(binding)?;
        }
        Io::Ros1 | Io::Ros2 => ctrlgraph::flight::realtime::check_io(&l.plan).map_err(binding)?,
    }
    Ok(())
}

impl Args {
    pub fn execute(self) -> Outcome {
        let world = match (&self.io, &self.scenario) {
            (Some(Io::Ros1 | Io::Ros2 | Io::Replay(_)), Some(_)) => {
                return Err(Failure::usage(
                    "`--scenario` configures the simulated Bebop",
                    "use it with `--io sim` or `--io simflight` (or without `--io`)",
                ))
            }
            (Some(io), _) => Some(io.clone()),
            (None, Some(_)) => Some(Io::Sim),
            (None, None) => None,
        };
        let files = self.files;
        let mut bad = 0;
        for f in &files {
            let checked = ctrlgraph::load::load(f, &[], 0).and_then(|l| match &world {
                Some(io) => match check_binding(&l, f, io, self.scenario.as_deref()) {
                    Ok(()) => Ok(l),
                    Err(d) => Err(Diagnostics(vec![locate_io(&l.flat, d)])),
                },
                None => Ok(l),
            });
            match checked {
                Ok(l) => println!(
                    "{}: ok ({} blocks, {} wires{})",
                    f.display(),
                    l.plan.len(),
                    l.plan.wires().len(),
                    world
                        .as_ref()
                        .map(|io| format!(", binds to --io {io}"))
                        .unwrap_or_default()
                ),
                Err(d) => {
                    bad += 1;
                    eprint!("{}", d.render(color()));
                }
            }
        }
        if bad > 0 {
            eprintln!(
                "{bad} of {} file{} invalid",
                files.len(),
                if files.len() == 1 { "" } else { "s" }
            );
            Ok(ExitCode::from(1))
        } else {
            Ok(ExitCode::SUCCESS)
        }
    }
}
