//! The parser, compiler and stack machine of the expression language: a small recursive-descent parser that
//! compiles each expression straight to postfix code, and the machine that runs it.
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
//! comparisons, `if`, `min`, `max`, `sign` and `clamp` included, so a NaN is never hidden.

use crate::{Inputs, Outputs};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// Deepest nesting of operands accepted (each parenthesis, call argument, unary sign or exponent opens one
/// level): a bound on the parser's recursion, so no input can overflow the stack.
pub const MAX_DEPTH: usize = 64;

/// One instruction of the stack machine.
#[derive(Clone, Copy, Debug)]
pub enum Op {
    /// Pushes a number (a literal or a parameter's value).
    Const(f64),
    /// Pushes the time.
    Time,
    /// Pushes element `index` of the state vector `x`.
    State(usize),
    /// Pushes element `index` of input port `port`.
    Input {
        /// Input port index.
        port: usize,
        /// Element index.
        index: usize,
    },
    /// Negates the top.
    Neg,
    /// a + b.
    Add,
    /// a − b.
    Sub,
    /// a · b.
    Mul,
    /// a / b.
    Div,
    /// A function of one argument.
    F1(fn(f64) -> f64),
    /// A function of two arguments (also `^` and the comparisons).
    F2(fn(f64, f64) -> f64),
    /// A function of three arguments (`if`, `clamp`).
    F3(fn(f64, f64, f64) -> f64),
    /// Pops the top into element `index` of output port `port`.
    Store {
        /// Output port index.
        port: usize,
        /// Element index.
        index: usize,
    },
}

/// Where [`Program::run`] stores values: `Store { port, index }` writes element `index` of output `port`.
pub trait Sink {
    /// Stores `v` as element `index` of output `port`.
    fn store(&mut self, port: usize, index: usize, v: f64);
}

impl Sink for Outputs<'_> {
    #[inline]
    fn store(&mut self, port: usize, index: usize, v: f64) {
        self.get(port)[index] = v;
    }
}

/// A flat vector (the derivatives of a state, a constant's value): element `port + index`, so it serves both n
/// one-element outputs (ports 0 … n−1) and one output of n elements (port 0).
impl Sink for [f64] {
    #[inline]
    fn store(&mut self, port: usize, index: usize, v: f64) {
        self[port + index] = v;
    }
}

/// A compiled set of outputs: the code and a stack sized for it at load.
#[derive(Clone, Debug)]
pub struct Program {
    ops: Vec<Op>,
    /// Interior mutability so that evaluation works through `&self` (a block's `derivatives` has only `&self`);
    /// never borrowed across calls, so the borrow cannot fail.
    stack: RefCell<Vec<f64>>,
}

impl Program {
    /// A program running `ops` (which must be balanced: every `Store` consumes one value computed before it).
    pub fn new(ops: Vec<Op>) -> Self {
        let (mut depth, mut max) = (0usize, 0usize);
        for op in &ops {
            match op {
                Op::Const(_) | Op::Time | Op::State(_) | Op::Input { .. } => depth += 1,
                Op::Neg | Op::F1(_) => {}
                Op::Add | Op::Sub | Op::Mul | Op::Div | Op::F2(_) | Op::Store { .. } => depth -= 1,
                Op::F3(_) => depth -= 2,
            }
            max = max.max(depth);
        }
        Program {
            ops,
            stack: RefCell::new(vec![0.0; max]),
        }
    }

    /// Number of instructions.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// True when there is no instruction.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// Whether the program reads input port `port` (which decides a block's direct feedthrough).
    pub fn reads_input(&self, port: usize) -> bool {
        self.ops
            .iter()
            .any(|op| matches!(op, Op::Input { port: p, .. } if *p == port))
    }

