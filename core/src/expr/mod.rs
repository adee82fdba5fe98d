//! The expression language of diagrams: expressions written as strings in a diagram, parsed and checked when it
//! loads and compiled to code that runs without allocating. It serves the blocks that are defined by expressions
//! (`Expr`, `Ode` in `ctrlgraph-blocks`) and the diagram's own constants (`consts: {"kd": "2*sqrt($kp)"}`,
//! evaluated once by [`eval_const`]).
//!
//! Stages, one file each: `lexer` (tokens with columns), `parser` (recursive descent, compiling straight to
//! postfix code), `program` (the stack machine), `functions` (the function table); this file holds the
//! entry points ([`compile`], [`eval_const`]), the [`Scope`] and the [`LangError`].
//!
//! Why not an expression crate (issue 16 prefers one that meets both needs): the blocks need (1) errors located to
//! the column inside the string, phrased with the diagram's own names and "did you mean" hints, and (2) evaluation
//! that allocates nothing per tick, with every name resolved at load to a constant, the time, an element of the
//! block's state or an element of an input port read in place from the executor's buffer. General-purpose crates
//! (evalexpr, meval, fasteval, exmex and the like) resolve names through a context or callback at evaluation time
//! and report errors in their own terms; we know of none that gives both, and adapting one would take more code
//! than this grammar. So the parser is our own, a few hundred lines, and fuzzed (`random_text_never_panics`,
//! `random_tokens_never_panic` in this module's tests).
//!
//! Grammar (whitespace between tokens is free):
//!
//! ```text
//! output  := '[' expr (',' expr)* ']' | expr        a list gives a vector output
//! expr    := sum (cmp sum)?                          cmp: < <= > >= == != (1.0 or 0.0); they do not chain
//! sum     := product (('+' | '-') product)*          left-associative
//! product := unary (('*' | '/') unary)*              left-associative
//! unary   := ('-' | '+') unary | power
//! power   := atom ('^' unary)?                       right-associative, above unary minus: -x^2 = -(x^2)
//! atom    := number | name | name '[' digits ']' | name '(' expr (',' expr)* ')' | '(' expr ')'
//! name    := ('$')? (letter | '_') (letter | digit | '_')*
//! ```
//!
//! A name is what the [`Scope`] makes it: an input port, a parameter (folded to its value), the state vector `x`
//! (where the scope has one) or `t`, the time (where the scope has it). A diagram constant is written `$name`: the
//! `$` is part of the name, so `$k` and `k` never clash. Any operand that is NaN makes the result NaN,
//! comparisons, `min`, `max`, `sign` and `clamp` included; `if` is NaN for a NaN condition and otherwise the
//! branch it chooses (the branch not taken is computed but does not reach the result).

mod functions;
mod lexer;
mod parser;
mod program;

pub use functions::{function_names, is_function, is_name};
pub use program::{Op, Program, Sink};

use crate::block::Inputs;
use lexer::{lex, Tok, OPERATORS_HINT};
use parser::{found, Parser};
use std::collections::BTreeMap;

/// Deepest nesting of operands accepted (each parenthesis, call argument, unary sign or exponent opens one
/// level): a bound on the parser's recursion, so no input can overflow the stack.
pub const MAX_DEPTH: usize = 64;

/// The names an expression may use.
pub struct Scope<'a> {
    /// Input ports with their widths, in port order.
    pub inputs: &'a [(String, usize)],
    /// Parameters (names with a leading `$` are diagram constants).
    pub params: &'a BTreeMap<String, f64>,
    /// Number of elements of the state vector `x` ([`Op::State`]); 0: there is no `x`.
    pub state: usize,
    /// Whether `t`, the time, is a name.
    pub time: bool,
}

impl<'a> Scope<'a> {
    /// Inputs, parameters and the time, without a state (the `Expr` block's scope).
    pub fn new(inputs: &'a [(String, usize)], params: &'a BTreeMap<String, f64>) -> Self {
        Scope {
            inputs,
            params,
            state: 0,
            time: true,
        }
    }
}

/// A located error: 1-based column (in characters) inside the string.
#[derive(Clone, Debug, PartialEq)]
pub struct LangError {
    /// Column of the offending character (one past the end for "found the end").
    pub col: usize,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub hint: String,
}

/// Compiles one output: its code, storing into output port `port`, and its width (1 for a scalar expression,
/// n for a list of n).
pub fn compile(src: &str, scope: &Scope, port: usize) -> Result<(Vec<Op>, usize), LangError> {
    let toks = lex(src)?;
    let mut p = Parser {
        toks,
        at: 0,
        scope,
        ops: Vec::new(),
        depth: 0,
    };
    let width = if p.is("[") {
        let open = p.bump();
        let mut n = 0;
        loop {
            p.expr()?;
            p.ops.push(Op::Store { port, index: n });
            n += 1;
            if p.is(",") {
                p.bump();
            } else {
                break;
            }
        }
        p.expect(
            "]",
            &format!("`,` or `]` in the list opened at column {}", open.col),
            "a vector output is written [a, b, …]",
        )?;
        n
    } else {
        p.expr()?;
        p.ops.push(Op::Store { port, index: 0 });
        1
    };
    let t = p.peek().clone();
    if t.tok != Tok::End {
        return Err(p.err(
            &t,
            format!("expected an operator or the end, found {}", found(&t)),
            if matches!(t.tok, Tok::Name(_) | Tok::Num(_) | Tok::Sym("(")) {
                "write products with `*`: 2*x, not 2x"
            } else {
                OPERATORS_HINT
            },
        ));
    }
    Ok((p.ops, width))
}

/// `src` with a caret under column `col`, indented by four spaces, for a message.
pub fn caret(src: &str, col: usize) -> String {
    let line: String = src
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    format!("\n    {line}\n    {}^", " ".repeat(col - 1))
}

/// The value of `src`, a scalar expression of the constants `consts` (names with their `$`) alone: no inputs,
/// no state, no time. Evaluated once (a diagram's constants, at load); a list is an error, and so is a result
/// that is not a finite number, located at column 1.
pub fn eval_const(src: &str, consts: &BTreeMap<String, f64>) -> Result<f64, LangError> {
    let scope = Scope {
        inputs: &[],
        params: consts,
        state: 0,
        time: false,
    };
    let (ops, width) = compile(src, &scope, 0)?;
    if width != 1 || src.trim_start().starts_with('[') {
        return Err(LangError {
            col: 1,
            message: "a constant expression must give one number, not a list".into(),
            hint: "write a list constant as a RON list, e.g. [1.0, 2.0]".into(),
        });
    }
    let mut out = [0.0];
    Program::new(ops).run(0.0, &[], &Inputs::new(&[], &[]), &mut out[..]);
    if out[0].is_finite() {
        Ok(out[0])
    } else {
        Err(LangError {
            col: 1,
            message: format!("the expression gives {}", out[0]),
            hint: "a constant must be a finite number: check the operands (division by zero, sqrt or ln of a \
                   negative number)"
                .into(),
        })
    }
}

#[cfg(test)]
mod reference_tests;
#[cfg(test)]
mod tests;
