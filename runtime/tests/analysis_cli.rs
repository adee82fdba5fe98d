//! `ctrlgraph linearize` and `ctrlgraph analyze` as a user meets them: the report, its JSON, the files written
//! and every usage error (docs/analysis.md). The numbers themselves are checked against python-control in
//! tests/tests/analysis.rs.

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
fn analyze_reports_the_spectral_radius_and_margins() {
    let dir = std::env::temp_dir().join(format!("cg-analyze-{}", std::process::id()));
    let (c, out, err) = ctrlgraph(&[
        "analyze",
        "graphs/analysis/margins_loop.ron",
        "--loop",
        "plant.u[0]",
        "--bode",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(c, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rho = r["spectral_radius"].as_f64().unwrap();
    // |0.97606899 ± 0.08578736i| of python-control's closed loop.
    assert!((rho - 0.979_831_69).abs() < 1e-8, "{rho}");
    assert_eq!(r["stable"], true);
    let gm = r["margins"]["gain_margin"].as_f64().unwrap();
    assert!((gm - 2.214_438_511).abs() < 1e-8, "{gm}");
    for f in ["loop.png", "loop.svg"] {
        let len = std::fs::metadata(dir.join(f)).unwrap().len();
        assert!(len > 5_000, "{f}: {len} bytes");
    }
    assert!(err.contains("exact: plant, error, kp"), "{err}");
    // The text report.
    let (c, out, _) = ctrlgraph(&["analyze", "graphs/analysis/lqr_loop.ron"]);
    assert_eq!(c, 0);
    assert!(out.contains("spectral radius 0.9904752"), "{out}");
    assert!(out.contains("stable (every |λ| < 1)"), "{out}");
    assert!(out.contains("note: not an equilibrium"), "{out}");
    // A loop closed through the simulated Bebop shows no state: no spectral radius is claimed.
    let (c, out, _) = ctrlgraph(&["analyze", "graphs/standalone/lqr_designed.ron", "--json"]);
    assert_eq!(c, 0);
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        r["spectral_radius"].is_null() && r["stable"].is_null(),
        "{out}"
    );
    let (_, out, _) = ctrlgraph(&["analyze", "graphs/standalone/lqr_designed.ron"]);
    assert!(
        out.contains("put the plant in the diagram") && !out.contains("spectral radius"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn linearize_writes_the_formats() {
    let (c, out, err) = ctrlgraph(&[
        "linearize",
        "graphs/analysis/pendulum.ron",
        "--input",
        "torque.u",
        "--output",
        "theta.y",
        "--format",
        "json",
    ]);
    assert_eq!(c, 0, "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(m["states"][0], "theta.x[0]");
    assert_eq!(m["numeric"], serde_json::json!(["sin"]));
    assert!(
        err.contains("central differences") && err.contains("sin"),
        "{err}"
    );
    let (c, out, _) = ctrlgraph(&["linearize", "graphs/analysis/pendulum.ron"]);
    assert_eq!(c, 0);
    assert!(
        out.contains("states: [") && out.contains("\"omega.x[0]\""),
        "RON: {out}"
    );
    // --state moves the operating point: the pendulum hanging straight down (θ = 0) has ∂ω⁺/∂θ = −T g cos 0.
    let f = std::env::temp_dir().join(format!("cg-state-{}.json", std::process::id()));
    std::fs::write(&f, r#"{"states": ["theta.x[0]"], "x0": [0.0]}"#).unwrap();
    let (c, out, err) = ctrlgraph(&[
        "linearize",
        "graphs/analysis/pendulum.ron",
        "--state",
        f.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert_eq!(c, 0, "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    let a10 = m["a"][1][0].as_f64().unwrap();
    assert!((a10 + 0.01 * 9.81).abs() < 1e-10, "{a10}");
    assert!(
        err.contains("not an equilibrium"),
        "the torque no longer balances: {err}"
    );
    std::fs::write(&f, r#"{"states": ["theta.x"], "x0": [0.0]}"#).unwrap();
    let (c, _, err) = ctrlgraph(&[
        "linearize",
        "graphs/analysis/pendulum.ron",
        "--state",
        f.to_str().unwrap(),
    ]);
    assert_eq!(c, 1);
    assert!(
        err.contains("no state `theta.x` in the diagram; its states: theta.x[0], omega.x[0]"),
        "{err}"
    );
    let _ = std::fs::remove_file(&f);
    // A diagram with an `Io` block is flown to the operating point against the simulated Bebop.
    let (c, _, err) = ctrlgraph(&[
        "linearize",
        "graphs/standalone/lqr_designed.ron",
        "--at",
        "2",
        "--scenario",
        "gusts",
        "--input",
        "ctrl.x",
        "--output",
        "ctrl.u",
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("at t = 2 s"), "{err}");
}

#[test]
fn bad_requests_are_named() {
    let cases: &[(&[&str], i32, &str)] = &[
        (
            &[
                "linearize",
                "graphs/analysis/margins_loop.ron",
                "--input",
                "plant.v",
            ],
            1,
            "--input plant.v: `plant` has no port `v`; outputs: y; inputs: u",
        ),
        (
            &[
                "linearize",
                "graphs/analysis/margins_loop.ron",
                "--format",
                "mat",
            ],
            2,
            "give the file with --out model.mat",
        ),
        (
            &["linearize", "graphs/analysis/margins_loop.ron", "--at=-1"],
            1,
            "--at -1: give a time ≥ 0 in seconds, finite and at most 1e9 ticks",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/margins_loop.ron",
                "--scenario",
                "gusts",
            ],
            1,
            "--scenario gusts: the diagram has no `Io` block",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/lqr_loop.ron",
                "--loop",
                "plant.u",
            ],
            2,
            "select one element, e.g. --loop plant.u[0]",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/lqr_loop.ron",
                "--input",
                "plant.u[0]",
            ],
            2,
            "--input and --output go together",
        ),
        (
            &[
                "analyze",
                "graphs/analysis/lqr_loop.ron",
                "--input",
                "plant.u[0]",
                "--output",
                "plant.y[0]",
            ],
            2,
            "add --bode DIR",
        ),
    ];
    for (args, code, msg) in cases {
        let (c, _, err) = ctrlgraph(args);
        assert_eq!(c, *code, "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: {err}");
    }
}

/// stderr with miette's wrapping undone: the frame's `│` dropped and runs of white space made one space, so a
/// message can be matched whatever the terminal width.
fn flat(text: &str) -> String {
    text.replace('│', " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// `ctrlgraph ARGS` killed after 30 s (the old code ran `--at 1e300` for ever): `None` when it was.
fn ctrlgraph_within_30_s(args: &[&str]) -> Option<(i32, String)> {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(root())
        .env("NO_COLOR", "1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed().as_secs() >= 30 {
            child.kill().ok();
            child.wait().ok();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let mut text = String::new();
    child.stdout.take().unwrap().read_to_string(&mut text).ok();
    child.stderr.take().unwrap().read_to_string(&mut text).ok();
    Some((status.code().unwrap_or(-1), text))
}

/// Asserts that `ctrlgraph ARGS` ends within 30 s with exit status `code` and every one of `says` in its
/// (unwrapped) output; returns that output.
fn refused(args: &[&str], code: i32, says: &[&str]) -> String {
    let Some((c, text)) = ctrlgraph_within_30_s(args) else {
        panic!("{args:?}: still running after 30 s");
    };
    let text = flat(&text);
    assert_eq!(c, code, "{args:?}: {text}");
    for s in says {
        assert!(text.contains(s), "{args:?}: `{s}` missing in\n{text}");
    }
    text
}

#[test]
fn at_past_the_run_tick_limit_is_refused_at_once() {
    // margins_loop.ron runs at 0.1 s: 1e300 s is 1e301 ticks, 1e8 s + 0.1 s is 10⁹ + 1, each over the 10⁹ of `run`.
    for cmd in ["linearize", "analyze"] {
        for (at, ticks) in [("1e300", "1e301"), ("100000000.1", "1.000000001e9")] {
            let arg = format!("--at={at}");
            refused(
                &[cmd, "graphs/analysis/margins_loop.ron", &arg],
                1,
                &[
                    "error[bad-duration]",
                    &format!("--at {at}: {at} s at a period of 0.1 s is {ticks} ticks, more than the limit of 1e9"),
                    "shorten --at or lengthen the diagram's period",
                ],
            );
        }
        for at in ["NaN", "inf", "-inf", "-1"] {
            let arg = format!("--at={at}");
            refused(
                &[cmd, "graphs/analysis/margins_loop.ron", &arg],
                1,
                &[&format!(
                    "--at {at}: give a time ≥ 0 in seconds, finite and at most 1e9 ticks of the diagram's period"
                )],
            );
        }
    }
}

#[test]
fn loop_errors_name_loop_and_suggest_an_accepted_form() {
    let text = refused(
        &[
            "analyze",
            "graphs/analysis/lqr_loop.ron",
            "--loop",
            "plant.u[5]",
        ],
        1,
        &["--loop plant.u[5]: `plant.u[5]` selects past the end of a signal of 4 elements"],
    );
    assert!(!text.contains("--input"), "{text}");
    refused(
        &[
            "analyze",
            "graphs/analysis/lqr_loop.ron",
            "--loop",
            "plant.u[2..4]",
        ],
        2,
        &[
            "--loop plant.u[2..4] has 2 elements; margins are for one loop",
            "select one element, e.g. --loop plant.u[2] (the elements: plant.u[2], plant.u[3])",
        ],
    );
    // The suggested form is accepted (the old hint, `plant.u[2..4][0]`, did not parse).
    let (c, out, err) = ctrlgraph(&[
        "analyze",
        "graphs/analysis/lqr_loop.ron",
        "--loop",
        "plant.u[2]",
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(
        out.contains("loop broken at plant.u[2]: gain margin"),
        "{out}"
    );
}

#[test]
fn pole_placement_on_an_ill_conditioned_pair_says_numerically_rank_deficient() {
    // 13 distinct modes 0.3 … 0.95 on one input: controllable (a Vandermonde controllability matrix, numpy's
    // matrix_rank 13), σ_max = 5.219, σ_min = 1.472e-12 (numpy), condition 3.545e12 > 1e12.
    let file = "tests/fixtures/analysis/pole_placement_13_states.ron";
    let text = refused(
        &["analyze", file],
        1,
        &[
            "error[bad-param]",
            "block `pp` (PolePlacement)",
            "is numerically rank-deficient: numerical rank 12 of 13 at the tolerance 1e-12·σ_max = 5.219e-12",
            "σ_max = 5.219e0 to σ_min = 1.472e-12, condition 3.545e12",
            "it has full rank 13, so (A, B) is controllable but too ill-conditioned",
        ],
    );
    assert!(!text.contains("is not controllable"), "{text}");
}

#[test]
fn tustin_with_a_pole_at_2_over_t_names_the_cause() {
    // 1/((s − 1)(s − 100)) at T = 0.02 s: 2/T = 100. Rounding leaves (I − T/2·A) not exactly singular, which
    // the old code accepted; den [1, −100] makes it exactly singular, which it refused without the cause.
    let file = "tests/fixtures/analysis/tustin_pole_at_2_over_t.ron";
    for set in [None, Some("lag.den=[1, -100]")] {
        let mut args = vec!["analyze", file];
        if let Some(s) = set {
            args.extend(["--set", s]);
        }
        refused(
            &args,
            1,
            &[
                "error[bad-param]",
                "block `lag` (TransferFunction): `tustin` discretisation at the block's period 0.02 s failed",
                "the matrix (I − T/2·A) is singular",
                "because A has an eigenvalue at s = 100, a pole of the transfer function at 2/T = 100 for T = 0.02 s",
                "change the period so 2/T is not a pole, or use c2d: \"zoh\"",
            ],
        );
    }
}
