#!/usr/bin/env python3
"""Reads the log.mcap of ctrlgraph run folders with the `mcap` package (PyPI, an independent reader) and checks it
against the same folder's log.csv and summary.json, number for number:

* every probe channel has one message per log.csv row, in order (sequence 0, 1, ...), its `t` and `value` equal
  to the row's `t` and the channel's columns (exact float equality; NaN/inf in the CSV is null in the JSON);
* a flight's `/flight` channel equals the log's flight columns, and `/timing` has one message per tick whose
  missed count, largest start delay and largest work time equal summary.json's `timing` exactly;
* a diagram with an `Io` block (every flight; a run whose summary.json `io` is not `none`) has `/pose`, `/scene`
  and, with a trajectory, `/reference`, one message per row at the probes' log times (the header timestamps too);
  the positions equal log.csv's columns of the port named by the channel's `source` metadata (`drone.pose`,
  `traj.qd`) where log.csv has them, and in any case are finite; `/scene`'s drone box and reference sphere sit at
  `/pose` and `/reference`. A diagram without `Io` has no 3-D channel;
* the attachments are the diagram's files (equal to the files on disk) and their SHA-256 is summary.json's
  `diagram_sha256`; the `summary` metadata is summary.json, the `metrics` metadata its metrics.

`--cut` is for a file whose writer was killed (kill -9): it is read sequentially up to the first record that does
not read, every complete message before that must match the CSV's rows, and there must be some.

Usage: check.py [--cut] DIR...   (run from the repository root; exit 1 naming the first mismatch)
"""

import hashlib
import json
import math
import os
import re
import sys

from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

FLIGHT_COLUMNS = ["wall_s", "state", "pose_age_s", "sent.cmd[0]", "sent.cmd[1]", "sent.cmd[2]", "sent.cmd[3]",
                  "send_errors"]


class Mismatch(Exception):
    pass


def read_csv(path, cut):
    with open(path, encoding="utf-8") as f:
        text = f.read()
    lines = text.split("\n")
    # A file cut mid-row: its last line has no newline and is dropped.
    if lines and lines[-1] == "":
        lines.pop()
    elif cut:
        lines.pop()
    else:
        raise Mismatch(f"{path}: does not end with a newline")
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise Mismatch(f"{path}: row {i + 1} has {len(r)} cells, the header {len(header)}")
    return header, rows


def same(json_value, csv_text, what):
    """A JSON number (or null) against a CSV cell: the same float, or null for a non-finite cell."""
    x = float(csv_text)
    if not math.isfinite(x):
        if json_value is not None:
            raise Mismatch(f"{what}: CSV {csv_text}, MCAP {json_value!r} (expected null)")
        return
    if json_value is None or isinstance(json_value, bool) or float(json_value) != x:
        raise Mismatch(f"{what}: CSV {csv_text}, MCAP {json_value!r}")


def read_full(path):
    """Schemas, channels, messages per channel, attachments and metadata, through the index (seeking reader)."""
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise Mismatch(f"{path}: no summary section (the writer did not finish)")
        messages = {}
        channels = {}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            channels[channel.id] = channel
            messages.setdefault(channel.id, []).append(message)
        for cid, ch in summary.channels.items():
            channels.setdefault(cid, ch)
        stats = summary.statistics
        total = sum(len(v) for v in messages.values())
        if stats is not None and stats.message_count != total:
            raise Mismatch(f"{path}: statistics say {stats.message_count} messages, {total} read")
        attachments = list(reader.iter_attachments())
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        schemas = dict(summary.schemas)
    return schemas, channels, messages, attachments, metadata


def read_cut(path):
    """The same, read sequentially until the first record that does not read (a killed writer's tail)."""
    schemas, channels, messages, attachments, metadata = {}, {}, {}, [], {}
    stopped = None
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f, validate_crcs=True).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Message):
                    messages.setdefault(r.channel_id, []).append(r)
                elif isinstance(r, Attachment):
                    attachments.append(r)
                elif isinstance(r, Metadata):
                    metadata[r.name] = r.metadata
        except Exception as e:  # the cut: EndOfFile, a short struct, a chunk shorter than its length
            stopped = f"{type(e).__name__}: {e}"
    return schemas, channels, messages, attachments, metadata, stopped


