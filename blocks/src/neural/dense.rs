//! A direct evaluator for the networks control engineers actually ship: a chain of dense layers
//! (`Gemm`, or `MatMul` + `Add`) with optional `Relu`, nothing else. tract is general but pays for its generality
//! on models this small (≈ 7 µs and a dozen allocations per call for 8-80-50-30-4); this path is a few plain
//! loops over weights read once from the file.
//!
//! [`DenseChain::from_proto`] recognises the pattern on the ONNX graph itself and returns `None` for anything it
//! does not understand exactly (another operator, a `Gemm` with `alpha ≠ 1`, a transposed input, external weights…);
//! tract then stays the engine. `tests/neural.rs` proves the two agree to 1e-6 on every shipped model.
//!
//! Arithmetic is in f64 whatever the model's type (f32 weights widen exactly), so this path is at least as accurate
//! as tract's f32 kernels; the two differ by tract's f32 rounding (≈ 5e-7 on the shipped models). The weights are
//! stored input-major, so each input adds `x_i · W[i, :]` to the whole output row: the inner loop has
//! no reduction, so the compiler vectorises it without reordering sums, and ReLU zeros skip their row entirely.

use super::onnx::Dtype;
use std::sync::Arc;
use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;

/// One dense layer: `y = x W + b`, then `max(y, 0)` when `relu`.
#[derive(Debug)]
struct Layer<T> {
    inputs: usize,
    outputs: usize,
    /// Input-major: row `i` holds the weights from input `i` to every output.
    w: Vec<T>,
    b: Vec<T>,
    relu: bool,
}

/// A recognised dense chain with its scratch buffers (cloning shares the weights, not the buffers).
#[derive(Debug, Clone)]
pub struct DenseChain {
    layers: Arc<[Layer<f64>]>,
    /// Two ping-pong buffers as wide as the widest layer.
    a: Vec<f64>,
    b: Vec<f64>,
    f32_input: bool,
}

/// Layer widths of a chain, e.g. `[8, 80, 50, 30, 4]`.
pub type Widths = Vec<usize>;

impl DenseChain {
    /// Recognises `model` as a dense chain, or `None` (then use tract).
    pub fn from_proto(model: &pb::ModelProto, dtype: Dtype) -> Option<DenseChain> {
        let layers: Vec<Layer<f64>> = match dtype {
            // f32 weights widen to f64 exactly.
            Dtype::F32 => parse::<f32>(model)?
                .into_iter()
                .map(|l| Layer {
                    inputs: l.inputs,
                    outputs: l.outputs,
                    w: l.w.into_iter().map(f64::from).collect(),
                    b: l.b.into_iter().map(f64::from).collect(),
                    relu: l.relu,
                })
                .collect(),
            Dtype::F64 => parse::<f64>(model)?,
        };
        let n = layers
            .iter()
            .map(|l| l.inputs.max(l.outputs))
            .max()
            .unwrap_or(0);
        Some(DenseChain {
            layers: layers.into(),
            a: vec![0.0; n],
            b: vec![0.0; n],
            f32_input: dtype == Dtype::F32,
        })
    }

    /// The widths from input to output.
    pub fn widths(&self) -> Widths {
        let mut v = vec![self.layers[0].inputs];
        v.extend(self.layers.iter().map(|l| l.outputs));
        v
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.widths()[0]
    }

    /// `y = net(x)`; `x` and `y` have the chain's input and output widths.
    pub fn run(&mut self, x: &[f64], y: &mut [f64]) {
        // An f32 model's input is rounded as tract rounds it; the rest is exact f64 arithmetic.
        for (d, s) in self.a.iter_mut().zip(x) {
            *d = if self.f32_input {
                f64::from(*s as f32)
            } else {
                *s
            };
        }
        let out = forward(&self.layers, &mut self.a, &mut self.b);
        y.copy_from_slice(&out[..y.len()]);
    }
}

/// The arithmetic the two float types share.
trait Real: Copy + Default + PartialOrd + std::ops::Mul<Output = Self> + std::ops::AddAssign {
    fn zero() -> Self {
        Self::default()
    }
    fn decode(t: &pb::TensorProto) -> Option<Vec<Self>>;
    const ELEM: DataType;
}

impl Real for f32 {
    const ELEM: DataType = DataType::Float;
    fn decode(t: &pb::TensorProto) -> Option<Vec<f32>> {
        if !t.raw_data.is_empty() {
            let c = t.raw_data.chunks_exact(4);
            if !c.remainder().is_empty() {
                return None;
            }
            return Some(
                c.map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
            );
        }
        Some(t.float_data.clone())
    }
}

impl Real for f64 {
    const ELEM: DataType = DataType::Double;
    fn decode(t: &pb::TensorProto) -> Option<Vec<f64>> {
        if !t.raw_data.is_empty() {
            let c = t.raw_data.chunks_exact(8);
            if !c.remainder().is_empty() {
                return None;
            }
            return Some(
                c.map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                    .collect(),
            );
        }
        Some(t.double_data.clone())
    }
}

fn forward<'a, T: Real>(layers: &[Layer<T>], a: &'a mut [T], b: &'a mut [T]) -> &'a [T] {
    let (mut cur, mut next) = (a, b);
    for l in layers {
        let y = &mut next[..l.outputs];
        y.copy_from_slice(&l.b);
        for (xi, row) in cur[..l.inputs].iter().zip(l.w.chunks_exact(l.outputs)) {
            let xi = *xi;
            // A ReLU zero (most of a hidden layer) contributes nothing.
            if xi == T::zero() {
                continue;
            }
            for (yj, wij) in y.iter_mut().zip(row) {
                *yj += xi * *wij;
            }
        }
        if l.relu {
            for v in y.iter_mut() {
                if *v < T::zero() {
                    *v = T::zero();
                }
            }
        }
        std::mem::swap(&mut cur, &mut next);
    }
    let n = layers.last().map_or(0, |l| l.outputs);
    &cur[..n]
}