    /// Evaluates every output at time `t` with state `x` and inputs `u`, storing into `y`. Allocates nothing.
    #[inline]
    pub fn run<S: Sink + ?Sized>(&self, t: f64, x: &[f64], u: &Inputs, y: &mut S) {
        let mut stack = self.stack.borrow_mut();
        let s = &mut stack[..];
        let mut sp = 0;
        for op in &self.ops {
            match *op {
                Op::Const(c) => {
                    s[sp] = c;
                    sp += 1;
                }
                Op::Time => {
                    s[sp] = t;
                    sp += 1;
                }
                Op::State(i) => {
                    s[sp] = x[i];
                    sp += 1;
                }
                Op::Input { port, index } => {
                    s[sp] = u.get(port)[index];
                    sp += 1;
                }
                Op::Neg => s[sp - 1] = -s[sp - 1],
                Op::Add => {
                    sp -= 1;
                    s[sp - 1] += s[sp];
                }
                Op::Sub => {
                    sp -= 1;
                    s[sp - 1] -= s[sp];
                }
                Op::Mul => {
                    sp -= 1;
                    s[sp - 1] *= s[sp];
                }
                Op::Div => {
                    sp -= 1;
                    s[sp - 1] /= s[sp];
                }
                Op::F1(f) => s[sp - 1] = f(s[sp - 1]),
                Op::F2(f) => {
                    sp -= 1;
                    s[sp - 1] = f(s[sp - 1], s[sp]);
                }
                Op::F3(f) => {
                    sp -= 2;
                    s[sp - 1] = f(s[sp - 1], s[sp], s[sp + 1]);
                }
                Op::Store { port, index } => {
                    sp -= 1;
                    y.store(port, index, s[sp]);
                }
            }
        }
    }
}

/// 1.0 or 0.0, NaN when either side is.
fn truth(a: f64, b: f64, holds: bool) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if holds {
        1.0
    } else {
        0.0
    }
}

/// `if(c, a, b)`: `a` where c ≠ 0, `b` where c = 0, NaN where c is NaN.
fn if_(c: f64, a: f64, b: f64) -> f64 {
    if c.is_nan() {
        f64::NAN
    } else if c != 0.0 {
        a
    } else {
        b
    }
}

/// The smaller, NaN when either is.
fn min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.min(b)
    }
}

/// The larger, NaN when either is.
fn max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// `f64::clamp`, but NaN (not a panic) when `lo > hi` or a bound is NaN.
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        f64::NAN
    } else {
        x.clamp(lo, hi)
    }
}

/// −1, 0 or 1 (0 at ±0, NaN at NaN).
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        f64::NAN
    }
}

/// How a function compiles.
#[derive(Clone, Copy)]
enum Func {
    F1(fn(f64) -> f64),
    F2(fn(f64, f64) -> f64),
    F3(fn(f64, f64, f64) -> f64),
    /// `min`/`max`: two or more arguments, folded pairwise.
    Variadic(fn(f64, f64) -> f64),
}

/// Every function: name, how it compiles, how it is called (for hints).
const FUNCTIONS: [(&str, Func, &str); 23] = [
    ("sin", Func::F1(f64::sin), "sin(x)"),
    ("cos", Func::F1(f64::cos), "cos(x)"),
    ("tan", Func::F1(f64::tan), "tan(x)"),
    ("asin", Func::F1(f64::asin), "asin(x)"),
    ("acos", Func::F1(f64::acos), "acos(x)"),
    ("atan", Func::F1(f64::atan), "atan(x)"),
    ("atan2", Func::F2(f64::atan2), "atan2(y, x)"),
    ("sinh", Func::F1(f64::sinh), "sinh(x)"),
    ("cosh", Func::F1(f64::cosh), "cosh(x)"),
    ("tanh", Func::F1(f64::tanh), "tanh(x)"),
    ("exp", Func::F1(f64::exp), "exp(x)"),
    ("ln", Func::F1(f64::ln), "ln(x)"),
    ("log10", Func::F1(f64::log10), "log10(x)"),
    ("sqrt", Func::F1(f64::sqrt), "sqrt(x)"),
    ("abs", Func::F1(f64::abs), "abs(x)"),
    ("sign", Func::F1(sign), "sign(x)"),
    ("floor", Func::F1(f64::floor), "floor(x)"),
    ("min", Func::Variadic(min), "min(a, b, …)"),
    ("max", Func::Variadic(max), "max(a, b, …)"),
    ("pow", Func::F2(f64::powf), "pow(x, y)"),
    ("hypot", Func::F2(f64::hypot), "hypot(x, y)"),
    ("clamp", Func::F3(clamp), "clamp(x, lo, hi)"),
    ("if", Func::F3(if_), "if(c, a, b)"),
];

