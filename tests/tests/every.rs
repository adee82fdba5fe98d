//! `every: N`: a block runs on the ticks whose index is a multiple of N, holds its outputs in between (zero-order
//! hold), and sees its own period N × T. Checked for the stateful blocks whose numbers depend on T (UnitDelay, Pid,
//! Rlqr, AugmentedKalman, DiscreteIntegrator): the block with `every: 2` in a diagram of period 0.01 s computes,
//! on ticks 0, 2, 4 …, what the same block computes on ticks 0, 1, 2 … of a diagram of period 0.02 s fed the same
//! samples, and holds on the odd ticks.

use ctrlgraph::testing::Sim;

/// A diagram of period `period` with `block` (declared with `every_text`) fed by sines.
fn diagram(block: &str, every_text: &str, inputs: &[(&str, usize)], period: f64) -> String {
    let mut blocks = format!("\"b\": {block}({every_text}),\n");
    let mut wires = String::new();
    for (k, (port, n)) in inputs.iter().enumerate() {
        let amp: Vec<String> = (0..*n)
            .map(|i| format!("{}", 0.2 + 0.1 * i as f64))
            .collect();
        let phase: Vec<String> = (0..*n)
            .map(|i| format!("{}", 0.3 * (i + k) as f64))
            .collect();
        blocks.push_str(&format!(
            "\"s{k}\": Sine(amplitude: [{}], frequency_hz: 0.7, phase: [{}]),\n",
            amp.join(", "),
            phase.join(", ")
        ));
        wires.push_str(&format!("(\"s{k}.y\", \"b.{port}\"),\n"));
    }
    format!(
        "Diagram(name: \"every\", period: {period}, blocks: {{ {blocks} }}, wires: [ {wires} ])"
    )
}

fn trace(text: &str, signal: &str, n: u64) -> Vec<Vec<f64>> {
    let dir = std::env::temp_dir().join(format!("cg-every-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join(format!("{:x}.ron", text.len() * 31 + signal.len()));
    std::fs::write(&f, text).unwrap();
    let mut sim = Sim::new(&f, None, 0).unwrap_or_else(|d| panic!("{}\n{text}", d.render(false)));
    sim.trace(signal, n).unwrap()
}

fn check(block: &str, params: &str, inputs: &[(&str, usize)], output: &str) {
    let sep = if params.is_empty() { "" } else { ", " };
    let slow = trace(
        &diagram(block, &format!("{params}{sep}every: 2"), inputs, 0.01),
        &format!("b.{output}"),
        400,
    );
    let reference = trace(
        &diagram(block, params, inputs, 0.02),
        &format!("b.{output}"),
        200,
    );
    let mut moved = false;
    for k in 0..200 {
        for (a, b) in slow[2 * k].iter().zip(&reference[k]) {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "{block}.{output} at slow tick {}: {a} vs {b} at the reference's tick {k}",
                2 * k
            );
        }
        assert_eq!(slow[2 * k + 1], slow[2 * k], "{block}: held on odd ticks");
        moved |= k > 0 && reference[k] != reference[k - 1];
    }
    assert!(
        moved,
        "{block}.{output} never changed: the comparison proves nothing"
    );
}

#[test]
fn unit_delay_runs_every_second_tick() {
    check("UnitDelay", "initial: [0.0, 0.0]", &[("u", 2)], "y");
}

#[test]
fn discrete_integrator_uses_its_own_period() {
    check("DiscreteIntegrator", "", &[("u", 1)], "y");
}

#[test]
fn pid_uses_its_own_period() {
    check("Pid", "", &[("x", 8)], "nu");
}

#[test]
fn rlqr_uses_its_own_period() {
    check("Rlqr", "", &[("x", 8), ("psi", 1)], "u");
}

#[test]
fn augmented_kalman_uses_its_own_period() {
    check(
        "AugmentedKalman",
        "",
        &[("x", 8), ("d_dnn", 4), ("u_prev", 4), ("psi", 1)],
        "d_hat",
    );
}

/// `--set b.every=2` slows a block exactly as writing `every: 2` does.
#[test]
fn set_every_equals_writing_it() {
    let text = diagram("Pid", "", &[("x", 8)], 0.01);
    let dir = std::env::temp_dir().join(format!("cg-every-set-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("pid.ron");
    std::fs::write(&f, &text).unwrap();
    let mut set = Sim::with_sets(&f, None, 0, &["b.every=2"]).unwrap();
    let by_set = set.trace("b.nu", 300).unwrap();
    let written = trace(&diagram("Pid", "every: 2", &[("x", 8)], 0.01), "b.nu", 300);
    assert_eq!(by_set, written);
    assert_eq!(by_set[1], by_set[0], "held on the odd tick");
}

/// `Subsystem(every: 2)` doubles the period of every block of the part: the mass–spring PID part at `every: 2`
/// gives, on even ticks, what the same part gives in a diagram of twice the period (inputs sampled alike).
#[test]
fn subsystem_every_doubles_its_blocks_period() {
    let part =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../graphs/parts/pid_scalar.ron");
    // The same part at period 0.02 s, for the reference diagram (a part's period must equal its diagram's).
    let dir = std::env::temp_dir().join(format!("cg-every-part-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let slow_part = dir.join("pid_scalar_002.ron");
    let text = std::fs::read_to_string(&part).unwrap();
    assert!(text.contains("period: 0.01,"));
    std::fs::write(&slow_part, text.replace("period: 0.01,", "period: 0.02,")).unwrap();
    let make = |period: f64, every: &str| {
        let part = if period == 0.02 { &slow_part } else { &part };
        format!(
            r#"Diagram(name: "sub_every", period: {period}, blocks: {{
                "r": Sine(amplitude: 1.0, frequency_hz: 0.5),
                "y": Sine(amplitude: 0.4, frequency_hz: 0.9),
                "yd": Sine(amplitude: 0.2, frequency_hz: 1.3),
                "pid": Subsystem(file: "{}", params: {{ "kp": 2.0, "ki": 3.0, "kd": 0.5 }}{every}),
            }}, wires: [("r.y", "pid.r"), ("y.y", "pid.y"), ("yd.y", "pid.ydot")])"#,
            part.display()
        )
    };
    let slow = trace(&make(0.01, ", every: 2"), "pid.u", 400);
    let reference = trace(&make(0.02, ""), "pid.u", 200);
    let mut moved = false;
    for k in 0..200 {
        let (a, b) = (slow[2 * k][0], reference[k][0]);
        assert!(
            (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
            "tick {k}: {a} vs {b}"
        );
        assert_eq!(slow[2 * k + 1], slow[2 * k], "held on odd ticks");
        moved |= k > 0 && reference[k] != reference[k - 1];
    }
    assert!(moved);
}
