//! Must-fail cases of the diagnostic codes that are not about a diagram (`bad-duration`, `bad-sweep`,
//! `bad-experiment`, `bad-fault`, `ros-init`), through the real binary: each input exits 1, prints `error[code]`
//! and a message that names the option or file and says what is allowed. The input files are in
//! `tests/fixtures/codes/`, each headed by the command that shows its error.

use std::path::Path;
use std::process::Command;

mod common;

use common::{ctrlgraph, root, scratch};

fn fixture(name: &str) -> String {
    format!("tests/fixtures/codes/{name}")
}

/// Asserts exit status 1 and `error[code]` in the output, and that every one of `says` is in it; returns the output.
fn fails_with(args: &[&str], code: &str, says: &[&str]) -> String {
    let (status, out) = ctrlgraph(args);
    assert_eq!(
        status,
        1,
        "ctrlgraph {}: exit status\n{out}",
        args.join(" ")
    );
    assert!(
        out.contains(&format!("error[{code}]")),
        "ctrlgraph {}: no error[{code}]\n{out}",
        args.join(" ")
    );
    for s in says {
        assert!(
            out.contains(s),
            "ctrlgraph {}: `{s}` missing\n{out}",
            args.join(" ")
        );
    }
    out
}

/// Nothing was written into the output folder.
fn untouched(dir: &Path) {
    let left: Vec<_> = std::fs::read_dir(dir).unwrap().flatten().collect();
    assert!(left.is_empty(), "{}: {left:?}", dir.display());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn duration_not_positive_or_not_finite_is_bad_duration() {
    // `--duration -1` after a space too: a negative number is a bad duration, not an unknown flag.
    for (args, shown) in [
        (&["--duration", "-1"][..], "got -1"),
        (&["--duration=-1"][..], "got -1"),
        (&["--duration=0"][..], "got 0"),
        (&["--duration=inf"][..], "got inf"),
        (&["--duration=NaN"][..], "got NaN"),
    ] {
        let out = scratch("duration");
        let mut argv = vec!["run", "graphs/standalone/rlqr.ron"];
        argv.extend_from_slice(args);
        argv.extend_from_slice(&["--out", out.to_str().unwrap()]);
        fails_with(
            &argv,
            "bad-duration",
            &[
                "--duration must be a positive, finite number of seconds",
                shown,
            ],
        );
        untouched(&out);
    }
}

#[test]
fn duration_of_more_ticks_than_the_limit_is_bad_duration() {
    // The diagram's period, read from its file: the tick count below is computed here, not taken from the code.
    let text = std::fs::read_to_string(root().join("graphs/standalone/rlqr.ron")).unwrap();
    let period: f64 = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("period:"))
        .and_then(|v| v.trim().trim_end_matches(',').parse().ok())
        .expect("rlqr.ron has `period: …,`");
    assert_eq!(period, 0.01);
    const LIMIT: f64 = 1e9; // a run's ticks at most (docs/diagram-language.md, "Limits")
                            // 2·10⁷ s = 2·10⁹ ticks, twice the limit; one tick over it (10⁷ s + 1 period) is refused as well.
    for (duration, ticks) in [(2e7, 2e7 / period), (1e7 + period, LIMIT + 1.0)] {
        assert!(ticks > LIMIT);
        let out = scratch("ticks");
        let arg = format!("--duration={duration}");
        fails_with(
            &[
                "run",
                "graphs/standalone/rlqr.ron",
                &arg,
                "--out",
                out.to_str().unwrap(),
            ],
            "bad-duration",
            &[
                &format!("{duration} s at a period of {period} s is {ticks:e} ticks"),
                &format!("more than the limit of {LIMIT:e}"),
                "shorten --duration or lengthen the diagram's period",
            ],
        );
        untouched(&out);
    }
}

