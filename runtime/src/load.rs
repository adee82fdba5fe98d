//! Loading a diagram file with the full block library: parse, flatten subsystems, check and plan, and hash every
//! file it is made of (the `diagram_sha256` of a summary).

use ctrlgraph_core::flatten::{self, Flat};
use ctrlgraph_core::{plan, Diagnostic, Diagnostics, Overrides, Plan};
use sha2::{Digest, Sha256};
use std::path::Path;

/// A loaded diagram: the flattened model (for metrics and drawing) and its plan.
pub struct Loaded {
    /// Flattened diagram.
    pub flat: Flat,
    /// Checked plan.
    pub plan: Plan,
    /// SHA-256 of every file the diagram is made of, in load order.
    pub sha256: String,
}

/// Loads and checks a diagram file with the full block library.
pub fn load(file: &Path, sets: &[String], seed: u64) -> Result<Loaded, Diagnostics> {
    let overrides = Overrides::parse(sets).map_err(|d| Diagnostics(vec![d]))?;
    let flat = flatten::load(file, &overrides).map_err(Diagnostics)?;
    let reg = ctrlgraph_blocks::registry();
    let plan = plan::build(&flat, &reg, seed).map_err(Diagnostics)?;
    let mut h = Sha256::new();
    for f in &flat.files {
        h.update(f.text.as_bytes());
    }
    let sha256 = format!("{:x}", h.finalize());
    Ok(Loaded { flat, plan, sha256 })
}

/// Anchors a diagnostic about the world binding (`io-binding`) at the declaration of the diagram's `Io` block, so
/// it shows `file:line:col` like every other diagram error. One already located is returned as it is.
pub fn locate_io(flat: &Flat, d: Diagnostic) -> Diagnostic {
    if d.at.is_some() {
        return d;
    }
    match flat.blocks.iter().find(|b| b.kind == "Io") {
        Some(b) => match flat.files.get(b.origin.file) {
            Some(f) => d.at(f, Some(b.origin.span)),
            None => d,
        },
        None => d,
    }
}
