//! Loading a diagram file with the full block library: parse, flatten subsystems, check and plan, and hash every
//! file it is made of (the `diagram_sha256` of a summary).
//!
//! The library is `ctrlgraph_blocks::registry()` plus the kinds a host process adds with [`extend_registry`] (the
//! Python package's `register_block`): every load in the process (runs, sweeps, experiments) sees them.

use ctrlgraph_core::files::Role;
use ctrlgraph_core::flatten::{self, Flat};
use ctrlgraph_core::Registry;
use ctrlgraph_core::{plan, Diagnostic, Diagnostics, Overrides, Plan};
use sha2::{Digest, Sha256};
use std::path::Path;
use std::sync::{Arc, Mutex};

type Extension = Arc<dyn Fn(&mut Registry) + Send + Sync>;

/// Registry extensions of this process, applied in order after the block library.
static EXTENSIONS: Mutex<Vec<Extension>> = Mutex::new(Vec::new());

/// Adds block kinds to every later [`load`] in this process: `add` is called on each new registry, after the
/// block library (a kind it registers under an existing name replaces that kind).
pub fn extend_registry(add: impl Fn(&mut Registry) + Send + Sync + 'static) {
    EXTENSIONS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(Arc::new(add));
}

/// The block library with this process's extensions ([`extend_registry`]).
pub fn registry() -> Registry {
    let mut reg = ctrlgraph_blocks::registry();
    let extensions = EXTENSIONS.lock().unwrap_or_else(|e| e.into_inner()).clone();
    for add in &extensions {
        add(&mut reg);
    }
    reg
}

/// A loaded diagram: the flattened model (for metrics and drawing) and its plan.
pub struct Loaded {
    /// Flattened diagram.
    pub flat: Flat,
    /// Checked plan.
    pub plan: Plan,
    /// SHA-256 of every file the diagram is made of, in load order.
    pub sha256: String,
}

impl Loaded {
    /// Every file the diagram is made of (its own files, then those its blocks read), fingerprinted: a summary's
    /// `inputs`.
    pub fn inputs(&self) -> &[ctrlgraph_core::files::Input] {
        self.plan.inputs()
    }
}

/// Loads and checks a diagram file with the full block library.
pub fn load(file: &Path, sets: &[String], seed: u64) -> Result<Loaded, Diagnostics> {
    let overrides = Overrides::parse(sets).map_err(|d| Diagnostics(vec![d]))?;
    let flat = flatten::load(file, &overrides).map_err(Diagnostics)?;
    let reg = registry();
    let plan = plan::build(&flat, &reg, seed).map_err(Diagnostics)?;
    let sha256 = fingerprint(&flat, &plan);
    Ok(Loaded { flat, plan, sha256 })
}

/// The `diagram_sha256` of a summary: SHA-256 of the diagram's texts in load order, then of the fingerprint of
/// the content of each file its blocks read (models, tables, linearised diagrams), so that editing any of them
/// changes it. A
/// diagram that reads no file keeps the hash it always had.
pub fn fingerprint(flat: &Flat, plan: &Plan) -> String {
    let mut h = Sha256::new();
    for f in &flat.files {
        h.update(f.text.as_bytes());
    }
    for extra in plan.inputs().iter().filter(|i| i.role == Role::Block) {
        // The content only: the same files run from another folder are the same run.
        h.update(extra.sha256.as_bytes());
    }
    format!("{:x}", h.finalize())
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
