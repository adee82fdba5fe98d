//! `ctrlgraph optimize` end to end, through the real binary, on graphs/examples/mass_spring_pid.ron (no world,
//! 5 s: a run is 500 ticks): the search's best kd against a dense scan of kd made here through the library's
//! `run` (another code path than the optimiser's evaluations); the outputs and what they say (held-out objective,
//! best.sets and the patched diagram reproducing the best run exactly); one history, byte for byte, on 1 and 2
//! threads; and Ctrl-C, which writes the history and exits 130.

use ctrlgraph::run::{run, RunOptions};
use std::path::Path;
use std::process::Command;

mod common;

use common::{ctrlgraph, root, scratch, summary};

/// MAE of mass_spring_pid over 5 s with `sets`, through `ctrlgraph::run` (seed 1).
fn mae(file: &Path, sets: &[String], tag: &str) -> f64 {
    let out = scratch(tag);
    let r = run(&RunOptions {
        file: file.to_path_buf(),
        seed: 1,
        runs: 1,
        duration: Some(5.0),
        sets: sets.to_vec(),
        out: Some(out.clone()),
        record: false,
        ..Default::default()
    })
    .unwrap();
    std::fs::remove_dir_all(&out).ok();
    r.summary.metrics["mae_m"].as_f64().unwrap()
}

