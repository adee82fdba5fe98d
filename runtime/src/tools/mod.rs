//! Tools over one diagram: its linear model and stability ([`analysis`]), per-tick timing ([`bench`]), Graphviz
//! drawing ([`dot`]), the block catalog ([`catalog`]) and ONNX network inspection ([`nn`]).

pub mod analysis;
pub mod bench;
pub mod catalog;
pub mod dot;
pub mod nn;
