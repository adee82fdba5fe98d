//! Regenerates the table of diagnostic codes in docs/diagram-language.md from `ctrlgraph_core::Code`:
//! `cargo run -p ctrlgraph-core --example codes-table`.

use ctrlgraph_core::code::{self, Code};
use std::path::PathBuf;

fn main() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/diagram-language.md");
    let doc = std::fs::read_to_string(&path).expect("docs/diagram-language.md");
    let new = code::with_doc_table(&doc, &Code::markdown_table())
        .expect("docs/diagram-language.md has the codes:begin / codes:end markers");
    if new == doc {
        println!("{} is current", path.display());
    } else {
        std::fs::write(&path, new).expect("write docs/diagram-language.md");
        println!("rewrote the table of codes in {}", path.display());
    }
}
