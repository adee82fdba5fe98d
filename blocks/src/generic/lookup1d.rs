//! `Lookup1D`: a one-dimensional lookup table, interpolated linearly between breakpoints.

use super::values::check_numbers;
use super::values::same_shape_ports;
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Lookup1D`].
    pub struct Lookup1DParams {
        /// Input values of the table, strictly increasing (at least 2).
        breakpoints: Vec<f64>,
        /// Output value at each breakpoint (as many as `breakpoints`).
        table: Vec<f64>,
        /// Outside the breakpoints: `"clamp"` holds the end values, `"linear"` extends the end segments.
        extrapolation: String = "clamp".to_string(),
    }
}

/// y_i = table interpolated at u_i.
#[derive(Clone, Debug)]
pub struct Lookup1D {
    breakpoints: Vec<f64>,
    table: Vec<f64>,
    /// Slope of segment k, between breakpoints k and k + 1 (computed once, not per tick).
    slopes: Vec<f64>,
    linear: bool,
    shape: Option<Shape>,
}

impl Lookup1D {
    /// Checks the parameters.
    pub fn new(p: Lookup1DParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let (bp, t) = (p.breakpoints, p.table);
        if bp.len() < 2 {
            errs.push(
                ParamError::new(
                    "breakpoints",
                    format!(
                        "`breakpoints` has {} entries; a table needs at least 2",
                        bp.len()
                    ),
                )
                .hint(
                    "list the input values of the table in increasing order, e.g. [0.0, 1.0, 2.0]",
                ),
            );
        } else if let Err(e) = check_numbers("breakpoints", &bp, false) {
            errs.push(e);
        } else if let Some(i) = (1..bp.len()).find(|&i| bp[i] <= bp[i - 1]) {
            errs.push(
                ParamError::new(
                    "breakpoints",
                    format!(
                        "`breakpoints` must be strictly increasing, but entry {i} ({}) is not above entry {} ({})",
                        bp[i],
                        i - 1,
                        bp[i - 1]
                    ),
                )
                .hint("sort the breakpoints and remove repeats (reorder `table` with them)"),
            );
        }
        if let Err(e) = check_numbers("table", &t, false) {
            errs.push(e);
        }
        if t.len() != bp.len() {
            errs.push(
                ParamError::new(
                    "table",
                    format!(
                        "`table` has {} entries but `breakpoints` has {}",
                        t.len(),
                        bp.len()
                    ),
                )
                .hint("give one table value per breakpoint"),
            );
        }
        let linear = match p.extrapolation.as_str() {
            "clamp" => false,
            "linear" => true,
            other => {
                errs.push(
                    ParamError::new(
                        "extrapolation",
                        format!("unknown extrapolation `{other}`"),
                    )
                    .hint("use \"clamp\" (hold the end values) or \"linear\" (extend the end segments)"),
                );
                false
            }
        };
        crate::validate::finish(errs, || {
            let slopes = (0..bp.len() - 1)
                .map(|k| (t[k + 1] - t[k]) / (bp[k + 1] - bp[k]))
                .collect();
            Lookup1D {
                breakpoints: bp,
                table: t,
                slopes,
                linear,
                shape: None,
            }
        })
    }

    /// Where `x` falls, by binary search.
    #[inline]
    fn segment(&self, x: f64) -> Seg {
        let n = self.breakpoints.len();
        if !self.linear {
            if x <= self.breakpoints[0] {
                return Seg::Held(0);
            }
            if x >= self.breakpoints[n - 1] {
                return Seg::Held(n - 1);
            }
        }
        // Index of the first breakpoint above x, kept to 1..n-1 so the end segments extend outwards. NaN
        // compares false everywhere and lands in segment 0, whose formula passes it through.
        Seg::On(
            self.breakpoints
                .partition_point(|b| *b <= x)
                .clamp(1, n - 1)
                - 1,
        )
    }

    /// The table's value at `x`.
    #[inline]
    fn eval(&self, x: f64) -> f64 {
        match self.segment(x) {
            Seg::Held(i) => self.table[i],
            Seg::On(k) => self.table[k] + self.slopes[k] * (x - self.breakpoints[k]),
        }
    }
}

/// Where an input falls in the table.
enum Seg {
    /// Clamped to the value of this breakpoint.
    Held(usize),
    /// Interpolated (or extrapolated) on segment k, between breakpoints k and k + 1.
    On(usize),
}

/// Port indices (see [`crate::ports`]).
impl Lookup1D {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Lookup1D {
    fn spec(&self) -> BlockSpec {
        let (u, y) = same_shape_ports(self.shape);
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("values to look up, element-wise")],
            outputs: ports![Self::OUT_Y => y.doc("table interpolated at each element of u")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.shape = Some(inputs[Self::IN_U]);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        for (o, x) in y.get(Self::OUT_Y).iter_mut().zip(u.get(Self::IN_U)) {
            *o = self.eval(*x);
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// Diagonal D: the slope of the segment each element is on (0 where clamped; at a breakpoint, the segment
    /// to its right).
    fn jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let u = u.get(Self::IN_U);
        let w = u.len();
        let mut j = Jacobian::zeros(0, w, w);
        for (i, x) in u.iter().enumerate() {
            j.d[i * w + i] = match self.segment(*x) {
                Seg::Held(_) => 0.0,
                Seg::On(k) => self.slopes[k],
            };
        }
        Some(j)
    }
}

/// Registers `Lookup1D`.
pub fn register(r: &mut Registry) {
    r.register::<Lookup1DParams, Lookup1D, _>(
        "Lookup1D",
        "generic",
        "A 1-D lookup table applied element-wise: y_i is `table` interpolated linearly at u_i between the \
         strictly increasing `breakpoints` (found by binary search). Outside them, `extrapolation: \"clamp\"` \
         (default) holds the first or last table value and `\"linear\"` extends the end segments. The shape is \
         inferred from the input; direct feedthrough.",
        "breakpoints: [0.0, 1.0, 2.0], table: [0.0, 10.0, 15.0]",
        |p, _| Lookup1D::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::{Inputs, Slot, Tick};

    const TABLE: &str = "breakpoints: [-1, 0, 2], table: [3, 1, 5]";

    #[test]
    fn interpolates_and_clamps() {
        // Segment slopes: (1 − 3)/1 = −2 on [−1, 0], (5 − 1)/2 = 2 on [0, 2].
        let mut h = Harness::new("Lookup1D", TABLE, &[v(7)]);
        let u = [-5.0, -1.0, -0.25, 0.0, 0.5, 2.0, 9.0];
        let y = h.run(&[&u], 1);
        assert_close(&y[0], &[3.0, 3.0, 1.5, 1.0, 2.0, 5.0, 5.0]);
        let mut h = Harness::new(
            "Lookup1D",
            &format!("{TABLE}, extrapolation: \"linear\""),
            &[v(7)],
        );
        let y = h.run(&[&u], 1);
        // Below: 3 − 2(u + 1); above: 5 + 2(u − 2).
        assert_close(&y[0], &[11.0, 3.0, 1.5, 1.0, 2.0, 5.0, 19.0]);
        h.reset();
        let y = h.run(&[&[f64::NAN; 7]], 1);
        assert!(y[0].iter().all(|x| x.is_nan()));
    }

    #[test]
    fn jacobian_is_the_segment_slope() {
        let slots = [Slot { offset: 0, len: 3 }];
        let buf = [-0.5, 1.0, 3.0];
        let u = Inputs::new(&buf, &slots);
        let tick = Tick {
            index: 0,
            t: 0.0,
            dt: DT,
        };
        let h = Harness::new("Lookup1D", TABLE, &[v(3)]);
        let j = h.block.jacobian(&tick, &u).unwrap();
        assert_eq!(j.d, [-2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn rejects_bad_tables() {
        let e = build_err("Lookup1D", "breakpoints: [0], table: [1]");
        assert!(
            e.contains("`breakpoints` has 1 entries; a table needs at least 2"),
            "{e}"
        );
        let e = build_err("Lookup1D", "breakpoints: [0, 1, 1], table: [1, 2, 3]");
        assert!(
            e.contains("strictly increasing, but entry 2 (1) is not above entry 1 (1)"),
            "{e}"
        );
        let e = build_err("Lookup1D", "breakpoints: [0, inf], table: [1, 2]");
        assert!(e.contains("`breakpoints` has inf at element 1"), "{e}");
        let e = build_err("Lookup1D", "breakpoints: [0, 1], table: [1, NaN, 3]");
        assert!(e.contains("`table` has NaN at element 1"), "{e}");
        assert!(
            e.contains("`table` has 3 entries but `breakpoints` has 2"),
            "{e}"
        );
        let e = build_err(
            "Lookup1D",
            "breakpoints: [0, 1], table: [1, 2], extrapolation: \"hold\"",
        );
        assert!(e.contains("unknown extrapolation `hold`"), "{e}");
    }
}
