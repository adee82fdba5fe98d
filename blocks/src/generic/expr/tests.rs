//! `Expr` against Rust's own f64 arithmetic (bit for bit where the same operations are done), its precedence
//! rules, and every load error with its message and column. The language's own tests (fuzzing included) are in
//! `ctrlgraph_core::expr`.

use super::super::testutil::*;
use ctrlgraph_core::{ParamError, PortShape, Shape};

/// Values of a one-output `Expr` of one input `x` of `n` elements at `x = xs`, with parameters `params`.
fn eval_x(expr: &str, xs: &[f64], params: &str) -> Vec<f64> {
    let text = format!(
        "inputs: {{\"x\": {}}}, outputs: {{\"y\": \"{expr}\"}}, params: {{{params}}}",
        xs.len()
    );
    let mut h = Harness::new("Expr", &text, &[v(xs.len())]);
    h.run(&[xs], 1).remove(0)
}

/// The one value of a scalar expression of `x` (two elements, `a` and `b`).
fn ab(expr: &str, a: f64, b: f64) -> f64 {
    let y = eval_x(expr, &[a, b], "");
    assert_eq!(y.len(), 1, "{expr}");
    y[0]
}

/// The one value of an expression without inputs.
fn num(expr: &str) -> f64 {
    let text = format!("outputs: {{\"y\": \"{expr}\"}}");
    let mut h = Harness::new("Expr", &text, &[]);
    h.run(&[], 1)[0][0]
}

#[track_caller]
fn same_bits(actual: f64, expected: f64, what: &str) {
    assert!(
        actual.to_bits() == expected.to_bits() || (actual.is_nan() && expected.is_nan()),
        "{what}: {actual:?} but Rust gives {expected:?}"
    );
}

/// The errors of a build that must fail.
fn errors(params: &str) -> Vec<ParamError> {
    match build("Expr", params) {
        Ok(_) => panic!("Expr({params}) built but should have failed"),
        Err(e) => e,
    }
}

/// The single error of output `y = src` over inputs x[3] and r (one element) and parameters k and c.
fn expr_error(src: &str) -> ParamError {
    let text = format!(
        "inputs: {{\"x\": 3, \"r\": 1}}, outputs: {{\"y\": {src:?}}}, params: {{\"k\": 1.2, \"c\": 0.4}}"
    );
    let mut e = errors(&text);
    assert_eq!(e.len(), 1, "{e:?}");
    let e = e.remove(0);
    assert_eq!(e.param.as_deref(), Some("outputs"));
    e
}

/// The message an error at 1-based `col` of `src` must have: the column, the message, the string and a caret.
fn located(src: &str, col: usize, message: &str) -> String {
    format!(
        "output `y`, column {col}: {message}\n    {src}\n    {}^",
        " ".repeat(col - 1)
    )
}

#[track_caller]
fn assert_error(src: &str, col: usize, message: &str, hint: &str) {
    let e = expr_error(src);
    assert_eq!(e.message, located(src, col, message), "{src}");
    assert_eq!(e.hint.as_deref(), Some(hint), "{src}");
}

const POINTS: [f64; 9] = [0.0, -0.0, 0.3, -0.7, 1.0, 2.5, -3.25, 1e-8, 123.456];

#[test]
fn arithmetic_matches_rust_bit_for_bit() {
    for a in POINTS {
        for b in [0.7, -1.9, 3.0, 1e-3] {
            same_bits(ab("x[0] + x[1]", a, b), a + b, "+");
            same_bits(ab("x[0] - x[1]", a, b), a - b, "-");
            same_bits(ab("x[0] * x[1]", a, b), a * b, "*");
            same_bits(ab("x[0] / x[1]", a, b), a / b, "/");
            same_bits(ab("x[0] ^ x[1]", a, b), a.powf(b), "^");
            same_bits(ab("pow(x[0], x[1])", a, b), a.powf(b), "pow");
            same_bits(ab("-x[0]", a, b), -a, "unary -");
            same_bits(ab("+x[0]", a, b), a, "unary +");
            same_bits(ab("atan2(x[0], x[1])", a, b), a.atan2(b), "atan2");
            same_bits(ab("hypot(x[0], x[1])", a, b), a.hypot(b), "hypot");
            same_bits(ab("min(x[0], x[1])", a, b), a.min(b), "min");
            same_bits(ab("max(x[0], x[1])", a, b), a.max(b), "max");
            // The spec's own example: -k*x[4] - c*x[0] is ((-k)*x4) - (c*x0), left to right.
            same_bits(
                eval_x("-k*x[1] - c*x[0]", &[a, b], "\"k\": 1.2, \"c\": 0.4")[0],
                -1.2 * b - 0.4 * a,
                "law",
            );
        }
    }
    same_bits(ab("x[0] / x[1]", 1.0, 0.0), f64::INFINITY, "1/0");
    // Literals read as Rust reads them.
    same_bits(num("0.1 + .2"), 0.1 + 0.2, "literals");
    same_bits(num("1.5e-3 * 2E2"), 1.5e-3 * 2e2, "exponents");
    same_bits(num("3."), 3.0, "3.");
}

