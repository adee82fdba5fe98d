//! The layering of core (core/src/lib.rs) and of the runtime (runtime/src/lib.rs): each top-level module may
//! import only modules of its own layer or below, and the modules may not import each other in a circle. This
//! test reads every `crate::…` path in the crate's source (comments skipped) and fails, naming file, line and the
//! two modules, when an import goes upward or closes a circle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layer of each top-level module of core/src, bottom first: the foundation (ports and blocks, diagnostics,
/// parameters, the registry, expressions, faults), the numerical solver, then the stages text → diagram →
/// flatten → plan → exec, and the analyses that run a plan.
const CORE_LAYERS: &[(&str, u8)] = &[
    ("block", 0),
    ("shape", 0),
    ("code", 0),
    ("source", 0),
    ("diag", 0),
    ("suggest", 0),
    ("params", 0),
    ("registry", 0),
    ("files", 0),
    ("expr", 0),
    ("fault", 0),
    ("solver", 1),
    ("diagram", 2),
    ("flatten", 3),
    ("plan", 4),
    ("exec", 5),
    ("linearize", 6),
    ("tune", 6),
];

/// Layer of each top-level module of runtime/src, bottom first. `cli` is `main.rs` and `cli/`.
const LAYERS: &[(&str, u8)] = &[
    ("load", 0),
    ("scenario", 0),
    ("stats", 0),
    ("world", 1),
    ("tuning", 1),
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

/// One crate's layering: its folder under the workspace (for messages), its layers, and the binary's own name for
/// the library (`ctrlgraph::` in runtime/src/main.rs), if it has one.
struct Crate {
    dir: &'static str,
    layers: &'static [(&'static str, u8)],
    bin_prefix: Option<&'static str>,
}

const RUNTIME: Crate = Crate {
    dir: "runtime/src",
    layers: LAYERS,
    bin_prefix: Some("ctrlgraph::"),
};

const CORE: Crate = Crate {
    dir: "core/src",
    layers: CORE_LAYERS,
    bin_prefix: None,
};

impl Crate {
    fn layer(&self, module: &str) -> Option<u8> {
        self.layers
            .iter()
            .find(|(m, _)| *m == module)
            .map(|(_, l)| *l)
    }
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
/// comments; `$crate::` in a macro names the crate that expands it, not a module here.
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
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
                    continue;
                }
                // `crate::{a::X, b}`: the first segment of every item of the group (on this line).
                let group = after
                    .strip_prefix('{')
                    .map(|g| g.split('}').next().unwrap_or(g));
                let heads: Vec<&str> = match group {
                    Some(g) => g.split(',').collect(),
                    None => vec![after],
                };
                for h in heads {
                    let name: String = h
                        .trim_start()
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if !name.is_empty() && name != "self" {
                        out.push((i + 1, name));
                    }
                }
            }
        }
    }
    out
}

/// Every violation in a set of `(path relative to the crate's src, text)` files.
fn violations(krate: &Crate, files: &[(PathBuf, String)]) -> Vec<String> {
    let dir = krate.dir;
    let mut errs = vec![];
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (rel, text) in files {
        let from = module_of(rel);
        if from == "lib" {
            continue;
        }
        let Some(lf) = krate.layer(&from) else {
            errs.push(format!(
                "{dir}/{}: module `{from}` has no layer: add it to the layers in tests/tests/architecture.rs and to the table in {dir}/lib.rs",
                rel.display()
            ));
            continue;
        };
        for (line, to) in imports(text, krate.bin_prefix.is_some() && from == "cli") {
            if to == from {
                continue;
            }
            let Some(lt) = krate.layer(&to) else {
                let hint = if to.starts_with(char::is_uppercase) {
                    ": name the module it lives in (`crate::module::Item`), not the crate root's re-export"
                } else {
                    ""
                };
                errs.push(format!(
                    "{dir}/{}:{line}: imports `{to}`, which has no layer{hint}",
                    rel.display()
                ));
                continue;
            };
            if lt > lf {
                errs.push(format!(
                    "{dir}/{}:{line}: `{from}` (layer {lf}) imports `{to}` (layer {lt}), a layer above it; move the shared code down",
                    rel.display()
                ));
            }
            edges.entry(from.clone()).or_default().insert(to);
        }
    }
    if let Some(cycle) = find_cycle(&edges) {
        errs.push(format!(
            "{dir} modules import each other in a circle: {}",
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

fn check_tree(krate: &Crate, min_files: usize) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(krate.dir);
    let mut files = vec![];
    read_tree(&src, &src, &mut files);
    assert!(
        files.len() > min_files,
        "read only {} files from {}",
        files.len(),
        src.display()
    );
    let errs = violations(krate, &files);
    assert!(errs.is_empty(), "layering violations:\n{}", errs.join("\n"));
}

#[test]
fn runtime_modules_import_only_downward() {
    check_tree(&RUNTIME, 20);
}

#[test]
fn core_modules_import_only_downward() {
    check_tree(&CORE, 15);
}

#[test]
fn an_upward_import_in_core_is_caught() {
    // The circle this test was written against: plan held the executor's schedule, the solver ran the executor.
    let files = vec![
        (
            PathBuf::from("plan/mod.rs"),
            "pub(crate) schedule: crate::exec::Schedule,\n".to_string(),
        ),
        (
            PathBuf::from("exec/mod.rs"),
            "use crate::plan::Plan;\nuse crate::{block::Tick, Block};\n".to_string(),
        ),
        (
            PathBuf::from("params.rs"),
            "$crate::__param_default!()\n".to_string(),
        ),
    ];
    assert_eq!(
        violations(&CORE, &files),
        vec![
            "core/src/plan/mod.rs:1: `plan` (layer 4) imports `exec` (layer 5), a layer above it; move the shared code down".to_string(),
            "core/src/exec/mod.rs:2: imports `Block`, which has no layer: name the module it lives in (`crate::module::Item`), not the crate root's re-export".to_string(),
            "core/src modules import each other in a circle: exec → plan → exec".to_string(),
        ]
    );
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
    let errs = violations(&RUNTIME, &files);
    assert_eq!(
        errs,
        vec!["runtime/src/world/sim.rs:3: `world` (layer 1) imports `run` (layer 3), a layer above it; move the shared code down".to_string(),
             "runtime/src modules import each other in a circle: run → world → run".to_string()],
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
        violations(&RUNTIME, &files),
        vec!["runtime/src modules import each other in a circle: run → flight → run".to_string()]
    );
}

#[test]
fn an_unlisted_module_is_named() {
    let files = vec![(PathBuf::from("newthing.rs"), String::new())];
    let errs = violations(&RUNTIME, &files);
    assert_eq!(errs.len(), 1);
    assert!(
        errs[0].contains("module `newthing` has no layer"),
        "{errs:?}"
    );
}
