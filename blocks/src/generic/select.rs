//! `Select`: picks elements of its input by index.

use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Select`].
    pub struct SelectParams {
        /// Indices (from 0) of the elements to output, in output order; repeats allowed.
        indices: Vec<usize>,
    }
}

/// y_j = u(indices_j): the picked elements, in order.
#[derive(Clone, Debug)]
pub struct Select {
    indices: Vec<usize>,
    input: Option<Shape>,
}

impl Select {
    /// Checks the parameters.
    pub fn new(p: SelectParams) -> Result<Self, Vec<ParamError>> {
        if p.indices.is_empty() {
            return Err(vec![ParamError::new("indices", "`indices` is empty").hint(
                "list the elements to keep, counting from 0, e.g. indices: [0, 2]",
            )]);
        }
        Ok(Select {
            indices: p.indices,
            input: None,
        })
    }
}

/// Port indices (see [`crate::ports`]).
impl Select {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Select {
    fn spec(&self) -> BlockSpec {
        let u = match self.input {
            Some(s) => PortSpec::input("u", s),
            None => PortSpec::input("u", Shape::SCALAR).inferred(),
        };
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal to pick from (column-major for a matrix)")],
            // Known from the parameters, so a Select never delays shape inference downstream.
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::vector(self.indices.len()))
                    .doc("the picked elements"),
            ],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = inputs[Self::IN_U];
        if let Some(i) = self.indices.iter().find(|i| **i >= s.len()) {
            return Err(format!(
                "`indices` picks element {i} but input `u` has shape {s} ({} elements, indices 0 to {})",
                s.len(),
                s.len().saturating_sub(1)
            ));
        }
        self.input = Some(s);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let u = u.get(Self::IN_U);
        for (o, i) in y.get(Self::OUT_Y).iter_mut().zip(&self.indices) {
            *o = u[*i];
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Select`.
pub fn register(r: &mut Registry) {
    r.register::<SelectParams, Select, _>(
        "Select",
        "generic",
        "Picks elements: y_j = u[indices_j] (indices from 0, column-major for a matrix input, repeats allowed). \
         The input's shape is inferred and must have more elements than the largest index; the output is \
         [len(indices)]. Direct feedthrough.",
        "indices: [0, 2]",
        |p, _| Select::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn picks_elements() {
        let mut h = Harness::new("Select", "indices: [2, 0, 2]", &[v(3)]);
        assert_close(&h.run(&[&[10.0, 20.0, 30.0]], 1)[0], &[30.0, 10.0, 30.0]);
        let mut b = build("Select", "indices: [0, 3]").unwrap();
        let e = b.infer(&[v(3)]).unwrap_err();
        assert_eq!(
            e,
            "`indices` picks element 3 but input `u` has shape [3] (3 elements, indices 0 to 2)"
        );
        assert!(build_err("Select", "indices: []").contains("`indices` is empty"));
    }
}
