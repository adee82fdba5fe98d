//! The runtime's layering (runtime/src/lib.rs): each top-level module of `runtime/src` may import only modules of
//! its own layer or below, and the modules may not import each other in a circle. This test reads every
//! `crate::…` path in the runtime's source (comments skipped) and fails, naming file, line and the two modules,
//! when an import goes upward or closes a circle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layer of each top-level module of runtime/src, bottom first. `cli` is `main.rs` and `cli/`.
const LAYERS: &[(&str, u8)] = &[
    ("load", 0),
    ("scenario", 0),
    ("stats", 0),
    ("world", 1),
    ("record", 1),
    ("episode", 2),
    ("run", 3),
    ("replay", 3),
    ("flight", 3),
    ("testing", 3),
    ("campaign", 4),
    ("tools", 4),
    ("cli", 5),
];

fn layer(module: &str) -> Option<u8> {
    LAYERS.iter().find(|(m, _)| *m == module).map(|(_, l)| *l)
}

/// The top-level module a file under runtime/src belongs to (`flight/ros1.rs` → `flight`, `main.rs` → `cli`).
fn module_of(rel: &Path) -> String {
    let first = rel
        .components()
        .next()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = first.strip_suffix(".rs").unwrap_or(&first).to_string();
    if stem == "main" {
        "cli".into()
    } else {
        stem
    }
}

/// One import: `(line, target module)` for every `crate::NAME` (and, in the binary, `ctrlgraph::NAME`) outside
/// comments.
fn imports(text: &str, is_bin: bool) -> Vec<(usize, String)> {
    let mut out = vec![];
    for (i, line) in text.lines().enumerate() {
        let code = match line.find("//") {
            Some(k) => &line[..k],
            None => line,
        };
        for prefix in ["crate::", "ctrlgraph::"] {
            if prefix == "ctrlgraph::" && !is_bin {
                continue;
            }
            let mut rest = code;
            while let Some(k) = rest.find(prefix) {
                // `ctrlgraph_core::` does not match `ctrlgraph::`; make sure `crate::` is not the tail of a word.
                let before = rest[..k].chars().next_back();
                let after = &rest[k + prefix.len()..];
                rest = after;
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                    continue;
                }
                let name: String = after
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.push((i + 1, name));
                }
            }
        }
    }
    out
}

/// Every violation in a set of `(path relative to runtime/src, text)` files.
fn violations(files: &[(PathBuf, String)]) -> Vec<String> {
    let mut errs = vec![];
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (rel, text) in files {
        let from = module_of(rel);
        if from == "lib" {
            continue;
        }
        let Some(lf) = layer(&from) else {
            errs.push(format!(
                "runtime/src/{}: module `{from}` has no layer: add it to LAYERS in tests/tests/architecture.rs and to the table in runtime/src/lib.rs",
                rel.display()
            ));
            continue;
        };
        for (line, to) in imports(text, from == "cli") {
            if to == from {
                continue;
            }
            let Some(lt) = layer(&to) else {
                errs.push(format!(
                    "runtime/src/{}:{line}: imports `{to}`, which has no layer",
                    rel.display()
                ));
                continue;
            };
            if lt > lf {
                errs.push(format!(
                    "runtime/src/{}:{line}: `{from}` (layer {lf}) imports `{to}` (layer {lt}), a layer above it; move the shared code down",
                    rel.display()
                ));
            }
            edges.entry(from.clone()).or_default().insert(to);
        }
    }
    if let Some(cycle) = find_cycle(&edges) {
        errs.push(format!(
            "runtime modules import each other in a circle: {}",
            cycle.join(" → ")
        ));
    }
    errs
}

/// A circle in the module graph, as the list of modules with the first repeated at the end.
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = stack.iter().position(|s| s == n) {
            let mut c = stack[k..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, edges, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for n in edges.keys() {
        if let Some(c) = visit(n, edges, &mut vec![], &mut done) {
            return Some(c);
        }
    }
    None
}

fn read_tree(dir: &Path, base: &Path, out: &mut Vec<(PathBuf, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            read_tree(&p, base, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&p).unwrap();
            out.push((p.strip_prefix(base).unwrap().to_path_buf(), text));
        }
    }
}

#[test]
fn runtime_modules_import_only_downward() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../runtime/src");
    let mut files = vec![];
    read_tree(&src, &src, &mut files);
    assert!(
        files.len() > 20,
        "read only {} files from {}",
        files.len(),
        src.display()
    );
    let errs = violations(&files);
    assert!(errs.is_empty(), "layering violations:\n{}", errs.join("\n"));
}

#[test]
fn an_upward_import_is_caught() {
    let files = vec![
        (
            PathBuf::from("world/sim.rs"),
            "use crate::scenario::Scenario;\n// crate::campaign in a comment is fine\nuse crate::run::RunOptions;\n".to_string(),
        ),
        (PathBuf::from("run.rs"), "use crate::world::SimBebop;\n".to_string()),
    ];
    let errs = violations(&files);
    assert_eq!(
        errs,
        vec!["runtime/src/world/sim.rs:3: `world` (layer 1) imports `run` (layer 3), a layer above it; move the shared code down".to_string(),
             "runtime modules import each other in a circle: run → world → run".to_string()],
    );
}

#[test]
fn a_circle_within_one_layer_is_caught() {
    let files = vec![
        (
            PathBuf::from("flight/realtime.rs"),
            "fn f() { crate::run::go() }\n".to_string(),
        ),
        (
            PathBuf::from("run.rs"),
            "use crate::flight::realtime::Safety;\n".to_string(),
        ),
        (
            PathBuf::from("main.rs"),
            "use ctrlgraph::run::RunOptions; use ctrlgraph_core::Plan;\n".to_string(),
        ),
    ];
    assert_eq!(
        violations(&files),
        vec!["runtime modules import each other in a circle: run → flight → run".to_string()]
    );
}

#[test]
fn an_unlisted_module_is_named() {
    let files = vec![(PathBuf::from("newthing.rs"), String::new())];
    let errs = violations(&files);
    assert_eq!(errs.len(), 1);
    assert!(
        errs[0].contains("module `newthing` has no layer"),
        "{errs:?}"
    );
}
