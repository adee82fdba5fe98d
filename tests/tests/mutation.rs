//! Robustness of the loader against broken input: whatever text it is given, loading (parse → flatten → plan),
//! rendering the diagnostics and, when the diagram loads, 50 ticks of running must never panic, and every failure
//! must come with at least one diagnostic that has a code and a message.
//!
//! * `mutated_diagrams_never_panic`: a property test (proptest, 500 cases) that takes every diagram under
//!   `graphs/` (not `graphs/scenarios/`) and `tests/fixtures/invalid/`, applies 1–4 random mutations (truncation,
//!   byte deletion/insertion/replacement including non-UTF-8 bytes, line duplication/swap/deletion, numbers
//!   replaced by `1e308`, `NaN`, `18446744073709551616`…, identifiers replaced by near misses, 200 levels of
//!   bracket nesting, stray tokens) and loads the result with the original path, so subsystem files still resolve.
//! * `nasty_inputs_never_panic`: a fixed list of hostile inputs (empty file, only comments, `Diagram(`, 10 000
//!   nested parentheses, a 1 MB string literal, seeded random bytes…).
//! * `fuzz_regressions_never_panic`: every file in `tests/fixtures/fuzz-regressions/` (inputs found by the
//!   `cargo fuzz` target `loader`, see `docs/fuzzing.md`), loaded as the fuzzer does (lossy UTF-8, path `fuzz.ron`).
//!
//! A panic is caught with `catch_unwind`; the failure names the panic's `file:line` and the input that caused it.

use ctrlgraph::scenario;
use ctrlgraph::world::{Adapter, SimBebop};
use ctrlgraph_core::flatten::{self, Overrides};
use ctrlgraph_core::{plan, Diagnostic};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Once;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn ron_files(dir: &Path, skip: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd.map(|e| e.expect("readable entry").path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if !skip.iter().any(|s| p.file_name().is_some_and(|n| n == *s)) {
                ron_files(&p, skip, out);
            }
        } else if p.extension().is_some_and(|e| e == "ron") {
            out.push(p);
        }
    }
}

/// The seeds: every diagram under `graphs/` except scenarios (`.0`), and every must-fail fixture (`.1`).
/// `(file, bytes)` pairs: diagrams that load, and must-fail fixtures.
type SeedSets = (Vec<(PathBuf, Vec<u8>)>, Vec<(PathBuf, Vec<u8>)>);

fn seed_sets() -> SeedSets {
    let r = root();
    let read = |files: Vec<PathBuf>| -> Vec<(PathBuf, Vec<u8>)> {
        files
            .into_iter()
            .map(|p| {
                let b = std::fs::read(&p).expect("readable seed");
                (p, b)
            })
            .collect()
    };
    let (mut graphs, mut invalid) = (Vec::new(), Vec::new());
    ron_files(&r.join("graphs"), &["scenarios"], &mut graphs);
    ron_files(&r.join("tests/fixtures/invalid"), &[], &mut invalid);
    assert!(
        graphs.len() >= 5,
        "expected the graphs, found {}",
        graphs.len()
    );
    assert!(
        invalid.len() >= 20,
        "expected the invalid fixtures, found {}",
        invalid.len()
    );
    (read(graphs), read(invalid))
}

fn seeds() -> Vec<(PathBuf, Vec<u8>)> {
    let (mut g, i) = seed_sets();
    g.extend(i);
    g
}

// ---------------------------------------------------------------------------------------------------------------
// Panic capture: a hook that stays quiet while we are inside `catch_unwind` and records where the panic happened.

thread_local! {
    static CATCHING: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

fn install_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if CATCHING.with(|c| c.get()) {
                let loc = info
                    .location()
                    .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()))
                    .unwrap_or_else(|| "<unknown location>".into());
                let msg = info
                    .payload()
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| info.payload().downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "<non-string payload>".into());
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("panicked at {loc}: {msg}")));
            } else {
                default(info);
            }
        }));
    });
}

/// Runs `f`, turning a panic into `Err("panicked at file:line:col: message")`.
fn no_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    install_hook();
    CATCHING.with(|c| c.set(true));
    LAST_PANIC.with(|p| *p.borrow_mut() = None);
    let r = panic::catch_unwind(AssertUnwindSafe(f));
    CATCHING.with(|c| c.set(false));
    r.map_err(|_| {
        LAST_PANIC
            .with(|p| p.borrow_mut().take())
            .unwrap_or_else(|| "panicked (no message)".into())
    })
}

// ---------------------------------------------------------------------------------------------------------------
// Load + plan + run, checking the diagnostics.

