//! Limits at both ends and the metrics' options, against hand computations: the base period's accepted range
//! (1 µs to 1 h, inclusive), `TrackingError`'s ℓ1 and ℓ2 norms, and a `bad-metric`.

use ctrlgraph::run::{run, RunError, RunOptions};

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("cg-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    f
}

fn codes(file: &std::path::Path) -> Vec<String> {
    match ctrlgraph::load::load(file, &[], 0) {
        Ok(_) => vec![],
        Err(d) => d.0.iter().map(|x| x.code.as_str().to_string()).collect(),
    }
}

#[test]
fn period_limits_are_inclusive_at_both_ends() {
    for (p, ok) in [
        ("1e-6", true),
        ("3600.0", true),
        ("9.99e-7", false),
        ("3600.5", false),
        ("0.0", false),
        ("-0.01", false),
    ] {
        let f = write(
            &format!("period_{p}.ron"),
            &format!("Diagram(name: \"p\", period: {p}, blocks: {{ \"c\": Constant(value: 1.0) }}, wires: [])"),
        );
        let c = codes(&f);
        if ok {
            assert!(c.is_empty(), "period {p} must load: {c:?}");
        } else {
            assert_eq!(c, ["bad-period"], "period {p}");
        }
    }
}

fn tracking(norm: &str) -> Result<serde_json::Map<String, serde_json::Value>, RunError> {
    let f = write(
        &format!("track_{norm}.ron"),
        &format!(
            r#"Diagram(name: "track", period: 0.5,
                blocks: {{ "a": Step(time: 1.0, before: [3.0, 4.0, 0.0], after: [6.0, 8.0, 0.0]), "r": Constant(value: [0.0, 0.0, 0.0]) }},
                wires: [], probes: ["a.y"],
                metrics: [TrackingError(actual: "a.y", reference: "r.y", norm: "{norm}", peak_after: 0.0)])"#
        ),
    );
    let out = f.with_extension("out");
    let r = run(&RunOptions {
        file: f,
        runs: 1,
        duration: Some(2.0),
        out: Some(out.clone()),
        record: false,
        ..Default::default()
    });
    std::fs::remove_dir_all(&out).ok();
    r.map(|r| r.summary.metrics)
}

#[test]
fn tracking_error_norms_by_hand() {
    // Ticks at t = 0, 0.5, 1, 1.5 s: error (3, 4, 0) twice, then (6, 8, 0) twice. ℓ1: 7, 7, 14, 14 (mean 10.5,
    // peak 14); ℓ2: 5, 5, 10, 10 (mean 7.5, peak 10). A root-mean-square over time would give 7.91 for ℓ2, a norm of
    // the mean error vector 7.5 too but 10.5 → 10.5 for ℓ1 only by accident, so both norms are checked.
    let l1 = tracking("l1").unwrap();
    assert_eq!(l1["mae_m"], 10.5);
    assert_eq!(l1["peak_m"], 14.0);
    let l2 = tracking("l2").unwrap();
    assert_eq!(l2["mae_m"], 7.5);
    assert_eq!(l2["peak_m"], 10.0);
    match tracking("l3") {
        Err(RunError::Load(d)) => {
            let text = d.render(false);
            assert!(
                d.0.iter().any(|x| x.code.as_str() == "bad-metric"),
                "{text}"
            );
            assert!(text.contains("unknown norm `l3`"), "{text}");
        }
        other => panic!("norm l3 must be a bad-metric, got {other:?}"),
    }
}

/// A chain of 100 parts, each using the next: refused with the depth limit (it overflowed the stack at 3000).
#[test]
fn a_deep_chain_of_parts_is_refused_not_a_crash() {
    let dir = std::env::temp_dir().join(format!("cg-deep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let n = 100;
    for k in 0..n {
        let inner = if k + 1 < n {
            format!("\"next\": Subsystem(file: \"part{}.ron\"),", k + 1)
        } else {
            String::new()
        };
        std::fs::write(
            dir.join(format!("part{k}.ron")),
            format!("Diagram(name: \"p{k}\", period: 0.01, blocks: {{ {inner} \"c\": Constant(value: 1.0) }}, wires: [])"),
        )
        .unwrap();
    }
    let Err(d) = ctrlgraph::load::load(&dir.join("part0.ron"), &[], 0) else {
        panic!("a chain of {n} parts must be refused");
    };
    let text = d.render(false);
    assert!(
        d.0.iter().any(|x| x.code.as_str() == "subsystem-depth"),
        "{text}"
    );
    assert!(text.contains("more than the limit of 64"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_infinite_rate_leaves_a_direction_free_and_nan_is_still_refused() {
    // docs/blocks.md: `inf` leaves a direction of RateLimiter free (issue 33 item 17: it was refused as non-finite).
    let plan = |rising: &str| {
        let text = format!(
            "Diagram(name: \"r\", period: 0.01, blocks: {{ \"s\": Step(time: 0.05, before: 0.0, after: 5.0), \
             \"r\": RateLimiter(rising: {rising}, falling: -1.0) }}, wires: [(\"s.y\", \"r.u\")])"
        );
        ctrlgraph_core::load_plan_str(
            std::path::Path::new("rate.ron"),
            &text,
            &ctrlgraph_blocks::registry(),
            &ctrlgraph_core::Overrides::default(),
            0,
        )
        .map_err(|d| d.render(false))
    };
    let at_the_step = |rising: &str| {
        let mut p = plan(rising).unwrap_or_else(|e| panic!("{e}"));
        p.run(5);
        p.output_phase();
        p.signal("r.y").unwrap()[0]
    };
    // Rising freely, the step of 5 at t = 0.05 s passes at once; at 1 /s it moves 0.01 in that tick.
    assert_eq!(at_the_step("inf"), 5.0);
    assert!((at_the_step("1.0") - 0.01).abs() < 1e-12);
    let e = plan("NaN").err().unwrap();
    assert!(e.contains("rising"), "{e}");
}
