//! [`Mat`]: the constant matrix of `Gain`, `DiscreteStateSpace` and `StateSpace`, and its product with a vector,
//! which skips the zero entries of a mostly-zero matrix (one home for y += M v on the hot path).

use super::values::matrix;
use ctrlgraph_core::ParamError;

/// A column-major `rows × cols` matrix, with its non-zero entries listed when at most half are non-zero
/// (state-space models are mostly structure: identity outputs, integrator chains, diagonal inputs).
#[derive(Clone, Debug)]
pub(crate) struct Mat {
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    /// Column-major entries.
    pub(crate) data: Vec<f64>,
    sparse: Option<Sparse>,
    /// Square with ones on the diagonal and zeros elsewhere (an identity output matrix, the common case): the
    /// sparse product is then `out[i] += v[i]`, written as such.
    identity: bool,
}

/// The non-zero entries in column order, then row order: the order in which the dense loop adds them.
#[derive(Clone, Debug)]
struct Sparse(Vec<Entry>);

/// One non-zero entry; `row < rows` and `col < cols` by construction ([`Mat::new`]).
#[derive(Clone, Copy, Debug)]
struct Entry {
    row: u32,
    col: u32,
    val: f64,
}

impl Mat {
    /// Reads the parameter `name` (a list of rows), pushing its error to `errs`.
    pub(crate) fn read(name: &str, rows: &[Vec<f64>], errs: &mut Vec<ParamError>) -> Option<Mat> {
        match matrix(name, rows) {
            Ok((rows, cols, data)) => Some(Mat::new(rows, cols, data)),
            Err(e) => {
                errs.push(e);
                None
            }
        }
    }

    /// A matrix from its column-major entries.
    pub(crate) fn new(rows: usize, cols: usize, data: Vec<f64>) -> Mat {
        let nonzero = data.iter().filter(|x| **x != 0.0).count();
        let fits = u32::try_from(data.len()).is_ok();
        let sparse = (fits && 2 * nonzero <= data.len()).then(|| {
            let mut s = Vec::with_capacity(nonzero);
            for j in 0..cols {
                for i in 0..rows {
                    let val = data[j * rows + i];
                    if val != 0.0 {
                        // `fits` above: every index is below u32::MAX.
                        s.push(Entry {
                            row: i as u32,
                            col: j as u32,
                            val,
                        });
                    }
                }
            }
            Sparse(s)
        });
        let identity = rows == cols
            && (0..rows).all(|j| (0..rows).all(|i| data[j * rows + i] == f64::from(i == j)));
        Mat {
            rows,
            cols,
            data,
            sparse,
            identity,
        }
    }

    /// out += self · v.
    ///
    /// Skipping the zero entries gives the same bits as the dense loop for finite v: each out[i] receives the same
    /// non-zero products in the same order, and a zero product (±0) added to an accumulator that starts at +0 never
    /// changes it (in round-to-nearest, a sum is −0 only when both terms are −0). Only 0 · ±inf or 0 · NaN, which
    /// the dense loop turns into NaN, is left out.
    #[inline]
    pub(crate) fn mul_add(&self, v: &[f64], out: &mut [f64]) {
        let (v, out) = (&v[..self.cols], &mut out[..self.rows]);
        match &self.sparse {
            // The sparse loop's additions (1 · v[i] is v[i]), without the loads of the entries.
            Some(_) if self.identity => {
                for (o, x) in out.iter_mut().zip(v) {
                    *o += x;
                }
            }
            Some(Sparse(entries)) => {
                // One flat pass over the entries, ~11 instructions each; a loop per column (or per row, with
                // these matrices' one or two entries per row) costs more in loop overhead than in arithmetic
                // (docs/performance.md §5b).
                for e in entries {
                    // SAFETY: row < rows = out.len() and col < cols = v.len() (`new`; both cut above).
                    unsafe {
                        *out.get_unchecked_mut(e.row as usize) +=
                            e.val * *v.get_unchecked(e.col as usize);
                    }
                }
            }
            None => {
                for (j, vj) in v.iter().enumerate() {
                    let col = &self.data[j * self.rows..(j + 1) * self.rows];
                    for (o, m) in out.iter_mut().zip(col) {
                        *o += m * vj;
                    }
                }
            }
        }
    }

    /// out = self · v (`out` zeroed, then [`Mat::mul_add`]).
    #[inline]
    pub(crate) fn mul_to(&self, v: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        self.mul_add(v, out);
    }

    /// "rows×cols", for messages.
    pub(crate) fn dims(&self) -> String {
        format!("{}×{}", self.rows, self.cols)
    }

    /// Writes the matrix row-major into `out` (a [`Jacobian`](ctrlgraph_core::Jacobian) block).
    pub(crate) fn write_rows(&self, out: &mut [f64]) {
        for i in 0..self.rows {
            for c in 0..self.cols {
                out[i * self.cols + c] = self.data[c * self.rows + i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Mat;

    /// The sparse product is bit-identical to the dense one, on matrices with zeros of both signs and inputs with
    /// −0, tiny and huge values.
    #[test]
    fn sparse_product_has_the_dense_bits() {
        // The crate's own seeded stream (as the noise blocks use), not a hand-written generator.
        let mut rng =
            <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0x9e37_79b9_7f4a_7c15);
        let mut next = || rand::RngCore::next_u64(&mut rng);
        let values = [0.0, -0.0, 1.5, -2.25, 1e-300, -7e300, 0.1, -0.0];
        for _ in 0..500 {
            let (rows, cols) = (1 + (next() % 9) as usize, 1 + (next() % 9) as usize);
            let data: Vec<f64> = (0..rows * cols)
                .map(|_| {
                    if next() % 3 == 0 {
                        values[(next() % 8) as usize]
                    } else {
                        0.0
                    }
                })
                .collect();
            let v: Vec<f64> = (0..cols).map(|_| values[(next() % 8) as usize]).collect();
            let m = Mat::new(rows, cols, data.clone());
            let dense = Mat {
                sparse: None,
                ..m.clone()
            };
            let (mut a, mut b) = (vec![0.0; rows], vec![0.0; rows]);
            m.mul_add(&v, &mut a);
            dense.mul_add(&v, &mut b);
            let bits = |x: &[f64]| x.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "{rows}×{cols} {data:?} · {v:?}");
        }
        // Identity matrices take their own path, with the same bits.
        for n in 2..9 {
            let data: Vec<f64> = (0..n * n).map(|k| f64::from(k % (n + 1) == 0)).collect();
            let m = Mat::new(n, n, data);
            assert!(m.identity && m.sparse.is_some(), "{n}×{n} identity");
            let dense = Mat {
                sparse: None,
                ..m.clone()
            };
            let v: Vec<f64> = (0..n).map(|_| values[(next() % 8) as usize]).collect();
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            m.mul_add(&v, &mut a);
            dense.mul_add(&v, &mut b);
            let bits = |x: &[f64]| x.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "identity {n}×{n} · {v:?}");
        }
    }
}
