//! The language itself, without a block: values against Rust's own arithmetic, the state vector, `$` constants,
//! located errors, and fuzzing (random text and random token strings never panic the parser, and what compiles
//! runs). The `Expr` block's tests (in `ctrlgraph-blocks`) cover ports, parameters and the block's messages.

use super::*;
use crate::block::{Inputs, Outputs, Slot};
use proptest::prelude::*;
use std::collections::BTreeMap;

fn consts(pairs: &[(&str, f64)]) -> BTreeMap<String, f64> {
    pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect()
}

#[test]
fn constant_expressions_match_rust() {
    let c = consts(&[("$kp", 2.0), ("$m", 0.75), ("$k_2", -3.0)]);
    let cases: [(&str, f64); 9] = [
        ("2*sqrt($kp)", 2.0 * 2f64.sqrt()),
        ("-$m", -0.75),
        ("$kp ^ 3 ^ 0.5", 2f64.powf(3f64.powf(0.5))),
        ("-$kp^2", -4.0),
        ("atan2($m, $k_2)", 0.75f64.atan2(-3.0)),
        ("min($kp, $m, $k_2) + max(1, 2)", -3.0 + 2.0),
        ("if($kp > 1, 10, 20)", 10.0),
        ("0.1 + .2", 0.1 + 0.2),
        ("1.5e-3 * 2E2", 1.5e-3 * 2e2),
    ];
    for (src, want) in cases {
        let got = eval_const(src, &c).unwrap_or_else(|e| panic!("{src}: {e:?}"));
        assert_eq!(
            got.to_bits(),
            want.to_bits(),
            "{src}: {got} but Rust gives {want}"
        );
    }
}

#[track_caller]
fn const_error(src: &str, col: usize, message: &str, hint: &str) {
    let c = consts(&[("$kp", 2.0), ("$kd", 1.0)]);
    let e = eval_const(src, &c).expect_err(src);
    assert_eq!(
        e,
        LangError {
            col,
            message: message.into(),
            hint: hint.into()
        },
        "{src}"
    );
}

#[test]
fn constant_expression_errors_are_located() {
    let names = "names here: $kd (constant), $kp (constant)";
    const_error(
        "2*sqrt($kpp)",
        8,
        "unknown constant `$kpp`",
        &format!("did you mean `$kp`? {names}"),
    );
    // A bare name is not a constant, and a constant expression has no time.
    const_error(
        "1 + kp",
        5,
        "unknown name `kp`",
        &format!("did you mean `$kp`? {names}"),
    );
    const_error("t", 1, "unknown name `t`", names);
    const_error(
        "2 * $",
        5,
        "unexpected character `$`",
        "a diagram constant is written `$name`, e.g. `2*$k`",
    );
    const_error(
        "$kp[0]",
        4,
        "`$kp` is a constant, a single number: it cannot be indexed",
        "only input ports are indexed",
    );
    const_error(
        "sqrt(-$kp)",
        1,
        "the expression gives NaN",
        "a constant must be a finite number: check the operands (division by zero, sqrt or ln of a negative \
         number)",
    );
    const_error(
        "$kp / 0",
        1,
        "the expression gives inf",
        "a constant must be a finite number: check the operands (division by zero, sqrt or ln of a negative \
         number)",
    );
    for list in ["[1, 2]", " [$kp]"] {
        const_error(
            list,
            1,
            "a constant expression must give one number, not a list",
            "write a list constant as a RON list, e.g. [1.0, 2.0]",
        );
    }
    let e = eval_const("1 + 2", &BTreeMap::new()).map(|v| v.to_bits());
    assert_eq!(e, Ok(3f64.to_bits()));
    let e = eval_const("1 + z", &BTreeMap::new()).unwrap_err();
    assert_eq!(
        e.hint,
        "there are no names here: only numbers and functions"
    );
}

/// Runs `src` over state `x`, input `u` (two elements) and parameter `k`, into a flat vector of `n` elements.
fn run_state(src: &str, x: &[f64], u: [f64; 2], n: usize) -> Result<Vec<f64>, LangError> {
    let inputs = [("u".to_string(), 2)];
    let params = consts(&[("k", 4.0)]);
    let scope = Scope {
        inputs: &inputs,
        params: &params,
        state: x.len(),
        time: true,
    };
    let (ops, width) = compile(src, &scope, 0)?;
    assert_eq!(width, n, "{src}");
    let p = Program::new(ops);
    assert!(p.reads_input(0) == src.contains('u'), "{src}");
    let slots = [Slot { offset: 0, len: 2 }];
    let mut out = vec![f64::NAN; n];
    p.run(0.5, x, &Inputs::new(&u, &slots), &mut out[..]);
    Ok(out)
}

