//! Every shipped diagram in `graphs/` validates, and runs a few ticks against its default world without NaN.

use std::path::{Path, PathBuf};

fn diagrams(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            // Scenarios, experiments and changes files (`tuning`) are not diagrams; they have their own tests.
            let name = p.file_name().unwrap().to_string_lossy();
            if !["scenarios", "experiments", "models", "tuning"].contains(&name.as_ref()) {
                diagrams(&p, out);
            }
        } else if p.extension().is_some_and(|e| e == "ron") {
            out.push(p);
        }
    }
}

#[test]
fn every_shipped_diagram_validates_and_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../graphs");
    let mut files = vec![];
    diagrams(&root, &mut files);
    files.sort();
    assert!(files.len() >= 5, "found only {files:?}");
    // graphs/fmi runs the test FMUs, built into target/fmi.
    ctrlgraph_tests::ensure_test_fmus();
    for f in &files {
        // Parts are meant to be used as subsystems: their `Io` block is their boundary, not a vehicle.
        if f.components().any(|c| c.as_os_str() == "parts") {
            ctrlgraph::testing::load(f).unwrap_or_else(|d| {
                panic!("{} does not validate:\n{}", f.display(), d.render(false))
            });
            continue;
        }
        let mut sim = ctrlgraph::testing::Sim::new(f, Some("gusts_turbulence"), 1)
            .unwrap_or_else(|d| panic!("{} does not validate:\n{}", f.display(), d.render(false)));
        sim.run(300)
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
}
