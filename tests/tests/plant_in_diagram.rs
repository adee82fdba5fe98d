//! The plant in the diagram: the continuous Bebop part (graphs/parts/bebop.ron) flown by the RLQR loop against the
//! simulated world's numbers, and the two continuous examples (graphs/examples/mass_spring_cont_pid.ron,
//! graphs/examples/cart_pendulum_lqr.ron) against their analytic end states.

use ctrlgraph::run::{run, RunOptions};
use ctrlgraph_core::{load_plan, Overrides, Plan};
use nalgebra::{Matrix4, Vector4};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Two laps of the circle (spec S8), the `gusts` scenario's duration: 2513 ticks at 100 Hz.
const TWO_LAPS: f64 = 4.0 * std::f64::consts::PI / 0.5;

/// `(mae_m, peak_m, max_abs_cmd)` of a run of `file` through the runtime (`scenario` only for a world-bound one).
fn metrics(file: &Path, scenario: Option<&str>, tag: &str) -> (f64, f64, f64) {
    let out = std::env::temp_dir().join(format!(
        "ctrlgraph-plant-in-diagram-{tag}-{}",
        std::process::id()
    ));
    let r = run(&RunOptions {
        file: file.to_path_buf(),
        scenario: scenario.map(str::to_string),
        seed: 0,
        runs: 1,
        duration: Some(TWO_LAPS),
        out: Some(out.clone()),
        record: false,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let _ = std::fs::remove_dir_all(&out);
    assert_eq!(r.summary.ticks, 2513, "{}", file.display());
    let m = &r.summary.metrics;
    (
        m["mae_m"].as_f64().unwrap(),
        m["peak_m"].as_f64().unwrap(),
        m["max_abs_cmd"].as_f64().unwrap(),
    )
}

/// |Δ| of every metric below 1e-9, with the differences in the message.
fn assert_same(world: (f64, f64, f64), plant: (f64, f64, f64), what: &str) {
    let d = (
        (world.0 - plant.0).abs(),
        (world.1 - plant.1).abs(),
        (world.2 - plant.2).abs(),
    );
    assert!(
        d.0 < 1e-9 && d.1 < 1e-9 && d.2 < 1e-9,
        "{what}: world (mae, peak, max|ν|) = {world:?}, plant = {plant:?}, |Δ| = {d:?}"
    );
}

/// The issue's acceptance: rlqr_plant.ron against `rlqr.ron --scenario gusts`, to 1e-9. The wind crosses the
/// part's boundary (pass-through blocks) at every RK4 stage, as the world evaluates it.
#[test]
fn rlqr_plant_matches_the_world_under_gusts() {
    let world = metrics(
        &root().join("graphs/standalone/rlqr.ron"),
        Some("gusts"),
        "world",
    );
    let plant = metrics(
        &root().join("graphs/standalone/rlqr_plant.ron"),
        None,
        "part",
    );
    assert_same(world, plant, "rlqr_plant.ron");
}

/// The text between `start` and the first `end` after it.
fn between<'a>(text: &'a str, start: &str, end: &str) -> &'a str {
    let a = text.find(start).unwrap_or_else(|| panic!("no {start:?}")) + start.len();
    let b = a + text[a..].find(end).unwrap_or_else(|| panic!("no {end:?}"));
    &text[a..b]
}

#[test]
fn the_rlqr_loop_with_the_bebop_blocks_inline_matches_the_world() {
    // The part's own consts and derivative block, taken from the file, wired without a subsystem boundary: the
    // continuous model, the zero-order hold and the stage-time wind reproduce the world's RK4.
    let part = std::fs::read_to_string(root().join("graphs/parts/bebop.ron")).unwrap();
    let consts = between(&part, "consts: {", "\n    },");
    let dyn_block = between(&part, "\"dyn\": Expr(", "\n        ),");
    let text = format!(
        r#"Diagram(
    name: "rlqr_plant_inline",
    period: 0.01,
    solver: Rk4(step: 0.001),
    consts: {{ {consts} }},
    blocks: {{
        "clip": Saturation(lower: -1.0, upper: 1.0),
        "state": Integrator(initial: "$x0"),
        "dyn": Expr({dyn_block}),
        "wind": WindGusts(sigma_w: 0.0),
        "traj": CircleTrajectory(radius: 0.3, omega: 0.5),
        "err": ErrorState(),
        "ctrl": Rlqr(),
        "map": InputMap(),
        "hold": ZeroOrderHold(),
    }},
    wires: [
        ("state.y[0..4]", "err.q"), ("state.y[4..8]", "err.dq"),
        ("traj.qd", "err.qd"), ("traj.dqd", "err.dqd"),
        ("err.x", "ctrl.x"), ("err.psi", "ctrl.psi"),
        ("ctrl.u", "map.u"), ("traj.ddqd", "map.ddqd"), ("traj.dqd", "map.dqd"), ("err.psi", "map.psi"),
        ("map.nu", "hold.u"), ("hold.y", "clip.u"), ("clip.y", "dyn.nu"),
        ("wind.force", "dyn.d"), ("state.y", "dyn.x"), ("dyn.dx", "state.u"),
    ],
    metrics: [
        TrackingError(actual: "state.y[0..3]", reference: "traj.qd_exact[0..3]", peak_after: 3.0),
        MaxAbs(signal: "map.nu", name: "max_abs_cmd"),
    ],
)"#
    );
    let file = std::env::temp_dir().join(format!(
        "ctrlgraph-rlqr-plant-inline-{}.ron",
        std::process::id()
    ));
    std::fs::write(&file, text).unwrap();
    let world = metrics(
        &root().join("graphs/standalone/rlqr.ron"),
        Some("gusts"),
        "world-inline",
    );
    let plant = metrics(&file, None, "inline");
    let _ = std::fs::remove_file(&file);
    // The gusts must have acted (S11's cross-check value), or equality would say little.
    assert!((world.0 - 0.050735).abs() < 5e-7, "{world:?}");
    assert_same(world, plant, "the inline Bebop blocks");
}

