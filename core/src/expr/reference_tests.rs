//! The compiled expressions against a reference interpreter written separately here: random expression trees are
//! printed (fully parenthesised, so the tree is what the parser must read back, precedence aside), compiled and run
//! by the stack machine, and evaluated by walking the tree with Rust's own `f64` operations and the language's
//! documented rules for NaN; both must agree to the last bit (NaN to NaN) on every one of 20 000 trees.

use super::*;
use crate::block::{Inputs, Slot};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An expression of the inputs `u[0]`, `u[1]`, the parameter `k`, the state `x[0]` and the time `t`.
#[derive(Debug, Clone)]
enum E {
    Num(f64),
    U(usize),
    K,
    X,
    T,
    Neg(Box<E>),
    Bin(char, Box<E>, Box<E>),
    Cmp(&'static str, Box<E>, Box<E>),
    F1(&'static str, Box<E>),
    F2(&'static str, Box<E>, Box<E>),
    F3(&'static str, Box<E>, Box<E>, Box<E>),
    MinMax(&'static str, Vec<E>),
}

const F1S: [&str; 17] = [
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "ln", "log10",
    "sqrt", "abs", "sign", "floor", "-",
];

fn gen(r: &mut ChaCha8Rng, depth: u32) -> E {
    let leaf = depth == 0 || r.random_bool(0.25);
    if leaf {
        return match r.random_range(0..6) {
            0 => E::U(r.random_range(0..2)),
            1 => E::K,
            2 => E::X,
            3 => E::T,
            _ => {
                let specials = [0.0, 1.0, 2.0, 0.5, 1e-3, 3.0, 10.0, 1e300];
                if r.random_bool(0.5) {
                    E::Num(specials[r.random_range(0..specials.len())])
                } else {
                    // Short decimals, which print and parse back exactly.
                    E::Num(f64::from(r.random_range(0..10_000u32)) / 100.0)
                }
            }
        };
    }
    let d = depth - 1;
    let b = |r: &mut ChaCha8Rng| Box::new(gen(r, d));
    match r.random_range(0..7) {
        0 => E::Neg(b(r)),
        1 | 2 => E::Bin(['+', '-', '*', '/', '^'][r.random_range(0..5)], b(r), b(r)),
        3 => E::Cmp(
            ["<", "<=", ">", ">=", "==", "!="][r.random_range(0..6)],
            b(r),
            b(r),
        ),
        4 => {
            let f = F1S[r.random_range(0..F1S.len() - 1)];
            E::F1(f, b(r))
        }
        5 => match r.random_range(0..4) {
            0 => E::F2(["atan2", "pow", "hypot"][r.random_range(0..3)], b(r), b(r)),
            1 => E::F3(["clamp", "if"][r.random_range(0..2)], b(r), b(r), b(r)),
            _ => {
                let n = r.random_range(2..5);
                E::MinMax(
                    ["min", "max"][r.random_range(0..2)],
                    (0..n).map(|_| gen(r, d)).collect(),
                )
            }
        },
        _ => E::Bin('+', b(r), b(r)),
    }
}

fn print(e: &E) -> String {
    match e {
        E::Num(v) => format!("{v:?}"),
        E::U(i) => format!("u[{i}]"),
        E::K => "k".into(),
        E::X => "x[0]".into(),
        E::T => "t".into(),
        E::Neg(a) => format!("(-{})", print(a)),
        E::Bin(op, a, b) => format!("({} {op} {})", print(a), print(b)),
        E::Cmp(op, a, b) => format!("({} {op} {})", print(a), print(b)),
        E::F1(f, a) => format!("{f}({})", print(a)),
        E::F2(f, a, b) => format!("{f}({}, {})", print(a), print(b)),
        E::F3(f, a, b, c) => format!("{f}({}, {}, {})", print(a), print(b), print(c)),
        E::MinMax(f, args) => format!(
            "{f}({})",
            args.iter().map(print).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// The values the names take.
struct Env {
    u: [f64; 2],
    k: f64,
    x: f64,
    t: f64,
}

/// The reference: a tree walk. NaN rules as documented: a comparison, `min`, `max`, `sign` and `clamp` with a NaN
/// operand give NaN; `if` gives NaN for a NaN condition and otherwise the branch it chooses.
fn eval(e: &E, v: &Env) -> f64 {
    let nan_if = |a: f64, b: f64, x: f64| {
        if a.is_nan() || b.is_nan() {
            f64::NAN
        } else {
            x
        }
    };
    match e {
        E::Num(x) => *x,
        E::U(i) => v.u[*i],
        E::K => v.k,
        E::X => v.x,
        E::T => v.t,
        E::Neg(a) => -eval(a, v),
        E::Bin(op, a, b) => {
            let (a, b) = (eval(a, v), eval(b, v));
            match op {
                '+' => a + b,
                '-' => a - b,
                '*' => a * b,
                '/' => a / b,
                _ => a.powf(b),
            }
        }
        E::Cmp(op, a, b) => {
            let (a, b) = (eval(a, v), eval(b, v));
            let holds = match *op {
                "<" => a < b,
                "<=" => a <= b,
                ">" => a > b,
                ">=" => a >= b,
                "==" => a == b,
                _ => a != b,
            };
            nan_if(a, b, if holds { 1.0 } else { 0.0 })
        }
        E::F1(f, a) => {
            let a = eval(a, v);
            match *f {
                "sin" => a.sin(),
                "cos" => a.cos(),
                "tan" => a.tan(),
                "asin" => a.asin(),
                "acos" => a.acos(),
                "atan" => a.atan(),
                "sinh" => a.sinh(),
                "cosh" => a.cosh(),
                "tanh" => a.tanh(),
                "exp" => a.exp(),
                "ln" => a.ln(),
                "log10" => a.log10(),
                "sqrt" => a.sqrt(),
                "abs" => a.abs(),
                "floor" => a.floor(),
                _ if a.is_nan() => f64::NAN,
                _ if a == 0.0 => 0.0,
                _ => a.signum(),
            }
        }
        E::F2(f, a, b) => {
            let (a, b) = (eval(a, v), eval(b, v));
            match *f {
                "atan2" => a.atan2(b),
                "pow" => a.powf(b),
                _ => a.hypot(b),
            }
        }
        E::F3(f, a, b, c) => {
            let (a, b, c) = (eval(a, v), eval(b, v), eval(c, v));
            match *f {
                "clamp" if b.is_nan() || c.is_nan() || b > c => f64::NAN,
                "clamp" if a.is_nan() => f64::NAN,
                "clamp" if a < b => b,
                "clamp" if a > c => c,
                "clamp" => a,
                _ if a.is_nan() => f64::NAN,
                _ if a != 0.0 => b,
                _ => c,
            }
        }
        E::MinMax(f, args) => {
            let xs: Vec<f64> = args.iter().map(|a| eval(a, v)).collect();
            if xs.iter().any(|x| x.is_nan()) {
                f64::NAN
            } else if *f == "min" {
                xs.iter().copied().fold(f64::INFINITY, f64::min)
            } else {
                xs.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            }
        }
    }
}

#[test]
fn twenty_thousand_random_expressions_match_a_tree_walk_to_the_bit() {
    let mut r = ChaCha8Rng::seed_from_u64(20261222);
    let inputs = [("u".to_string(), 2)];
    let mut checked = 0;
    let mut nans = 0;
    for case in 0..20_000 {
        let e = gen(&mut r, 1 + case % 6);
        let src = print(&e);
        let specials = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            0.5,
            1e-300,
            1e300,
            f64::INFINITY,
            f64::NAN,
        ];
        let pick = |r: &mut ChaCha8Rng| {
            if r.random_bool(0.2) {
                specials[r.random_range(0..specials.len())]
            } else {
                r.random_range(-5.0..5.0)
            }
        };
        let env = Env {
            u: [pick(&mut r), pick(&mut r)],
            k: pick(&mut r),
            x: pick(&mut r),
            t: r.random_range(0.0..10.0),
        };
        let params = BTreeMap::from([("k".to_string(), env.k)]);
        let scope = Scope {
            inputs: &inputs,
            params: &params,
            state: 1,
            time: true,
        };
        let (ops, width) = compile(&src, &scope, 0).unwrap_or_else(|e| panic!("{src}: {e:?}"));
        assert_eq!(width, 1, "{src}");
        let slots = [Slot { offset: 0, len: 2 }];
        let mut out = [f64::NAN];
        Program::new(ops).run(env.t, &[env.x], &Inputs::new(&env.u, &slots), &mut out[..]);
        let want = eval(&e, &env);
        let same = out[0].to_bits() == want.to_bits() || (out[0].is_nan() && want.is_nan());
        assert!(
            same,
            "{src} with u = {:?}, k = {}, x = {}, t = {}: compiled {} but the tree walk gives {}",
            env.u, env.k, env.x, env.t, out[0], want
        );
        checked += 1;
        nans += usize::from(want.is_nan());
    }
    assert_eq!(checked, 20_000);
    // The cases are not all NaN: the comparison means something.
    assert!(nans < checked / 2, "{nans} of {checked} gave NaN");
}
