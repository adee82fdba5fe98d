//! [`Mat`]: the constant matrix of `Gain`, `DiscreteStateSpace` and `StateSpace`, and its product with a vector,
//! which skips the zero entries of a mostly-zero matrix (one home for y += M v on the hot path).

#![allow(unsafe_code)]

use super::values::matrix;
use ctrlgraph_core::ParamError;

/// A column-major `rows × cols` matrix, with the structure of a mostly-zero one worked out once, so that the
/// product on the hot path touches only its non-zero entries (state-space models are mostly structure: identity
/// outputs, integrator chains, diagonal gains and inputs).
#[derive(Clone, Debug)]
pub(crate) struct Mat {
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    /// Column-major entries.
    pub(crate) data: Vec<f64>,
    product: Product,
}

/// How [`Mat::mul_add`] walks the matrix. An explicit tag (`repr(u8)`): the dispatch tests one byte instead of
/// decoding the niche of the vectors inside.
#[derive(Clone, Debug)]
#[repr(u8)]
enum Product {
    /// Every entry, column by column (more than half are non-zero).
    Dense,
    /// Square with ones on the diagonal and zeros elsewhere (an identity output matrix): `out[i] += v[i]`.
    Identity,
    /// The non-zero entries one by one, in column order, then row order: the order in which the dense loop adds
    /// them. For scattered entries (runs along the diagonals shorter than two on average).
    Entries(Vec<Entry>),
    /// The non-zero entries as runs along the diagonals (an integrator chain's `T·I` block, a diagonal gain):
    /// each run is a contiguous slice of `out`, of `v` and of `values`, an element-wise loop the compiler
    /// vectorises, without an index load per entry.
    Runs { runs: Vec<Run>, values: Vec<f64> },
}

/// One non-zero entry; `row < rows` and `col < cols` by construction ([`Mat::new`]).
#[derive(Clone, Copy, Debug)]
struct Entry {
    row: u32,
    col: u32,
    val: f64,
}

