//! The flight log off the control thread: each tick's row (`t`, the flight columns, the probes) goes into a bounded
//! wait-free ring ([`rtrb`]), and a writer thread drains it into `log.csv` (flushed every second, so a crash loses
//! at most the last second), `log.mcap` and the live view. A full ring drops the row rather than delay the tick
//! ([`LogFull::Drop`]), counted as `log_rows_dropped`; a virtual-clock flight waits instead ([`LogFull::Wait`]).

use super::settings::{FlightOptions, LogFull};
use super::supervisor::State;
use crate::record::live::{Live, SceneSlots};
use crate::record::mcap::ChannelSpec;
use crate::record::{DiagramSource, Formats, McapRecorder, Recorder};
use ctrlgraph_core::Plan;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

/// The flight log's own columns, between `t` and the probes (`send_errors`: the link's failed sends so far).
pub(super) const FLIGHT_COLUMNS: [&str; 8] = [
    "wall_s",
    "state",
    "pose_age_s",
    "sent.cmd[0]",
    "sent.cmd[1]",
    "sent.cmd[2]",
    "sent.cmd[3]",
    "send_errors",
];

/// A tick's flight columns, in [`FLIGHT_COLUMNS`] order.
pub(super) type FlightRow = [f64; FLIGHT_COLUMNS.len()];

/// Values per tick on the timing ring: wall_s, start late (µs), work (µs), missed (0/1), missed so far.
pub(super) const TIMING_WIDTH: usize = 5;

/// What the writer thread leaves: rows written, the MCAP log to finish with the summary, the first write error.
type Written = (u64, Option<McapRecorder>, Option<String>);

/// The control thread's end of the logs: pushes a tick's row (and, for `log.mcap`, its timing) into a ring, or
/// drops and counts it when full.
pub(super) struct LogQueue {
    tx: rtrb::Producer<f64>,
    /// Tick timing for `log.mcap`'s `/timing` and the live view.
    timing: Option<rtrb::Producer<f64>>,
    /// One row, reused every tick: `t`, the flight columns, the probed elements.
    row: Vec<f64>,
    /// Buffer offsets of the probed elements, in column order.
    offsets: Vec<usize>,
    dropped: u64,
    full: LogFull,
    writer: std::thread::JoinHandle<Written>,
}

impl LogQueue {
    /// Creates the logs of `options.formats` in `dir` (errors now, before takeoff) and starts the writer thread.
    pub(super) fn start(
        dir: &Path,
        plan: &Plan,
        options: &FlightOptions,
        full: LogFull,
        live: Option<Arc<Live>>,
    ) -> Result<LogQueue, String> {
        let formats = options.formats;
        let (csv, mcap) = open_logs(dir, plan, formats, options.source.as_ref())?;
        let mut offsets: Vec<usize> = plan
            .probes()
            .iter()
            .flat_map(|p| p.columns.iter().map(|c| c.offset))
            .collect();
        // The 3-D scene's pose (4) and reference (3, if any) ride along after the probes, for log.mcap's and the
        // live view's `/pose`, `/reference`, `/scene` (read out of the shadow buffer).
        let scene = if formats.mcap || live.is_some() {
            crate::record::live::scene_slots(plan)
        } else {
            None
        };
        if let Some(sc) = &scene {
            offsets.extend(sc.offsets());
        }
        let rows = options.log_queue_rows.max(1);
        let width = 1 + FLIGHT_COLUMNS.len() + offsets.len();
        let (tx, rx) = rtrb::RingBuffer::<f64>::new(rows * width);
        let (timing, timing_rx) = if formats.mcap || live.is_some() {
            let (t, r) = rtrb::RingBuffer::<f64>::new(rows * TIMING_WIDTH);
            (Some(t), Some(r))
        } else {
            (None, None)
        };
        let w = Writer {
            rx,
            timing_rx,
            csv,
            mcap,
            live_channels: crate::record::mcap::channels(plan, true),
            live,
            scene,
            // The recorders read the probes out of a plan's buffer: the writer keeps a copy of the plan whose
            // buffer it fills from each row (its blocks never run).
            shadow: plan.clone(),
            cols: offsets.clone(),
            row: vec![0.0; width],
            trow: [0.0; TIMING_WIDTH],
            json: Vec::with_capacity(512),
            written: 0,
            error: None,
        };
        let writer = std::thread::Builder::new()
            .name("ctrlgraph-log".into())
            .spawn(move || w.run())
            .map_err(|e| format!("cannot start the log writer thread: {e}"))?;
        Ok(LogQueue {
            tx,
            timing,
            row: vec![0.0; width],
            offsets,
            dropped: 0,
            full,
            writer,
        })
    }