fn plan(file: &str) -> Plan {
    load_plan(
        &root().join(file),
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .unwrap_or_else(|d| panic!("{file}: {}", d.render(false)))
}

/// `signals` at every tick 0..n (output phase, then update and integration).
fn trace(p: &mut Plan, signals: &[&str], n: usize) -> Vec<Vec<Vec<f64>>> {
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        p.output_phase();
        p.check_finite().unwrap();
        out.push(
            signals
                .iter()
                .map(|s| p.signal(s).unwrap().to_vec())
                .collect(),
        );
        p.update_phase();
    }
    out
}

#[test]
fn mass_spring_cont_pid_settles_on_the_reference() {
    let mut p = plan("graphs/examples/mass_spring_cont_pid.ron");
    assert!(p.solver_method().is_some(), "the plant is continuous");
    let tr = trace(&mut p, &["plant.y", "pid.u", "ref.y"], 1000);
    // With integral action the equilibrium of m ẍ + c ẋ + k x = F under the PID is x = r, ẋ = 0, F = k r
    // (k = 4 N/m, r = 1 after the step at 0.5 s): the integrator holds the spring force.
    for (i, s) in tr.iter().enumerate().skip(650) {
        let (x, v, u, r) = (s[0][0], s[0][1], s[1][0], s[2][0]);
        assert_eq!(r, 1.0);
        assert!((x - r).abs() < 1e-3, "t = {}: x = {x}", i as f64 * 0.01);
        assert!(v.abs() < 1e-2, "t = {}: ẋ = {v}", i as f64 * 0.01);
        assert!(
            (u - 4.0 * r).abs() < 2e-2,
            "t = {}: F = {u}",
            i as f64 * 0.01
        );
    }
    let last = &tr[999];
    assert!((last[0][0] - 1.0).abs() < 1e-5, "x(9.99) = {}", last[0][0]);
    // The PID runs at 50 Hz: its force is held over the odd ticks, while the plant moves at every tick.
    let mut changes = 0;
    for k in (1..999).step_by(2) {
        assert_eq!(
            tr[k][1][0],
            tr[k - 1][1][0],
            "tick {k}: the force changed between samples"
        );
        changes += usize::from(tr[k + 1][1][0] != tr[k][1][0]);
        if k > 51 {
            assert_ne!(
                tr[k][0][0],
                tr[k - 1][0][0],
                "tick {k}: the plant did not move"
            );
        }
    }
    assert!(
        changes > 400,
        "the force is resampled on even ticks: {changes}"
    );
    // Before the step the loop rests at zero.
    assert!(tr[..50].iter().all(|s| s[0][0] == 0.0 && s[1][0] == 0.0));
}

#[test]
fn cart_pendulum_is_balanced_from_0_2_rad() {
    let mut p = plan("graphs/examples/cart_pendulum_lqr.ron");
    let n = 1001;
    let tr = trace(&mut p, &["state.y", "lqr.u", "design.k", "design.p"], n);
    assert_eq!(tr[0][0], vec![0.0, 0.2, 0.0, 0.0]);
    // The gain is the continuous LQR of the upright linearisation: with P from the block, K = R⁻¹ Bᵀ P and the
    // Riccati residual Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q vanishes (M = 1, m = 0.1, l = 0.5, g = 9.81; Q, R as written).
    let (mm, m, l, g) = (1.0, 0.1, 0.5, 9.81);
    let a = Matrix4::new(
        0.0,
        0.0,
        1.0,
        0.0, //
        0.0,
        0.0,
        0.0,
        1.0, //
        0.0,
        m * g / mm,
        0.0,
        0.0, //
        0.0,
        (mm + m) * g / (l * mm),
        0.0,
        0.0,
    );
    let b = Vector4::new(0.0, 0.0, 1.0 / mm, 1.0 / (l * mm));
    let q = Matrix4::from_diagonal(&Vector4::new(10.0, 10.0, 1.0, 1.0));
    let pm = Matrix4::from_row_slice(&tr[0][3]);
    let k = Vector4::from_row_slice(&tr[0][2]);
    let riccati = a.transpose() * pm + pm * a - pm * b * b.transpose() * pm + q;
    assert!(riccati.amax() < 1e-8, "Riccati residual {riccati}");
    assert!((k - pm * b).amax() < 1e-9, "K = {k}, Bᵀ P = {}", pm * b);
    // Closed loop from 0.2 rad: the angle stays within its start, the cart within 0.5 m, and both return to 0.
    for (i, s) in tr.iter().enumerate() {
        let (x, th) = (s[0][0], s[0][1]);
        assert!(th.abs() <= 0.2 + 1e-12, "t = {}: θ = {th}", i as f64 * 0.01);
        assert!(x.abs() < 0.5, "t = {}: x = {x}", i as f64 * 0.01);
        // u = −K x at the major step.
        let u = -k.dot(&Vector4::from_row_slice(&s[0]));
        assert!((s[1][0] - u).abs() < 1e-12);
    }
    // The upright mode swings through the other side first (the 0.2 rad start is far from linear: sin 0.2 ≠ 0.2).
    assert!(tr.iter().any(|s| s[0][1] < -0.01));
    let end = &tr[n - 1][0];
    assert!(end[1].abs() < 1e-3, "θ(10 s) = {}", end[1]);
    assert!(end.iter().all(|v| v.abs() < 1e-3), "state at 10 s: {end:?}");
}
