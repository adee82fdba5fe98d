//! `Split`: cuts a vector into consecutive parts.

use crate::ports::ports;
use crate::validate::check_sizes;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Split`].
    pub struct SplitParams {
        /// Length of each output `out0`, `out1`, … in order.
        sizes: Vec<usize>,
    }
}

/// [out0; out1; …] = u.
#[derive(Clone, Debug)]
pub struct Split {
    sizes: Vec<usize>,
}

impl Split {
    /// Checks the parameters.
    pub fn new(p: SplitParams) -> Result<Self, Vec<ParamError>> {
        check_sizes(&p.sizes).map_err(|e| vec![e])?;
        Ok(Split { sizes: p.sizes })
    }
}

/// Port indices (see [`crate::ports`]); output `out<i>` is index i.
impl Split {
    /// Input `u`.
    const IN_U: usize = 0;
}

impl Block for Split {
    fn spec(&self) -> BlockSpec {
        let total = self.sizes.iter().sum();
        BlockSpec {
            inputs: ports![
                Self::IN_U => PortSpec::input("u", Shape::vector(total)).doc("vector to cut"),
            ],
            outputs: self
                .sizes
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    PortSpec::output(&format!("out{i}"), Shape::vector(*n))
                        .doc("consecutive part of u")
                })
                .collect(),
        }
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let u = u.get(Self::IN_U);
        let mut at = 0;
        for (i, n) in self.sizes.iter().enumerate() {
            y.set(i, &u[at..at + n]);
            at += n;
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Split`.
pub fn register(r: &mut Registry) {
    r.register::<SplitParams, Split, _>(
        "Split",
        "generic",
        "Cuts a vector into consecutive parts, the inverse of Concat: input `u` is [Σ sizes] and output `out<i>` is \
         [sizes_i], holding u's elements from Σ_(j<i) sizes_j on. Direct feedthrough.",
        "sizes: [2, 2]",
        |p, _| Split::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn cuts_input() {
        let mut h = Harness::new("Split", "sizes: [1, 2]", &[v(3)]);
        let y = h.run(&[&[1.0, 2.0, 3.0]], 1);
        assert_close(&y[0], &[1.0]);
        assert_close(&y[1], &[2.0, 3.0]);
    }
}
