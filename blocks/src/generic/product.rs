//! `Product`: multiplies inputs of one shape element by element.

use super::nary::SameShape;
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Shape, Tick};

ctrlgraph_core::params! {
    /// Parameters of [`Product`].
    pub struct ProductParams {
        /// Number of inputs (at least 1).
        count: usize = 2,
    }
}

/// y = in0 ⊙ in1 ⊙ … (element-wise).
#[derive(Clone, Debug)]
pub struct Product {
    count: usize,
    shape: SameShape,
}

impl Product {
    /// Checks the parameters.
    pub fn new(p: ProductParams) -> Result<Self, Vec<ParamError>> {
        if p.count == 0 || p.count > ctrlgraph_core::MAX_PORTS {
            return Err(vec![ParamError::new(
                "count",
                format!(
                    "`count` is {}; it must be 1 to {}",
                    p.count,
                    ctrlgraph_core::MAX_PORTS
                ),
            )
            .hint("a product needs at least one input, e.g. count: 2")]);
        }
        Ok(Product {
            count: p.count,
            shape: SameShape::new(p.count),
        })
    }
}

impl Block for Product {
    fn spec(&self) -> BlockSpec {
        self.shape
            .spec("factor", "element-wise product of the inputs")
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.shape.infer(inputs)
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(SameShape::OUT_Y);
        out.copy_from_slice(u.get(SameShape::IN0));
        for i in SameShape::IN0 + 1..self.count {
            out.iter_mut().zip(u.get(i)).for_each(|(o, x)| *o *= x);
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Product`.
pub fn register(r: &mut Registry) {
    r.register::<ProductParams, Product, _>(
        "Product",
        "generic",
        "Element-wise product of its inputs: y = in0 ⊙ in1 ⊙ … ⊙ in(count-1). All `count` inputs have direct \
         feedthrough and the same inferred shape, which is also the output's.",
        "count: 3",
        |p, _| Product::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn multiplies_element_wise() {
        let mut h = Harness::new("Product", "count: 3", &[v(2), v(2), v(2)]);
        let y = h.run(&[&[1.0, 2.0], &[3.0, -4.0], &[0.5, 2.0]], 1);
        assert_close(&y[0], &[1.5, -16.0]);
        assert!(build_err("Product", "count: 0").contains("`count` is 0"));
        assert!(build_err("Product", "count: -1").contains("ill-typed"));
    }
}
