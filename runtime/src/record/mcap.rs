//! The MCAP log (`log.mcap`, docs/monitoring.md), for Foxglove, Lichtblick, PlotJuggler and the `mcap` tools: the
//! same rows as `log.csv`, as JSON messages with a JSON schema each.
//!
//! * one channel per probe, topic `/probe/<block>/<port>` (a selection `drone.pose[0..3]` becomes
//!   `/probe/drone/pose_0_3`), messages `{"t": …, "value": [v0, v1, …]}`; the schema names each element as
//!   `log.csv`'s column does (`prefixItems[i].title`, and the channel's `columns` metadata);
//! * a flight also has `/flight` (the log's flight columns: wall time, safety state, pose age, the command sent,
//!   send errors) and `/timing` (per tick: how late it started, its work time, a missed deadline);
//! * a diagram with an `Io` pose also has the 3-D channels of the live view ([`super::live`]): `/pose` and, with a
//!   trajectory, `/reference` (`foxglove.PoseInFrame`: the `Io` block's pose, the trajectory's `qd`) and `/scene`
//!   (`foxglove.SceneUpdate`: the drone as a box, the reference as a sphere), in the frame `world`, one message per
//!   row at the probes' log time; the channel metadata `source` names the port (`drone.pose`, `traj.qd`);
//! * every file the diagram is made of is an attachment (its RON text), with `diagram.sha256` (the summary's
//!   `diagram_sha256`) beside them, written first, so a cut file has them too;
//! * at the end, the metadata records `summary` (`summary.json`'s text) and `metrics` (one entry per metric).
//!
//! Numbers are written exactly as in `log.csv` ([`super::csv::write_number`]: the shortest text that reads back to
//! the same `f64`); a non-finite value, which JSON cannot hold, is `null` (its CSV cell says which). Message times
//! are the row's time in ns from the start: the diagram's `t` for a run, the flight's wall time for a flight.
//! Chunks are uncompressed; [`McapRecorder::with_flush`] closes one at least every `every` (a flight: 1 s), so a
//! killed process leaves a file readable up to its last complete chunk.

use super::csv::write_number;
use super::live::{self, SceneSlots};
use ctrlgraph_core::Plan;
use mcap::records::MessageHeader;
use serde_json::{json, Map, Value};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The files a diagram is made of (top level first, then its parts) and their combined SHA-256, for the
/// attachments.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct DiagramSource {
    /// (path as given, RON text), in load order.
    pub files: Vec<(String, String)>,
    /// `diagram_sha256`: SHA-256 of the texts, in that order (and of the files the blocks read).
    pub sha256: String,
    /// Every file the run read, fingerprinted: the diagram's, its blocks', the scenario, an adapter file (the
    /// summary's `inputs`, the attachment `inputs.json`).
    pub inputs: Vec<ctrlgraph_core::files::Input>,
}

impl DiagramSource {
    /// The source of a flattened diagram.
    pub fn of(flat: &ctrlgraph_core::flatten::Flat, sha256: &str) -> DiagramSource {
        DiagramSource {
            files: flat
                .files
                .iter()
                .map(|f| (f.path.display().to_string(), f.text.to_string()))
                .collect(),
            sha256: sha256.to_string(),
            inputs: flat
                .files
                .iter()
                .map(|f| ctrlgraph_core::files::Input::of(&f.path, f.text.as_bytes()))
                .collect(),
        }
    }

    /// The source of a loaded diagram: its files and every file its blocks read.
    pub fn of_loaded(l: &crate::load::Loaded) -> DiagramSource {
        DiagramSource {
            inputs: l.inputs().to_vec(),
            ..DiagramSource::of(&l.flat, &l.sha256)
        }
    }

    /// Adds files the run read beside the diagram (a scenario, an adapter file).
    pub fn with(
        mut self,
        more: impl IntoIterator<Item = ctrlgraph_core::files::Input>,
    ) -> DiagramSource {
        for i in more {
            if !self.inputs.contains(&i) {
                self.inputs.push(i);
            }
        }
        self
    }
}

