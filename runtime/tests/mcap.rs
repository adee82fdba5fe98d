//! `--record mcap` as a user meets it: a real-time simulated flight killed with SIGKILL leaves a `log.mcap` that
//! reads up to its last complete chunk, with at most about the last second lost, and whose messages are the rows of
//! `log.csv` (read here with the `mcap` crate's own reader; tests/mcap/check.py reads every file with the Python
//! package in `.ci/run`). And the refusals of `--record`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn ctrlgraph(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args(args)
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A JSON message's fields as numbers, read exactly (`str::parse::<f64>` is correctly rounded; serde_json without
/// its `float_roundtrip` feature may be 1 ulp off): a number or an array of numbers each; `null`, a boolean or a
/// string read as NaN.
fn fields(text: &str) -> BTreeMap<String, Vec<f64>> {
    let mut out = BTreeMap::new();
    let b = text.trim();
    let inner = &b[1..b.len() - 1];
    let mut rest = inner;
    while !rest.is_empty() {
        let (key, after) = rest[1..].split_once('"').unwrap();
        let after = after.trim_start().strip_prefix(':').unwrap().trim_start();
        let (value, next) = if let Some(a) = after.strip_prefix('[') {
            let (v, n) = a.split_once(']').unwrap();
            (v, n)
        } else if let Some(a) = after.strip_prefix('"') {
            let (_, n) = a.split_once('"').unwrap();
            ("null", n)
        } else {
            match after.find(',') {
                Some(k) => (&after[..k], &after[k..]),
                None => (after, ""),
            }
        };
        let nums = value
            .split(',')
            .filter(|v| !v.trim().is_empty())
            .map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        out.insert(key.to_string(), nums);
        rest = next
            .trim_start()
            .strip_prefix(',')
            .unwrap_or(next)
            .trim_start();
    }
    out
}

/// The 3-D channels of a diagram with an `Io` pose.
const SCENE: [&str; 3] = ["/pose", "/reference", "/scene"];

/// (topic, log time ns, sequence, fields, the channel's `columns` metadata).
type Msg = (String, u64, u32, BTreeMap<String, Vec<f64>>, Vec<String>);

/// The messages of a (possibly cut) MCAP file, read in order until the first record that does not read: (topic,
/// log time ns, sequence, fields), and whether the read stopped on an error (a cut) rather than the file's end.
fn read_messages(path: &Path) -> (Vec<Msg>, bool) {
    let bytes = std::fs::read(path).unwrap();
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap();
    let mut out = vec![];
    for m in stream {
        match m {
            Ok(m) => out.push((
                m.channel.topic.clone(),
                m.log_time,
                m.sequence,
                // The 3-D channels (`/pose`, `/reference`, `/scene`) are nested: tests/mcap/check.py reads them.
                if SCENE.contains(&m.channel.topic.as_str()) {
                    BTreeMap::new()
                } else {
                    fields(std::str::from_utf8(&m.data).unwrap())
                },
                m.channel
                    .metadata
                    .get("columns")
                    .map(|c| serde_json::from_str(c).unwrap())
                    .unwrap_or_default(),
            )),
            Err(_) => return (out, true),
        }
    }
    (out, false)
}

