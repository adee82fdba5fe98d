//! `Constant`: a source whose output never changes.

use super::values::Array;
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick, Tunable,
};

ctrlgraph_core::params! {
    /// Parameters of [`Constant`].
    pub struct ConstantParams {
        /// The value: a number (shape [1]), a list (a vector) or a matrix written as a list of rows.
        value: Array,
    }
}

/// Outputs `value` on every tick.
#[derive(Clone, Debug)]
pub struct Constant {
    shape: Shape,
    /// Column-major.
    value: Vec<f64>,
}

impl Constant {
    /// Checks the parameters.
    pub fn new(p: ConstantParams) -> Result<Self, Vec<ParamError>> {
        let d = p.value.dense("value", false).map_err(|e| vec![e])?;
        // A source has no input to broadcast against, so a bare number is a 1-vector.
        let shape = d.shape.unwrap_or(Shape::SCALAR);
        Ok(Constant {
            shape,
            value: d.data,
        })
    }
}

/// Port indices (see [`crate::ports`]).
impl Constant {
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Constant {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", self.shape).doc("the constant value"),
            ],
        }
    }
    fn output(&mut self, _tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        y.set(Self::OUT_Y, &self.value);
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// `value`, a matrix row after row.
    fn tunables(&self) -> Vec<Tunable> {
        let (r, c) = (self.shape.rows, self.shape.cols);
        let rows: Vec<f64> = (0..r * c)
            .map(|i| self.value[(i % c) * r + i / c])
            .collect();
        vec![Tunable::new("value", &rows)]
    }
    fn tune(&mut self, _name: &str, value: &[f64]) -> Result<(), String> {
        let (r, c) = (self.shape.rows, self.shape.cols);
        for (i, v) in value.iter().enumerate() {
            self.value[(i % c) * r + i / c] = *v;
        }
        Ok(())
    }
}

/// Registers `Constant`.
pub fn register(r: &mut Registry) {
    r.register::<ConstantParams, Constant, _>(
        "Constant",
        "generic",
        "Outputs `value` on every tick: y = value. A bare number gives a [1] signal, a list a vector, a list of \
         rows a matrix (stored column-major). No inputs.",
        "value: [1.0, -2.0]",
        |p, _| Constant::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::Shape;

    #[test]
    fn outputs_its_value_column_major() {
        let mut h = Harness::new("Constant", "value: [[1, 2], [3, 4]]", &[]);
        assert_eq!(
            h.spec.outputs[0].shape,
            ctrlgraph_core::PortShape::Fixed(Shape::matrix(2, 2))
        );
        assert_close(&h.run(&[], 2)[0], &[1.0, 3.0, 2.0, 4.0, 1.0, 3.0, 2.0, 4.0]);
        let mut h = Harness::new("Constant", "value: 2.5", &[]);
        assert_close(&h.run(&[], 1)[0], &[2.5]);
    }

    #[test]
    fn rejects_bad_values() {
        assert!(build_err("Constant", "value: [[1, 2], [3]]").contains("ragged"));
        assert!(build_err("Constant", "value: NaN").contains("`value` is NaN"));
        assert!(build_err("Constant", "").contains("missing parameter `value`"));
    }
}