#[test]
fn sweep_without_seeds_scenarios_or_grid_values_is_bad_sweep() {
    for (file, says) in [
        (
            "sweep_no_seeds.ron",
            "a sweep needs at least one scenario and one seed",
        ),
        (
            "sweep_no_scenarios.ron",
            "a sweep needs at least one scenario and one seed",
        ),
        (
            "sweep_empty_grid_values.ron",
            "grid parameter `traj.radius` has no values",
        ),
    ] {
        let out = scratch("sweep");
        let f = fixture(file);
        fails_with(
            &["sweep", &f, "--out", out.to_str().unwrap()],
            "bad-sweep",
            &[says, &format!("({f}:1:1)")],
        );
        untouched(&out);
    }
}

/// `ctrlgraph ARGS` under a 4 GiB address-space limit: a sweep that allocates without bound fails at once instead
/// of exhausting the machine.
fn ctrlgraph_capped(args: &[&str]) -> (i32, String) {
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 4194304; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().unwrap_or(-1), text)
}

/// Sweeps the sampler cannot draw from, seeds past the largest, and more jobs than a sweep may have: `bad-sweep`
/// when the file is read (no panic, no allocation of the jobs), the folder untouched.
#[test]
fn sweep_ranges_seeds_and_job_counts_out_of_bounds_are_bad_sweep() {
    for (file, says) in [
        (
            "sweep_uniform_infinite.ron",
            "random parameter `traj.omega`: Uniform(0.0, inf): the bounds must be finite numbers with low ≤ high",
        ),
        (
            "sweep_uniform_overflow.ron",
            "random parameter `traj.omega`: Uniform(-1e308, 1e308): high − low is larger than the largest number",
        ),
        (
            "sweep_loguniform_infinite.ron",
            "random parameter `traj.omega`: LogUniform(1.0, inf): the bounds must be finite numbers with 0 < low ≤ high",
        ),
        (
            "sweep_seed_overflow.ron",
            "`first_seed: 18446744073709551615` with `seeds: 2` goes past the largest seed (18446744073709551615)",
        ),
        (
            "sweep_grid_too_large.ron",
            "100 × 100 × 100 × 100 × 100 grid points × 1 scenario × 1 seed: more than the limit of 1000000 jobs per sweep",
        ),
        (
            "sweep_samples_too_many.ron",
            "4294967295 random samples × 1 scenario × 3 seeds: more than the limit of 1000000 jobs per sweep",
        ),
        (
            "sweep_seeds_too_many.ron",
            "1 scenario × 4294967295 seeds: more than the limit of 1000000 jobs per sweep",
        ),
    ] {
        let out = scratch("sweep-bounds");
        let f = fixture(file);
        let (status, text) = ctrlgraph_capped(&["sweep", &f, "--out", out.to_str().unwrap()]);
        assert_eq!(status, 1, "{file}: exit status\n{text}");
        assert!(text.contains("error[bad-sweep]"), "{file}: {text}");
        assert!(text.contains(says), "{file}: `{says}` missing\n{text}");
        assert!(text.contains(&format!("({f}:1:1)")), "{file}: {text}");
        untouched(&out);
    }
}

/// A grid key the diagram lacks is found from the first point, before the grid's 10¹⁰ points are counted or
/// expanded.
#[test]
fn an_unknown_grid_key_is_found_before_the_grid_is_expanded() {
    let out = scratch("sweep-unknown-huge");
    let f = fixture("sweep_unknown_param_huge_grid.ron");
    let (status, text) = ctrlgraph_capped(&["sweep", &f, "--out", out.to_str().unwrap()]);
    assert_eq!(status, 1, "{text}");
    assert!(text.contains("error[unknown-param]"), "{text}");
    assert!(
        text.contains("block `ctrl` (Pid): unknown parameter `gian`"),
        "{text}"
    );
    untouched(&out);
}

