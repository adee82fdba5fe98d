//! Hyper-parameters, normalisation, the mini-batch training loop and its metrics.

use crate::model::Mlp;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer, RmsPropConfig};
use burn::prelude::*;
use ctrlgraph::campaign::dataset::Dataset;
use ctrlgraph_blocks::neural::export::Normalization;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::io::IsTerminal;

/// The optimiser and its parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "name")]
pub enum Optimizer {
    /// RMSprop, Keras semantics: `v ← ρ v + (1 − ρ) g²`, `θ ← θ − lr · g / (√v + ε)`, no momentum, not centred.
    RmsProp {
        /// Smoothing constant ρ (Keras `rho`, burn `alpha`).
        rho: f32,
        /// ε, added outside the square root (as Keras/TF 2 `RMSprop` and burn do).
        epsilon: f32,
    },
    /// Adam: `θ ← θ − lr · m̂ / (√v̂ + ε)` (burn's form; Keras adds ε to √v before the bias correction, a difference
    /// of order ε).
    Adam {
        /// β₁.
        beta_1: f32,
        /// β₂.
        beta_2: f32,
        /// ε.
        epsilon: f32,
    },
}

/// Everything that defines a training run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrainConfig {
    /// Layer widths, input first (`[8, 80, 50, 30, 4]`).
    pub layers: Vec<usize>,
    /// Dropout probability after every hidden ReLU during training (0 = none).
    pub dropout: f64,
    /// Optimiser.
    pub optimizer: Optimizer,
    /// Learning rate.
    pub lr: f64,
    /// Epochs.
    pub epochs: usize,
    /// Mini-batch size (the last batch of an epoch may be smaller, as in Keras).
    pub batch: usize,
    /// Seed of the weights, the per-epoch shuffles and the dropout masks (and of burn's device).
    pub seed: u64,
    /// Loss (always MSE on the normalised targets).
    pub loss: String,
    /// Weight initialisation.
    pub init: String,
}

impl TrainConfig {
    /// Table 1 (Architecture 1): 8 → 80 → 50 → 30 → 4, ReLU, dropout 25 %, RMSprop lr 0.008 (ρ = 0.9, ε = 1e-7, no
    /// momentum), MSE, Xavier, zero biases, 30 epochs, batch 32.
    pub fn table1(seed: u64) -> Self {
        TrainConfig {
            layers: vec![8, 80, 50, 30, 4],
            dropout: 0.25,
            optimizer: Optimizer::RmsProp {
                rho: 0.9,
                epsilon: 1e-7,
            },
            lr: 0.008,
            epochs: 30,
            batch: 32,
            seed,
            loss: "mse".into(),
            init: "glorot_uniform weights, zero biases".into(),
        }
    }

    /// Table 2 (Architecture 2): 2 → 50 → 25 → 2, ReLU, Adam lr 0.001 (β = 0.9/0.999, ε = 1e-7), MSE, Xavier,
    /// zero biases, 30 epochs, batch 32, no dropout.
    pub fn table2(seed: u64) -> Self {
        TrainConfig {
            layers: vec![2, 50, 25, 2],
            dropout: 0.0,
            optimizer: Optimizer::Adam {
                beta_1: 0.9,
                beta_2: 0.999,
                epsilon: 1e-7,
            },
            lr: 0.001,
            epochs: 30,
            batch: 32,
            seed,
            loss: "mse".into(),
            init: "glorot_uniform weights, zero biases".into(),
        }
    }

    fn optimizer(&self) -> ModuleOptimizer {
        match self.optimizer {
            Optimizer::RmsProp { rho, epsilon } => RmsPropConfig::new()
                .with_alpha(rho)
                .with_momentum(0.0)
                .with_epsilon(epsilon)
                .with_centered(false)
                .init(),
            Optimizer::Adam {
                beta_1,
                beta_2,
                epsilon,
            } => AdamConfig::new()
                .with_beta_1(beta_1)
                .with_beta_2(beta_2)
                .with_epsilon(epsilon)
                .init(),
        }
    }
}

/// Mean/std of every column of the training rows (a std below 1e-9 is replaced by 1).
pub fn normalization(data: &Dataset, train: &[usize]) -> Normalization {
    let (in_mean, in_std) = column_stats(&data.inputs, train, data.input_names.len());
    let (out_mean, out_std) = column_stats(&data.targets, train, data.target_names.len());
    Normalization {
        in_mean,
        in_std,
        out_mean,
        out_std,
    }
}

