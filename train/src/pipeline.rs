//! Data set → training → ONNX → round-trip check → manifest entry.

use crate::trainer::{self, Errors, TrainConfig, Trained};
use ctrlgraph::campaign::correction::{self, CorrectionConfig, CorrectionOverrides};
use ctrlgraph::campaign::dataset::{self, Arch1Config, Arch2Config, Dataset};
use ctrlgraph_blocks::neural::export::mlp_to_onnx;
use ctrlgraph_blocks::neural::onnx::OnnxModel;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Largest accepted difference between burn's and tract's outputs on the test split.
pub const ROUND_TRIP_TOLERANCE: f64 = 1e-5;

/// Which model to build.
#[derive(Clone, Debug, PartialEq)]
pub enum Spec {
    /// Architecture 1 for one standalone controller (`arch1_<controller>.onnx`).
    Arch1(String),
    /// Architecture 2, shared by every controller (`arch2.onnx`).
    Arch2,
    /// Architecture 1's correction network for one controller (`arch1c_<c>.onnx`), or with `with_arch2` the one of
    /// Architecture 1+2 (`arch12c_<c>.onnx`), learnt from the iterative-learning oracle's offsets.
    Correction {
        /// Controller.
        controller: String,
        /// Learnt on the Architecture 2 controller (the diagram `graphs/arch12/<c>.ron`).
        with_arch2: bool,
    },
}

impl Spec {
    /// Every shipped model: one literal Arch-1 network per controller, the Arch-2 network, then the correction
    /// networks of Architecture 1 and of Architecture 1+2 (which flies the Arch-2 network, so it comes after it).
    pub fn all() -> Vec<Spec> {
        dataset::CONTROLLERS
            .iter()
            .map(|c| Spec::Arch1(c.to_string()))
            .chain([Spec::Arch2])
            .chain(Spec::corrections(false))
            .chain(Spec::corrections(true))
            .collect()
    }

    /// The correction network of every controller, for Architecture 1 or (`with_arch2`) Architecture 1+2.
    pub fn corrections(with_arch2: bool) -> Vec<Spec> {
        dataset::CONTROLLERS
            .iter()
            .map(|c| Spec::Correction {
                controller: c.to_string(),
                with_arch2,
            })
            .collect()
    }

    /// Model name (also the data set's and the file's stem).
    pub fn name(&self) -> String {
        match self {
            Spec::Arch1(c) => format!("arch1_{c}"),
            Spec::Arch2 => "arch2".into(),
            Spec::Correction {
                controller,
                with_arch2,
            } => CorrectionConfig::shipped(controller, *with_arch2).name(),
        }
    }
}

/// Options shared by every model.
#[derive(Clone, Debug)]
pub struct Options {
    /// Folder of the `.onnx` files and `manifest.json`.
    pub out: PathBuf,
    /// Folder of the generated CSV data sets (and their `meta.json`).
    pub data: PathBuf,
    /// Extra folder that receives a copy of every `meta.json` (the shipped `graphs/datasets/`), if any.
    pub meta_dir: Option<PathBuf>,
    /// Seed of the data set and of the training.
    pub seed: u64,
    /// Sample count override (default: the paper's 10 000 / 2000).
    pub samples: Option<usize>,
    /// Epoch override (default: the paper's 30).
    pub epochs: Option<usize>,
    /// Progress bars and per-epoch lines.
    pub verbose: bool,
    /// Correction networks only: the training worlds, flights per path and world, and whether the gusts keep
    /// their scenario's times (defaults: the shipped set, [`CorrectionConfig::shipped`]).
    pub correction: CorrectionOverrides,
}

