//! Parameter checks shared by the routing blocks (`Concat`, `Split`, `Select`).

use ctrlgraph_core::ParamError;

/// `sizes` must be a non-empty list of positive lengths.
pub fn check_sizes(sizes: &[usize]) -> Result<(), ParamError> {
    let hint = "give one positive length per port, e.g. sizes: [2, 2]";
    if sizes.is_empty() {
        return Err(ParamError::new("sizes", "`sizes` is empty").hint(hint));
    }
    if sizes.len() > ctrlgraph_core::MAX_PORTS {
        return Err(ParamError::new(
            "sizes",
            format!(
                "`sizes` has {} entries; a block has at most {} ports",
                sizes.len(),
                ctrlgraph_core::MAX_PORTS
            ),
        )
        .hint(hint));
    }
    let total = sizes.iter().fold(0usize, |a, n| a.saturating_add(*n));
    if total > ctrlgraph_core::MAX_WIDTH {
        return Err(ParamError::new(
            "sizes",
            format!(
                "`sizes` add up to {total} elements; a signal has at most {}",
                ctrlgraph_core::MAX_WIDTH
            ),
        )
        .hint(hint));
    }
    if let Some(i) = sizes.iter().position(|n| *n == 0) {
        return Err(
            ParamError::new("sizes", format!("`sizes` has a 0 at position {i}")).hint(hint),
        );
    }
    Ok(())
}
