//! `run --changes` (docs/tuning.md): timed parameter changes applied at tick boundaries, recorded in
//! `changes.ron`, replayed bit for bit; refusals at load (`bad-changes`, the file and the parameter named) and at
//! run time (the block's reason recorded, the run going on with the old value).

mod common;

use common::{ctrlgraph, scratch, summary};
use std::path::Path;

const PID: &str = "graphs/standalone/pid.ron";
const CHANGES: &str = "graphs/tuning/pid_gains.ron";

fn run(args: &[&str]) -> String {
    let (status, out) = ctrlgraph(args);
    assert_eq!(status, 0, "ctrlgraph {}:\n{out}", args.join(" "));
    out
}

fn log(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("log.csv"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect()
}

#[test]
fn changes_apply_at_their_tick_and_the_record_replays_bit_for_bit() {
    let d = scratch("replay");
    let (plain, tuned, replayed) = (d.join("plain"), d.join("tuned"), d.join("replayed"));
    let base = [PID, "--scenario", "gusts", "--duration", "8"];
    run(&[&["run"], &base[..], &["--out", plain.to_str().unwrap()]].concat());
    run(&[
        &["run"],
        &base[..],
        &["--changes", CHANGES, "--out", tuned.to_str().unwrap()],
    ]
    .concat());
    let record = std::fs::read_to_string(tuned.join("changes.ron")).unwrap();
    assert!(
        record.contains("(t: 2.0, tick: 200, set: {\"ctrl.kp\": [0.6, 0.6, 3.0, 1.0]}),")
            && record.contains(
                "(t: 5.0, tick: 500, set: {\"ctrl.kd\": [0.8, 0.8, 0.4, 1.0], \"ctrl.kp\": [0.8, 0.8, 3.0, 1.0]}),"
            ),
        "{record}"
    );
    let s = summary(&tuned);
    assert_eq!(s["changes"]["applied"], 3);
    assert_eq!(s["changes"]["refused"].as_array().unwrap().len(), 0);
    // The changes file is one of the run's inputs.
    assert!(s["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .any(|i| i["path"] == CHANGES && i["role"] == "changes"));

    let (p, t) = (log(&plain), log(&tuned));
    // Row k + 1 is tick k (after the header): identical before tick 200, different from it on.
    assert_eq!(p[..201], t[..201]);
    assert_ne!(p[201], t[201]);

    let rec = tuned.join("changes.ron");
    run(&[
        &["run"],
        &base[..],
        &[
            "--changes",
            rec.to_str().unwrap(),
            "--out",
            replayed.to_str().unwrap(),
        ],
    ]
    .concat());
    assert_eq!(
        t,
        log(&replayed),
        "replaying changes.ron gives the same log"
    );
}

#[test]
fn a_change_the_block_refuses_is_recorded_and_the_run_goes_on() {
    let d = scratch("refused");
    let diagram = d.join("sat.ron");
    std::fs::write(
        &diagram,
        "Diagram(name: \"sat\", period: 0.1, blocks: { \"src\": Sine(amplitude: 2.0, frequency_hz: 1.0), \
         \"sat\": Saturation(lower: -1.0, upper: 1.0) }, wires: [(\"src.y\", \"sat.u\")], probes: [\"sat.y\"])",
    )
    .unwrap();
    let changes = d.join("changes.ron");
    // At 0.3 s: a lower limit above the upper one, refused. At 0.5 s: both limits raised together; the lower one
    // alone would be above the old upper, and is applied after it.
    std::fs::write(
        &changes,
        "Changes([(t: 0.3, set: {\"sat.lower\": 1.5}), (t: 0.5, set: {\"sat.lower\": 1.5, \"sat.upper\": 2.0})])",
    )
    .unwrap();
    let out = d.join("out");
    run(&[
        "run",
        diagram.to_str().unwrap(),
        "--duration",
        "1",
        "--changes",
        changes.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    let refused = s["changes"]["refused"].as_array().unwrap();
    assert_eq!(refused.len(), 1, "{s}");
    assert_eq!(
        refused[0],
        "tick 3: `sat.lower`: `lower` (1.5) would be above `upper` (1) at element 0"
    );
    assert_eq!(s["changes"]["applied"], 2);
    let rows = log(&out);
    let y = |k: usize| -> f64 { rows[k + 1].split(',').nth(1).unwrap().parse().unwrap() };
    // Tick 3 kept the old limits; from tick 5 the output is held in [1.5, 2].
    assert!(y(3) <= 1.0);
    for k in 5..10 {
        assert!((1.5..=2.0).contains(&y(k)), "tick {k}: {}", y(k));
    }
    let record = std::fs::read_to_string(out.join("changes.ron")).unwrap();
    assert!(
        record.contains(
            "// refused at tick 3: `sat.lower`: `lower` (1.5) would be above `upper` (1)"
        ) && record.contains("(t: 0.5, tick: 5, set: {\"sat.lower\": 1.5, \"sat.upper\": 2.0}),"),
        "{record}"
    );
}

#[test]
fn changes_are_refused_for_flights() {
    let (status, out) = ctrlgraph(&[
        "run",
        PID,
        "--io",
        "simflight",
        "--changes",
        CHANGES,
        "--no-log",
    ]);
    assert_eq!(status, 2, "{out}");
    assert!(
        out.contains("`--changes` applies timed changes to a simulated run (`--io sim`)"),
        "{out}"
    );
}

#[test]
fn a_change_outside_the_diagrams_bounds_is_refused_at_load() {
    let d = scratch("bounds");
    let text = std::fs::read_to_string(common::root().join(PID))
        .unwrap()
        .replace(
            "    probes: [",
            "    tunable: {\"ctrl.kp\": (min: 0.0, max: [1.0, 1.0, 5.0, 2.0])},\n    probes: [",
        );
    assert!(text.contains("tunable:"));
    let diagram = d.join("pid_bounded.ron");
    std::fs::write(&diagram, text).unwrap();
    let changes = d.join("too_high.ron");
    std::fs::write(
        &changes,
        "Changes([(t: 1.0, set: {\"ctrl.kp\": [1.5, 0.6, 3.0, 1.0]})])",
    )
    .unwrap();
    let out = d.join("out");
    let (status, text) = ctrlgraph(&[
        "run",
        diagram.to_str().unwrap(),
        "--scenario",
        "gusts",
        "--changes",
        changes.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(status, 1, "{text}");
    assert!(
        text.contains("error[bad-changes]")
            && text.contains("`ctrl.kp` element 0 is 1.5, outside the diagram's bounds [0, 1]"),
        "{text}"
    );
    assert!(!out.exists());
    // The shipped changes stay inside the bounds.
    run(&[
        "run",
        diagram.to_str().unwrap(),
        "--scenario",
        "gusts",
        "--duration",
        "6",
        "--changes",
        CHANGES,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(summary(&out)["changes"]["applied"], 3);
}

/// `diagram` for 3 s of the gusts scenario without and with `--changes changes`, in `d`: the two logs' lines and
/// the tuned run's summary.
fn plain_and_tuned(
    d: &Path,
    diagram: &str,
    changes: &Path,
) -> (Vec<String>, Vec<String>, serde_json::Value) {
    let (plain, tuned) = (d.join("plain"), d.join("tuned"));
    let base = [diagram, "--scenario", "gusts", "--duration", "3"];
    run(&[&["run"], &base[..], &["--out", plain.to_str().unwrap()]].concat());
    run(&[
        &["run"],
        &base[..],
        &[
            "--changes",
            changes.to_str().unwrap(),
            "--out",
            tuned.to_str().unwrap(),
        ],
    ]
    .concat());
    (log(&plain), log(&tuned), summary(&tuned))
}

#[test]
fn the_weights_of_the_recursive_lqr_change_its_next_riccati_step() {
    let d = scratch("lqr");
    let changes = d.join("r.ron");
    std::fs::write(
        &changes,
        "Changes([(t: 1.0, set: {\"ctrl.r\": [0.05, 0.05, 0.05, 0.05]}), \
         (t: 2.0, set: {\"ctrl.r\": [0.0, 0.05, 0.05, 0.05]})])",
    )
    .unwrap();
    let (p, t, s) = plain_and_tuned(&d, "graphs/standalone/lqr.ron", &changes);
    assert_eq!(p[..101], t[..101]);
    assert_ne!(p[101], t[101]);
    assert_eq!(s["changes"]["applied"], 1);
    assert_eq!(
        s["changes"]["refused"][0],
        "tick 200: `ctrl.r`: `r` entries must be positive (R ≻ 0)"
    );
}

#[test]
fn the_weights_of_the_robust_lqr_change_its_next_step() {
    let d = scratch("rlqr");
    let changes = d.join("q.ron");
    std::fs::write(
        &changes,
        "Changes([(t: 1.0, set: {\"ctrl.q\": [5.0, 5.0, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0]}), \
         (t: 2.0, set: {\"ctrl.q\": [-1.0, 5.0, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0]})])",
    )
    .unwrap();
    // Q enters P_i, which the update of tick 100 computes: the gain of tick 101 is the first to use it (R enters
    // the gain itself, so the RecursiveLqr test above sees its change at tick 100).
    let (p, t, s) = plain_and_tuned(&d, "graphs/standalone/rlqr.ron", &changes);
    assert_eq!(p[..102], t[..102]);
    assert_ne!(p[102], t[102]);
    assert_eq!(s["changes"]["applied"], 1);
    assert_eq!(
        s["changes"]["refused"][0],
        "tick 200: `ctrl.q`: `q` entries must be zero or positive (Q ⪰ 0)"
    );
}