/// The data set of `spec` with `opts`' overrides.
pub fn make_dataset(spec: &Spec, opts: &Options) -> Result<Dataset, String> {
    match spec {
        Spec::Arch1(c) => {
            let mut cfg = Arch1Config::paper(c);
            cfg.seed = opts.seed;
            if let Some(n) = opts.samples {
                cfg.samples = n;
            }
            dataset::arch1(&cfg)
        }
        Spec::Arch2 => {
            let mut cfg = Arch2Config::paper();
            cfg.seed = opts.seed;
            if let Some(n) = opts.samples {
                cfg.samples = n;
            }
            dataset::arch2(&cfg)
        }
        Spec::Correction {
            controller,
            with_arch2,
        } => {
            let mut cfg = CorrectionConfig::shipped(controller, *with_arch2);
            // The training seeds stay apart from the evaluation seeds 0..4 whatever `--seed` is.
            cfg.seed = correction::FIRST_TRAINING_SEED + opts.seed;
            cfg.work = opts.data.join("ilc");
            if let Some(n) = opts.samples {
                cfg.samples = n;
            }
            opts.correction.apply(&mut cfg);
            correction::correction(&cfg)
        }
    }
}

/// The training configuration of `spec` (Table 1 or Table 2) with `opts`' overrides.
pub fn train_config(spec: &Spec, opts: &Options) -> TrainConfig {
    let mut cfg = match spec {
        Spec::Arch1(_) => TrainConfig::table1(opts.seed),
        Spec::Arch2 => TrainConfig::table2(opts.seed),
        // Table 1 but for the input width: 4 features (q̇ᵈ, q̈ᵈ in x and y) instead of the literal 8.
        Spec::Correction { .. } => TrainConfig {
            layers: vec![4, 80, 50, 30, 4],
            ..TrainConfig::table1(opts.seed)
        },
    };
    if let Some(e) = opts.epochs {
        cfg.epochs = e;
    }
    cfg
}

/// Result of the round-trip check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundTrip {
    /// Max |burn − tract| of the raw (normalised-space) outputs on the test split.
    pub max_raw: f64,
    /// Max |burn − tract| of the de-normalised outputs (the `Onnx` block with `normalize`), in target units.
    pub max_denormalized: f64,
    /// Rows compared.
    pub rows: usize,
}

/// Loads `path` with the `Onnx` block's loader (tract) and compares its outputs with burn's (evaluation mode) on
/// the test split (the training split when there is no test split). Fails when a difference exceeds
/// [`ROUND_TRIP_TOLERANCE`].
pub fn round_trip(path: &Path, t: &Trained, data: &Dataset) -> Result<RoundTrip, String> {
    let rows = if t.test_rows.is_empty() {
        &t.train_rows
    } else {
        &t.test_rows
    };
    let k = t.norm.out_mean.len();
    let raw = trainer::predict_raw(&t.model, data, &t.norm, rows);
    let den = trainer::denormalize(&raw, &t.norm);
    let model = OnnxModel::load(path)?;
    let mut runner = model.runner(data.input_names.len())?;
    let (mut max_raw, mut max_den) = (0.0f64, 0.0f64);
    let mut y = vec![0.0; k];
    for (r, &i) in rows.iter().enumerate() {
        let u: Vec<f64> = trainer::norm_input(data, &t.norm, i)
            .iter()
            .map(|&v| v as f64)
            .collect();
        runner.run(&u, &mut y, false)?;
        for j in 0..k {
            max_raw = max_raw.max((y[j] - raw[r * k + j] as f64).abs());
        }
        runner.run(&data.inputs[i], &mut y, true)?;
        for j in 0..k {
            max_den = max_den.max((y[j] - den[r * k + j]).abs());
        }
    }
    let rt = RoundTrip {
        max_raw,
        max_denormalized: max_den,
        rows: rows.len(),
    };
    if !(max_raw <= ROUND_TRIP_TOLERANCE && max_den <= ROUND_TRIP_TOLERANCE) {
        return Err(format!(
            "{}: ONNX round trip failed: max |burn − tract| = {max_raw:e} (raw), {max_den:e} (de-normalised) > {ROUND_TRIP_TOLERANCE:e}",
            path.display()
        ));
    }
    Ok(rt)
}

fn errors_json(e: &Errors) -> Value {
    json!({ "mse": e.mse, "mae": e.mae })
}

