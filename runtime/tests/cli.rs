//! The command line as a user meets it: exit codes, the one-line result, files written, messages on stderr.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn ctrlgraph(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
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

#[test]
fn validate_exit_codes() {
    let (c, out, _) = ctrlgraph(&[
        "validate",
        "graphs/standalone/rlqr.ron",
        "graphs/examples/mass_spring_pid.ron",
    ]);
    assert_eq!(c, 0);
    assert!(out.contains("graphs/standalone/rlqr.ron: ok"));
    let bad = std::env::temp_dir().join(format!("cg-bad-{}.ron", std::process::id()));
    std::fs::write(
        &bad,
        "Diagram(name: \"x\", period: 0.01, blocks: { \"a\": Gian(k: 1.0) })",
    )
    .unwrap();
    let (c, _, err) = ctrlgraph(&["validate", bad.to_str().unwrap()]);
    assert_eq!(c, 1);
    assert!(err.contains("unknown block kind `Gian`"), "{err}");
    assert!(err.contains("did you mean `Gain`?"), "{err}");
    assert!(err.contains(":1:49"), "line:col of the kind shown: {err}");
    let (c, _, _) = ctrlgraph(&["validate"]);
    assert_eq!(c, 2, "usage error");
    let (c, _, err) = ctrlgraph(&["validate", "no/such/file.ron"]);
    assert_eq!(c, 1);
    assert!(
        err.contains("cannot read diagram `no/such/file.ron`"),
        "{err}"
    );
}

#[test]
fn run_writes_log_and_summary() {
    let out = std::env::temp_dir().join(format!("cg-run-{}", std::process::id()));
    let (c, stdout, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--scenario",
        "gusts",
        "--duration",
        "5",
        "--set",
        "traj.radius=0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(
        stdout.contains("rlqr [gusts, seed 0]: 500 ticks"),
        "{stdout}"
    );
    assert!(stdout.contains("MAE"), "{stdout}");
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header = log.lines().next().unwrap();
    assert!(
        header.starts_with("t,drone.pose[0],drone.pose[1],drone.pose[2],drone.pose[3],traj.qd[0]"),
        "{header}"
    );
    assert_eq!(log.lines().count(), 501);
    // The reference starts on the circle of the overridden radius.
    let row1: Vec<f64> = log
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(row1[5], 0.5);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ticks"], 500);
    assert_eq!(s["seed"], 0);
    assert_eq!(s["scenario"], "gusts");
    assert_eq!(s["diagram_sha256"].as_str().unwrap().len(), 64);
    assert!(s["wall_s"].as_f64().unwrap() > 0.0);
    assert!(s["metrics"]["mae_m"].as_f64().unwrap() > 0.0);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn run_reports_bad_set_and_scenario() {
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--set",
        "ctlr.mu=1",
        "--no-log",
    ]);
    assert_eq!(c, 1);
    assert!(
        err.contains("no block `ctlr`") && err.contains("did you mean `ctrl.mu`?"),
        "{err}"
    );
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--scenario",
        "gust",
        "--no-log",
    ]);
    assert_eq!(c, 1);
    assert!(err.contains("did you mean `gusts`?"), "{err}");
}

#[test]
fn blocks_and_dot() {
    let (c, md, _) = ctrlgraph(&["blocks", "--markdown"]);
    assert_eq!(c, 0);
    let doc = std::fs::read_to_string(root().join("docs/blocks.md")).unwrap();
    assert!(
        doc == md,
        "docs/blocks.md is stale: run `cargo run --release -- blocks --markdown > docs/blocks.md`"
    );
    let (c, dot, _) = ctrlgraph(&["dot", "graphs/standalone/rlqr.ron"]);
    assert_eq!(c, 0);
    assert!(dot.starts_with("digraph \"rlqr\""));
    assert!(dot.contains("\"ctrl\" -> \"map\""));
}

