//! The catalogue of must-fail diagrams in `tests/fixtures/invalid/`: every file holds one realistic diagram with one
//! mistake (or, for the `multi_error_*` files, several, to prove they are all reported in one pass) and a header
//! saying what the loader must report:
//!
//! ```text
//! // expect: CODE at LINE:COL
//! // message: a substring of the plain message (`Diagnostic::to_string()`, which includes the hint)
//! // message: another substring of the same diagnostic (optional, any number)
//! ```
//!
//! Several `expect` blocks may follow each other. Other `//` lines of the header are free text. Each expectation
//! is met when *some* diagnostic of the file has that code, that `line_col()` and every listed substring; further
//! diagnostics (follow-on errors) are allowed.
//!
//! Set `CTRLGRAPH_FIXTURE_DUMP=1` to print every diagnostic of every fixture (handy when writing a new one).

use ctrlgraph_core::Diagnostic;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// At least this many fixtures must exist.
const MIN_FIXTURES: usize = 24;

#[derive(Debug)]
struct Expect {
    code: String,
    line: usize,
    col: usize,
    messages: Vec<String>,
    header_line: usize,
}

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/invalid")
}

fn fixtures() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(fixture_dir())
        .expect("tests/fixtures/invalid exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    v.sort();
    v
}

/// Parses the `// expect:` / `// message:` header (the leading comment lines of the file).
fn parse_header(path: &Path, text: &str) -> Result<Vec<Expect>, String> {
    let name = path.file_name().unwrap().to_string_lossy();
    let mut out: Vec<Expect> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let Some(c) = line.trim_start().strip_prefix("//") else {
            break;
        };
        let c = c.trim();
        if let Some(rest) = c.strip_prefix("expect:") {
            let (code, at) = rest
                .trim()
                .split_once(" at ")
                .ok_or_else(|| format!("{name}:{}: `// expect: CODE at LINE:COL`", i + 1))?;
            let (l, col) = at
                .trim()
                .split_once(':')
                .and_then(|(l, c)| Some((l.parse().ok()?, c.parse().ok()?)))
                .ok_or_else(|| format!("{name}:{}: bad LINE:COL `{at}`", i + 1))?;
            out.push(Expect {
                code: code.trim().to_string(),
                line: l,
                col,
                messages: vec![],
                header_line: i + 1,
            });
        } else if let Some(rest) = c.strip_prefix("message:") {
            let e = out.last_mut().ok_or_else(|| {
                format!("{name}:{}: `// message:` before any `// expect:`", i + 1)
            })?;
            e.messages.push(rest.trim().to_string());
        }
    }
    if out.is_empty() {
        return Err(format!("{name}: no `// expect: CODE at LINE:COL` header"));
    }
    for e in &out {
        if e.messages.is_empty() {
            return Err(format!(
                "{name}:{}: `// expect: {}` has no `// message:` line",
                e.header_line, e.code
            ));
        }
    }
    Ok(out)
}

fn describe(d: &Diagnostic) -> String {
    let at = d
        .line_col()
        .map_or("unlocated".to_string(), |(l, c)| format!("{l}:{c}"));
    format!(
        "    [{}] at {at}: {}",
        d.code,
        d.to_string().replace('\n', "\n      ")
    )
}

