//! The `ctrlgraph` command line: validate, run, draw and list block diagrams.

use clap::{Parser, Subcommand};
use ctrlgraph::run::{RunError, RunOptions};
use std::io::IsTerminal;
use std::path::PathBuf;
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
    Validate {
        /// Diagram files (.ron).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Run a diagram (against the simulated Bebop when it has an `Io` block) and write log.csv + summary.json.
    Run {
        /// Diagram file.
        file: PathBuf,
        /// Scenario name (graphs/scenarios/NAME.ron) or path; default gusts_turbulence.
        #[arg(long)]
        scenario: Option<String>,
        /// Seed of the (first) run.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Number of runs with seeds seed, seed+1, …; metrics averaged as in spec S9.
        #[arg(long, default_value_t = 1)]
        runs: u32,
        /// Run length in seconds (default: the scenario's, or 10 s without a world).
        #[arg(long)]
        duration: Option<f64>,
        /// Override a parameter or constant: `--set ctrl.alpha=0.3`, `--set alpha=0.3`.
        #[arg(long = "set", value_name = "ID.PARAM=VALUE")]
        sets: Vec<String>,
        /// Record an extra signal (`block.port`), in addition to the diagram's probes.
        #[arg(long = "probe", value_name = "BLOCK.PORT")]
        probes: Vec<String>,
        /// Output folder (default runs/<diagram name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Do not write log.csv.
        #[arg(long)]
        no_log: bool,
        /// The world: `sim` (the simulated Bebop of the scenario, default), `simflight` (the same Bebop flown
        /// through the real-flight loop: takeoff, failsafe, landing, the scenario's faults; chosen by itself when
        /// the scenario has faults), `replay:DIR` (open loop, fed from the pose stream of a recorded run's
        /// DIR/log.csv) or `ros1` (a real Bebop 2).
        #[arg(
            long,
            default_value = "sim",
            value_name = "sim|simflight|replay:DIR|ros1"
        )]
        io: String,
        /// With `--io simflight`: pace the flight by the wall clock, as a real one (default: a virtual clock, as
        /// fast as the CPU allows, same results).
        #[arg(long)]
        realtime: bool,
        /// With `--io ros1`: the ROS master URI (default: the adapter file's, then ROS_MASTER_URI).
        #[arg(long)]
        master: Option<String>,
        /// With `--io ros1`: adapter file (topics, watchdog and failsafe timings; docs/adapters.md).
        #[arg(long)]
        adapter: Option<PathBuf>,
    },
    /// Print the diagram as Graphviz DOT (subsystems as clusters): `ctrlgraph dot f.ron | dot -Tsvg > f.svg`.
    Dot {
        /// Diagram file.
        file: PathBuf,
    },
    /// List every block kind with its ports and parameters.
    Blocks {
        /// Full Markdown catalog (docs/blocks.md).
        #[arg(long)]
        markdown: bool,
    },
    /// Improvement I% (spec S9) of a run over a reference run: (1 − MAE/MAE_ref) × 100.
    Compare {
        /// Reference run folder (or its summary.json).
        reference: PathBuf,
        /// Run folders to compare.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
    },
    /// Check or evaluate an ONNX network for the `Onnx` block: `nn info MODEL`, `nn eval MODEL --input FILE.csv`.
    Nn {
        #[command(subcommand)]
        cmd: ctrlgraph::nn::NnCmd,
    },
    /// Regenerate the paper's evaluation: run an experiment file (default graphs/experiments/paper.ron) and write
    /// report.md, one CSV per table and the figures (PNG + SVG); docs/experiments.md.
    Reproduce {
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
    },
    /// Run a parameter sweep / Monte Carlo file (grid and seeded random samples × scenarios × seeds), or one
    /// deterministic shard of it; writes results.csv + sweep.json (docs/scaling.md).
    Sweep {
        /// Sweep file (.ron).
        file: PathBuf,
        /// Run only the jobs whose index is K mod N (0 ≤ K < N), e.g. `--shard $SLURM_ARRAY_TASK_ID/8`.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (0: one per core). Results do not depend on it.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Time one tick of a diagram, recording off: median and p99 µs per tick over repeated runs.
    Bench {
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
    },
    /// Join the output folders of `sweep --shard` runs into one results.csv, identical to an unsharded run.
    Merge {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Shard output folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
    /// Generate a training data set from the simulator (CSV + meta.json; docs/training.md).
    Dataset {
        #[command(subcommand)]
        which: DatasetCmd,
    },
}

#[derive(Subcommand)]
enum DatasetCmd {
    /// Architecture 1 (paper §6.4.1): circle flights, (q̄_i, q̄_{i+1}) → q̄ᵈ_i.
    Arch1 {
        /// Standalone controller (graphs/standalone/NAME.ron).
        #[arg(long, value_parser = ctrlgraph::dataset::CONTROLLERS)]
        controller: String,
        /// Number of samples.
        #[arg(long, default_value_t = 10_000)]
        samples: usize,
        /// Seed (flight k uses seed + k; the split uses seed).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Scenario of the flights.
        #[arg(long, default_value = "gusts_turbulence")]
        scenario: String,
        /// Output folder (arch1_<controller>.csv, arch1_<controller>.meta.json).
        #[arg(long)]
        out: PathBuf,
    },
    /// Architecture 2 (paper §6.4.2): RLQR hover under constant forces, (x̃, ỹ) → (F_x, F_y).
    Arch2 {
        /// Number of samples.
        #[arg(long, default_value_t = 2000)]
        samples: usize,
        /// Seed of the split.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder (arch2.csv, arch2.meta.json).
        #[arg(long)]
        out: PathBuf,
    },
}

#[cfg(feature = "ros1")]
fn ros1(
    file: &std::path::Path,
    sets: Vec<String>,
    duration: Option<f64>,
    out: Option<PathBuf>,
    master: Option<String>,
    adapter: Option<PathBuf>,
) -> ExitCode {
    let name = file
        .file_stem()
        .map_or("flight".into(), |s| s.to_string_lossy().into_owned());
    let r = ctrlgraph::ros1::Ros1Run {
        file: file.to_path_buf(),
        sets,
        // Two laps of the circle, as in simulation.
        duration: duration.unwrap_or(4.0 * std::f64::consts::PI / 0.5),
        out: out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{name}-ros1"))),
        master,
        adapter,
    };
    flight_exit(ctrlgraph::ros1::run(&r))
}

/// A flight's outcome as the command line reports it: the result line on stdout, the failsafe or interruption (if
/// any) on stderr, the flight's exit status (0, 3, 130), or 1 with the error.
fn flight_exit(r: Result<(i32, String), String>) -> ExitCode {
    match r {
        Ok((code, line)) => {
            let mut parts = line.splitn(2, '\n');
            println!("{}", parts.next().unwrap_or(""));
            if let Some(rest) = parts.next() {
                eprintln!("{rest}");
            }
            ExitCode::from(code as u8)
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(not(feature = "ros1"))]
fn ros1(
    _: &std::path::Path,
    _: Vec<String>,
    _: Option<f64>,
    _: Option<PathBuf>,
    _: Option<String>,
    _: Option<PathBuf>,
) -> ExitCode {
    eprintln!(
        "error[no-ros1]: this ctrlgraph was built without ROS 1 support\n  hint: rebuild with the `ros1` feature: \
         cargo run --release --features ros1 -- run FILE --io ros1 (docs/adapters.md)"
    );
    ExitCode::from(2)
}

/// `--io simflight`, or `--io sim` with a scenario that has faults; `None` to go on with the plain simulation.
#[allow(clippy::too_many_arguments)]
fn simflight(
    file: &std::path::Path,
    scenario: &Option<String>,
    seed: u64,
    runs: u32,
    duration: Option<f64>,
    sets: &[String],
    out: &Option<PathBuf>,
    asked: bool,
    realtime: bool,
) -> Option<ExitCode> {
    let name = scenario
        .as_deref()
        .unwrap_or(ctrlgraph::scenario::DEFAULT_SCENARIO);
    let sc = match ctrlgraph::scenario::load(name, file) {
        Ok(s) => s,
        // The plain run reports a bad scenario with its full diagnostic.
        Err(_) if !asked => return None,
        Err(d) => {
            eprint!("{}", ctrlgraph_core::Diagnostics(vec![d]).render(color()));
            return Some(ExitCode::from(1));
        }
    };
    if !asked && sc.faults.is_empty() {
        return None;
    }
    if runs > 1 {
        eprintln!("error: a simulated flight flies one seed\n  hint: drop `--runs`, or loop over `--seed`");
        return Some(ExitCode::from(2));
    }
    let stem = file
        .file_stem()
        .map_or("flight".into(), |s| s.to_string_lossy().into_owned());
    let r = ctrlgraph::simflight::SimFlightRun {
        file: file.to_path_buf(),
        sets: sets.to_vec(),
        duration: duration.unwrap_or(sc.duration),
        out: out
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}-{}", sc.name))),
        scenario: sc,
        seed,
        realtime,
    };
    Some(flight_exit(ctrlgraph::simflight::run(&r)))
}

fn color() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

fn main() -> ExitCode {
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
    match cli.cmd {
        Cmd::Validate { files } => {
            let mut bad = 0;
            for f in &files {
                match ctrlgraph::run::load(f, &[], 0) {
                    Ok(l) => println!(
                        "{}: ok ({} blocks, {} wires)",
                        f.display(),
                        l.plan.len(),
                        l.plan.wires().len()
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
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        Cmd::Run {
            file,
            scenario,
            seed,
            runs,
            duration,
            sets,
            probes,
            out,
            no_log,
            io,
            realtime,
            master,
            adapter,
        } => {
            if io == "ros1" {
                return ros1(&file, sets, duration, out, master, adapter);
            }
            if realtime && io != "simflight" {
                eprintln!(
                    "error: `--realtime` paces a simulated flight\n  hint: add `--io simflight`"
                );
                return ExitCode::from(2);
            }
            if io == "sim" || io == "simflight" {
                if let Some(code) = simflight(
                    &file,
                    &scenario,
                    seed,
                    runs,
                    duration,
                    &sets,
                    &out,
                    io == "simflight",
                    realtime,
                ) {
                    return code;
                }
            }
            let opts = RunOptions {
                file,
                scenario,
                seed,
                runs,
                duration,
                sets,
                out,
                record: !no_log,
                probes,
            };
            if let Some(dir) = io.strip_prefix("replay:") {
                return match ctrlgraph::replay::run(&opts, std::path::Path::new(dir)) {
                    Ok(r) => {
                        println!("{}", r.line);
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!("{e}");
                        ExitCode::from(1)
                    }
                };
            }
            if io != "sim" {
                eprintln!("error: unknown --io `{io}`\n  hint: use `sim` (default), `simflight`, `replay:DIR` (a folder holding a recorded log.csv) or `ros1`");
                return ExitCode::from(2);
            }
            match ctrlgraph::run::run(&opts) {
                Ok(r) => {
                    println!("{}", r.line);
                    ExitCode::SUCCESS
                }
                Err(RunError::Load(d)) => {
                    eprint!("{}", d.render(color()));
                    ExitCode::from(1)
                }
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(1)
                }
            }
        }
        Cmd::Dot { file } => match ctrlgraph::run::load(&file, &[], 0) {
            Ok(l) => {
                print!("{}", ctrlgraph::dot::to_dot(&l.plan));
                ExitCode::SUCCESS
            }
            Err(d) => {
                eprint!("{}", d.render(color()));
                ExitCode::from(1)
            }
        },
        Cmd::Blocks { markdown } => {
            let reg = ctrlgraph_blocks::registry();
            if markdown {
                print!("{}", ctrlgraph::catalog::markdown(&reg));
            } else {
                print!("{}", ctrlgraph::catalog::text(&reg));
            }
            ExitCode::SUCCESS
        }
        Cmd::Dataset { which } => {
            use ctrlgraph::dataset::{arch1, arch2, Arch1Config, Arch2Config};
            let (data, out) = match which {
                DatasetCmd::Arch1 {
                    controller,
                    samples,
                    seed,
                    scenario,
                    out,
                } => {
                    let mut c = Arch1Config::paper(&controller);
                    (c.samples, c.seed, c.scenario) = (samples, seed, scenario);
                    (arch1(&c), out)
                }
                DatasetCmd::Arch2 { samples, seed, out } => {
                    let mut c = Arch2Config::paper();
                    (c.samples, c.seed) = (samples, seed);
                    (arch2(&c), out)
                }
            };
            match data.and_then(|d| d.write(&out).map(|p| (d, p))) {
                Ok((d, p)) => {
                    println!(
                        "{}: {} samples → {} (sha256 {})",
                        d.name,
                        d.len(),
                        p.display(),
                        d.sha256()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Cmd::Nn { cmd } => ctrlgraph::nn::main(cmd),
        Cmd::Sweep {
            file,
            shard,
            out,
            threads,
        } => {
            let shard = match shard
                .as_deref()
                .map(ctrlgraph::sweep::Shard::parse)
                .transpose()
            {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let plan = match ctrlgraph::sweep::load(&file) {
                Ok(p) => p,
                Err(d) => {
                    eprint!("{}", d.render(color()));
                    return ExitCode::from(1);
                }
            };
            match ctrlgraph::sweep::run(&plan, shard, threads, &out) {
                Ok(n) => {
                    println!(
                        "{}: {n} of {} jobs ({} points × {} scenarios × {} seeds) → {}",
                        plan.sweep.name,
                        plan.jobs(),
                        plan.points.len(),
                        plan.sweep.scenarios.len(),
                        plan.sweep.seeds,
                        out.join("results.csv").display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Cmd::Bench {
            file,
            ticks,
            repeats,
            scenario,
            json,
        } => match ctrlgraph::bench::bench(&file, scenario.as_deref(), ticks, repeats) {
            Ok(b) if json => {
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
                ExitCode::SUCCESS
            }
            Ok(b) => {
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
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                ExitCode::from(1)
            }
        },
        Cmd::Merge { out, shards } => match ctrlgraph::sweep::merge(&out, &shards) {
            Ok(n) => {
                println!(
                    "merged {n} jobs from {} shards → {}",
                    shards.len(),
                    out.join("results.csv").display()
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        Cmd::Reproduce {
            out,
            quick,
            experiment,
            threads,
        } => {
            let mut command = format!(
                "ctrlgraph reproduce --experiment {} --out {}",
                experiment.display(),
                out.display()
            );
            if quick {
                command.push_str(" --quick");
            }
            match ctrlgraph::report::reproduce(&experiment, &out, quick, threads, &command) {
                Ok(w) => {
                    println!(
                        "wrote {} ({} tables as CSV, {} figure files) — open it in a Markdown viewer",
                        w.report.display(),
                        w.csv.len(),
                        w.figures.len()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(1)
                }
            }
        }
        Cmd::Compare { reference, runs } => {
            let read = |p: &PathBuf| -> Result<(String, f64), String> {
                let f = if p.is_dir() {
                    p.join("summary.json")
                } else {
                    p.clone()
                };
                let t = std::fs::read_to_string(&f)
                    .map_err(|e| format!("cannot read {}: {e}", f.display()))?;
                let v: serde_json::Value = serde_json::from_str(&t)
                    .map_err(|e| format!("{}: not a summary.json: {e}", f.display()))?;
                let mae = v["metrics"]["mae_m"].as_f64().ok_or_else(|| {
                    format!(
                        "{}: no metrics.mae_m (was the diagram run with a TrackingError metric?)",
                        f.display()
                    )
                })?;
                Ok((v["diagram"].as_str().unwrap_or("?").to_string(), mae))
            };
            let (rname, rmae) = match read(&reference) {
                Ok(x) => x,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(1);
                }
            };
            println!("reference {rname}: MAE {rmae:.6} m");
            for r in &runs {
                match read(r) {
                    Ok((n, m)) => {
                        println!("{n}: MAE {m:.6} m, I% = {:.2}", (1.0 - m / rmae) * 100.0)
                    }
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(1);
                    }
                }
            }
            ExitCode::SUCCESS
        }
    }
}
