//! `Ode`: a nonlinear continuous plant written in the diagram as ẋ = f(t, x, u) and y = g(t, x, u):
//! `Ode(states: 2, x0: [1.0, 0.0], inputs: {"u": 1}, params: {"k": 4.0, "c": 0.1},
//! dx: ["x[1]", "-k*x[0] - c*x[1] + u"], outputs: {"y": "x[0]", "v": "x[1]"})`.
//!
//! The expressions are those of the `Expr` block ([`ctrlgraph_core::expr`]) with one more name, `x`, the state
//! vector: parsed, checked and compiled when the diagram loads, evaluated without allocating. The diagram's solver
//! integrates `x` between ticks (`cont_len`, `derivatives`); `write_cont` sets the state of each stage before the
//! solver asks for outputs or derivatives, so `output` always computes from the stage being evaluated.
//!
//! An input has direct feedthrough only when some output expression reads it: a plant whose outputs are functions
//! of the state alone (`y = x[0]`) closes a feedback loop without an algebraic loop, however `dx` uses the input.

use crate::generic::expr::{check_interface, compile_outputs, located};
use ctrlgraph_core::expr::{Program, Scope};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The derivatives as written: a list of one expression per state, or one string `"[a, b, …]"`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Exprs {
    /// `dx: "[x[1], -x[0]]"`.
    One(String),
    /// `dx: ["x[1]", "-x[0]"]`.
    Each(Vec<String>),
}

/// Most continuous states of one `Ode` (a bound on a typo in `states`, like `MAX_WIDTH` for signals).
pub const MAX_STATES: usize = 4096;

ctrlgraph_core::params! {
    /// Parameters of [`Ode`].
    pub struct OdeParams {
        /// Number of continuous states n (the length of `x`).
        states: usize,
        /// Initial state x(0), n numbers; `[]` is all zeros.
        x0: Vec<f64> = Vec::new(),
        /// Input ports by name, each with its number of elements: `{"u": 1}`. An input used by no output
        /// expression has no direct feedthrough.
        inputs: BTreeMap<String, usize> = BTreeMap::new(),
        /// Named numbers the expressions use: `{"k": 4.0}` (a value may be a `"$const"`).
        params: BTreeMap<String, f64> = BTreeMap::new(),
        /// The derivative ẋ: n expressions of `x`, the inputs, the parameters and `t`, as a list
        /// `["x[1]", "-k*x[0]"]` or one string `"[x[1], -k*x[0]]"`.
        dx: Exprs,
        /// Output ports by name, each an expression of the same names: `{"y": "x[0]"}`, or a list
        /// `{"p": "[x[0], x[1]]"}` for an output of that many elements.
        outputs: BTreeMap<String, String>,
        /// Names of the states for messages and logs (`["pos", "vel"]`); `[]` names them `x[0]`, `x[1]`, ….
        names: Vec<String> = Vec::new(),
    }
}

/// A continuous plant given by expressions.
#[derive(Clone, Debug)]
pub struct Ode {
    inputs: Vec<(String, usize)>,
    outputs: Vec<(String, usize)>,
    /// Per input: read by an output expression.
    feedthrough: Vec<bool>,
    names: Vec<String>,
    x0: Vec<f64>,
    x: Vec<f64>,
    /// Stores ẋ[i] at element i of a flat slice.
    dx: Program,
    /// Stores into the output ports.
    out: Program,
}

