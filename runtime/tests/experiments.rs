//! Experiments end to end: `reproduce --quick` (tables complete, I% recomputed from the report's own MAEs, S9
//! averaging checked against the per-run MAEs, figures valid PNG/SVG, identical numbers on 1 and 2 threads), a
//! sharded sweep merged equal byte for byte to the unsharded one, and the replay adapter reproducing a recorded
//! flight's commands exactly. Symlinks planted where `reproduce`, `sweep`, `merge` and the dataset writer put their
//! files are replaced by regular files, never followed (their targets, outside the output folder, stay as they were).

use ctrlgraph::run::{run, RunOptions};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ctrlgraph-exp-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A CSV as header → column, rows as maps.
fn csv(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .filter(|l| !l.is_empty())
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn num(r: &HashMap<String, String>, k: &str) -> f64 {
    r[k].parse()
        .unwrap_or_else(|_| panic!("column {k}: `{}`", r[k]))
}

fn reproduce(out: &Path, threads: usize) {
    ctrlgraph::campaign::report::reproduce(
        &root().join("graphs/experiments/paper.ron"),
        out,
        true,
        threads,
        "test",
    )
    .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn reproduce_quick_end_to_end() {
    let (a, b) = (tmp("threads1"), tmp("threads2"));
    // Links planted where the report, a table, a figure and the figures folder go, all pointing outside.
    let outside = tmp("reproduce-outside");
    let planted = Planted::new(&outside);
    planted.link(&a.join("report.md"), "report.md");
    planted.link(&a.join("results.csv"), "results.csv");
    let outside_figures = outside.join("figures");
    std::fs::create_dir_all(&outside_figures).unwrap();
    std::os::unix::fs::symlink(&outside_figures, a.join("figures")).unwrap();
    std::fs::create_dir_all(b.join("figures")).unwrap();
    planted.link(&b.join("figures/mae_box.png"), "mae_box.png");
    planted.link(&b.join("figures/mae_box.svg"), "mae_box.svg");
    reproduce(&a, 1);
    reproduce(&b, 2);
    planted.assert_kept(&[
        a.join("report.md"),
        a.join("results.csv"),
        b.join("figures/mae_box.png"),
        b.join("figures/mae_box.svg"),
    ]);
    assert!(
        std::fs::symlink_metadata(a.join("figures"))
            .unwrap()
            .is_dir(),
        "the figures folder is still a link"
    );
    assert_eq!(
        std::fs::read_dir(&outside_figures).unwrap().count(),
        0,
        "figures were drawn through the planted folder link"
    );
    let ctrls = ["RLQR", "LQR", "PID", "FL"];

    // Every table has the 4 controllers × its architectures.
    let t3 = csv(&a.join("table3_gusts_turbulence.csv"));
    let t4 = csv(&a.join("table4_gusts_turbulence.csv"));
    let t5 = csv(&a.join("table5_gusts_turbulence.csv"));
    let t6 = csv(&a.join("table6_gusts_turbulence.csv"));
    let t7 = csv(&a.join("table7.csv"));
    for t in [&t3, &t4, &t5] {
        let got: Vec<&str> = t.iter().map(|r| r["controller"].as_str()).collect();
        assert_eq!(got, ctrls);
    }
    assert_eq!(
        t6.len(),
        3 * 4,
        "Table 6: arch1, arch2, arch12 × 4 controllers"
    );
    assert_eq!(t7.len(), 4 * 4, "Table 7: 4 architectures × 4 controllers");
    assert!(t7.iter().all(|r| num(r, "tick_us") > 0.0));

    // I% is S9's, computed from the MAEs in the same report.
    let std_mae: HashMap<&str, f64> = t3
        .iter()
        .map(|r| (r["controller"].as_str(), num(r, "mae_m")))
        .collect();
    for (t, arch) in [(&t4, "arch1"), (&t5, "arch2")] {
        for r in t.iter() {
            let want = 100.0 * (std_mae[r["controller"].as_str()] - num(r, "mae_m"))
                / std_mae[r["controller"].as_str()];
            assert!(
                (num(r, "i_pct") - want).abs() < 1e-9,
                "{arch} {}: {} vs {want}",
                r["controller"],
                r["i_pct"]
            );
        }
    }
    let t6_of = |arch: &str, c: &str| {
        t6.iter()
            .find(|r| r["arch"] == arch && r["controller"] == c)
            .map(|r| num(r, "i_pct"))
    };
    for r in &t4 {
        assert_eq!(t6_of("arch1", &r["controller"]), Some(num(r, "i_pct")));
    }
    // The paper's values sit beside ours (Table 3, RLQR: 0.0842 m).
    assert_eq!(num(&t3[0], "paper_mae_m"), 0.0842);

    // S9: E(i) is averaged over the seeds before the MAE, and the mean is linear, so the cell's MAE equals the mean
    // of the per-run MAEs (independently recorded in per_run.csv).
    let results = csv(&a.join("results.csv"));
    let per_run = csv(&a.join("per_run.csv"));
    assert_eq!(results.len(), 16);
    for r in &results {
        let runs: Vec<f64> = per_run
            .iter()
            .filter(|p| p["controller"] == r["controller"] && p["arch"] == r["arch"])
            .map(|p| num(p, "mae_m"))
            .collect();
        assert_eq!(runs.len(), 2);
        let mean = runs.iter().sum::<f64>() / 2.0;
        assert!((num(r, "mae_m") - mean).abs() < 1e-12, "{:?}", r);
        // The peak of the averaged error is at most the mean of the runs' peaks: at every tick the mean of the
        // errors is at most the mean of their maxima.
        let peaks: Vec<f64> = per_run
            .iter()
            .filter(|p| p["controller"] == r["controller"] && p["arch"] == r["arch"])
            .map(|p| num(p, "peak_m"))
            .collect();
        let mean_peak = peaks.iter().sum::<f64>() / peaks.len() as f64;
        assert!(
            num(r, "peak_m") > 0.0 && num(r, "peak_m") <= mean_peak + 1e-12,
            "peak {} of the averaged error, runs' peaks {peaks:?}",
            num(r, "peak_m")
        );
    }

    // Figures: valid PNG and SVG, each pair present.
    let figs: Vec<PathBuf> = std::fs::read_dir(a.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let pngs: Vec<&PathBuf> = figs
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    assert!(pngs.len() >= 13, "{} PNGs", pngs.len());
    for p in &pngs {
        let b = std::fs::read(p).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", p.display());
        assert!(b.len() > 10_000, "{} is nearly empty", p.display());
        let svg = std::fs::read_to_string(p.with_extension("svg")).unwrap();
        let body = svg.trim_start();
        assert!(
            body.starts_with("<svg") || body.starts_with("<?xml"),
            "{}",
            p.display()
        );
        assert!(svg.trim_end().ends_with("</svg>"), "{}", p.display());
    }
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    for p in &pngs {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            report.contains(&format!("figures/{name}")),
            "report.md does not show {name}"
        );
    }

    // Same seeds → identical numbers with 1 and 2 threads (Table 7 is measured time: excluded).
    for f in std::fs::read_dir(&a).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|e| e == "csv") && !p.ends_with("table7.csv") {
            let name = p.file_name().unwrap();
            assert_eq!(
                std::fs::read(&p).unwrap(),
                std::fs::read(b.join(name)).unwrap(),
                "{} differs between 1 and 2 threads",
                name.to_string_lossy()
            );
        }
    }
}