#[test]
fn every_function_matches_rust_bit_for_bit() {
    type F1 = fn(f64) -> f64;
    let one: [(&str, F1); 15] = [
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
        ("log10", f64::log10),
        ("sqrt", f64::sqrt),
        ("abs", f64::abs),
        ("floor", f64::floor),
    ];
    for (name, f) in one {
        for x in POINTS.iter().chain(&[0.999, -0.5, 7.0]) {
            same_bits(
                eval_x(&format!("{name}(x)"), &[*x], "")[0],
                f(*x),
                &format!("{name}({x})"),
            );
        }
    }
    for (x, s) in [(2.5, 1.0), (-1e-300, -1.0), (0.0, 0.0), (-0.0, 0.0)] {
        same_bits(eval_x("sign(x)", &[x], "")[0], s, "sign");
    }
    for x in POINTS {
        same_bits(
            eval_x("clamp(x, -1, 2)", &[x], "")[0],
            x.clamp(-1.0, 2.0),
            "clamp",
        );
    }
    // min and max take any number of arguments ≥ 2, folded left to right.
    same_bits(num("min(3, -2, 5, 0.5)"), -2.0, "min of 4");
    same_bits(num("max(3, -2, 5, 0.5)"), 5.0, "max of 4");
}

#[test]
fn nan_is_never_hidden() {
    let nan = f64::NAN;
    for e in [
        "x[0] < x[1]",
        "x[0] == x[1]",
        "x[0] != x[1]",
        "if(x[0], 1, 2)",
        "min(x[0], x[1])",
        "max(x[1], x[0])",
        "sign(x[0])",
        "clamp(x[1], x[0], 2)",
    ] {
        assert!(ab(e, nan, 1.0).is_nan(), "{e} with x[0] = NaN");
    }
    // A bound inverted at run time gives NaN, not f64::clamp's panic.
    assert!(ab("clamp(0, x[0], x[1])", 1.0, -1.0).is_nan());
    // The branch not taken may be NaN.
    assert_eq!(ab("if(x[1] > 0, x[1], sqrt(-1))", 0.0, 4.0), 4.0);
}

#[test]
fn precedence_and_associativity() {
    let cases: [(&str, f64); 22] = [
        ("1 + 2 * 3", 7.0),
        ("(1 + 2) * 3", 9.0),
        ("1 - 2 - 3", -4.0),
        ("8 / 4 / 2", 1.0),
        ("2 * 3 / 4", 1.5),
        ("2 ^ 3 ^ 2", 512.0),
        ("(2 ^ 3) ^ 2", 64.0),
        ("-2 ^ 2", -4.0),
        ("(-2) ^ 2", 4.0),
        ("2 ^ -1", 0.5),
        ("-2 ^ -2", -0.25),
        ("2 * -3", -6.0),
        ("--3", 3.0),
        ("-+-3", 3.0),
        ("2 ^ 2 * 3", 12.0),
        ("3 * 2 ^ 2", 12.0),
        ("1 + 2 < 4", 1.0),
        ("1 + (2 < 4)", 2.0),
        ("2 * 3 == 6", 1.0),
        ("-1 < 0", 1.0),
        ("(1 < 2) < 1", 0.0),
        ("sin(0) + cos(0) * 2", 2.0),
    ];
    for (e, want) in cases {
        assert_eq!(num(e), want, "{e}");
    }
    // -x^2 = -(x^2) with an input too.
    assert_eq!(eval_x("-x^2", &[3.0], "")[0], -9.0);
}

#[test]
fn comparisons_and_if() {
    let table: [(&str, [f64; 3]); 6] = [
        ("<", [1.0, 0.0, 0.0]),
        ("<=", [1.0, 1.0, 0.0]),
        (">", [0.0, 0.0, 1.0]),
        (">=", [0.0, 1.0, 1.0]),
        ("==", [0.0, 1.0, 0.0]),
        ("!=", [1.0, 0.0, 1.0]),
    ];
    for (op, want) in table {
        for (a, w) in [1.0, 2.0, 3.0].iter().zip(want) {
            assert_eq!(ab(&format!("x[0] {op} x[1]"), *a, 2.0), w, "{a} {op} 2");
        }
    }
    for (x, want) in [(0.5, 10.0), (-0.5, -20.0), (0.0, -20.0)] {
        assert_eq!(eval_x("if(x > 0, 10, -20)", &[x], "")[0], want);
    }
    assert_eq!(num("if(0, 1, if(1, 2, 3))"), 2.0);
}

