//! Design blocks and analysis against python-control and SciPy (tests/fixtures/analysis.json, made by
//! bench/analysis/make_fixtures.py): `Dlqr`, `LqrDesign`, `KalmanDesign` and `PolePlacement` give the reference
//! gains to 1e-9 relative, `linearize` of the pendulum gives its analytic Jacobian to the documented
//! finite-difference accuracy, `analyze` gives the paper's spectral radius 0.99048 (spec S11) and the reference gain
//! and phase margins; bad designs and bad ports are clear errors.

use ctrlgraph_blocks::design::linalg;
use ctrlgraph_core::linearize::{linearize, LinearModel, Request};
use ctrlgraph_core::{load_plan_str, Overrides, Plan};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(root().join("tests/fixtures/analysis.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A matrix of the fixture as rows.
fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// Rows as diagram RON, every number written so it reads back bit for bit.
fn ron(m: &[Vec<f64>]) -> String {
    let r: Vec<String> = m
        .iter()
        .map(|r| {
            format!(
                "[{}]",
                r.iter()
                    .map(|x| format!("{x:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    format!("[{}]", r.join(", "))
}

/// Plans a diagram made of `blocks` (RON map entries) and `wires`, period `dt`.
fn plan(blocks: &str, wires: &str, dt: f64) -> Result<Plan, String> {
    let text =
        format!("Diagram(name: \"t\", period: {dt:?}, blocks: {{ {blocks} }}, wires: [{wires}])");
    load_plan_str(
        Path::new("analysis-test.ron"),
        &text,
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .map_err(|d| d.render(false))
}

/// A column-major signal of the plan as rows.
fn signal_rows(p: &Plan, name: &str, rows: usize) -> Vec<Vec<f64>> {
    let v = p.signal(name).unwrap();
    let cols = v.len() / rows;
    (0..rows)
        .map(|i| (0..cols).map(|j| v[j * rows + i]).collect())
        .collect()
}

/// Asserts |a − b| ≤ tol·max(1, max|b|) entry by entry.
fn assert_matrix(what: &str, got: &[Vec<f64>], want: &[Vec<f64>], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: rows");
    let scale = want.iter().flatten().fold(1.0f64, |a, x| a.max(x.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.len(), w.len(), "{what}: columns of row {i}");
        for (j, (g, w)) in g.iter().zip(w).enumerate() {
            assert!(
                (g - w).abs() <= tol * scale,
                "{what}[{i}][{j}] = {g:e}, reference {w:e} (|Δ| = {:e}, allowed {:e})",
                (g - w).abs(),
                tol * scale
            );
        }
    }
}

/// Runs the plan's output phase once so design outputs are in the buffer.
fn designed(blocks: &str, dt: f64) -> Plan {
    let mut p = plan(blocks, "", dt).unwrap_or_else(|e| panic!("{e}"));
    p.output_phase();
    p
}

#[test]
fn dlqr_of_the_paper_error_model_matches_python_control() {
    let fx = fixture();
    let p = designed(
        "\"design\": Dlqr(plant: \"bebop_error\", q: [1.2, 1.2, 1, 1, 1, 1, 5, 5], r: 0.15)",
        0.01,
    );
    assert_matrix(
        "K",
        &signal_rows(&p, "design.k", 4),
        &rows(&fx["dlqr_bebop"]["k"]),
        1e-9,
    );
    assert_matrix(
        "P",
        &signal_rows(&p, "design.p", 8),
        &rows(&fx["dlqr_bebop"]["p"]),
        1e-9,
    );
    // The steady gains of spec S4, given there to three decimals: x, y kd = 3.185, kp = 2.541; z 2.158, 5.711;
    // ψ 4.645, 5.640.
    let k = signal_rows(&p, "design.k", 4);
    for (axis, kd, kp) in [(0, 3.185, 2.541), (2, 2.158, 5.711), (3, 4.645, 5.640)] {
        assert!(
            (k[axis][axis] - kd).abs() < 6e-4,
            "kd of axis {axis}: {}",
            k[axis][axis]
        );
        assert!(
            (k[axis][axis + 4] - kp).abs() < 6e-4,
            "kp of axis {axis}: {}",
            k[axis][axis + 4]
        );
    }
}

#[test]
fn dlqr_and_lqr_with_cross_weights_match_python_control() {
    let fx = fixture();
    for (kind, key, dt) in [
        ("Dlqr", "dlqr_cross", 0.01),
        ("LqrDesign", "lqr_cross", 0.01),
    ] {
        let f = &fx[key];
        let (a, b, q, r, n) = (
            rows(&f["a"]),
            rows(&f["b"]),
            rows(&f["q"]),
            rows(&f["r"]),
            rows(&f["n"]),
        );
        let p = designed(
            &format!(
                "\"design\": {kind}(a: {}, b: {}, q: {}, r: {}, n: {})",
                ron(&a),
                ron(&b),
                ron(&q),
                ron(&r),
                ron(&n)
            ),
            dt,
        );
        let m = b[0].len();
        assert_matrix(
            &format!("{kind} K"),
            &signal_rows(&p, "design.k", m),
            &rows(&f["k"]),
            1e-9,
        );
        assert_matrix(
            &format!("{kind} P"),
            &signal_rows(&p, "design.p", a.len()),
            &rows(&f["p"]),
            1e-9,
        );
    }
}

#[test]
fn continuous_lqr_of_the_bebop_model_matches_python_control() {
    let fx = fixture();
    let p = designed(
        "\"design\": LqrDesign(plant: \"bebop_error\", q: [1.2, 1.2, 1, 1, 1, 1, 5, 5], r: 0.15)",
        0.01,
    );
    assert_matrix(
        "K",
        &signal_rows(&p, "design.k", 4),
        &rows(&fx["lqr_bebop"]["k"]),
        1e-9,
    );
    assert_matrix(
        "P",
        &signal_rows(&p, "design.p", 8),
        &rows(&fx["lqr_bebop"]["p"]),
        1e-9,
    );
}

#[test]
fn kalman_design_matches_dlqe() {
    let f = &fixture()["dlqe"];
    let p = designed(
        &format!(
            "\"kf\": KalmanDesign(a: {}, c: {}, g: {}, q: {}, r: {})",
            ron(&rows(&f["a"])),
            ron(&rows(&f["c"])),
            ron(&rows(&f["g"])),
            ron(&rows(&f["q"])),
            ron(&rows(&f["r"]))
        ),
        0.01,
    );
    assert_matrix("L", &signal_rows(&p, "kf.l", 3), &rows(&f["l"]), 1e-9);
    assert_matrix("P", &signal_rows(&p, "kf.p", 3), &rows(&f["p"]), 1e-9);
    // M = P Cᵀ (C P Cᵀ + R)⁻¹ and L = A M.
    let a = linalg::from_rows(&rows(&f["a"]));
    let m = linalg::from_rows(&signal_rows(&p, "kf.m", 3));
    assert_matrix("A M", &linalg::to_rows(&(&a * &m)), &rows(&f["l"]), 1e-9);
}

#[test]
fn pole_placement_matches_place() {
    let fx = fixture();
    let f = &fx["place_siso"];
    let p = designed(
        &format!(
            "\"pp\": PolePlacement(a: {}, b: {}, poles: {})",
            ron(&rows(&f["a"])),
            ron(&rows(&f["b"])),
            ron(&rows(&f["poles"]))
        ),
        0.1,
    );
    // One input: the gain is unique.
    assert_matrix("K", &signal_rows(&p, "pp.k", 1), &rows(&f["k"]), 1e-9);
    // Several inputs: only the poles are unique.
    let f = &fx["place_mimo"];
    let p = designed(
        &format!(
            "\"pp\": PolePlacement(a: {}, b: {}, poles: {})",
            ron(&rows(&f["a"])),
            ron(&rows(&f["b"])),
            ron(&rows(&f["poles"]))
        ),
        0.1,
    );
    let a = linalg::from_rows(&rows(&f["a"]));
    let b = linalg::from_rows(&rows(&f["b"]));
    let k = linalg::from_rows(&signal_rows(&p, "pp.k", 2));
    let mut ev: Vec<f64> = linalg::eigenvalues(&(&a - &b * &k))
        .unwrap()
        .iter()
        .map(|(re, im)| {
            assert!(im.abs() < 1e-9);
            *re
        })
        .collect();
    ev.sort_by(f64::total_cmp);
    for (got, want) in ev.iter().zip([0.6, 0.7, 0.8]) {
        assert!((got - want).abs() < 1e-9, "{ev:?}");
    }
}

fn load_graph(name: &str) -> Plan {
    ctrlgraph::load::load(&root().join(name), &[], 0)
        .unwrap_or_else(|d| panic!("{}", d.render(false)))
        .plan
}

fn model(name: &str, req: Request) -> LinearModel {
    linearize(&load_graph(name), &req).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_lqr_loop_has_the_spectral_radius_of_the_spec() {
    let fx = fixture();
    let m = model("graphs/analysis/lqr_loop.ron", Request::default());
    assert_eq!(m.states.len(), 8);
    assert_eq!(m.exact, ["plant", "design", "ctrl"]);
    assert!(m.numeric.is_empty());
    let ev = linalg::eigenvalues(&ctrlgraph::tools::analysis::to_faer(&m.a)).unwrap();
    let rho = ev.iter().map(|(r, i)| r.hypot(*i)).fold(0.0, f64::max);
    // python-control's eig(F − G K) of the unrounded model, and the spec's 0.99048 (S11).
    let want = fx["dlqr_bebop"]["rho"].as_f64().unwrap();
    assert!(
        (rho - want).abs() < 1e-9,
        "ρ = {rho}, python-control {want}"
    );
    assert!((rho - 0.99048).abs() < 5e-6, "ρ = {rho}");
}

#[test]
fn linearize_of_the_pendulum_is_its_jacobian() {
    let f = &fixture()["pendulum"];
    let m = model(
        "graphs/analysis/pendulum.ron",
        Request {
            inputs: vec!["torque.u".into()],
            outputs: vec!["theta.y".into()],
            open: false,
            label: "",
        },
    );
    assert_eq!(m.states, ["theta.x[0]", "omega.x[0]"]);
    assert_eq!(
        m.numeric,
        ["sin"],
        "only the sine is differentiated numerically"
    );
    // Central differences of sin with h = ∛ε: error about ε^⅔ ≈ 4e-11.
    assert_matrix("A", &m.a.to_rows(), &rows(&f["a_analytic"]), 1e-10);
    assert_matrix("B", &m.b.to_rows(), &rows(&f["b_analytic"]), 1e-12);
    assert_matrix("C", &m.c.to_rows(), &[vec![1.0, 0.0]], 0.0);
    // python-control's own linearize (forward differences, step 1e-6) agrees to its accuracy.
    assert_matrix(
        "A vs control.linearize",
        &m.a.to_rows(),
        &rows(&f["a_control"]),
        1e-7,
    );
    // π/6 with the balancing torque is an equilibrium.
    assert!(
        m.residual.iter().all(|r| r.abs() < 1e-15),
        "{:?}",
        m.residual
    );
}

#[test]
fn margins_match_python_control() {
    let f = &fixture()["margins"];
    let l = model(
        "graphs/analysis/margins_loop.ron",
        Request {
            inputs: vec!["plant.u[0]".into()],
            outputs: vec!["plant.u[0]".into()],
            open: true,
            label: "",
        },
    );
    let mg = ctrlgraph::tools::analysis::margins(&l, 0, 0);
    let close = |what: &str, got: Option<f64>, key: &str, tol: f64| {
        let want = f[key].as_f64().unwrap();
        let got = got.unwrap_or_else(|| panic!("{what}: none"));
        assert!(
            (got - want).abs() <= tol * want.abs(),
            "{what} = {got}, reference {want}"
        );
    };
    close("gain margin", mg.gain_margin, "gm", 1e-9);
    close("phase margin", mg.phase_margin_deg, "pm", 1e-9);
    close("phase crossover", mg.phase_crossover, "wpc", 1e-9);
    close("gain crossover", mg.gain_crossover, "wgc", 1e-9);
    // python-control's own (frequency-grid) margins, to their accuracy.
    close("gain margin vs control", mg.gain_margin, "gm_control", 1e-6);
    close(
        "phase margin vs control",
        mg.phase_margin_deg,
        "pm_control",
        1e-6,
    );
    // The closed loop's eigenvalues.
    let m = model("graphs/analysis/margins_loop.ron", Request::default());
    let ev = linalg::eigenvalues(&ctrlgraph::tools::analysis::to_faer(&m.a)).unwrap();
    let want = rows(&f["closed_eigenvalues"]);
    let got: Vec<Vec<f64>> = ev.iter().map(|(r, i)| vec![*r, *i]).collect();
    assert_matrix("closed-loop eigenvalues", &got, &want, 1e-12);
}

#[test]
fn rlqr_loop_reaches_the_limit_gain() {
    // The RLQR of the paper in the same loop: its gain is K∞ = −E_G⁻¹E_F from tick 0 (spec S3.5), so the loop's
    // spectral radius is 0.99449 (S11). The block's Riccati P is held (at μ = 1e15 the gain does not depend on it).
    let m = model(
        "graphs/analysis/rlqr_loop.ron",
        Request {
            inputs: vec!["ctrl.x".into()],
            outputs: vec!["ctrl.u".into()],
            open: true,
            label: "",
        },
    );
    assert_eq!(m.numeric, ["ctrl"]);
    assert_eq!(m.held, ["ctrl"]);
    // D = ∂u/∂x = K∞ (u = K x in the paper's sign): per axis kd, kp = 1.888, 1.52 (x, y) and 1.5733, 7.6 (z, ψ).
    let mut k_inf = vec![vec![0.0; 8]; 4];
    for (axis, kd, kp) in [
        (0, 1.888, 1.52),
        (1, 1.888, 1.52),
        (2, 1.5733, 7.6),
        (3, 1.5733, 7.6),
    ] {
        k_inf[axis][axis] = -kd;
        k_inf[axis][axis + 4] = -kp;
    }
    // E_G⁻¹E_F of S3.8 has entries 0.0354/0.01875 = 1.888, 0.0285/0.01875 = 1.52, …: exact to the spec's digits.
    assert_matrix("K∞", &m.d.to_rows(), &k_inf, 1e-4);
    let closed = model("graphs/analysis/rlqr_loop.ron", Request::default());
    let ev = linalg::eigenvalues(&ctrlgraph::tools::analysis::to_faer(&closed.a)).unwrap();
    let rho = ev.iter().map(|(r, i)| r.hypot(*i)).fold(0.0, f64::max);
    assert!((rho - 0.99449).abs() < 5e-6, "ρ = {rho}");
}

#[test]
fn bad_requests_and_designs_are_clear_errors() {
    let p = load_graph("graphs/analysis/margins_loop.ron");
    let err = |inputs: &[&str], outputs: &[&str]| {
        linearize(
            &p,
            &Request {
                inputs: inputs.iter().map(|s| s.to_string()).collect(),
                outputs: outputs.iter().map(|s| s.to_string()).collect(),
                open: false,
                label: "",
            },
        )
        .unwrap_err()
    };
    let e = err(&["plant.v"], &[]);
    assert!(
        e.contains("--input plant.v") && e.contains("has no port `v`") && e.contains("inputs: u"),
        "{e}"
    );
    let e = err(&[], &["plnt.y"]);
    assert!(
        e.contains("--output plnt.y") && e.contains("no block `plnt`"),
        "{e}"
    );
    let e = err(&["plant.u[0]", "plant.u"], &[]);
    assert!(e.contains("names `plant.u[0]` twice"), "{e}");
    let e = err(&["plant.u[3]"], &[]);
    assert!(e.contains("selects past the end"), "{e}");
    // An unstabilisable design is an error at load, naming the block.
    let e = plan(
        "\"design\": Dlqr(a: [[2.0, 0.0], [0.0, 0.5]], b: [[0.0], [1.0]], q: 1.0, r: 1.0)",
        "",
        0.01,
    )
    .err()
    .unwrap();
    assert!(
        e.contains("design") && e.contains("not stabilisable"),
        "{e}"
    );
    // NaN cannot enter a design.
    let e = plan(
        "\"design\": Dlqr(a: [[NaN]], b: [[1.0]], q: 1.0, r: 1.0)",
        "",
        0.01,
    )
    .err()
    .unwrap();
    assert!(e.contains("NaN"), "{e}");
}

#[test]
fn lqr_designed_flies_the_python_control_gain() {
    // Every tick of graphs/standalone/lqr_designed.ron commands u = −K x with python-control's dlqr gain of the
    // error model, from the first tick (the online recursion of lqr.ron reaches it only after about 4 s).
    let k = rows(&fixture()["dlqr_bebop"]["k"]);
    let mut sim = ctrlgraph::testing::Sim::new(
        root().join("graphs/standalone/lqr_designed.ron"),
        Some("gusts"),
        0,
    )
    .unwrap_or_else(|d| panic!("{}", d.render(false)));
    let mut worst = 0.0f64;
    for _ in 0..300 {
        sim.step().unwrap();
        let x = sim.signal("err.x").unwrap().to_vec();
        let u = sim.signal("ctrl.u").unwrap();
        for (i, ui) in u.iter().enumerate() {
            let want: f64 = -k[i].iter().zip(&x).map(|(k, x)| k * x).sum::<f64>();
            worst = worst.max((ui - want).abs());
        }
    }
    assert!(worst < 1e-10, "max |u − (−K x)| = {worst:e}");
}

#[test]
fn dlqr_designs_from_the_linearisation_of_a_part() {
    // graphs/analysis/lqr_from_part.ron: Dlqr(from: "../parts/error_model.ron", input: "plant.u") linearises the part it
    // flies as its plant and gets python-control's gain of the same model.
    let fx = fixture();
    let mut p = load_graph("graphs/analysis/lqr_from_part.ron");
    p.output_phase();
    assert_matrix(
        "K",
        &signal_rows(&p, "design.k", 4),
        &rows(&fx["dlqr_bebop"]["k"]),
        1e-9,
    );
    let m = linearize(
        &load_graph("graphs/analysis/lqr_from_part.ron"),
        &Request::default(),
    )
    .unwrap();
    let ev = linalg::eigenvalues(&ctrlgraph::tools::analysis::to_faer(&m.a)).unwrap();
    let rho = ev.iter().map(|(r, i)| r.hypot(*i)).fold(0.0, f64::max);
    assert!(
        (rho - fx["dlqr_bebop"]["rho"].as_f64().unwrap()).abs() < 1e-9,
        "{rho}"
    );
    // A diagram that designs from itself is stopped, not recursed into for ever.
    let dir = std::env::temp_dir().join(format!("cg-self-design-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let me = dir.join("me.ron");
    std::fs::write(
        &me,
        "Diagram(name: \"me\", period: 0.01, blocks: { \"d\": Dlqr(from: \"me.ron\", input: \"d.x\", q: 1.0, \
         r: 1.0) }, wires: [])",
    )
    .unwrap();
    let e = ctrlgraph::load::load(&me, &[], 0)
        .err()
        .unwrap()
        .render(false);
    assert!(
        e.contains("`me.ron` designs from itself (me.ron → me.ron)"),
        "{e}"
    );
    // Four such blocks in one file: found on the first revisit, not after 4⁸ loads (the probe: past 120 s).
    let four = dir.join("four.ron");
    let block =
        |k: usize| format!("\"d{k}\": Dlqr(from: \"four.ron\", input: \"d0.x\", q: 1.0, r: 1.0)");
    std::fs::write(
        &four,
        format!(
            "Diagram(name: \"four\", period: 0.01, blocks: {{ {} }}, wires: [])",
            (0..4).map(block).collect::<Vec<_>>().join(", ")
        ),
    )
    .unwrap();
    let e = ctrlgraph::load::load(&four, &[], 0)
        .err()
        .unwrap()
        .render(false);
    assert!(e.contains("`four.ron` designs from itself"), "{e}");
    // Counted, not timed: the outer file loads once per block, each inner load stops at its first block.
    assert_eq!(e.matches("designs from itself").count(), 16, "{e}");
    // A continuous design cannot use a discrete linearisation; a missing port is named.
    let e = plan(
        "\"d\": LqrDesign(from: \"graphs/parts/error_model.ron\", input: \"plant.u\", q: 1.0, r: 1.0)",
        "",
        0.01,
    )
    .err()
    .unwrap();
    assert!(
        e.contains("a linearised diagram is a discrete model"),
        "{e}"
    );
    let e = ctrlgraph::load::load(
        &root().join("graphs/analysis/lqr_from_part.ron"),
        &["design.input=\"plant.w\"".to_string()],
        0,
    )
    .err()
    .unwrap()
    .render(false);
    assert!(
        e.contains("--input plant.w: `plant` has no port `w`"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_diagram_without_states_or_inputs_gives_an_empty_model() {
    // The loop of a flight diagram closes through its `Io` block's world: nothing to linearise, and no panic.
    let m = model("graphs/standalone/lqr_designed.ron", Request::default());
    assert!(m.states.is_empty() && m.a.data.is_empty());
    let m = model(
        "graphs/standalone/lqr_designed.ron",
        Request {
            inputs: vec![],
            outputs: vec!["ctrl.u".into()],
            open: false,
            label: "",
        },
    );
    assert_eq!((m.c.rows, m.c.cols, m.d.cols), (4, 0, 0));
}
