//! `Expr`: outputs written as expressions of named inputs, parameters and the time, in the diagram itself:
//! `Expr(inputs: {"x": 8}, outputs: {"u": "[-k*x[4] - c*x[0], atan2(x[1], x[0])]"}, params: {"k": 1.2, "c": 0.4})`.
//!
//! Each output string is parsed and checked when the diagram loads (every name known, every call with the right
//! number of arguments, every index inside its port) and compiled to postfix code for a stack machine whose stack
//! is sized at load, so a tick allocates nothing. The language and why it is our own are in
//! [`ctrlgraph_core::expr`].
//!
//! Ports are listed in the order of their names (the parameters are RON maps, which keep no order); wires name
//! ports, so the order only shows in the catalog and in `linearize`'s input and output vectors.

use ctrlgraph_core::expr::{self as lang, LangError, Program, Scope};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick, MAX_PORTS,
    MAX_WIDTH,
};
use std::collections::BTreeMap;

ctrlgraph_core::params! {
    /// Parameters of [`Expr`].
    pub struct ExprParams {
        /// Input ports by name, each with its number of elements: `{"x": 8, "r": 1}`. Every input has direct
        /// feedthrough. A one-element input is used bare (`r`), a wider one element by element (`x[0]`).
        inputs: BTreeMap<String, usize> = BTreeMap::new(),
        /// Output ports by name, each an expression: `{"u": "-k*x[0]"}` gives a one-element output, a list
        /// `{"v": "[x[1], -x[0]]"}` an output of that many elements.
        outputs: BTreeMap<String, String>,
        /// Named numbers the expressions use: `{"k": 1.2}` (a value may be a `"$const"`).
        params: BTreeMap<String, f64> = BTreeMap::new(),
    }
}

/// Outputs computed by compiled expressions.
#[derive(Clone, Debug)]
pub struct Expr {
    inputs: Vec<(String, usize)>,
    outputs: Vec<(String, usize)>,
    program: Program,
}

/// Checks that every key of a name map is a name an expression can use (also used by the `Ode` block).
pub(crate) fn check_names<'a>(
    param: &str,
    what: &str,
    names: impl Iterator<Item = &'a String>,
    errs: &mut Vec<ParamError>,
) {
    for n in names {
        let why = if !lang::is_name(n) {
            "is not a name: use letters, digits and `_`, starting with a letter or `_`"
        } else if n == "t" {
            "is the time in expressions"
        } else if lang::is_function(n) {
            "is a function of the expression language"
        } else {
            continue;
        };
        errs.push(ParamError::new(param, format!("{what} `{n}` {why}")).hint("rename it"));
    }
}

/// The checks `Expr` and `Ode` share on their interface: names (see [`check_names`]), no input also a parameter,
/// input widths and port counts in range, at least one output (`example` shows one), finite parameters.
pub(crate) fn check_interface<'a>(
    inputs: &BTreeMap<String, usize>,
    outputs: impl ExactSizeIterator<Item = &'a String>,
    params: &BTreeMap<String, f64>,
    example: &str,
    errs: &mut Vec<ParamError>,
) {
    let n_outputs = outputs.len();
    check_names("inputs", "input", inputs.keys(), errs);
    check_names("outputs", "output", outputs, errs);
    check_names("params", "parameter", params.keys(), errs);
    for n in inputs.keys().filter(|n| params.contains_key(*n)) {
        errs.push(
            ParamError::new("params", format!("`{n}` is both an input and a parameter"))
                .hint("rename one of them"),
        );
    }
    for (n, w) in inputs {
        if *w == 0 || *w > MAX_WIDTH {
            errs.push(
                ParamError::new(
                    "inputs",
                    format!("input `{n}` has {w} elements; an input has 1 to {MAX_WIDTH}"),
                )
                .hint(format!("write e.g. {{\"{n}\": 1}}")),
            );
        }
    }
    for (param, n) in [("inputs", inputs.len()), ("outputs", n_outputs)] {
        if n > MAX_PORTS {
            errs.push(ParamError::new(
                param,
                format!("{n} ports; a block has at most {MAX_PORTS}"),
            ));
        }
    }
    if n_outputs == 0 {
        errs.push(
            ParamError::new("outputs", "`outputs` is empty")
                .hint(format!("give at least one output, e.g. {example}")),
        );
    }
    for (k, v) in params.iter().filter(|(_, v)| !v.is_finite()) {
        errs.push(ParamError::new(
            "params",
            format!("parameter `{k}` is {v}; it must be a finite number"),
        ));
    }
}