SCENE_TOPICS = ["/pose", "/reference", "/scene"]


def pose_of(body, what):
    """position [x, y, z] and orientation [x, y, z, w] of a foxglove.PoseInFrame / SceneUpdate pose."""
    p, o = body["position"], body["orientation"]
    pos, ori = [p["x"], p["y"], p["z"]], [o["x"], o["y"], o["z"], o["w"]]
    for v in pos + ori:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise Mismatch(f"{what}: {v!r} is not a finite number")
    return pos, ori


def check_scene(by_topic, messages, times, rows, col, expected, cut, mcap_path):
    """The 3-D channels against the probes' log times and log.csv; returns how many numbers equal log.csv."""
    present = [t for t in SCENE_TOPICS if t in by_topic]
    if not expected:
        if present:
            raise Mismatch(f"{mcap_path}: 3-D channels {present} in a diagram without an Io block")
        return 0
    for t in ["/pose", "/scene"]:
        if t not in by_topic:
            raise Mismatch(f"{mcap_path}: a diagram with an Io block without {t}")
    decoded = {}
    for topic in present:
        ch = by_topic[topic]
        msgs = messages.get(ch.id, [])
        n = min(len(msgs), len(times)) if cut else len(msgs)
        if cut and n == 0:
            raise Mismatch(f"{mcap_path}: {topic}: no complete message before the cut")
        if not cut and n != len(times):
            raise Mismatch(f"{topic}: {n} messages, the probes {len(times)} (log.csv {len(rows)} rows)")
        out = []
        for i in range(n):
            m = msgs[i]
            what = f"{topic} message {i}"
            if m.sequence != i:
                raise Mismatch(f"{what}: sequence {m.sequence}")
            if m.log_time != times[i]:
                raise Mismatch(f"{what}: log time {m.log_time}, the probes' {times[i]}")
            body = json.loads(m.data)
            stamp = body["timestamp"] if topic != "/scene" else body["entities"][0]["timestamp"]
            if stamp["sec"] * 1_000_000_000 + stamp["nsec"] != m.log_time:
                raise Mismatch(f"{what}: timestamp {stamp}, log time {m.log_time}")
            out.append(body)
        decoded[topic] = out
    checked = 0
    poses = {}
    for topic in ["/pose", "/reference"]:
        if topic not in decoded:
            continue
        ch = by_topic[topic]
        src = ch.metadata.get("source")
        if not src:
            raise Mismatch(f"{topic}: no `source` metadata")
        poses[topic] = []
        for i, body in enumerate(decoded[topic]):
            what = f"{topic} message {i}"
            if body["frame_id"] != "world":
                raise Mismatch(f"{what}: frame {body['frame_id']!r}")
            pos, ori = pose_of(body["pose"], what)
            poses[topic].append(pos)
            if f"{src}[2]" not in col:
                continue
            row = rows[i]
            for k in range(3):
                x = float(row[col[f"{src}[{k}]"]])
                want = x if math.isfinite(x) else 0.0
                if pos[k] != want:
                    raise Mismatch(f"{what}: position[{k}] {pos[k]!r}, log.csv {src}[{k}] {row[col[f'{src}[{k}]']]}")
                checked += 1
            if topic == "/pose" and f"{src}[3]" in col:
                psi = float(row[col[f"{src}[3]"]])
                psi = psi if math.isfinite(psi) else 0.0
                want = [0.0, 0.0, math.sin(psi / 2), math.cos(psi / 2)]
                if any(abs(a - b) > 1e-12 for a, b in zip(ori, want)):
                    raise Mismatch(f"{what}: orientation {ori}, ψ = {src}[3] = {psi!r} gives {want}")
            elif topic == "/reference" and ori != [0, 0, 0, 1]:
                raise Mismatch(f"{what}: orientation {ori}, expected none")
    for i, body in enumerate(decoded["/scene"]):
        what = f"/scene message {i}"
        ents = {e["id"]: e for e in body["entities"]}
        want_ids = ["drone", "reference"] if "/reference" in decoded else ["drone"]
        if [e["id"] for e in body["entities"]] != want_ids:
            raise Mismatch(f"{what}: entities {list(ents)}, expected {want_ids}")
        pos, _ = pose_of(ents["drone"]["cubes"][0]["pose"], what + " drone")
        if i < len(poses["/pose"]) and pos != poses["/pose"][i]:
            raise Mismatch(f"{what}: the drone at {pos}, /pose {poses['/pose'][i]}")
        if "reference" in ents:
            rpos, _ = pose_of(ents["reference"]["spheres"][0]["pose"], what + " reference")
            if i < len(poses["/reference"]) and rpos != poses["/reference"][i]:
                raise Mismatch(f"{what}: the reference at {rpos}, /reference {poses['/reference'][i]}")
    return checked


