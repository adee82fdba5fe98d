//! Hostile inputs of the third hardening probe (issue 33), through the real binary: each must give an error that
//! names the file, flag or path and says what to do, never a panic, an abort on allocation or a write through a
//! planted link. The binary runs under a 4 GiB address-space limit (`ulimit -v`), so that a regression that
//! allocates without bound fails the test at once instead of exhausting the machine.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh, empty folder for one test.
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cg-hard-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `ctrlgraph ARGS` from the repository root, at most `kib` KiB of address space: (exit code, stdout, stderr).
fn ctrlgraph_within(kib: u64, args: &[&str]) -> (i32, String, String) {
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kib}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn ctrlgraph(args: &[&str]) -> (i32, String, String) {
    ctrlgraph_within(4 << 20, args)
}

/// Holds `dir`'s output lock as a running ctrlgraph process does, naming pid 4242.
fn hold_lock(dir: &Path) -> std::fs::File {
    std::fs::create_dir_all(dir).unwrap();
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.join(".ctrlgraph.lock"))
        .unwrap();
    lock.try_lock().unwrap();
    std::fs::write(dir.join(".ctrlgraph.lock"), "pid 4242").unwrap();
    lock
}

/// A sweep file of one job (pid, nominal, seed 0) in `dir`.
fn one_job_sweep(dir: &Path) -> PathBuf {
    let file = dir.join("sweep.ron");
    std::fs::write(
        &file,
        format!(
            r#"Sweep(
    name: "one_job",
    diagram: "{}",
    scenarios: ["nominal"],
    seeds: 1,
    grid: {{ "traj.radius": [0.3] }},
)"#,
            root().join("graphs/standalone/pid.ron").display()
        ),
    )
    .unwrap();
    file
}

/// Item 2: `ln -s precious.txt OUT/.ctrlgraph.lock` must not let a run truncate precious.txt.
#[test]
fn a_lock_file_planted_as_a_link_is_refused_and_its_target_kept() {
    let d = scratch("lock-link");
    let precious = d.join("precious.txt");
    std::fs::write(&precious, "keep me\n").unwrap();
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink(&precious, out.join(".ctrlgraph.lock")).unwrap();
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--duration",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read_to_string(&precious).unwrap(),
        "keep me\n",
        "the link's target was written: {err}"
    );
    assert_eq!(c, 1, "{err}");
    assert!(err.contains(".ctrlgraph.lock is a symbolic link"), "{err}");
    assert!(err.contains("hint: remove it"), "{err}");
    assert!(!out.join("log.csv").exists(), "nothing run");
    std::fs::remove_dir_all(&d).ok();
}

/// Item 10: a sweep or a merge into a folder another process writes fails at once; `merge --out` naming one of
/// its inputs is refused before anything is written.
#[test]
fn sweep_and_merge_take_the_output_lock_and_merge_refuses_an_input_as_out() {
    let d = scratch("sweep-lock");
    let file = one_job_sweep(&d);
    let f = file.to_str().unwrap();
    let shard = d.join("shard");
    let held = hold_lock(&shard);
    let (c, _, err) = ctrlgraph(&["sweep", f, "--out", shard.to_str().unwrap()]);
    assert_eq!(c, 1, "a sweep into a busy folder: {err}");
    assert!(
        err.contains("is in use by another ctrlgraph process (pid 4242)"),
        "{err}"
    );
    assert!(!shard.join("results.csv").exists());
    drop(held);
    let (c, _, err) = ctrlgraph(&["sweep", f, "--out", shard.to_str().unwrap()]);
    assert_eq!(c, 0, "free again: {err}");
    let merged = d.join("merged");
    let held = hold_lock(&merged);
    let (c, _, err) = ctrlgraph(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        shard.to_str().unwrap(),
    ]);
    assert_eq!(c, 1, "a merge into a busy folder: {err}");
    assert!(
        err.contains("is in use by another ctrlgraph process (pid 4242)"),
        "{err}"
    );
    assert!(!merged.join("results.csv").exists());
    drop(held);
    let before = std::fs::read(shard.join("results.csv")).unwrap();
    // The same folder spelt another way (`shard/.`) is still the input.
    let (c, _, err) = ctrlgraph(&[
        "merge",
        "--out",
        shard.join(".").to_str().unwrap(),
        shard.to_str().unwrap(),
    ]);
    assert_eq!(c, 1, "merge --out an input: {err}");
    assert!(err.contains("is also one of the shards merged"), "{err}");
    assert!(err.contains("give `--out` a folder of its own"), "{err}");
    assert_eq!(std::fs::read(shard.join("results.csv")).unwrap(), before);
    std::fs::remove_dir_all(&d).ok();
}

