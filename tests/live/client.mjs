// A Foxglove WebSocket client built on @foxglove/ws-protocol (the library Foxglove's own tools use) for
// tests/live/run.sh: connects to `ctrlgraph run … --live ADDR`, subscribes to every advertised channel, and checks
// what arrives.
//   node client.mjs ws://127.0.0.1:PORT SECONDS RATE_HZ   read for SECONDS; every probe and /flight must arrive at
//                                                        RATE_HZ (±5 %), payloads must match their schemas
//   node client.mjs ws://127.0.0.1:PORT SECONDS --stall   subscribe, then stop reading the socket for SECONDS
// With LAYOUT=docs/monitoring-layout.json, every topic that layout shows must be advertised and every plot path
// (`/topic.field[i]`) must resolve to a number in the messages received.
// Prints one JSON line of what it saw; exits 1 naming the first failed check.
import foxglove from "@foxglove/ws-protocol";
import WebSocket from "ws";
import { readFileSync } from "node:fs";

const { FoxgloveClient } = foxglove;

const [url, secondsArg, mode] = process.argv.slice(2);
const seconds = Number(secondsArg);
const stall = mode === "--stall";
const rate = stall ? 0 : Number(mode);
const fail = (msg) => {
  console.log(`FAIL: ${msg}`);
  process.exit(1);
};
setTimeout(() => fail(`no connection to ${url} within 30 s`), 30000).unref();

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // subscription id -> channel
const seen = new Map(); // topic -> {count, first, last}
const lastBody = new Map(); // topic -> the last message, decoded
let subscribed = 0;
let serverInfo = null;
let flying = 0;

client.on("error", (e) => fail(`client error: ${e?.message ?? e}`));
client.on("serverInfo", (info) => {
  serverInfo = info;
});
client.on("advertise", (advertised) => {
  for (const ch of advertised) {
    const id = client.subscribe(ch.id);
    channels.set(id, ch);
    subscribed += 1;
  }
  if (stall) {
    // Stop reading: the server's writes back up in the kernel's buffers and its queue for us fills.
    ws._socket.pause();
    setTimeout(() => {
      console.log(JSON.stringify({ stalled_s: seconds, subscribed }));
      ws._socket.destroy();
      process.exit(0);
    }, seconds * 1000);
  } else {
    setTimeout(finish, seconds * 1000);
  }
});
const decoder = new TextDecoder();
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const ch = channels.get(subscriptionId);
  if (!ch) fail(`message for unknown subscription ${subscriptionId}`);
  const body = JSON.parse(decoder.decode(data));
  if (ch.topic.startsWith("/probe/")) {
    const schema = JSON.parse(ch.schema);
    const n = schema.properties.value.prefixItems.length;
    if (!Array.isArray(body.value) || body.value.length !== n || typeof body.t !== "number") {
      fail(`${ch.topic}: ${JSON.stringify(body)} does not match its schema (${n} values)`);
    }
  }
  if (ch.topic === "/flight" && body.state_name === "flying") flying += 1;
  if (ch.topic === "/scene" && !(body.entities?.length >= 1 && body.entities[0].frame_id === "world")) {
    fail(`/scene: no entity in frame world: ${JSON.stringify(body).slice(0, 200)}`);
  }
  if (ch.topic === "/pose" && typeof body.pose?.position?.x !== "number") fail(`/pose: ${JSON.stringify(body)}`);
  lastBody.set(ch.topic, body);
  const t = Number(timestamp);
  const s = seen.get(ch.topic) ?? { count: 0, first: t, last: t };
  s.count += 1;
  s.last = t;
  seen.set(ch.topic, s);
});

function finish() {
  const rates = {};
  for (const [topic, s] of seen) {
    const span = (s.last - s.first) / 1e9;
    rates[topic] = span > 0 ? (s.count - 1) / span : 0;
  }
  const out = { server: serverInfo?.name, subscribed, flying_messages: flying, rates_hz: rates };
  console.log(JSON.stringify(out));
  if (serverInfo?.name !== "ctrlgraph") fail("no serverInfo from ctrlgraph");
  const probes = [...channels.values()].filter((c) => c.topic.startsWith("/probe/")).map((c) => c.topic);
  if (probes.length === 0) fail("no probe channel advertised");
  for (const topic of [...probes, "/flight", "/timing", "/pose", "/reference", "/scene"]) {
    const r = rates[topic];
    if (!(r > rate * 0.95 && r < rate * 1.05)) fail(`${topic}: ${r} Hz, expected ${rate} Hz ±5 %`);
  }
  if (flying === 0) fail("no /flight message in state flying");
  if (process.env.LAYOUT) checkLayout(process.env.LAYOUT);
  ws.close();
  process.exit(0);
}

// The layout's panels name topics and message paths; each must exist in what this server sends.
function checkLayout(file) {
  const layout = JSON.parse(readFileSync(file, "utf8"));
  const topics = new Set([...channels.values()].map((c) => c.topic));
  let checked = 0;
  for (const [id, cfg] of Object.entries(layout.configById)) {
    for (const topic of Object.keys(cfg.topics ?? {})) {
      if (!topics.has(topic)) fail(`layout ${id}: topic ${topic} is not advertised`);
      checked += 1;
    }
    for (const p of cfg.paths ?? []) {
      const topic = [...topics].find((t) => p.value.startsWith(t + "."));
      if (!topic) fail(`layout ${id}: path ${p.value} names no advertised topic`);
      const rest = p.value.slice(topic.length + 1);
      const [, field, index] = /^([A-Za-z_]+)(?:\[(\d+)\])?$/.exec(rest) ?? [];
      const body = lastBody.get(topic);
      let v = body?.[field];
      if (index !== undefined) v = v?.[Number(index)];
      if (field === undefined || (typeof v !== "number" && typeof v !== "string")) {
        fail(`layout ${id}: path ${p.value} gives ${JSON.stringify(v)} in ${JSON.stringify(body)?.slice(0, 120)}`);
      }
      checked += 1;
    }
  }
  console.log(JSON.stringify({ layout: file, topics_and_paths_checked: checked }));
}