CHANGE_LINE = re.compile(r"^\s*\(t: ([^,]+), tick: (\d+), set: (\{.*\})\),$")


def check_parameters(d, summary, by_topic, messages, mcap_path):
    """/parameters against changes.ron (each applied change, its tick and value) and summary.json (counts)."""
    ch = by_topic.get("/parameters")
    if ch is None:
        raise Mismatch(f"{mcap_path}: a run with --changes without a /parameters channel")
    msgs = messages.get(ch.id, [])
    bodies = [json.loads(m.data) for m in msgs]
    period = summary["period_s"]
    for m, b in zip(msgs, bodies):
        if b["t"] != b["tick"] * period or m.log_time != round(b["tick"] * period * 1e9):
            raise Mismatch(f"/parameters: {b} logged at {m.log_time} ns, not at tick {b['tick']}")
    applied = [b for b in bodies if b["applied"]]
    refused = [b for b in bodies if not b["applied"]]
    if len(applied) != summary["changes"]["applied"] or len(refused) != len(summary["changes"]["refused"]):
        raise Mismatch(f"/parameters: {len(applied)} applied, {len(refused)} refused; summary.json {summary['changes']}")
    # changes.ron's entries are JSON inside: `(t: 2.0, tick: 200, set: {"ctrl.kp": [0.6, ...]}),`.
    recorded = []
    with open(os.path.join(d, "changes.ron"), encoding="utf-8") as f:
        for line in f:
            m = CHANGE_LINE.match(line)
            if m:
                for name, v in json.loads(m.group(3)).items():
                    recorded.append((int(m.group(2)), name, v if isinstance(v, list) else [v]))
    got = sorted((b["tick"], b["name"], b["value"]) for b in applied)
    if got != sorted(recorded):
        raise Mismatch(f"/parameters {got}, changes.ron {sorted(recorded)}")
    return sum(len(b["value"]) for b in applied)


