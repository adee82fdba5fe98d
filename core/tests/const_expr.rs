//! Constants as expressions (`consts: {"kd": "2*sqrt($kp)"}`): their values, computed once at load and substituted
//! like any constant, which strings are expressions and which stay strings, and `bad-expr` diagnostics located at
//! the character inside the string.

use ctrlgraph_core::flatten::{load_str, Overrides};
use ctrlgraph_core::{Code, Diagnostic};
use ron::Value;
use std::path::Path;

fn diagram(consts: &str, params: &str) -> String {
    format!(
        "Diagram(\n    name: \"c\",\n    period: 0.01,\n    consts: {{ {consts} }},\n    blocks: {{\n        \
         \"g\": Gain({params}),\n    }},\n)\n"
    )
}

/// Gain `g`'s parameters after substitution.
fn params(consts: &str, params: &str) -> Vec<(String, Value)> {
    let flat = load_str(
        Path::new("c.ron"),
        &diagram(consts, params),
        &Overrides::default(),
    )
    .unwrap_or_else(|d| panic!("{consts}: {d:?}"));
    flat.blocks[0].params.entries.clone()
}

fn num(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.into_f64(),
        _ => panic!("{v:?} is not a number"),
    }
}

#[test]
fn expression_constants_are_computed_in_order() {
    let p = params(
        r#""kp": 2.0, "kd": "2*sqrt($kp)", "m": 0.5, "mneg": "-$m", "k3": "$kd^2 + $mneg*$kp""#,
        r#"k: "$kd", a: "$mneg", b: "$k3", c: "$kp""#,
    );
    let v: Vec<f64> = p.iter().map(|(_, v)| num(v)).collect();
    let kd = 2.0 * 2f64.sqrt();
    assert_eq!(v, [kd, -0.5, kd.powf(2.0) + -0.5 * 2.0, 2.0]);
    // `--set` of a constant changes the constants computed from it.
    let flat = load_str(
        Path::new("c.ron"),
        &diagram(r#""kp": 2.0, "kd": "2*sqrt($kp)""#, r#"k: "$kd""#),
        &Overrides::parse(&["kp=9".to_string()]).unwrap(),
    )
    .unwrap();
    assert_eq!(num(&flat.blocks[0].params.entries[0].1), 6.0);
}

#[test]
fn only_strings_that_use_a_constant_are_expressions() {
    use ctrlgraph_core::flatten::is_const_expr;
    for s in ["2*sqrt($kp)", "-$m", "$a + $b", "($_x)"] {
        assert!(is_const_expr(s), "{s}");
    }
    // Bare references keep their value (lists included); strings without `$name` stay strings.
    for s in [
        "$kp",
        "graphs/parts/a.ron",
        "figure8",
        "2026-12-16",
        "1/2",
        "cost $5",
        "$",
        "",
    ] {
        assert!(!is_const_expr(s), "{s}");
    }
    let p = params(
        r#""path": "a/b-c.ron", "date": "2026-12-16", "list": [1.0, 2.0]"#,
        r#"k: "$path", a: "$date", b: "$list""#,
    );
    assert_eq!(p[0].1, Value::String("a/b-c.ron".into()));
    assert_eq!(p[1].1, Value::String("2026-12-16".into()));
    assert!(matches!(&p[2].1, Value::Seq(s) if s.len() == 2));
}

/// The single diagnostic of a diagram whose constants are `consts`.
fn error(consts: &str) -> (Diagnostic, String) {
    let text = diagram(consts, r#"k: 1.0"#);
    let mut d = load_str(Path::new("c.ron"), &text, &Overrides::default()).expect_err(consts);
    assert_eq!(d.len(), 1, "{d:?}");
    (d.remove(0), text)
}

/// Asserts `bad-expr` at line 4 (the consts line), file column `col`, with message `message` (caret included).
#[track_caller]
fn assert_located(consts: &str, col: usize, message: &str, hint: &str) {
    let (d, text) = error(consts);
    assert_eq!(d.code, Code::BadExpr, "{d:?}");
    assert_eq!(d.line_col(), Some((4, col)), "{consts}: {d:?}");
    assert_eq!(d.message, message);
    assert_eq!(d.hint.as_deref(), Some(hint));
    // The column points at the character the message's own column names.
    let line = text.lines().nth(3).unwrap();
    assert!(line.starts_with("    consts: { "), "{line}");
}

#[test]
fn bad_expression_constants_are_located_inside_the_string() {
    // `    consts: { "kp": 2.0, "kd": "` is 32 characters: the string's first character is file column 33.
    let tail = "; an expression constant may use the numeric constants declared before it";
    assert_located(
        r#""kp": 2.0, "kd": "2*sqrt($kq)""#,
        40,
        "constant `kd`, column 8: unknown constant `$kq`\n    2*sqrt($kq)\n           ^",
        &format!("did you mean `$kp`? names here: $kp (constant){tail}"),
    );
    // A constant declared after it is not visible yet.
    assert_located(
        r#""kp": 2.0, "kd": "$kp*$mass", "mass": 1.0"#,
        37,
        "constant `kd`, column 5: unknown constant `$mass`\n    $kp*$mass\n        ^",
        &format!("names here: $kp (constant){tail}"),
    );
    assert_located(
        r#""kp": 2.0, "kd": "2*sqrt($kp""#,
        43,
        "constant `kd`, column 11: expected `,` or `)` in the call of `sqrt` at column 3, found the end\n    \
         2*sqrt($kp\n              ^",
        &format!("call it as sqrt(x){tail}"),
    );
    assert_located(
        r#""kp": 2.0, "kd": "sqrt(-$kp)""#,
        33,
        "constant `kd`, column 1: the expression gives NaN\n    sqrt(-$kp)\n    ^",
        &format!(
            "a constant must be a finite number: check the operands (division by zero, sqrt or ln of a negative \
             number){tail}"
        ),
    );
    assert_located(
        r#""v": [1.0, 2.0], "kd": "2*$v""#,
        41,
        "constant `kd`, column 3: constant `$v` is not a single number\n    2*$v\n      ^",
        &format!("there are no names here: only numbers and functions{tail}"),
    );
}

#[test]
fn twenty_thousand_chained_constants_resolve() {
    // Each an expression of the one before it, and every tenth a plain reference: linear work (issue 33 item 12:
    // the table of numbers was rebuilt per expression, and references searched from the front).
    let mut consts = vec![r#""c0": 1.0"#.to_string()];
    for k in 1..20_000 {
        consts.push(if k % 10 == 0 {
            format!(r#""c{k}": "$c{}""#, k - 1)
        } else {
            format!(r#""c{k}": "$c{} + 1""#, k - 1)
        });
    }
    let p = params(&consts.join(", "), r#"k: "$c19999""#);
    // 19 999 steps, one in ten a copy: 1 + 19 999 − 1 999.
    assert_eq!(num(&p[0].1), 18_001.0);
}

#[test]
fn a_two_thousand_character_unknown_name_gets_its_error_without_a_long_search() {
    let long = "k".repeat(2000);
    let consts: Vec<String> = (0..200)
        .map(|k| format!(r#""{}{k}": 1.0"#, "k".repeat(1990)))
        .collect();
    let d = load_str(
        Path::new("c.ron"),
        &diagram(&consts.join(", "), &format!(r#"k: "${long}""#)),
        &Overrides::default(),
    )
    .err()
    .unwrap();
    assert!(
        d[0].message.contains("uses undefined constant"),
        "{}",
        d[0].message
    );
    // Compared by their first 64 characters, every candidate is as close: one is suggested, cheaply.
    assert_eq!(
        ctrlgraph_core::suggest::distance(&long, &"k".repeat(1990)),
        0,
        "long names are compared by a bounded prefix"
    );
}
