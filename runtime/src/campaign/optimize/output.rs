//! What `optimize` writes into its folder: `history.csv` (every evaluation), `best.sets` (the best values as
//! `--set` arguments), `<diagram>_best.ron` (the diagram with them written in, where the targets are in its
//! top-level file), `summary.json`, and `convergence.png` / `.svg`.
//!
//! history.csv holds only what the search computed (no timing), with every number written exactly (`{:?}`, the
//! shortest text that reads back to the same f64), so two runs with one seed give the same file byte for byte.

use super::eval::Evaluation;
use super::file::Problem;
use super::{Outcome, Record};
use crate::campaign::figures::{self, Series};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// history.csv: index, generation, the parameter values, objective (empty when failed), the value the
/// algorithm saw (objective + penalty), feasible, error.
pub fn history_csv(p: &Problem, history: &[Record]) -> String {
    let mut t = String::from("index,generation");
    for (k, _) in &p.params {
        let _ = write!(t, ",{}", csv_field(k));
    }
    t.push_str(",objective,penalised,feasible,error\n");
    for r in history {
        let _ = write!(t, "{},{}", r.index, r.generation);
        for x in &r.eval.x {
            let _ = write!(t, ",{x:?}");
        }
        let e = &r.eval;
        let objective = e.objective.map_or(String::new(), |o| format!("{o:?}"));
        let penalised = if e.failed() {
            String::new()
        } else {
            format!("{:?}", e.value)
        };
        let error = e.error.as_deref().map_or(String::new(), csv_field);
        let _ = writeln!(t, ",{objective},{penalised},{},{error}", e.feasible());
    }
    t
}

/// best.sets: one `--set target=value` per line, for `ctrlgraph run D.ron $(cat best.sets)`.
pub fn best_sets(p: &Problem, x: &[f64]) -> String {
    p.params
        .iter()
        .zip(x)
        .map(|((k, _), v)| format!("--set {k}={v:?}\n"))
        .collect()
}

/// Writes every output into `out` (created); returns the files written.
pub fn write(p: &Problem, o: &Outcome, out: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    // An earlier search's outputs go first: its best.sets must not outlive a search without a best, and
    // summary.json, written last, marks a folder whose writing finished.
    for name in ["summary.json", "best.sets", &patched_name(p)] {
        match std::fs::remove_file(out.join(name)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(format!("cannot replace {}: {e}", out.join(name).display()))
            }
            _ => {}
        }
    }
    let mut files = vec![];
    let mut put = |name: &str, text: &str| -> Result<(), String> {
        let f = out.join(name);
        crate::record::write_fresh(&f, text.as_bytes())?;
        files.push(f);
        Ok(())
    };
    put("history.csv", &history_csv(p, &o.history))?;
    let mut patched = Value::Null;
    if let Some(b) = o.best {
        let x = &o.history[b].eval.x;
        put("best.sets", &best_sets(p, x))?;
        patched = match patched_diagram(p, x) {
            Ok((name, text)) => {
                put(&name, &text)?;
                json!(name)
            }
            Err(why) => json!({ "not_written": why }),
        };
    }
    let figures = figure(o, &out.join("convergence"))?;
    let summary = summary(p, o, patched);
    put(
        "summary.json",
        &(serde_json::to_string_pretty(&summary).expect("plain data") + "\n"),
    )?;
    files.extend(figures);
    Ok(files)
}