/// Item 7: the live view has no authentication, so it serves loopback addresses only.
#[test]
fn live_view_refuses_an_address_other_machines_reach() {
    for addr in ["0.0.0.0:0", "[::]:0", "192.0.2.1:8765"] {
        let out = scratch("live-any");
        let (c, _, err) = ctrlgraph(&[
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            "simflight",
            "--realtime",
            "--duration",
            "0.5",
            "--live",
            addr,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(c, 1, "--live {addr}: {err}");
        assert!(
            err.contains(&format!("--live {addr}: not a loopback address")),
            "{err}"
        );
        assert!(err.contains("no authentication"), "{err}");
        assert!(err.contains("127.0.0.1"), "{err}");
        assert!(!out.join("log.csv").exists(), "--live {addr}: it flew");
        std::fs::remove_dir_all(&out).ok();
    }
}

/// Item 14: `bench` keeps every tick's time; a tick count it cannot keep is refused before anything runs.
#[test]
fn bench_refuses_more_ticks_than_it_can_keep() {
    for ticks in ["18446744073709551615", "1000000000"] {
        let (c, _, err) = ctrlgraph(&["bench", "graphs/standalone/rlqr.ron", "--ticks", ticks]);
        assert_eq!(c, 2, "--ticks {ticks}: {err}");
        assert!(err.contains(&format!("--ticks {ticks}")), "{err}");
        assert!(err.contains("at most 10000000 timed ticks"), "{err}");
        assert!(err.contains("hint: lower --ticks or --repeats"), "{err}");
    }
}

/// Item 17: a thread count far beyond any machine's cores is refused up front, not after 46 s of EAGAIN.
#[test]
fn sweep_refuses_more_threads_than_the_limit() {
    let d = scratch("threads");
    let file = one_job_sweep(&d);
    let out = d.join("out");
    let (c, _, err) = ctrlgraph(&[
        "sweep",
        file.to_str().unwrap(),
        "--threads",
        "20000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("--threads 20000"), "{err}");
    assert!(err.contains("at most 1024"), "{err}");
    assert!(!out.join("results.csv").exists());
    std::fs::remove_dir_all(&d).ok();
}

/// Item 15: `merge` trusts neither a shard's job count nor its rows.
#[test]
fn merge_refuses_an_absurd_job_count_and_malformed_rows() {
    let d = scratch("merge-rows");
    let file = one_job_sweep(&d);
    let shard = d.join("shard");
    let (c, _, err) = ctrlgraph(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        shard.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let meta = std::fs::read_to_string(shard.join("sweep.json")).unwrap();
    let results = std::fs::read_to_string(shard.join("results.csv")).unwrap();
    let merged = d.join("merged");
    let merge = || {
        ctrlgraph(&[
            "merge",
            "--out",
            merged.to_str().unwrap(),
            shard.to_str().unwrap(),
        ])
    };
    assert!(meta.contains("\"jobs\": 1,"), "{meta}");
    std::fs::write(
        shard.join("sweep.json"),
        meta.replace("\"jobs\": 1,", "\"jobs\": 1000000000000000,"),
    )
    .unwrap();
    let (c, _, err) = merge();
    assert_eq!(c, 1, "{err}");
    assert!(
        err.contains(
            "sweep.json: claims 1000000000000000 jobs, more than a sweep may have (1000000)"
        ),
        "{err}"
    );
    std::fs::write(shard.join("sweep.json"), &meta).unwrap();
    let (header, row) = results.split_once('\n').unwrap();
    let row = row.trim_end();
    assert!(row.starts_with("0,"), "{row}");
    let shown = shard.join("results.csv");
    for (bad, says) in [
        (
            format!("+{row}"),
            "the job index `+0` is not a plain number".to_string(),
        ),
        (
            format!("0{row}"),
            "the job index `00` is not a plain number".to_string(),
        ),
        (
            format!("{row},9"),
            format!(
                "{} fields, the header has {}",
                row.split(',').count() + 1,
                header.split(',').count()
            ),
        ),
    ] {
        std::fs::write(&shown, format!("{header}\n{bad}\n")).unwrap();
        let (c, _, err) = merge();
        assert_eq!(c, 1, "`{bad}` was merged: {err}");
        assert!(err.contains(&format!("{}:2: ", shown.display())), "{err}");
        assert!(err.contains(&says), "{err}");
        assert!(!merged.join("results.csv").exists(), "nothing merged");
    }
    std::fs::write(&shown, &results).unwrap();
    let (c, _, err) = merge();
    assert_eq!(c, 0, "the untouched shard merges: {err}");
    std::fs::remove_dir_all(&d).ok();
}

/// Item 16: `nn info` on a 1 GiB file of zeros fails on its first bytes without reading the rest (the binary runs
/// under 512 MiB of address space here, which reading the file whole does not fit).
#[test]
fn nn_info_checks_the_header_before_reading_the_file() {
    let d = scratch("nn-sparse");
    let big = d.join("big.onnx");
    std::fs::File::create(&big)
        .unwrap()
        .set_len((1 << 30) - 1)
        .unwrap();
    let (c, out, err) = ctrlgraph_within(512 << 10, &["nn", "info", big.to_str().unwrap()]);
    assert_eq!(c, 1, "{out}{err}");
    assert!(
        err.contains(&format!("{} is not an ONNX model", big.display())),
        "{err}"
    );
    assert!(err.contains("begins with byte 0x00"), "{err}");
    std::fs::remove_dir_all(&d).ok();
}

/// Item 11: a `TimeSeries` over a system file that is no table (here a stand-in for the password-hash file) names
/// the file and shows none of it, with and without `columns`.
#[test]
fn a_time_series_file_that_is_no_table_is_named_not_shown() {
    let d = scratch("ts-shadow");
    let shadow = d.join("shadow");
    std::fs::write(
        &shadow,
        "root:$6$saltsalt$SECRETHASH:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\nbin:*:19000:0:99999:7:::\n",
    )
    .unwrap();
    for columns in ["", ", columns: [\"x\"]"] {
        let diagram = d.join("ts.ron");
        std::fs::write(
            &diagram,
            format!(
                "Diagram(name: \"ts\", period: 0.01, blocks: {{ \"ts\": TimeSeries(file: \"{}\"{columns}) }})",
                shadow.display()
            ),
        )
        .unwrap();
        let (c, _, err) = ctrlgraph(&["validate", diagram.to_str().unwrap()]);
        assert_eq!(c, 1, "{err}");
        assert!(
            err.contains(&format!("{} is not a CSV table", shadow.display())),
            "{err}"
        );
        for secret in ["SECRETHASH", "$6$", "daemon", ":99999:"] {
            assert!(!err.contains(secret), "`{secret}` shown: {err}");
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

/// Item 9: a simulated flight honours `--no-log` (summary.json, no log file), and a real flight refuses it.
#[test]
fn flights_honour_no_log_and_real_flights_refuse_it() {
    let d = scratch("nolog");
    let out = d.join("sim");
    let (code, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        "simflight",
        "--duration",
        "5",
        "--no-log",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("summary.json").is_file(), "{err}");
    assert!(!out.join("log.csv").exists(), "--no-log wrote log.csv");
    assert!(!out.join("log.mcap").exists());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["control_ticks"].as_u64(), Some(500), "{s}");
    assert!(
        s["metrics"]["mae_m"].as_f64().is_some_and(f64::is_finite),
        "{s}"
    );
    for io in ["ros1", "ros2"] {
        let (code, _, err) =
            ctrlgraph(&["run", "graphs/standalone/rlqr.ron", "--io", io, "--no-log"]);
        assert_eq!(code, 2, "--io {io} --no-log: {err}");
        assert!(err.contains("a real flight always writes its log"), "{err}");
    }
}

/// Item 9: SIGTERM (or SIGINT) ends a virtual-clock simulated flight as it ends a real one: landing, exit 130,
/// summary.json written, every row of log.csv whole.
#[test]
fn sigterm_ends_a_virtual_clock_flight_with_its_summary_and_whole_rows() {
    let d = scratch("sigterm");
    let out = d.join("long");
    // Long enough (10⁶ ticks) to be running when the signal comes.
    let child = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args([
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            "simflight",
            "--duration",
            "10000",
        ])
        .args(["--out", out.to_str().unwrap()])
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let log = out.join("log.csv");
    let t0 = std::time::Instant::now();
    while std::fs::metadata(&log).map_or(0, |m| m.len()) < 100_000 {
        assert!(t0.elapsed().as_secs() < 60, "the flight wrote no log");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted: zero command sent, landing requested"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let ticks = s["control_ticks"].as_u64().unwrap();
    assert!(ticks > 0 && ticks < 1_000_000, "{ticks} control ticks");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.ends_with('\n'), "the last row is torn");
    let mut lines = text.lines();
    let width = lines.next().unwrap().split(',').count();
    let rows: Vec<&str> = lines.collect();
    assert!(
        rows.iter().all(|r| r.split(',').count() == width),
        "a row of another width"
    );
    assert_eq!(Some(rows.len() as u64), s["log_rows_written"].as_u64());
    // The flight ended in the landing state (4 in the state column), as a real one does.
    let state = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "state")
        .unwrap();
    assert_eq!(
        rows.last().unwrap().split(',').nth(state),
        Some("4"),
        "{}",
        rows.last().unwrap()
    );
}