/// A grid over a parameter the diagram's block does not have is refused when the sweep is read, before any job:
/// the error is the diagram's own `unknown-param`, at the block in the diagram, with the parameters it accepts.
#[test]
fn sweep_grid_over_a_parameter_the_diagram_lacks_is_refused_before_running() {
    let out = scratch("sweep-param");
    fails_with(
        &[
            "sweep",
            &fixture("sweep_unknown_param.ron"),
            "--out",
            out.to_str().unwrap(),
        ],
        "unknown-param",
        &[
            "block `ctrl` (Rlqr): unknown parameter `gian`",
            "graphs/standalone/rlqr.ron:15:9",
            "valid parameters: mu,",
        ],
    );
    untouched(&out);
}

#[test]
fn experiment_without_configurations_or_seeds_or_with_one_twice_is_bad_experiment() {
    for (file, says, problems) in [
        (
            "experiment_no_configs.ron",
            &[
                "`configs` is empty",
                "`reference: \"standalone\"` is not the `arch` of any configuration",
            ][..],
            2,
        ),
        (
            "experiment_config_twice.ron",
            &["configuration RLQR / standalone appears twice"][..],
            // LQR / standalone, and RLQR under another architecture, are no duplicates.
            1,
        ),
        (
            "experiment_no_seeds.ron",
            &[
                "`scenarios` and `quick.scenarios` need at least one scenario",
                "`seeds` and `quick.seeds` must be at least 1",
            ][..],
            2,
        ),
    ] {
        let out = scratch("experiment");
        let f = fixture(file);
        let text = fails_with(
            &[
                "reproduce",
                "--experiment",
                &f,
                "--out",
                out.to_str().unwrap(),
            ],
            "bad-experiment",
            says,
        );
        assert!(text.contains(&format!("({f}:1:1)")), "{text}");
        assert_eq!(
            text.matches("error[bad-experiment]").count(),
            problems,
            "{text}"
        );
        assert!(text.contains(&format!("{problems} problem")), "{text}");
        untouched(&out);
    }
}

#[test]
fn scenario_fault_with_invalid_settings_is_bad_fault_and_nothing_flies() {
    for (file, says) in [
        (
            "scenario_fault_negative_duration.ron",
            "scenario `fault_negative_duration`, fault Dropout { at: 3.0, duration: -0.5 }: `duration` must be a finite number > 0, got -0.5",
        ),
        (
            "scenario_fault_latency_too_long.ron",
            "scenario `fault_latency_too_long`, fault Latency { at: 6.0, duration: 2.0, delay: 30.0 }: `delay` of 30 s is more than the 10 s the simulated link queues",
        ),
        (
            "scenario_fault_nan_start.ron",
            "scenario `fault_nan_start`, fault Diverge { at: NaN }: `at` must be a finite number ≥ 0, got NaN",
        ),
    ] {
        let out = scratch("fault");
        let f = fixture(file);
        fails_with(
            &[
                "run",
                "graphs/standalone/rlqr.ron",
                "--scenario",
                &f,
                "--out",
                out.to_str().unwrap(),
            ],
            "bad-fault",
            &[says],
        );
        untouched(&out);
    }
}

/// A stand-in ROS master on a free loopback port that answers `getPid` as rosmaster does and closes every other
/// call: ctrlgraph's start-up check passes, so what fails next is the node's own start. Returns its URI and the
/// number of `getPid` calls answered. Needs no ROS.
#[cfg(feature = "ros1")]
fn get_pid_master() -> (String, std::sync::Arc<std::sync::atomic::AtomicUsize>) {
    use std::io::{Read, Write};
    use std::sync::atomic::{AtomicUsize, Ordering};
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let answered = std::sync::Arc::new(AtomicUsize::new(0));
    let n = answered.clone();
    std::thread::spawn(move || {
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            s.set_read_timeout(Some(std::time::Duration::from_secs(2)))
                .unwrap();
            let (mut req, mut buf) = (vec![], [0u8; 4096]);
            while !String::from_utf8_lossy(&req).contains("</methodCall>") {
                match s.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(k) => req.extend_from_slice(&buf[..k]),
                }
            }
            if String::from_utf8_lossy(&req).contains("<methodName>getPid</methodName>") {
                let body =
                    "<?xml version='1.0'?>\n<methodResponse><params><param><value><array><data>\
                            <value><int>1</int></value><value><string></string></value>\
                            <value><int>4242</int></value></data></array></value></param></params>\
                            </methodResponse>\n";
                let _ = write!(
                    s,
                    "HTTP/1.0 200 OK\r\nContent-Type: text/xml\r\nContent-Length: {}\r\n\r\n{body}",
                    body.len()
                );
                n.fetch_add(1, Ordering::SeqCst);
            }
        }
    });
    (format!("http://127.0.0.1:{port}"), answered)
}

