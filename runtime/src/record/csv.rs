//! The CSV log (`log.csv`) of runs and flights: a `t` column, optional columns of the caller's own (a flight's
//! wall time, state, pose age and sent command), then one column per probed element, one row per tick. Numbers
//! are written as the shortest text that reads back to the same `f64`, with an exponent outside
//! [1e-4, 1e16) (where Python switches too) so a huge or tiny value stays short (`1e302`, not a 303-digit integer).

use ctrlgraph_core::Plan;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Writes one `log.csv`.
pub struct Recorder {
    w: BufWriter<std::fs::File>,
    offsets: Vec<usize>,
    path: PathBuf,
    extra: usize,
    /// Flush at most this long after a row (a flight loses at most that much if the process dies).
    flush_every: Option<Duration>,
    last_flush: Instant,
}

/// Writes `v` as the shortest round-trip text, with an exponent for very large or very small magnitudes.
#[inline]
pub fn write_number(w: &mut impl Write, v: f64) -> std::io::Result<()> {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() || (1e-4..1e16).contains(&a) {
        write!(w, "{v}")
    } else {
        write!(w, "{v:e}")
    }
}

impl Recorder {
    /// Creates the file and writes the header: `t` and the probes.
    pub fn create(path: &Path, plan: &Plan) -> Result<Recorder, String> {
        Recorder::with_columns(path, plan, &[], None)
    }

    /// Creates the file with `extra` columns between `t` and the probes, flushed every `flush_every`.
    pub fn with_columns(
        path: &Path,
        plan: &Plan,
        extra: &[&str],
        flush_every: Option<Duration>,
    ) -> Result<Recorder, String> {
        let f = super::create_fresh(path)
            .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        let mut w = BufWriter::with_capacity(1 << 16, f);
        let mut header = String::from("t");
        for c in extra {
            header.push(',');
            header.push_str(c);
        }
        let mut offsets = vec![];
        for p in plan.probes() {
            for c in &p.columns {
                header.push(',');
                header.push_str(&c.name);
                offsets.push(c.offset);
            }
        }
        writeln!(w, "{header}").map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        Ok(Recorder {
            w,
            offsets,
            path: path.to_path_buf(),
            extra: extra.len(),
            flush_every,
            last_flush: Instant::now(),
        })
    }

    /// Appends the current tick (a recorder made with [`Recorder::create`]).
    #[inline]
    pub fn row(&mut self, plan: &Plan) -> Result<(), String> {
        self.row_with(plan.time(), &[], plan)
    }

    /// Appends a row: `t`, the caller's `extra` values (as many as its extra columns), the probes.
    #[inline]
    pub fn row_with(&mut self, t: f64, extra: &[f64], plan: &Plan) -> Result<(), String> {
        debug_assert_eq!(extra.len(), self.extra);
        self.write_row(t, extra, plan)
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))
    }

    fn write_row(&mut self, t: f64, extra: &[f64], plan: &Plan) -> std::io::Result<()> {
        let buf = plan.buffer();
        write_number(&mut self.w, t)?;
        for &v in extra {
            self.w.write_all(b",")?;
            write_number(&mut self.w, v)?;
        }
        for &o in &self.offsets {
            self.w.write_all(b",")?;
            write_number(&mut self.w, buf[o])?;
        }
        self.w.write_all(b"\n")?;
        if let Some(every) = self.flush_every {
            if self.last_flush.elapsed() >= every {
                self.w.flush()?;
                self.last_flush = Instant::now();
            }
        }
        Ok(())
    }

    /// Flushes the file.
    pub fn finish(mut self) -> Result<(), String> {
        self.w
            .flush()
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))
    }
}
