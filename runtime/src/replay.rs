//! The replay adapter (`ctrlgraph run FILE --io replay:DIR`): drives a controller diagram, open loop, from the pose
//! stream of a recorded run (`DIR/log.csv`, written by `ctrlgraph run` or by a flight through the ROS adapter) and
//! writes the new commands beside the recorded ones, so a new controller can be judged on yesterday's flight.
//!
//! The diagram's `Io` outputs are fed from the log's columns of the same name (`drone.pose[0]`…). A velocity the
//! log lacks (a tracker gives pose only) is estimated by backward differences of the pose, yaw unwrapped; any other
//! missing signal is an error naming the columns and how to record them. The world does not react to the new
//! commands: the comparison is of what the controller would have commanded, tick by tick.

use crate::run::RunOptions;
use ctrlgraph_core::{Diagnostic, Diagnostics, Slot};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A recorded log: column names and rows.
struct Log {
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn read_log(path: &Path) -> Result<Log, String> {
    let text = ctrlgraph_core::files::read_bounded(path, 4 << 30)
        .map_err(|e| format!("cannot read the recorded log {}: {e}", path.display()))?;
    let text = String::from_utf8_lossy(&text);
    let mut lines = text.lines();
    let columns: Vec<String> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file", path.display()))?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    if columns.first().map(String::as_str) != Some("t") {
        return Err(format!(
            "{}: the first column must be `t` (a ctrlgraph log.csv)",
            path.display()
        ));
    }
    let mut rows = vec![];
    for (i, l) in lines.enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let r: Vec<f64> = l
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}:{}: not a number ({e})", path.display(), i + 2))?;
        if r.len() != columns.len() {
            return Err(format!(
                "{}:{}: {} values for {} columns",
                path.display(),
                i + 2,
                r.len(),
                columns.len()
            ));
        }
        rows.push(r);
    }
    if rows.is_empty() {
        return Err(format!("{}: no rows", path.display()));
    }
    Ok(Log { columns, rows })
}

/// Where each `Io` output comes from.
enum Source {
    Columns(Vec<usize>),
    /// Backward difference of these pose columns (yaw unwrapped for the 4th).
    Differenced(Vec<usize>),
}

/// What the replay produced.
pub struct ReplayResult {
    /// Output folder.
    pub out_dir: PathBuf,
    /// One-line summary.
    pub line: String,
}

