//! `ctrlgraph dataset arch1|arch2|correction`: training data sets from the simulator.

use super::{Failure, Outcome};
use ctrlgraph::campaign::correction::{correction, CorrectionConfig, CorrectionOverrides};
use ctrlgraph::campaign::dataset::{arch1, arch2, Arch1Config, Arch2Config, CONTROLLERS};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Subcommand)]
pub enum Args {
    /// Architecture 1 (paper §6.4.1): circle flights, (q̄_i, q̄_{i+1}) → q̄ᵈ_i.
    Arch1 {
        /// Standalone controller (graphs/standalone/NAME.ron).
        #[arg(long, value_parser = CONTROLLERS)]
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
    /// Architecture 1's correction network: reference offsets learnt by the iterative-learning oracle on eight
    /// paths in three worlds (gusts shifted in time per flight), (q̇ᵈ, q̈ᵈ) → (δ, δ') in x and y.
    Correction {
        /// Controller (graphs/arch1/NAME.ron, or graphs/arch12/NAME.ron with --with-arch2).
        #[arg(long, value_parser = CONTROLLERS)]
        controller: String,
        /// Learn the offset for Architecture 1+2 (the controller with the disturbance compensation).
        #[arg(long)]
        with_arch2: bool,
        /// Number of samples.
        #[arg(long, default_value_t = 10_000)]
        samples: usize,
        /// Seed: the oracle flies seeds 100+SEED..100+SEED+4 (evaluation uses 0..4); the split uses 100+SEED.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        overrides: CorrectionOverrides,
        /// Output folder (arch1c_<controller>.csv and .meta.json; the learnt offsets under ilc/).
        #[arg(long)]
        out: PathBuf,
    },
}

impl Args {
    pub fn execute(self) -> Outcome {
        let (data, out) = match self {
            Args::Arch1 {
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
            Args::Correction {
                controller,
                with_arch2,
                samples,
                seed,
                overrides,
                out,
            } => {
                let mut c = CorrectionConfig::shipped(&controller, with_arch2);
                overrides.apply(&mut c);
                (c.samples, c.work) = (samples, out.join("ilc"));
                c.seed = ctrlgraph::campaign::correction::FIRST_TRAINING_SEED + seed;
                (correction(&c), out)
            }
            Args::Arch2 { samples, seed, out } => {
                let mut c = Arch2Config::paper();
                (c.samples, c.seed) = (samples, seed);
                (arch2(&c), out)
            }
        };
        let (d, p) = data
            .and_then(|d| d.write(&out).map(|p| (d, p)))
            .map_err(|e| Failure::Error(format!("error: {e}")))?;
        println!(
            "{}: {} samples → {} (sha256 {})",
            d.name,
            d.len(),
            p.display(),
            d.sha256()
        );
        Ok(ExitCode::SUCCESS)
    }
}
