//! `Gain`: multiplies its input by a scalar, element-wise by a vector, or by a matrix.

use super::mat::Mat;
use super::values::Array;
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
    Tunable,
};

ctrlgraph_core::params! {
    /// Parameters of [`Gain`].
    pub struct GainParams {
        /// The gain: a number (element-wise, any input shape), a list (element-wise, input of that length) or a
        /// matrix as a list of rows (y = K u).
        k: Array,
    }
}

/// How the gain applies, decided by how `k` was written. An explicit tag (`repr(u8)`): `output` tests one byte
/// instead of decoding the niche of the vectors inside.
#[derive(Clone, Debug)]
#[repr(u8)]
enum Mode {
    /// y = k u for an input of any shape (inferred).
    Scalar(f64),
    /// y_i = k_i u_i.
    Elementwise(Vec<f64>),
    /// y = K u, K `rows × cols` (its zero entries skipped when mostly zero, as in `DiscreteStateSpace`).
    Matrix(Mat),
}

/// y = K u (see [`GainParams::k`] for the three forms).
#[derive(Clone, Debug)]
pub struct Gain {
    mode: Mode,
    /// Input and output shapes; `None` until inferred (scalar gain only).
    shapes: Option<(Shape, Shape)>,
}

impl Gain {
    /// Checks the parameters.
    pub fn new(p: GainParams) -> Result<Self, Vec<ParamError>> {
        let d = p.k.dense("k", false).map_err(|e| vec![e])?;
        // `dense` gives a shape to every form but the bare number; `s` is only used for the other two.
        let s = d.shape.unwrap_or(Shape::SCALAR);
        let (mode, shapes) = match &p.k {
            Array::Number(k) => (Mode::Scalar(*k), None),
            Array::List(_) => (Mode::Elementwise(d.data), Some((s, s))),
            Array::Rows(_) => (
                Mode::Matrix(Mat::new(s.rows, s.cols, d.data)),
                Some((Shape::vector(s.cols), Shape::vector(s.rows))),
            ),
        };
        Ok(Gain { mode, shapes })
    }
}

/// Port indices (see [`crate::ports`]).
impl Gain {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Gain {
    fn spec(&self) -> BlockSpec {
        let (u, y) = match self.shapes {
            Some((su, sy)) => (PortSpec::input("u", su), PortSpec::output("y", sy)),
            None => (
                PortSpec::input("u", Shape::SCALAR).inferred(),
                PortSpec::output("y", Shape::SCALAR).inferred(),
            ),
        };
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("input")],
            outputs: ports![Self::OUT_Y => y.doc("K u")],
        }
    }

    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        match self.shapes {
            None => self.shapes = Some((inputs[Self::IN_U], inputs[Self::IN_U])),
            Some((su, _)) if su != inputs[Self::IN_U] => {
                return Err(format!(
                    "input `u` has shape {} but `k` needs {su}",
                    inputs[Self::IN_U]
                ));
            }
            Some(_) => {}
        }
        Ok(())
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let u = u.get(Self::IN_U);
        let out = y.get(Self::OUT_Y);
        match &self.mode {
            // A scalar signal is the common case (PID gains, chains): one multiply, inline; the loops live in
            // functions of their own (tail calls), so the scalar path saves no registers it does not use.
            Mode::Scalar(k) => match (out, u) {
                ([o], [x]) => *o = k * x,
                (out, u) => scale(*k, u, out),
            },
            Mode::Elementwise(k) => elementwise(k, u, out),
            Mode::Matrix(k) => matrix(k, u, out),
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// `k` in the form it was written (a number, a list, a matrix row after row).
    fn tunables(&self) -> Vec<Tunable> {
        let k = match &self.mode {
            Mode::Scalar(k) => vec![*k],
            Mode::Elementwise(k) => k.clone(),
            Mode::Matrix(k) => {
                let mut rows = vec![0.0; k.rows * k.cols];
                k.write_rows(&mut rows);
                rows
            }
        };
        vec![Tunable::new("k", &k)]
    }
    fn tune(&mut self, _name: &str, value: &[f64]) -> Result<(), String> {
        match &mut self.mode {
            Mode::Scalar(k) => *k = value[0],
            Mode::Elementwise(k) => k.copy_from_slice(value),
            Mode::Matrix(k) => {
                // Mat keeps column-major entries (and its product plan, rebuilt for the new zeros).
                let (r, c) = (k.rows, k.cols);
                *k = Mat::new(
                    r,
                    c,
                    (0..r * c).map(|i| value[(i % r) * c + i / r]).collect(),
                );
            }
        }
        Ok(())
    }
    /// D = K (diag(k) or k I for the element-wise forms).
    fn jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let m = u.get(Self::IN_U).len();
        Some(match &self.mode {
            Mode::Scalar(k) => diagonal(m, |_| *k),
            Mode::Elementwise(k) => diagonal(m, |i| k[i]),
            Mode::Matrix(k) => {
                let mut j = Jacobian::zeros(0, k.cols, k.rows);
                k.write_rows(&mut j.d);
                j
            }
        })
    }
}

