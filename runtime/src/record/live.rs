//! The live view of a flight (`--live [ADDR]`, docs/monitoring.md): a Foxglove WebSocket server
//! (subprotocol `foxglove.websocket.v1`) that Foxglove or Lichtblick connects to, with the channels of log.mcap
//! (every probe, `/flight` with the safety state, `/timing`) and a 3-D scene: `/pose` and `/reference`
//! (`foxglove.PoseInFrame`) and `/scene` (`foxglove.SceneUpdate`: the drone and its reference as shapes), in the
//! frame `world`. log.mcap has the same 3-D channels ([`scene_slots`], [`scene_channels`], [`encode_pose`],
//! [`encode_scene`] are shared with [`super::mcap`]).
//!
//! Nothing here runs on the control thread: the flight's log writer thread calls [`Live::publish`], which hands
//! each message to every subscribed client's bounded queue and drops it when that queue is full (counted); each
//! client has its own thread that writes to its socket. A viewer that stops reading fills its own queue and loses
//! messages; the flight does not wait for it. A client that sends what the protocol does not know, or closes
//! mid-frame, is dropped with a line on stderr.
//!
//! Limits, so that no viewer can cost the flight anything: the view serves loopback addresses only (it has no
//! authentication); at most [`MAX_CLIENTS`] viewers at once (the next handshake gets HTTP 503, no thread); a
//! message, and so a frame, of at most 1 MiB (refused on the frame's header, before its payload is buffered); one
//! subscription per channel and a `subscribe` of at most as many channels as are advertised. A client's
//! subscriptions are one atomic per channel: its thread writes them, `publish` reads them, neither waits on the
//! other, and nothing is scanned under a lock the writer takes. The flight's end joins the accept thread only.

#![allow(unsafe_code)]

use super::mcap::ChannelSpec;
use ctrlgraph_core::Plan;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The address `--live` serves on without one.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages a client's queue holds before new ones are dropped (about a second of a flight's channels at 100 Hz).
pub const CLIENT_QUEUE: usize = 1024;

/// Viewers served at once; the next one's handshake is answered HTTP 503 and closed, without a thread.
pub const MAX_CLIENTS: usize = 16;

/// Largest message, and so largest frame, a client may send (1 MiB; a `subscribe` of every channel is a few kB).
pub const MAX_MESSAGE: usize = 1 << 20;

/// One message to send: channel index, log time (ns), JSON payload.
type Msg = (u32, u64, Arc<[u8]>);

struct Client {
    tx: SyncSender<Msg>,
    /// Per channel: the client's subscription id + 1, or 0. Written by the client's own thread only, read by
    /// [`Live::publish`] and the client's sender: atomics, so neither ever waits on the other.
    subs: Vec<AtomicU64>,
    alive: AtomicBool,
}

struct Hub {
    channels: Vec<Value>,
    clients: Mutex<Vec<Arc<Client>>>,
    sent: AtomicU64,
    dropped: AtomicU64,
    connections: AtomicU64,
    /// Client threads running (at most [`MAX_CLIENTS`]).
    viewers: AtomicUsize,
    /// Connections refused because [`MAX_CLIENTS`] were served.
    refused: AtomicU64,
    stop: AtomicBool,
}

/// A running live-view server.
pub struct Live {
    addr: SocketAddr,
    hub: Arc<Hub>,
    accept: Mutex<Option<std::thread::JoinHandle<()>>>,
}

/// The 3-D channels after the log's: `/pose`, `/reference`, `/scene`.
pub const POSE: u32 = 0;
/// See [`POSE`].
pub const REFERENCE: u32 = 1;
/// See [`POSE`].
pub const SCENE: u32 = 2;

/// Where the 3-D scene's values are in a plan's buffer: the `Io` block's pose [x, y, z, ψ] and, when the diagram
/// has a trajectory, its `qd` [x, y, z].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SceneSlots {
    /// Buffer offsets of the pose's 4 elements.
    pub pose: [usize; 4],
    /// The pose's port (`drone.pose`), as log.csv names it.
    pub pose_name: String,
    /// Buffer offsets of the reference's position and its port (`traj.qd`), if the diagram has a trajectory.
    pub reference: Option<([usize; 3], String)>,
}