impl Ode {
    /// Checks the parameters and compiles every expression, reporting every problem at once.
    pub fn new(p: OdeParams) -> Result<Self, Vec<ParamError>> {
        let n = p.states;
        let mut errs = Vec::new();
        if n == 0 || n > MAX_STATES {
            errs.push(
                ParamError::new(
                    "states",
                    format!("`states` is {n}; an Ode has 1 to {MAX_STATES} states"),
                )
                .hint("give the length of the state vector x, e.g. states: 2"),
            );
        }
        if !p.x0.is_empty() && p.x0.len() != n {
            errs.push(
                ParamError::new(
                    "x0",
                    format!("`x0` has {} numbers but `states` is {n}", p.x0.len()),
                )
                .hint(format!("give {n} numbers, or [] for all zeros")),
            );
        }
        if !p.names.is_empty() && p.names.len() != n {
            errs.push(
                ParamError::new(
                    "names",
                    format!("`names` has {} names but `states` is {n}", p.names.len()),
                )
                .hint(format!("give {n} names, or [] for x[0], x[1], …")),
            );
        }
        check_interface(
            &p.inputs,
            p.outputs.keys(),
            &p.params,
            "outputs: {\"y\": \"x[0]\"}",
            &mut errs,
        );
        for (param, what, names) in [
            ("inputs", "input", p.inputs.keys().collect::<Vec<_>>()),
            ("params", "parameter", p.params.keys().collect()),
        ] {
            if names.iter().any(|k| *k == "x") {
                errs.push(
                    ParamError::new(
                        param,
                        format!("{what} `x` is the state in an Ode's expressions"),
                    )
                    .hint("rename it"),
                );
            }
        }
        if !errs.is_empty() {
            return Err(errs);
        }
        let inputs: Vec<(String, usize)> = p.inputs.into_iter().collect();
        let scope = Scope {
            inputs: &inputs,
            params: &p.params,
            state: n,
            time: true,
        };
        // ẋ: each list entry i stores at element i (port i, index 0), one string "[…]" at its own indices.
        let mut dx_ops = Vec::new();
        let count = match &p.dx {
            Exprs::Each(list) => {
                for (i, src) in list.iter().enumerate() {
                    match ctrlgraph_core::expr::compile(src, &scope, i) {
                        Ok((code, 1)) => dx_ops.extend(code),
                        Ok((_, w)) => errs.push(
                            ParamError::expr(
                                "dx",
                                format!("dx[{i}] is a list of {w}; each entry is the derivative of one state"),
                            )
                            .hint("write one expression per state, or the whole dx as one string \"[…]\""),
                        ),
                        Err(e) => errs.push(located("dx", &format!("dx[{i}]"), src, e)),
                    }
                }
                list.len()
            }
            Exprs::One(src) => match ctrlgraph_core::expr::compile(src, &scope, 0) {
                Ok((code, w)) => {
                    dx_ops.extend(code);
                    w
                }
                Err(e) => {
                    errs.push(located("dx", "dx", src, e));
                    n
                }
            },
        };
        if count != n {
            errs.push(
                ParamError::new(
                    "dx",
                    format!(
                        "`dx` has {count} expression{} but `states` is {n}",
                        if count == 1 { "" } else { "s" }
                    ),
                )
                .hint(format!("give one derivative per state: {n} expressions")),
            );
        }
        let (out_ops, outputs) = compile_outputs(&p.outputs, &scope, &mut errs);
        if !errs.is_empty() {
            return Err(errs);
        }
        let out = Program::new(out_ops);
        let feedthrough = (0..inputs.len()).map(|i| out.reads_input(i)).collect();
        let x0 = if p.x0.is_empty() { vec![0.0; n] } else { p.x0 };
        let names = if p.names.is_empty() {
            (0..n).map(|i| format!("x[{i}]")).collect()
        } else {
            p.names
        };
        Ok(Ode {
            inputs,
            outputs,
            feedthrough,
            names,
            x: x0.clone(),
            x0,
            dx: Program::new(dx_ops),
            out,
        })
    }
}

