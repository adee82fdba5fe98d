//! Neural family (S7.6): the `Onnx` block, which runs an ONNX network per tick with tract (pure Rust), and
//! [`dense`], its direct evaluator for plain dense chains, and [`export`], a pure-Rust ONNX writer for dense MLPs (what a trainer calls to save a network the block can load).

pub mod dense;
pub mod export;
pub mod onnx;

use ctrlgraph_core::Registry;

/// Registers the family's kinds.
pub fn register(r: &mut Registry) {
    onnx::register(r);
}
