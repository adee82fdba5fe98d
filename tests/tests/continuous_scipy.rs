//! ctrlgraph's continuous-time solvers and blocks against SciPy, without Python: `tests/fixtures/continuous.json`
//! (written by `bench/continuous/make_fixtures.py`, SciPy version inside) holds `solve_ivp` RK45 references of
//! two nonlinear ODEs (Van der Pol, a damped pendulum), SciPy's accepted steps at two tolerances, `scipy.signal`
//! step and impulse responses of two transfer functions, and `cont2discrete` zoh/bilinear coefficients. Each
//! problem is built here as a diagram (Integrator + Expr, StateSpace, TransferFunction) and run.

use ctrlgraph_core::{load_plan_str, Overrides, Plan};
use serde_json::Value;
use std::path::Path;

fn fixture() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/continuous.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run `target/peers-venv/bin/python bench/continuous/make_fixtures.py`",
            path.display()
        )
    });
    serde_json::from_str(&text).unwrap()
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not a list: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(nums).collect()
}

/// RON for a matrix (list of rows).
fn ron(m: &[Vec<f64>]) -> String {
    let r: Vec<String> = m
        .iter()
        .map(|row| {
            let e: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", e.join(", "))
        })
        .collect();
    format!("[{}]", r.join(", "))
}

fn list(v: &[f64]) -> String {
    let e: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", e.join(", "))
}

fn plan(blocks: &str, wires: &str, solver: &str, dt: f64) -> Plan {
    let text = format!(
        "Diagram(name: \"scipy\", period: {dt:?}, blocks: {{ {blocks} }}, wires: [{wires}], solver: {solver})"
    );
    load_plan_str(
        Path::new("continuous-scipy.ron"),
        &text,
        &ctrlgraph_blocks::registry(),
        &Overrides::default(),
        0,
    )
    .unwrap_or_else(|d| panic!("{}\n{text}", d.render(false)))
}