def check_dir(d, cut):
    csv_path = os.path.join(d, "log.csv")
    mcap_path = os.path.join(d, "log.mcap")
    header, rows = read_csv(csv_path, cut)
    col = {name: i for i, name in enumerate(header)}
    stopped = None
    if cut:
        schemas, channels, messages, attachments, metadata, stopped = read_cut(mcap_path)
        summary = None
    else:
        schemas, channels, messages, attachments, metadata = read_full(mcap_path)
        with open(os.path.join(d, "summary.json"), encoding="utf-8") as f:
            summary = json.load(f)
    by_topic = {ch.topic: ch for ch in channels.values()}
    probe_channels = [ch for ch in channels.values() if ch.topic.startswith("/probe/")]
    if not probe_channels:
        raise Mismatch(f"{mcap_path}: no probe channel")
    # Every column of log.csv after `t` (and a flight's own columns) belongs to exactly one probe channel.
    probe_cols = [c for c in header[1:] if c not in FLIGHT_COLUMNS]
    covered = []
    checked = 0
    for ch in sorted(probe_channels, key=lambda c: c.topic):
        names = json.loads(ch.metadata["columns"])
        covered += names
        schema = json.loads(schemas[ch.schema_id].data)
        titles = [p["title"] for p in schema["properties"]["value"]["prefixItems"]]
        if titles != names:
            raise Mismatch(f"{ch.topic}: schema names {titles}, channel metadata {names}")
        msgs = messages.get(ch.id, [])
        n = len(msgs)
        if cut:
            # What was written before the kill: the CSV and the MCAP each lose their own tail.
            n = min(n, len(rows))
            if n == 0:
                raise Mismatch(f"{mcap_path}: {ch.topic}: no complete message before the cut")
        elif n != len(rows):
            raise Mismatch(f"{ch.topic}: {n} messages, log.csv {len(rows)} rows")
        for i in range(n):
            m = msgs[i]
            if m.sequence != i:
                raise Mismatch(f"{ch.topic}: message {i} has sequence {m.sequence}")
            body = json.loads(m.data)
            row = rows[i]
            same(body["t"], row[0], f"{ch.topic} message {i} t")
            if len(body["value"]) != len(names):
                raise Mismatch(f"{ch.topic} message {i}: {len(body['value'])} values for {len(names)} columns")
            for name, v in zip(names, body["value"]):
                same(v, row[col[name]], f"{ch.topic} message {i} {name} (log.csv row {i + 1})")
                checked += 1
    # The probes' log times, row by row (every probe channel has the same ones).
    first = sorted(probe_channels, key=lambda c: c.topic)[0]
    times = [m.log_time for m in messages.get(first.id, [])]
    for ch in probe_channels:
        other = [m.log_time for m in messages.get(ch.id, [])]
        k = min(len(other), len(times))
        if other[:k] != times[:k]:
            raise Mismatch(f"{ch.topic}: log times differ from {first.topic}'s")
    if cut:
        times = times[:len(rows)]
    flight = "wall_s" in col
    has_io = flight or (summary is not None and summary.get("io") != "none")
    checked += check_scene(by_topic, messages, times, rows, col, has_io, cut, mcap_path)
    if sorted(covered) != sorted(probe_cols):
        raise Mismatch(f"{mcap_path}: probe channels cover {covered}, log.csv has {probe_cols}")
    if flight:
        ch = by_topic.get("/flight")
        if ch is None:
            raise Mismatch(f"{mcap_path}: a flight without a /flight channel")
        msgs = messages.get(ch.id, [])
        n = min(len(msgs), len(rows)) if cut else len(msgs)
        if not cut and n != len(rows):
            raise Mismatch(f"/flight: {n} messages, log.csv {len(rows)} rows")
        for i in range(n):
            body = json.loads(msgs[i].data)
            row = rows[i]
            what = f"/flight message {i}"
            same(body["t"], row[0], what + " t")
            for key in ["wall_s", "state", "pose_age_s", "send_errors"]:
                same(body[key], row[col[key]], f"{what} {key}")
                checked += 1
            for k in range(4):
                same(body["sent_cmd"][k], row[col[f"sent.cmd[{k}]"]], f"{what} sent_cmd[{k}]")
                checked += 1
        ch = by_topic.get("/timing")
        if ch is None:
            raise Mismatch(f"{mcap_path}: a flight without a /timing channel")
        timing = [json.loads(m.data) for m in messages.get(ch.id, [])]
        if summary is not None:
            t = summary["timing"]
            if len(timing) != summary["ticks"]:
                raise Mismatch(f"/timing: {len(timing)} messages, summary.json ticks {summary['ticks']}")
            missed = sum(1 for x in timing if x["missed"])
            if missed != t["missed_deadlines"] or timing[-1]["missed_total"] != missed:
                raise Mismatch(f"/timing: {missed} missed, summary.json {t['missed_deadlines']}")
            for key, sk in [("start_late_us", "start_late_us"), ("work_us", "tick_work_us")]:
                top = max(x[key] for x in timing)
                if top != t[sk]["max"]:
                    raise Mismatch(f"/timing: largest {key} {top!r}, summary.json {sk}.max {t[sk]['max']!r}")
    # A run with --changes: /parameters holds every change at its tick, as changes.ron and summary.json say.
    if summary is not None and "changes" in summary:
        checked += check_parameters(d, summary, by_topic, messages, mcap_path)
    elif "/parameters" in by_topic:
        raise Mismatch(f"{mcap_path}: a /parameters channel in a run without --changes")
    # The diagram: its files as attachments, and their hash; inputs.json fingerprints every file the run read.
    files = [a for a in attachments if a.name not in ("diagram.sha256", "inputs.json")]
    sha = [a for a in attachments if a.name == "diagram.sha256"]
    listed = [a for a in attachments if a.name == "inputs.json"]
    if not files or len(sha) != 1 or len(listed) != 1:
        raise Mismatch(f"{mcap_path}: attachments {[a.name for a in attachments]}: expected the diagram's files, "
                       "inputs.json and diagram.sha256")
    inputs = json.loads(listed[0].data)
    h = hashlib.sha256()
    for a in files:
        h.update(a.data)
        # Every attachment is compared: one that names no file is a failure, not a skip.
        if not os.path.isfile(a.name):
            raise Mismatch(f"attachment {a.name} names no file on disk (check.py runs from the repository root)")
        with open(a.name, "rb") as f:
            if f.read() != a.data:
                raise Mismatch(f"attachment {a.name} differs from the file on disk")
    # inputs.json: the diagram's files first, then what its blocks read and the scenario; each hash is that of
    # the file on disk. The blocks' files (role "block") enter diagram_sha256 by their hashes (runtime/src/load.rs).
    for i in inputs:
        with open(i["path"], "rb") as f:
            if hashlib.sha256(f.read()).hexdigest() != i["sha256"]:
                raise Mismatch(f"inputs.json: {i['path']} has another SHA-256 on disk")
    if [i["path"] for i in inputs[:len(files)]] != [a.name for a in files]:
        raise Mismatch(f"inputs.json does not start with the diagram's files: {inputs}")
    for i in inputs:
        if i["role"] == "block":
            h.update(i["sha256"].encode())
    if summary is not None and summary.get("inputs") != inputs:
        raise Mismatch(f"summary.json inputs {summary.get('inputs')}, inputs.json {inputs}")
    if sha[0].data.decode().strip() != h.hexdigest():
        raise Mismatch(f"diagram.sha256 {sha[0].data!r}, the attachments hash to {h.hexdigest()}")
    if summary is not None:
        if summary.get("diagram_sha256") != h.hexdigest():
            raise Mismatch(f"summary.json diagram_sha256 {summary.get('diagram_sha256')}, attachments {h.hexdigest()}")
        if json.loads(metadata["summary"]["summary.json"]) != summary:
            raise Mismatch(f"{mcap_path}: the summary metadata differs from summary.json")
        runs = summary.get("runs", 1)
        metrics = metadata["metrics"]
        if runs == 1:
            want = {k: v for k, v in summary["metrics"].items()}
            got = {k: json.loads(v) for k, v in metrics.items()}
            if got != want:
                raise Mismatch(f"{mcap_path}: metrics metadata {got}, summary.json {want}")
    n_msgs = sum(len(v) for v in messages.values())
    tail = f", read up to: {stopped}" if stopped else ""
    scene = [t for t in SCENE_TOPICS if t in by_topic]
    print(f"ok {d}: {len(channels)} channels ({', '.join(scene) or 'no 3-D'}), {n_msgs} messages, {checked} numbers "
          f"equal to log.csv, "
          f"{len(files)} diagram file(s), sha256 {h.hexdigest()[:12]}{tail}")


def main(argv):
    cut = "--cut" in argv
    dirs = [a for a in argv if a != "--cut"]
    if not dirs:
        print(__doc__)
        return 2
    for d in dirs:
        try:
            check_dir(d, cut)
        except (Mismatch, KeyError, OSError, ValueError) as e:
            print(f"FAIL {d}: {type(e).__name__}: {e}")
            return 1
    print(f"{len(dirs)} passed, 0 failed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