/// The columns of a flight's log between `t` and the probes, as the `/flight` channel carries them.
pub const FLIGHT_FIELDS: [&str; 5] = ["wall_s", "state", "pose_age_s", "sent_cmd", "send_errors"];

struct Channel {
    id: u16,
    seq: u32,
    offsets: Vec<usize>,
}

/// The 3-D channels of a diagram with an `Io` pose.
struct Scene {
    slots: SceneSlots,
    pose: Channel,
    reference: Option<Channel>,
    scene: Channel,
}

/// A parameter change for the `/parameters` channel ([`McapRecorder::parameters`]).
pub struct ParameterEvent<'a> {
    /// The tick it took effect at (or was refused at).
    pub tick: u64,
    /// `block.param`.
    pub name: &'a str,
    /// The value asked for.
    pub value: &'a [f64],
    /// The block's reason, when it refused it.
    pub refused: Option<&'a str>,
}

/// Writes one `log.mcap`.
pub struct McapRecorder {
    w: mcap::Writer<mcap::write::NoSeek<BufWriter<std::fs::File>>>,
    path: PathBuf,
    probes: Vec<Channel>,
    scene: Option<Scene>,
    flight: Option<Channel>,
    timing: Option<Channel>,
    buf: Vec<u8>,
    flush_every: Option<Duration>,
    last_flush: Instant,
}

/// The topic of a probe: `/probe/` and its name with `.` as `/` and anything but letters, digits and `_` as `_`.
pub fn probe_topic(name: &str) -> String {
    let mut s = String::from("/probe/");
    for c in name.chars() {
        match c {
            '.' => s.push('/'),
            c if c.is_ascii_alphanumeric() || c == '_' => s.push(c),
            _ => s.push('_'),
        }
    }
    while s.ends_with('_') {
        s.pop();
    }
    s
}

/// "cannot write PATH: …" with the OS's own words for an I/O error ("No space left on device"), not the mcap
/// crate's generic "I/O error from writing, or reading a compression stream".
fn io_err(path: &Path) -> impl Fn(mcap::McapError) -> String + '_ {
    move |e| match e {
        mcap::McapError::Io(io) => format!("cannot write {}: {io}", path.display()),
        e => format!("cannot write {}: {e}", path.display()),
    }
}

fn number(buf: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        write_number(buf, v).expect("writing to a Vec");
    } else {
        buf.extend_from_slice(b"null");
    }
}

/// A channel of log.mcap and of the live view: topic, schema (JSON schema text), metadata, and for a probe the
/// buffer offsets of its elements.
pub struct ChannelSpec {
    /// `/probe/<block>/<port>`, `/flight`, `/timing`.
    pub topic: String,
    /// `ctrlgraph.probe.<name>`, `ctrlgraph.flight`, `ctrlgraph.timing`.
    pub schema_name: String,
    /// The JSON schema.
    pub schema: String,
    /// For a probe: `probe` (its name) and `columns` (a JSON list of log.csv's column names).
    pub metadata: BTreeMap<String, String>,
    /// For a probe: the buffer offsets of its elements.
    pub offsets: Vec<usize>,
}

