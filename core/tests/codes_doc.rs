//! The table of diagnostic codes in docs/diagram-language.md is generated from `ctrlgraph_core::Code`: this test
//! fails when the two differ, and says how to regenerate the table.

use ctrlgraph_core::code::{self, Code};
use std::path::PathBuf;

fn doc_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/diagram-language.md")
}

#[test]
fn diagram_language_doc_lists_every_code() {
    let doc = std::fs::read_to_string(doc_path()).expect("docs/diagram-language.md");
    let table = code::doc_table(&doc)
        .expect("docs/diagram-language.md has the codes:begin / codes:end markers");
    assert!(
        table == Code::markdown_table(),
        "the table of codes in docs/diagram-language.md is stale: run \
         `cargo run -p ctrlgraph-core --example codes-table` to regenerate it"
    );
}

/// Every `error[code]` spelt out in the workspace's Rust sources (messages printed without a `Diagnostic`) is a
/// [`Code`], so the table cannot miss one.
#[test]
fn every_code_spelt_in_the_sources_is_a_code() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = vec![];
    for dir in ["core", "blocks", "runtime", "tests", "train"] {
        rust_files(&root.join(dir), &mut files);
    }
    assert!(files.len() > 20, "found only {} source files", files.len());
    let mut unknown = vec![];
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        for (i, _) in text.match_indices("error[") {
            let rest = &text[i + "error[".len()..];
            let Some(end) = rest.find(']') else { continue };
            let name = &rest[..end];
            let kebab = !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
            // `error[code]` is the placeholder of the format's own documentation.
            if kebab && name != "code" && Code::from_name(name).is_none() {
                unknown.push(format!("{}: error[{name}]", f.display()));
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "codes not in ctrlgraph_core::Code:\n{}",
        unknown.join("\n")
    );
}

fn rust_files(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() && p.file_name().is_some_and(|n| n != "target") {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}
