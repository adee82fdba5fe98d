//! Signal shapes: every signal is a real array of `rows × cols`, stored column-major in the plan's buffer.

use std::fmt;

/// Static shape of a signal. A vector of length n is `n × 1`, a scalar is `1 × 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shape {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
}

impl Shape {
    /// A scalar (`1 × 1`).
    pub const SCALAR: Shape = Shape { rows: 1, cols: 1 };

    /// A column vector of length `n`.
    pub const fn vector(n: usize) -> Shape {
        Shape { rows: n, cols: 1 }
    }

    /// A `rows × cols` matrix.
    pub const fn matrix(rows: usize, cols: usize) -> Shape {
        Shape { rows, cols }
    }

    /// Number of elements.
    pub const fn len(&self) -> usize {
        self.rows * self.cols
    }

    /// True for a `0 × k` or `k × 0` shape.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.cols == 1 {
            write!(f, "[{}]", self.rows)
        } else {
            write!(f, "[{}x{}]", self.rows, self.cols)
        }
    }
}