fn column_stats(rows: &[Vec<f64>], train: &[usize], width: usize) -> (Vec<f32>, Vec<f32>) {
    let n = train.len().max(1) as f64;
    let mean: Vec<f64> = (0..width)
        .map(|j| train.iter().map(|&i| rows[i][j]).sum::<f64>() / n)
        .collect();
    let std: Vec<f64> = (0..width)
        .map(|j| {
            let v = train
                .iter()
                .map(|&i| (rows[i][j] - mean[j]).powi(2))
                .sum::<f64>()
                / n;
            if v.sqrt() > 1e-9 {
                v.sqrt()
            } else {
                1.0
            }
        })
        .collect();
    (
        mean.iter().map(|&x| x as f32).collect(),
        std.iter().map(|&x| x as f32).collect(),
    )
}

/// Normalised network input of row `i`, as f32 (the same arithmetic the `Onnx` block does, in f64, then rounded).
pub fn norm_input(data: &Dataset, norm: &Normalization, i: usize) -> Vec<f32> {
    data.inputs[i]
        .iter()
        .zip(&norm.in_mean)
        .zip(&norm.in_std)
        .map(|((&x, &m), &s)| ((x - m as f64) / s as f64) as f32)
        .collect()
}

fn norm_target(data: &Dataset, norm: &Normalization, i: usize) -> Vec<f32> {
    data.targets[i]
        .iter()
        .zip(&norm.out_mean)
        .zip(&norm.out_std)
        .map(|((&x, &m), &s)| ((x - m as f64) / s as f64) as f32)
        .collect()
}

/// MSE and MAE over every output of every sample, in the targets' units (N, m, m/s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Errors {
    /// Mean squared error.
    pub mse: f64,
    /// Mean absolute error.
    pub mae: f64,
}

/// Metrics after one epoch.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpochMetrics {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training loss over the epoch's batches (MSE on normalised targets, with dropout).
    pub loss: f64,
    /// Training split, evaluation mode.
    pub train: Errors,
    /// Test split, evaluation mode.
    pub test: Errors,
}

/// A trained network and its history.
pub struct Trained {
    /// The network (its parameters are on the autodiff device).
    pub model: Mlp,
    /// Normalisation from the training split.
    pub norm: Normalization,
    /// One entry per epoch.
    pub history: Vec<EpochMetrics>,
    /// Training and test rows.
    pub train_rows: Vec<usize>,
    /// Test rows.
    pub test_rows: Vec<usize>,
}

impl Trained {
    /// Metrics of the last epoch.
    pub fn last(&self) -> &EpochMetrics {
        self.history.last().expect("at least one epoch")
    }
}

/// The burn device: the flex (pure-Rust CPU) backend under autodiff.
pub fn device() -> Device {
    Device::flex().autodiff()
}

fn batch_tensor(rows: &[Vec<f32>], device: &Device) -> Tensor<2> {
    let w = rows.first().map_or(0, |r| r.len());
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    Tensor::from_data(TensorData::new(flat, [rows.len(), w]), device)
}

/// Raw (normalised-space) outputs of the network in evaluation mode (no dropout) for `rows`, row-major.
pub fn predict_raw(model: &Mlp, data: &Dataset, norm: &Normalization, rows: &[usize]) -> Vec<f32> {
    let m = model.valid();
    let dev = m.layers[0].weight.val().device();
    let mut out = Vec::with_capacity(rows.len() * norm.out_mean.len());
    for chunk in rows.chunks(1024) {
        let x: Vec<Vec<f32>> = chunk.iter().map(|&i| norm_input(data, norm, i)).collect();
        let y = m.forward(batch_tensor(&x, &dev), None);
        out.extend(y.into_data().try_to_vec::<f32>().expect("f32 outputs"));
    }
    out
}

/// De-normalises raw outputs: `y·out_std + out_mean`, in f64.
pub fn denormalize(raw: &[f32], norm: &Normalization) -> Vec<f64> {
    let k = norm.out_mean.len();
    raw.iter()
        .enumerate()
        .map(|(j, &y)| y as f64 * norm.out_std[j % k] as f64 + norm.out_mean[j % k] as f64)
        .collect()
}