/// The located message of an error in expression `src` of parameter `param`, `what` naming the expression
/// (`output `u``): the column, the message and the string with a caret under the column (also used by `Ode`).
pub(crate) fn located(param: &str, what: &str, src: &str, e: LangError) -> ParamError {
    ParamError::expr(
        param,
        format!(
            "{what}, column {}: {}{}",
            e.col,
            e.message,
            lang::caret(src, e.col)
        ),
    )
    .hint(e.hint)
}

/// Compiles the `outputs` parameter (port name → expression, port k writing output k) of `Expr` and `Ode`: the
/// program's ops and each port's (name, width); a bad or too wide output is pushed to `errs`.
pub(crate) fn compile_outputs(
    outputs: &BTreeMap<String, String>,
    scope: &Scope,
    errs: &mut Vec<ParamError>,
) -> (Vec<lang::Op>, Vec<(String, usize)>) {
    let mut ops = Vec::new();
    let mut ports = Vec::new();
    for (port, (name, src)) in outputs.iter().enumerate() {
        match lang::compile(src, scope, port) {
            Ok((code, width)) => {
                ops.extend(code);
                ports.push((name.clone(), width));
            }
            Err(e) => errs.push(located("outputs", &format!("output `{name}`"), src, e)),
        }
    }
    if let Some((name, w)) = ports.iter().find(|(_, w)| *w > MAX_WIDTH) {
        errs.push(ParamError::new(
            "outputs",
            format!("output `{name}` has {w} elements; an output has at most {MAX_WIDTH}"),
        ));
    }
    (ops, ports)
}

impl Expr {
    /// Checks the names and compiles every output, reporting every bad output at once.
    pub fn new(p: ExprParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        check_interface(
            &p.inputs,
            p.outputs.keys(),
            &p.params,
            "outputs: {\"y\": \"2*x\"}",
            &mut errs,
        );
        if !errs.is_empty() {
            return Err(errs);
        }
        let inputs: Vec<(String, usize)> = p.inputs.into_iter().collect();
        let scope = Scope::new(&inputs, &p.params);
        let (ops, outputs) = compile_outputs(&p.outputs, &scope, &mut errs);
        if !errs.is_empty() {
            return Err(errs);
        }
        Ok(Expr {
            inputs,
            outputs,
            program: Program::new(ops),
        })
    }
}

impl Block for Expr {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: self
                .inputs
                .iter()
                .map(|(n, w)| {
                    PortSpec::input(n, Shape::vector(*w)).doc("an input of the expressions")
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
        self.program.run(tick.t, &[], u, y);
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Expr`.
pub fn register(r: &mut Registry) {
    r.register::<ExprParams, Expr, _>(
        "Expr",
        "generic",
        "Outputs defined by expressions of its inputs, of `params` and of `t` (the tick time), written in the \
         diagram and checked when it loads: + - * / ^ (right-associative, above unary minus: -x^2 = -(x^2)), \
         comparisons < <= > >= == != (1 or 0), if(c, a, b), and sin cos tan asin acos atan atan2(y, x) sinh cosh \
         tanh exp ln log10 sqrt abs sign floor min max (2 or more arguments) pow hypot clamp(x, lo, hi). One input \
         port per entry of `inputs` (direct feedthrough), one output per entry of `outputs`: a scalar expression, \
         or a list [a, b, …] for a vector. A NaN operand gives NaN. No state; see docs/diagram-language.md \
         (Expressions).",
        "inputs: {\"x\": 2}, outputs: {\"u\": \"-k*x[1] - c*x[0]\", \"v\": \"[atan2(x[1], x[0]), if(t < 1, 0, 1)]\"}, \
         params: {\"k\": 1.2, \"c\": 0.4}",
        |p, _| Expr::new(p),
    );
}

#[cfg(test)]
mod tests;
