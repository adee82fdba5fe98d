//! The `Fmu` block (docs/fmi.md) on the test FMUs that tests/fmi/build.py compiles from C (FMI 2.0 and 3.0,
//! co-simulation and model exchange), against independent references: the closed-form step response of a
//! mass-spring-damper, the same Van der Pol equations written as an `Ode` block, the analytic bounce times of a
//! bouncing ball; parameters, `--set`, clones, reset; every bad FMU's load error and the failing FMU's run-time
//! error.

use ctrlgraph_core::fault::FaultKind;
use ctrlgraph_core::{load_plan_str, Overrides, Plan};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The FMUs, built once per test run into the test target's scratch folder. Fails (never skips) when python3 or
/// a C compiler is missing: they exist wherever this crate links.
fn fmus() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fmi");
        let st = std::process::Command::new("python3")
            .arg(root.join("tests/fmi/build.py"))
            .arg(&out)
            .output()
            .unwrap_or_else(|e| panic!("cannot run `python3 tests/fmi/build.py` (python3 and cc are needed to build the test FMUs): {e}"));
        assert!(
            st.status.success(),
            "`python3 tests/fmi/build.py {}` failed (it needs python3 and cc):\n{}{}",
            out.display(),
            String::from_utf8_lossy(&st.stdout),
            String::from_utf8_lossy(&st.stderr)
        );
        out
    })
}

fn fmu(rel: &str) -> String {
    fmus().join(rel).display().to_string()
}

fn plan_with(text: &str, set: &[&str]) -> Result<Plan, String> {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let o = Overrides::parse(&set).map_err(|d| d.render(false))?;
    // The plain messages (with their hints), not the rendered report, which wraps long lines at the terminal's
    // width and would split the words a test looks for.
    load_plan_str(
        Path::new("fmi-test.ron"),
        text,
        &ctrlgraph_blocks::registry(),
        &o,
        0,
    )
    .map_err(|d| {
        d.0.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join("\n")
    })
}

fn plan(text: &str) -> Plan {
    plan_with(text, &[]).unwrap_or_else(|e| panic!("{e}"))
}

/// The values of `signals` at ticks 0 … n, flattened per tick.
fn trace(p: &mut Plan, signals: &[&str], n: u64) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for _ in 0..=n {
        p.output_phase();
        p.check_finite().unwrap_or_else(|e| panic!("{e}"));
        out.push(
            signals
                .iter()
                .flat_map(|s| p.signal(s).unwrap().to_vec())
                .collect(),
        );
        p.update_phase();
    }
    out
}

/// x(t) of m x'' + c x' + k x = F from rest.
fn msd(t: f64, m: f64, k: f64, c: f64, f: f64) -> f64 {
    let wn = (k / m).sqrt();
    let z = c / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - z * z).sqrt();
    f / k * (1.0 - (-z * wn * t).exp() * ((wd * t).cos() + z * wn / wd * (wd * t).sin()))
}

fn msd_diagram(path: &str, interface: &str, params: &str, solver: &str) -> String {
    format!(
        r#"Diagram(name: "msd", period: 0.01, {solver}
            blocks: {{
                "force": Constant(value: [2.0]),
                "msd": Fmu(path: "{path}", interface: "{interface}"{params}),
            }},
            wires: [("force.y", "msd.F")])"#
    )
}

