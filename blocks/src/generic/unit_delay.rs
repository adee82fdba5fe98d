//! `UnitDelay`: delays its input by one tick; the usual way to close a feedback loop.

use super::values::{check_input_shape, Array, Dense};
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`UnitDelay`].
    pub struct UnitDelayParams {
        /// Output of the first tick: a number (broadcast; shape inferred from the input) or a list/matrix (fixes
        /// the shape, which a delay inside a feedback loop needs).
        initial: Array = Array::number(0.0),
    }
}

/// y_k = u_{k-1}, y_0 = `initial`.
#[derive(Clone, Debug)]
pub struct UnitDelay {
    initial: Dense,
    shape: Option<Shape>,
    /// The stored sample (sized once the shape is known).
    x: Vec<f64>,
}

impl UnitDelay {
    /// Checks the parameters.
    pub fn new(p: UnitDelayParams) -> Result<Self, Vec<ParamError>> {
        let initial = p.initial.dense("initial", false).map_err(|e| vec![e])?;
        let mut b = UnitDelay {
            shape: None,
            x: Vec::new(),
            initial,
        };
        if let Some(s) = b.initial.shape {
            b.resize(s);
        }
        Ok(b)
    }

    /// Fixes the shape and starts from `initial` (defined once, in `reset`).
    fn resize(&mut self, s: Shape) {
        self.shape = Some(s);
        self.reset();
    }
}

/// Port indices (see [`crate::ports`]).
impl UnitDelay {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for UnitDelay {
    fn spec(&self) -> BlockSpec {
        let s = self.shape.unwrap_or(Shape::SCALAR);
        let (mut u, mut y) = (PortSpec::input("u", s), PortSpec::output("y", s));
        if self.shape.is_none() {
            (u, y) = (u.inferred(), y.inferred());
        }
        BlockSpec {
            // No feedthrough: `output` only reads the stored sample, so a loop through the delay is legal.
            inputs: ports![Self::IN_U => u.no_feedthrough().doc("signal to delay")],
            outputs: ports![
                Self::OUT_Y => y.doc("u of the previous tick (`initial` on the first)"),
            ],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = check_input_shape(self.initial.shape, "u", inputs[Self::IN_U])?;
        // Only (re)size when the shape changes, so inferring twice does not reset a running delay.
        if self.shape != Some(s) {
            self.resize(s);
        }
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        y.set(Self::OUT_Y, &self.x);
    }
    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        self.x.copy_from_slice(u.get(Self::IN_U));
    }
    fn reset(&mut self) {
        if let Some(s) = self.shape {
            self.x = self.initial.expand(s.len());
        }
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
    /// x⁺ = u, y = x.
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<Jacobian> {
        let n = self.x.len();
        let mut j = Jacobian::zeros(n, n, n);
        for i in 0..n {
            j.b[i * n + i] = 1.0;
            j.c[i * n + i] = 1.0;
        }
        Some(j)
    }
}

/// Registers `UnitDelay`.
pub fn register(r: &mut Registry) {
    r.register::<UnitDelayParams, UnitDelay, _>(
        "UnitDelay",
        "generic",
        "Delays its input by one tick: y_k = u_(k-1), y_0 = `initial`. Input `u` has no direct feedthrough \
         (it is read only in the update phase), so a feedback loop through a UnitDelay is not an algebraic loop. \
         With a bare-number `initial` the shape is inferred from the input; inside a feedback loop give a list \
         (e.g. [0.0, 0.0]) so the shape is known without following the loop.",
        "initial: [0.0, 0.0]",
        |p, _| UnitDelay::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn shifts_by_one_tick_and_resets() {
        let mut h = Harness::new("UnitDelay", "initial: [7, 8]", &[v(2)]);
        assert!(!h.feedthrough(0));
        let u = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_close(&h.run(&[&u], 3)[0], &[7.0, 8.0, 1.0, 2.0, 3.0, 4.0]);
        h.reset();
        assert_close(&h.run(&[&u], 2)[0], &[7.0, 8.0, 1.0, 2.0]);
    }

    #[test]
    fn bare_initial_is_broadcast_to_the_inferred_shape() {
        let mut h = Harness::new("UnitDelay", "initial: -1", &[v(3)]);
        assert_close(
            &h.run(&[&[1.0, 2.0, 3.0, 0.0, 0.0, 0.0]], 2)[0],
            &[-1.0, -1.0, -1.0, 1.0, 2.0, 3.0],
        );
        let mut b = build("UnitDelay", "initial: [0, 0]").unwrap();
        assert!(b
            .infer(&[v(3)])
            .unwrap_err()
            .contains("fix its shape to [2]"));
        assert!(
            build_err("UnitDelay", "initial: [1, inf]").contains("`initial` has inf at element 1")
        );
    }
}