fn check_diags(stage: &str, diags: &[Diagnostic]) -> Result<(), String> {
    if diags.is_empty() {
        return Err(format!("{stage} failed with no diagnostic"));
    }
    for d in diags {
        if d.code.as_str().trim().is_empty() || d.message.trim().is_empty() {
            return Err(format!(
                "{stage}: diagnostic with an empty code or message: {d:?}"
            ));
        }
        // Rendering locates the span in the text: it must not panic either.
        let _ = d.to_string();
        let _ = d.line_col();
        let _ = d.render(false);
    }
    Ok(())
}

/// Loads `text` as if it were the file `path`, plans it and, when it plans, runs 50 ticks (bound to the `nominal`
/// scenario when it has an `Io` block). `Err` describes a broken expectation (empty diagnostics).
fn exercise(path: &Path, text: &str) -> Result<&'static str, String> {
    let flat = match flatten::load_str(path, text, &Overrides::default()) {
        Ok(f) => f,
        Err(d) => return check_diags("flatten::load_str", &d).map(|_| "flatten error"),
    };
    let mut plan = match plan::build(&flat, &ctrlgraph_blocks::registry(), 0) {
        Ok(p) => p,
        Err(d) => return check_diags("plan::build", &d).map(|_| "plan error"),
    };
    let mut adapter = None;
    if !plan.io().is_empty() {
        let sc = match scenario::load("nominal", path) {
            Ok(s) => s,
            Err(d) => return check_diags("scenario::load", &[d]).map(|_| "scenario error"),
        };
        adapter = match SimBebop::bind(&plan, &sc, 0) {
            Ok(a) => a,
            Err(d) => return check_diags("SimBebop::bind", &[d]).map(|_| "bind error"),
        };
        // The simulated world's turbulence advances on a fixed 1 ms grid, so one tick at the largest accepted
        // period (3600 s) costs millions of draws: slow, not wrong. See tests/fixtures/fuzz-regressions/hangs/.
        if plan.period() > 1.0 {
            return Ok("bound, not run (period > 1 s)");
        }
    }
    for _ in 0..50 {
        if let Some(a) = adapter.as_mut() {
            a.sense(&mut plan);
        }
        plan.output_phase();
        if let Err(e) = plan.check_finite() {
            let _ = e.to_string();
            return Ok("ran, non-finite");
        }
        if let Some(a) = adapter.as_mut() {
            a.act(&plan);
        }
        plan.update_phase();
    }
    Ok("ran")
}

