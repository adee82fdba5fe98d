//! Continuous time against analytic solutions: exponential decay and a harmonic oscillator under both solvers, a
//! ramp through a limited integrator, a step edge at t = 0.0137 s located exactly by the zero-crossing events (and
//! smeared without them), the zero-order hold of discrete blocks at minor steps, and the located load and run
//! errors (a solver setting that cannot work, a NaN derivative, an algebraic loop through continuous feedthrough).

use ctrlgraph_core::{load_plan_str, FaultKind, Overrides, Plan};
use std::path::Path;

/// Plans a diagram made of `blocks` (RON map entries), `wires` and `extra` diagram fields, period `dt`.
fn plan(blocks: &str, wires: &str, extra: &str, dt: f64) -> Result<Plan, String> {
    let text = format!(
        "Diagram(name: \"t\", period: {dt:?}, blocks: {{ {blocks} }}, wires: [{wires}], {extra})"
    );
    load_plan_str(
        Path::new("continuous-test.ron"),
        &text,
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .map_err(|d| d.render(false))
}

/// The error of a diagram that must not plan.
fn plan_err(blocks: &str, wires: &str, extra: &str, dt: f64) -> String {
    match plan(blocks, wires, extra, dt) {
        Ok(_) => panic!("planned, but should have failed: {blocks} {extra}"),
        Err(e) => e,
    }
}

/// The value of `signal` at every tick 0..=n (output phase of each tick, then the tick's update and integration).
fn trace(p: &mut Plan, signal: &str, n: u64) -> Vec<f64> {
    let mut out = Vec::new();
    for _ in 0..=n {
        p.output_phase();
        p.check_finite().unwrap();
        out.push(p.signal(signal).unwrap()[0]);
        p.update_phase();
    }
    out
}

/// Ticks until `check_finite` reports a fault (within `n` ticks, else the test fails).
fn first_fault(p: &mut Plan, n: u64) -> ctrlgraph_core::NonFinite {
    for _ in 0..n {
        p.output_phase();
        if let Err(e) = p.check_finite() {
            return e;
        }
        p.update_phase();
    }
    panic!("no fault in {n} ticks")
}

const RK4: &str = "solver: Rk4(step: 0.001)";
const DOPRI: &str = "solver: Dopri5(rtol: 1e-10, atol: 1e-12)";

#[test]
fn exponential_decay_under_both_solvers() {
    for (solver, tol) in [(RK4, 1e-12), (DOPRI, 1e-10), ("", 1e-12)] {
        let mut p = plan(
            r#""sys": StateSpace(a: [[-2.0]], b: [[0.0]], c: [[1.0]], x0: [1.0]), "z": Constant(value: 0.0)"#,
            r#"("z.y", "sys.u")"#,
            solver,
            0.01,
        )
        .unwrap();
        let y = trace(&mut p, "sys.y", 100);
        for (k, v) in y.iter().enumerate() {
            let exact = (-2.0 * k as f64 * 0.01).exp();
            assert!(
                (v - exact).abs() < tol,
                "{solver}: t = {}: {v} vs {exact}",
                k as f64 * 0.01
            );
        }
    }
}

#[test]
fn harmonic_oscillator_through_a_gain_loop() {
    // x'' = −ω² x with x(0) = 1: two integrators and a gain evaluated at every stage. x(t) = cos ωt.
    let blocks = r#""pos": Integrator(initial: [1.0]), "vel": Integrator(), "k": Gain(k: -4.0)"#;
    let wires = r#"("vel.y", "pos.u"), ("pos.y", "k.u"), ("k.y", "vel.u")"#;
    for (solver, tol) in [(RK4, 1e-10), (DOPRI, 1e-8)] {
        let mut p = plan(blocks, wires, solver, 0.01).unwrap();
        let ids = p.block_ids().to_vec();
        let stage: Vec<&str> = p.stage_blocks().iter().map(|&b| ids[b].as_str()).collect();
        assert!(
            stage.contains(&"k"),
            "the gain runs at every stage: {stage:?}"
        );
        let x = trace(&mut p, "pos.y", 1000);
        for (k, v) in x.iter().enumerate() {
            let exact = (2.0 * k as f64 * 0.01).cos();
            assert!(
                (v - exact).abs() < tol,
                "{solver}: t = {}: {v} vs {exact}",
                k as f64 * 0.01
            );
        }
    }
}

#[test]
fn ramp_through_a_limited_integrator() {
    // ẋ = 1 from 0 with upper limit 0.5 (reached at t = 0.5, between sub-steps for the odd period 0.0125 s):
    // x(t) = min(t, 0.5), to rounding, under both solvers.
    for solver in [RK4, DOPRI] {
        let mut p = plan(
            r#""one": Constant(value: 1.0), "i": Integrator(upper: 0.5)"#,
            r#"("one.y", "i.u")"#,
            solver,
            0.0125,
        )
        .unwrap();
        let x = trace(&mut p, "i.y", 80);
        for (k, v) in x.iter().enumerate() {
            let t = k as f64 * 0.0125;
            assert!((v - t.min(0.5)).abs() < 1e-12, "{solver}: t = {t}: {v}");
        }
    }
}

/// ∫ Step(0.0137) over [0, 0.1] with and without events; the exact value is 0.1 − 0.0137.
fn step_integral(solver: &str) -> (f64, Plan) {
    let mut p = plan(
        r#""s": Step(time: 0.0137, before: 0.0, after: 1.0), "i": Integrator()"#,
        r#"("s.y", "i.u")"#,
        solver,
        0.01,
    )
    .unwrap();
    let x = trace(&mut p, "i.y", 10);
    (x[10], p)
}

#[test]
fn a_step_edge_lands_exactly_with_events() {
    for solver in [
        "solver: Rk4(step: 0.001)",
        "solver: Dopri5(rtol: 1e-8, atol: 1e-10)",
    ] {
        let (v, p) = step_integral(solver);
        assert!(
            (v - (0.1 - 0.0137)).abs() < 1e-10,
            "{solver}: {v}, {:?}, stage {:?}",
            p.solver_stats(),
            p.stage_blocks()
        );
        assert_eq!(p.solver_stats().unwrap().events, 1, "{solver}");
    }
    // Without events RK4 sees the edge only at its stages: the stage at 0.0135 still reads 0, the one at 0.014
    // reads 1, so the integral is off by a fraction of a millisecond.
    let (v, p) = step_integral("solver: Rk4(step: 0.001, events: false)");
    assert!((v - (0.1 - 0.0137)).abs() > 1e-5, "{v}");
    assert_eq!(p.solver_stats().unwrap().events, 0);
}

#[test]
fn discrete_blocks_are_held_between_ticks() {
    // A sine integrated directly is 1 − cos t; through a zero-order hold (a block with a discrete update) it is
    // the rectangle rule Σ sin(t_k) T, exactly.
    let direct =
        r#""s": Sine(amplitude: 1.0, frequency_hz: 0.15915494309189535), "i": Integrator()"#;
    let mut p = plan(direct, r#"("s.y", "i.u")"#, RK4, 0.1).unwrap();
    let x = trace(&mut p, "i.y", 30);
    for (k, v) in x.iter().enumerate() {
        let t = k as f64 * 0.1;
        assert!((v - (1.0 - t.cos())).abs() < 1e-9, "t = {t}: {v}");
    }
    let held = r#""s": Sine(amplitude: 1.0, frequency_hz: 0.15915494309189535), "zoh": ZeroOrderHold(), "i": Integrator()"#;
    let mut p = plan(held, r#"("s.y", "zoh.u"), ("zoh.y", "i.u")"#, RK4, 0.1).unwrap();
    assert!(p.stage_blocks().iter().all(|&b| p.block_ids()[b] != "zoh"));
    let x = trace(&mut p, "i.y", 30);
    let mut sum = 0.0;
    for (k, v) in x.iter().enumerate() {
        assert!((v - sum).abs() < 1e-12, "tick {k}: {v} vs {sum}");
        sum += (k as f64 * 0.1).sin() * 0.1;
    }
}

#[test]
fn reset_restores_the_initial_state() {
    // The reset input rises at t = 0.5: the integral of 1 restarts from `initial` = 2 there.
    let mut p = plan(
        r#""one": Constant(value: 1.0), "r": Step(time: 0.5), "i": Integrator(initial: 2.0)"#,
        r#"("one.y", "i.u"), ("r.y", "i.reset")"#,
        RK4,
        0.01,
    )
    .unwrap();
    let x = trace(&mut p, "i.y", 100);
    for (k, v) in x.iter().enumerate() {
        let t = k as f64 * 0.01;
        // The reset acts at the tick where it is seen (t = 0.5): that tick still shows the old state.
        let exact = if k <= 50 { 2.0 + t } else { 2.0 + (t - 0.5) };
        assert!((v - exact).abs() < 1e-12, "t = {t}: {v} vs {exact}");
    }
}

#[test]
fn runs_are_bit_identical_and_reset_replays_them() {
    let blocks = r#""pos": Integrator(initial: [1.0]), "vel": Integrator(), "k": Gain(k: -4.0)"#;
    let wires = r#"("vel.y", "pos.u"), ("pos.y", "k.u"), ("k.y", "vel.u")"#;
    let mut a = plan(blocks, wires, DOPRI, 0.01).unwrap();
    let mut b = plan(blocks, wires, DOPRI, 0.01).unwrap();
    let (ta, tb) = (trace(&mut a, "pos.y", 300), trace(&mut b, "pos.y", 300));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&ta), bits(&tb));
    let stats = a.solver_stats().unwrap();
    a.reset();
    assert_eq!(bits(&trace(&mut a, "pos.y", 300)), bits(&ta));
    assert_eq!(a.solver_stats().unwrap(), stats);
}

#[test]
fn a_nan_derivative_names_the_state_and_the_time() {
    // sqrt(0.0137 − t) is NaN from t = 0.0137 on; the first stage past it is at t = 0.014 (sub-step 0.013–0.014).
    let mut p = plan(
        r#""e": Expr(outputs: {"y": "sqrt(0.0137 - t)"}), "i": Integrator()"#,
        r#"("e.y", "i.u")"#,
        RK4,
        0.01,
    )
    .unwrap();
    let e = first_fault(&mut p, 5);
    assert_eq!(e.kind, FaultKind::Derivative);
    assert_eq!(e.signal, "i.x[0]");
    assert!((e.t - 0.014).abs() < 1e-12, "{}", e.t);
    let msg = e.to_string();
    assert!(
        msg.contains("derivative of continuous state `i.x[0]` became NaN at t = 0.014000 s"),
        "{msg}"
    );
}

#[test]
fn bad_solver_settings_are_located_errors() {
    let ss = r#""sys": StateSpace(a: [[-1.0]], b: [[1.0]], c: [[1.0]]), "z": Constant(value: 0.0)"#;
    let e = plan_err(ss, r#"("z.y", "sys.u")"#, "solver: Discrete", 0.01);
    assert!(e.contains("bad-solver"), "{e}");
    assert!(
        e.contains(
            "block `sys` (StateSpace) has continuous state, but the diagram sets `solver: Discrete`"
        ),
        "{e}"
    );
    let e = plan_err(ss, r#"("z.y", "sys.u")"#, "solver: Rk4(step: 0.0)", 0.01);
    assert!(
        e.contains("`solver`: `step` must be a positive number, got 0"),
        "{e}"
    );
    let e = plan_err(
        ss,
        r#"("z.y", "sys.u")"#,
        "solver: Dopri5(rtol: 1e-20)",
        0.01,
    );
    assert!(e.contains("below 100 ε"), "{e}");
    let e = plan_err(ss, r#"("z.y", "sys.u")"#, "solver: Rk4(stepp: 0.001)", 0.01);
    assert!(e.contains("syntax") && e.contains("stepp"), "{e}");
    let e = plan_err(
        r#""sys": StateSpace(a: [[-1.0]], b: [[1.0]], c: [[1.0]], every: 2), "z": Constant(value: 0.0)"#,
        r#"("z.y", "sys.u")"#,
        RK4,
        0.01,
    );
    assert!(
        e.contains("block `sys` (StateSpace) has continuous state but `every: 2`"),
        "{e}"
    );
    // A discrete-only diagram may say so.
    plan(r#""z": Constant(value: 0.0)"#, "", "solver: Discrete", 0.01).unwrap();
}

#[test]
fn continuous_feedthrough_loops_are_algebraic() {
    // y = x + u with u = −y: D = 1 closes an algebraic loop, reported by path like any other.
    let e = plan_err(
        r#""sys": StateSpace(a: [[-1.0]], b: [[1.0]], c: [[1.0]], d: [[1.0]]), "k": Gain(k: -1.0)"#,
        r#"("sys.y", "k.u"), ("k.y", "sys.u")"#,
        RK4,
        0.01,
    );
    assert!(e.contains("algebraic-loop"), "{e}");
    assert!(e.contains("sys") && e.contains("k"), "{e}");
}

#[test]
fn a_step_size_underflow_names_the_state_and_the_time() {
    // A jump of 10⁶ in the derivative at t = 0.5 with no switching surface: Dopri5 shrinks its step onto the jump
    // until it falls below 10 ulp of t, and stops there.
    let mut p = plan(
        r#""e": Expr(outputs: {"y": "if(t >= 0.5, 1e6, 0)"}), "i": Integrator()"#,
        r#"("e.y", "i.u")"#,
        "solver: Dopri5(rtol: 1e-10, atol: 1e-12)",
        0.1,
    )
    .unwrap();
    let e = first_fault(&mut p, 10);
    assert_eq!(e.kind, FaultKind::StepUnderflow);
    assert_eq!(e.signal, "i.x[0]");
    assert!((e.t - 0.5).abs() < 1e-9 && e.tick == 4, "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("step size underflowed")
            && msg.contains("`i.x[0]` has the largest error estimate"),
        "{msg}"
    );
}

#[test]
fn a_part_cannot_choose_the_solver() {
    let dir = std::env::temp_dir().join(format!("ctrlgraph-solver-part-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("lag.ron"),
        r#"Diagram(name: "lag", period: 0.01,
    blocks: {
        "port": Io(outputs: {"u": 1}, inputs: {"y": 1}),
        "tf": StateSpace(a: [[-1.0]], b: [[1.0]], c: [[1.0]]),
    },
    wires: [("port.u", "tf.u"), ("tf.y", "port.y")],
    solver: Rk4(step: 0.001),
)"#,
    )
    .unwrap();
    let top = r#"Diagram(name: "top", period: 0.01,
    blocks: { "c": Constant(value: 1.0), "lag": Subsystem(file: "lag.ron") },
    wires: [("c.y", "lag.u")],
)"#;
    let e = match load_plan_str(
        &dir.join("top.ron"),
        top,
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    ) {
        Ok(_) => panic!("a part with a solver planned"),
        Err(d) => d.render(false),
    };
    assert!(
        e.contains("bad-solver") && e.contains("part `lag` sets `solver`"),
        "{e}"
    );
    assert!(e.contains("lag.ron"), "located in the part's file: {e}");
}

#[test]
fn solver_settings_that_ask_for_unbounded_work_are_refused_at_load() {
    let i = r#""c": Constant(value: [1.0]), "i": Integrator()"#;
    let e = plan_err(i, r#"("c.y", "i.u")"#, "solver: Rk4(step: 1e-300)", 0.01);
    assert!(
        e.contains("bad-solver")
            && e.contains("sub-steps per tick")
            && e.contains("at least 1e-7 s"),
        "{e}"
    );
    let e = plan_err(
        i,
        r#"("c.y", "i.u")"#,
        "solver: Dopri5(max_step: 1e-300)",
        0.01,
    );
    assert!(
        e.contains("bad-solver") && e.contains("steps per tick") && e.contains("at least 1e-7 s"),
        "{e}"
    );
    // The largest settings inside the budgets still plan.
    plan(i, r#"("c.y", "i.u")"#, "solver: Rk4(step: 1e-7)", 0.01).unwrap();
    plan(
        i,
        r#"("c.y", "i.u")"#,
        "solver: Dopri5(max_step: 1e-7)",
        0.01,
    )
    .unwrap();
}

#[test]
fn a_stiff_model_under_dopri5_stops_at_the_step_budget_naming_the_state() {
    // ẋ = −1e9 (x − cos t): Dopri5 is stable only for steps below ~3e-9 s, ~3·10⁶ steps per 10 ms tick.
    let mut p = plan(
        r#""z": Constant(value: [0.0]), "s": Ode(states: 1, x0: [0.0], inputs: {"u": 1}, dx: ["-1e9*(x[0] - cos(t)) + u"], outputs: {"y": "x[0]"}, names: ["fast"])"#,
        r#"("z.y", "s.u")"#,
        "solver: Dopri5()",
        0.01,
    )
    .unwrap();
    let e = first_fault(&mut p, 3);
    assert_eq!(e.kind, FaultKind::StepBudget, "{e}");
    assert_eq!(e.signal, "s.fast");
    assert_eq!(e.tick, 0);
    assert_eq!(e.value, ctrlgraph_core::fault::MAX_STEPS_PER_TICK as f64);
    assert!(e.t > 0.0 && e.t < 0.01, "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("more than 100000 steps in tick 0") && msg.contains("`s.fast`"),
        "{msg}"
    );
    // A derivative filter with a 1 ns time constant is the same stiffness.
    let mut p = plan(
        r#""w": Sine(amplitude: 1.0, frequency_hz: 0.5), "d": Derivative(tau: 1e-9)"#,
        r#"("w.y", "d.u")"#,
        "solver: Dopri5()",
        0.01,
    )
    .unwrap();
    let e = first_fault(&mut p, 3);
    assert_eq!(e.kind, FaultKind::StepBudget, "{e}");
    assert!(e.signal.starts_with("d."), "{e:?}");
}

/// ẋ = −sign(x) from x = 0.001, as (blocks, wires).
const SLIDING: (&str, &str) = (
    r#""i": Integrator(initial: [0.001]), "p": Constant(value: [-1.0]), "m": Constant(value: [1.0]), "sw": Switch(threshold: 0.0)"#,
    r#"("i.y", "sw.ctrl"), ("p.y", "sw.u1"), ("m.y", "sw.u2"), ("sw.y", "i.u")"#,
);

#[test]
fn a_chattering_surface_stops_at_the_event_budget_naming_it() {
    // ẋ = −sign(x) from x = 0.001: the solution reaches 0 at t = 0.001 and then slides along the switch, each
    // crossing advancing time by at most the event tolerance.
    let mut p = plan(SLIDING.0, SLIDING.1, "solver: Dopri5()", 0.01).unwrap();
    let e = first_fault(&mut p, 3);
    assert_eq!(e.kind, FaultKind::Chattering, "{e}");
    assert_eq!(e.signal, "sw.surface[0]");
    assert_eq!(e.tick, 0);
    assert!((e.t - 0.001).abs() < 1e-6, "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("surface `sw.surface[0]` crossed zero more than 1000 times"),
        "{msg}"
    );
    // With events off the same diagram integrates (chattering inside the steps, as a plain explicit solver does).
    let mut p = plan(
        SLIDING.0,
        SLIDING.1,
        "solver: Rk4(step: 0.001, events: false)",
        0.01,
    )
    .unwrap();
    p.run(3);
    p.check_finite().unwrap();
}

#[test]
fn the_solver_is_settable_from_the_command_line() {
    let text = r#"Diagram(name: "t", period: 0.01, blocks: { "c": Constant(value: [1.0]), "i": Integrator() }, wires: [("c.y", "i.u")])"#;
    let with = |sets: &[&str]| {
        let o = Overrides::parse(&sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            .map_err(|d| d.render(false))?;
        load_plan_str(
            Path::new("set-solver.ron"),
            text,
            &ctrlgraph_blocks::registry(),
            &o,
            0,
        )
        .map_err(|d| d.render(false))
    };
    assert_eq!(with(&[]).unwrap().solver_method(), Some("rk4"));
    let mut p = with(&["solver=Dopri5(rtol: 1e-8, atol: 1e-10)"]).unwrap();
    assert_eq!(p.solver_method(), Some("dopri5"));
    p.run(100);
    p.output_phase();
    assert!((p.signal("i.y").unwrap()[0] - 1.0).abs() < 1e-9);
    // Checked like the field, and a bad one is named.
    let e = with(&["solver=Discrete"]).err().unwrap();
    assert!(
        e.contains("bad-solver") && e.contains("solver: Discrete"),
        "{e}"
    );
    let e = with(&["solver=Dopri5(rtol: 0)"]).err().unwrap();
    assert!(e.contains("`rtol` must be a positive number"), "{e}");
    let e = with(&["solver=Rk5(step: 0.001)"]).err().unwrap();
    assert!(
        e.contains("not a solver") && e.contains("--set 'solver=Rk4(step: 0.0005)'"),
        "{e}"
    );
}
