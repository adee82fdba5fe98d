//! A run's memory does not grow with its length (issue 13): the metrics of one run are accumulated as it goes and
//! the tick timing goes into a fixed histogram, so a run ten times longer has the same peak resident set. And
//! `--runs N`, which keeps one number per tick to average the runs (docs/model.md S9), refuses before running when
//! that would not fit in the machine's available memory.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cg-mem-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A `kB` line of /proc/PID/status (`VmHWM`, `VmRSS`), in KiB.
fn status_kib(pid: u32, key: &str) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// Runs `ctrlgraph ARGS` and returns its peak resident set (VmHWM, KiB), polled every 2 ms while it runs: the
/// high-water mark only rises, so the last reading misses at most the last 2 ms of the run.
fn peak_rss_kib(args: &[&str]) -> u64 {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(root())
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut peak = 0;
    let status = loop {
        if let Some(kib) = status_kib(child.id(), "VmHWM:") {
            peak = peak.max(kib);
        }
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "ctrlgraph {args:?} failed: {err}");
    assert!(peak > 0, "no VmHWM read for ctrlgraph {args:?}");
    peak
}

#[test]
fn a_runs_peak_memory_does_not_grow_with_its_duration() {
    if !Path::new("/proc/self/status").exists() {
        eprintln!("skipped: no /proc to read the resident set from");
        return;
    }
    let out = scratch("flat");
    let o = out.to_str().unwrap();
    // rlqr ticks at 100 Hz: 300 s and 3000 s are 3·10⁴ and 3·10⁵ ticks, a few seconds in the dev profile. Memory
    // kept per tick would show as 10× the difference: 8 bytes per tick is 2.1 MiB more for the long run.
    let d = 300.0;
    let run = |secs: f64| {
        let secs = secs.to_string();
        peak_rss_kib(&[
            "run",
            "graphs/standalone/rlqr.ron",
            "--duration",
            &secs,
            "--no-log",
            "--out",
            o,
        ])
    };
    let short = run(d);
    let long = run(10.0 * d);
    // The margin absorbs the allocator's and the kernel's noise (page-table pages, a grown stdio buffer), well
    // under one f64 per tick of the long run (2.3 MB).
    let margin = 1024 + short / 20;
    assert!(
        long <= short + margin,
        "peak RSS {short} KiB for {d} s but {long} KiB for {} s (+{} KiB, allowed +{margin} KiB): something is kept per tick",
        10.0 * d,
        long.saturating_sub(short)
    );
    std::fs::remove_dir_all(&out).ok();
}

/// MemAvailable of /proc/meminfo, bytes.
fn mem_available() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line["MemAvailable:".len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024)
}

#[test]
fn runs_that_would_not_fit_in_memory_are_refused_before_running() {
    let Some(avail) = mem_available() else {
        eprintln!("skipped: no /proc/meminfo");
        return;
    };
    // 10⁹ ticks (the longest run accepted) keep 8 GB per TrackingError when averaged over runs: enough metrics to
    // need more than this machine has.
    let n = (avail / 8_000_000_000 + 1) as usize;
    let metrics: Vec<String> = (0..n)
        .map(|i| format!(r#"TrackingError(actual: "a.y", reference: "b.y", prefix: "m{i}_")"#))
        .collect();
    let dir = scratch("runs");
    let f = dir.join("big.ron");
    std::fs::write(
        &f,
        format!(
            r#"Diagram(name: "big", period: 0.001,
                blocks: {{ "a": Constant(value: [1.0, 2.0]), "b": Constant(value: [1.5, 2.0]) }},
                wires: [], metrics: [{}])"#,
            metrics.join(", ")
        ),
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args([
            "run",
            f.to_str().unwrap(),
            "--runs",
            "2",
            "--duration",
            "1e6",
            "--no-log",
            "--out",
            dir.join("out").to_str().unwrap(),
        ])
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Refused up front: it must not start ticking (10⁹ ticks would take many minutes).
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            child.kill().ok();
            child.wait().ok();
            panic!(
                "`--runs 2` over 1e9 ticks with {n} TrackingError metrics was not refused up front"
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "{err}");
    let need = n as f64 * 1e9 * 8.0;
    assert!(err.contains("--runs 2"), "{err}");
    assert!(err.contains("MemAvailable"), "{err}");
    assert!(
        err.contains(&format!("{:.1} GB", need / 1e9)),
        "the estimate ({:.1} GB) is named: {err}",
        need / 1e9
    );
    assert!(err.contains("--duration"), "says what to do: {err}");
    std::fs::remove_dir_all(&dir).ok();
}