/// rosrust refuses a node name with `/` before it calls the master: `ros-init`, naming the node and the master.
#[cfg(feature = "ros1")]
#[test]
fn node_name_rosrust_refuses_is_ros_init() {
    let (uri, answered) = get_pid_master();
    let out = scratch("ros-init");
    fails_with(
        &[
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            "ros1",
            "--master",
            &uri,
            "--adapter",
            &fixture("adapter_bad_node_name.ron"),
            "--out",
            out.to_str().unwrap(),
        ],
        "ros-init",
        &[
            &format!("cannot start the ROS node `bebop/ctrlgraph` on {uri}"),
            "limited to letters, numbers and underscores",
        ],
    );
    // The start-up check reached the master, so the error is the node's start and not `ros-master`.
    assert!(
        answered.load(std::sync::atomic::Ordering::SeqCst) >= 1,
        "the master was never asked"
    );
    untouched(&out);
}

/// A ROS 2 adapter file that cannot work is refused at load, at its line and column, before any DDS socket is
/// opened (no participant: these run without a network namespace and send nothing).
#[test]
#[cfg(feature = "ros2")]
fn ros2_adapter_files_with_unknown_types_bad_names_or_qos_out_of_range_are_bad_adapter() {
    let run = |name: &str, code: &str, says: &[&str]| {
        let out = scratch(name);
        let f = fixture(name);
        let mut all = vec![f.as_str()];
        all.extend_from_slice(says);
        fails_with(
            &[
                "run",
                "graphs/standalone/rlqr.ron",
                "--io",
                "ros2",
                "--adapter",
                &f,
                "--out",
                out.to_str().unwrap(),
            ],
            code,
            &all,
        );
        untouched(&out);
    };
    run(
        "ros2_unknown_type.ron",
        "bad-adapter",
        &[
            ":5:39",
            "unknown message type `geometry_msgs/msg/PointStamped`",
            "geometry_msgs/msg/PoseStamped, geometry_msgs/msg/TransformStamped or nav_msgs/msg/Odometry",
        ],
    );
    run(
        "ros2_bad_topic.ron",
        "bad-adapter",
        &[
            ":5:18",
            "cmd: `/bebop/2nd cmd` is not a valid ROS 2 topic name",
            "starts with a digit",
        ],
    );
    run(
        "ros2_qos_depth.ron",
        "bad-adapter",
        &["pose: QoS depth 0 is out of range", "1-10000"],
    );
    run(
        "ros2_domain.ron",
        "bad-adapter",
        &[":3:12", "domain_id 233 is out of range", "0-232"],
    );
    run(
        "ros2_unknown_field.ron",
        "syntax",
        &[":4:5", "poses", "docs/adapters.md"],
    );
}

/// `--master` belongs to ROS 1: with `--io ros2` it is a usage error, not silently ignored.
#[test]
#[cfg(feature = "ros2")]
fn master_with_ros2_is_refused() {
    let (status, out) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        "ros2",
        "--master",
        "http://127.0.0.1:11311",
    ]);
    assert_eq!(status, 2, "{out}");
    assert!(out.contains("ROS 2 has no master"), "{out}");
}