impl SceneSlots {
    /// The offsets, pose first, then the reference's.
    pub fn offsets(&self) -> impl Iterator<Item = usize> + '_ {
        self.pose
            .iter()
            .chain(self.reference.iter().flat_map(|(r, _)| r.iter()))
            .copied()
    }

    /// The pose and the reference's position in `buf` (a plan's buffer).
    pub fn read(&self, buf: &[f64]) -> ([f64; 4], Option<[f64; 3]>) {
        (
            self.pose.map(|o| buf[o]),
            self.reference.as_ref().map(|(r, _)| r.map(|o| buf[o])),
        )
    }
}

/// The 3-D scene of `plan`: the pose of its (first) `Io` block with an output `pose` [4] and the `qd` output of its
/// trajectory block (a `…Trajectory` or `Lissajous`), if it has one; `None` without such an `Io` block.
pub fn scene_slots(plan: &Plan) -> Option<SceneSlots> {
    let (block, pose) = plan.io().iter().find_map(|io| {
        io.outputs
            .iter()
            .find(|(n, s)| n == "pose" && s.len == 4)
            .map(|(_, s)| (io.block.clone(), *s))
    })?;
    let reference = plan
        .block_ids()
        .iter()
        .zip(plan.block_kinds())
        .filter(|(_, k)| k.contains("Trajectory") || k.as_str() == "Lissajous")
        .find_map(|(id, _)| {
            let name = format!("{id}.qd");
            plan.probe_slot(&name).ok().map(|s| (s, name))
        })
        .filter(|(s, _)| s.len >= 3)
        .map(|(s, name)| ([s.offset, s.offset + 1, s.offset + 2], name));
    Some(SceneSlots {
        pose: [0, 1, 2, 3].map(|i| pose.offset + i),
        pose_name: format!("{block}.pose"),
        reference,
    })
}

/// The 3-D channels, in the order [`POSE`], [`REFERENCE`], [`SCENE`]: (topic, schema name, JSON schema).
pub fn scene_channels() -> [(&'static str, &'static str, Value); 3] {
    [
        ("/pose", "foxglove.PoseInFrame", pose_schema()),
        ("/reference", "foxglove.PoseInFrame", pose_schema()),
        ("/scene", "foxglove.SceneUpdate", scene_schema()),
    ]
}

fn pose_schema() -> Value {
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    json!({
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {
            "timestamp": time,
            "frame_id": {"type": "string"},
            "pose": {"type": "object", "properties": {"position": vec3, "orientation": quat}},
        },
    })
}

fn scene_schema() -> Value {
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let color = json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let pose = json!({"type": "object", "properties": {"position": vec3, "orientation": quat}});
    let shape = json!({"type": "array", "items": {"type": "object", "properties": {"pose": pose, "size": vec3, "color": color}}});
    json!({
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object"}},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": time, "frame_locked": {"type": "boolean"},
                "cubes": shape, "spheres": shape, "arrows": {"type": "array", "items": {"type": "object"}},
            }}},
        },
    })
}

/// `/pose` or `/reference`: position and yaw ψ as a `foxglove.PoseInFrame` (a non-finite element, which JSON cannot
/// hold, as 0).
pub fn encode_pose(b: &mut Vec<u8>, log_ns: u64, q: &[f64]) {
    use std::io::Write;
    b.clear();
    let (s, c) = (finite(q[3]) / 2.0).sin_cos();
    let _ = write!(
        b,
        "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"frame_id\":\"world\",\"pose\":{{\"position\":{{\"x\":{},\"y\":{},\"z\":{}}},\"orientation\":{{\"x\":0,\"y\":0,\"z\":{s},\"w\":{c}}}}}}}",
        log_ns / 1_000_000_000,
        log_ns % 1_000_000_000,
        finite(q[0]),
        finite(q[1]),
        finite(q[2]),
    );
}

fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// `/scene`: the drone (a flat box, turned by ψ) at `q`, its reference (a sphere) at `r`.
pub fn encode_scene(b: &mut Vec<u8>, log_ns: u64, q: &[f64], r: Option<&[f64]>) {
    use std::io::Write;
    b.clear();
    let (sec, nsec) = (log_ns / 1_000_000_000, log_ns % 1_000_000_000);
    let (s, c) = (finite(q[3]) / 2.0).sin_cos();
    let _ = write!(
        b,
        "{{\"deletions\":[],\"entities\":[{{\"timestamp\":{{\"sec\":{sec},\"nsec\":{nsec}}},\"frame_id\":\"world\",\"id\":\"drone\",\"lifetime\":{{\"sec\":0,\"nsec\":0}},\"frame_locked\":false,\"cubes\":[{{\"pose\":{{\"position\":{{\"x\":{},\"y\":{},\"z\":{}}},\"orientation\":{{\"x\":0,\"y\":0,\"z\":{s},\"w\":{c}}}}},\"size\":{{\"x\":0.33,\"y\":0.38,\"z\":0.09}},\"color\":{{\"r\":0.1,\"g\":0.4,\"b\":0.9,\"a\":1}}}}],\"spheres\":[],\"arrows\":[]}}",
        finite(q[0]),
        finite(q[1]),
        finite(q[2]),
    );
    if let Some(r) = r {
        let _ = write!(
            b,
            ",{{\"timestamp\":{{\"sec\":{sec},\"nsec\":{nsec}}},\"frame_id\":\"world\",\"id\":\"reference\",\"lifetime\":{{\"sec\":0,\"nsec\":0}},\"frame_locked\":false,\"cubes\":[],\"spheres\":[{{\"pose\":{{\"position\":{{\"x\":{},\"y\":{},\"z\":{}}},\"orientation\":{{\"x\":0,\"y\":0,\"z\":0,\"w\":1}}}},\"size\":{{\"x\":0.1,\"y\":0.1,\"z\":0.1}},\"color\":{{\"r\":0.9,\"g\":0.2,\"b\":0.1,\"a\":0.8}}}}],\"arrows\":[]}}",
            finite(r[0]),
            finite(r[1]),
            finite(r[2]),
        );
    }
    b.extend_from_slice(b"]}");
}