#[test]
fn time_vectors_ports_and_params() {
    let text = "inputs: {\"x\": 3, \"r\": 1}, \
                outputs: {\"v\": \"[x[2], r - x[0], k * t]\", \"s\": \"r * 2\"}, \
                params: {\"k\": 10}";
    let mut h = Harness::new("Expr", text, &[v(1), v(3)]);
    // Ports in name order: inputs r, x; outputs s, v; all inputs feedthrough.
    let names = |ps: &[ctrlgraph_core::PortSpec]| -> Vec<String> {
        ps.iter().map(|p| p.name.clone()).collect()
    };
    assert_eq!(names(&h.spec.inputs), ["r", "x"]);
    assert_eq!(names(&h.spec.outputs), ["s", "v"]);
    assert!(h.feedthrough(0) && h.feedthrough(1));
    assert!(!h.block.has_update());
    assert_eq!(h.spec.outputs[1].shape, PortShape::Fixed(v(3)));
    assert_eq!(h.spec.outputs[0].shape, PortShape::Fixed(Shape::SCALAR));
    let r = [1.0, 2.0, 3.0];
    let x = [0.5, 0.0, 7.0, 1.5, 0.0, 8.0, 2.5, 0.0, 9.0];
    let y = h.run(&[&r, &x], 3);
    assert_eq!(y[0], [2.0, 4.0, 6.0]);
    let t = |k: u64| 10.0 * (k as f64 * DT);
    assert_eq!(
        y[1],
        [7.0, 0.5, t(0), 8.0, 0.5, t(1), 9.0, 0.5, t(2)],
        "t is the tick time"
    );
    // A one-element input may also be indexed, and a list of one is a [1] output.
    assert_eq!(eval_x("[x[0] + x]", &[4.0], ""), [8.0]);
}

