//! quad blocks.

use ctrlgraph_core::Registry;

/// Registers the family's kinds.
pub fn register(_r: &mut Registry) {}