impl Live {
    /// Listens on `addr` and serves `log` (the log's channels, [`super::mcap::channels`]) then `/pose`,
    /// `/reference` and `/scene`. Fails now, before anything flies, when the address cannot be used.
    pub fn bind(addr: &str, log: &[ChannelSpec]) -> Result<Live, String> {
        let fail = |e: &dyn std::fmt::Display| {
            format!(
                "--live {addr}: cannot serve the live view there: {e}; give a free local address, e.g. \
                 `--live 127.0.0.1:8766` (nothing flew)"
            )
        };
        let sock: SocketAddr = addr.parse().map_err(|e: std::net::AddrParseError| {
            fail(&format!("not an IP:PORT address ({e})"))
        })?;
        if !sock.ip().is_loopback() {
            return Err(format!(
                "--live {addr}: not a loopback address: the live view has no authentication, so anyone who reaches \
                 {} could watch the flight; serve it on 127.0.0.1 or [::1] (e.g. `--live 127.0.0.1:8765`) and view \
                 it from another machine through an SSH tunnel (`ssh -L 8765:127.0.0.1:8765 HOST`) (nothing flew)",
                sock.ip()
            ));
        }
        let listener = TcpListener::bind(sock).map_err(|e| fail(&e))?;
        listener.set_nonblocking(true).map_err(|e| fail(&e))?;
        let local = listener.local_addr().map_err(|e| fail(&e))?;
        let mut channels = vec![];
        for (i, c) in log.iter().enumerate() {
            channels.push(json!({
                "id": i, "topic": c.topic, "encoding": "json", "schemaName": c.schema_name,
                "schema": c.schema, "schemaEncoding": "jsonschema",
            }));
        }
        let n = log.len();
        for (k, (topic, name, schema)) in scene_channels().into_iter().enumerate() {
            channels.push(json!({
                "id": n + k, "topic": topic, "encoding": "json", "schemaName": name,
                "schema": schema.to_string(), "schemaEncoding": "jsonschema",
            }));
        }
        let hub = Arc::new(Hub {
            channels,
            clients: Mutex::new(vec![]),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            connections: AtomicU64::new(0),
            viewers: AtomicUsize::new(0),
            refused: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let h = hub.clone();
        let accept = std::thread::Builder::new()
            .name("ctrlgraph-live".into())
            .spawn(move || accept_loop(listener, h))
            .map_err(|e| fail(&e))?;
        Ok(Live {
            addr: local,
            hub,
            accept: Mutex::new(Some(accept)),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Index of the first 3-D channel ([`POSE`] is `base + POSE`): the log's channels come first.
    pub fn scene_base(&self) -> u32 {
        self.hub.channels.len() as u32 - 3
    }

    /// Whether any client is connected (so the caller can skip encoding).
    pub fn has_clients(&self) -> bool {
        !self
            .hub
            .clients
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_empty()
    }

    /// Queues `data` on `channel` for every client subscribed to it; a full queue drops it (counted). Never
    /// blocks on a client.
    pub fn publish(&self, channel: u32, log_ns: u64, data: &[u8]) {
        let mut clients = self.hub.clients.lock().unwrap_or_else(|e| e.into_inner());
        clients.retain(|c| c.alive.load(Ordering::Relaxed));
        let mut payload: Option<Arc<[u8]>> = None;
        for c in clients.iter() {
            let subscribed = c
                .subs
                .get(channel as usize)
                .is_some_and(|s| s.load(Ordering::Relaxed) != 0);
            if !subscribed {
                continue;
            }
            let p = payload.get_or_insert_with(|| Arc::from(data)).clone();
            match c.tx.try_send((channel, log_ns, p)) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    self.hub.dropped.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Disconnected(_)) => c.alive.store(false, Ordering::Relaxed),
            }
        }
    }

    /// Stops serving; what it did, for summary.json's `live`.
    pub fn finish(&self) -> Value {
        self.hub.stop.store(true, Ordering::Relaxed);
        let accept = self.accept.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(a) = accept {
            let _ = a.join();
        }
        json!({
            "address": self.addr.to_string(),
            "connections": self.hub.connections.load(Ordering::Relaxed),
            "messages_sent": self.hub.sent.load(Ordering::Relaxed),
            "messages_dropped": self.hub.dropped.load(Ordering::Relaxed),
            "client_queue": CLIENT_QUEUE,
            "clients_refused": self.hub.refused.load(Ordering::Relaxed),
            "max_clients": MAX_CLIENTS,
        })
    }
}

fn accept_loop(listener: TcpListener, hub: Arc<Hub>) {
    while !hub.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, peer)) => {
                // The place is taken here, before the thread exists, so a burst of connections cannot overshoot.
                if hub.viewers.fetch_add(1, Ordering::SeqCst) >= MAX_CLIENTS {
                    hub.viewers.fetch_sub(1, Ordering::SeqCst);
                    // One line for the first refusal; the others are counted (summary.json's `live`), so that a
                    // flood of connections cannot flood stderr either.
                    let before = hub.refused.fetch_add(1, Ordering::Relaxed);
                    refuse(stream);
                    if before == 0 {
                        eprintln!(
                            "live view: client {peer} refused: {MAX_CLIENTS} viewers are connected (the limit; \
                             further refusals are counted in summary.json's live.clients_refused)"
                        );
                    }
                    continue;
                }
                let h = hub.clone();
                let spawned = std::thread::Builder::new()
                    .name("ctrlgraph-live-client".into())
                    .spawn(move || {
                        let _place = Place(&h.viewers);
                        if let Err(e) = serve(stream, &h) {
                            eprintln!("live view: client {peer} dropped: {e}");
                        }
                    });
                if spawned.is_err() {
                    hub.viewers.fetch_sub(1, Ordering::SeqCst);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => {
                eprintln!("live view: accept failed: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// A viewer's place in [`Hub::viewers`], given back when its thread ends, however it ends.
struct Place<'a>(&'a AtomicUsize);

impl Drop for Place<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Answers a connection over [`MAX_CLIENTS`] with HTTP 503 and closes it, on the accept thread, without waiting:
/// whatever of its request has arrived is read first (so that the close does not reset the answer away).
fn refuse(stream: TcpStream) {
    use std::io::{Read, Write};
    let mut stream = stream;
    if stream.set_nonblocking(true).is_ok() {
        let mut buf = [0u8; 4096];
        for _ in 0..4 {
            match stream.read(&mut buf) {
                Ok(n) if n > 0 => {}
                _ => break,
            }
        }
    }
    let _ = stream.write_all(
        b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
    );
    let _ = stream.shutdown(std::net::Shutdown::Both);
}

const SUBPROTOCOL: &str = "foxglove.websocket.v1";

fn serve(stream: TcpStream, hub: &Hub) -> Result<(), String> {
    use tungstenite::handshake::server::{ErrorResponse, Request, Response};
    use tungstenite::Message;
    stream.set_nonblocking(false).map_err(|e| e.to_string())?;
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .map_err(|e| e.to_string())?;
    stream
        .set_write_timeout(Some(Duration::from_secs(1)))
        .map_err(|e| e.to_string())?;
    let _ = stream.set_nodelay(true);
    // A small kernel send buffer: a viewer that stops reading backs up into its own queue (and loses messages)
    // after ~128 KiB instead of several MB of stale data (Linux doubles the value for its bookkeeping).
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let v: libc::c_int = 128 * 1024;
        // SAFETY: a valid socket, a pointer to an int and its size.
        unsafe {
            libc::setsockopt(
                stream.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_SNDBUF,
                (&v as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
    }
    let choose = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("Sec-WebSocket-Protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .any(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
        if offered {
            resp.headers_mut().insert(
                "Sec-WebSocket-Protocol",
                SUBPROTOCOL.parse().expect("a header value"),
            );
        }
        Ok(resp)
    };
    // The frame limit too: a frame header declaring more is refused before its payload is buffered (tungstenite
    // reserves a frame's declared length at once).
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_write_buffer_size(1 << 20)
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE));
    let mut ws = tungstenite::accept_hdr_with_config(stream, choose, Some(config))
        .map_err(|e| format!("WebSocket handshake: {e}"))?;
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(2)))
        .map_err(|e| e.to_string())?;
    let (tx, rx): (SyncSender<Msg>, Receiver<Msg>) = sync_channel(CLIENT_QUEUE);
    let me = Arc::new(Client {
        tx,
        subs: (0..hub.channels.len()).map(|_| AtomicU64::new(0)).collect(),
        alive: AtomicBool::new(true),
    });
    let info = json!({
        "op": "serverInfo", "name": "ctrlgraph", "capabilities": [], "supportedEncodings": [],
        "metadata": {}, "sessionId": format!("{}", std::process::id()),
    });
    let adv = json!({"op": "advertise", "channels": hub.channels});
    ws.send(Message::text(info.to_string()))
        .map_err(|e| e.to_string())?;
    ws.send(Message::text(adv.to_string()))
        .map_err(|e| e.to_string())?;
    hub.connections.fetch_add(1, Ordering::Relaxed);
    hub.clients
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(me.clone());
    let result = client_loop(&mut ws, hub, &me, &rx);
    me.alive.store(false, Ordering::Relaxed);
    result
}

fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut))
}