/// Whether `name` is a function of the language (or `if`), so not available as a port or parameter name.
pub fn is_function(name: &str) -> bool {
    FUNCTIONS.iter().any(|(n, _, _)| *n == name)
}

/// The names of the functions, for docs and hints.
pub fn function_names() -> impl Iterator<Item = &'static str> {
    FUNCTIONS.iter().map(|(n, _, _)| *n)
}

/// Whether `s` is a name of the language: a letter or `_`, then letters, digits or `_`.
pub fn is_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next()
        .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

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

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    /// One of `+ - * / ^ ( ) [ ] ,` or a comparison.
    Sym(&'static str),
    End,
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    /// The token's text as written.
    text: String,
    /// 1-based column.
    col: usize,
}

const SYMBOLS: [&str; 16] = [
    "<=", ">=", "==", "!=", "<", ">", "+", "-", "*", "/", "^", "(", ")", "[", "]", ",",
];

const OPERATORS_HINT: &str =
    "an expression is made of numbers, names, + - * / ^, comparisons (< <= > >= == !=), \
                              parentheses and calls such as sin(x) or if(c, a, b)";

fn lex(src: &str) -> Result<Vec<Token>, LangError> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let col = i + 1;
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit))
        {
            let start = i;
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
            if i < chars.len() && chars[i] == '.' {
                i += 1;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text: String = chars[start..i].iter().collect();
            let v: f64 = text.parse().map_err(|_| LangError {
                col,
                message: format!("`{text}` is not a number"),
                hint: "write numbers as 2, 0.5, .5 or 1e-3".into(),
            })?;
            if !v.is_finite() {
                return Err(LangError {
                    col,
                    message: format!("number `{text}` is out of range"),
                    hint: format!("numbers must be below {:e} in magnitude", f64::MAX),
                });
            }
            out.push(Token {
                tok: Tok::Num(v),
                text,
                col,
            });
        } else if c.is_ascii_alphabetic()
            || c == '_'
            || (c == '$'
                && chars
                    .get(i + 1)
                    .is_some_and(|c| c.is_ascii_alphabetic() || *c == '_'))
        {
            let start = i;
            i += 1;
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            out.push(Token {
                tok: Tok::Name(text.clone()),
                text,
                col,
            });
        } else {
            let two: String = chars[i..(i + 2).min(chars.len())].iter().collect();
            let sym = SYMBOLS
                .iter()
                .find(|s| two.starts_with(**s))
                .ok_or_else(|| LangError {
                    col,
                    message: format!("unexpected character `{c}`"),
                    hint: match c {
                        '=' => "compare with `==`; an expression cannot assign".into(),
                        '$' => "a diagram constant is written `$name`, e.g. `2*$k`".into(),
                        '&' | '|' | '!' => {
                            "there are no logical operators: use a product of comparisons for \"and\", \
                             or if(c, a, b)"
                                .into()
                        }
                        _ => OPERATORS_HINT.into(),
                    },
                })?;
            out.push(Token {
                tok: Tok::Sym(sym),
                text: sym.to_string(),
                col,
            });
            i += sym.len();
        }
    }
    out.push(Token {
        tok: Tok::End,
        text: String::new(),
        col: chars.len() + 1,
    });
    Ok(out)
}