/// Runs `opts.file` against the log in `dir`.
pub fn run(opts: &RunOptions, dir: &Path) -> Result<ReplayResult, String> {
    let loaded =
        crate::run::load(&opts.file, &opts.sets, opts.seed).map_err(|d| d.render(false))?;
    let mut plan = loaded.plan;
    let log_path = if dir.is_file() {
        dir.to_path_buf()
    } else {
        dir.join("log.csv")
    };
    let log = read_log(&log_path)?;
    let col = |name: &str| log.columns.iter().position(|c| c == name);
    let bindings = plan.io().to_vec();
    let [io] = bindings.as_slice() else {
        return Err(Diagnostics(vec![Diagnostic::new(
            "io-binding",
            format!(
                "--io replay: the diagram needs exactly one `Io` block, it has {}",
                bindings.len()
            ),
        )])
        .render(false));
    };
    // Outputs of the Io block (signals entering the diagram) are fed from the log.
    let mut feeds: Vec<(Slot, Source)> = vec![];
    let mut notes = vec![];
    for (port, slot) in &io.outputs {
        let names: Vec<String> = (0..slot.len)
            .map(|i| format!("{}.{port}[{i}]", io.block))
            .collect();
        let idx: Option<Vec<usize>> = names.iter().map(|n| col(n)).collect();
        match idx {
            Some(c) => feeds.push((*slot, Source::Columns(c))),
            None if port == "vel" => {
                let pose: Option<Vec<usize>> = (0..slot.len)
                    .map(|i| col(&format!("{}.pose[{i}]", io.block)))
                    .collect();
                match pose {
                    Some(p) => {
                        notes.push(format!(
                            "`{}.vel` estimated by differencing the recorded pose",
                            io.block
                        ));
                        feeds.push((*slot, Source::Differenced(p)));
                    }
                    None => return Err(missing(&log_path, &io.block, port, &names)),
                }
            }
            None => return Err(missing(&log_path, &io.block, port, &names)),
        }
    }
    let period = plan.period();
    let dt_log = if log.rows.len() > 1 {
        log.rows[1][0] - log.rows[0][0]
    } else {
        period
    };
    if (dt_log - period).abs() > 1e-9 * period.max(1.0) {
        return Err(format!(
            "{}: the log's period is {dt_log} s, the diagram's is {period} s; replay needs the same period",
            log_path.display()
        ));
    }
    let cmd: Vec<(String, Slot)> = io.inputs.iter().map(|(p, s)| (p.clone(), *s)).collect();
    let out_dir = opts
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-replay", loaded.flat.name)));
    std::fs::create_dir_all(&out_dir)
        .map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    // Header: t, then per command element the recorded value (if the log has it) and the new one.
    let mut header = String::from("t");
    let mut recorded: Vec<Vec<Option<usize>>> = vec![];
    for (p, s) in &cmd {
        let mut r = vec![];
        for i in 0..s.len {
            let name = format!("{}.{p}[{i}]", io.block);
            let c = col(&name);
            if c.is_some() {
                let _ = write!(header, ",recorded.{name}");
            }
            let _ = write!(header, ",new.{name}");
            r.push(c);
        }
        recorded.push(r);
    }
    let mut text = header + "\n";
    let (mut sq, mut n, mut max_diff) = (0.0f64, 0usize, 0.0f64);
    let mut prev_pose: Vec<Option<Vec<f64>>> = vec![None; feeds.len()];
    let mut vbuf = vec![];
    for (k, row) in log.rows.iter().enumerate() {
        for (fi, (slot, src)) in feeds.iter().enumerate() {
            match src {
                Source::Columns(c) => {
                    vbuf.clear();
                    vbuf.extend(c.iter().map(|&i| row[i]));
                }
                Source::Differenced(c) => {
                    let now: Vec<f64> = c.iter().map(|&i| row[i]).collect();
                    vbuf.clear();
                    match &prev_pose[fi] {
                        Some(p) => vbuf.extend(now.iter().zip(p).enumerate().map(|(j, (a, b))| {
                            let mut d = a - b;
                            if j == 3 {
                                d = (d + std::f64::consts::PI)
                                    .rem_euclid(2.0 * std::f64::consts::PI)
                                    - std::f64::consts::PI;
                            }
                            d / period
                        })),
                        None => vbuf.extend(std::iter::repeat_n(0.0, now.len())),
                    }
                    prev_pose[fi] = Some(now);
                }
            }
            plan.write(*slot, &vbuf);
        }
        plan.output_phase();
        if let Err(nf) = plan.check_finite() {
            std::fs::write(out_dir.join("replay.csv"), &text).map_err(|e| e.to_string())?;
            return Err(format!(
                "error[non-finite]: {nf} (replay row {}); rows before it are in {}",
                k + 1,
                out_dir.join("replay.csv").display()
            ));
        }
        let _ = write!(text, "{}", row[0]);
        for ((_, s), rec) in cmd.iter().zip(&recorded) {
            let new = plan.read(*s);
            for (i, r) in rec.iter().enumerate() {
                if let Some(c) = r {
                    let _ = write!(text, ",{}", row[*c]);
                    let d = new[i] - row[*c];
                    sq += d * d;
                    n += 1;
                    max_diff = max_diff.max(d.abs());
                }
                let _ = write!(text, ",{}", new[i]);
            }
        }
        text.push('\n');
        plan.update_phase();
    }
    std::fs::write(out_dir.join("replay.csv"), &text)
        .map_err(|e| format!("cannot write {}: {e}", out_dir.join("replay.csv").display()))?;
    let rms = if n > 0 {
        Some((sq / n as f64).sqrt())
    } else {
        None
    };
    let summary = json!({
        "diagram": loaded.flat.name,
        "file": opts.file.display().to_string(),
        "io": "replay",
        "replayed_log": log_path.display().to_string(),
        "ticks": log.rows.len(),
        "period_s": period,
        "notes": notes,
        "cmd_rms_difference": rms,
        "cmd_max_abs_difference": if n > 0 { Some(max_diff) } else { None },
    });
    std::fs::write(
        out_dir.join("summary.json"),
        serde_json::to_string_pretty(&summary).expect("json") + "\n",
    )
    .map_err(|e| format!("cannot write summary.json: {e}"))?;
    let mut line = format!(
        "{} replayed on {} ({} ticks, open loop)",
        loaded.flat.name,
        log_path.display(),
        log.rows.len()
    );
    match rms {
        Some(r) => {
            let _ = write!(
                line,
                ": new vs recorded command RMS difference {r:.4}, max {max_diff:.4}"
            );
        }
        None => line.push_str(": the log has no recorded command to compare with"),
    }
    for nt in &notes {
        let _ = write!(line, "; {nt}");
    }
    let _ = write!(line, " → {}", out_dir.join("replay.csv").display());
    Ok(ReplayResult { out_dir, line })
}

fn missing(log: &Path, block: &str, port: &str, names: &[String]) -> String {
    Diagnostics(vec![Diagnostic::new(
        "io-binding",
        format!(
            "--io replay: {} has no columns {} for `{block}.{port}`",
            log.display(),
            names.join(", ")
        ),
    )
    .hint(format!(
        "record the run with the signal probed, e.g. `ctrlgraph run … --probe {block}.{port}`, or add it to the diagram's `probes`"
    ))])
    .render(false)
}