/// `len` consecutive non-zero entries `(row + t, col + t)`, t < len, whose values are `values[at..at + len]`;
/// inside the matrix and the value list by construction ([`Mat::new`]).
#[derive(Clone, Copy, Debug)]
struct Run {
    row: u32,
    col: u32,
    len: u32,
    at: u32,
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
        let product = Product::of(rows, cols, &data);
        Mat {
            rows,
            cols,
            data,
            product,
        }
    }

    /// out += self · v.
    ///
    /// Skipping the zero entries gives the same bits as the dense loop for finite v: each out[i] receives the same
    /// non-zero products in the same order, and a zero product (±0) added to an accumulator that starts at +0 never
    /// changes it (in round-to-nearest, a sum is −0 only when both terms are −0). Only 0 · ±inf or 0 · NaN, which
    /// the dense loop turns into NaN, is left out. The entry list and the runs add the same products to each
    /// out[i] in the same order (ascending column), so they agree bit for bit whatever `out` holds.
    #[inline]
    pub(crate) fn mul_add(&self, v: &[f64], out: &mut [f64]) {
        let (v, out) = (&v[..self.cols], &mut out[..self.rows]);
        match &self.product {
            Product::Identity => {
                for (o, x) in out.iter_mut().zip(v) {
                    *o += x;
                }
            }
            Product::Entries(entries) => {
                // One flat pass over the entries, ~11 instructions each; a loop per column (or per row, with
                // one or two entries per row) costs more in loop overhead than in arithmetic (docs/performance.md
                // §5b).
                for e in entries {
                    // SAFETY: row < rows = out.len() and col < cols = v.len() (`new`; both cut above).
                    unsafe {
                        *out.get_unchecked_mut(e.row as usize) +=
                            e.val * *v.get_unchecked(e.col as usize);
                    }
                }
            }
            Product::Runs { runs, values } => {
                for r in runs {
                    let (i, j, n, k) = (
                        r.row as usize,
                        r.col as usize,
                        r.len as usize,
                        r.at as usize,
                    );
                    // SAFETY: row + len ≤ rows = out.len(), col + len ≤ cols = v.len() and at + len ≤
                    // values.len() (`Product::of`; `out` and `v` cut above).
                    let (o, x, m) = unsafe {
                        (
                            out.get_unchecked_mut(i..i + n),
                            v.get_unchecked(j..j + n),
                            values.get_unchecked(k..k + n),
                        )
                    };
                    for ((o, x), m) in o.iter_mut().zip(x).zip(m) {
                        *o += m * x;
                    }
                }
            }
            Product::Dense => {
                for (col, vj) in self.data.chunks_exact(self.rows).zip(v) {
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

impl Product {
    /// The cheapest walk of the column-major `rows × cols` matrix `data` that keeps the dense loop's bits.
    fn of(rows: usize, cols: usize, data: &[f64]) -> Product {
        let at = |i: usize, j: usize| data[j * rows + i];
        let nonzero = data.iter().filter(|x| **x != 0.0).count();
        // Indices are stored as u32; a matrix too big for that (never seen in a diagram) stays dense.
        if u32::try_from(data.len()).is_err() || 2 * nonzero > data.len() {
            return Product::Dense;
        }
        if rows == cols && (0..rows).all(|j| (0..rows).all(|i| at(i, j) == f64::from(i == j))) {
            return Product::Identity;
        }
        // Maximal runs of non-zero entries along each diagonal d = col − row, diagonals in ascending d: for any
        // one row, its entries then come in ascending column, the order of the entry list and the dense loop.
        let (mut runs, mut values) = (Vec::new(), Vec::new());
        for d in -(rows as i64 - 1)..cols as i64 {
            let (mut i, mut j) = if d < 0 {
                ((-d) as usize, 0)
            } else {
                (0, d as usize)
            };
            while i < rows && j < cols {
                if at(i, j) == 0.0 {
                    (i, j) = (i + 1, j + 1);
                    continue;
                }
                let (row, col, first) = (i, j, values.len());
                while i < rows && j < cols && at(i, j) != 0.0 {
                    values.push(at(i, j));
                    (i, j) = (i + 1, j + 1);
                }
                // The u32 check above bounds every index and length.
                runs.push(Run {
                    row: row as u32,
                    col: col as u32,
                    len: (values.len() - first) as u32,
                    at: first as u32,
                });
            }
        }
        if 2 * runs.len() <= nonzero {
            return Product::Runs { runs, values };
        }
        Product::entries(rows, data)
    }

    /// The entry list of a column-major matrix with `rows` rows and fewer than 2³² entries.
    fn entries(rows: usize, data: &[f64]) -> Product {
        let entries = data
            .iter()
            .enumerate()
            .filter(|(_, x)| **x != 0.0)
            .map(|(k, &val)| Entry {
                row: (k % rows) as u32,
                col: (k / rows) as u32,
                val,
            })
            .collect();
        Product::Entries(entries)
    }
}

#[cfg(test)]
mod tests {
    use super::{Mat, Product};

    /// The values the tests draw entries and inputs from: zeros of both signs, tiny and huge values.
    const VALUES: [f64; 8] = [0.0, -0.0, 1.5, -2.25, 1e-300, -7e300, 0.1, -0.0];

    fn bits(x: &[f64]) -> Vec<u64> {
        x.iter().map(|x| x.to_bits()).collect()
    }

    /// `m` walked another way.
    fn walked(m: &Mat, product: Product) -> Mat {
        Mat {
            product,
            ..m.clone()
        }
    }

    /// Every walk of a sparse matrix (entry list, diagonal runs, identity) is bit-identical to the dense loop,
    /// on matrices with zeros of both signs and inputs with −0, tiny and huge values; and the runs agree with the
    /// entry list bit for bit whatever `out` starts from (−0 and non-zero sums included), so choosing one or the
    /// other never changes a log.
    #[test]
    fn sparse_product_has_the_dense_bits() {
        // The crate's own seeded stream (as the noise blocks use), not a hand-written generator.
        let mut rng =
            <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0x9e37_79b9_7f4a_7c15);
        let mut next = || rand::RngCore::next_u64(&mut rng);
        let (mut runs_seen, mut entries_seen) = (0, 0);
        for case in 0..2000 {
            let (rows, cols) = (1 + (next() % 9) as usize, 1 + (next() % 9) as usize);
            // Half the cases are banded (diagonals, as state-space models are), half scattered.
            let banded = case % 2 == 0;
            let data: Vec<f64> = (0..rows * cols)
                .map(|k| {
                    let (i, j) = ((k % rows) as i64, (k / rows) as i64);
                    let on_band = (j - i) % 4 == 0;
                    if (banded && on_band && next() % 5 != 0) || (!banded && next() % 3 == 0) {
                        VALUES[(next() % 8) as usize]
                    } else {
                        0.0
                    }
                })
                .collect();
            let v: Vec<f64> = (0..cols).map(|_| VALUES[(next() % 8) as usize]).collect();
            let m = Mat::new(rows, cols, data.clone());
            match m.product {
                Product::Runs { .. } => runs_seen += 1,
                Product::Entries(_) => entries_seen += 1,
                _ => {}
            }
            let dense = walked(&m, Product::Dense);
            let (mut a, mut b) = (vec![0.0; rows], vec![0.0; rows]);
            m.mul_add(&v, &mut a);
            dense.mul_add(&v, &mut b);
            assert_eq!(bits(&a), bits(&b), "{rows}×{cols} {data:?} · {v:?}");
            // The chosen walk (runs, where the test means them) against the entry list, from any start.
            if !matches!(m.product, Product::Dense) {
                let start: Vec<f64> = (0..rows).map(|_| VALUES[(next() % 8) as usize]).collect();
                let entries = walked(&m, Product::entries(rows, &data));
                let (mut a, mut b) = (start.clone(), start);
                m.mul_add(&v, &mut a);
                entries.mul_add(&v, &mut b);
                assert_eq!(
                    bits(&a),
                    bits(&b),
                    "runs vs entries {rows}×{cols} {data:?} · {v:?}"
                );
            }
        }
        // Both walks were exercised.
        assert!(
            runs_seen > 100 && entries_seen > 100,
            "{runs_seen} {entries_seen}"
        );
        // Identity matrices take their own path, with the same bits.
        for n in 2..9 {
            let data: Vec<f64> = (0..n * n).map(|k| f64::from(k % (n + 1) == 0)).collect();
            let m = Mat::new(n, n, data);
            assert!(matches!(m.product, Product::Identity), "{n}×{n} identity");
            let dense = walked(&m, Product::Dense);
            let v: Vec<f64> = (0..n).map(|_| VALUES[(next() % 8) as usize]).collect();
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            m.mul_add(&v, &mut a);
            dense.mul_add(&v, &mut b);
            assert_eq!(bits(&a), bits(&b), "identity {n}×{n} · {v:?}");
        }
    }

    /// The matrices of `graphs/bench/lqr_euler.ron` walk as runs: the LQR gain (diagonal position and velocity
    /// gains) as two runs of 4, the Euler plant's A (diagonal, and T·I above it) as a run of 8 and one of 4, B as
    /// one run of 4.
    #[test]
    fn state_space_structure_becomes_runs() {
        let lens = |rows: usize, cols: usize, f: &dyn Fn(usize, usize) -> f64| {
            let data: Vec<f64> = (0..rows * cols).map(|k| f(k % rows, k / rows)).collect();
            match Mat::new(rows, cols, data).product {
                Product::Runs { runs, .. } => runs.iter().map(|r| (r.row, r.col, r.len)).collect(),
                p => panic!("{p:?}"),
            }
        };
        let gain: Vec<(u32, u32, u32)> = lens(4, 8, &|i, j| f64::from(j == i || j == i + 4));
        assert_eq!(gain, [(0, 0, 4), (0, 4, 4)]);
        let a = lens(8, 8, &|i, j| {
            if i == j {
                0.99
            } else if j == i + 4 {
                0.01
            } else {
                0.0
            }
        });
        assert_eq!(a, [(0, 0, 8), (0, 4, 4)]);
        let b = lens(8, 4, &|i, j| f64::from(i == j + 4));
        assert_eq!(b, [(4, 0, 4)]);
    }
}