/// `exercise` under `catch_unwind`, with the input in the failure message.
fn robust(path: &Path, text: &str) -> Result<&'static str, String> {
    let shown = || {
        let mut s: String = text.chars().take(1500).collect();
        if s.len() < text.len() {
            s.push_str(&format!("… ({} bytes in all)", text.len()));
        }
        s
    };
    match no_panic(|| exercise(path, text)) {
        Ok(Ok(what)) => Ok(what),
        Ok(Err(e)) => Err(format!(
            "{}: {e}\n--- input ---\n{}",
            path.display(),
            shown()
        )),
        Err(p) => Err(format!(
            "{}: {p}\n--- input ---\n{}",
            path.display(),
            shown()
        )),
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Mutations.

const HUGE: &[&str] = &[
    "1e308",
    "-1e400",
    "1e400",
    "NaN",
    "inf",
    "-inf",
    "0",
    "-0",
    "-1",
    "0.0",
    "18446744073709551616",
    "18446744073709551615",
    "-9223372036854775809",
    "9223372036854775807",
    "4294967296",
    "1e-320",
    "99999999999999999999999999999999999999",
    "0x7fffffffffffffff",
    "1_000_000_000",
    "1.7976931348623157e308",
];

const TOKENS: &[&str] = &[
    "[",
    "]",
    "(",
    ")",
    "{",
    "}",
    ",",
    ":",
    "\"",
    "\"$",
    "$",
    "$kp",
    ".",
    "..",
    "[0..",
    "[99999999999]",
    "//",
    "/*",
    "*/",
    "r#\"",
    "#",
    "'",
    "\\",
    "\\u{",
    "Some(",
    "None",
    "true",
    "()",
    "\"\": 1,",
    "\"x\": Gain(k: 1.0),",
    "(\"a.y\", \"b.u\"),",
    "every: 0,",
    "period: -1,",
    "\u{0}",
    "\u{feff}",
    "é",
    "\n",
];

const STRINGS: &[&str] = &[
    "",
    ".",
    "a.",
    ".y",
    "a.y[",
    "a.y[0..]",
    "a.y[..]",
    "a.y[3..1]",
    "a.y[18446744073709551616]",
    "a.y[0..18446744073709551615]",
    "a.y[-1]",
    "$",
    "$$",
    "$nope",
    "../../../../../../etc/passwd",
    "/dev/zero",
    "graphs/standalone/rlqr.ron",
    "\u{1F600}.\u{1F600}",
    "+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-+-",
    "++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++++",
];

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

/// One mutation, with raw random parameters interpreted by `apply`.
#[derive(Clone, Debug)]
struct Mutation {
    kind: u8,
    a: u64,
    b: u64,
    bytes: Vec<u8>,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    (
        0u8..14,
        any::<u64>(),
        any::<u64>(),
        proptest::collection::vec(any::<u8>(), 1..12),
    )
        .prop_map(|(kind, a, b, bytes)| Mutation { kind, a, b, bytes })
}

fn pick(n: usize, r: u64) -> usize {
    if n == 0 {
        0
    } else {
        (r % n as u64) as usize
    }
}

/// Byte ranges of tokens satisfying `start`/`cont`.
fn tokens(t: &[u8], start: impl Fn(u8) -> bool, cont: impl Fn(u8) -> bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let prev_ok = i == 0 || !(t[i - 1].is_ascii_alphanumeric() || t[i - 1] == b'_');
        if prev_ok && start(t[i]) {
            let s = i;
            i += 1;
            while i < t.len() && cont(t[i]) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn numbers(t: &[u8]) -> Vec<(usize, usize)> {
    tokens(
        t,
        |c| c.is_ascii_digit() || c == b'-',
        |c| c.is_ascii_digit() || matches!(c, b'.' | b'e' | b'E' | b'_' | b'+' | b'-'),
    )
    .into_iter()
    .filter(|&(s, e)| t[s..e].iter().any(u8::is_ascii_digit))
    .collect()
}

fn idents(t: &[u8]) -> Vec<(usize, usize)> {
    tokens(
        t,
        |c| c.is_ascii_alphabetic() || c == b'_',
        |c| c.is_ascii_alphanumeric() || c == b'_',
    )
}

fn string_literals(t: &[u8]) -> Vec<(usize, usize)> {
    // Contents of "…" on one line (good enough for the diagrams' simple strings).
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        if t[i] == b'"' {
            let s = i + 1;
            let mut j = s;
            while j < t.len() && t[j] != b'"' && t[j] != b'\n' {
                j += 1;
            }
            if j < t.len() && t[j] == b'"' {
                out.push((s, j));
                i = j + 1;
                continue;
            }
        }
        i += 1;
    }
    out
}

/// A near miss of an identifier: a letter dropped, doubled, swapped, changed or its case flipped.
fn near_miss(id: &[u8], r: u64) -> Vec<u8> {
    let mut v = id.to_vec();
    let n = v.len();
    let i = pick(n, r >> 8);
    match r % 6 {
        0 if n > 1 => {
            v.remove(i);
        }
        1 => v.insert(i, v[i]),
        2 if n > 1 => v.swap(i, (i + 1) % n),
        3 => {
            v[i] = if v[i] == b'z' {
                b'a'
            } else {
                v[i].wrapping_add(1).max(b'a')
            }
        }
        4 => {
            v[i] = if v[i].is_ascii_uppercase() {
                v[i].to_ascii_lowercase()
            } else {
                v[i].to_ascii_uppercase()
            }
        }
        _ => v.push(b'_'),
    }
    v
}

fn lines(t: &[u8]) -> Vec<Vec<u8>> {
    t.split_inclusive(|&c| c == b'\n')
        .map(<[u8]>::to_vec)
        .collect()
}

fn apply(t: &mut Vec<u8>, m: &Mutation) {
    let n = t.len();
    match m.kind {
        // Truncate at a random byte (possibly inside a UTF-8 sequence).
        0 => t.truncate(pick(n + 1, m.a)),
        // Delete 1..=32 bytes.
        1 => {
            let s = pick(n + 1, m.a);
            let e = (s + 1 + pick(32, m.b)).min(n);
            t.drain(s..e);
        }
        // Insert random bytes (any value, so non-UTF-8 too).
        2 => {
            let s = pick(n + 1, m.a);
            t.splice(s..s, m.bytes.iter().copied());
        }
        // Replace random bytes.
        3 => {
            for (k, &b) in m.bytes.iter().enumerate() {
                if n > 0 {
                    let i = pick(n, m.a.wrapping_add(m.b.wrapping_mul(k as u64)));
                    t[i] = b;
                }
            }
        }
        // Duplicate a line.
        4 => {
            let mut ls = lines(t);
            if !ls.is_empty() {
                let i = pick(ls.len(), m.a);
                let l = ls[i].clone();
                ls.insert(pick(ls.len() + 1, m.b), l);
                *t = ls.concat();
            }
        }
        // Swap two lines.
        5 => {
            let mut ls = lines(t);
            if !ls.is_empty() {
                let (i, j) = (pick(ls.len(), m.a), pick(ls.len(), m.b));
                ls.swap(i, j);
                *t = ls.concat();
            }
        }
        // Delete a line.
        6 => {
            let mut ls = lines(t);
            if !ls.is_empty() {
                ls.remove(pick(ls.len(), m.a));
                *t = ls.concat();
            }
        }
        // Replace a number by a huge/odd value.
        7 | 8 => {
            let ns = numbers(t);
            if !ns.is_empty() {
                let (s, e) = ns[pick(ns.len(), m.a)];
                t.splice(s..e, HUGE[pick(HUGE.len(), m.b)].bytes());
            }
        }
        // Replace an identifier (kind, field, parameter name, keyword) with a near miss.
        9 | 10 => {
            let is = idents(t);
            if !is.is_empty() {
                let (s, e) = is[pick(is.len(), m.a)];
                let nm = near_miss(&t[s..e], m.b);
                t.splice(s..e, nm);
            }
        }
        // Wrap the whole text in 200 levels of nesting.
        11 => {
            let (o, c) = [("[", "]"), ("(", ")"), ("{", "}"), ("Some(", ")")][pick(4, m.a)];
            let mut v = o.repeat(200).into_bytes();
            v.extend_from_slice(t);
            v.extend_from_slice(c.repeat(200).as_bytes());
            *t = v;
        }
        // Insert a stray token.
        12 => {
            let s = pick(n + 1, m.a);
            t.splice(s..s, TOKENS[pick(TOKENS.len(), m.b)].bytes());
        }
        // Replace a string literal's content (endpoints, kinds' string params, subsystem paths…).
        _ => {
            let ss = string_literals(t);
            if !ss.is_empty() {
                let (s, e) = ss[pick(ss.len(), m.a)];
                t.splice(s..e, STRINGS[pick(STRINGS.len(), m.b)].bytes());
            }
        }
    }
}

proptest! {
    // A fixed seed: CI must see the same 500 cases every run (a random seed once found a mutant that exhausted
    // memory on CI only). `CTRLGRAPH_MUTATION_SEED` and `CTRLGRAPH_MUTATION_CASES` explore further by hand.
    #![proptest_config(Config {
        cases: env_u64("CTRLGRAPH_MUTATION_CASES").map_or(500, |n| n as u32),
        rng_seed: RngSeed::Fixed(env_u64("CTRLGRAPH_MUTATION_SEED").unwrap_or(0x6374_726c)),
        failure_persistence: None,
        max_shrink_iters: 2000,
        .. Config::default()
    })]

    #[test]
    fn mutated_diagrams_never_panic(
        // Valid graphs 3 times in 5 (mutants of those get furthest), must-fail fixtures otherwise.
        from_graphs in proptest::bool::weighted(0.6),
        file in any::<prop::sample::Index>(),
        // Mostly one or two mutations: more rarely survive parsing.
        muts in proptest::collection::vec(mutation(), 1..4),
    ) {
        thread_local! {
            static SEEDS: SeedSets = seed_sets();
        }
        let (path, mut bytes) = SEEDS.with(|(g, i)| {
            let set = if from_graphs { g } else { i };
            let (p, b) = &set[file.index(set.len())];
            (p.clone(), b.clone())
        });
        for m in &muts {
            apply(&mut bytes, m);
        }
        let text = String::from_utf8_lossy(&bytes);
        match robust(&path, &text) {
            // `CTRLGRAPH_MUTATION_STATS=1` prints each case's outcome (to tally how far mutants get).
            Ok(what) if std::env::var_os("CTRLGRAPH_MUTATION_STATS").is_some() => eprintln!("outcome: {what}"),
            Ok(_) => {}
            Err(e) => return Err(TestCaseError::fail(format!("{e}\n--- mutations ---\n{muts:?}"))),
        }
    }
}

