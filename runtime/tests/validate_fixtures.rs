//! `ctrlgraph validate` on the must-fail catalogue `tests/fixtures/invalid/` through the real binary. It lives in
//! the runtime package, the binary's own, so Cargo builds the binary before the test and hands over its path
//! (`CARGO_BIN_EXE_ctrlgraph`): the test can neither be skipped nor run a stale build. The loader's diagnostics
//! themselves (code, line:col, message) are checked per fixture in tests/tests/invalid_fixtures.rs; this checks
//! that the command reports every file, with each expected code at its position, and exits 1.

use std::path::PathBuf;
use std::process::Command;

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/invalid")
}

/// `(code, line, col)` of each `// expect: CODE at LINE:COL` header line.
fn expectations(text: &str) -> Vec<(String, usize, usize)> {
    text.lines()
        .take_while(|l| l.starts_with("//"))
        .filter_map(|l| l.strip_prefix("// expect: "))
        .map(|e| {
            let (code, at) = e.split_once(" at ").expect("`CODE at LINE:COL`");
            let (line, col) = at.trim().split_once(':').expect("LINE:COL");
            (
                code.trim().to_string(),
                line.parse().unwrap(),
                col.parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn validate_reports_every_fixture_with_its_code_and_position() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(fixture_dir())
        .expect("tests/fixtures/invalid exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 24, "only {} fixtures", files.len());
    let out = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .arg("validate")
        .args(&files)
        .env("NO_COLOR", "1")
        .output()
        .expect("ctrlgraph runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr:\n{stderr}");
    assert!(
        stderr.contains(&format!("{0} of {0} files invalid", files.len())),
        "{stderr}"
    );
    // One section per file, in the order given, each closed by the loader's "N problem(s) found" line.
    let mut sections = vec![String::new()];
    for line in stderr.lines() {
        let last = sections.last_mut().unwrap();
        last.push_str(line);
        last.push('\n');
        if line.ends_with(" problem found") || line.ends_with(" problems found") {
            sections.push(String::new());
        }
    }
    assert_eq!(
        sections.len(),
        files.len() + 1,
        "one report per file:\n{stderr}"
    );
    let mut missing = vec![];
    for (f, section) in files.iter().zip(&sections) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(f).unwrap();
        let expect = expectations(&text);
        assert!(!expect.is_empty(), "{name}: no `// expect:` header");
        // The position may be in a part the fixture uses (subsystem_cycle.ron's is in cycle_b.ron).
        for (code, line, col) in expect {
            if !section.contains(&format!("error[{code}]"))
                || !section.contains(&format!(":{line}:{col}"))
            {
                missing.push(format!("{name}: [{code}] at {line}:{col}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "not in the output of `ctrlgraph validate`:\n{}\n\nstderr:\n{stderr}",
        missing.join("\n")
    );
    // The spelling suggestion reaches the user too.
    assert!(stderr.contains("Gian"), "{stderr}");
}
