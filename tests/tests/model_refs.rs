//! Every section tag the repository cites (`S1`, `S7.4`, `S11.0`, …) is a heading of `docs/model.md`, and no
//! tracked file points outside the repository (to a `shared` folder beside it).
//!
//! Tags are found by hand with the rule of `git grep -E '\bS[0-9]{1,2}(\.[0-9]+)*\b'`: an `S` that does not follow
//! a word character (letter, digit or `_`), one or two digits, any number of `.digits` groups, and no word
//! character right after the tag (`S3.5a` cites `S3`; `S123`, `GUSTS_S10` and `aS1` cite nothing).

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Top-level folders whose `.rs`, `.md` and `.ron` files are scanned, plus `README.md`.
const DIRS: [&str; 9] = [
    "core", "blocks", "runtime", "tests", "train", "graphs", "docs", "bench", "fuzz",
];
const EXTS: [&str; 3] = ["rs", "md", "ron"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn is_word(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The section tags cited in `line`, in order.
fn tags_in(line: &str) -> Vec<String> {
    let chars: Vec<char> = line.chars().collect();
    let digits_from = |mut j: usize| {
        while j < chars.len() && chars[j].is_ascii_digit() {
            j += 1;
        }
        j
    };
    let boundary_at = |j: usize| j >= chars.len() || !is_word(chars[j]);
    let mut tags = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        if chars[i] != 'S' || (i > 0 && is_word(chars[i - 1])) {
            i += 1;
            continue;
        }
        let start = i + 1;
        let end = digits_from(start);
        if !(1..=2).contains(&(end - start)) {
            i = end.max(i + 1);
            continue;
        }
        // Candidate ends: after the number, then after each `.digits` group; the tag is the longest one that is
        // followed by a non-word character.
        let mut best = boundary_at(end).then_some(end);
        let mut j = end;
        while j + 1 < chars.len() && chars[j] == '.' && chars[j + 1].is_ascii_digit() {
            j = digits_from(j + 1);
            if boundary_at(j) {
                best = Some(j);
            }
        }
        if let Some(e) = best {
            tags.push(chars[i..e].iter().collect());
        }
        i = j.max(i + 1);
    }
    tags
}

/// The tags that head a section of `docs/model.md`: `## S2. Title` gives `S2`, `### S7.4 Title` gives `S7.4`.
fn headings(model: &str) -> BTreeSet<String> {
    model
        .lines()
        .filter_map(|l| {
            let rest = l.trim_start_matches('#');
            if rest.len() == l.len() || !rest.starts_with(' ') {
                return None;
            }
            let word = rest.split_whitespace().next()?.trim_end_matches('.');
            (tags_in(word) == [word]).then(|| word.to_string())
        })
        .collect()
}

/// Tracked files (paths relative to the root, `/`-separated), or `None` where git is not available.
fn tracked(root: &Path) -> Option<BTreeSet<String>> {
    let out = Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["ls-files", "-z"])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let list = String::from_utf8_lossy(&out.stdout);
    Some(
        list.split('\0')
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect(),
    )
}

/// Every file under `dir`, skipping build output (`target`) and hidden folders.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if p.is_dir() {
            if name != "target" && !name.starts_with('.') {
                walk(&p, out);
            }
        } else {
            out.push(p);
        }
    }
}

fn rel(root: &Path, p: &Path) -> String {
    let parts: Vec<String> = p
        .strip_prefix(root)
        .unwrap_or(p)
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.join("/")
}

/// The files to scan: tracked ones when git knows them (work in progress of others stays out), else all.
fn files(root: &Path) -> Vec<(String, PathBuf)> {
    let mut all = Vec::new();
    for d in DIRS {
        walk(&root.join(d), &mut all);
    }
    all.push(root.join("README.md"));
    let tracked = tracked(root);
    let mut v: Vec<(String, PathBuf)> = all
        .into_iter()
        .filter(|p| p.is_file())
        .map(|p| (rel(root, &p), p))
        .filter(|(r, _)| tracked.as_ref().is_none_or(|t| t.contains(r)))
        .collect();
    v.sort();
    v
}

fn has_ext(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| EXTS.contains(&e))
}

#[test]
fn tag_scanner_follows_the_grep_rule() {
    assert_eq!(
        tags_in("eq 4 (S2.1), S11.0 step 2; S3.3–S3.5."),
        ["S2.1", "S11.0", "S3.3", "S3.5"]
    );
    assert_eq!(
        tags_in("(S1, S2) and S10: S12.1"),
        ["S1", "S2", "S10", "S12.1"]
    );
    assert_eq!(tags_in("spec S9 \"S7.4\" `S0.1`"), ["S9", "S7.4", "S0.1"]);
    assert_eq!(tags_in("S3.5a S1x"), ["S3"]);
    assert!(tags_in("GUSTS_S10 aS1 3S1 S123 S_j S Sx S. SS").is_empty());
    assert_eq!(tags_in("S8.x"), ["S8"]);
    let want: BTreeSet<String> = ["S2", "S7.4", "S9"].into_iter().map(String::from).collect();
    assert_eq!(
        headings("# Title\n## S2. Error\n### S7.4 PD law\n#### S9 x\n##S3 no\n- S4\n"),
        want
    );
}

#[test]
fn every_cited_section_is_a_heading_of_docs_model() {
    let root = root();
    let model = fs::read_to_string(root.join("docs/model.md")).expect("docs/model.md exists");
    let heads = headings(&model);
    assert!(
        heads.contains("S0") && heads.contains("S12"),
        "headings of docs/model.md: {heads:?}"
    );
    let mut cited: BTreeMap<String, usize> = BTreeMap::new();
    let mut missing = Vec::new();
    for (name, path) in files(&root).into_iter().filter(|(_, p)| has_ext(p)) {
        let Ok(text) = fs::read_to_string(&path) else {
            continue;
        };
        for (n, line) in text.lines().enumerate() {
            for tag in tags_in(line) {
                *cited.entry(tag.clone()).or_default() += 1;
                if !heads.contains(&tag) {
                    missing.push(format!("{name}:{} {tag}", n + 1));
                }
            }
        }
    }
    assert!(
        cited.len() > 20,
        "too few tags found, is the scan broken? {cited:?}"
    );
    assert!(
        missing.is_empty(),
        "section tags without a heading in docs/model.md:\n{}",
        missing.join("\n")
    );
}

#[test]
fn no_tracked_file_points_outside_the_repository() {
    let root = root();
    // Written in two parts so that this file does not contain the string it looks for.
    let needle = format!("{}{}", "..", "/shared");
    let mut paths: Vec<(String, PathBuf)> = match tracked(&root) {
        Some(t) => t.into_iter().map(|r| (r.clone(), root.join(r))).collect(),
        None => files(&root),
    };
    paths.retain(|(_, p)| p.is_file());
    let mut hits = Vec::new();
    for (name, path) in paths {
        let Ok(bytes) = fs::read(&path) else {
            continue;
        };
        let text = String::from_utf8_lossy(&bytes);
        for (n, line) in text.lines().enumerate() {
            if line.contains(&needle) {
                hits.push(format!("{name}:{}: {}", n + 1, line.trim()));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "references outside the repository (use docs/model.md):\n{}",
        hits.join("\n")
    );
}
