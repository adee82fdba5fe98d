//! Continuous plants in `linearize`, `analyze` and `Dlqr(from:)` (issue 32.3, docs/analysis.md, "Continuous
//! plants"): the continuous part is discretised exactly at the tick by a zero-order hold, checked against SciPy's
//! `cont2discrete` and python-control's `dlqr` and `stability_margins` (tests/fixtures/c2d.json, made by
//! tests/analysis/make_c2d_fixtures.py), against closed forms, and against the simulation itself.

use ctrlgraph_core::linearize::{linearize, LinearModel, Matrix, Request};
use ctrlgraph_core::{load_plan, load_plan_str, Overrides, Plan};
use serde_json::Value;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(root().join("tests/fixtures/c2d.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn plan_file(rel: &str) -> Plan {
    load_plan(
        &root().join(rel),
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .unwrap_or_else(|d| panic!("{}", d.render(false)))
}

/// A plan from `text`, as if it were the file `rel` (its relative paths resolve beside it).
fn plan_text(rel: &str, text: &str) -> Plan {
    load_plan_str(
        &root().join(rel),
        text,
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .unwrap_or_else(|d| panic!("{}", d.render(false)))
}

fn lin(plan: &Plan, inputs: &[&str], open: bool) -> LinearModel {
    linearize(
        plan,
        &Request {
            inputs: inputs.iter().map(|s| s.to_string()).collect(),
            outputs: vec![],
            open,
            label: "",
        },
    )
    .unwrap()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    serde_json::from_value(v.clone()).unwrap()
}

#[track_caller]
fn close(what: &str, got: &Matrix, want: &[Vec<f64>], tol: f64) {
    assert_eq!(got.rows, want.len(), "{what}: rows");
    for (i, row) in want.iter().enumerate() {
        assert_eq!(got.cols, row.len(), "{what}: columns");
        for (j, &w) in row.iter().enumerate() {
            let g = got.get(i, j);
            assert!(
                (g - w).abs() <= tol * w.abs().max(1.0),
                "{what}[{i}][{j}] = {g:e}, want {w:e} (±{tol:e})"
            );
        }
    }
}

#[test]
fn a_continuous_part_is_scipys_zero_order_hold() {
    let f = &fixture()["dc_motor"];
    let m = lin(&plan_file("graphs/parts/dc_motor.ron"), &["plant.u"], true);
    assert_eq!(m.dt, 0.02);
    assert_eq!(m.states, ["plant.x[0]", "plant.x[1]", "plant.x[2]"]);
    assert_eq!(m.continuous, ["plant"]);
    assert_eq!(m.exact, ["port", "plant"]);
    close("A", &m.a, &rows(&f["ad"]), 1e-14);
    close("B", &m.b, &rows(&f["bd"]), 1e-14);
}

#[test]
fn dlqr_from_a_continuous_part_is_python_controls_dlqr() {
    let f = &fixture()["dc_motor"];
    let mut plan = plan_file("graphs/analysis/dc_motor_lqr.ron");
    plan.output_phase();
    let k = plan.signal("design.k").unwrap().to_vec();
    let want = rows(&f["k"]);
    for (g, w) in k.iter().zip(&want[0]) {
        assert!((g - w).abs() <= 1e-11 * w.abs(), "K: {k:?}, want {want:?}");
    }
    // Held by the DAC, the closed loop is Ad − Bd K of the sampled plant.
    let m = lin(&plan_file("graphs/analysis/dc_motor_lqr.ron"), &[], false);
    close("A − B K", &m.a, &rows(&f["closed_loop"]), 1e-12);
}

#[test]
fn a_stateless_law_without_a_hold_is_continuous_feedback() {
    // Without `dac`, `Lqr` is re-evaluated at every solver stage: the loop is closed in continuous time, and the
    // model is exp((A − B K) T), not Ad − Bd K.
    let f = &fixture()["dc_motor"];
    let rel = "graphs/analysis/dc_motor_lqr.ron";
    let text = std::fs::read_to_string(root().join(rel))
        .unwrap()
        .replace("(\"ctrl.u\", \"dac.u\"),", "(\"ctrl.u\", \"plant.u\"),")
        .replace("(\"dac.y\", \"plant.u\"),", "(\"ctrl.u\", \"dac.u\"),");
    let m = lin(&plan_text(rel, &text), &[], false);
    close(
        "exp((A − B K) T)",
        &m.a,
        &rows(&f["continuous_feedback"]),
        1e-12,
    );
    let sampled = rows(&f["closed_loop"]);
    assert!(
        (m.a.get(2, 0) - sampled[2][0]).abs() > 1e-4,
        "the two loops differ by more than rounding"
    );
}

/// The state of the simulation at the model's steps (`signals` read in the output phase, in the model's state
/// order) against A^k x_0 of the model, over `steps` steps of the model.
fn prediction_error_of(mut plan: Plan, signals: &[&str], steps: usize) -> f64 {
    let m = lin(&plan, &[], false);
    let n = m.states.len();
    let mut x = m.x0.clone();
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        plan.output_phase();
        let sim: Vec<f64> = signals
            .iter()
            .flat_map(|s| plan.signal(s).unwrap().to_vec())
            .collect();
        assert_eq!(sim.len(), n);
        for i in 0..n {
            worst = worst.max((sim[i] - x[i]).abs());
        }
        plan.update_phase();
        for _ in 1..m.ticks {
            plan.step();
        }
        x = (0..n)
            .map(|i| (0..n).map(|j| m.a.get(i, j) * x[j]).sum())
            .collect();
    }
    worst
}

fn prediction_error(plan: Plan, ticks: usize) -> f64 {
    prediction_error_of(plan, &["plant.x"], ticks)
}

#[test]
fn the_model_predicts_what_the_solver_integrates() {
    // A linear loop: the model is exact, so the simulation departs from it by the solver's error only (RK4 in
    // 1 ms steps: ~1e-11 here; Dopri5 at rtol 1e-10 below that).
    let rel = "graphs/analysis/dc_motor_lqr.ron";
    let rk4 = prediction_error(plan_file(rel), 100);
    assert!(rk4 < 1e-9, "RK4: simulation − model up to {rk4:e}");
    let text = std::fs::read_to_string(root().join(rel)).unwrap().replace(
        "period: 0.02,",
        "period: 0.02, solver: Dopri5(rtol: 1e-11, atol: 1e-13),",
    );
    let dopri = prediction_error(plan_text(rel, &text), 100);
    assert!(dopri < 1e-9, "Dopri5: simulation − model up to {dopri:e}");
    // A coarse RK4 step is visibly worse: the check sees the solver.
    let coarse = text.replace("Dopri5(rtol: 1e-11, atol: 1e-13)", "Rk4(step: 0.02)");
    let err = prediction_error(plan_text(rel, &coarse), 100);
    assert!(err > 1e-7, "RK4 in one step per tick: {err:e}");
}

/// The sampled loop ref → error → kp → dac → plant (a continuous 1/(s (s + 1))) → error.
fn tf_loop(f: &Value) -> String {
    format!(
        "Diagram(name: \"tf_loop\", period: {dt:?}, blocks: {{ \"ref\": Constant(value: 0.0), \
         \"plant\": TransferFunction(num: {num}, den: {den}), \"error\": Sum(signs: \"+-\"), \
         \"kp\": Gain(k: {kp:?}), \"dac\": ZeroOrderHold() }}, wires: [(\"ref.y\", \"error.in0\"), \
         (\"plant.y\", \"error.in1\"), (\"error.y\", \"kp.u\"), (\"kp.y\", \"dac.u\"), (\"dac.y\", \"plant.u\")])",
        dt = f["dt"].as_f64().unwrap(),
        num = f["num"],
        den = f["den"],
        kp = f["kp"].as_f64().unwrap(),
    )
}

#[test]
fn margins_of_a_sampled_continuous_loop_are_python_controls_at_every_cut() {
    let f = &fixture()["tf_loop"];
    let plan = plan_text("tf_loop.ron", &tf_loop(f));
    for cut in ["plant.u", "dac.u", "kp.u", "error.in1"] {
        let l = linearize(
            &plan,
            &Request {
                inputs: vec![cut.into()],
                outputs: vec![cut.into()],
                open: true,
                label: "--loop",
            },
        )
        .unwrap();
        assert_eq!(l.continuous, ["plant"]);
        let m = ctrlgraph::tools::analysis::margins(&l, 0, 0);
        for (name, got, key) in [
            ("gain margin", m.gain_margin, "gm"),
            ("phase crossover", m.phase_crossover, "wpc"),
            ("phase margin", m.phase_margin_deg, "pm"),
            ("gain crossover", m.gain_crossover, "wgc"),
        ] {
            let want = f["poly"][key].as_f64().unwrap();
            let got = got.unwrap_or_else(|| panic!("{cut}: no {name}"));
            assert!(
                (got - want).abs() <= 1e-8 * want.abs(),
                "{cut}: {name} {got}, python-control {want}"
            );
        }
    }
}

#[test]
fn a_nonlinear_ode_by_central_differences_of_its_derivatives() {
    let f = &fixture()["pendulum"];
    for p in f["points"].as_array().unwrap() {
        let theta = p["theta"].as_f64().unwrap();
        let text = format!(
            "Diagram(name: \"pendulum\", period: {dt:?}, blocks: {{ \"torque\": Constant(value: {u0:?}), \
             \"plant\": Ode(states: 2, x0: [{theta:?}, 0.0], inputs: {{\"u\": 1}}, \
             params: {{\"g\": {g:?}, \"l\": {l:?}, \"c\": {c:?}, \"m\": {m:?}}}, \
             dx: [\"x[1]\", \"-(g/l)*sin(x[0]) - c*x[1] + u/(m*l*l)\"], outputs: {{\"theta\": \"x[0]\"}}) }}, \
             wires: [(\"torque.y\", \"plant.u\")])",
            dt = f["dt"].as_f64().unwrap(),
            u0 = p["u0"].as_f64().unwrap(),
            g = f["g"].as_f64().unwrap(),
            l = f["l"].as_f64().unwrap(),
            c = f["c"].as_f64().unwrap(),
            m = f["m"].as_f64().unwrap(),
        );
        let m = lin(&plan_text("pendulum.ron", &text), &["plant.u"], false);
        assert_eq!(m.numeric, ["plant"], "θ = {theta}");
        close("A", &m.a, &rows(&p["ad"]), 1e-9);
        close("B", &m.b, &rows(&p["bd"]), 1e-9);
        // The torque holds the pendulum: an equilibrium, so x⁺ − x (one simulated tick) is ~0.
        let r = m.residual.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(r < 1e-12, "θ = {theta}: residual {r:e}");
    }
}

#[test]
fn a_loop_closed_inside_the_continuous_part_is_exact() {
    // ẋ = u − a x built from an Integrator and a Gain fed back through a Sum, all in the continuous part: the
    // model is e^(−aT) and (1 − e^(−aT))/a, not the 1 − aT a model with the feedback held over the tick would give.
    let (a, dt) = (3.0, 0.1);
    let text = format!(
        "Diagram(name: \"lag\", period: {dt:?}, blocks: {{ \"u\": Constant(value: 0.0), \
         \"sum\": Sum(signs: \"+-\"), \"int\": Integrator(initial: [0.0]), \"fb\": Gain(k: {a:?}) }}, \
         wires: [(\"u.y\", \"sum.in0\"), (\"fb.y\", \"sum.in1\"), (\"sum.y\", \"int.u\"), \
         (\"int.y\", \"fb.u\")])"
    );
    let m = lin(&plan_text("lag.ron", &text), &["sum.in0"], false);
    let e = f64::exp(-a * dt);
    assert_eq!(m.states, ["int.x[0]"]);
    assert!((m.a.get(0, 0) - e).abs() < 1e-15, "A = {}", m.a.get(0, 0));
    assert!(
        (m.b.get(0, 0) - (1.0 - e) / a).abs() < 1e-15,
        "B = {}",
        m.b.get(0, 0)
    );
}

#[test]
fn a_perturbation_of_a_continuous_output_reaches_its_readers_inside_the_tick() {
    // `--input int.y` adds w to the integrator's output, which the Gain reads at every stage: ẋ = −a (x + w).
    let (a, dt) = (2.0, 0.05);
    let text = format!(
        "Diagram(name: \"lag\", period: {dt:?}, blocks: {{ \"int\": Integrator(initial: [0.0]), \
         \"fb\": Gain(k: {k:?}) }}, wires: [(\"int.y\", \"fb.u\"), (\"fb.y\", \"int.u\")])",
        k = -a
    );
    let m = lin(&plan_text("lag.ron", &text), &["int.y"], false);
    let e = f64::exp(-a * dt);
    assert!((m.a.get(0, 0) - e).abs() < 1e-15);
    assert!(
        (m.b.get(0, 0) - (e - 1.0)).abs() < 1e-15,
        "B = {}",
        m.b.get(0, 0)
    );
}

#[test]
fn a_multi_rate_diagram_is_lifted_over_the_period_of_its_rates() {
    // The PID part runs every 2 ticks of 0.01 s on a continuous plant: the model spans 2 ticks, and is the PID
    // (its integrator at its own period, 0.02 s) on the plant's zero-order hold at 0.02 s.
    let f = &fixture()["mass_spring_pid"];
    let rel = "graphs/examples/mass_spring_cont_pid.ron";
    let m = lin(&plan_file(rel), &[], false);
    assert_eq!((m.ticks, m.dt), (2, 0.02));
    assert_eq!(m.states, ["pid/i.x[0]", "plant.x[0]", "plant.x[1]"]);
    // The fixture's order is [x, v, I].
    let want = rows(&f["closed_loop"]);
    let order = [2, 0, 1];
    let permuted: Vec<Vec<f64>> = order
        .iter()
        .map(|&i| order.iter().map(|&j| want[i][j]).collect())
        .collect();
    close("A of the lifted loop", &m.a, &permuted, 1e-12);

    let l = linearize(
        &plan_file(rel),
        &Request {
            inputs: vec!["pid/err.in1".into()],
            outputs: vec!["pid/err.in1".into()],
            open: true,
            label: "--loop",
        },
    )
    .unwrap();
    let g = ctrlgraph::tools::analysis::margins(&l, 0, 0);
    for (name, got, key) in [
        ("gain margin", g.gain_margin, "gm"),
        ("phase crossover", g.phase_crossover, "wpc"),
        ("phase margin", g.phase_margin_deg, "pm"),
        ("gain crossover", g.gain_crossover, "wgc"),
    ] {
        let want = f["margins"][key].as_f64().unwrap();
        let got = got.unwrap_or_else(|| panic!("no {name}"));
        assert!(
            (got - want).abs() <= 1e-8 * want.abs(),
            "{name} {got}, python-control {want}"
        );
    }

    // The lifted model predicts the simulation at every other tick, from a displaced mass (the reference step
    // moved past the horizon: the model holds the reference).
    let text = std::fs::read_to_string(root().join(rel))
        .unwrap()
        .replace("x0: [0.0, 0.0]", "x0: [0.1, -0.2]")
        .replace("Step(time: 0.5,", "Step(time: 100.0,");
    let err = prediction_error_of(plan_text(rel, &text), &["pid/i.y", "plant.y"], 100);
    assert!(err < 1e-9, "simulation − lifted model up to {err:e}");
}

#[test]
fn a_lifted_model_starts_where_every_block_runs() {
    let rel = "graphs/examples/mass_spring_cont_pid.ron";
    let mut plan = plan_file(rel);
    plan.step();
    let e = linearize(&plan, &Request::default()).unwrap_err();
    assert!(
        e.contains("t = 0.01 s (tick 1) is not a tick where every block runs")
            && e.contains("repeats every 2 ticks (0.02 s)")
            && e.contains("choose --at a multiple of 0.02 s, e.g. 0.02 s"),
        "{e}"
    );
    plan.step();
    assert_eq!(linearize(&plan, &Request::default()).unwrap().t, 0.02);
}
