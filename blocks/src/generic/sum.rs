//! `Sum`: adds and subtracts inputs of one shape.

use super::nary::SameShape;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Sum`].
    pub struct SumParams {
        /// One `+` or `-` per input, in order: `"+-"` computes in0 - in1.
        signs: String = "++".to_string(),
    }
}

/// y = Σ_i s_i · in_i.
#[derive(Clone, Debug)]
pub struct Sum {
    signs: Vec<f64>,
    shape: SameShape,
}

impl Sum {
    /// Checks the parameters.
    pub fn new(p: SumParams) -> Result<Self, Vec<ParamError>> {
        let hint = "write one `+` or `-` per input, e.g. \"+-\" for in0 - in1";
        if p.signs.is_empty() {
            return Err(vec![ParamError::new("signs", "`signs` is empty").hint(hint)]);
        }
        if p.signs.len() > ctrlgraph_core::MAX_PORTS {
            return Err(vec![ParamError::new(
                "signs",
                format!(
                    "`signs` has {} characters; a block has at most {} inputs",
                    p.signs.len(),
                    ctrlgraph_core::MAX_PORTS
                ),
            )
            .hint(hint)]);
        }
        if let Some(c) = p.signs.chars().find(|c| *c != '+' && *c != '-') {
            return Err(vec![ParamError::new(
                "signs",
                format!("`signs` contains `{c}`; only `+` and `-` are allowed"),
            )
            .hint(hint)]);
        }
        let signs: Vec<f64> = p
            .signs
            .chars()
            .map(|c| if c == '+' { 1.0 } else { -1.0 })
            .collect();
        Ok(Sum {
            shape: SameShape::new(signs.len()),
            signs,
        })
    }
}

impl Block for Sum {
    fn spec(&self) -> BlockSpec {
        self.shape
            .spec("input (added or subtracted by its sign)", "Σ sign_i · in_i")
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.shape.infer(inputs)
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(SameShape::OUT_Y);
        out.fill(0.0);
        for (i, s) in self.signs.iter().enumerate() {
            out.iter_mut().zip(u.get(i)).for_each(|(o, x)| *o += s * x);
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// D = [s_0 I, s_1 I, …].
    fn jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let w = u.get(0).len();
        let cols = w * self.signs.len();
        let mut j = Jacobian::zeros(0, cols, w);
        for (k, s) in self.signs.iter().enumerate() {
            for i in 0..w {
                j.d[i * cols + k * w + i] = *s;
            }
        }
        Some(j)
    }
}

/// Registers `Sum`.
pub fn register(r: &mut Registry) {
    r.register::<SumParams, Sum, _>(
        "Sum",
        "generic",
        "Adds and subtracts its inputs element-wise: y = Σ_i s_i · in_i, where s_i is +1 or -1 from the i-th \
         character of `signs`. There is one input `in0`, `in1`, … per sign, all with direct feedthrough and all of \
         the same inferred shape, which is also the output's.",
        "signs: \"+-\"",
        |p, _| Sum::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::Shape;

    #[test]
    fn adds_with_signs() {
        let mut h = Harness::new("Sum", "signs: \"+-+\"", &[v(2), v(2), v(2)]);
        assert!((0..3).all(|i| h.feedthrough(i)));
        // [1, 2] - [10, 20] + [100, 200]
        let y = h.run(&[&[1.0, 2.0], &[10.0, 20.0], &[100.0, 200.0]], 1);
        assert_close(&y[0], &[91.0, 182.0]);
    }

    #[test]
    fn shape_mismatch_names_both_ports() {
        let b = build("Sum", "signs: \"++\"").unwrap();
        let e = Harness::from_block(b, &[v(2), Shape::matrix(2, 2)])
            .err()
            .unwrap();
        assert_eq!(
            e,
            "inputs must all have the same shape: `in1` is [2x2] but `in0` is [2]"
        );
    }

    #[test]
    fn rejects_bad_signs() {
        assert!(build_err("Sum", "signs: \"+*\"").contains("`signs` contains `*`"));
        assert!(build_err("Sum", "signs: \"\"").contains("`signs` is empty"));
    }
}