/// Files outside an output folder, with symlinks to them planted inside it where a command writes.
struct Planted {
    dir: PathBuf,
}

impl Planted {
    fn new(dir: &Path) -> Self {
        Planted {
            dir: dir.to_path_buf(),
        }
    }

    /// Plants `link` → `OUTSIDE/<target>`, a file holding "keep me <target>".
    fn link(&self, link: &Path, target: &str) {
        let t = self.dir.join(target);
        std::fs::write(&t, format!("keep me {target}")).unwrap();
        std::os::unix::fs::symlink(&t, link).unwrap();
    }

    /// Every target still holds its text, and every path in `written` is now a regular file of its own.
    fn assert_kept(&self, written: &[PathBuf]) {
        for f in std::fs::read_dir(&self.dir).unwrap() {
            let p = f.unwrap().path();
            if p.is_file() {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                assert_eq!(
                    std::fs::read_to_string(&p).unwrap(),
                    format!("keep me {name}"),
                    "{} was written through a planted link",
                    p.display()
                );
            }
        }
        for p in written {
            let meta = std::fs::symlink_metadata(p).unwrap();
            assert!(meta.is_file(), "{} is still a link", p.display());
            assert!(meta.len() > 0, "{} is empty", p.display());
        }
    }
}

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_ctrlgraph"))
}

