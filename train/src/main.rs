//! `ctrlgraph-train`: regenerate the shipped neural networks (docs/training.md).
//!
//! ```sh
//! cargo run --release -p ctrlgraph-train -- all --out graphs/models
//! cargo run --release -p ctrlgraph-train -- arch1 --controller rlqr
//! cargo run --release -p ctrlgraph-train -- arch2
//! cargo run --release -p ctrlgraph-train -- correction --controller all [--with-arch2]
//! ```

use clap::{Args, Parser, Subcommand};
use ctrlgraph::campaign::correction::CorrectionOverrides;
use ctrlgraph_train::pipeline::{build_all, Options, Spec};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "ctrlgraph-train",
    version,
    about = "Train the paper's DNNs on simulator data sets and export them to ONNX"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Args, Clone)]
struct Common {
    /// Folder of the .onnx files and manifest.json.
    #[arg(long, default_value = "graphs/models")]
    out: PathBuf,
    /// Folder of the generated CSV data sets.
    #[arg(long, default_value = "target/datasets")]
    data: PathBuf,
    /// Folder that receives a copy of every data set's meta.json.
    #[arg(long, default_value = "graphs/datasets")]
    meta_dir: PathBuf,
    /// Do not copy the meta.json files to --meta-dir.
    #[arg(long)]
    no_meta: bool,
    /// Seed of the data sets and of the trainings.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Samples per data set (default: the paper's 10 000 for Arch 1, 2000 for Arch 2).
    #[arg(long)]
    samples: Option<usize>,
    /// Epochs (default: the paper's 30).
    #[arg(long)]
    epochs: Option<usize>,
    /// No progress bars or per-epoch lines.
    #[arg(long)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// Every shipped model: arch1_*, arch2, arch1c_* and arch12c_*.onnx, datasets included.
    All(Common),
    /// One Architecture-1 model (Table 1), for one standalone controller.
    Arch1 {
        /// Controller: rlqr, lqr, pid or fl.
        #[arg(long, value_parser = ctrlgraph::campaign::dataset::CONTROLLERS)]
        controller: String,
        #[command(flatten)]
        common: Common,
    },
    /// The Architecture-2 model (Table 2).
    Arch2(Common),
    /// Architecture 1's correction network for one controller (arch1c_<c>.onnx), or with --with-arch2 the one of
    /// Architecture 1+2 (arch12c_<c>.onnx); --controller all: every controller.
    Correction {
        /// Controller: rlqr, lqr, pid, fl or all.
        #[arg(long)]
        controller: String,
        /// The network of Architecture 1+2 (learnt on the controller with the Architecture 2 compensation).
        #[arg(long)]
        with_arch2: bool,
        #[command(flatten)]
        overrides: CorrectionOverrides,
        #[command(flatten)]
        common: Common,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut correction = CorrectionOverrides::default();
    let (specs, c) = match cli.cmd {
        Cmd::All(c) => (Spec::all(), c),
        Cmd::Arch1 { controller, common } => (vec![Spec::Arch1(controller)], common),
        Cmd::Arch2(c) => (vec![Spec::Arch2], c),
        Cmd::Correction {
            controller,
            with_arch2,
            overrides,
            common,
        } => {
            correction = overrides;
            let specs = if controller == "all" {
                Spec::corrections(with_arch2)
            } else if ctrlgraph::campaign::dataset::CONTROLLERS.contains(&controller.as_str()) {
                vec![Spec::Correction {
                    controller,
                    with_arch2,
                }]
            } else {
                eprintln!("error: --controller {controller}: expected rlqr, lqr, pid, fl or all");
                return ExitCode::from(2);
            };
            (specs, common)
        }
    };
    let opts = Options {
        out: c.out,
        data: c.data,
        meta_dir: (!c.no_meta).then_some(c.meta_dir),
        seed: c.seed,
        samples: c.samples,
        epochs: c.epochs,
        verbose: !c.quiet,
        correction,
    };
    let t0 = Instant::now();
    match build_all(&specs, &opts) {
        Ok(m) => {
            println!(
                "{:<13} {:>12} {:>12} {:>12} {:>12} {:>10}",
                "model", "train MSE", "train MAE", "test MSE", "test MAE", "round trip"
            );
            for (name, e) in m["models"].as_object().into_iter().flatten() {
                let f = |k: &str, s: &str| e["final"][k][s].as_f64().unwrap_or(f64::NAN);
                println!(
                    "{name:<13} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>10.1e}",
                    f("train", "mse"),
                    f("train", "mae"),
                    f("test", "mse"),
                    f("test", "mae"),
                    e["round_trip"]["max_abs_error_denormalized"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                );
            }
            println!(
                "{} model{} in {:.1} s → {}",
                specs.len(),
                if specs.len() == 1 { "" } else { "s" },
                t0.elapsed().as_secs_f64(),
                opts.out.join("manifest.json").display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