/// The diagram's text with the best values written in, and its file name (`<stem>_best.ron`); checked by loading
/// it in place of the original (relative paths in it resolve against the original's folder).
fn patched_diagram(p: &Problem, x: &[f64]) -> Result<(String, String), String> {
    let text = std::fs::read_to_string(&p.diagram)
        .map_err(|e| format!("cannot read {}: {e}", p.diagram.display()))?;
    let values: Vec<(String, String)> = p
        .params
        .iter()
        .zip(x)
        .map(|((k, _), v)| (k.clone(), format!("{v:?}")))
        .collect();
    let patched = super::patch::patch(&text, &values)?;
    let overrides = ctrlgraph_core::Overrides::parse(&p.file.sets).map_err(|d| d.to_string())?;
    let flat =
        ctrlgraph_core::flatten::load_str(&p.diagram, &patched, &overrides).map_err(|d| {
            format!(
                "the patched diagram does not load: {}",
                ctrlgraph_core::Diagnostics(d).render(false)
            )
        })?;
    ctrlgraph_core::plan::build(&flat, &crate::load::registry(), 0).map_err(|d| {
        format!(
            "the patched diagram does not build: {}",
            ctrlgraph_core::Diagnostics(d).render(false)
        )
    })?;
    let mut head = format!(
        "// {} with the best values of `ctrlgraph optimize {}` written in.\n",
        p.diagram.display(),
        p.path.display()
    );
    if flat.files.len() > 1 {
        let _ = writeln!(
            head,
            "// It names other files relative to {}: copy it there to run it.",
            p.diagram
                .parent()
                .map_or(".".into(), |d| d.display().to_string())
        );
    }
    Ok((patched_name(p), head + &patched))
}

/// `<diagram stem>_best.ron`.
fn patched_name(p: &Problem) -> String {
    let stem = p
        .diagram
        .file_stem()
        .map_or("diagram".into(), |s| s.to_string_lossy().into_owned());
    format!("{stem}_best.ron")
}

fn params_json(p: &Problem, x: &[f64]) -> Map<String, Value> {
    p.params
        .iter()
        .zip(x)
        .map(|((k, _), v)| (k.clone(), json!(v)))
        .collect()
}

fn eval_json(e: &Evaluation) -> Value {
    json!({
        "objective": e.objective,
        "penalised": (!e.failed()).then_some(e.value),
        "feasible": e.feasible(),
        "error": e.error,
    })
}

fn summary(p: &Problem, o: &Outcome, patched: Value) -> Value {
    let best = o.best.map(|b| &o.history[b]);
    json!({
        "name": p.file.name,
        "file": p.path.display().to_string(),
        "diagram": p.diagram.display().to_string(),
        "algorithm": format!("{:?}", p.file.algorithm),
        "optimizer_seed": p.file.seed,
        "scenarios": p.scenarios.iter().map(|s| s.as_ref().map(|s| s.name.clone())).collect::<Vec<_>>(),
        "train_seeds": p.file.seeds,
        "held_out_seeds": p.file.held_out_seeds,
        "evaluations": o.history.len(),
        "generations": o.history.last().map_or(0, |r| r.generation + 1),
        "infeasible": o.history.iter().filter(|r| r.eval.failed()).count(),
        "constraint_violations": o.history.iter().filter(|r| !r.eval.failed() && r.eval.violation > 0.0).count(),
        "ended": o.ended.name(),
        "best": best.map(|r| json!({
            "index": r.index,
            "params": params_json(p, &r.eval.x),
            "train": eval_json(&r.eval),
        })),
        "train_objective": best.and_then(|r| r.eval.objective),
        "held_out_objective": o.held_out.as_ref().and_then(|e| e.objective),
        "held_out": o.held_out.as_ref().map(eval_json),
        "start": o.start.as_ref().map(|(train, held)| json!({
            "params": params_json(p, &train.x),
            "train": eval_json(train),
            "held_out": eval_json(held),
        })),
        "patched_diagram": patched,
        "threads": o.threads,
        "wall_s": o.wall_s,
    })
}

/// convergence.png / .svg: each evaluation's objective (those that ran) and the best so far, against the index.
fn figure(o: &Outcome, stem: &Path) -> Result<[PathBuf; 2], String> {
    let ran: Vec<&Record> = o.history.iter().filter(|r| !r.eval.failed()).collect();
    let each: Vec<(f64, f64)> = ran.iter().map(|r| (r.index as f64, r.eval.value)).collect();
    let mut best = f64::INFINITY;
    let so_far: Vec<(f64, f64)> = ran
        .iter()
        .map(|r| {
            best = best.min(r.eval.value);
            (r.index as f64, best)
        })
        .collect();
    figures::lines(
        stem,
        "Objective per evaluation",
        "evaluation",
        "objective (+ penalty)",
        &[
            Series {
                label: "evaluation".into(),
                points: each,
            },
            Series {
                label: "best so far".into(),
                points: so_far,
            },
        ],
    )
}