/// A constant tensor of the model: its dims and values.
fn constant<T: Real>(g: &pb::GraphProto, name: &str) -> Option<(Vec<usize>, Vec<T>)> {
    let t = g.initializer.iter().find(|t| t.name == name)?;
    if t.data_type != T::ELEM as i32
        || t.data_location == Some(pb::tensor_proto::DataLocation::External as i32)
    {
        return None;
    }
    let dims: Vec<usize> = t
        .dims
        .iter()
        .map(|d| usize::try_from(*d).ok())
        .collect::<Option<_>>()?;
    let v = T::decode(t)?;
    (v.len() == dims.iter().product::<usize>()).then_some((dims, v))
}

/// A bias of `n` values: shape `[n]` or `[1, n]`.
fn bias<T: Real>(g: &pb::GraphProto, name: &str, n: usize) -> Option<Vec<T>> {
    let (dims, v) = constant::<T>(g, name)?;
    matches!(dims.as_slice(), [m] | [1, m] if *m == n).then_some(v)
}

fn int_attr(n: &pb::NodeProto, name: &str, default: i64) -> i64 {
    n.attribute
        .iter()
        .find(|a| a.name == name)
        .map_or(default, |a| a.i)
}

fn float_attr(n: &pb::NodeProto, name: &str, default: f32) -> f32 {
    n.attribute
        .iter()
        .find(|a| a.name == name)
        .map_or(default, |a| a.f)
}

/// Input-major weights from a `[rows, cols]` matrix, transposing when the matrix is `[outputs, inputs]`.
fn input_major<T: Real>(
    dims: &[usize],
    v: Vec<T>,
    transposed: bool,
) -> Option<(usize, usize, Vec<T>)> {
    let [r, c] = *dims else { return None };
    if !transposed {
        return Some((r, c, v));
    }
    let mut w = vec![T::zero(); v.len()];
    for o in 0..r {
        for i in 0..c {
            w[i * r + o] = v[o * c + i];
        }
    }
    Some((c, r, w))
}

fn parse<T: Real>(m: &pb::ModelProto) -> Option<Vec<Layer<T>>> {
    let g = m.graph.as_ref()?;
    let inits: Vec<&str> = g.initializer.iter().map(|t| t.name.as_str()).collect();
    let input = g.input.iter().find(|i| !inits.contains(&i.name.as_str()))?;
    let mut cur = input.name.clone();
    let mut layers: Vec<Layer<T>> = Vec::new();
    // A MatMul waiting for its Add.
    let mut open_matmul = false;
    for n in &g.node {
        if !n.domain.is_empty() && n.domain != "ai.onnx" {
            return None;
        }
        let data_in = n.input.first()?;
        let other = |k: usize| n.input.get(k).map(String::as_str);
        match n.op_type.as_str() {
            "Gemm" => {
                if data_in != &cur
                    || int_attr(n, "transA", 0) != 0
                    || float_attr(n, "alpha", 1.0) != 1.0
                    || float_attr(n, "beta", 1.0) != 1.0
                    || n.input.len() > 3
                {
                    return None;
                }
                let (dims, v) = constant::<T>(g, other(1)?)?;
                let (inputs, outputs, w) = input_major(&dims, v, int_attr(n, "transB", 0) == 1)?;
                let b = match other(2).filter(|s| !s.is_empty()) {
                    Some(c) => bias::<T>(g, c, outputs)?,
                    None => vec![T::zero(); outputs],
                };
                layers.push(Layer {
                    inputs,
                    outputs,
                    w,
                    b,
                    relu: false,
                });
                open_matmul = false;
            }
            "MatMul" => {
                if data_in != &cur || n.input.len() != 2 {
                    return None;
                }
                let (dims, v) = constant::<T>(g, other(1)?)?;
                let (inputs, outputs, w) = input_major(&dims, v, false)?;
                layers.push(Layer {
                    inputs,
                    outputs,
                    w,
                    b: vec![T::zero(); outputs],
                    relu: false,
                });
                open_matmul = true;
            }
            "Add" => {
                // Only as a MatMul's bias, on either side.
                let l = layers.last_mut().filter(|_| open_matmul)?;
                let c = match (other(0)?, other(1)?) {
                    (a, c) if a == cur => c,
                    (c, a) if a == cur => c,
                    _ => return None,
                };
                l.b = bias::<T>(g, c, l.outputs)?;
                open_matmul = false;
            }
            "Relu" => {
                let l = layers.last_mut()?;
                if data_in != &cur || l.relu {
                    return None;
                }
                l.relu = true;
                open_matmul = false;
            }
            // Inference-time no-ops (an exported Dropout has no training_mode input set).
            "Identity" | "Dropout" if data_in == &cur && n.input.len() == 1 => {}
            _ => return None,
        }
        cur = n.output.first()?.clone();
    }
    let out = g.output.first()?;
    if out.name != cur || layers.is_empty() {
        return None;
    }
    // Widths must chain.
    if layers.windows(2).any(|p| p[0].outputs != p[1].inputs) {
        return None;
    }
    Some(layers)
}