/// `signals` (each a full output) at ticks 0..=n, concatenated per tick.
fn trace(p: &mut Plan, signals: &[&str], n: usize) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for _ in 0..=n {
        p.output_phase();
        p.check_finite().unwrap();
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

/// The largest |a − b| over every sample and element.
fn max_err(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

/// A nonlinear ODE as a diagram, with the signals that hold its state [x, ẋ].
struct Ode {
    blocks: String,
    wires: &'static str,
    signals: &'static [&'static str],
}

/// Van der Pol, ẍ = μ(1 − x²)ẋ − x, as one two-element Integrator fed by an Expr of its state.
fn van_der_pol(f: &Value) -> Ode {
    let e = &f["ode"]["van_der_pol"];
    let mu = e["params"]["mu"].as_f64().unwrap();
    let x0 = nums(&e["x0"]);
    Ode {
        blocks: format!(
            r#""s": Integrator(initial: {}), "f": Expr(inputs: {{"s": 2}}, outputs: {{"ds": "[s[1], mu*(1 - s[0]^2)*s[1] - s[0]]"}}, params: {{"mu": {mu:?}}})"#,
            list(&x0)
        ),
        wires: r#"("s.y", "f.s"), ("f.ds", "s.u")"#,
        signals: &["s.y"],
    }
}

/// The pendulum, θ̈ = −(g/l) sin θ − c θ̇, as two scalar Integrators and an Expr.
fn pendulum(f: &Value) -> Ode {
    let e = &f["ode"]["pendulum"];
    let p = |k: &str| e["params"][k].as_f64().unwrap();
    let x0 = nums(&e["x0"]);
    Ode {
        blocks: format!(
            r#""th": Integrator(initial: {:?}), "w": Integrator(initial: {:?}), "f": Expr(inputs: {{"th": 1, "w": 1}}, outputs: {{"dw": "-(g/l)*sin(th) - c*w"}}, params: {{"g": {:?}, "l": {:?}, "c": {:?}}})"#,
            x0[0],
            x0[1],
            p("g"),
            p("l"),
            p("c")
        ),
        wires: r#"("w.y", "th.u"), ("th.y", "f.th"), ("w.y", "f.w"), ("f.dw", "w.u")"#,
        signals: &["th.y", "w.y"],
    }
}

fn odes(f: &Value) -> [(&'static str, Ode); 2] {
    [("van_der_pol", van_der_pol(f)), ("pendulum", pendulum(f))]
}

// RK4 with h = 1 ms: the global error is C·h⁴ = C·1e-12, C set by the solution's fifth derivatives and the growth
// of errors over [0, 10] s. A numpy RK4 of the same problems against DOP853 at rtol 1e-13 is off by 5e-12 (Van der
// Pol) and 3e-11 (pendulum) at h = 1 ms, and by ≈ 1/16 of that at 0.5 ms, so C ≈ 5 and 30. The reference itself
// is only good to `reference_vs_dop853` (≈ 1.5e-9: RK45 at rtol 1e-10 with dense output, measured against DOP853),
// which dominates: tolerance = 2 × that + 1e-10 (RK4's part, 3× the pendulum's error).
const RK4_MARGIN: f64 = 1e-10;

#[test]
fn nonlinear_odes_match_solve_ivp() {
    let f = fixture();
    for (name, ode) in odes(&f) {
        let e = &f["ode"][name];
        let reference = rows(&e["reference"]);
        let ref_err = e["reference_vs_dop853"].as_f64().unwrap();
        let n = reference.len() - 1;
        for (solver, tol) in [
            ("Rk4(step: 0.001)", 2.0 * ref_err + RK4_MARGIN),
            // Dopri5 at the reference's own tolerances: two independent RK45 solutions, each off by ~1e-9.
            ("Dopri5(rtol: 1e-10, atol: 1e-12)", 1e-8),
        ] {
            let mut p = plan(&ode.blocks, ode.wires, solver, 0.1);
            let got = trace(&mut p, ode.signals, n);
            let err = max_err(&got, &reference);
            assert!(
                err < tol,
                "{name}, {solver}: max |ctrlgraph − solve_ivp| = {err:.3e} ≥ {tol:.1e} (final {:?} vs {:?})",
                got[n],
                reference[n]
            );
        }
    }
}

/// Dopri5 on [0, 10] in one tick (period 10 s, so no tick shortens a step) uses at most 1.5 × the accepted steps
/// of SciPy's RK45 at the same tolerances, and lands on SciPy's final state to the tolerance's scale.
#[test]
fn dopri5_steps_are_scipys() {
    let f = fixture();
    for (name, ode) in odes(&f) {
        for s in f["ode"][name]["steps"].as_array().unwrap() {
            let (rtol, atol) = (s["rtol"].as_f64().unwrap(), s["atol"].as_f64().unwrap());
            let scipy_steps = s["steps"].as_u64().unwrap();
            let scipy_nfev = s["nfev"].as_u64().unwrap();
            let solver = format!("Dopri5(rtol: {rtol:?}, atol: {atol:?})");
            let mut p = plan(&ode.blocks, ode.wires, &solver, 10.0);
            // One tick: its output at t = 0, its update integrates [0, 10], then the state at t = 10 (no second
            // update, which would integrate on to 20 s).
            p.output_phase();
            p.update_phase();
            p.output_phase();
            p.check_finite().unwrap();
            let got: Vec<f64> = ode
                .signals
                .iter()
                .flat_map(|s| p.signal(s).unwrap().to_vec())
                .collect();
            let st = p.solver_stats().unwrap();
            let line = format!(
                "{name} {solver}: ctrlgraph {} steps ({} rejected, {} evals), SciPy RK45 {scipy_steps} steps \
                 ({scipy_nfev} nfev)",
                st.steps, st.rejected, st.evals
            );
            eprintln!("{line}");
            assert!(
                st.steps as f64 <= 1.5 * scipy_steps as f64,
                "{line}: more than 1.5 × SciPy's"
            );
            // The same controller from the same first step takes the same steps: the final states agree to rounding
            // grown over the run (≈ 3e-14 measured). A different step sequence would put them about the global error
            // apart (≫ rtol), so 1e-10 also checks that the steps are SciPy's.
            let fin = nums(&s["final"]);
            let err = max_err(std::slice::from_ref(&got), std::slice::from_ref(&fin));
            assert!(
                err < 1e-10,
                "{line}: final {got:?} vs SciPy {fin:?}, {err:.1e} apart"
            );
            eprintln!("  final state {err:.1e} from SciPy's");
        }
    }
}

/// Step responses through `TransferFunction` (driven by a `Step` at t = 0) and impulse responses as the free
/// response of `StateSpace` from x0 = B of scipy's `tf2ss` realisation, against `scipy.signal.step`/`impulse`
/// (exact matrix-exponential solutions: their error is rounding).
#[test]
fn lti_step_and_impulse_match_scipy_signal() {
    let f = fixture();
    for name in ["second_order", "third_order"] {
        let e = &f["lti"][name];
        let (num, den) = (nums(&e["num"]), nums(&e["den"]));
        let step: Vec<Vec<f64>> = nums(&e["step"]).into_iter().map(|v| vec![v]).collect();
        let imp: Vec<Vec<f64>> = nums(&e["impulse"]).into_iter().map(|v| vec![v]).collect();
        let ss = &e["ss"];
        let b: Vec<f64> = rows(&ss["b"]).into_iter().map(|r| r[0]).collect();
        let n = step.len() - 1;
        // RK4 at 1 ms on a linear system with poles |s| ≤ 3: error ≈ (|λ|h)⁴/120 per unit time ≈ 1e-12 · 81/120
        // over 10 s of decaying response, below 1e-10; Dopri5 at rtol 1e-10 to ~1e-9 as above.
        for (solver, tol) in [
            ("Rk4(step: 0.001)", 1e-10),
            ("Dopri5(rtol: 1e-10, atol: 1e-12)", 1e-8),
        ] {
            let mut p = plan(
                &format!(
                    r#""u": Step(time: 0.0, before: 0.0, after: 1.0), "g": TransferFunction(num: {}, den: {})"#,
                    list(&num),
                    list(&den)
                ),
                r#"("u.y", "g.u")"#,
                solver,
                0.1,
            );
            let got = trace(&mut p, &["g.y"], n);
            let err = max_err(&got, &step);
            assert!(
                err < tol,
                "{name} step, {solver}: max error {err:.3e} ≥ {tol:.0e}"
            );

            let mut p = plan(
                &format!(
                    r#""z": Constant(value: 0.0), "g": StateSpace(a: {}, b: {}, c: {}, x0: {})"#,
                    ron(&rows(&ss["a"])),
                    ron(&rows(&ss["b"])),
                    ron(&rows(&ss["c"])),
                    list(&b)
                ),
                r#"("z.y", "g.u")"#,
                solver,
                0.1,
            );
            let got = trace(&mut p, &["g.y"], n);
            let err = max_err(&got, &imp);
            assert!(
                err < tol,
                "{name} impulse, {solver}: max error {err:.3e} ≥ {tol:.0e}"
            );
        }
    }
}

/// `TransferFunction(c2d: "zoh" | "tustin")` at T = 0.01 against `scipy.signal.cont2discrete` (zoh, bilinear):
/// the block's response to a unit step over 400 ticks equals the difference equation of SciPy's num/den in z
/// (which the first 2n + 1 samples already determine) to rounding.
#[test]
fn transfer_function_c2d_matches_cont2discrete() {
    let f = fixture();
    let c = &f["c2d"];
    let (num, den, dt) = (nums(&c["num"]), nums(&c["den"]), c["dt"].as_f64().unwrap());
    for (method, key) in [("zoh", "zoh"), ("tustin", "tustin")] {
        let (nz, dz) = (nums(&c[key]["num"]), nums(&c[key]["den"]));
        assert_eq!(
            nz.len(),
            dz.len(),
            "{key}: num and den padded to the same length"
        );
        let ticks = 400;
        // den₀ y_k = Σ_i num_i u_{k−i} − Σ_{i≥1} den_i y_{k−i}, u = 1 from tick 0.
        let mut want = vec![0.0; ticks + 1];
        for k in 0..=ticks {
            let mut acc = 0.0;
            for (i, ni) in nz.iter().enumerate() {
                if k >= i {
                    acc += ni;
                }
            }
            for i in 1..dz.len() {
                if k >= i {
                    acc -= dz[i] * want[k - i];
                }
            }
            want[k] = acc / dz[0];
        }
        let mut p = plan(
            &format!(
                r#""u": Step(time: 0.0, before: 0.0, after: 1.0), "g": TransferFunction(num: {}, den: {}, c2d: "{method}")"#,
                list(&num),
                list(&den)
            ),
            r#"("u.y", "g.u")"#,
            "Discrete",
            dt,
        );
        let got = trace(&mut p, &["g.y"], ticks);
        let want: Vec<Vec<f64>> = want.into_iter().map(|v| vec![v]).collect();
        // Poles near z = 1 make the response ill-conditioned in the coefficients: its DC value is Σnum / Σden with
        // |Σden| ≈ 2e-6 against Σ|den| ≈ 8, so rounding (ε) in either set of coefficients moves y by up to
        // κ·ε·|y| with κ = Σ|den| / |Σden| ≈ 4e6 (≈ 5e-10 here); allow 10 κ ε max|y|. A coefficient off by 1e-12
        // would move y by ≈ 1e-6.
        let kappa = dz.iter().map(|v| v.abs()).sum::<f64>() / dz.iter().sum::<f64>().abs();
        let ymax = want.iter().map(|v| v[0].abs()).fold(0.0, f64::max);
        let tol = 10.0 * kappa * f64::EPSILON * ymax;
        let err = max_err(&got, &want);
        assert!(
            err < tol,
            "{method}: max |block − SciPy's difference equation| = {err:.3e} ≥ {tol:.1e} (final {:?} vs {:?})",
            got[ticks],
            want[ticks]
        );
    }
}