struct Parser<'a> {
    toks: Vec<Token>,
    at: usize,
    scope: &'a Scope<'a>,
    ops: Vec<Op>,
    depth: usize,
}

/// How a token reads in a message.
fn found(t: &Token) -> String {
    match t.tok {
        Tok::End => "the end".into(),
        _ => format!("`{}`", t.text),
    }
}

impl Parser<'_> {
    fn peek(&self) -> &Token {
        &self.toks[self.at]
    }
    fn is(&self, sym: &str) -> bool {
        matches!(&self.peek().tok, Tok::Sym(s) if *s == sym)
    }
    fn bump(&mut self) -> Token {
        let t = self.toks[self.at].clone();
        if t.tok != Tok::End {
            self.at += 1;
        }
        t
    }
    fn err(&self, t: &Token, message: String, hint: impl Into<String>) -> LangError {
        LangError {
            col: t.col,
            message,
            hint: hint.into(),
        }
    }
    fn expect(&mut self, sym: &str, what: &str, hint: &str) -> Result<(), LangError> {
        if self.is(sym) {
            self.bump();
            Ok(())
        } else {
            let t = self.peek().clone();
            Err(self.err(&t, format!("expected {what}, found {}", found(&t)), hint))
        }
    }
    fn deeper(&mut self) -> Result<(), LangError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let t = self.peek().clone();
            return Err(self.err(
                &t,
                format!("the expression is nested more than {MAX_DEPTH} levels deep"),
                "split it over several outputs or blocks",
            ));
        }
        Ok(())
    }

    /// expr := sum (cmp sum)?
    fn expr(&mut self) -> Result<(), LangError> {
        self.sum()?;
        if let Tok::Sym(s @ ("<" | "<=" | ">" | ">=" | "==" | "!=")) = self.peek().tok {
            self.bump();
            self.sum()?;
            let f: fn(f64, f64) -> f64 = match s {
                "<" => |a, b| truth(a, b, a < b),
                "<=" => |a, b| truth(a, b, a <= b),
                ">" => |a, b| truth(a, b, a > b),
                ">=" => |a, b| truth(a, b, a >= b),
                "==" => |a, b| truth(a, b, a == b),
                _ => |a, b| truth(a, b, a != b),
            };
            self.ops.push(Op::F2(f));
            if let Tok::Sym("<" | "<=" | ">" | ">=" | "==" | "!=") = self.peek().tok {
                let t = self.peek().clone();
                return Err(self.err(
                    &t,
                    "comparisons do not chain".into(),
                    "for a < x < b write (a < x) * (x < b), or use parentheses to compare a comparison",
                ));
            }
        }
        Ok(())
    }

    /// sum := product (('+' | '-') product)*
    fn sum(&mut self) -> Result<(), LangError> {
        self.product()?;
        loop {
            let op = if self.is("+") {
                Op::Add
            } else if self.is("-") {
                Op::Sub
            } else {
                return Ok(());
            };
            self.bump();
            self.product()?;
            self.ops.push(op);
        }
    }

    /// product := unary (('*' | '/') unary)*
    fn product(&mut self) -> Result<(), LangError> {
        self.unary()?;
        loop {
            let op = if self.is("*") {
                Op::Mul
            } else if self.is("/") {
                Op::Div
            } else {
                return Ok(());
            };
            self.bump();
            self.unary()?;
            self.ops.push(op);
        }
    }

    /// unary := ('-' | '+') unary | power
    fn unary(&mut self) -> Result<(), LangError> {
        self.deeper()?;
        if self.is("-") {
            self.bump();
            self.unary()?;
            self.ops.push(Op::Neg);
        } else if self.is("+") {
            self.bump();
            self.unary()?;
        } else {
            self.power()?;
        }
        self.depth -= 1;
        Ok(())
    }

    /// power := atom ('^' unary)?
    fn power(&mut self) -> Result<(), LangError> {
        self.atom()?;
        if self.is("^") {
            self.bump();
            self.unary()?;
            self.ops.push(Op::F2(f64::powf));
        }
        Ok(())
    }

    fn atom(&mut self) -> Result<(), LangError> {
        let t = self.bump();
        match &t.tok {
            Tok::Num(v) => {
                self.ops.push(Op::Const(*v));
                Ok(())
            }
            Tok::Sym("(") => {
                self.expr()?;
                self.expect(
                    ")",
                    &format!("`)` to close the `(` at column {}", t.col),
                    "add the missing `)`",
                )
            }
            Tok::Name(name) if self.is("(") => self.call(&t, name),
            Tok::Name(name) => self.name(&t, name),
            _ => Err(self.err(
                &t,
                format!("expected a value, found {}", found(&t)),
                OPERATORS_HINT,
            )),
        }
    }

    /// The element of a vector named `name` of `width` elements written at token `t`: `name[i]` (the `[` next),
    /// or `name` alone when it has one element. `what` names the vector in messages (`input `x``).
    fn element(
        &mut self,
        t: &Token,
        name: &str,
        width: usize,
        what: &str,
    ) -> Result<usize, LangError> {
        if self.is("[") {
            self.bump();
            let it = self.bump();
            let ok = matches!(it.tok, Tok::Num(_)) && it.text.chars().all(|c| c.is_ascii_digit());
            if !ok {
                return Err(self.err(
                    &it,
                    format!(
                        "expected an index (a whole number in digits), found {}",
                        found(&it)
                    ),
                    format!("write e.g. {name}[0]; an index cannot be computed"),
                ));
            }
            let i: usize = it.text.parse().unwrap_or(usize::MAX);
            if i >= width {
                return Err(self.err(
                    &it,
                    format!(
                        "index {} is past the end of {what}, which has {width} element{}",
                        it.text,
                        if width == 1 { "" } else { "s" }
                    ),
                    format!("indices of `{name}` run from 0 to {}", width - 1),
                ));
            }
            self.expect(
                "]",
                &format!("`]` after the index of `{name}`"),
                "add the missing `]`",
            )?;
            Ok(i)
        } else if width == 1 {
            Ok(0)
        } else {
            Err(self.err(
                t,
                format!("{what} has {width} elements: an expression takes one at a time"),
                format!("index it: {name}[0] … {name}[{}]", width - 1),
            ))
        }
    }

    /// A variable: an input or the state (indexed unless one element), a parameter, a constant or `t`.
    fn name(&mut self, t: &Token, name: &str) -> Result<(), LangError> {
        if let Some(port) = self.scope.inputs.iter().position(|(n, _)| n == name) {
            let width = self.scope.inputs[port].1;
            let index = self.element(t, name, width, &format!("input `{name}`"))?;
            self.ops.push(Op::Input { port, index });
            return Ok(());
        }
        if name == "x" && self.scope.state > 0 {
            let index = self.element(t, name, self.scope.state, "the state `x`")?;
            self.ops.push(Op::State(index));
            return Ok(());
        }
        let indexed = self.is("[");
        let what = if let Some(v) = self.scope.params.get(name) {
            self.ops.push(Op::Const(*v));
            if name.starts_with('$') {
                "a constant"
            } else {
                "a parameter"
            }
        } else if name == "t" && self.scope.time {
            self.ops.push(Op::Time);
            "the time"
        } else if let Some((_, _, how)) = FUNCTIONS.iter().find(|(n, _, _)| *n == name) {
            return Err(self.err(
                t,
                format!("`{name}` is a function"),
                format!("call it: {how}"),
            ));
        } else {
            let known = self.known();
            let names = known.iter().map(|(n, _)| n.as_str());
            let hint = match crate::suggest::closest(name, names) {
                Some(s) => format!("did you mean `{s}`? {}", self.listing()),
                None => self.listing(),
            };
            let kind = if name.starts_with('$') {
                "constant"
            } else {
                "name"
            };
            return Err(self.err(t, format!("unknown {kind} `{name}`"), hint));
        };
        if indexed {
            let b = self.peek().clone();
            let only = if self.scope.state > 0 {
                "only input ports and the state `x` are indexed"
            } else {
                "only input ports are indexed"
            };
            return Err(self.err(
                &b,
                format!("`{name}` is {what}, a single number: it cannot be indexed"),
                only,
            ));
        }
        Ok(())
    }

    /// A call `name(args…)`, the `(` next.
    fn call(&mut self, t: &Token, name: &str) -> Result<(), LangError> {
        let Some(&(_, f, how)) = FUNCTIONS.iter().find(|(n, _, _)| *n == name) else {
            let known = self.known();
            let hint = if let Some((_, what)) = known.iter().find(|(n, _)| n == name) {
                format!("`{name}` is {what}, not a function; write `{name}*(…)` for a product")
            } else {
                let all: Vec<&str> = function_names().collect();
                match crate::suggest::closest(name, all.iter().copied()) {
                    Some(s) => format!("did you mean `{s}`? functions: {}", all.join(", ")),
                    None => format!("functions: {}", all.join(", ")),
                }
            };
            return Err(self.err(t, format!("unknown function `{name}`"), hint));
        };
        self.bump();
        let mut n = 0;
        if !self.is(")") {
            loop {
                self.expr()?;
                n += 1;
                if self.is(",") {
                    self.bump();
                } else {
                    break;
                }
            }
        }
        self.expect(
            ")",
            &format!("`,` or `)` in the call of `{name}` at column {}", t.col),
            format!("call it as {how}").as_str(),
        )?;
        let (wanted, ok) = match f {
            Func::F1(_) => ("1 argument", n == 1),
            Func::F2(_) => ("2 arguments", n == 2),
            Func::F3(_) => ("3 arguments", n == 3),
            Func::Variadic(_) => ("at least 2 arguments", n >= 2),
        };
        if !ok {
            return Err(self.err(
                t,
                format!(
                    "`{name}` takes {wanted}, found {n} argument{}",
                    if n == 1 { "" } else { "s" }
                ),
                format!("call it as {how}"),
            ));
        }
        match f {
            Func::F1(f) => self.ops.push(Op::F1(f)),
            Func::F2(f) => self.ops.push(Op::F2(f)),
            Func::F3(f) => self.ops.push(Op::F3(f)),
            Func::Variadic(f) => (1..n).for_each(|_| self.ops.push(Op::F2(f))),
        }
        Ok(())
    }

    /// Every variable name with what it is.
    fn known(&self) -> Vec<(String, &'static str)> {
        let mut v: Vec<(String, &'static str)> = self
            .scope
            .inputs
            .iter()
            .map(|(n, _)| (n.clone(), "an input"))
            .collect();
        if self.scope.state > 0 {
            v.push(("x".into(), "the state"));
        }
        v.extend(self.scope.params.keys().map(|n| {
            let what = if n.starts_with('$') {
                "a constant"
            } else {
                "a parameter"
            };
            (n.clone(), what)
        }));
        if self.scope.time {
            v.push(("t".into(), "the time"));
        }
        v
    }

    /// "names here: …" for hints.
    fn listing(&self) -> String {
        let mut parts: Vec<String> = self
            .scope
            .inputs
            .iter()
            .map(|(n, w)| {
                if *w == 1 {
                    format!("{n} (input)")
                } else {
                    format!("{n}[0..{w}] (input)")
                }
            })
            .collect();
        if self.scope.state > 0 {
            parts.push(format!("x[0..{}] (state)", self.scope.state));
        }
        parts.extend(self.scope.params.keys().map(|n| {
            let what = if n.starts_with('$') {
                "constant"
            } else {
                "parameter"
            };
            format!("{n} ({what})")
        }));
        if self.scope.time {
            parts.push("t (time)".into());
        }
        if parts.is_empty() {
            "there are no names here: only numbers and functions".into()
        } else {
            format!("names here: {}", parts.join(", "))
        }
    }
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