/// out = k u.
#[inline(never)]
fn scale(k: f64, u: &[f64], out: &mut [f64]) {
    out.iter_mut().zip(u).for_each(|(o, u)| *o = k * u);
}

/// out = K u.
#[inline(never)]
fn matrix(k: &Mat, u: &[f64], out: &mut [f64]) {
    k.mul_to(u, out);
}

/// out_i = k_i u_i.
#[inline(never)]
fn elementwise(k: &[f64], u: &[f64], out: &mut [f64]) {
    out.iter_mut()
        .zip(u)
        .zip(k)
        .for_each(|((o, u), k)| *o = k * u);
}

/// A stateless block's Jacobian with D = diag(d(0), …, d(m − 1)).
pub(crate) fn diagonal(m: usize, d: impl Fn(usize) -> f64) -> Jacobian {
    let mut j = Jacobian::zeros(0, m, m);
    for i in 0..m {
        j.d[i * m + i] = d(i);
    }
    j
}

/// Registers `Gain`.
pub fn register(r: &mut Registry) {
    r.register::<GainParams, Gain, _>(
        "Gain",
        "generic",
        "Multiplies input `u` by `k` (direct feedthrough): with a number, y = k·u element-wise for an input of any \
         shape (inferred); with a list [k_1, …, k_n], y_i = k_i·u_i for a [n] input; with a matrix written as rows \
         (m × n), y = K u for a [n] input, giving a [m] output.",
        "k: [[1.0, 2.0], [3.0, 4.0]]",
        |p, _| Gain::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::Shape;

    #[test]
    fn matrix_times_vector() {
        // K = [[1, 2, 3], [4, 5, 6]], u = [1, -1, 2] → [1 - 2 + 6, 4 - 5 + 12] = [5, 11].
        let mut h = Harness::new("Gain", "k: [[1, 2, 3], [4, 5, 6]]", &[v(3)]);
        assert!(h.feedthrough(0));
        assert_close(
            &h.run(&[&[1.0, -1.0, 2.0, 0.0, 1.0, 0.0]], 2)[0],
            &[5.0, 11.0, 2.0, 5.0],
        );
    }

    #[test]
    fn scalar_and_elementwise() {
        let mut h = Harness::new("Gain", "k: -2", &[Shape::matrix(2, 2)]);
        assert_eq!(
            h.spec.outputs[0].shape,
            ctrlgraph_core::PortShape::Fixed(Shape::matrix(2, 2))
        );
        assert_close(
            &h.run(&[&[1.0, 2.0, 3.0, 4.0]], 1)[0],
            &[-2.0, -4.0, -6.0, -8.0],
        );
        let mut h = Harness::new("Gain", "k: [2, 3]", &[v(2)]);
        assert_close(&h.run(&[&[1.0, 1.0]], 1)[0], &[2.0, 3.0]);
    }

    #[test]
    fn rejects_ragged_matrix() {
        let e = build_err("Gain", "k: [[1, 2], [3]]");
        assert!(
            e.contains("k: row 1 of `k` has 1 entries but row 0 has 2 (ragged matrix)"),
            "{e}"
        );
    }
}