impl Block for Ode {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: self
                .inputs
                .iter()
                .zip(&self.feedthrough)
                .map(|((n, w), ft)| {
                    let p = PortSpec::input(n, Shape::vector(*w));
                    if *ft {
                        p.doc("an input of the expressions, read by an output")
                    } else {
                        p.no_feedthrough()
                            .doc("an input of the derivatives (no output reads it)")
                    }
                })
                .collect(),
            outputs: self
                .outputs
                .iter()
                .map(|(n, w)| PortSpec::output(n, Shape::vector(*w)).doc("its expression's value"))
                .collect(),
        }
    }
    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        self.out.run(tick.t, &self.x, u, y);
    }
    /// The state moves only through the solver: no discrete update.
    fn has_update(&self) -> bool {
        false
    }
    fn reset(&mut self) {
        self.x.copy_from_slice(&self.x0);
    }
    fn cont_len(&self) -> usize {
        self.x.len()
    }
    fn cont_names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn read_cont(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn write_cont(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    fn derivatives(&self, tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        self.dx.run(tick.t, &self.x, u, dx);
    }
}

/// Registers `Ode`.
pub fn register(r: &mut Registry) {
    r.register::<OdeParams, Ode, _>(
        "Ode",
        "continuous",
        "Nonlinear continuous plant ẋ = f(t, x, u), y = g(t, x, u) written as expressions (the language of `Expr`, \
         plus the state vector `x`, indexed x[0] … x[states−1]): `dx` gives one derivative per state (a list of \
         strings or one string \"[…]\"), `outputs` one expression per output port. x(0) = `x0`; the diagram's \
         solver integrates x between ticks. One input port per entry of `inputs`; an input has direct feedthrough \
         only when an output expression reads it, so y = x[0] closes a loop through `dx`'s inputs without an \
         algebraic loop. Checked when the diagram loads (names, arities, indices, one derivative per state), \
         evaluated without allocating. See docs/diagram-language.md (Expressions).",
        "states: 2, x0: [1.0, 0.0], inputs: {\"u\": 1}, params: {\"k\": 4.0, \"c\": 0.1}, \
         dx: [\"x[1]\", \"-k*x[0] - c*x[1] + u\"], outputs: {\"y\": \"x[0]\", \"v\": \"x[1]\"}",
        |p, _| Ode::new(p),
    );
}

#[cfg(test)]
mod tests {
    //! `Ode` against hand-computed derivatives and a harmonic oscillator's analytic solution (a small RK4 here,
    //! independent of the diagram's solver), its feedthrough, and its load errors.

    use super::*;
    use ctrlgraph_core::registry::parse_param_text;
    use ctrlgraph_core::{BuildCtx, Code, Slot};

    fn build(params: &str) -> Result<Box<dyn Block>, Vec<ParamError>> {
        let mut r = Registry::new();
        register(&mut r);
        let p = parse_param_text(params).unwrap_or_else(|e| panic!("bad RON in test: {e}"));
        r.get("Ode").unwrap().build(&p, &BuildCtx::for_tests(0.01))
    }

    fn ok(params: &str) -> Box<dyn Block> {
        build(params).unwrap_or_else(|e| panic!("Ode({params}): {e:?}"))
    }

    fn errors(params: &str) -> Vec<ParamError> {
        match build(params) {
            Ok(_) => panic!("Ode({params}) built but should have failed"),
            Err(e) => e,
        }
    }

    fn tick(t: f64) -> Tick {
        Tick {
            index: 0,
            t,
            dt: 0.01,
        }
    }

    /// ẋ of `b` at time `t`, state `x`, one input `u` of `u.len()` elements.
    fn deriv(b: &mut dyn Block, t: f64, x: &[f64], u: &[f64]) -> Vec<f64> {
        b.write_cont(x);
        let slots = [Slot {
            offset: 0,
            len: u.len(),
        }];
        let mut dx = vec![f64::NAN; x.len()];
        b.derivatives(
            &tick(t),
            &Inputs::new(u, &slots[..usize::from(!u.is_empty())]),
            &mut dx,
        );
        dx
    }

    /// Every output of `b` (ports of `widths`) at time `t` from the state last written, inputs `u`.
    fn outputs(b: &mut dyn Block, t: f64, u: &[f64], widths: &[usize]) -> Vec<f64> {
        let slots = [Slot {
            offset: 0,
            len: u.len(),
        }];
        let mut off = 0;
        let out_slots: Vec<Slot> = widths
            .iter()
            .map(|w| {
                off += w;
                Slot {
                    offset: off - w,
                    len: *w,
                }
            })
            .collect();
        let mut y = vec![f64::NAN; off];
        b.output(
            &tick(t),
            &Inputs::new(u, &slots[..usize::from(!u.is_empty())]),
            &mut Outputs::new(&mut y, &out_slots),
        );
        y
    }

    const SPRING: &str = "states: 2, x0: [1.0, 0.0], inputs: {\"u\": 1}, params: {\"k\": 4.0, \"c\": 0.1}, \
                          dx: [\"x[1]\", \"-k*x[0] - c*x[1] + u[0]\"], outputs: {\"y\": \"[x[0]]\", \"v\": \"[x[1]]\"}";

    #[test]
    fn derivatives_and_outputs_are_the_expressions() {
        let mut b = ok(SPRING);
        assert_eq!(b.cont_len(), 2);
        assert_eq!(b.cont_names(), ["x[0]", "x[1]"]);
        assert!(!b.has_update());
        let mut x = [0.0; 2];
        b.read_cont(&mut x);
        assert_eq!(x, [1.0, 0.0], "x0");
        let (x, u) = ([0.5, -0.2], 0.3);
        assert_eq!(
            deriv(&mut *b, 0.0, &x, &[u]),
            [-0.2, -4.0 * 0.5 - 0.1 * -0.2 + u]
        );
        // Outputs in name order (v, y), from the state written last; u is not read by them.
        assert_eq!(outputs(&mut *b, 0.0, &[f64::NAN], &[1, 1]), [-0.2, 0.5]);
        // The same system with dx as one string gives the same numbers.
        let mut one = ok(&SPRING.replace(
            "dx: [\"x[1]\", \"-k*x[0] - c*x[1] + u[0]\"]",
            "dx: \"[x[1], -k*x[0] - c*x[1] + u]\"",
        ));
        assert_eq!(
            deriv(&mut *one, 0.0, &x, &[u]),
            deriv(&mut *b, 0.0, &x, &[u])
        );
        // reset restores x0.
        b.reset();
        let mut x = [0.0; 2];
        b.read_cont(&mut x);
        assert_eq!(x, [1.0, 0.0]);
    }

    #[test]
    fn an_input_has_feedthrough_only_when_an_output_reads_it() {
        let spec = ok(SPRING).spec();
        assert_eq!(spec.inputs.len(), 1);
        assert!(!spec.inputs[0].feedthrough, "y = x[0] does not read u");
        let params = "states: 1, inputs: {\"a\": 1, \"b\": 2}, dx: [\"a - x[0]\"], \
                      outputs: {\"y\": \"x[0] + b[1] * t\"}";
        let mut b = ok(params);
        let spec = b.spec();
        let ft: Vec<(&str, bool)> = spec
            .inputs
            .iter()
            .map(|p| (p.name.as_str(), p.feedthrough))
            .collect();
        assert_eq!(ft, [("a", false), ("b", true)]);
        assert_eq!(b.cont_names(), ["x[0]"]);
        // Both inputs are read by derivatives and outputs through their own ports: a = 2, b = [0, 3].
        let slots = [Slot { offset: 0, len: 1 }, Slot { offset: 1, len: 2 }];
        let ubuf = [2.0, 0.0, 3.0];
        b.write_cont(&[0.5]);
        let mut dx = [0.0];
        b.derivatives(&tick(0.0), &Inputs::new(&ubuf, &slots), &mut dx);
        assert_eq!(dx, [1.5]);
        let mut y = [0.0];
        let out_slots = [Slot { offset: 0, len: 1 }];
        b.output(
            &tick(0.25),
            &Inputs::new(&ubuf, &slots),
            &mut Outputs::new(&mut y, &out_slots),
        );
        assert_eq!(y, [0.5 + 3.0 * 0.25]);
        let named = ok("states: 2, dx: \"[x[1], -x[0]]\", outputs: {\"y\": \"x[0]\"}, names: [\"pos\", \"vel\"]");
        assert_eq!(named.cont_names(), ["pos", "vel"]);
    }

    /// x'' = −w² x, x(0) = 1, x'(0) = 0 integrated with classic RK4 (h = 1 ms, 5 s) through the block's
    /// `write_cont`/`derivatives`: x = cos(w t), x' = −w sin(w t) to 1e-8, and the outputs read the state.
    #[test]
    fn harmonic_oscillator_matches_cos_and_sin() {
        let w: f64 = 2.0;
        let mut b = ok(&format!(
            "states: 2, x0: [1.0, 0.0], params: {{\"w\": {w:?}}}, dx: [\"x[1]\", \"-w^2*x[0]\"], \
             outputs: {{\"pv\": \"[x[0], x[1]]\"}}"
        ));
        let (h, steps) = (1e-3, 5000);
        let mut x = [0.0; 2];
        b.read_cont(&mut x);
        let mut worst: f64 = 0.0;
        for k in 0..steps {
            let t = k as f64 * h;
            let f = |b: &mut Box<dyn Block>, t: f64, x: &[f64]| deriv(&mut **b, t, x, &[]);
            let k1 = f(&mut b, t, &x);
            let x2: Vec<f64> = (0..2).map(|i| x[i] + h / 2.0 * k1[i]).collect();
            let k2 = f(&mut b, t + h / 2.0, &x2);
            let x3: Vec<f64> = (0..2).map(|i| x[i] + h / 2.0 * k2[i]).collect();
            let k3 = f(&mut b, t + h / 2.0, &x3);
            let x4: Vec<f64> = (0..2).map(|i| x[i] + h * k3[i]).collect();
            let k4 = f(&mut b, t + h, &x4);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            let t = t + h;
            b.write_cont(&x);
            let y = outputs(&mut *b, t, &[], &[2]);
            assert_eq!(y, x, "the output is the state");
            worst = worst
                .max((x[0] - (w * t).cos()).abs())
                .max((x[1] + w * (w * t).sin()).abs());
        }
        assert!(worst < 1e-8, "largest error {worst:e}");
    }

    #[track_caller]
    fn one_error(params: &str) -> ParamError {
        let mut e = errors(params);
        assert_eq!(e.len(), 1, "{e:?}");
        e.remove(0)
    }

    #[test]
    fn bad_expressions_are_located_with_bad_expr() {
        let base = |dx: &str, out: &str| {
            format!("states: 2, inputs: {{\"u\": 1}}, params: {{\"k\": 4.0}}, dx: {dx}, outputs: {{\"y\": {out:?}}}")
        };
        let cases: [(String, &str, &str, &str); 5] = [
            (
                base("[\"x[1]\", \"-kk*x[0]\"]", "x[0]"),
                "dx",
                "dx[1], column 2: unknown name `kk`\n    -kk*x[0]\n     ^",
                "did you mean `k`? names here: u (input), x[0..2] (state), k (parameter), t (time)",
            ),
            (
                base("[\"x[1]\", \"x[2]\"]", "x[0]"),
                "dx",
                "dx[1], column 3: index 2 is past the end of the state `x`, which has 2 elements\n    x[2]\n      ^",
                "indices of `x` run from 0 to 1",
            ),
            (
                base("\"[x[1], atan2(x[0])]\"", "x[0]"),
                "dx",
                "dx, column 8: `atan2` takes 2 arguments, found 1 argument\n    [x[1], atan2(x[0])]\n           ^",
                "call it as atan2(y, x)",
            ),
            (
                base("[\"x[1]\", \"u\"]", "u[1]"),
                "outputs",
                "output `y`, column 3: index 1 is past the end of input `u`, which has 1 element\n    u[1]\n      ^",
                "indices of `u` run from 0 to 0",
            ),
            (
                base("[\"x[1]\", \"u\"]", "2 * x"),
                "outputs",
                "output `y`, column 5: the state `x` has 2 elements: an expression takes one at a time\n    2 * x\n        ^",
                "index it: x[0] … x[1]",
            ),
        ];
        for (params, param, message, hint) in cases {
            let e = one_error(&params);
            assert_eq!(e.code(), Code::BadExpr, "{params}");
            assert_eq!(e.param.as_deref(), Some(param), "{params}");
            assert_eq!(e.message, message, "{params}");
            assert_eq!(e.hint.as_deref(), Some(hint), "{params}");
        }
    }

    #[test]
    fn sizes_and_names_are_checked() {
        let got = |params: &str| -> Vec<(String, String)> {
            errors(params)
                .into_iter()
                .map(|e| (e.param.unwrap_or_default(), e.message))
                .collect()
        };
        let pair = |p: &str, m: &str| (p.to_string(), m.to_string());
        assert_eq!(
            got("states: 2, dx: [\"x[1]\"], outputs: {\"y\": \"x[0]\"}"),
            [pair("dx", "`dx` has 1 expression but `states` is 2")]
        );
        assert_eq!(
            got("states: 2, dx: \"[x[1], -x[0], 0]\", outputs: {\"y\": \"x[0]\"}"),
            [pair("dx", "`dx` has 3 expressions but `states` is 2")]
        );
        assert_eq!(
            got("states: 2, x0: [1.0], names: [\"p\"], dx: [\"x[1]\", \"-x[0]\"], outputs: {}"),
            [
                pair("x0", "`x0` has 1 numbers but `states` is 2"),
                pair("names", "`names` has 1 names but `states` is 2"),
                pair("outputs", "`outputs` is empty"),
            ]
        );
        assert_eq!(
            got("states: 0, dx: [], outputs: {\"y\": \"1\"}"),
            [pair("states", "`states` is 0; an Ode has 1 to 4096 states")]
        );
        assert_eq!(
            got("states: 1, inputs: {\"x\": 1, \"t\": 1}, params: {\"x\": 1.0}, dx: [\"0\"], outputs: {\"y\": \"1\"}"),
            [
                pair("inputs", "input `t` is the time in expressions"),
                pair("params", "`x` is both an input and a parameter"),
                pair("inputs", "input `x` is the state in an Ode's expressions"),
                pair("params", "parameter `x` is the state in an Ode's expressions"),
            ]
        );
        let e = one_error("states: 1, dx: 3, outputs: {\"y\": \"x[0]\"}");
        assert_eq!(
            e.hint.as_deref(),
            Some("`dx` must be a list of expression strings, e.g. [\"x[1]\", \"-x[0]\"], or one string \"[…]\"")
        );
        let e = one_error("states: 1, dx: [\"[x[0], 1]\"], outputs: {\"y\": \"x[0]\"}");
        assert_eq!(
            e.message,
            "dx[0] is a list of 2; each entry is the derivative of one state"
        );
    }
}
