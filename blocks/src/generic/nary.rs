//! Shared port handling for element-wise blocks with inputs `in0`, `in1`, … of one inferred shape (`Sum`,
//! `Product`).

use crate::ports::ports;
use ctrlgraph_core::{BlockSpec, PortSpec, Shape};

/// `n` feedthrough inputs named `in0…` and one output `y`, all of one shape inferred from the inputs.
#[derive(Clone, Debug)]
pub struct SameShape {
    n: usize,
    shape: Option<Shape>,
}

impl SameShape {
    /// Input `in0`; input `in<i>` is index i.
    pub const IN0: usize = 0;
    /// Output `y`.
    pub const OUT_Y: usize = 0;

    /// Ports for a block with `n` inputs; the shape is unknown until [`SameShape::infer`].
    pub fn new(n: usize) -> Self {
        SameShape { n, shape: None }
    }

    /// The ports, inferred before [`SameShape::infer`] and fixed after it.
    pub fn spec(&self, in_doc: &'static str, out_doc: &'static str) -> BlockSpec {
        let port = |p: PortSpec| match self.shape {
            Some(_) => p,
            None => p.inferred(),
        };
        let s = self.shape.unwrap_or(Shape::SCALAR);
        BlockSpec {
            inputs: (0..self.n)
                .map(|i| port(PortSpec::input(&format!("in{i}"), s)).doc(in_doc))
                .collect(),
            outputs: ports![Self::OUT_Y => port(PortSpec::output("y", s)).doc(out_doc)],
        }
    }

    /// Checks that every input has the shape of `in0`, naming the first one that does not.
    pub fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let first = inputs[Self::IN0];
        if let Some((i, s)) = inputs.iter().enumerate().find(|(_, s)| **s != first) {
            return Err(format!(
                "inputs must all have the same shape: `in{i}` is {s} but `in0` is {first}"
            ));
        }
        self.shape = Some(first);
        Ok(())
    }
}
