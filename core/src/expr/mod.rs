//! The expression language of diagrams: expressions written as strings in a diagram, parsed and checked when it
//! loads and compiled to code that runs without allocating. It serves the blocks that are defined by expressions
//! (`Expr`, `Ode` in `ctrlgraph-blocks`) and the diagram's own constants (`consts: {"kd": "2*sqrt($kp)"}`,
//! evaluated once by [`eval_const`]).
//!
//! The grammar, the functions and why the parser is our own are in [`lang`]; everything is re-exported here.

pub mod lang;

pub use lang::*;

#[cfg(test)]
mod tests;