#[test]
fn errors_in_expressions_are_located() {
    let funcs = "sin, cos, tan, asin, acos, atan, atan2, sinh, cosh, tanh, exp, ln, log10, sqrt, abs, sign, \
                 floor, min, max, pow, hypot, clamp, if";
    let names = "names here: r (input), x[0..3] (input), c (parameter), k (parameter), t (time)";
    // Unknown names, with the closest known one.
    assert_error(
        "-kk*x[0]",
        2,
        "unknown name `kk`",
        &format!("did you mean `k`? {names}"),
    );
    assert_error("x[0] + zzz", 8, "unknown name `zzz`", names);
    assert_error(
        "sine(r)",
        1,
        "unknown function `sine`",
        &format!("did you mean `sin`? functions: {funcs}"),
    );
    assert_error(
        "k(r + 1)",
        1,
        "unknown function `k`",
        "`k` is a parameter, not a function; write `k*(…)` for a product",
    );
    assert_error("2 * sin", 5, "`sin` is a function", "call it: sin(x)");
    // Arity.
    assert_error(
        "atan2(x[1])",
        1,
        "`atan2` takes 2 arguments, found 1 argument",
        "call it as atan2(y, x)",
    );
    assert_error(
        "r + sin(1, 2)",
        5,
        "`sin` takes 1 argument, found 2 arguments",
        "call it as sin(x)",
    );
    assert_error(
        "min(r)",
        1,
        "`min` takes at least 2 arguments, found 1 argument",
        "call it as min(a, b, …)",
    );
    assert_error(
        "if(r, 1)",
        1,
        "`if` takes 3 arguments, found 2 arguments",
        "call it as if(c, a, b)",
    );
    assert_error(
        "cos()",
        1,
        "`cos` takes 1 argument, found 0 arguments",
        "call it as cos(x)",
    );
    // Indices.
    assert_error(
        "x[0] + x[3]",
        10,
        "index 3 is past the end of input `x`, which has 3 elements",
        "indices of `x` run from 0 to 2",
    );
    assert_error(
        "r[1]",
        3,
        "index 1 is past the end of input `r`, which has 1 element",
        "indices of `r` run from 0 to 0",
    );
    assert_error(
        "2 * x",
        5,
        "input `x` has 3 elements: an expression takes one at a time",
        "index it: x[0] … x[2]",
    );
    assert_error(
        "x[r]",
        3,
        "expected an index (a whole number in digits), found `r`",
        "write e.g. x[0]; an index cannot be computed",
    );
    assert_error(
        "x[1.0]",
        3,
        "expected an index (a whole number in digits), found `1.0`",
        "write e.g. x[0]; an index cannot be computed",
    );
    assert_error(
        "k[0]",
        2,
        "`k` is a parameter, a single number: it cannot be indexed",
        "only input ports are indexed",
    );
    assert_error(
        "x[0",
        4,
        "expected `]` after the index of `x`, found the end",
        "add the missing `]`",
    );
    // Syntax.
    let ops = "an expression is made of numbers, names, + - * / ^, comparisons (< <= > >= == !=), parentheses \
               and calls such as sin(x) or if(c, a, b)";
    assert_error("", 1, "expected a value, found the end", ops);
    assert_error("r +", 4, "expected a value, found the end", ops);
    assert_error("r * * 2", 5, "expected a value, found `*`", ops);
    assert_error("r # 2", 3, "unexpected character `#`", ops);
    assert_error(
        "r = 2",
        3,
        "unexpected character `=`",
        "compare with `==`; an expression cannot assign",
    );
    assert_error(
        "r && 1",
        3,
        "unexpected character `&`",
        "there are no logical operators: use a product of comparisons for \"and\", or if(c, a, b)",
    );
    assert_error(
        "(r + 1",
        7,
        "expected `)` to close the `(` at column 1, found the end",
        "add the missing `)`",
    );
    assert_error(
        "2r",
        2,
        "expected an operator or the end, found `r`",
        "write products with `*`: 2*x, not 2x",
    );
    assert_error(
        "sin(r 2)",
        7,
        "expected `,` or `)` in the call of `sin` at column 1, found `2`",
        "call it as sin(x)",
    );
    assert_error(
        "[r, 2",
        6,
        "expected `,` or `]` in the list opened at column 1, found the end",
        "a vector output is written [a, b, …]",
    );
    assert_error("[r, ]", 5, "expected a value, found `]`", ops);
    assert_error(
        "[r][0]",
        4,
        "expected an operator or the end, found `[`",
        ops,
    );
    assert_error(
        "0 < r < 1",
        7,
        "comparisons do not chain",
        "for a < x < b write (a < x) * (x < b), or use parentheses to compare a comparison",
    );
    assert_error(
        "1e999 * r",
        1,
        "number `1e999` is out of range",
        "numbers must be below 1.7976931348623157e308 in magnitude",
    );
    let deep = format!("{}r{}", "(".repeat(100), ")".repeat(100));
    assert_error(
        &deep,
        lang::MAX_DEPTH + 1,
        "the expression is nested more than 64 levels deep",
        "split it over several outputs or blocks",
    );
    // Columns count characters, not bytes.
    assert_error("r + \u{3b8}", 5, "unexpected character `\u{3b8}`", ops);
}

use ctrlgraph_core::expr as lang;

#[test]
fn every_bad_output_is_reported_and_names_are_checked() {
    let e = errors("inputs: {\"x\": 1}, outputs: {\"a\": \"x +\", \"b\": \"x\", \"c\": \"y\"}");
    let got: Vec<&str> = e.iter().map(|e| e.message.as_str()).collect();
    assert_eq!(
        got,
        [
            "output `a`, column 4: expected a value, found the end\n    x +\n       ^",
            "output `c`, column 1: unknown name `y`\n    y\n    ^",
        ]
    );
    let e = errors(
        "inputs: {\"x\": 0, \"t\": 1, \"2a\": 1, \"k\": 1}, outputs: {\"sin\": \"1\"}, \
         params: {\"k\": 1}",
    );
    let got: Vec<(Option<&str>, &str)> = e
        .iter()
        .map(|e| (e.param.as_deref(), e.message.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            (
                Some("inputs"),
                "input `2a` is not a name: use letters, digits and `_`, starting with a letter or `_`"
            ),
            (Some("inputs"), "input `t` is the time in expressions"),
            (
                Some("outputs"),
                "output `sin` is a function of the expression language"
            ),
            (Some("params"), "`k` is both an input and a parameter"),
            (
                Some("inputs"),
                "input `x` has 0 elements; an input has 1 to 1048576"
            ),
        ]
    );
    let e = errors("outputs: {}");
    assert_eq!(e[0].message, "`outputs` is empty");
    let e = errors("outputs: {\"y\": \"1\"}, params: {\"k\": inf}");
    assert_eq!(
        e[0].message,
        "parameter `k` is inf; it must be a finite number"
    );
    // A parameter map of the wrong type is the reader's error.
    let e = errors("outputs: {\"y\": 1}");
    assert!(e[0].message.contains("`outputs` is ill-typed"), "{e:?}");
    assert_eq!(
        e[0].hint.as_deref(),
        Some("`outputs` must be a map of names to strings, e.g. {\"y\": \"2*x\"}")
    );
}