#[test]
fn every_invalid_fixture_fails_with_the_expected_diagnostics() {
    let files = fixtures();
    assert!(
        files.len() >= MIN_FIXTURES,
        "the catalogue needs at least {MIN_FIXTURES} fixtures, found {}",
        files.len()
    );
    let dump = std::env::var_os("CTRLGRAPH_FIXTURE_DUMP").is_some();
    let mut failures: Vec<String> = Vec::new();
    let mut codes: BTreeSet<String> = BTreeSet::new();
    let mut max_distinct_codes = 0;
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(path).expect("readable fixture");
        let expects = match parse_header(path, &text) {
            Ok(e) => e,
            Err(e) => {
                failures.push(e);
                continue;
            }
        };
        let distinct: BTreeSet<&str> = expects.iter().map(|e| e.code.as_str()).collect();
        max_distinct_codes = max_distinct_codes.max(distinct.len());
        codes.extend(distinct.iter().map(|c| c.to_string()));

        let diags = match ctrlgraph::load::load(path, &[], 0) {
            Ok(_) => {
                failures.push(format!("{name}: loaded successfully, but it must fail"));
                continue;
            }
            Err(d) => d,
        };
        if dump {
            eprintln!("{name}:");
            for d in &diags.0 {
                eprintln!("{}", describe(d));
            }
        }
        if diags.0.is_empty() {
            failures.push(format!("{name}: load failed with an empty diagnostic list"));
            continue;
        }
        let rendered = diags.render(false);
        if rendered.trim().is_empty() || !rendered.contains(&name) {
            failures.push(format!(
                "{name}: the rendered report must be non-empty and name the file; got:\n{rendered}"
            ));
        }
        for e in &expects {
            let plain: Vec<(&Diagnostic, String)> =
                diags.0.iter().map(|d| (d, d.to_string())).collect();
            let hit = plain.iter().any(|(d, s)| {
                d.code == e.code
                    && d.line_col() == Some((e.line, e.col))
                    && e.messages.iter().all(|m| s.contains(m.as_str()))
            });
            if !hit {
                let got: Vec<String> = diags.0.iter().map(describe).collect();
                failures.push(format!(
                    "{name}:{}: expected [{}] at {}:{} containing {:?}\n  got:\n{}",
                    e.header_line,
                    e.code,
                    e.line,
                    e.col,
                    e.messages,
                    got.join("\n")
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} fixture problem(s):\n\n{}",
        failures.len(),
        failures.join("\n\n")
    );
    assert!(
        max_distinct_codes >= 3,
        "at least one fixture must expect three different codes at once"
    );
    // The catalogue covers every loader diagnostic a diagram file (not the command line) can produce.
    for code in [
        "syntax",
        "unknown-kind",
        "unknown-param",
        "missing-param",
        "bad-param",
        "duplicate-block",
        "bad-block-id",
        "unknown-block",
        "unknown-port",
        "input-driven-twice",
        "unconnected-input",
        "shape-mismatch",
        "shape-unresolved",
        "bad-selection",
        "unit-mismatch",
        "undefined-const",
        "subsystem-file",
        "subsystem-cycle",
        "period-mismatch",
        "bad-every",
        "algebraic-loop",
        "bad-endpoint",
        "non-finite-param",
        "bad-period",
    ] {
        assert!(
            codes.contains(code),
            "no fixture expects `{code}`; covered: {codes:?}"
        );
    }
}

#[test]
fn header_parser_reads_several_expectations() {
    let text =
        "// expect: a at 1:2\n// message: x\n// free text\n// message: y\n// expect: b at 3:4\n\
                // message: z\nDiagram()\n// expect: ignored at 9:9\n";
    let e = parse_header(Path::new("t.ron"), text).unwrap();
    assert_eq!(e.len(), 2);
    assert_eq!((e[0].code.as_str(), e[0].line, e[0].col), ("a", 1, 2));
    assert_eq!(e[0].messages, ["x", "y"]);
    assert_eq!((e[1].code.as_str(), e[1].line, e[1].col), ("b", 3, 4));
    assert!(parse_header(Path::new("t.ron"), "// expect: a at 1:2\nDiagram()").is_err());
    assert!(parse_header(Path::new("t.ron"), "Diagram()").is_err());
}

// `ctrlgraph validate` on these fixtures, through the binary, is runtime/tests/validate_fixtures.rs: that package
// owns the binary, so Cargo builds it first and passes its path (`CARGO_BIN_EXE_ctrlgraph` is not set here, and a
// binary looked up in target/ could be missing or stale).
