//! `DiscreteStateSpace`: a linear time-invariant discrete system x⁺ = A x + B u, y = C x + D u; and [`Lti`], the
//! checked (A, B, C, D, x0) it shares with the continuous `StateSpace`.

use super::mat::Mat;
use super::values::check_numbers;
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`DiscreteStateSpace`]; matrices are lists of rows.
    pub struct DiscreteStateSpaceParams {
        /// State matrix A (n × n).
        a: Vec<Vec<f64>>,
        /// Input matrix B (n × m).
        b: Vec<Vec<f64>>,
        /// Output matrix C (p × n).
        c: Vec<Vec<f64>>,
        /// Feedthrough matrix D (p × m); `[]` (the default) means zeros. Any non-zero entry makes `u` feed through.
        d: Vec<Vec<f64>> = Vec::new(),
        /// Initial state x_0 (n entries); `[]` (the default) means zeros.
        x0: Vec<f64> = Vec::new(),
    }
}

/// A checked linear model: A (n × n), B (n × m), C (p × n), D (p × m, `None` when zero) and x0.
#[derive(Clone, Debug)]
pub(crate) struct Lti {
    a: Mat,
    b: Mat,
    c: Mat,
    /// `None` when D is zero: the output then does not read `u`, which is declared without feedthrough.
    d: Option<Mat>,
    /// Initial state (n entries).
    pub(crate) x0: Vec<f64>,
}

impl Lti {
    /// Checks the matrices (lists of rows) and their dimensions; `d` and `x0` may be empty (zeros).
    pub(crate) fn new(
        a: &[Vec<f64>],
        b: &[Vec<f64>],
        c: &[Vec<f64>],
        d: &[Vec<f64>],
        x0: &[f64],
    ) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let am = Mat::read("a", a, &mut errs);
        let bm = Mat::read("b", b, &mut errs);
        let cm = Mat::read("c", c, &mut errs);
        let dm = if d.is_empty() {
            None
        } else {
            Mat::read("d", d, &mut errs)
        };
        if let Err(e) = check_numbers("x0", x0, false) {
            errs.push(e);
        }
        let (Some(a), Some(b), Some(c)) = (am, bm, cm) else {
            return Err(errs);
        };
        let d = dm;
        let n = a.rows;
        if a.cols != n {
            errs.push(
                ParamError::new("a", format!("`a` must be square (n×n) but is {}", a.dims()))
                    .hint("A maps the state to its next value or derivative: one row and one column per state"),
            );
        }
        if b.rows != n {
            errs.push(
                ParamError::new("b", format!("`b` has {} rows but `a` has {n}", b.rows))
                    .hint(format!("B must be n×m with one row per state (n = {n})")),
            );
        }
        if c.cols != n {
            errs.push(
                ParamError::new("c", format!("`c` has {} columns but `a` has {n}", c.cols))
                    .hint(format!("C must be p×n with one column per state (n = {n})")),
            );
        }
        let (m, pp) = (b.cols, c.rows);
        if let Some(d) = &d {
            if d.rows != pp || d.cols != m {
                errs.push(
                    ParamError::new("d", format!("`d` is {} but must be {pp}×{m}", d.dims()))
                        .hint("D has one row per output (rows of C) and one column per input (columns of B)"),
                );
            }
        }
        if !x0.is_empty() && x0.len() != n {
            errs.push(
                ParamError::new(
                    "x0",
                    format!("`x0` has {} entries but there are {n} states", x0.len()),
                )
                .hint("give one initial value per state, or leave `x0` out for zeros"),
            );
        }
        if !errs.is_empty() {
            return Err(errs);
        }
        let d = d.filter(|d| d.data.iter().any(|x| *x != 0.0));
        let x0 = if x0.is_empty() {
            vec![0.0; n]
        } else {
            x0.to_vec()
        };
        Ok(Lti { a, b, c, d, x0 })
    }

    /// Number of states.
    pub(crate) fn n(&self) -> usize {
        self.a.rows
    }

    /// The `u` input port (feedthrough only with a non-zero D).
    pub(crate) fn input_port(&self) -> PortSpec {
        let u = PortSpec::input("u", Shape::vector(self.b.cols)).doc("input");
        if self.d.is_none() {
            u.no_feedthrough()
        } else {
            u
        }
    }

    /// Number of outputs.
    pub(crate) fn outputs(&self) -> usize {
        self.c.rows
    }

    /// out = C x + D u.
    #[inline]
    pub(crate) fn output(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        self.c.mul_to(x, out);
        if let Some(d) = &self.d {
            d.mul_add(u, out);
        }
    }

    /// out = A x + B u (the next state, or the derivative).
    #[inline]
    pub(crate) fn state_eq(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        self.a.mul_to(x, out);
        self.b.mul_add(u, out);
    }

    /// A, B, C, D as a row-major [`Jacobian`].
    pub(crate) fn jacobian(&self) -> Jacobian {
        let (n, m, p) = (self.a.rows, self.b.cols, self.c.rows);
        let mut j = Jacobian::zeros(n, m, p);
        self.a.write_rows(&mut j.a);
        self.b.write_rows(&mut j.b);
        self.c.write_rows(&mut j.c);
        if let Some(d) = &self.d {
            d.write_rows(&mut j.d);
        }
        j
    }
}

/// x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k.
#[derive(Clone, Debug)]
pub struct DiscreteStateSpace {
    lti: Lti,
    x: Vec<f64>,
    /// Scratch for A x + B u, so `update` does not allocate.
    next: Vec<f64>,
}