    /// Queues one row without allocating; a full ring drops it ([`LogFull::Drop`], never blocking) or waits.
    #[inline]
    pub(super) fn push(&mut self, t: f64, own: &FlightRow, plan: &Plan) {
        let buf = plan.buffer();
        self.row[0] = t;
        self.row[1..1 + own.len()].copy_from_slice(own);
        for (d, &o) in self.row[1 + own.len()..].iter_mut().zip(&self.offsets) {
            *d = buf[o];
        }
        while self.tx.push_entire_slice(&self.row).is_err() {
            // (A writer that is gone cannot drain: drop then too, rather than wait forever.)
            if self.full == LogFull::Drop || self.tx.is_abandoned() {
                self.dropped += 1;
                return;
            }
            std::thread::yield_now();
        }
    }

    /// Queues a tick's timing for `log.mcap` (a full ring: as [`LogQueue::push`]).
    #[inline]
    pub(super) fn timing(&mut self, t: [f64; TIMING_WIDTH]) {
        if let Some(tx) = self.timing.as_mut() {
            // As the rows: a virtual-clock flight waits for the writer, a real-time one never does.
            while tx.push_entire_slice(&t).is_err() {
                if self.full == LogFull::Drop || tx.is_abandoned() {
                    return;
                }
                std::thread::yield_now();
            }
        }
    }

    /// Ends the rings, waits for the writer to write and flush every queued row; returns (written, dropped, the
    /// MCAP log to finish).
    pub(super) fn finish(self) -> Result<(u64, u64, Option<McapRecorder>), String> {
        let LogQueue {
            tx,
            timing,
            dropped,
            writer,
            ..
        } = self;
        // The timing ring first: the writer drains it after the rows, once it sees the rows' ring abandoned.
        drop(timing);
        drop(tx);
        let (written, mcap, error) = writer
            .join()
            .map_err(|_| "the log writer thread panicked".to_string())?;
        match error {
            Some(e) => Err(e),
            None => Ok((written, dropped, mcap)),
        }
    }
}

/// Creates `log.csv` and `log.mcap` as `formats` asks.
fn open_logs(
    dir: &Path,
    plan: &Plan,
    formats: Formats,
    source: Option<&DiagramSource>,
) -> Result<(Option<Recorder>, Option<McapRecorder>), String> {
    let csv = if formats.csv {
        Some(Recorder::with_columns(
            &dir.join("log.csv"),
            plan,
            &FLIGHT_COLUMNS,
            Some(Duration::from_secs(1)),
        )?)
    } else {
        None
    };
    let mcap = if formats.mcap {
        let empty = DiagramSource::default();
        Some(
            McapRecorder::create(&dir.join("log.mcap"), plan, source.unwrap_or(&empty), true)?
                .with_flush(Duration::from_secs(1)),
        )
    } else {
        None
    };
    Ok((csv, mcap))
}

/// The writer thread: drains the rings into the recorders and the live view until the control thread is done.
struct Writer {
    rx: rtrb::Consumer<f64>,
    timing_rx: Option<rtrb::Consumer<f64>>,
    csv: Option<Recorder>,
    mcap: Option<McapRecorder>,
    live: Option<Arc<Live>>,
    live_channels: Vec<ChannelSpec>,
    scene: Option<SceneSlots>,
    shadow: Plan,
    /// Buffer offsets of the row's probe columns (as [`LogQueue::offsets`]).
    cols: Vec<usize>,
    row: Vec<f64>,
    trow: [f64; TIMING_WIDTH],
    json: Vec<u8>,
    written: u64,
    error: Option<String>,
}

/// The first write error is kept and said once; the flight goes on without its log.
fn fail(e: String, error: &mut Option<String>) {
    if error.is_none() {
        eprintln!(
            "warning: {e}; the flight goes on without its log (summary.json says so at the end)"
        );
        *error = Some(e);
    }
}

