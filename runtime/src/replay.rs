//! The replay adapter (`ctrlgraph run FILE --io replay:DIR`): drives a controller diagram, open loop, from the pose
//! stream of a recorded run (`DIR/log.csv`, written by `ctrlgraph run` or by a flight through the ROS adapter) and
//! writes the new commands beside the recorded ones, so a new controller can be judged on yesterday's flight.
//!
//! The diagram's `Io` outputs are fed from the log's columns of the same name (`drone.pose[0]`…). A velocity the
//! log lacks (a tracker gives pose only) is estimated by backward differences of the pose, yaw unwrapped; any other
//! missing signal is an error naming the columns and how to record them. The world does not react to the new
//! commands: the comparison is of what the controller would have commanded, tick by tick.

use crate::episode::{self, Stop, Timing};
use crate::run::RunOptions;
use crate::world::replay::LogFeed;
use ctrlgraph_core::{Code, Plan, Slot};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
        crate::load::load(&opts.file, &opts.sets, opts.seed).map_err(|d| d.render(false))?;
    let mut plan = loaded.plan;
    let log_path = if dir.is_file() {
        dir.to_path_buf()
    } else {
        dir.join("log.csv")
    };
    let (mut feed, notes) = LogFeed::bind(&plan, &log_path)?;
    let log = feed.log();
    let col = |name: &str| log.columns.iter().position(|c| c == name);
    let period = plan.period();
    let io = plan.io()[0].clone();
    let cmd: Vec<(String, Slot)> = io.inputs.iter().map(|(p, s)| (p.clone(), *s)).collect();
    let out_dir = opts
        .out
        .clone()
        .unwrap_or_else(|| crate::record::default_out_dir(&format!("{}-replay", loaded.flat.name)));
    let _lock = crate::record::lock::lock_out_dir(&out_dir)?;
    // Header: t, then per command element the recorded value (if the log has it) and the new one.
    let mut header = String::from("t");
    let mut recorded: Vec<Vec<Option<usize>>> = vec![];
    for (p, s) in &cmd {
        let mut r = vec![];
        for i in 0..s.len {
            let name = format!("{}.{p}[{i}]", io.block);
            // A flight's log records the command it sent (clamped to ±1) as `sent.cmd[i]`.
            let c = col(&name).or_else(|| col(&format!("sent.{p}[{i}]")));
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
    let mut observe = |k: usize, plan: &Plan| -> Result<(), String> {
        let row = &log.rows[k];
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
        Ok(())
    };
    let ran = episode::run(
        &mut plan,
        &mut feed,
        log.rows.len(),
        &mut observe,
        Timing::Off,
    );
    if let Some(Stop::NonFinite { tick, error }) = ran.stop {
        crate::record::write_fresh(&out_dir.join("replay.csv"), text.as_bytes())?;
        return Err(format!(
            "error[{code}]: {error} (replay row {}); rows before it are in {}",
            tick + 1,
            out_dir.join("replay.csv").display(),
            code = Code::NonFinite,
        ));
    }
    crate::record::write_fresh(&out_dir.join("replay.csv"), text.as_bytes())?;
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
    crate::record::write_fresh(
        &out_dir.join("summary.json"),
        (serde_json::to_string_pretty(&summary).expect("json") + "\n").as_bytes(),
    )?;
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