fn ctrlgraph(args: &[&str]) -> String {
    let o = Command::new(bin())
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "ctrlgraph {args:?} failed:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn sharded_sweep_merged_equals_unsharded() {
    let d = tmp("sweep");
    let file = d.join("sweep.ron");
    let diagram = root().join("graphs/standalone/pid.ron");
    std::fs::write(
        &file,
        format!(
            r#"Sweep(
    name: "pid_radius",
    diagram: "{}",
    scenarios: ["gusts_turbulence", "nominal"],
    seeds: 2,
    grid: {{ "traj.radius": [0.3, 0.8] }},
    random: Some((samples: 2, seed: 3, params: {{ "traj.omega": Uniform(0.3, 0.6) }})),
)"#,
            diagram.display()
        ),
    )
    .unwrap();
    let f = file.to_str().unwrap();
    let all = d.join("all");
    let out = ctrlgraph(&["sweep", f, "--out", all.to_str().unwrap()]);
    assert!(out.contains("16 of 16 jobs"), "{out}");
    let mut shards = vec![];
    for k in 0..3 {
        let s = d.join(format!("s{k}"));
        ctrlgraph(&[
            "sweep",
            f,
            "--shard",
            &format!("{k}/3"),
            "--threads",
            "1",
            "--out",
            s.to_str().unwrap(),
        ]);
        shards.push(s.to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let mut args = vec!["merge", "--out", merged.to_str().unwrap()];
    args.extend(shards.iter().map(String::as_str));
    ctrlgraph(&args);
    for name in ["results.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(all.join(name)).unwrap(),
            std::fs::read(merged.join(name)).unwrap(),
            "{name}: merged shards differ from the unsharded sweep"
        );
    }
    // The grid and the samples are really applied: radius 0.8 tracks worse than 0.3 on average in gusts? Not
    // necessarily; but the points differ, so the MAEs of the same scenario and seed differ between points.
    let rows = csv(&all.join("results.csv"));
    assert_eq!(rows.len(), 16);
    let key = |r: &HashMap<String, String>| (r["traj.radius"].clone(), r["traj.omega"].clone());
    let points: std::collections::BTreeSet<_> = rows.iter().map(key).collect();
    assert_eq!(points.len(), 4);
    let maes: std::collections::BTreeSet<String> = rows
        .iter()
        .filter(|r| r["scenario"] == "nominal" && r["seed"] == "0")
        .map(|r| r["mae_m"].clone())
        .collect();
    assert_eq!(maes.len(), 4, "each point gives its own MAE");
    // A missing shard is an error naming the missing jobs.
    let o = Command::new(bin())
        .args([
            "merge",
            "--out",
            d.join("bad").to_str().unwrap(),
            &shards[0],
            &shards[1],
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("of 16 jobs missing"), "{err}");
    // ... and the shard they belong to (2 of 3, the one not given), so that its array task can be re-run.
    assert!(err.contains("shard 2/3 did not finish"), "{err}");
    let merge_err = |dirs: &[&str]| {
        let o = Command::new(bin())
            .args(["merge", "--out", d.join("bad").to_str().unwrap()])
            .args(dirs)
            .output()
            .unwrap();
        assert!(!o.status.success(), "merge of {dirs:?} succeeded");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // A shard given twice (a re-run copied beside the first) is refused, naming both folders: no duplicate rows.
    let copy = d.join("s2-again");
    std::fs::create_dir_all(&copy).unwrap();
    for name in ["results.csv", "sweep.json"] {
        std::fs::copy(d.join("s2").join(name), copy.join(name)).unwrap();
    }
    let err = merge_err(&[&shards[0], &shards[1], &shards[2], copy.to_str().unwrap()]);
    assert!(
        err.contains("appears in two shard folders") && err.contains("s2-again"),
        "{err}"
    );
    // A shard cut off while writing its results.csv (here in its last row) is refused, naming the file.
    let text = std::fs::read_to_string(copy.join("results.csv")).unwrap();
    std::fs::write(copy.join("results.csv"), &text[..text.len() - 4]).unwrap();
    let err = merge_err(&[&shards[0], &shards[1], copy.to_str().unwrap()]);
    assert!(
        err.contains("s2-again/results.csv: the last row is cut short"),
        "{err}"
    );
    // A re-run of a shard into its folder replaces it: the merge has each job once.
    ctrlgraph(&["sweep", f, "--shard", "2/3", "--out", &shards[2]]);
    let again = d.join("merged-again");
    let mut args = vec!["merge", "--out", again.to_str().unwrap()];
    args.extend(shards.iter().map(String::as_str));
    ctrlgraph(&args);
    assert_eq!(
        std::fs::read(all.join("results.csv")).unwrap(),
        std::fs::read(again.join("results.csv")).unwrap()
    );
    // A shard of an edited sweep (same name, same job count, other random seed) is refused, naming it.
    let edited = d.join("edited.ron");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("seed: 3", "seed: 12");
    std::fs::write(&edited, text).unwrap();
    let other = d.join("s2-edited");
    ctrlgraph(&[
        "sweep",
        edited.to_str().unwrap(),
        "--shard",
        "2/3",
        "--out",
        other.to_str().unwrap(),
    ]);
    let o = Command::new(bin())
        .args([
            "merge",
            "--out",
            d.join("mixed").to_str().unwrap(),
            &shards[0],
            &shards[1],
            other.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("s2-edited: not a shard of the same sweep")
            && err.contains("the sweep file differs"),
        "{err}"
    );
    assert!(
        !d.join("mixed").join("results.csv").exists(),
        "nothing merged"
    );
}

#[test]
fn sweep_merge_and_dataset_replace_planted_symlinks() {
    let d = tmp("planted");
    let outside = tmp("planted-outside");
    let planted = Planted::new(&outside);
    let file = d.join("sweep.ron");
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
    let (shard, merged) = (d.join("shard"), d.join("merged"));
    for out in [&shard, &merged] {
        std::fs::create_dir_all(out).unwrap();
        let tag = out.file_name().unwrap().to_string_lossy().into_owned();
        planted.link(&out.join("results.csv"), &format!("{tag}-results.csv"));
        planted.link(&out.join("sweep.json"), &format!("{tag}-sweep.json"));
    }
    let f = file.to_str().unwrap();
    ctrlgraph(&[
        "sweep",
        f,
        "--shard",
        "0/1",
        "--out",
        shard.to_str().unwrap(),
    ]);
    ctrlgraph(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        shard.to_str().unwrap(),
    ]);
    planted.assert_kept(&[
        shard.join("results.csv"),
        shard.join("sweep.json"),
        merged.join("results.csv"),
        merged.join("sweep.json"),
    ]);
    // The merge read the shard's real files, not the planted ones: one job, with a metric.
    let rows = csv(&merged.join("results.csv"));
    assert_eq!(rows.len(), 1);
    assert!(num(&rows[0], "mae_m").is_finite());

    // The dataset writer: `<name>.csv` and `<name>.meta.json`.
    let data = ctrlgraph::campaign::dataset::Dataset {
        name: "tiny".into(),
        input_names: vec!["x".into()],
        target_names: vec!["y".into()],
        inputs: vec![vec![1.0], vec![2.0]],
        targets: vec![vec![0.5], vec![0.25]],
        test: vec![false, true],
        info: serde_json::json!({}),
    };
    let out = d.join("dataset");
    std::fs::create_dir_all(&out).unwrap();
    planted.link(&out.join("tiny.csv"), "tiny.csv");
    planted.link(&out.join("tiny.meta.json"), "tiny.meta.json");
    let csv_path = data.write(&out).unwrap();
    planted.assert_kept(&[csv_path.clone(), out.join("tiny.meta.json")]);
    assert_eq!(std::fs::read_to_string(&csv_path).unwrap(), data.to_csv());
}

#[test]
fn replay_reproduces_the_recorded_commands() {
    let d = tmp("replay");
    let rec = d.join("flight");
    let opts = RunOptions {
        file: root().join("graphs/standalone/rlqr.ron"),
        scenario: Some("gusts_turbulence".into()),
        seed: 4,
        runs: 1,
        duration: Some(5.0),
        sets: vec![],
        out: Some(rec.clone()),
        record: true,
        probes: vec!["drone.vel".into(), "drone.cmd".into()],
        changes: None,
    };
    run(&opts).unwrap();
    // The same controller on its own recorded pose and velocity commands exactly what it commanded in flight.
    let same = d.join("same");
    let o = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        &format!("replay:{}", rec.display()),
        "--out",
        same.to_str().unwrap(),
    ]);
    assert!(o.contains("RMS difference 0.0000"), "{o}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(same.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["cmd_max_abs_difference"].as_f64(), Some(0.0));
    assert_eq!(s["ticks"].as_u64(), Some(500));
    let rows = csv(&same.join("replay.csv"));
    assert_eq!(rows.len(), 500);
    assert!(
        rows[0].contains_key("recorded.drone.cmd[0]") && rows[0].contains_key("new.drone.cmd[3]")
    );
    // Another controller on the same flight commands something else, and the difference is reported.
    let pid = d.join("pid");
    let o = ctrlgraph(&[
        "run",
        "graphs/standalone/pid.ron",
        "--io",
        &format!("replay:{}", rec.display()),
        "--out",
        pid.to_str().unwrap(),
    ]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(pid.join("summary.json")).unwrap()).unwrap();
    assert!(s["cmd_rms_difference"].as_f64().unwrap() > 1e-3, "{o}");
    // A log without the pose is an error that says what to record.
    let bad = d.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("log.csv"), "t,x\n0,1\n0.01,2\n").unwrap();
    let o = Command::new(bin())
        .args([
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            &format!("replay:{}", bad.display()),
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("drone.pose[0]") && err.contains("--probe drone.pose"),
        "{err}"
    );
}