impl Writer {
    fn run(mut self) -> Written {
        loop {
            // Read before draining: once the control thread is gone, the drain below sees every row.
            let abandoned = self.rx.is_abandoned();
            self.drain_rows();
            self.drain_timing();
            if let (Some(m), None) = (self.mcap.as_mut(), &self.error) {
                if let Err(e) = m.tick_flush() {
                    fail(e, &mut self.error);
                }
            }
            if abandoned {
                break;
            }
            // A few ms of rows at a time: cheap for the writer, and far inside the ring's size.
            std::thread::sleep(Duration::from_millis(2));
        }
        if self.error.is_none() {
            if let Some(c) = self.csv.take() {
                if let Err(e) = c.finish() {
                    self.error = Some(e);
                }
            }
        }
        (self.written, self.mcap, self.error)
    }

    fn drain_rows(&mut self) {
        let own_n = FLIGHT_COLUMNS.len();
        while self.rx.pop_entire_slice(&mut self.row).is_ok() {
            if self.error.is_some() {
                continue; // keep draining, so the ring never fills behind a failed disk
            }
            for (&o, &v) in self.cols.iter().zip(&self.row[1 + own_n..]) {
                self.shadow
                    .write(ctrlgraph_core::Slot { offset: o, len: 1 }, &[v]);
            }
            match self.write_row() {
                Ok(()) => self.written += 1,
                Err(e) => fail(e, &mut self.error),
            }
            if let Some(live) = &self.live {
                publish_row(
                    live,
                    &self.live_channels,
                    &self.row[..1 + own_n],
                    self.shadow.buffer(),
                    self.scene.as_ref(),
                    &mut self.json,
                );
            }
        }
    }

    /// The current row into `log.csv` and `log.mcap`.
    fn write_row(&mut self) -> Result<(), String> {
        let row = &self.row;
        let own: &FlightRow = row[1..1 + FLIGHT_COLUMNS.len()]
            .try_into()
            .expect("the flight columns");
        if let Some(c) = self.csv.as_mut() {
            c.row_with(row[0], own, &self.shadow)?;
        }
        if let Some(m) = self.mcap.as_mut() {
            m.probes(row[1], row[0], self.shadow.buffer())?;
            m.flight(row[0], own, State::name_of(own[1]))?;
        }
        Ok(())
    }

    fn drain_timing(&mut self) {
        let Some(trx) = self.timing_rx.as_mut() else {
            return;
        };
        while trx.pop_entire_slice(&mut self.trow).is_ok() {
            if let Some(live) = &self.live {
                if live.has_clients() {
                    crate::record::mcap::encode_timing(&mut self.json, &self.trow);
                    let timing = self.live_channels.len() as u32 - 1;
                    live.publish(timing, crate::record::mcap::ns(self.trow[0]), &self.json);
                }
            }
            let Some(m) = self.mcap.as_mut() else {
                continue;
            };
            if self.error.is_none() {
                if let Err(e) = m.timing(&self.trow) {
                    fail(e, &mut self.error);
                }
            }
        }
    }
}

/// The live view's messages of one log row (on the writer thread): every probe, `/flight`, and the 3-D scene from
/// `scene` (the pose's and the reference's offsets in `buf`), all at the row's wall time.
fn publish_row(
    live: &Live,
    channels: &[ChannelSpec],
    head: &[f64],
    buf: &[f64],
    scene: Option<&SceneSlots>,
    json: &mut Vec<u8>,
) {
    use crate::record::{live as lv, mcap as mc};
    if !live.has_clients() {
        return;
    }
    let log_ns = mc::ns(head[1]);
    let n_probes = channels.len() - 2;
    for (i, c) in channels[..n_probes].iter().enumerate() {
        mc::encode_probe(json, head[0], &c.offsets, buf);
        live.publish(i as u32, log_ns, json);
    }
    let own: &FlightRow = head[1..].try_into().expect("the flight columns");
    mc::encode_flight(json, head[0], own, State::name_of(own[1]));
    live.publish(n_probes as u32, log_ns, json);
    let Some(scene) = scene else { return };
    let (q, r) = scene.read(buf);
    let base = live.scene_base();
    lv::encode_pose(json, log_ns, &q);
    live.publish(base + lv::POSE, log_ns, json);
    if let Some(r) = &r {
        lv::encode_pose(json, log_ns, &[r[0], r[1], r[2], 0.0]);
        live.publish(base + lv::REFERENCE, log_ns, json);
    }
    lv::encode_scene(json, log_ns, &q, r.as_ref().map(|r| &r[..]));
    live.publish(base + lv::SCENE, log_ns, json);
}