fn client_loop(
    ws: &mut tungstenite::WebSocket<TcpStream>,
    hub: &Hub,
    me: &Client,
    rx: &Receiver<Msg>,
) -> Result<(), String> {
    use tungstenite::Message;
    let mut frame = Vec::with_capacity(1024);
    // This thread's own map of subscription id → channel (at most one per channel), for `unsubscribe`.
    let mut ids: HashMap<u32, u32> = HashMap::new();
    loop {
        if hub.stop.load(Ordering::Relaxed) {
            let _ = ws.close(None);
            let _ = ws.flush();
            return Ok(());
        }
        match ws.read() {
            Ok(Message::Text(t)) => handle(t.as_str(), me, &mut ids)?,
            Ok(Message::Binary(_)) => {
                return Err("sent a binary message, which this server does not take".into())
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(e) if would_block(&e) => {}
            Err(tungstenite::Error::ConnectionClosed) => return Ok(()),
            Err(e) => return Err(e.to_string()),
        }
        // Send what is queued; a socket that does not drain leaves it queued (and the publisher drops new ones).
        let mut wrote = false;
        for _ in 0..CLIENT_QUEUE {
            let Ok((channel, log_ns, data)) = rx.try_recv() else {
                break;
            };
            let sub = me
                .subs
                .get(channel as usize)
                .map_or(0, |s| s.load(Ordering::Relaxed));
            // Unsubscribed since it was queued.
            let Some(sub) = sub.checked_sub(1).map(|s| s as u32) else {
                continue;
            };
            frame.clear();
            frame.push(1u8);
            frame.extend_from_slice(&sub.to_le_bytes());
            frame.extend_from_slice(&log_ns.to_le_bytes());
            frame.extend_from_slice(&data);
            match ws.write(Message::binary(frame.clone())) {
                Ok(()) => {
                    hub.sent.fetch_add(1, Ordering::Relaxed);
                    wrote = true;
                }
                Err(tungstenite::Error::WriteBufferFull(_)) => {
                    hub.dropped.fetch_add(1, Ordering::Relaxed);
                    break;
                }
                Err(e) if would_block(&e) => break,
                Err(e) => return Err(e.to_string()),
            }
        }
        if wrote {
            match ws.flush() {
                Ok(()) => {}
                Err(e) if would_block(&e) => {}
                Err(e) => return Err(e.to_string()),
            }
        }
    }
}

/// A client's text message: `subscribe` / `unsubscribe`; anything else that is not JSON is an error (the client
/// is dropped), an operation this server does not offer is ignored, and so is a subscription of a channel it does
/// not advertise. A `subscribe` or `unsubscribe` of more entries than there are channels is an error: no client
/// needs more, and the work per message stays bounded by the channel count. A channel subscribed again under
/// another id is served under the new one. `ids` is this client's map of subscription id → channel; the channel
/// table `me.subs` is written one atomic at a time, with no lock.
fn handle(text: &str, me: &Client, ids: &mut HashMap<u32, u32>) -> Result<(), String> {
    let v: Value =
        serde_json::from_str(text).map_err(|e| format!("sent text that is not JSON ({e})"))?;
    let n = me.subs.len();
    let list = |key: &str| -> Result<&[Value], String> {
        let l = v[key].as_array().map_or(&[][..], Vec::as_slice);
        if l.len() > n {
            return Err(format!(
                "sent {} `{key}` entries in one message; this server has {n} channels (at most one subscription \
                 each)",
                l.len()
            ));
        }
        Ok(l)
    };
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in list("subscriptions")? {
                let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                    continue;
                };
                let (Ok(id), Some(ch)) = (
                    u32::try_from(id),
                    usize::try_from(ch).ok().filter(|&c| c < n),
                ) else {
                    continue;
                };
                // The id moves: its old channel loses it.
                if let Some(old) = ids.insert(id, ch as u32) {
                    if old as usize != ch {
                        let _ = me.subs[old as usize].compare_exchange(
                            u64::from(id) + 1,
                            0,
                            Ordering::Relaxed,
                            Ordering::Relaxed,
                        );
                    }
                }
                // The channel's earlier id, if another, is gone.
                let before = me.subs[ch].swap(u64::from(id) + 1, Ordering::Relaxed);
                if let Some(prev) = before.checked_sub(1).map(|p| p as u32) {
                    if prev != id {
                        ids.remove(&prev);
                    }
                }
            }
        }
        Some("unsubscribe") => {
            for id in list("subscriptionIds")? {
                let Some(id) = id.as_u64().and_then(|i| u32::try_from(i).ok()) else {
                    continue;
                };
                if let Some(ch) = ids.remove(&id) {
                    let _ = me.subs[ch as usize].compare_exchange(
                        u64::from(id) + 1,
                        0,
                        Ordering::Relaxed,
                        Ordering::Relaxed,
                    );
                }
            }
        }
        Some(_) => {}
        None => return Err("sent a JSON message without `op`".into()),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{pose_schema, scene_schema};
    use serde_json::Value;
    use std::path::Path;

    /// Every field with one `type` (a string) and every array with its `items`: what the JSON-schema readers of
    /// Foxglove and Lichtblick accept. Lichtblick 1.28 rejected `"type": ["number", "null"]` and an array without
    /// `items`, and then dropped every message of the channel (docs/monitoring.md).
    fn check(v: &Value, at: &str, bad: &mut Vec<String>) {
        let Some(o) = v.as_object() else { return };
        match o.get("type") {
            Some(Value::String(t)) if t == "array" && !o.contains_key("items") => {
                bad.push(format!("{at}: an array without `items`"))
            }
            Some(Value::String(_)) | None => {}
            Some(t) => bad.push(format!("{at}: `type` is {t}, not one type")),
        }
        if let Some(Value::Object(props)) = o.get("properties") {
            for (k, p) in props {
                check(p, &format!("{at}.{k}"), bad);
            }
        }
        if let Some(items) = o.get("items") {
            check(items, &format!("{at}[]"), bad);
        }
    }

    /// A connected viewer: the handshake done, `serverInfo` and `advertise` read.
    fn viewer(addr: std::net::SocketAddr) -> tungstenite::WebSocket<std::net::TcpStream> {
        let s = std::net::TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
            .unwrap();
        let mut req =
            tungstenite::client::IntoClientRequest::into_client_request(format!("ws://{addr}/"))
                .unwrap();
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            super::SUBPROTOCOL.parse().unwrap(),
        );
        let (mut ws, _) = tungstenite::client(req, s).expect("handshake");
        for _ in 0..2 {
            assert!(matches!(ws.read(), Ok(tungstenite::Message::Text(_))));
        }
        ws
    }

    /// Whether the server closed `ws` (within the 10 s read timeout; it stays open otherwise).
    fn closed_by_server(ws: &mut tungstenite::WebSocket<std::net::TcpStream>) -> bool {
        loop {
            match ws.read() {
                Ok(tungstenite::Message::Close(_)) => return true,
                Ok(_) => continue,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return false
                }
                Err(_) => return true,
            }
        }
    }

    /// Item 8 of issue 33: a frame whose header declares 16 MiB is refused on its header (the 1 MiB message limit
    /// bounds the frame too), before any of it is buffered: the client is dropped at once.
    #[test]
    fn a_frame_header_above_the_message_limit_drops_the_client() {
        use std::io::Write;
        let live = super::Live::bind("127.0.0.1:0", &[]).unwrap();
        let mut ws = viewer(live.addr());
        // FIN + text, masked, 64-bit length 16 MiB, a mask key; no payload follows.
        let mut header = vec![0x81u8, 0x80 | 127];
        header.extend_from_slice(&(16u64 << 20).to_be_bytes());
        header.extend_from_slice(&[1, 2, 3, 4]);
        ws.get_mut().write_all(&header).unwrap();
        assert!(closed_by_server(&mut ws), "still connected");
        live.finish();
    }

    /// Item 1 of issue 33: a subscribe of more channels than the server has is refused (the client is dropped)
    /// instead of scanned; a client may hold one subscription per channel.
    #[test]
    fn a_subscribe_of_more_channels_than_advertised_drops_the_client() {
        let live = super::Live::bind("127.0.0.1:0", &[]).unwrap();
        let mut ws = viewer(live.addr());
        let subs: Vec<String> = (0..20_000)
            .map(|i| format!("{{\"id\":{i},\"channelId\":{i}}}"))
            .collect();
        let msg = format!(
            "{{\"op\":\"subscribe\",\"subscriptions\":[{}]}}",
            subs.join(",")
        );
        ws.send(tungstenite::Message::text(msg)).unwrap();
        assert!(closed_by_server(&mut ws), "still connected");
        // A subscribe within the limit is served.
        let mut ok = viewer(live.addr());
        ok.send(tungstenite::Message::text(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":0}]}"#,
        ))
        .unwrap();
        let t0 = std::time::Instant::now();
        let frame = loop {
            live.publish(0, 5, b"{}");
            ok.get_ref()
                .set_read_timeout(Some(std::time::Duration::from_millis(20)))
                .unwrap();
            match ok.read() {
                Ok(tungstenite::Message::Binary(b)) => break b,
                _ => assert!(t0.elapsed().as_secs() < 10, "nothing sent"),
            }
        };
        assert_eq!(frame[0], 1);
        assert_eq!(&frame[1..5], &7u32.to_le_bytes());
        assert_eq!(&frame[13..], b"{}");
        live.finish();
    }

    /// Item 8 of issue 33: at most 16 viewers at once; the next handshake is refused (HTTP 503), and a viewer's
    /// place is free again once it leaves.
    #[test]
    fn more_viewers_than_the_limit_are_refused() {
        let live = super::Live::bind("127.0.0.1:0", &[]).unwrap();
        let mut held: Vec<_> = (0..16).map(|_| viewer(live.addr())).collect();
        let s = std::net::TcpStream::connect(live.addr()).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
            .unwrap();
        let req = tungstenite::client::IntoClientRequest::into_client_request(format!(
            "ws://{}/",
            live.addr()
        ))
        .unwrap();
        match tungstenite::client(req, s) {
            Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(r))) => {
                assert_eq!(r.status(), 503)
            }
            Err(e) => panic!("refused, but not with 503: {e}"),
            Ok(_) => panic!("a 17th viewer was served"),
        }
        let mut gone = held.pop().unwrap();
        let _ = gone.close(None);
        let _ = gone.flush();
        drop(gone);
        // Its thread notices within a few ms; a new viewer then takes the place.
        let t0 = std::time::Instant::now();
        let again = loop {
            let s = std::net::TcpStream::connect(live.addr()).unwrap();
            let req = tungstenite::client::IntoClientRequest::into_client_request(format!(
                "ws://{}/",
                live.addr()
            ))
            .unwrap();
            match tungstenite::client(req, s) {
                Ok((ws, _)) => break ws,
                Err(_) => assert!(t0.elapsed().as_secs() < 10, "the place was not freed"),
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        drop(again);
        drop(held);
        live.finish();
    }

    #[test]
    fn every_schema_is_one_the_viewers_read() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let plan = crate::load::load(&root.join("graphs/standalone/rlqr.ron"), &[], 0)
            .unwrap_or_else(|d| panic!("{}", d.render(false)))
            .plan;
        let mut bad = Vec::new();
        for c in crate::record::mcap::channels(&plan, true) {
            let schema: Value = serde_json::from_str(&c.schema).expect("a JSON schema");
            check(&schema, &c.topic, &mut bad);
        }
        check(&pose_schema(), "/pose", &mut bad);
        check(&scene_schema(), "/scene", &mut bad);
        assert!(bad.is_empty(), "schemas Lichtblick rejects: {bad:#?}");
        // The check itself catches both faults Lichtblick reported.
        let mut found = Vec::new();
        check(
            &serde_json::json!({"type": "object", "properties": {
                "v": {"type": "array", "items": {"type": ["number", "null"]}},
                "arrows": {"type": "array"}}}),
            "x",
            &mut found,
        );
        assert_eq!(found.len(), 2, "{found:?}");
    }
}