/// MSE/MAE of the model on `rows`, in the targets' units.
pub fn evaluate(model: &Mlp, data: &Dataset, norm: &Normalization, rows: &[usize]) -> Errors {
    if rows.is_empty() {
        return Errors::default();
    }
    let pred = denormalize(&predict_raw(model, data, norm, rows), norm);
    let k = norm.out_mean.len();
    let (mut se, mut ae) = (0.0, 0.0);
    for (r, &i) in rows.iter().enumerate() {
        for j in 0..k {
            let e = pred[r * k + j] - data.targets[i][j];
            se += e * e;
            ae += e.abs();
        }
    }
    let n = (rows.len() * k) as f64;
    Errors {
        mse: se / n,
        mae: ae / n,
    }
}

/// Trains a network on `data`'s training split. Deterministic given `cfg.seed`: the weights, every epoch's
/// shuffle and every dropout mask come from ChaCha8 streams seeded by it. With `verbose`, one progress bar per
/// epoch (on stderr, hidden when it is not a terminal) and one metrics line per epoch on stdout.
pub fn train(cfg: &TrainConfig, data: &Dataset, verbose: bool) -> Result<Trained, String> {
    let n_in = data.input_names.len();
    let n_out = data.target_names.len();
    if cfg.layers.first() != Some(&n_in) || cfg.layers.last() != Some(&n_out) {
        return Err(format!(
            "network {:?} does not fit the data set {} ({n_in} inputs, {n_out} targets)",
            cfg.layers, data.name
        ));
    }
    let train_rows = data.split_indices(false);
    let test_rows = data.split_indices(true);
    if train_rows.is_empty() {
        return Err(format!("{}: empty training split", data.name));
    }
    let norm = normalization(data, &train_rows);
    let x: Vec<Vec<f32>> = (0..data.len())
        .map(|i| norm_input(data, &norm, i))
        .collect();
    let y: Vec<Vec<f32>> = (0..data.len())
        .map(|i| norm_target(data, &norm, i))
        .collect();

    let device = device();
    device.seed(cfg.seed);
    let mut init_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5348_5546_464c_4521);
    let mut dropout_rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x4452_4f50_4f55_5421);
    let mut model = Mlp::init(&cfg.layers, &mut init_rng, &device);
    let mut optim = cfg.optimizer();
    let style = ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} batches, loss {msg}")
        .expect("template")
        .progress_chars("=> ");
    let mut history = Vec::with_capacity(cfg.epochs);
    let mut order = train_rows.clone();
    let batches = order.len().div_ceil(cfg.batch);
    for epoch in 1..=cfg.epochs {
        order.shuffle(&mut shuffle_rng);
        let bar = if verbose && std::io::stderr().is_terminal() {
            ProgressBar::new(batches as u64)
        } else {
            ProgressBar::with_draw_target(Some(batches as u64), ProgressDrawTarget::hidden())
        };
        bar.set_style(style.clone());
        bar.set_prefix(format!("{} epoch {epoch}/{}", data.name, cfg.epochs));
        let mut loss_sum = 0.0;
        for b in order.chunks(cfg.batch) {
            let xb: Vec<Vec<f32>> = b.iter().map(|&i| x[i].clone()).collect();
            let yb: Vec<Vec<f32>> = b.iter().map(|&i| y[i].clone()).collect();
            let pred = model.forward(
                batch_tensor(&xb, &device),
                Some((&mut dropout_rng, cfg.dropout)),
            );
            let diff = pred - batch_tensor(&yb, &device);
            let loss = (diff.clone() * diff).mean();
            let l: f32 = loss.clone().into_scalar();
            loss_sum += l as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(cfg.lr, model, grads);
            bar.set_message(format!("{l:.5}"));
            bar.inc(1);
        }
        bar.finish_and_clear();
        let m = EpochMetrics {
            epoch,
            loss: loss_sum / batches as f64,
            train: evaluate(&model, data, &norm, &train_rows),
            test: evaluate(&model, data, &norm, &test_rows),
        };
        if verbose {
            println!(
                "{} epoch {epoch:>2}/{}: loss {:.5} | train MSE {:.3e} MAE {:.3e} | test MSE {:.3e} MAE {:.3e}",
                data.name, cfg.epochs, m.loss, m.train.mse, m.train.mae, m.test.mse, m.test.mae
            );
        }
        history.push(m);
    }
    Ok(Trained {
        model,
        norm,
        history,
        train_rows,
        test_rows,
    })
}
