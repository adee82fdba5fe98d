//! The `Ode` block in diagrams, integrated by the diagram's solver: a harmonic oscillator against cos/sin, a
//! feedback loop closed through an input that no output reads (not an algebraic loop; the loop's gain is
//! re-evaluated at every solver stage, so the closed loop is the analytic exponential), and the algebraic loop
//! reported when an output does read the input.

use ctrlgraph_core::{load_plan_str, Overrides, Plan};
use std::path::Path;

fn plan(text: &str) -> Result<Plan, String> {
    load_plan_str(
        Path::new("ode-test.ron"),
        text,
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .map_err(|d| d.render(false))
}

/// `signal`'s elements at ticks 0 … n.
fn trace(p: &mut Plan, signal: &str, n: u64) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for _ in 0..=n {
        p.output_phase();
        p.check_finite().unwrap();
        out.push(p.signal(signal).unwrap().to_vec());
        p.update_phase();
    }
    out
}

#[test]
fn harmonic_oscillator_under_both_solvers() {
    for (solver, tol) in [
        ("solver: Rk4(step: 0.001)", 1e-9),
        ("solver: Dopri5(rtol: 1e-11, atol: 1e-12)", 1e-8),
    ] {
        let text = format!(
            r#"Diagram(name: "osc", period: 0.01, {solver},
                consts: {{ "w": 2.0, "w2": "$w^2" }},
                blocks: {{
                    "osc": Ode(states: 2, x0: [1.0, 0.0], params: {{ "w2": "$w2" }},
                               dx: "[x[1], -w2*x[0]]", outputs: {{ "p": "[x[0], x[1]]" }}),
                }})"#
        );
        let mut p = plan(&text).unwrap();
        let y = trace(&mut p, "osc.p", 300);
        let mut worst: f64 = 0.0;
        for (k, y) in y.iter().enumerate() {
            let t = k as f64 * 0.01;
            worst = worst
                .max((y[0] - (2.0 * t).cos()).abs())
                .max((y[1] + 2.0 * (2.0 * t).sin()).abs());
        }
        assert!(worst < tol, "{solver}: largest error {worst:e}");
    }
}

#[test]
fn feedback_through_an_input_no_output_reads() {
    // ẋ = −a x + u, y = x, u = −g y: ẋ = −(a + g) x, x(0) = 1.
    let text = r#"Diagram(name: "loop", period: 0.01, solver: Rk4(step: 0.001),
        blocks: {
            "plant": Ode(states: 1, x0: [1.0], inputs: { "u": 1 }, params: { "a": 0.5 },
                         dx: ["-a*x[0] + u"], outputs: { "y": "x[0]" }),
            "fb": Gain(k: -1.5),
        },
        wires: [("plant.y", "fb.u"), ("fb.y", "plant.u")])"#;
    let mut p = plan(text).unwrap();
    let y = trace(&mut p, "plant.y", 200);
    for (k, y) in y.iter().enumerate() {
        let want = (-2.0 * k as f64 * 0.01).exp();
        assert!((y[0] - want).abs() < 1e-10, "tick {k}: {} vs {want}", y[0]);
    }
    // An output that reads u puts the input on an algebraic loop.
    let text = text.replace(
        r#"outputs: { "y": "x[0]" }"#,
        r#"outputs: { "y": "x[0] + 0*u" }"#,
    );
    let Err(e) = plan(&text) else {
        panic!("planned, but `y` reads `u` on a loop")
    };
    assert!(e.contains("error[algebraic-loop]"), "{e}");
}
