//! `MathFunction`: one function of the standard library applied to every element (sin, cos, tanh, exp…), for
//! nonlinear plants and laws built from blocks (a pendulum's sin θ).

use super::nary::SameShape;
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Shape, Tick};

ctrlgraph_core::params! {
    /// Parameters of [`MathFunction`].
    pub struct MathFunctionParams {
        /// One of sin, cos, tan, asin, acos, atan, sinh, cosh, tanh, exp, ln, sqrt, abs, square, sign.
        function: String,
    }
}

/// An element-wise map.
type Map = fn(f64) -> f64;

/// The function names and their maps, in the order the catalog lists them.
const FUNCTIONS: [(&str, Map); 15] = [
    ("sin", f64::sin),
    ("cos", f64::cos),
    ("tan", f64::tan),
    ("asin", f64::asin),
    ("acos", f64::acos),
    ("atan", f64::atan),
    ("sinh", f64::sinh),
    ("cosh", f64::cosh),
    ("tanh", f64::tanh),
    ("exp", f64::exp),
    ("ln", f64::ln),
    ("sqrt", f64::sqrt),
    ("abs", f64::abs),
    ("square", |x| x * x),
    ("sign", |x| {
        if x > 0.0 {
            1.0
        } else if x < 0.0 {
            -1.0
        } else {
            0.0
        }
    }),
];

/// y_i = f(u_i).
#[derive(Clone, Debug)]
pub struct MathFunction {
    f: Map,
    ports: SameShape,
}

impl MathFunction {
    /// Checks the parameters.
    pub fn new(p: MathFunctionParams) -> Result<Self, Vec<ParamError>> {
        match FUNCTIONS.iter().find(|(n, _)| *n == p.function) {
            Some((_, f)) => Ok(MathFunction {
                f: *f,
                ports: SameShape::new(1),
            }),
            None => {
                let names: Vec<&str> = FUNCTIONS.iter().map(|(n, _)| *n).collect();
                let hint =
                    match ctrlgraph_core::suggest::closest(&p.function, names.iter().copied()) {
                        Some(s) => format!("did you mean \"{s}\"? known: {}", names.join(", ")),
                        None => format!("known: {}", names.join(", ")),
                    };
                Err(vec![ParamError::new(
                    "function",
                    format!("unknown function \"{}\"", p.function),
                )
                .hint(hint)])
            }
        }
    }
}

impl Block for MathFunction {
    fn spec(&self) -> BlockSpec {
        let mut s = self.ports.spec("u", "f(u), element by element");
        s.inputs[0].name = "u".into();
        s
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.ports.infer(inputs)
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let f = self.f;
        y.get(SameShape::OUT_Y)
            .iter_mut()
            .zip(u.get(SameShape::IN0))
            .for_each(|(o, x)| *o = f(*x));
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `MathFunction`.
pub fn register(r: &mut Registry) {
    r.register::<MathFunctionParams, MathFunction, _>(
        "MathFunction",
        "generic",
        "Applies one function to every element of input `u` (direct feedthrough, shape inferred): sin, cos, tan, \
         asin, acos, atan, sinh, cosh, tanh, exp, ln, sqrt, abs, square or sign. Outside a function's domain the \
         result is NaN, which stops a run with the signal named.",
        "function: \"sin\"",
        |p, _| MathFunction::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn applies_the_function_to_each_element() {
        let mut h = Harness::new("MathFunction", "function: \"sin\"", &[v(2)]);
        let x = [0.5f64, -1.25];
        assert_close(&h.run(&[&x], 1)[0], &[x[0].sin(), x[1].sin()]);
        let e = build_err("MathFunction", "function: \"sine\"");
        assert!(
            e.contains("unknown function \"sine\"") && e.contains("did you mean \"sin\""),
            "{e}"
        );
    }
}