impl DiscreteStateSpace {
    /// Checks the parameters and their dimensions.
    pub fn new(p: DiscreteStateSpaceParams) -> Result<Self, Vec<ParamError>> {
        let lti = Lti::new(&p.a, &p.b, &p.c, &p.d, &p.x0)?;
        let n = lti.n();
        let mut b = DiscreteStateSpace {
            lti,
            // Sized here; the state is set by `reset`.
            x: vec![0.0; n],
            next: vec![0.0; n],
        };
        b.reset();
        Ok(b)
    }
}

/// Port indices (see [`crate::ports`]).
impl DiscreteStateSpace {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for DiscreteStateSpace {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![Self::IN_U => self.lti.input_port()],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::vector(self.lti.outputs())).doc("C x + D u"),
            ],
        }
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        self.lti
            .output(&self.x, u.get(Self::IN_U), y.get(Self::OUT_Y));
    }
    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        self.lti
            .state_eq(&self.x, u.get(Self::IN_U), &mut self.next);
        std::mem::swap(&mut self.x, &mut self.next);
    }
    fn reset(&mut self) {
        self.x.copy_from_slice(&self.lti.x0);
    }
    fn state_len(&self) -> usize {
        self.x.len()
    }
    fn read_state(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn write_state(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    /// Its own A, B, C, D.
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<Jacobian> {
        Some(self.lti.jacobian())
    }
}

/// Registers `DiscreteStateSpace`.
pub fn register(r: &mut Registry) {
    r.register::<DiscreteStateSpaceParams, DiscreteStateSpace, _>(
        "DiscreteStateSpace",
        "generic",
        "A linear discrete-time system advanced once per tick: y_k = C x_k + D u_k, x_(k+1) = A x_k + B u_k, \
         x_0 = `x0`. A is n×n, B n×m, C p×n, D p×m (matrices as lists of rows); input `u` is [m], output `y` \
         is [p]. `u` has direct feedthrough only when D has a non-zero entry, so a strictly proper system \
         (D = 0, the default) may close a feedback loop.",
        "a: [[1.0, 0.01], [0.0, 1.0]], b: [[0.0], [0.01]], c: [[1.0, 0.0]]",
        |p, _| DiscreteStateSpace::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn two_state_system_matches_hand_computation() {
        // A = [[0.5, 1], [0, 0.8]], B = [[0], [1]], C = [[1, 0], [0, 2]], D = 0, x0 = [1, -1], u = 1, 2, 3, 4.
        // k=0: y = [1, -2];  x1 = [0.5 - 1, -0.8 + 1]       = [-0.5, 0.2]
        // k=1: y = [-0.5, 0.4]; x2 = [-0.25 + 0.2, 0.16 + 2]  = [-0.05, 2.16]
        // k=2: y = [-0.05, 4.32]; x3 = [-0.025 + 2.16, 1.728 + 3] = [2.135, 4.728]
        // k=3: y = [2.135, 9.456]
        let p = "a: [[0.5, 1], [0, 0.8]], b: [[0], [1]], c: [[1, 0], [0, 2]], x0: [1, -1]";
        let mut h = Harness::new("DiscreteStateSpace", p, &[v(1)]);
        assert!(!h.feedthrough(0), "D = 0: no feedthrough");
        let y = h.run(&[&[1.0, 2.0, 3.0, 4.0]], 4);
        assert_close(&y[0], &[1.0, -2.0, -0.5, 0.4, -0.05, 4.32, 2.135, 9.456]);
        h.reset();
        assert_close(&h.run(&[&[1.0]], 1)[0], &[1.0, -2.0]);
    }

    #[test]
    fn nonzero_d_feeds_through() {
        // Same system with D = [[0], [3]]: y_k gains [0, 3 u_k].
        let p = "a: [[0.5, 1], [0, 0.8]], b: [[0], [1]], c: [[1, 0], [0, 2]], d: [[0], [3]], x0: [1, -1]";
        let mut h = Harness::new("DiscreteStateSpace", p, &[v(1)]);
        assert!(h.feedthrough(0));
        assert_close(&h.run(&[&[1.0, 2.0]], 2)[0], &[1.0, 1.0, -0.5, 6.4]);
        // An explicit all-zero D is still strictly proper.
        let p = "a: [[1]], b: [[1]], c: [[1]], d: [[0]]";
        assert!(!Harness::new("DiscreteStateSpace", p, &[v(1)]).feedthrough(0));
    }

    #[test]
    fn dimension_errors_are_explained() {
        let e = build_err(
            "DiscreteStateSpace",
            "a: [[1, 0], [0, 1]], b: [[1]], c: [[1, 0, 0]], d: [[1, 1]], x0: [0]",
        );
        assert!(e.contains("b: `b` has 1 rows but `a` has 2"), "{e}");
        assert!(e.contains("c: `c` has 3 columns but `a` has 2"), "{e}");
        assert!(e.contains("d: `d` is 1×2 but must be 1×1"), "{e}");
        assert!(
            e.contains("x0: `x0` has 1 entries but there are 2 states"),
            "{e}"
        );
        let e = build_err("DiscreteStateSpace", "a: [[1, 0]], b: [[1]], c: [[1, 0]]");
        assert!(e.contains("`a` must be square (n×n) but is 1×2"), "{e}");
    }
}
