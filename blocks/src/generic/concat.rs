//! `Concat`: stacks vectors into one.

use crate::ports::ports;
use crate::validate::check_sizes;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Concat`].
    pub struct ConcatParams {
        /// Length of each input `in0`, `in1`, … in order.
        sizes: Vec<usize>,
    }
}

/// y = [in0; in1; …].
#[derive(Clone, Debug)]
pub struct Concat {
    sizes: Vec<usize>,
}

impl Concat {
    /// Checks the parameters.
    pub fn new(p: ConcatParams) -> Result<Self, Vec<ParamError>> {
        check_sizes(&p.sizes).map_err(|e| vec![e])?;
        Ok(Concat { sizes: p.sizes })
    }
}

/// Port indices (see [`crate::ports`]); input `in<i>` is index i.
impl Concat {
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Concat {
    fn spec(&self) -> BlockSpec {
        let total = self.sizes.iter().sum();
        BlockSpec {
            inputs: self
                .sizes
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    PortSpec::input(&format!("in{i}"), Shape::vector(*n)).doc("part of the output")
                })
                .collect(),
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::vector(total))
                    .doc("the inputs stacked in order"),
            ],
        }
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        let mut at = 0;
        for (i, n) in self.sizes.iter().enumerate() {
            out[at..at + n].copy_from_slice(u.get(i));
            at += n;
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Concat`.
pub fn register(r: &mut Registry) {
    r.register::<ConcatParams, Concat, _>(
        "Concat",
        "generic",
        "Stacks vectors: y = [in0; in1; …], with one input per entry of `sizes` (input i is [sizes_i]) and an \
         output of length Σ sizes. All inputs have direct feedthrough.",
        "sizes: [2, 2]",
        |p, _| Concat::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn stacks_inputs() {
        let mut h = Harness::new("Concat", "sizes: [2, 1]", &[v(2), v(1)]);
        assert_close(&h.run(&[&[1.0, 2.0], &[3.0]], 1)[0], &[1.0, 2.0, 3.0]);
        assert!(build_err("Concat", "sizes: []").contains("`sizes` is empty"));
        assert!(build_err("Concat", "sizes: [2, 0]").contains("`sizes` has a 0 at position 1"));
    }
}