#[test]
fn state_vector_reads_in_place() {
    let x = [1.5, -0.25];
    assert_eq!(
        run_state("[x[1], -k*x[0] - 0.1*x[1] + u[0]]", &x, [2.0, 0.0], 2).unwrap(),
        [-0.25, -4.0 * 1.5 - 0.1 * -0.25 + 2.0]
    );
    assert_eq!(run_state("x[0] * t", &x, [0.0; 2], 1).unwrap(), [0.75]);
    let e = run_state("x[2]", &x, [0.0; 2], 1).unwrap_err();
    assert_eq!(
        (e.col, e.message.as_str(), e.hint.as_str()),
        (
            3,
            "index 2 is past the end of the state `x`, which has 2 elements",
            "indices of `x` run from 0 to 1"
        )
    );
    let e = run_state("2 * x", &x, [0.0; 2], 1).unwrap_err();
    assert_eq!(
        (e.col, e.message.as_str()),
        (
            5,
            "the state `x` has 2 elements: an expression takes one at a time"
        )
    );
    let e = run_state("k[1]", &x, [0.0; 2], 1).unwrap_err();
    assert_eq!(e.hint, "only input ports and the state `x` are indexed");
    let e = run_state("zzz", &x, [0.0; 2], 1).unwrap_err();
    assert_eq!(
        e.hint,
        "names here: u[0..2] (input), x[0..2] (state), k (parameter), t (time)"
    );
}

#[test]
fn outputs_store_into_ports() {
    // Two outputs compiled into one program store into their own ports of an `Outputs`.
    let inputs = [("r".to_string(), 1)];
    let params = BTreeMap::new();
    let scope = Scope::new(&inputs, &params);
    let (mut ops, w0) = compile("[r, 2*r]", &scope, 0).unwrap();
    let (more, w1) = compile("t", &scope, 1).unwrap();
    ops.extend(more);
    assert_eq!((w0, w1), (2, 1));
    let p = Program::new(ops);
    let (ubuf, uslots) = ([3.0], [Slot { offset: 0, len: 1 }]);
    let mut ybuf = [0.0; 3];
    let yslots = [Slot { offset: 0, len: 2 }, Slot { offset: 2, len: 1 }];
    p.run(
        0.25,
        &[],
        &Inputs::new(&ubuf, &uslots),
        &mut Outputs::new(&mut ybuf, &yslots),
    );
    assert_eq!(ybuf, [3.0, 6.0, 0.25]);
}

proptest! {
    /// Random text never panics the parser: it compiles or gives an error inside (or one past) the string.
    #[test]
    fn random_text_never_panics(src in "\\PC{0,40}") {
        check_no_panic(&src);
    }

    /// Random strings of the language's own tokens (the likely mistakes) never panic either, and what compiles
    /// runs.
    #[test]
    fn random_tokens_never_panic(toks in prop::collection::vec(
        prop::sample::select(vec![
            "x", "x[0]", "x[1]", "x[9]", "r", "k", "t", "1", "2.5", "1e3", "(", ")", "[", "]", ",", "+", "-", "*",
            "/", "^", "<", "<=", "==", "!=", "sin(", "atan2(", "min(", "if(", "clamp(", "zz", "$k", "$", "s[1]",
        ]),
        0..24,
    )) {
        check_no_panic(&toks.join(" "));
    }
}

/// Compiles `src` over inputs r (1) and x (3) with the time, then over input r and the state `x` (2 elements)
/// without it, parameters k and $k, and runs what compiles; an error must point inside the string.
fn check_no_panic(src: &str) {
    let inputs = [("r".to_string(), 1), ("x".to_string(), 3)];
    let params = [("k".to_string(), 2.0), ("$k".to_string(), 3.0)]
        .into_iter()
        .collect();
    for state in [0, 2] {
        // With a state, `x` is the state and the only input is r.
        let ins = if state == 0 {
            &inputs[..]
        } else {
            &inputs[..1]
        };
        let scope = Scope {
            inputs: ins,
            params: &params,
            state,
            time: state == 0,
        };
        match compile(src, &scope, 0) {
            Ok((ops, width)) => {
                let p = Program::new(ops);
                let ubuf = [0.5, 1.0, 2.0, 3.0];
                let in_slots = [Slot { offset: 0, len: 1 }, Slot { offset: 1, len: 3 }];
                let ubuf = &ubuf[..1 + 3 * usize::from(state == 0)];
                let mut ybuf = vec![0.0; width];
                let out_slots = [Slot {
                    offset: 0,
                    len: width,
                }];
                p.run(
                    0.1,
                    &[0.0; 2][..state],
                    &Inputs::new(ubuf, &in_slots[..ins.len()]),
                    &mut Outputs::new(&mut ybuf, &out_slots),
                );
            }
            Err(e) => {
                assert!(e.col >= 1 && e.col <= src.chars().count() + 1, "{e:?}");
                assert!(!e.message.is_empty() && !e.hint.is_empty());
                let _ = caret(src, e.col);
            }
        }
        let _ = eval_const(src, &params);
    }
}