/// Every seed file, unmutated, goes through the same harness (and the graphs actually run).
#[test]
fn seeds_never_panic() {
    let mut ran = 0;
    for (p, b) in seeds() {
        let text = String::from_utf8_lossy(&b);
        match robust(&p, &text) {
            Ok("ran") => ran += 1,
            Ok(_) => {}
            Err(e) => panic!("{e}"),
        }
    }
    assert!(ran >= 5, "only {ran} seed diagrams ran 50 ticks");
}

/// SplitMix64, for the seeded random-bytes inputs.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn nasty_inputs() -> Vec<(String, String)> {
    let rlqr = std::fs::read_to_string(root().join("graphs/standalone/rlqr.ron")).unwrap();
    let mut v: Vec<(String, String)> = vec![
        ("empty".into(), String::new()),
        ("whitespace".into(), " \n\t\r\n   ".into()),
        (
            "only comments".into(),
            "// a comment\n/* block */\n// another\n".into(),
        ),
        (
            "unterminated block comment".into(),
            "/* never closed".into(),
        ),
        ("nested block comments".into(), "/* /* /* */ */".into()),
        ("Diagram(".into(), "Diagram(".into()),
        ("Diagram()".into(), "Diagram()".into()),
        ("Diagram".into(), "Diagram".into()),
        ("unit".into(), "()".into()),
        ("number".into(), "1e308".into()),
        ("string".into(), "\"Diagram\"".into()),
        ("list".into(), "[]".into()),
        ("map".into(), "{}".into()),
        (
            "BOM".into(),
            "\u{feff}Diagram(name: \"x\", period: 0.01, blocks: {}, wires: [])".into(),
        ),
        ("NUL".into(), "\0\0\0\0".into()),
        (
            "minimal empty diagram".into(),
            "Diagram(name: \"x\", period: 0.01, blocks: {}, wires: [])".into(),
        ),
        (
            "period NaN".into(),
            "Diagram(name: \"x\", period: NaN, blocks: {}, wires: [])".into(),
        ),
        (
            "period inf".into(),
            "Diagram(name: \"x\", period: inf, blocks: {}, wires: [])".into(),
        ),
        (
            "period tiny".into(),
            "Diagram(name: \"x\", period: 1e-320, blocks: {}, wires: [])".into(),
        ),
        (
            "period huge".into(),
            "Diagram(name: \"x\", period: 1e308, blocks: {\"g\": Constant(value: 1.0)}, wires: [])"
                .into(),
        ),
        (
            "10 000 nested parentheses".into(),
            format!("{}{}", "(".repeat(10_000), ")".repeat(10_000)),
        ),
        ("10 000 open parentheses".into(), "(".repeat(10_000)),
        (
            "10 000 nested brackets".into(),
            format!("{}{}", "[".repeat(10_000), "]".repeat(10_000)),
        ),
        (
            "10 000 nested braces".into(),
            format!("{}{}", "{".repeat(10_000), "}".repeat(10_000)),
        ),
        (
            "10 000 nested Some".into(),
            format!("{}1{}", "Some(".repeat(10_000), ")".repeat(10_000)),
        ),
        (
            "deep nesting in a param".into(),
            rlqr.replace(
                "radius: 0.3",
                &format!("radius: {}0.3{}", "[".repeat(10_000), "]".repeat(10_000)),
            ),
        ),
        (
            "1 MB string literal".into(),
            format!(
                "Diagram(name: \"{}\", period: 0.01, blocks: {{}}, wires: [])",
                "x".repeat(1 << 20)
            ),
        ),
        (
            "1 MB unterminated string".into(),
            format!("\"{}", "é".repeat(1 << 19)),
        ),
        (
            "1 MB block id".into(),
            rlqr.replace("\"traj\"", &format!("\"{}\"", "t".repeat(1 << 20))),
        ),
        (
            "1 MB of commas".into(),
            format!("Diagram({}", ",".repeat(1 << 20)),
        ),
        (
            "huge selection".into(),
            rlqr.replace(
                "\"drone.pose\", \"err.q\"",
                "\"drone.pose[0..18446744073709551615]\", \"err.q\"",
            ),
        ),
        (
            "Io size huge".into(),
            rlqr.replace("\"cmd\": 4", "\"cmd\": 18446744073709551615"),
        ),
        (
            "Io size 2^40".into(),
            rlqr.replace("\"cmd\": 4", "\"cmd\": 1099511627776"),
        ),
        (
            "Io size zero".into(),
            rlqr.replace("\"pose\": 4", "\"pose\": 0"),
        ),
        (
            "every huge".into(),
            rlqr.replace(
                "\"err\": ErrorState()",
                "\"err\": ErrorState(every: 18446744073709551615)",
            ),
        ),
        // Each of these once reached an allocation of gigabytes (the process was killed, no message).
        (
            "Product count 1e9".into(),
            "Diagram(name: \"x\", period: 0.01, blocks: {\"p\": Product(count: 1000000000)}, wires: [])".into(),
        ),
        (
            "Concat sizes huge".into(),
            "Diagram(name: \"x\", period: 0.01, blocks: {\"c\": Concat(sizes: [4294967296, 4294967296])}, wires: [])".into(),
        ),
        (
            "Io matrix huge".into(),
            rlqr.replace("\"cmd\": 4", "\"cmd\": [4294967296, 4294967296]"),
        ),
        (
            "subsystem /dev/zero".into(),
            "Diagram(name: \"x\", period: 0.01, blocks: {\"s\": Subsystem(file: \"/dev/zero\")}, wires: [])".into(),
        ),
        (
            "model /dev/zero".into(),
            "Diagram(name: \"x\", period: 0.01, blocks: {\"n\": Onnx(model: \"/dev/zero\", inputs: 2, outputs: 2)}, wires: [])".into(),
        ),
        (
            "const self reference".into(),
            rlqr.replace("radius: 0.3", "radius: \"$r\"")
                .replace("period: 0.01,", "period: 0.01, consts: { \"r\": \"$r\" },"),
        ),
    ];
    // Random bytes from fixed seeds, short and long, and random printable RON-ish soup.
    for seed in 0..8u64 {
        let mut s = seed;
        let len = 16 << (seed * 2);
        let bytes: Vec<u8> = (0..len).map(|_| splitmix(&mut s) as u8).collect();
        v.push((
            format!("random bytes, seed {seed}, {len} B"),
            String::from_utf8_lossy(&bytes).into_owned(),
        ));
        let alphabet = b"Diagram(){}[]:,\"$.0123456789e-+ abcxyz_\n/*";
        let soup: String = (0..4096)
            .map(|_| alphabet[(splitmix(&mut s) % alphabet.len() as u64) as usize] as char)
            .collect();
        v.push((format!("RON soup, seed {seed}"), soup));
    }
    v
}