#[test]
fn nelder_mead_lands_on_the_minimum_of_a_dense_scan_and_writes_every_output() {
    let diagram = root().join("graphs/examples/mass_spring_pid.ron");
    // kd on [0.5, 10] in 191 steps of 0.05.
    let scan: Vec<(f64, f64)> = (0..=190)
        .map(|i| {
            let kd = 0.5 + 0.05 * i as f64;
            (kd, mae(&diagram, &[format!("kd={kd:?}")], "scan"))
        })
        .collect();
    let &(kd_scan, mae_scan) = scan.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    // An interior minimum, so the search has something to find.
    assert!(
        kd_scan > 0.6 && kd_scan < 9.9,
        "scan minimum at kd = {kd_scan}"
    );

    let out = scratch("nm");
    let (status, text) = ctrlgraph(&[
        "optimize",
        "tests/fixtures/optimize/mass_spring_kd.ron",
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert_eq!(status, 0, "{text}");
    let s = summary(&out);
    let kd = s["best"]["params"]["kd"].as_f64().unwrap();
    let train = s["train_objective"].as_f64().unwrap();
    let held = s["held_out_objective"].as_f64().unwrap();
    let evals = s["evaluations"].as_u64().unwrap();
    eprintln!("scan: kd {kd_scan} MAE {mae_scan}; search: kd {kd} MAE {train} in {evals} evaluations ({})", s["ended"]);
    assert!(
        (kd - kd_scan).abs() <= 0.05,
        "kd {kd} vs the scan's {kd_scan}"
    );
    assert!(
        train <= mae_scan * (1.0 + 1e-9),
        "MAE {train} vs the scan's {mae_scan}"
    );
    assert!(evals <= 60 && s["infeasible"] == 0, "{s}");
    // The diagram has no random block: the held-out seed gives the same number.
    assert_eq!(held, train);
    for f in [
        "history.csv",
        "best.sets",
        "mass_spring_pid_best.ron",
        "summary.json",
        "convergence.png",
        "convergence.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(
        history.starts_with("index,generation,kd,objective,penalised,feasible,error\n"),
        "{history}"
    );
    assert_eq!(history.lines().count() as u64, evals + 1);
    // best.sets and the patched diagram reproduce the best evaluation exactly.
    let sets: Vec<String> = std::fs::read_to_string(out.join("best.sets"))
        .unwrap()
        .lines()
        .map(|l| l.strip_prefix("--set ").unwrap().to_string())
        .collect();
    assert_eq!(sets, vec![format!("kd={kd:?}")]);
    assert_eq!(mae(&diagram, &sets, "sets"), train);
    assert_eq!(
        mae(&out.join("mass_spring_pid_best.ron"), &[], "patched"),
        train
    );
}

#[test]
fn cma_es_gives_one_history_on_one_and_two_threads_and_keeps_the_constraint() {
    let run_on = |threads: &str| {
        let out = scratch(&format!("cma{threads}"));
        let (status, text) = ctrlgraph(&[
            "optimize",
            "tests/fixtures/optimize/mass_spring_cma.ron",
            "--out",
            out.to_str().unwrap(),
            "--threads",
            threads,
        ]);
        assert_eq!(status, 0, "{text}");
        out
    };
    let (one, two) = (run_on("1"), run_on("2"));
    let h1 = std::fs::read(one.join("history.csv")).unwrap();
    assert_eq!(h1, std::fs::read(two.join("history.csv")).unwrap());
    assert_eq!(
        std::fs::read(one.join("best.sets")).unwrap(),
        std::fs::read(two.join("best.sets")).unwrap()
    );
    let s = summary(&one);
    assert_eq!(s["evaluations"], 36, "{s}");
    assert_eq!(s["best"]["train"]["feasible"], true, "{s}");
    // The log-scale parameter stays inside its bounds, and the constraint holds at the best point.
    let kp = s["best"]["params"]["kp"].as_f64().unwrap();
    assert!((0.5..=40.0).contains(&kp), "{kp}");
    let text = String::from_utf8(h1).unwrap();
    assert!(text.lines().skip(1).all(|l| l
        .split(',')
        .nth(2)
        .unwrap()
        .parse::<f64>()
        .is_ok_and(|k| (0.5..=40.0).contains(&k))));
    let r = run(&RunOptions {
        file: root().join("graphs/examples/mass_spring_pid.ron"),
        seed: 1,
        runs: 1,
        duration: Some(5.0),
        sets: std::fs::read_to_string(one.join("best.sets"))
            .unwrap()
            .lines()
            .map(|l| l[6..].to_string())
            .collect(),
        out: Some(scratch("cma-check")),
        record: false,
        ..Default::default()
    })
    .unwrap();
    assert!(r.summary.metrics["max_abs_u"].as_f64().unwrap() <= 12.0);
}

#[test]
fn ctrl_c_writes_the_history_and_exits_130() {
    let out = scratch("interrupt");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args([
            "optimize",
            "tests/fixtures/optimize/interrupt.ron",
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ])
        .current_dir(root())
        .env("NO_COLOR", "1")
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(4));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let s = summary(&out);
    assert_eq!(s["ended"], "interrupted", "{s}");
    assert!(s["held_out"].is_null(), "{s}");
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(
        history.starts_with("index,generation,dobc.alpha,"),
        "{history}"
    );
    assert_eq!(
        history.lines().count() as u64,
        s["evaluations"].as_u64().unwrap() + 1
    );
}

/// Candidates whose diagram does not build (the limit's `lower` above its `upper`) or whose run turns NaN
/// (sqrt of a negative number) are infeasible: recorded with their error, counted, and the search goes on to a
/// feasible best.
#[test]
fn candidates_that_do_not_build_or_turn_nan_are_infeasible_and_the_search_goes_on() {
    let out = scratch("fragile");
    let (status, text) = ctrlgraph(&[
        "optimize",
        "tests/fixtures/optimize/fragile_opt.ron",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(status, 0, "{text}");
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let (mut nan, mut unbuilt) = (0, 0);
    for l in history.lines().skip(1) {
        let f: Vec<&str> = l.splitn(8, ',').collect();
        let (kd, lo): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        // The region decides the outcome: lo > 10 does not build; kd < 1 turns NaN; the rest runs.
        if lo > 10.0 {
            unbuilt += 1;
            assert!(
                f[6] == "false"
                    && f[7].contains("error[bad-param]")
                    && f[7].contains("is above `upper`"),
                "{l}"
            );
        } else if kd < 1.0 {
            nan += 1;
            assert!(
                f[6] == "false"
                    && f[7].contains("error[non-finite]")
                    && f[7].contains("became NaN"),
                "{l}"
            );
        } else {
            assert!(f[6] == "true" && f[4].parse::<f64>().is_ok(), "{l}");
        }
    }
    assert!(
        nan >= 1 && unbuilt >= 1,
        "nan {nan}, unbuilt {unbuilt}\n{history}"
    );
    let s = summary(&out);
    assert_eq!(s["infeasible"].as_u64().unwrap(), nan + unbuilt);
    assert_eq!(s["best"]["train"]["feasible"], true, "{s}");
    assert!(
        s["best"]["params"]["kd"].as_f64().unwrap() >= 1.0
            && s["best"]["params"]["lo"].as_f64().unwrap() <= 10.0
    );
}

/// The example of docs/optimize.md is the shipped file, verbatim, and it loads.
#[test]
fn the_docs_example_is_the_shipped_file_and_loads() {
    let doc = std::fs::read_to_string(root().join("docs/optimize.md")).unwrap();
    let file =
        std::fs::read_to_string(root().join("graphs/experiments/arch2_pid_optimize.ron")).unwrap();
    let block = doc
        .split("```ron\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .unwrap();
    assert!(
        file.ends_with(block),
        "docs/optimize.md's example differs from the file:\n{block}"
    );
    let p = ctrlgraph::campaign::optimize::file::load(
        &root().join("graphs/experiments/arch2_pid_optimize.ron"),
    )
    .map_err(|d| d.render(false))
    .unwrap();
    assert_eq!(p.params.len(), 2);
    assert!(p
        .file
        .held_out_seeds
        .iter()
        .all(|s| !p.file.seeds.contains(s) && *s > 4));
}

/// When no candidate runs, the history is still written and the command fails with the first error.
#[test]
fn a_search_where_every_candidate_fails_writes_the_history_and_exits_1() {
    let out = scratch("all-nan");
    let (status, text) = ctrlgraph(&[
        "optimize",
        "tests/fixtures/optimize/all_nan.ron",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(status, 1, "{text}");
    assert!(
        text.contains("every candidate failed") && text.contains("became NaN"),
        "{text}"
    );
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert_eq!(history.lines().count(), 7, "{history}");
    assert!(
        history.lines().skip(1).all(|l| l.contains(",false,")),
        "{history}"
    );
    let s = summary(&out);
    assert!(s["best"].is_null() && s["held_out"].is_null(), "{s}");
    assert_eq!(s["infeasible"], 6);
}

/// Like `run` and `sweep`, a search holds its folder's lock: a second one into a busy folder fails at once and
/// writes nothing.
#[test]
fn a_search_into_a_folder_another_process_writes_fails_at_once() {
    let out = scratch("lock");
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join(".ctrlgraph.lock"))
        .unwrap();
    lock.try_lock().unwrap();
    std::fs::write(out.join(".ctrlgraph.lock"), "pid 4242").unwrap();
    let (status, text) = ctrlgraph(&[
        "optimize",
        "tests/fixtures/optimize/mass_spring_kd.ron",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(status, 1, "{text}");
    assert!(
        text.contains("is in use by another ctrlgraph process (pid 4242)"),
        "{text}"
    );
    assert!(!out.join("history.csv").exists() && !out.join("summary.json").exists());
    drop(lock);
}