/// Optimisation files that cannot be searched: `bad-optimize` at the key or field (file:line:col), exit 1, the
/// output folder untouched; a parameter the diagram lacks is the loader's own error with its did-you-mean, located
/// at the key of the optimisation file.
#[test]
fn optimize_bounds_seeds_budget_and_names_out_of_bounds_are_refused() {
    for (file, code, says, at) in [
        (
            "optimize_inverted_bounds.ron",
            "bad-optimize",
            "parameter `kd`: bounds (10, 0.5) are inverted: lower > upper",
            "10:15",
        ),
        (
            "optimize_empty_bounds.ron",
            "bad-optimize",
            "parameter `kd`: bounds (2, 2) are empty: lower = upper",
            "10:15",
        ),
        (
            "optimize_infinite_bounds.ron",
            "bad-optimize",
            "parameter `kd`: bounds (0.5, inf) are not finite numbers",
            "10:15",
        ),
        (
            "optimize_log_nonpositive.ron",
            "bad-optimize",
            "parameter `kd`: bounds (0, 10, Log): a log scale needs 0 < lower",
            "10:15",
        ),
        (
            "optimize_zero_budget.ron",
            "bad-optimize",
            "`max_evaluations` is 0: the search needs at least one evaluation",
            "13:5",
        ),
        (
            "optimize_no_seeds.ron",
            "bad-optimize",
            "`seeds` is empty: the search needs at least one training seed",
            "8:5",
        ),
        (
            "optimize_held_out_overlap.ron",
            "bad-optimize",
            "held-out seed 2 also in `seeds`: held-out seeds must be ones the search never sees",
            "9:5",
        ),
        (
            "optimize_duration_too_long.ron",
            "bad-optimize",
            "`duration: 1e300` at the diagram's period of 0.01 s is 1e302 ticks per run, more than the limit of 1e9",
            "7:5",
        ),
        (
            "optimize_unknown_metric.ron",
            "bad-optimize",
            "metric `mae` is not one of the diagram's metrics",
            "11:23",
        ),
        (
            "optimize_unknown_param.ron",
            "bad-set",
            "parameter `kdd`:",
            "10:15",
        ),
    ] {
        let out = scratch("optimize");
        let f = fixture(file);
        let text = fails_with(
            &["optimize", &f, "--out", out.to_str().unwrap()],
            code,
            &[says, &format!("({f}:{at})")],
        );
        if file == "optimize_unknown_metric.ron" {
            assert!(text.contains("did you mean `mae_m`?"), "{text}");
        }
        if file == "optimize_unknown_param.ron" {
            assert!(text.contains("did you mean `kd`?"), "{text}");
        }
        untouched(&out);
    }
}

#[test]
fn changes_files_naming_no_tunable_parameter_or_bad_values_are_bad_changes() {
    let pid = "graphs/standalone/pid.ron";
    for (file, says) in [
        (
            "changes_unknown_param.ron",
            "change 0 (t = 1 s): `ctrl.kq` is not a tunable parameter; did you mean `ctrl.kp`? (tunable: \
             ctrl.kp, ctrl.ki, ctrl.kd)",
        ),
        (
            "changes_wrong_length.ron",
            "`ctrl.kp` has 4 elements but 2 were given",
        ),
        ("changes_nan.ron", "`ctrl.kp` element 1 is NaN: give finite values"),
        ("changes_negative_time.ron", "change 0: `t` is -1; give a time ≥ 0 in seconds"),
        ("changes_structural.ron", "`ctrl.mode` is not a tunable parameter"),
    ] {
        let out = scratch(file);
        let f = fixture(file);
        fails_with(
            &[
                "run",
                pid,
                "--scenario",
                "gusts",
                "--changes",
                &f,
                "--out",
                out.to_str().unwrap(),
            ],
            "bad-changes",
            &[says, &f],
        );
        untouched(&out);
    }
}