#[test]
fn non_finite_signal_stops_the_run_naming_the_signal_and_keeps_the_log() {
    let dir = scratch("nan");
    let f = dir.join("unstable.ron");
    // x⁺ = 2x from x0 = 1 overflows to +inf after 1024 ticks.
    std::fs::write(
        &f,
        r#"Diagram(name: "unstable", period: 0.01,
            blocks: { "g": DiscreteStateSpace(a: [[2.0]], b: [[0.0]], c: [[1.0]], x0: [1.0]), "zero": Constant(value: 0.0) },
            wires: [("zero.y", "g.u")], probes: ["g.y"])"#,
    )
    .unwrap();
    let out = dir.join("out");
    let (c, _, err) = ctrlgraph(&[
        "run",
        f.to_str().unwrap(),
        "--duration",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 1);
    assert!(
        err.contains("signal `g.y[0]` became inf at tick 1024"),
        "{err}"
    );
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(
        log.lines().count(),
        1 + 1025,
        "rows up to and including the bad tick"
    );
    assert!(log.lines().last().unwrap().ends_with(",inf"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["error"].as_str().unwrap().contains("g.y[0]"));
    // The ticks that ran (the bad one included, as in the log), not the 2000 asked for.
    assert_eq!(s["ticks"], 1025, "{s}");
    assert_eq!(s["duration_s"], 10.25, "{s}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_solver_fault_stops_the_run_and_keeps_the_log_up_to_the_last_good_tick() {
    let dir = scratch("nan-deriv");
    let f = dir.join("nan_deriv.ron");
    // ẋ = sqrt(0.0137 − t) is NaN at the first RK4 stage past 0.0137 s (t = 0.014, inside tick 1).
    std::fs::write(
        &f,
        r#"Diagram(name: "nan_deriv", period: 0.01,
            blocks: { "e": Expr(outputs: {"y": "sqrt(0.0137 - t)"}), "i": Integrator() },
            wires: [("e.y", "i.u")], probes: ["i.y"])"#,
    )
    .unwrap();
    let out = dir.join("out");
    let (c, _, err) = ctrlgraph(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(c, 1);
    assert!(
        err.contains("error[non-finite]: the derivative of continuous state `i.x[0]` became NaN at t = 0.014000 s"),
        "{err}"
    );
    // Ticks 0 and 1 (t = 0, 0.01) were output from states the solver reached; tick 2's state never got there.
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let t: Vec<&str> = log
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(t, ["0", "0.01"], "{log}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ticks"], 2, "{s}");
    assert!(s["error"].as_str().unwrap().contains("i.x[0]"), "{s}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn io_block_the_world_cannot_serve_is_an_error() {
    let dir = scratch("io");
    let f = dir.join("io.ron");
    std::fs::write(
        &f,
        r#"Diagram(name: "io", period: 0.01,
            blocks: { "drone": Io(inputs: { "cmd": 4 }, outputs: { "pose": 4, "battery": 1 }), "z": Constant(value: [0, 0, 0, 0]) },
            wires: [("z.y", "drone.cmd")])"#,
    )
    .unwrap();
    let (c, _, err) = ctrlgraph(&[
        "run",
        f.to_str().unwrap(),
        "--no-log",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(c, 1);
    assert!(
        err.contains("declares output `battery`, which the simulated Bebop does not provide"),
        "{err}"
    );
    assert!(
        err.contains("provides outputs pose [4], vel [4], force [4]"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_prints_median_and_p99() {
    let (code, out, err) = ctrlgraph(&[
        "bench",
        "graphs/standalone/pid.ron",
        "--ticks",
        "200",
        "--repeats",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("200 ticks × 3 runs"), "{out}");
    for label in ["tick:    median ", "diagram: median ", "episode: median "] {
        assert!(out.contains(label), "`{label}` in {out}");
    }
    // The numbers themselves, read from the JSON form of the same run (text would lose whole numbers such as 1.000).
    let (code, js, err) = ctrlgraph(&[
        "bench",
        "graphs/standalone/pid.ron",
        "--ticks",
        "200",
        "--repeats",
        "3",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(js.trim()).expect("one JSON object");
    let n = |a: &str, b: &str| {
        v[a][b]
            .as_f64()
            .unwrap_or_else(|| panic!("{a}.{b} in {js}"))
    };
    let (tick, tick99) = (n("tick_us", "median"), n("tick_us", "p99"));
    let (diag, diag99) = (n("diagram_us", "median"), n("diagram_us", "p99"));
    let (ep, ep_min) = (
        n("episode_us_per_tick", "median"),
        n("episode_us_per_tick", "min"),
    );
    assert!(
        [tick, tick99, diag, diag99, ep, ep_min]
            .iter()
            .all(|&x| x > 0.0),
        "{js}"
    );
    assert!(tick <= tick99 && diag <= diag99, "median ≤ p99: {js}");
    assert!(ep_min <= ep, "episode min ≤ median: {js}");
    assert!(
        diag <= tick,
        "the diagram's part cannot exceed the whole tick: {js}"
    );
    assert_eq!(v["world"], true, "pid.ron flies the simulated Bebop: {js}");
    // The JSON form carries the same quantities, for scripts.
    let (code, out, err) = ctrlgraph(&[
        "bench",
        "graphs/bench/lqr_euler.ron",
        "--ticks",
        "300",
        "--repeats",
        "2",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    assert_eq!(v["ticks"], 300);
    assert_eq!(v["repeats"], 2);
    assert_eq!(v["world"], false);
    let ep = &v["episode_us_per_tick"];
    let (med, min) = (ep["median"].as_f64().unwrap(), ep["min"].as_f64().unwrap());
    assert!(min > 0.0 && min <= med, "{out}");
    assert!(v["tick_us"]["median"].as_f64().unwrap() <= v["tick_us"]["p99"].as_f64().unwrap());
    let (code, _, err) = ctrlgraph(&["bench", "graphs/standalone/nope.ron"]);
    assert_eq!(code, 1);
    assert!(err.contains("nope.ron"), "{err}");
}

#[test]
fn fault_scenarios_fly_the_flight_loop_and_exit_3_on_failsafe() {
    let dir = std::env::temp_dir().join(format!("cg-cli-fault-{}", std::process::id()));
    let (code, out, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--scenario",
        "fault_nan",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 3, "{out}{err}");
    assert!(
        out.contains("[fault_nan, seed 0, simulated flight]"),
        "{out}"
    );
    assert!(
        err.contains("error[failsafe]: at 6.0") && err.contains("non-finite pose"),
        "{err}"
    );
    assert!(dir.join("log.csv").is_file() && dir.join("summary.json").is_file());
    // Without faults, `--io simflight` flies the same loop and completes.
    let (code, out, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/lqr.ron",
        "--scenario",
        "gusts",
        "--io",
        "simflight",
        "--duration",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("300 control ticks"), "{out}");
    let (code, _, err) = ctrlgraph(&["run", "graphs/standalone/lqr.ron", "--realtime"]);
    assert_eq!(code, 2);
    assert!(err.contains("--io simflight"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A scratch folder for one test.
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cg-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn huge_and_tiny_numbers_are_logged_short_and_read_back_exactly() {
    let dir = scratch("numbers");
    let f = dir.join("numbers.ron");
    std::fs::write(
        &f,
        r#"Diagram(name: "numbers", period: 0.5,
            blocks: { "c": Constant(value: [1e302, -3.2e-7, 0.0616, 12345678.5, 0.0]) },
            wires: [], probes: ["c.y"])"#,
    )
    .unwrap();
    let out = dir.join("out");
    let (c, _, err) = ctrlgraph(&[
        "run",
        f.to_str().unwrap(),
        "--duration",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let rows: Vec<&str> = log.lines().collect();
    assert_eq!(rows[0], "t,c.y[0],c.y[1],c.y[2],c.y[3],c.y[4]");
    assert_eq!(rows[1], "0,1e302,-3.2e-7,0.0616,12345678.5,0");
    assert_eq!(rows[2], "0.5,1e302,-3.2e-7,0.0616,12345678.5,0");
    let back: Vec<f64> = rows[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(back, [0.0, 1e302, -3.2e-7, 0.0616, 12345678.5, 0.0]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn validate_with_a_world_checks_the_io_binding_at_its_line() {
    let dir = scratch("validate-io");
    let f = dir.join("io.ron");
    std::fs::write(
        &f,
        r#"Diagram(name: "io", period: 0.01,
            blocks: { "drone": Io(inputs: { "cmd": 4 }, outputs: { "pose": 4, "battery": 1 }), "z": Constant(value: [0, 0, 0, 0]) },
            wires: [("z.y", "drone.cmd")])"#,
    )
    .unwrap();
    let file = f.to_str().unwrap();
    // Without a world the diagram is fine: nothing says where it will fly.
    let (c, out, _) = ctrlgraph(&["validate", file]);
    assert_eq!(c, 0, "{out}");
    for args in [vec!["--scenario", "gusts"], vec!["--io", "sim"]] {
        let mut a = vec!["validate", file];
        a.extend(args);
        let (c, _, err) = ctrlgraph(&a);
        assert_eq!(c, 1, "{a:?}");
        assert!(
            err.contains("error[io-binding]") || err.contains("io-binding"),
            "{err}"
        );
        assert!(err.contains("declares output `battery`"), "{err}");
        assert!(
            err.contains("io.ron:2:23"),
            "located at the Io block's id: {err}"
        );
    }
    // A real vehicle gives pose and vel only; the shipped RLQR binds to it.
    let (c, _, err) = ctrlgraph(&["validate", file, "--io", "ros1"]);
    assert_eq!(c, 1);
    assert!(
        err.contains("a real vehicle cannot provide this signal"),
        "{err}"
    );
    let (c, out, err) = ctrlgraph(&["validate", "graphs/standalone/rlqr.ron", "--io", "ros1"]);
    assert_eq!(c, 0, "{err}");
    assert!(out.contains("binds to --io ros1"), "{out}");
    let (c, _, err) = ctrlgraph(&[
        "validate",
        "graphs/standalone/rlqr.ron",
        "--scenario",
        "gust",
    ]);
    assert_eq!(c, 1);
    assert!(err.contains("did you mean `gusts`?"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compare_tells_two_set_variants_of_one_diagram_apart() {
    let dir = scratch("compare-sets");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (out, set) in [(&a, "ctrl.r=[0.15]"), (&b, "ctrl.r=[0.3]")] {
        let (c, _, err) = ctrlgraph(&[
            "run",
            "graphs/standalone/lqr.ron",
            "--duration",
            "3",
            "--no-log",
            "--set",
            set,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(c, 0, "{err}");
    }
    let (c, out, err) = ctrlgraph(&["compare", a.to_str().unwrap(), b.to_str().unwrap()]);
    assert_eq!(c, 0, "{err}");
    assert!(
        out.contains("reference lqr --set ctrl.r=[0.15]: MAE"),
        "{out}"
    );
    assert!(out.contains("\nlqr --set ctrl.r=[0.3]: MAE"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn dot_keeps_range_selections_in_edge_labels() {
    let (c, dot, err) = ctrlgraph(&["dot", "graphs/arch2/rlqr_dnn.ron"]);
    assert_eq!(c, 0, "{err}");
    assert!(dot.contains("x[4..6] → "), "{dot}");
    assert!(!dot.contains("\"6] → "), "{dot}");
}

#[test]
fn blocks_list_brackets_inferred_shapes() {
    let (c, out, _) = ctrlgraph(&["blocks"]);
    assert_eq!(c, 0);
    assert!(out.contains("[inferred]"), "{out}");
    assert!(
        !out.contains("uinferred") && !out.contains("yinferred"),
        "{out}"
    );
}

#[test]
fn unknown_io_is_a_usage_error() {
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        "carrier-pigeon",
    ]);
    assert_eq!(c, 2);
    assert!(err.contains("unknown --io `carrier-pigeon`"), "{err}");
    assert!(err.contains("replay:DIR"), "{err}");
}

#[test]
fn a_second_run_into_a_busy_output_folder_fails_at_once() {
    let dir = scratch("busy-out");
    // Another process (here: this test) holds the folder's lock, as a running `ctrlgraph run` does.
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.join(".ctrlgraph.lock"))
        .unwrap();
    lock.try_lock().unwrap();
    std::fs::write(dir.join(".ctrlgraph.lock"), "pid 4242").unwrap();
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--duration",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(c, 1, "{err}");
    assert!(
        err.contains("is in use by another ctrlgraph process (pid 4242)"),
        "{err}"
    );
    assert!(
        !dir.join("log.csv").exists(),
        "nothing written into the busy folder"
    );
    drop(lock);
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--duration",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "free again once the holder is gone: {err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_simulated_flights_log_replays_from_its_first_flying_tick() {
    let dir = scratch("flight-replay");
    let flight = dir.join("flight");
    let (c, out, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        "simflight",
        "--scenario",
        "gusts",
        "--duration",
        "2",
        "--out",
        flight.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{out}{err}");
    let replayed = dir.join("replayed");
    let (c, out, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        &format!("replay:{}", flight.display()),
        "--out",
        replayed.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "a flight log replays: {out}{err}");
    // 2 s at 100 Hz of flying ticks; take-off and landing rows are not replayed.
    assert!(out.contains("(200 ticks, open loop)"), "{out}");
    // The same controller on the same pose stream commands what it sent in flight, up to the velocity: the flight
    // low-pass filters its estimate (tau 0.03 s), the replay differences the logged pose.
    let rms: f64 = out
        .split("RMS difference ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no RMS difference in `{out}`"));
    assert!(rms < 0.01, "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn replay_names_only_the_columns_a_log_lacks() {
    let dir = scratch("replay-missing");
    let rec = dir.join("rec");
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--duration",
        "0.5",
        "--out",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    // Drop one column of the pose from the log.
    let log = std::fs::read_to_string(rec.join("log.csv")).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    let gone = header
        .iter()
        .position(|h| *h == "drone.pose[2]")
        .expect("the log has the pose");
    let cut: String = log
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(gone);
            f.join(",") + "\n"
        })
        .collect();
    std::fs::write(rec.join("log.csv"), cut).unwrap();
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        &format!("replay:{}", rec.display()),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(c, 1);
    assert!(
        err.contains("has no columns drone.pose[2] for `drone.pose`"),
        "{err}"
    );
    assert!(
        !err.contains("drone.pose[0]"),
        "a present column is not named: {err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