/// The channels of `plan`'s probes, and with `flight` the `/flight` and `/timing` channels.
pub fn channels(plan: &Plan, flight: bool) -> Vec<ChannelSpec> {
    let mut out = vec![];
    for p in plan.probes() {
        let names: Vec<&str> = p.columns.iter().map(|c| c.name.as_str()).collect();
        let n = names.len();
        let schema = json!({
            "title": format!("ctrlgraph probe {}", p.name),
            "type": "object",
            "properties": {
                "t": {"type": "number", "description": "the diagram's time (s), log.csv's `t`"},
                "value": {
                    "type": "array",
                    "description": format!("the elements of {}: {}", p.name, names.join(", ")),
                    // One type per field, as Foxglove's and Lichtblick's schema readers require (they reject
                    // `["number", "null"]`); a non-finite value is still written as null, a gap in a plot.
                    "items": {"type": "number", "description": "null where log.csv has inf, -inf or NaN"},
                    "prefixItems": names.iter().map(|c| json!({"title": c})).collect::<Vec<_>>(),
                    "minItems": n,
                    "maxItems": n,
                },
            },
            "required": ["t", "value"],
        });
        let mut metadata = BTreeMap::new();
        metadata.insert("probe".to_string(), p.name.clone());
        metadata.insert("columns".to_string(), json!(names).to_string());
        out.push(ChannelSpec {
            topic: probe_topic(&p.name),
            schema_name: format!("ctrlgraph.probe.{}", p.name),
            schema: schema.to_string(),
            metadata,
            offsets: p.columns.iter().map(|c| c.offset).collect(),
        });
    }
    if flight {
        // "number", not ["number", "null"] (see the probes): a null arrives as a gap.
        let num = |d: &str| json!({"type": "number", "description": d});
        let schema = json!({
            "title": "ctrlgraph flight state",
            "type": "object",
            "properties": {
                "t": num("the diagram's time (s), log.csv's `t`"),
                "wall_s": num("time since the flight started (s)"),
                "state": num("safety state: 0 wait_pose, 1 takeoff, 2 flying, 3 failsafe, 4 landing"),
                "state_name": {"type": "string", "description": "the safety state's name"},
                "pose_age_s": num("age of the last pose (s); null before the first"),
                "sent_cmd": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4,
                             "description": "the command sent to the vehicle, ν clamped to ±1 (log.csv's sent.cmd[0..4])"},
                "send_errors": num("messages to the vehicle the link failed to send so far"),
            },
        });
        out.push(ChannelSpec {
            topic: "/flight".into(),
            schema_name: "ctrlgraph.flight".into(),
            schema: schema.to_string(),
            metadata: BTreeMap::new(),
            offsets: vec![],
        });
        let schema = json!({
            "title": "ctrlgraph tick timing",
            "type": "object",
            "properties": {
                "wall_s": num("time since the flight started (s)"),
                "start_late_us": num("how late the tick started after its deadline (µs)"),
                "work_us": num("the tick's work, from its start to its log row queued (µs)"),
                "missed": {"type": "boolean", "description": "the tick ended after the next deadline"},
                "missed_total": num("missed deadlines so far"),
            },
        });
        out.push(ChannelSpec {
            topic: "/timing".into(),
            schema_name: "ctrlgraph.timing".into(),
            schema: schema.to_string(),
            metadata: BTreeMap::new(),
            offsets: vec![],
        });
    }
    out
}

/// A probe's message: `{"t": t, "value": [data[o] for o in offsets]}`.
pub fn encode_probe(b: &mut Vec<u8>, t: f64, offsets: &[usize], data: &[f64]) {
    b.clear();
    b.extend_from_slice(b"{\"t\":");
    number(b, t);
    b.extend_from_slice(b",\"value\":[");
    for (i, &o) in offsets.iter().enumerate() {
        if i > 0 {
            b.push(b',');
        }
        number(b, data[o]);
    }
    b.extend_from_slice(b"]}");
}

/// A `/flight` message from log.csv's flight columns `own` and the state's name.
pub fn encode_flight(b: &mut Vec<u8>, t: f64, own: &[f64; 8], state: &str) {
    b.clear();
    b.extend_from_slice(b"{\"t\":");
    number(b, t);
    b.extend_from_slice(b",\"wall_s\":");
    number(b, own[0]);
    b.extend_from_slice(b",\"state\":");
    number(b, own[1]);
    b.extend_from_slice(b",\"state_name\":\"");
    b.extend_from_slice(state.as_bytes());
    b.extend_from_slice(b"\",\"pose_age_s\":");
    number(b, own[2]);
    b.extend_from_slice(b",\"sent_cmd\":[");
    for (i, &v) in own[3..7].iter().enumerate() {
        if i > 0 {
            b.push(b',');
        }
        number(b, v);
    }
    b.extend_from_slice(b"],\"send_errors\":");
    number(b, own[7]);
    b.push(b'}');
}

