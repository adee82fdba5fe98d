//! The recursive-descent parser, compiling each expression straight to postfix code and resolving every name
//! against the [`Scope`](super::Scope).

use super::functions::{function_names, Func, FUNCTIONS};
use super::lexer::{Tok, Token, OPERATORS_HINT};
use super::program::{truth, Op};
use super::{LangError, Scope, MAX_DEPTH};

pub(super) struct Parser<'a> {
    pub(super) toks: Vec<Token>,
    pub(super) at: usize,
    pub(super) scope: &'a Scope<'a>,
    pub(super) ops: Vec<Op>,
    pub(super) depth: usize,
}

/// How a token reads in a message.
pub(super) fn found(t: &Token) -> String {
    match t.tok {
        Tok::End => "the end".into(),
        _ => format!("`{}`", t.text),
    }
}

impl Parser<'_> {
    pub(super) fn peek(&self) -> &Token {
        &self.toks[self.at]
    }
    pub(super) fn is(&self, sym: &str) -> bool {
        matches!(&self.peek().tok, Tok::Sym(s) if *s == sym)
    }
    pub(super) fn bump(&mut self) -> Token {
        let t = self.toks[self.at].clone();
        if t.tok != Tok::End {
            self.at += 1;
        }
        t
    }
    pub(super) fn err(&self, t: &Token, message: String, hint: impl Into<String>) -> LangError {
        LangError {
            col: t.col,
            message,
            hint: hint.into(),
        }
    }
    pub(super) fn expect(&mut self, sym: &str, what: &str, hint: &str) -> Result<(), LangError> {
        if self.is(sym) {
            self.bump();
            Ok(())
        } else {
            let t = self.peek().clone();
            Err(self.err(&t, format!("expected {what}, found {}", found(&t)), hint))
        }
    }
    pub(super) fn deeper(&mut self) -> Result<(), LangError> {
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
    pub(super) fn expr(&mut self) -> Result<(), LangError> {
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
    pub(super) fn sum(&mut self) -> Result<(), LangError> {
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
    pub(super) fn product(&mut self) -> Result<(), LangError> {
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
    pub(super) fn unary(&mut self) -> Result<(), LangError> {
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
    pub(super) fn power(&mut self) -> Result<(), LangError> {
        self.atom()?;
        if self.is("^") {
            self.bump();
            self.unary()?;
            self.ops.push(Op::F2(f64::powf));
        }
        Ok(())
    }

    pub(super) fn atom(&mut self) -> Result<(), LangError> {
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
    pub(super) fn element(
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
    pub(super) fn name(&mut self, t: &Token, name: &str) -> Result<(), LangError> {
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
    pub(super) fn call(&mut self, t: &Token, name: &str) -> Result<(), LangError> {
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
    pub(super) fn known(&self) -> Vec<(String, &'static str)> {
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
    pub(super) fn listing(&self) -> String {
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