/// Builds one model: generates and writes its data set, trains, exports `<out>/<name>.onnx`, checks the round
/// trip, and returns its manifest entry.
pub fn build(spec: &Spec, opts: &Options) -> Result<Value, String> {
    let name = spec.name();
    let t0 = Instant::now();
    let data = make_dataset(spec, opts)?;
    let csv = data.write(&opts.data)?;
    let meta = data.meta();
    if let Some(dir) = &opts.meta_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let p = dir.join(format!("{name}.meta.json"));
        std::fs::write(
            &p,
            serde_json::to_string_pretty(&meta).expect("json") + "\n",
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
    }
    let data_s = t0.elapsed().as_secs_f64();
    if opts.verbose {
        println!(
            "{name}: {} samples ({} train / {} test) → {} in {data_s:.1} s",
            data.len(),
            data.split_indices(false).len(),
            data.split_indices(true).len(),
            csv.display()
        );
    }
    let cfg = train_config(spec, opts);
    let t1 = Instant::now();
    let trained = trainer::train(&cfg, &data, opts.verbose)?;
    let train_s = t1.elapsed().as_secs_f64();
    let last = trained.last().clone();
    let metadata: Vec<(String, String)> = vec![
        ("ctrlgraph.model".into(), name.clone()),
        (
            "ctrlgraph.dataset_sha256".into(),
            meta["csv_sha256"].as_str().unwrap_or("").to_string(),
        ),
        ("ctrlgraph.seed".into(), opts.seed.to_string()),
        ("ctrlgraph.inputs".into(), data.input_names.join(",")),
        ("ctrlgraph.outputs".into(), data.target_names.join(",")),
        (
            "ctrlgraph.trainer".into(),
            format!("ctrlgraph-train {}", env!("CARGO_PKG_VERSION")),
        ),
    ];
    let bytes = mlp_to_onnx(&trained.model.to_dense(), Some(&trained.norm), &metadata)?;
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| format!("cannot create {}: {e}", opts.out.display()))?;
    let file = opts.out.join(format!("{name}.onnx"));
    std::fs::write(&file, &bytes).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
    let rt = round_trip(&file, &trained, &data)?;
    if opts.verbose {
        println!(
            "{name}: test MSE {:.4e} MAE {:.4e} (train MSE {:.4e} MAE {:.4e}); round trip max |Δ| {:.2e} raw, {:.2e} de-normalised → {} ({} bytes, trained in {train_s:.1} s)",
            last.test.mse,
            last.test.mae,
            last.train.mse,
            last.train.mae,
            rt.max_raw,
            rt.max_denormalized,
            file.display(),
            bytes.len()
        );
    }
    Ok(json!({
        "file": format!("{name}.onnx"),
        "onnx_sha256": dataset::hex_sha256(&bytes),
        "bytes": bytes.len(),
        "inputs": data.input_names,
        "outputs": data.target_names,
        "dataset": {
            "name": name,
            "csv_sha256": meta["csv_sha256"],
            "samples": data.len(),
            "train": trained.train_rows.len(),
            "test": trained.test_rows.len(),
            "meta": meta,
        },
        "seed": opts.seed,
        "hyperparameters": cfg,
        "epochs": cfg.epochs,
        "final": { "loss": last.loss, "train": errors_json(&last.train), "test": errors_json(&last.test) },
        "history": trained.history,
        "round_trip": {
            "tolerance": ROUND_TRIP_TOLERANCE,
            "rows": rt.rows,
            "max_abs_error_raw": rt.max_raw,
            "max_abs_error_denormalized": rt.max_denormalized,
        },
        "seconds": { "dataset": data_s, "training": train_s },
    }))
}

/// Builds `specs` in turn and writes (or updates, keeping other models' entries) `<out>/manifest.json`.
pub fn build_all(specs: &[Spec], opts: &Options) -> Result<Value, String> {
    let path = opts.out.join("manifest.json");
    let mut manifest: Value = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .filter(|v: &Value| v["models"].is_object())
        .unwrap_or_else(|| json!({ "models": {} }));
    for spec in specs {
        let entry = build(spec, opts)?;
        manifest["models"][spec.name()] = entry;
    }
    manifest["generator"] = json!(format!("ctrlgraph-train {}", env!("CARGO_PKG_VERSION")));
    manifest["regenerate"] =
        json!("cargo run --release -p ctrlgraph-train -- all --out graphs/models");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&manifest).expect("json") + "\n",
    )
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(manifest)
}