/// A `/timing` message from [wall_s, start late µs, work µs, missed 0/1, missed so far].
pub fn encode_timing(b: &mut Vec<u8>, t: &[f64; 5]) {
    b.clear();
    b.extend_from_slice(b"{\"wall_s\":");
    number(b, t[0]);
    b.extend_from_slice(b",\"start_late_us\":");
    number(b, t[1]);
    b.extend_from_slice(b",\"work_us\":");
    number(b, t[2]);
    b.extend_from_slice(if t[3] != 0.0 {
        b",\"missed\":true,\"missed_total\":"
    } else {
        b",\"missed\":false,\"missed_total\":"
    });
    write!(b, "{}}}", t[4] as u64).expect("writing to a Vec");
}

/// Message time of `seconds` from the start, ns.
pub fn ns(seconds: f64) -> u64 {
    (seconds.max(0.0) * 1e9).round() as u64
}

impl McapRecorder {
    /// Creates `path`, writes the schemas, channels and the diagram's attachments; `flight` adds the `/flight`
    /// and `/timing` channels.
    pub fn create(
        path: &Path,
        plan: &Plan,
        source: &DiagramSource,
        flight: bool,
    ) -> Result<McapRecorder, String> {
        let f = super::create_fresh(path)
            .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        let options = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("ctrlgraph ", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true);
        let mut w = options
            .create(mcap::write::NoSeek::new(BufWriter::with_capacity(
                1 << 16,
                f,
            )))
            .map_err(io_err(path))?;
        let e = io_err(path);
        let mut probes = vec![];
        let (mut flight_ch, mut timing_ch) = (None, None);
        for spec in channels(plan, flight) {
            let sid = w
                .add_schema(&spec.schema_name, "jsonschema", spec.schema.as_bytes())
                .map_err(&e)?;
            let id = w
                .add_channel(sid, &spec.topic, "json", &spec.metadata)
                .map_err(&e)?;
            let ch = Channel {
                id,
                seq: 0,
                offsets: spec.offsets,
            };
            match spec.topic.as_str() {
                "/flight" => flight_ch = Some(ch),
                "/timing" => timing_ch = Some(ch),
                _ => probes.push(ch),
            }
        }
        let scene = match live::scene_slots(plan) {
            Some(slots) => {
                let [pose, reference, scene] = live::scene_channels();
                let mut add = |(topic, name, schema): (&str, &str, Value),
                               src: Option<&str>|
                 -> Result<Channel, String> {
                    let sid = w
                        .add_schema(name, "jsonschema", schema.to_string().as_bytes())
                        .map_err(&e)?;
                    let mut metadata = BTreeMap::new();
                    if let Some(src) = src {
                        metadata.insert("source".to_string(), src.to_string());
                    }
                    let id = w.add_channel(sid, topic, "json", &metadata).map_err(&e)?;
                    Ok(Channel {
                        id,
                        seq: 0,
                        offsets: vec![],
                    })
                };
                let pose = add(pose, Some(&slots.pose_name))?;
                let reference = match &slots.reference {
                    Some((_, name)) => Some(add(reference, Some(name))?),
                    None => None,
                };
                let scene = add(scene, None)?;
                Some(Scene {
                    slots,
                    pose,
                    reference,
                    scene,
                })
            }
            None => None,
        };
        for (name, text) in &source.files {
            w.attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: name.clone(),
                media_type: "text/x-ron".into(),
                data: Cow::Borrowed(text.as_bytes()),
            })
            .map_err(&e)?;
        }
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "inputs.json".into(),
            media_type: "application/json".into(),
            data: Cow::Owned(serde_json::to_vec(&source.inputs).expect("json")),
        })
        .map_err(&e)?;
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "diagram.sha256".into(),
            media_type: "text/plain".into(),
            data: Cow::Owned(format!("{}\n", source.sha256).into_bytes()),
        })
        .map_err(&e)?;
        w.flush().map_err(&e)?;
        Ok(McapRecorder {
            w,
            path: path.to_path_buf(),
            probes,
            scene,
            flight: flight_ch,
            timing: timing_ch,
            buf: Vec::with_capacity(256),
            flush_every: None,
            last_flush: Instant::now(),
        })
    }

    /// Closes the chunk being written (and flushes the file) at least every `every`, as rows arrive.
    pub fn with_flush(mut self, every: Duration) -> McapRecorder {
        self.flush_every = Some(every);
        self
    }

    fn emit(
        w: &mut mcap::Writer<impl Write + std::io::Seek>,
        ch: &mut Channel,
        log_ns: u64,
        data: &[u8],
    ) -> Result<(), mcap::McapError> {
        let header = MessageHeader {
            channel_id: ch.id,
            sequence: ch.seq,
            log_time: log_ns,
            publish_time: log_ns,
        };
        ch.seq = ch.seq.wrapping_add(1);
        w.write_to_known_channel(&header, data)
    }

    /// One message per probe: the values at `buf`'s probe offsets (a plan's buffer), at time `t` (the diagram's),
    /// logged at `log_s` seconds from the start; then, for a diagram with an `Io` pose, `/pose`, `/reference` and
    /// `/scene` from `buf` at the same log time.
    pub fn probes(&mut self, log_s: f64, t: f64, buf: &[f64]) -> Result<(), String> {
        let log_ns = ns(log_s);
        for ch in &mut self.probes {
            encode_probe(&mut self.buf, t, &ch.offsets, buf);
            Self::emit(&mut self.w, ch, log_ns, &self.buf).map_err(io_err(&self.path))?;
        }
        if let Some(s) = self.scene.as_mut() {
            let e = io_err(&self.path);
            let (q, r) = s.slots.read(buf);
            live::encode_pose(&mut self.buf, log_ns, &q);
            Self::emit(&mut self.w, &mut s.pose, log_ns, &self.buf).map_err(&e)?;
            if let (Some(r), Some(ch)) = (r, s.reference.as_mut()) {
                live::encode_pose(&mut self.buf, log_ns, &[r[0], r[1], r[2], 0.0]);
                Self::emit(&mut self.w, ch, log_ns, &self.buf).map_err(&e)?;
            }
            live::encode_scene(&mut self.buf, log_ns, &q, r.as_ref().map(|r| &r[..]));
            Self::emit(&mut self.w, &mut s.scene, log_ns, &self.buf).map_err(&e)?;
        }
        self.maybe_flush()
    }

    /// The `/flight` message of a row: `own` holds log.csv's flight columns (wall_s, state, pose_age_s,
    /// sent.cmd[0..4], send_errors), `state` the state's name.
    pub fn flight(&mut self, t: f64, own: &[f64; 8], state: &str) -> Result<(), String> {
        let Some(ch) = self.flight.as_mut() else {
            return Ok(());
        };
        encode_flight(&mut self.buf, t, own, state);
        Self::emit(&mut self.w, ch, ns(own[0]), &self.buf).map_err(io_err(&self.path))?;
        self.maybe_flush()
    }

    /// The `/timing` message of a tick.
    pub fn timing(&mut self, t: &[f64; 5]) -> Result<(), String> {
        let Some(ch) = self.timing.as_mut() else {
            return Ok(());
        };
        encode_timing(&mut self.buf, t);
        Self::emit(&mut self.w, ch, ns(t[0]), &self.buf).map_err(io_err(&self.path))
    }

    fn maybe_flush(&mut self) -> Result<(), String> {
        if let Some(every) = self.flush_every {
            if self.last_flush.elapsed() >= every {
                self.last_flush = Instant::now();
                self.w.flush().map_err(io_err(&self.path))?;
            }
        }
        Ok(())
    }

    /// Closes the chunk being written and flushes the file, if the last flush is older than `every` (for a writer
    /// that also gets no rows for a while).
    pub fn tick_flush(&mut self) -> Result<(), String> {
        self.maybe_flush()
    }

    /// The `/parameters` channel: one message per parameter change (`--changes`, docs/tuning.md), logged at the
    /// time of the tick it took effect at (or was refused at): `{tick, t, name, value, applied, reason}`.
    pub fn parameters(&mut self, events: &[ParameterEvent], period: f64) -> Result<(), String> {
        if events.is_empty() {
            return Ok(());
        }
        let e = io_err(&self.path);
        let schema = json!({
            "type": "object",
            "title": "ctrlgraph parameter change",
            "properties": {
                "tick": {"type": "integer"},
                "t": {"type": "number"},
                "name": {"type": "string"},
                "value": {"type": "array", "items": {"type": "number"}},
                "applied": {"type": "boolean"},
                "reason": {"type": "string"},
            },
        });
        let sid = self
            .w
            .add_schema(
                "ctrlgraph.Parameter",
                "jsonschema",
                schema.to_string().as_bytes(),
            )
            .map_err(&e)?;
        let id = self
            .w
            .add_channel(sid, "/parameters", "json", &BTreeMap::new())
            .map_err(&e)?;
        let mut ch = Channel {
            id,
            seq: 0,
            offsets: vec![],
        };
        for ev in events {
            let t = ev.tick as f64 * period;
            let body = json!({
                "tick": ev.tick,
                "t": t,
                "name": ev.name,
                "value": ev.value,
                "applied": ev.refused.is_none(),
                "reason": ev.refused.unwrap_or(""),
            });
            Self::emit(&mut self.w, &mut ch, ns(t), body.to_string().as_bytes()).map_err(&e)?;
        }
        Ok(())
    }

    /// Writes the metadata (`summary`: the summary's JSON text; `metrics`: each metric's JSON value), the index
    /// and the footer.
    pub fn finish(mut self, summary: &Value, metrics: &Map<String, Value>) -> Result<(), String> {
        let e = io_err(&self.path);
        let mut meta = BTreeMap::new();
        meta.insert(
            "summary.json".to_string(),
            serde_json::to_string_pretty(summary).expect("json") + "\n",
        );
        self.w
            .write_metadata(&mcap::records::Metadata {
                name: "summary".into(),
                metadata: meta,
            })
            .map_err(&e)?;
        let metadata = metrics
            .iter()
            .map(|(k, v)| (k.clone(), v.to_string()))
            .collect();
        self.w
            .write_metadata(&mcap::records::Metadata {
                name: "metrics".into(),
                metadata,
            })
            .map_err(&e)?;
        self.w.finish().map_err(&e)?;
        self.w
            .into_inner()
            .into_inner()
            .flush()
            .map_err(|err| format!("cannot write {}: {err}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    /// Item 13 of issue 33: a full disk is named as the OS names it, not as the mcap crate's "I/O error from
    /// writing, or reading a compression stream".
    #[test]
    fn a_write_error_says_what_the_os_said() {
        let path = std::path::Path::new("runs/x/log.mcap");
        let e = mcap::McapError::Io(std::io::Error::from_raw_os_error(libc::ENOSPC));
        let msg = super::io_err(path)(e);
        assert!(
            msg.starts_with("cannot write runs/x/log.mcap: No space left on device"),
            "{msg}"
        );
        assert!(!msg.contains("compression stream"), "{msg}");
    }
}
