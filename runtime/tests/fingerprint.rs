//! Every file a run reads is in its fingerprint (issue 32, item 6): the summary's `inputs` (path and SHA-256), the
//! `diagram_sha256`, and a sweep's `sweep.json`, which `merge` compares. Here: the file a `Dlqr(from: …)` block
//! linearises (not a part of the diagram itself), a scenario file, and shards of one sweep run against an edited
//! scenario.

mod common;

use common::{ctrlgraph, root, scratch, summary};
use std::path::Path;

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    format!("{:x}", Sha256::digest(bytes))
}

/// The `(path, sha256)` of `inputs` whose path ends in `name`.
fn input<'a>(s: &'a serde_json::Value, name: &str) -> Option<&'a str> {
    s["inputs"]
        .as_array()?
        .iter()
        .find(|i| i["path"].as_str().is_some_and(|p| p.ends_with(name)))
        .and_then(|i| i["sha256"].as_str())
}

#[test]
fn the_file_a_design_block_linearises_is_an_input_and_editing_it_changes_the_hash() {
    let d = scratch("dlqr");
    let part = d.join("plant.ron");
    let text = std::fs::read_to_string(root().join("graphs/parts/error_model.ron")).unwrap();
    std::fs::write(&part, &text).unwrap();
    let diagram = d.join("design.ron");
    std::fs::write(
        &diagram,
        r#"Diagram(
    name: "design_only",
    period: 0.01,
    blocks: { "design": Dlqr(from: "plant.ron", input: "plant.u", q: [1.2, 1.2, 1, 1, 1, 1, 5, 5], r: 0.15) },
    wires: [],
    probes: ["design.k"],
)"#,
    )
    .unwrap();
    let run = |out: &Path| {
        let (code, text) = ctrlgraph(&[
            "run",
            diagram.to_str().unwrap(),
            "--duration",
            "0.05",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{text}");
        summary(out)
    };
    let before = run(&d.join("before"));
    // Both files, with the SHA-256 of their bytes as on disk.
    assert_eq!(
        input(&before, "design.ron"),
        Some(sha256_hex(std::fs::read(&diagram).unwrap().as_slice()).as_str()),
        "{before}"
    );
    assert_eq!(
        input(&before, "plant.ron"),
        Some(sha256_hex(text.as_bytes()).as_str()),
        "{before}"
    );
    // A different plant: a different gain, and the run says so in its hash.
    std::fs::write(&part, text.replacen("0.995651", "0.99", 1)).unwrap();
    let after = run(&d.join("after"));
    assert_ne!(input(&after, "plant.ron"), input(&before, "plant.ron"));
    assert_eq!(input(&after, "design.ron"), input(&before, "design.ron"));
    assert_ne!(
        before["diagram_sha256"], after["diagram_sha256"],
        "editing the linearised file left diagram_sha256 unchanged"
    );
    let k = |dir: &str| std::fs::read_to_string(d.join(dir).join("log.csv")).unwrap();
    assert_ne!(k("before"), k("after"), "the gain did not follow the part");
}

#[test]
fn a_diagram_that_reads_no_file_keeps_the_hash_of_its_text() {
    let d = scratch("plain");
    let (code, text) = ctrlgraph(&[
        "run",
        "graphs/standalone/rlqr.ron",
        "--duration",
        "0.1",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    let s = summary(&d);
    let diagram = std::fs::read(root().join("graphs/standalone/rlqr.ron")).unwrap();
    assert_eq!(
        s["diagram_sha256"].as_str(),
        Some(sha256_hex(&diagram).as_str())
    );
    // The diagram, then the scenario it flew (the default, a shipped file).
    let inputs = s["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 2, "{s}");
    assert_eq!(inputs[0]["path"], "graphs/standalone/rlqr.ron");
    let scenario = std::fs::read(root().join("graphs/scenarios/gusts_turbulence.ron")).unwrap();
    assert_eq!(
        input(&s, "gusts_turbulence.ron"),
        Some(sha256_hex(&scenario).as_str()),
        "{s}"
    );
}

#[test]
fn merge_refuses_shards_run_against_an_edited_scenario_file_naming_it() {
    let d = scratch("merge");
    let scenario = d.join("windy.ron");
    let calm = "Scenario(name: \"windy\", duration: 1.0, world: (wind: (gusts: [], sigma_w: 0.0)))";
    std::fs::write(&scenario, calm).unwrap();
    let sweep = d.join("sweep.ron");
    std::fs::write(
        &sweep,
        format!(
            "Sweep(name: \"edited\", diagram: \"{}\", scenarios: [\"{}\"], seeds: 2)",
            root().join("graphs/standalone/pid.ron").display(),
            scenario.display()
        ),
    )
    .unwrap();
    let shard = |k: &str, out: &Path| {
        let (code, text) = ctrlgraph(&[
            "sweep",
            sweep.to_str().unwrap(),
            "--shard",
            k,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{text}");
    };
    shard("0/2", &d.join("s0"));
    // The world is edited between the shards: they ran against different scenarios.
    std::fs::write(&scenario, calm.replace("sigma_w: 0.0", "sigma_w: 0.5")).unwrap();
    shard("1/2", &d.join("s1"));
    let (code, text) = ctrlgraph(&[
        "merge",
        d.join("s0").to_str().unwrap(),
        d.join("s1").to_str().unwrap(),
        "--out",
        d.join("all").to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("windy.ron` differs") && text.contains("edited between shards"),
        "{text}"
    );
    assert!(!d.join("all").join("results.csv").exists());
    // Unedited, the same shards merge.
    std::fs::write(&scenario, calm).unwrap();
    shard("1/2", &d.join("s1b"));
    let (code, text) = ctrlgraph(&[
        "merge",
        d.join("s0").to_str().unwrap(),
        d.join("s1b").to_str().unwrap(),
        "--out",
        d.join("all2").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
}