/// Largest |x(t_k) − closed form| over 3 s.
fn msd_error(text: &str, set: &[&str], c: f64) -> f64 {
    let mut p = plan_with(text, set).unwrap_or_else(|e| panic!("{e}"));
    let y = trace(&mut p, &["msd.x"], 300);
    y.iter()
        .enumerate()
        .map(|(k, y)| (y[0] - msd(k as f64 * 0.01, 1.0, 4.0, c, 2.0)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn mass_spring_damper_matches_the_closed_form_in_cs_and_me_fmi2_and_fmi3() {
    for v in ["fmi2", "fmi3"] {
        let path = fmu(&format!("{v}/MassSpringDamper.fmu"));
        for (iface, solver, tol) in [
            ("cs", "", 1e-9),
            ("me", "solver: Rk4(step: 0.001),", 1e-9),
            ("me", "solver: Dopri5(rtol: 1e-10, atol: 1e-12),", 1e-8),
        ] {
            let e = msd_error(&msd_diagram(&path, iface, "", solver), &[], 0.4);
            println!("{v} {iface} {solver}: largest |x - closed form| = {e:e}");
            assert!(e < tol, "{v} {iface} {solver}: largest error {e:e}");
        }
    }
}

#[test]
fn params_and_set_change_the_damping_as_the_closed_form_says() {
    let path = fmu("fmi2/MassSpringDamper.fmu");
    for iface in ["cs", "me"] {
        let solver = if iface == "me" {
            "solver: Rk4(step: 0.001),"
        } else {
            ""
        };
        let text = msd_diagram(&path, iface, r#", params: {"c": 1.2}"#, solver);
        assert!(msd_error(&text, &[], 1.2) < 1e-9, "{iface}: params c = 1.2");
        // The default c = 0.4 curve is far from the c = 1.2 one: the parameter did reach the FMU.
        assert!(
            msd_error(&text, &[], 0.4) > 0.05,
            "{iface}: c = 1.2 looks like c = 0.4"
        );
        let plain = msd_diagram(&path, iface, "", solver);
        assert!(msd_error(&plain, &[r#"msd.params={"c": 2.0, "k": 9.0}"#], 2.0) > 0.05);
        let mut p = plan_with(&plain, &[r#"msd.params={"c": 2.0}"#]).unwrap();
        let y = trace(&mut p, &["msd.x"], 300);
        let e = y
            .iter()
            .enumerate()
            .map(|(k, y)| (y[0] - msd(k as f64 * 0.01, 1.0, 4.0, 2.0, 2.0)).abs())
            .fold(0.0, f64::max);
        assert!(e < 1e-9, "{iface}: --set c = 2: error {e:e}");
    }
}

/// The FMU's Van der Pol (μ = 1.5, u = 0.3 sin πt) against the same equations as an `Ode` in the same diagram.
fn van_der_pol(path: &str, solver: &str) -> Vec<Vec<f64>> {
    let text = format!(
        r#"Diagram(name: "vdp", period: 0.01, solver: {solver},
            blocks: {{
                "u": Sine(amplitude: [0.3], frequency_hz: [0.5]),
                "fmu": Fmu(path: "{path}", interface: "me", params: {{"mu": 1.5}}),
                "ode": Ode(states: 2, x0: [2.0, 0.0], inputs: {{"u": 1}}, params: {{"mu": 1.5}},
                           dx: ["x[1]", "mu*(1 - x[0]^2)*x[1] - x[0] + u"], outputs: {{"x0": "x[0]", "x1": "x[1]"}}),
            }},
            wires: [("u.y", "fmu.u"), ("u.y", "ode.u")])"#
    );
    let mut p = plan(&text);
    trace(&mut p, &["fmu.x0", "fmu.x1", "ode.x0", "ode.x1"], 1000)
}

#[test]
fn van_der_pol_model_exchange_matches_an_ode_block() {
    for v in ["fmi2", "fmi3"] {
        let path = fmu(&format!("{v}/VanDerPol.fmu"));
        let dopri = van_der_pol(&path, "Dopri5(rtol: 1e-10, atol: 1e-12)");
        let rk4 = van_der_pol(&path, "Rk4(step: 0.001)");
        let (mut same, mut across): (f64, f64) = (0.0, 0.0);
        for (d, r) in dopri.iter().zip(&rk4) {
            same = same.max((d[0] - d[2]).abs()).max((d[1] - d[3]).abs());
            // The FMU under Dopri5 against the Ode under RK4: two solvers, one answer.
            across = across.max((d[0] - r[2]).abs()).max((d[1] - r[3]).abs());
        }
        println!("{v}: FMU vs Ode (Dopri5) {same:e}; FMU (Dopri5) vs Ode (RK4) {across:e}");
        assert!(
            same < 1e-9,
            "{v}: FMU and Ode under Dopri5 differ by {same:e}"
        );
        assert!(
            across < 1e-6,
            "{v}: FMU (Dopri5) and Ode (RK4) differ by {across:e}"
        );
        // The oscillator did move (not a trivially equal pair of constants).
        assert!(dopri.iter().any(|d| d[0] < -1.5), "{v}: no swing");
    }
}

#[test]
fn bouncing_ball_bounces_at_the_analytic_times() {
    let (h0, g, e) = (1.0f64, 9.81f64, 0.7f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let v1 = g * t1;
    let mut want = vec![t1];
    for k in 1..6 {
        let prev = want[k - 1];
        want.push(prev + 2.0 * e.powi(k as i32) * v1 / g);
    }
    for v in ["fmi2", "fmi3"] {
        let text = format!(
            r#"Diagram(name: "ball", period: 0.01, solver: Dopri5(rtol: 1e-10, atol: 1e-12),
                blocks: {{ "ball": Fmu(path: "{}") }})"#,
            fmu(&format!("{v}/BouncingBall.fmu"))
        );
        let mut p = plan(&text);
        let y = trace(&mut p, &["ball.h", "ball.v"], 220);
        // After bounce k (v turned from falling to rising), v(t) = e^k v1 − g (t − t_k): each tick's sample gives
        // t_k back; a bounce located late or early by δ shifts it by δ.
        let mut found: Vec<f64> = Vec::new();
        let mut rising = false;
        for (i, s) in y.iter().enumerate() {
            let t = i as f64 * 0.01;
            if s[1] > 0.0 && !rising {
                let k = found.len() as i32 + 1;
                found.push(t - (e.powi(k) * v1 - s[1]) / g);
            }
            rising = s[1] > 0.0;
            assert!(s[0] > -1e-9, "{v}: h = {} < 0 at t = {t}", s[0]);
        }
        assert!(found.len() >= 5, "{v}: {} bounces in 2.2 s", found.len());
        let worst = found
            .iter()
            .zip(&want)
            .take(5)
            .map(|(f, w)| (f - w).abs())
            .fold(0.0, f64::max);
        println!("{v}: bounces {found:?}; largest |t_k - analytic| over the first 5 = {worst:e}");
        for (k, (f, w)) in found.iter().zip(&want).take(5).enumerate() {
            assert!(
                (f - w).abs() < 1e-9,
                "{v}: bounce {} at {f:.12} s, analytic {w:.12} s",
                k + 1
            );
        }
    }
}

#[test]
fn clones_and_resets_repeat_the_run_bit_for_bit() {
    for (v, iface) in [
        ("fmi2", "cs"),
        ("fmi2", "me"),
        ("fmi3", "cs"),
        ("fmi3", "me"),
    ] {
        let text = msd_diagram(
            &fmu(&format!("{v}/MassSpringDamper.fmu")),
            iface,
            r#", params: {"c": 0.9}"#,
            "",
        );
        let mut p = plan(&text);
        let mut fresh = p.clone();
        let first = trace(&mut p, &["msd.x", "msd.v"], 100);
        assert!(
            first == trace(&mut fresh, &["msd.x", "msd.v"], 100),
            "{v} {iface}: a clone differs"
        );
        p.reset();
        let again = trace(&mut p, &["msd.x", "msd.v"], 100);
        assert!(first == again, "{v} {iface}: a reset run differs");
        // A clone taken mid-run carries the FMU's state on (Get/SetFMUstate) and the block's.
        p.reset();
        let head = trace(&mut p, &["msd.x"], 49);
        let mut mid = p.clone();
        let tail = trace(&mut p, &["msd.x"], 50);
        assert!(
            tail == trace(&mut mid, &["msd.x"], 50),
            "{v} {iface}: a mid-run clone differs"
        );
        assert_eq!(head.len() + tail.len(), 101);
        assert_eq!(tail[0][0], first[50][0], "{v} {iface}");
    }
}

#[test]
fn co_simulation_with_every_steps_its_own_period() {
    for v in ["fmi2", "fmi3"] {
        let text = format!(
            r#"Diagram(name: "msd", period: 0.01,
                blocks: {{
                    "force": Constant(value: [2.0]),
                    "msd": Fmu(path: "{}", interface: "cs", every: 5),
                }},
                wires: [("force.y", "msd.F")])"#,
            fmu(&format!("{v}/MassSpringDamper.fmu"))
        );
        let y = trace(&mut plan(&text), &["msd.x"], 300);
        for (k, y) in y.iter().enumerate() {
            // Held between the block's ticks: the value of the last multiple of 5.
            let t = (k / 5 * 5) as f64 * 0.01;
            let e = (y[0] - msd(t, 1.0, 4.0, 0.4, 2.0)).abs();
            assert!(
                e < 1e-9,
                "{v}: tick {k}: x = {}, closed form at {t} s {}",
                y[0],
                msd(t, 1.0, 4.0, 0.4, 2.0)
            );
        }
    }
}

/// The load error of `Fmu(path: …)`.
fn load_error(path: &str) -> String {
    let text = format!(
        r#"Diagram(name: "bad", period: 0.01, blocks: {{ "plant": Fmu(path: "{path}") }})"#
    );
    match plan_with(&text, &[]) {
        Ok(_) => panic!("{path} loaded"),
        Err(e) => e,
    }
}

#[test]
fn bad_fmus_are_load_errors_naming_the_file_and_the_cause() {
    for (name, cause) in [
        ("not_a_zip", "not a zip archive"),
        ("zip_slip", "zip slip"),
        ("xml_bomb", "XML bomb"),
        ("no_binary", "no binary for Linux x86-64"),
        ("fmi1", "FMI 1.0 FMU"),
        ("lying", "initialising the FMU failed"),
    ] {
        let path = fmu(&format!("bad/{name}.fmu"));
        let e = load_error(&path);
        assert!(e.contains(&path) && e.contains(cause), "{name}: {e}");
    }
    let missing = fmus().join("nowhere.fmu").display().to_string();
    let e = load_error(&missing);
    assert!(
        e.contains(&missing) && e.contains("cannot read the FMU"),
        "{e}"
    );
    // An unknown name in `params` lists the known ones.
    let text = msd_diagram(
        &fmu("fmi2/MassSpringDamper.fmu"),
        "cs",
        r#", params: {"damping": 1.0}"#,
        "",
    );
    let e = plan_with(&text, &[]).err().expect("loaded");
    assert!(
        e.contains("no variable `damping`") && e.contains("m, k, c, F"),
        "{e}"
    );
    let text = msd_diagram(&fmu("fmi2/MassSpringDamper.fmu"), "sideways", "", "");
    let e = plan_with(&text, &[]).err().expect("loaded");
    assert!(e.contains("unknown interface `sideways`"), "{e}");
}

#[test]
fn a_failing_fmu_stops_the_run_naming_the_block_function_and_log() {
    for v in ["fmi2"] {
        let text = format!(
            r#"Diagram(name: "fail", period: 0.1, blocks: {{ "f": Fmu(path: "{}", params: {{"fail_time": 0.35}}) }})"#,
            fmu(&format!("{v}/Fail.fmu"))
        );
        let mut p = plan(&text);
        let mut stopped = None;
        for k in 0..20 {
            p.output_phase();
            if let Err(e) = p.check_finite() {
                stopped = Some((k, e));
                break;
            }
            assert!((p.signal("f.y").unwrap()[0] - k as f64 * 0.1).abs() < 1e-12);
            p.update_phase();
        }
        let (k, e) = stopped.expect("the run did not stop");
        // doStep(0.4, 0.1) fails (t ≥ 0.35): its outputs would have been tick 5's.
        assert_eq!(k, 5);
        assert_eq!(e.kind, FaultKind::Block);
        let msg = e.to_string();
        for part in [
            "block `f` failed",
            "fmi2DoStep returned Error",
            "Fail: failing on purpose at t = 0.4",
            "Fail.fmu",
        ] {
            assert!(msg.contains(part), "`{part}` not in: {msg}");
        }
    }
}

/// `linearize` through a model-exchange FMU (central differences of its derivatives, then the zero-order hold)
/// against the same plant as a `StateSpace` block (exact Jacobians) in the same diagram.
#[test]
fn linearize_through_a_model_exchange_fmu_matches_a_state_space_block() {
    use ctrlgraph_core::linearize::{linearize, Request};
    for v in ["fmi2", "fmi3"] {
        let text = format!(
            r#"Diagram(name: "lin", period: 0.01,
                blocks: {{
                    "force": Constant(value: [0.0]),
                    "msd": Fmu(path: "{}", interface: "me"),
                    "ss": StateSpace(a: [[0.0, 1.0], [-4.0, -0.4]], b: [[0.0], [1.0]], c: [[1.0, 0.0], [0.0, 1.0]], d: [[0.0], [0.0]]),
                }},
                wires: [("force.y", "msd.F"), ("force.y", "ss.u")])"#,
            fmu(&format!("{v}/MassSpringDamper.fmu"))
        );
        let p = plan(&text);
        let req = Request {
            inputs: vec![],
            outputs: vec![],
            open: false,
            label: "",
        };
        let m = linearize(&p, &req).unwrap_or_else(|e| panic!("{v}: {e:?}"));
        assert_eq!(m.states, ["msd.x", "msd.v", "ss.x[0]", "ss.x[1]"], "{v}");
        let mut worst: f64 = 0.0;
        for i in 0..2 {
            for j in 0..2 {
                worst = worst.max((m.a.get(i, j) - m.a.get(i + 2, j + 2)).abs());
            }
        }
        println!("{v}: largest |A_fmu - A_statespace| = {worst:e}");
        assert!(worst < 1e-8, "{v}: A differs by {worst:e}");
        assert!(
            (m.a.get(1, 0) - m.a.get(3, 2)).abs() < 1e-8 && m.a.get(1, 0) < -0.03,
            "{v}"
        );
    }
}