#[test]
fn nasty_inputs_never_panic() {
    let path = root().join("graphs/standalone/nasty.ron");
    let mut failures = Vec::new();
    for (name, text) in nasty_inputs() {
        if let Err(e) = robust(&path, &text) {
            failures.push(format!(
                "[{name}] {}",
                e.chars().take(3000).collect::<String>()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} nasty inputs failed:\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}

/// Crash inputs found by `cargo fuzz run loader`, kept as regression tests (lossy UTF-8, path `fuzz.ron`, as the
/// fuzz target loads them).
#[test]
fn fuzz_regressions_never_panic() {
    let dir = root().join("tests/fixtures/fuzz-regressions");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("the regression folder {} is missing: {e}", dir.display()))
        .map(|e| e.expect("readable entry").path())
        .collect();
    files.retain(|p| p.is_file() && p.file_name().is_none_or(|n| n != "README.md"));
    files.sort();
    let mut failures = Vec::new();
    for f in &files {
        let bytes = std::fs::read(f).expect("readable regression input");
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = robust(Path::new("fuzz.ron"), &text) {
            failures.push(format!(
                "[{}] {}",
                f.display(),
                e.chars().take(3000).collect::<String>()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} fuzz regressions failed:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n\n")
    );
}

/// Diagrams that once crashed `ctrlgraph run` (not the loader): a `period` of 1e-320 made `ticks` usize::MAX and
/// `Vec::with_capacity` panicked. The loader now refuses periods outside 1 µs–1 h; this keeps the run path honest.
#[test]
fn run_crashes_never_panic() {
    let dir = root().join("tests/fixtures/fuzz-regressions/run-crashes");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("the regression folder {} is missing: {e}", dir.display()))
        .map(|e| e.expect("readable entry").path())
        .collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "ron"));
    files.sort();
    assert!(!files.is_empty(), "no reproducer in {}", dir.display());
    let out = std::env::temp_dir().join("ctrlgraph-mutation-run-crashes");
    let mut failures = Vec::new();
    for f in &files {
        let opts = ctrlgraph::run::RunOptions {
            file: f.clone(),
            scenario: None,
            seed: 0,
            runs: 1,
            duration: None,
            sets: vec![],
            out: Some(out.clone()),
            record: false,
            probes: vec![],
            changes: None,
        };
        // Each reproducer is a period outside the accepted range: the run must refuse it as `bad-period`, not
        // panic and not run.
        match no_panic(|| ctrlgraph::run::run(&opts)) {
            Err(p) => failures.push(format!("[{}] panicked: {p}", f.display())),
            Ok(Err(ctrlgraph::run::RunError::Load(d)))
                if d.0.iter().any(|x| x.code.as_str() == "bad-period") => {}
            Ok(Err(e)) => failures.push(format!(
                "[{}] failed, but not with bad-period: {e}",
                f.display()
            )),
            Ok(Ok(_)) => failures.push(format!(
                "[{}] ran, but its period must be refused",
                f.display()
            )),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The extreme periods and `every` of the nasty inputs, and the diagrams in `hangs/` (which once never finished a
/// tick), are refused at load with their own code, not merely "not a panic".
#[test]
fn extreme_periods_and_every_are_refused_with_their_codes() {
    let rlqr = std::fs::read_to_string(root().join("graphs/standalone/rlqr.ron")).unwrap();
    let named: Vec<(String, String)> = nasty_inputs();
    let want = [
        ("period NaN", "bad-period"),
        ("period inf", "bad-period"),
        ("period tiny", "bad-period"),
        ("period huge", "bad-period"),
        ("every huge", "bad-every"),
    ];
    let path = root().join("graphs/standalone/nasty.ron");
    for (name, code) in want {
        let text = &named
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no nasty input `{name}`"))
            .1;
        let errs = ctrlgraph_core::flatten::load_str(&path, text, &Default::default())
            .map(|_| vec![])
            .unwrap_or_else(|d| d);
        assert!(
            errs.iter().any(|d| d.code.as_str() == code),
            "[{name}] expected `{code}`, got {:?}",
            errs.iter().map(|d| d.code.as_str()).collect::<Vec<_>>()
        );
    }
    assert!(
        rlqr.contains("\"err\": ErrorState()"),
        "the `every huge` input edits rlqr.ron's `err` block"
    );
    let hangs = root().join("tests/fixtures/fuzz-regressions/hangs");
    let files: Vec<PathBuf> = std::fs::read_dir(&hangs)
        .unwrap_or_else(|e| panic!("the regression folder {} is missing: {e}", hangs.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    assert!(!files.is_empty(), "no diagram in {}", hangs.display());
    for f in files {
        let errs = ctrlgraph::load::load(&f, &[], 0)
            .err()
            .map(|d| d.0)
            .unwrap_or_default();
        assert!(
            errs.iter().any(|d| d.code.as_str() == "bad-period"),
            "{}: must be refused as bad-period, got {:?}",
            f.display(),
            errs.iter().map(|d| d.code.as_str()).collect::<Vec<_>>()
        );
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Files that are not diagrams, and the limits' messages.

/// A folder of its own under the system's temporary folder, removed by the caller.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cg-mutation-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A diagram whose part `p` is the file `file`, and `file:line:col` of that file's string in it.
fn parent_of(dir: &Path, file: &str) -> (PathBuf, String) {
    let text = format!(
        "Diagram(\n    name: \"parent\",\n    period: 0.01,\n    blocks: {{\n        \"c\": Constant(value: [1.0]),\n        \"p\": Subsystem(file: \"{file}\"),\n    }},\n)\n"
    );
    let path = dir.join("parent.ron");
    std::fs::write(&path, &text).unwrap();
    let (i, l) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.contains("Subsystem("))
        .unwrap();
    // The opening quote of the path (columns count from 1).
    let col = l.find("file: \"").unwrap() + "file: ".len() + 1;
    (path.clone(), format!("{}:{}:{col}", path.display(), i + 1))
}

fn load_errors(path: &Path) -> Vec<Diagnostic> {
    match flatten::load(path, &Overrides::default()) {
        Ok(_) => panic!("{} must not load", path.display()),
        Err(e) => e,
    }
}

/// A part's `file` that names a binary, a file of other bytes than UTF-8, a text that is no RON (a system file such
/// as /etc/passwd) is an error at the parent's line naming the file, and nothing of the file is shown.
#[test]
fn a_part_that_is_not_a_diagram_is_named_and_not_shown() {
    let dir = scratch("not-ron");
    let secret = "SECRET-FIRST-LINE";
    let mut cases: Vec<(String, Vec<u8>, &str)> = vec![
        (
            "binary.ron".into(),
            [secret.as_bytes(), b"\0\0\x01\x02ELF\n"].concat(),
            "NUL bytes",
        ),
        (
            "latin1.ron".into(),
            [secret.as_bytes(), b" caf\xe9\n"].concat(),
            "not UTF-8 text",
        ),
        (
            "passwd.ron".into(),
            format!("{secret}:x:0:0:root:/root:/bin/bash\n").into_bytes(),
            "not a RON diagram",
        ),
    ];
    for (name, bytes, _) in &cases {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    // The system's own file, where there is one: its first line is not shown either.
    let passwd = std::fs::read_to_string("/etc/passwd").ok();
    if passwd.is_some() {
        cases.push(("/etc/passwd".into(), vec![], "not a RON diagram"));
    }
    for (name, _, why) in &cases {
        let (parent, at) = parent_of(&dir, name);
        let errs = load_errors(&parent);
        assert_eq!(errs.len(), 1, "[{name}] {errs:?}");
        let e = &errs[0];
        let shown = e.render(false);
        assert_eq!(e.code.as_str(), "subsystem-file", "[{name}] {shown}");
        assert!(shown.contains(&at), "[{name}] points at {at}: {shown}");
        assert!(
            shown.contains(name.as_str()),
            "[{name}] names the file: {shown}"
        );
        assert!(shown.contains(why), "[{name}] says why ({why}): {shown}");
        assert!(!shown.contains(secret), "[{name}] shows the file: {shown}");
        if let (Some(p), "/etc/passwd") = (&passwd, name.as_str()) {
            let first = p.lines().next().unwrap_or_default();
            assert!(first.is_empty() || !shown.contains(first), "{shown}");
        }
    }
    // The same file given as the diagram itself: named, not shown.
    let errs = load_errors(&dir.join("passwd.ron"));
    let shown = errs[0].render(false);
    assert_eq!(errs[0].code.as_str(), "syntax", "{shown}");
    assert!(
        shown.contains("passwd.ron` is not a RON diagram"),
        "{shown}"
    );
    assert!(!shown.contains(secret), "{shown}");
    // A part that is a diagram with a mistake still shows its own line, control characters as `?`.
    std::fs::write(
        dir.join("typo.ron"),
        "Diagram(\n    name: \"p\" // \u{1b}[2J\n    period: 0.01,\n    blocks: {},\n)\n",
    )
    .unwrap();
    let (parent, _) = parent_of(&dir, "typo.ron");
    let shown = load_errors(&parent)[0].render(false);
    assert!(shown.contains("typo.ron:3:5"), "{shown}");
    assert!(shown.contains("name: \"p\" // ?[2J"), "{shown}");
    assert!(shown.contains("period: 0.01,"), "{shown}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `every` beyond its limit, alone or multiplied by the parts around it, is refused with a message that states the
/// limit and why; three nested parts of the largest `every` do not overflow.
#[test]
fn every_beyond_its_limit_states_the_limit() {
    let dir = scratch("every");
    let limit = 999_999_999u64;
    let diagram = |name: &str, block: &str| {
        format!("Diagram(\n    name: \"{name}\",\n    period: 0.01,\n    blocks: {{\n        {block},\n    }},\n)\n")
    };
    let one = dir.join("one.ron");
    std::fs::write(
        &one,
        diagram("one", "\"c\": Constant(value: [1.0], every: 1000000000)"),
    )
    .unwrap();
    let errs = load_errors(&one);
    let m = &errs[0].message;
    assert_eq!(errs[0].code.as_str(), "bad-every", "{m}");
    assert!(m.contains("got `1000000000` ("), "{m}");
    assert!(m.contains(&format!("the largest is {limit}")), "{m}");
    assert!(m.contains("a run has at most 10⁹ ticks"), "{m}");
    // The same from the command line.
    let sets = Overrides::parse(&["c.every=1000000000".to_string()]).unwrap();
    let errs = flatten::load(&one, &sets).err().unwrap();
    let set = errs
        .iter()
        .find(|e| e.message.starts_with("`--set c.every"))
        .unwrap();
    assert_eq!(set.code.as_str(), "bad-every", "{set}");
    assert!(
        set.message.contains(&format!("the largest is {limit}")),
        "{set}"
    );
    // The largest `every` is accepted on its own.
    let ok = dir.join("ok.ron");
    std::fs::write(
        &ok,
        diagram(
            "ok",
            &format!("\"c\": Constant(value: [1.0], every: {limit})"),
        ),
    )
    .unwrap();
    assert!(flatten::load(&ok, &Overrides::default()).is_ok());
    // inner: a block of the largest `every`; middle: a part of it, slowed down as much; outer: that part, again.
    let sub = |file: &str| format!("\"p\": Subsystem(file: \"{file}\", every: {limit})");
    std::fs::write(
        dir.join("inner.ron"),
        diagram(
            "inner",
            &format!("\"c\": Constant(value: [1.0], every: {limit})"),
        ),
    )
    .unwrap();
    std::fs::write(dir.join("middle.ron"), diagram("middle", &sub("inner.ron"))).unwrap();
    let outer = dir.join("outer.ron");
    std::fs::write(&outer, diagram("outer", &sub("middle.ron"))).unwrap();
    let errs = no_panic(|| load_errors(&outer)).unwrap_or_else(|p| panic!("{p}"));
    let product = u128::from(limit) * u128::from(limit);
    assert!(!errs.is_empty());
    for e in &errs {
        assert_eq!(e.code.as_str(), "bad-every", "{e}");
        assert!(
            e.message
                .contains(&format!("is every {product} base ticks")),
            "{e}"
        );
        assert!(
            e.message.contains(&format!("the largest is {limit}")),
            "{e}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Values nested deeper than the parser allows: the message states the limit (64), not the parser's advice to
/// change its options.
#[test]
fn nesting_beyond_the_limit_states_the_limit() {
    let deep = format!(
        "Diagram(name: \"x\", period: 0.01, blocks: {{ \"c\": Constant(value: {}1.0{}) }})",
        "[".repeat(100),
        "]".repeat(100)
    );
    let errs = flatten::load_str(&root().join("deep.ron"), &deep, &Overrides::default())
        .err()
        .unwrap();
    let m = &errs[0].message;
    assert_eq!(errs[0].code.as_str(), "syntax", "{m}");
    assert!(m.contains("nested more than 64 levels deep"), "{m}");
    assert!(!m.contains("recursion_limit"), "{m}");
}
