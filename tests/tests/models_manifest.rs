//! The shipped networks are the ones the manifest describes: each `graphs/models/*.onnx` has the size and SHA-256
//! that `graphs/models/manifest.json` (written by `ctrlgraph-train`) records, and every model listed is shipped.

use std::path::PathBuf;

#[test]
fn every_shipped_model_matches_its_manifest_entry() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../graphs/models");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let models = manifest["models"].as_object().expect("a `models` map");
    assert_eq!(
        models.len(),
        13,
        "arch1 (literal) × 4 controllers + arch2 + arch1c and arch12c (correction) × 4 controllers"
    );
    for (name, m) in models {
        let file = dir.join(format!("{name}.onnx"));
        let bytes = std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        assert_eq!(
            bytes.len() as u64,
            m["bytes"].as_u64().unwrap(),
            "{name}: size"
        );
        assert_eq!(
            ctrlgraph::campaign::dataset::hex_sha256(&bytes),
            m["onnx_sha256"].as_str().unwrap(),
            "{name}: the shipped file is not the one the manifest describes (retrain with `cargo run -p ctrlgraph-train -- all --out graphs/models`)"
        );
    }
    let shipped: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "onnx")
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    for s in shipped {
        assert!(
            models.contains_key(&s),
            "{s}.onnx is shipped but not in the manifest"
        );
    }
}
