//! The dense ReLU network of Tables 1–2, as a burn module.

use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::relu;
use ctrlgraph_blocks::neural::export::Dense;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A multi-layer perceptron: `Linear → ReLU (→ dropout)` for every hidden layer, a linear output layer.
#[derive(Module, Debug)]
pub struct Mlp {
    /// The layers, input first. burn's `Linear` stores its weight as `[inputs, outputs]` and computes `x·W + b`.
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// A network with layer widths `sizes` (`[8, 80, 50, 30, 4]`): Xavier/Glorot-uniform weights
    /// `U(−a, a)`, `a = √(6/(fan_in + fan_out))` (Keras' `glorot_uniform`), drawn from `rng`, and biases set to zero
    /// explicitly (Keras' `zeros`).
    pub fn init(sizes: &[usize], rng: &mut ChaCha8Rng, device: &Device) -> Mlp {
        assert!(
            sizes.len() >= 2,
            "an MLP needs an input and an output width"
        );
        let layers = sizes
            .windows(2)
            .map(|w| {
                let (fan_in, fan_out) = (w[0], w[1]);
                let a = (6.0 / (fan_in + fan_out) as f64).sqrt();
                let weights: Vec<f32> = (0..fan_in * fan_out)
                    .map(|_| rng.random_range(-a..a) as f32)
                    .collect();
                Linear {
                    weight: Param::from_data(TensorData::new(weights, [fan_in, fan_out]), device),
                    bias: Some(Param::from_data(
                        TensorData::new(vec![0.0f32; fan_out], [fan_out]),
                        device,
                    )),
                }
            })
            .collect();
        Mlp { layers }
    }

    /// Forward pass on a `[batch, inputs]` tensor. With `dropout = Some((rng, p))` (training), each hidden
    /// activation is zeroed with probability `p` and the survivors scaled by `1/(1 − p)` (inverted dropout, as
    /// Keras' `Dropout`), the masks drawn from `rng`; with `None` (evaluation) there is no dropout.
    pub fn forward(&self, x: Tensor<2>, mut dropout: Option<(&mut ChaCha8Rng, f64)>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut h = x;
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h);
            if i < last {
                h = relu(h);
                if let Some((rng, p)) = dropout.as_mut() {
                    if *p > 0.0 {
                        let [b, w] = h.dims();
                        let keep = 1.0 / (1.0 - *p) as f32;
                        let mask: Vec<f32> = (0..b * w)
                            .map(|_| if rng.random::<f64>() < *p { 0.0 } else { keep })
                            .collect();
                        let dev = h.device();
                        h = h.mul(Tensor::from_data(TensorData::new(mask, [b, w]), &dev));
                    }
                }
            }
        }
        h
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers[0].weight.val().dims()[0]
    }

    /// The layers in the exporter's layout (`weights` row-major `[outputs][inputs]`, ReLU on every hidden layer).
    pub fn to_dense(&self) -> Vec<Dense> {
        let last = self.layers.len() - 1;
        self.layers
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let w = l.weight.val();
                let [inputs, outputs] = w.dims();
                let wv: Vec<f32> = w.into_data().try_to_vec().expect("f32 weights");
                let mut weights = vec![0.0f32; inputs * outputs];
                for r in 0..inputs {
                    for c in 0..outputs {
                        weights[c * inputs + r] = wv[r * outputs + c];
                    }
                }
                let bias = match &l.bias {
                    Some(b) => b.val().into_data().try_to_vec().expect("f32 biases"),
                    None => vec![0.0; outputs],
                };
                Dense {
                    inputs,
                    outputs,
                    weights,
                    bias,
                    relu: i < last,
                }
            })
            .collect()
    }

    /// Every parameter, flattened in layer order (weights then bias): for determinism checks.
    pub fn parameters(&self) -> Vec<f32> {
        self.to_dense()
            .into_iter()
            .flat_map(|d| d.weights.into_iter().chain(d.bias))
            .collect()
    }
}
