//! `Saturation`: clamps its input between lower and upper limits.

use super::values::{check_input_shape, common_shape, Array, Dense};
use crate::ports::ports;
use crate::validate::limits;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick, Tunable,
};

ctrlgraph_core::params! {
    /// Parameters of [`Saturation`]. Each limit is a number (every element) or a list (one per element);
    /// `inf`/`-inf` leave a side open.
    pub struct SaturationParams {
        /// Lower limit.
        lower: Array,
        /// Upper limit.
        upper: Array,
    }
}

/// y_i = min(max(u_i, lower_i), upper_i).
#[derive(Clone, Debug)]
pub struct Saturation {
    lower: Dense,
    upper: Dense,
    /// Fixed by list limits, else inferred.
    shape: Option<Shape>,
    /// Limits expanded to the signal's length (sized when the shape is known).
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Saturation {
    /// Checks the parameters.
    pub fn new(p: SaturationParams) -> Result<Self, Vec<ParamError>> {
        let lower = p.lower.dense("lower", true);
        let upper = p.upper.dense("upper", true);
        let (lower, upper) = match (lower, upper) {
            (Ok(l), Ok(u)) => (l, u),
            (l, u) => return Err(l.err().into_iter().chain(u.err()).collect()),
        };
        let shape = common_shape(&[("lower", &lower), ("upper", &upper)]).map_err(|e| vec![e])?;
        let n = shape.map_or(1, |s| s.len());
        let (lo, hi) = (lower.expand(n), upper.expand(n));
        limits(&lo, &hi).map_err(|e| vec![e])?;
        let mut b = Saturation {
            lower,
            upper,
            shape: None,
            lo,
            hi,
        };
        if let Some(s) = shape {
            b.resize(s);
        }
        Ok(b)
    }

    fn resize(&mut self, s: Shape) {
        self.shape = Some(s);
        self.lo = self.lower.expand(s.len());
        self.hi = self.upper.expand(s.len());
    }
}

/// Port indices (see [`crate::ports`]).
impl Saturation {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Saturation {
    fn spec(&self) -> BlockSpec {
        let (u, y) = (
            PortSpec::input("u", Shape::SCALAR),
            PortSpec::output("y", Shape::SCALAR),
        );
        let (u, y) = match self.shape {
            Some(s) => (PortSpec::input("u", s), PortSpec::output("y", s)),
            None => (u.inferred(), y.inferred()),
        };
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal to limit")],
            outputs: ports![Self::OUT_Y => y.doc("u clamped to [lower, upper]")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = check_input_shape(self.shape, "u", inputs[Self::IN_U])?;
        self.resize(s);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        for (i, (o, x)) in out.iter_mut().zip(u.get(Self::IN_U)).enumerate() {
            // max/min rather than clamp: clamp panics on NaN limits (excluded at load) and NaN inputs pass
            // through either way.
            *o = x.max(self.lo[i]).min(self.hi[i]);
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// The limits, one per element.
    fn tunables(&self) -> Vec<Tunable> {
        vec![
            Tunable::new("lower", &self.lo),
            Tunable::new("upper", &self.hi),
        ]
    }
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        let (lo, hi) = match name {
            "lower" => (value, &self.hi[..]),
            _ => (&self.lo[..], value),
        };
        if let Some(i) = (0..lo.len()).find(|&i| lo[i] > hi[i]) {
            return Err(format!(
                "`lower` ({}) would be above `upper` ({}) at element {i}",
                lo[i], hi[i]
            ));
        }
        let to = if name == "lower" {
            &mut self.lo
        } else {
            &mut self.hi
        };
        to.copy_from_slice(value);
        Ok(())
    }
    /// Two per element, u_i − lower_i and u_i − upper_i, element after element; an open side (infinite limit)
    /// never switches and reads a constant 1.
    fn surfaces(&self) -> usize {
        2 * self.lo.len()
    }
    fn surface(&self, _tick: &Tick, u: &Inputs, g: &mut [f64]) {
        let limits = self.lo.iter().zip(&self.hi);
        for ((g, x), (lo, hi)) in g.chunks_exact_mut(2).zip(u.get(Self::IN_U)).zip(limits) {
            g[0] = if lo.is_finite() { x - lo } else { 1.0 };
            g[1] = if hi.is_finite() { x - hi } else { 1.0 };
        }
    }
}

/// Registers `Saturation`.
pub fn register(r: &mut Registry) {
    r.register::<SaturationParams, Saturation, _>(
        "Saturation",
        "generic",
        "Limits its input element-wise: y_i = min(max(u_i, lower_i), upper_i), direct feedthrough. Limits are \
         numbers (used for every element; the shape is then inferred from the input) or lists (one per element, \
         fixing the input to that length); `inf`/`-inf` leave a side open. lower ≤ upper is required.",
        "lower: -1.0, upper: [1.0, 2.0]",
        |p, _| Saturation::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::{Inputs, Slot, Tick};

    #[test]
    fn surfaces_are_the_distances_to_finite_limits() {
        let h = Harness::new("Saturation", "lower: [-1, -inf], upper: [2, 0.5]", &[v(2)]);
        assert_eq!(h.block.surfaces(), 4);
        let slots = [Slot { offset: 0, len: 2 }];
        let buf = [0.5, 3.0];
        let tick = Tick {
            index: 0,
            t: 0.0,
            dt: DT,
        };
        let mut g = [0.0; 4];
        h.block.surface(&tick, &Inputs::new(&buf, &slots), &mut g);
        assert_close(&g, &[1.5, -1.5, 1.0, 2.5]);
    }

    #[test]
    fn clamps_each_element() {
        let mut h = Harness::new("Saturation", "lower: -1, upper: [1, 2]", &[v(2)]);
        let y = h.run(&[&[-5.0, 5.0, 0.5, 1.5, 3.0, -0.2]], 3);
        assert_close(&y[0], &[-1.0, 2.0, 0.5, 1.5, 1.0, -0.2]);
        let mut h = Harness::new("Saturation", "lower: -inf, upper: 0", &[v(3)]);
        assert_close(&h.run(&[&[-7.0, 0.0, 7.0]], 1)[0], &[-7.0, 0.0, 0.0]);
    }

    #[test]
    fn rejects_bad_limits() {
        assert!(build_err("Saturation", "lower: 1, upper: -1")
            .contains("`lower` (1) is above `upper` (-1)"));
        assert!(build_err("Saturation", "lower: NaN, upper: 1").contains("`lower` is NaN"));
        let mut b = build("Saturation", "lower: [0, 0], upper: 1").unwrap();
        let e = b.infer(&[v(3)]).unwrap_err();
        assert!(
            e.contains("has shape [3] but the block's parameters fix its shape to [2]"),
            "{e}"
        );
    }
}
