//! A recorded log as the world (`--io replay:DIR`): each tick, the diagram's `Io` outputs are fed from the log's
//! row of that tick, columns of the same name (`drone.pose[0]`…). A velocity the log lacks (a tracker gives pose
//! only) is estimated by backward differences of the pose, yaw unwrapped; any other missing signal is an error
//! naming the columns and how to record them. The log does not react to the diagram's commands (open loop).

use super::Adapter;
use ctrlgraph_core::{Code, Diagnostic, Diagnostics, Plan, Slot};
use std::path::Path;
use std::rc::Rc;

/// A recorded log: column names and rows.
pub struct Log {
    /// Column names (`t` first).
    pub columns: Vec<String>,
    /// Rows of values, one per tick.
    pub rows: Vec<Vec<f64>>,
}

/// Reads a ctrlgraph `log.csv`.
pub fn read_log(path: &Path) -> Result<Log, String> {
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
    // A flight's log (it has a `state` column) also holds the rows of take-off, failsafe and landing, in which the
    // diagram did not tick and `t` stands still: replay the flying ticks only, where `t` advances.
    if columns.iter().any(|c| c == "state") && rows.len() > 1 {
        let mut kept = Vec::with_capacity(rows.len());
        for k in 1..rows.len() {
            if rows[k][0] > rows[k - 1][0] {
                kept.push(rows[k].clone());
            }
        }
        rows = kept;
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

/// The log bound to a diagram's `Io` block.
pub struct LogFeed {
    log: Rc<Log>,
    feeds: Vec<(Slot, Source)>,
    prev_pose: Vec<Option<Vec<f64>>>,
    vbuf: Vec<f64>,
    row: usize,
    period: f64,
}

impl LogFeed {
    /// Binds the plan's one `Io` block to the log at `log_path`; also returns notes on estimated signals.
    pub fn bind(plan: &Plan, log_path: &Path) -> Result<(LogFeed, Vec<String>), String> {
        let log = Rc::new(read_log(log_path)?);
        let col = |name: &str| log.columns.iter().position(|c| c == name);
        let bindings = plan.io();
        let [io] = bindings else {
            return Err(Diagnostics(vec![Diagnostic::new(
                Code::IoBinding,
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
                        None => {
                            let absent: Vec<String> =
                                names.iter().filter(|n| col(n).is_none()).cloned().collect();
                            return Err(missing(log_path, &io.block, port, &absent));
                        }
                    }
                }
                None => {
                    // Name only the columns that are really absent.
                    let absent: Vec<String> =
                        names.iter().filter(|n| col(n).is_none()).cloned().collect();
                    return Err(missing(log_path, &io.block, port, &absent));
                }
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
        let n = feeds.len();
        Ok((
            LogFeed {
                log,
                feeds,
                prev_pose: vec![None; n],
                vbuf: vec![],
                row: 0,
                period,
            },
            notes,
        ))
    }

    /// The log (shared with whoever compares the new commands with the recorded ones).
    pub fn log(&self) -> Rc<Log> {
        Rc::clone(&self.log)
    }
}

impl Adapter for LogFeed {
    fn sense(&mut self, plan: &mut Plan) {
        let Some(row) = self.log.rows.get(self.row) else {
            return;
        };
        let period = self.period;
        for (fi, (slot, src)) in self.feeds.iter().enumerate() {
            let vbuf = &mut self.vbuf;
            match src {
                Source::Columns(c) => {
                    vbuf.clear();
                    vbuf.extend(c.iter().map(|&i| row[i]));
                }
                Source::Differenced(c) => {
                    let now: Vec<f64> = c.iter().map(|&i| row[i]).collect();
                    vbuf.clear();
                    match &self.prev_pose[fi] {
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
                    self.prev_pose[fi] = Some(now);
                }
            }
            plan.write(*slot, vbuf);
        }
    }

    fn act(&mut self, _plan: &Plan) {
        self.row += 1;
    }

    fn describe(&self) -> String {
        format!("replay: {} recorded rows", self.log.rows.len())
    }
}

fn missing(log: &Path, block: &str, port: &str, names: &[String]) -> String {
    Diagnostics(vec![Diagnostic::new(
        Code::IoBinding,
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