/// log.csv's complete rows (a row cut by the kill is dropped) and its header.
fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<&str> = text.split('\n').collect();
    lines.pop(); // after the last newline: empty, or the cut row
    let header = lines[0].split(',').map(String::from).collect::<Vec<_>>();
    let rows = lines[1..]
        .iter()
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_killed_flight_leaves_an_mcap_readable_up_to_its_last_complete_chunk() {
    let out = std::env::temp_dir().join(format!("cg-mcap-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let file = out.join("log.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ctrlgraph"))
        .args([
            "run",
            "graphs/standalone/rlqr.ron",
            "--io",
            "simflight",
            "--realtime",
            "--duration",
            "120",
            "--record",
            "both",
            "--out",
            out.to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The file is created just before the flight's clock starts: the last time it was not there bounds the
    // flight's start from below.
    let spawned = Instant::now();
    let mut absent = spawned;
    while !file.exists() {
        assert!(
            spawned.elapsed() < Duration::from_secs(60),
            "no log.mcap after 60 s"
        );
        absent = Instant::now();
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(3500));
    child.kill().unwrap(); // SIGKILL: nothing of the process runs after this
    let killed = Instant::now();
    child.wait().unwrap();
    let flight_s_at_kill_max = (killed - absent).as_secs_f64();

    let (msgs, cut) = read_messages(&file);
    let (header, rows) = csv_rows(&out.join("log.csv"));
    let flight: Vec<_> = msgs.iter().filter(|m| m.0 == "/flight").collect();
    assert!(
        flight.len() > 100,
        "{} /flight messages (cut: {cut})",
        flight.len()
    );
    let last_wall = flight.last().unwrap().3["wall_s"][0];
    let lost = flight_s_at_kill_max - last_wall;
    eprintln!(
        "killed at most {flight_s_at_kill_max:.3} s into the flight; log.mcap holds {} messages up to wall_s \
         {last_wall:.3} s (at most {lost:.3} s lost), log.csv {} rows; read stopped on a cut record: {cut}",
        msgs.len(),
        rows.len()
    );
    // The writer closes a chunk every second: at most about a second lost (slack for a loaded machine).
    assert!(
        lost < 2.5,
        "log.mcap lost {lost:.3} s before the kill (chunks close every 1 s)"
    );
    // Every message read matches log.csv's row of the same tick, to the bit.
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let probe = msgs
        .iter()
        .find(|m| m.0.starts_with("/probe/"))
        .unwrap()
        .0
        .clone();
    let mut compared = 0;
    for (i, m) in flight.iter().enumerate().take(rows.len()) {
        assert_eq!(m.2 as usize, i, "sequence");
        let row = &rows[i];
        assert_eq!(m.3["t"][0], row[0], "t of row {i}");
        assert_eq!(m.3["wall_s"][0], row[col("wall_s")]);
        assert_eq!(m.3["state"][0], row[col("state")]);
        for k in 0..4 {
            assert_eq!(m.3["sent_cmd"][k], row[col(&format!("sent.cmd[{k}]"))]);
        }
        compared += 1;
    }
    let probe_msgs: Vec<_> = msgs.iter().filter(|m| m.0 == probe).collect();
    for (i, m) in probe_msgs.iter().enumerate().take(rows.len()) {
        assert_eq!(m.2 as usize, i);
        assert_eq!(m.3["t"][0], rows[i][0]);
        for (name, v) in m.4.iter().zip(&m.3["value"]) {
            assert_eq!(v.to_bits(), rows[i][col(name)].to_bits(), "{name} row {i}");
        }
        assert_eq!(
            m.1,
            (rows[i][col("wall_s")] * 1e9).round() as u64,
            "log time"
        );
    }
    assert!(compared > 100);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn record_refusals_are_usage_errors() {
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--record",
        "mcap",
        "--no-log",
    ]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("`--no-log` writes no log"), "{err}");
    let (c, _, err) = ctrlgraph(&["run", "graphs/standalone/rlqr.ron", "--record", "hdf5"]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("csv") && err.contains("mcap"), "{err}");
    // An output folder that cannot be created is named before anything runs.
    let (c, _, err) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--io",
        "simflight",
        "--record",
        "mcap",
        "--out",
        "/proc/ctrlgraph-no",
    ]);
    assert_ne!(c, 0);
    assert!(err.contains("/proc/ctrlgraph-no"), "{err}");
}

#[test]
fn mcap_only_writes_no_csv_and_the_same_numbers() {
    let d = std::env::temp_dir().join(format!("cg-mcap-only-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let (a, b) = (d.join("csv"), d.join("mcap"));
    for (dir, rec) in [(&a, "csv"), (&b, "mcap")] {
        let (c, _, err) = ctrlgraph(&[
            "run",
            "graphs/standalone/rlqr.ron",
            "--duration",
            "2",
            "--record",
            rec,
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert_eq!(c, 0, "{err}");
    }
    assert!(!b.join("log.csv").exists());
    assert!(!a.join("log.mcap").exists());
    let (header, rows) = csv_rows(&a.join("log.csv"));
    let (msgs, cut) = read_messages(&b.join("log.mcap"));
    assert!(!cut);
    // Every CSV cell after `t` is in exactly one probe message of its row.
    let mut seen = 0;
    // The diagram has an `Io` pose and a trajectory: the 3-D channels, one message per row.
    for t in SCENE {
        assert_eq!(msgs.iter().filter(|m| m.0 == t).count(), rows.len(), "{t}");
    }
    for (topic, _, seq, body, columns) in msgs.iter().filter(|m| !SCENE.contains(&m.0.as_str())) {
        assert!(topic.starts_with("/probe/"), "{topic}");
        let row = &rows[*seq as usize];
        assert_eq!(body["t"][0], row[0]);
        assert_eq!(body["value"].len(), columns.len());
        for (name, v) in columns.iter().zip(&body["value"]) {
            let k = header.iter().position(|h| h == name).unwrap();
            assert_eq!(v.to_bits(), row[k].to_bits(), "{topic} {name}");
        }
        seen += columns.len();
    }
    assert_eq!(seen, rows.len() * (header.len() - 1));
    std::fs::remove_dir_all(&d).ok();
}
