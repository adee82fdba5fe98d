//! The stack machine: the instructions and the program that runs them over the signal buffer, allocating
//! nothing.

use crate::block::{Inputs, Outputs};
use std::cell::RefCell;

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
pub(super) fn truth(a: f64, b: f64, holds: bool) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if holds {
        1.0
    } else {
        0.0
    }
}

/// `if(c, a, b)`: `a` where c ≠ 0, `b` where c = 0, NaN where c is NaN.
pub(super) fn if_(c: f64, a: f64, b: f64) -> f64 {
    if c.is_nan() {
        f64::NAN
    } else if c != 0.0 {
        a
    } else {
        b
    }
}

/// The smaller, NaN when either is.
pub(super) fn min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.min(b)
    }
}

/// The larger, NaN when either is.
pub(super) fn max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// `f64::clamp`, but NaN (not a panic) when `lo > hi` or a bound is NaN.
pub(super) fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        f64::NAN
    } else {
        x.clamp(lo, hi)
    }
}

/// −1, 0 or 1 (0 at ±0, NaN at NaN).
pub(super) fn sign(x: f64) -> f64 {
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
