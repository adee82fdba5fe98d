//! The `fmi` family: the `Fmu` block, which runs an FMI 2.0 or 3.0 FMU (co-simulation or model exchange) inside
//! a diagram (docs/fmi.md).
//!
//! Files: `archive.rs` unpacks the `.fmu` into a private temporary folder; `model.rs` reads
//! `modelDescription.xml`; `fmi2/` and `fmi3/` declare the C API by hand (`mod.rs`: types, loading, instantiation; `calls.rs`: the calls) and load the binary with
//! `libloading`, behind the common [`api::Api`]; `block.rs` is the block.

pub mod api;
pub mod archive;
pub mod block;
mod fmi2;
mod fmi3;
pub mod load;
pub mod model;

use ctrlgraph_core::Registry;

/// Registers `Fmu`.
pub fn register(r: &mut Registry) {
    block::register(r);
}
