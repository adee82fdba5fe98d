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
    // The first row never advances (nothing before it); a row is kept when its `t` exceeds the previous row's,
    // kept or not. `retain` moves the kept rows down in place: a long flight's log is not copied.
    if columns.iter().any(|c| c == "state") && rows.len() > 1 {
        let mut prev: Option<f64> = None;
        rows.retain(|r| {
            let advances = prev.is_some_and(|p| r[0] > p);
            prev = Some(r[0]);
            advances
        });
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
    /// Per feed, the pose of the previous tick (a differenced feed's; empty for the others), sized at binding.
    prev_pose: Vec<Vec<f64>>,
    /// Whether `prev_pose` holds a tick yet (the first tick's velocity is 0).
    have_prev: bool,
    /// One feed's values of this tick, sized at binding for the widest feed: `sense` allocates nothing.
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
        let prev_pose = feeds
            .iter()
            .map(|(_, src)| match src {
                Source::Differenced(c) => vec![0.0; c.len()],
                Source::Columns(_) => vec![],
            })
            .collect();
        let widest = feeds.iter().map(|(s, _)| s.len).max().unwrap_or(0);
        Ok((
            LogFeed {
                log,
                feeds,
                prev_pose,
                have_prev: false,
                vbuf: Vec::with_capacity(widest),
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
        let have_prev = self.have_prev;
        let vbuf = &mut self.vbuf;
        for ((slot, src), prev) in self.feeds.iter().zip(&mut self.prev_pose) {
            vbuf.clear();
            match src {
                Source::Columns(c) => vbuf.extend(c.iter().map(|&i| row[i])),
                Source::Differenced(c) => {
                    for (j, (&i, p)) in c.iter().zip(prev.iter_mut()).enumerate() {
                        let now = row[i];
                        // The first tick has no previous pose: velocity 0.
                        vbuf.push(if have_prev {
                            let mut d = now - *p;
                            if j == 3 {
                                // Yaw: the step wrapped into [-π, π), so a crossing of ±π is a small step.
                                d = (d + std::f64::consts::PI)
                                    .rem_euclid(2.0 * std::f64::consts::PI)
                                    - std::f64::consts::PI;
                            }
                            d / period
                        } else {
                            0.0
                        });
                        *p = now;
                    }
                }
            }
            plan.write(*slot, vbuf);
        }
        self.have_prev = true;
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Wraps an angle into [-π, π), as a tracker records yaw.
    fn wrap(a: f64) -> f64 {
        (a + PI).rem_euclid(2.0 * PI) - PI
    }

    /// A flight's log: three take-off rows at t = 0 (`t` stands still), then ten flying ticks of a pose moving at
    /// (2, -1, 0) m/s, yaw turning at 5 rad/s from 3 rad (so it crosses ±π on the way).
    fn flight_log(path: &Path) {
        let mut text =
            String::from("t,drone.pose[0],drone.pose[1],drone.pose[2],drone.pose[3],state\n");
        let pose = |t: f64| [2.0 * t, -t, 1.0, wrap(3.0 + 5.0 * t)];
        for _ in 0..3 {
            let p = pose(0.0);
            text.push_str(&format!("0,{},{},{},{},1\n", p[0], p[1], p[2], p[3]));
        }
        for k in 1..=10 {
            let t = k as f64 * 0.01;
            let p = pose(t);
            text.push_str(&format!("{t},{},{},{},{},2\n", p[0], p[1], p[2], p[3]));
        }
        std::fs::write(path, text).unwrap();
    }

    #[test]
    fn a_flights_log_feeds_its_flying_ticks_and_a_differenced_velocity() {
        let dir = std::env::temp_dir().join(format!("cg-replay-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("log.csv");
        flight_log(&log);
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut plan = crate::load::load(&root.join("graphs/standalone/pid.ron"), &[], 3)
            .unwrap()
            .plan;
        let (mut feed, notes) = LogFeed::bind(&plan, &log).unwrap();
        assert_eq!(notes.len(), 1, "{notes:?}");
        // Only the rows where `t` advances: the ten flying ticks.
        let ts: Vec<f64> = feed.log().rows.iter().map(|r| r[0]).collect();
        let want: Vec<f64> = (1..=10).map(|k| k as f64 * 0.01).collect();
        assert_eq!(ts, want);
        let io = &plan.io()[0];
        let slot = |name: &str| io.outputs.iter().find(|(p, _)| p == name).unwrap().1;
        let (pose, vel) = (slot("pose"), slot("vel"));
        for k in 1..=10 {
            feed.sense(&mut plan);
            let t = k as f64 * 0.01;
            assert!((plan.read(pose)[0] - 2.0 * t).abs() < 1e-12);
            let v = plan.read(vel);
            // No pose before the first tick: velocity 0; then the constant rates, yaw's across the wrap too.
            let expected = if k == 1 {
                [0.0; 4]
            } else {
                [2.0, -1.0, 0.0, 5.0]
            };
            for (got, want) in v.iter().zip(expected) {
                assert!((got - want).abs() < 1e-6, "tick {k}: {v:?}");
            }
            feed.act(&plan);
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
