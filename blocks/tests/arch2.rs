//! Architecture 2 (S7): the augmented Kalman filter, the compensation gain and the compensated closed loop.
//!
//! 1. `AugmentedKalman` against an independent computation written here from S7.1–S7.2 with plain `DMatrix`
//!    formulas (no code shared with the block): five updates on a fixed measurement sequence.
//! 2. The S7.3 identity `K_com = −Ξ` for the RLQR, LQR, PID-equivalent and FL-equivalent linear gains, through
//!    `kcom_dc` and through the `Compensator` block's `kcom: "dc"` option.
//! 3. The S11.0 loop (steps 4–5) on `BebopWorld` with the oracle DNN stand-in of S7.5 (true force + N(0, 0.05²)
//!    from `GaussianNoise`), the `AugmentedKalman` and `Compensator` blocks, for RLQR, LQR, PID (direct) and FL.

use ctrlgraph_blocks::control::compensator::kcom_dc;
use ctrlgraph_blocks::control::laws::{
    dare, fl_law, h_choice, lqr_step, pid_integrate, pid_w, rlqr_limit_gain, rlqr_step, RlqrData,
};
use ctrlgraph_blocks::estimation::augmented_kalman::{AugmentedKalman, AugmentedKalmanParams};
use ctrlgraph_blocks::quad::model::{
    self, applied_u, clip_cmd, discretise, eq4_nu, error_state, gamma_mat, gd_matrix, xi_diag,
    Circle, Disc, M4, M48, M8, V4, V8,
};
use ctrlgraph_blocks::quad::world::{BebopWorld, WindConfig, WorldConfig};
use ctrlgraph_core::{Block, BuildCtx, FromParams, Inputs, Outputs, ParamMap, Shape, Slot, Tick};
use nalgebra::DMatrix;

const T: f64 = 0.01;

// ---------------------------------------------------------------------------------------------------------
// A tiny driver for one block: inputs and outputs laid out consecutively, output then update.

struct Drive {
    b: Box<dyn Block>,
    ins: Vec<Slot>,
    outs: Vec<Slot>,
    ubuf: Vec<f64>,
    ybuf: Vec<f64>,
    index: u64,
}

fn layout(lens: &[usize]) -> (Vec<Slot>, usize) {
    let mut off = 0;
    let s = lens
        .iter()
        .map(|&len| {
            let s = Slot { offset: off, len };
            off += len;
            s
        })
        .collect();
    (s, off)
}

impl Drive {
    /// Builds `kind(params)` as block `id` of a diagram run with `seed` (the id enters the block seed).
    fn build(id: &str, kind: &str, params: &str, seed: u64, in_lens: &[usize]) -> Self {
        let r = ctrlgraph_blocks::registry();
        let p = ctrlgraph_core::registry::parse_param_text(params).unwrap();
        let ctx = BuildCtx {
            block_id: id.to_string(),
            seed,
            ..BuildCtx::for_tests(T)
        };
        let b = match r.get(kind).unwrap().build(&p, &ctx) {
            Ok(b) => b,
            Err(e) => panic!("{kind}({params}): {e:?}"),
        };
        Self::new(b, in_lens)
    }

    fn new(mut b: Box<dyn Block>, in_lens: &[usize]) -> Self {
        let shapes: Vec<Shape> = in_lens.iter().map(|&n| Shape::vector(n)).collect();
        b.infer(&shapes).unwrap();
        let out_lens: Vec<usize> = b
            .spec()
            .outputs
            .iter()
            .map(|o| match o.shape {
                ctrlgraph_core::PortShape::Fixed(s) => s.len(),
                _ => panic!("inferred output"),
            })
            .collect();
        let (ins, ni) = layout(in_lens);
        let (outs, no) = layout(&out_lens);
        Drive {
            b,
            ins,
            outs,
            ubuf: vec![0.0; ni],
            ybuf: vec![0.0; no],
            index: 0,
        }
    }

    fn tick(&self) -> Tick {
        Tick {
            index: self.index,
            t: self.index as f64 * T,
            dt: T,
        }
    }

    /// Sets the inputs and runs `output`; returns output `k` with [`Drive::y`].
    fn output(&mut self, inputs: &[&[f64]]) {
        for (s, v) in self.ins.iter().zip(inputs) {
            self.ubuf[s.offset..s.offset + s.len].copy_from_slice(v);
        }
        let tick = self.tick();
        self.b.output(
            &tick,
            &Inputs::new(&self.ubuf, &self.ins),
            &mut Outputs::new(&mut self.ybuf, &self.outs),
        );
    }

    fn y(&self, k: usize) -> &[f64] {
        let s = self.outs[k];
        &self.ybuf[s.offset..s.offset + s.len]
    }

    fn update(&mut self) {
        let tick = self.tick();
        self.b.update(&tick, &Inputs::new(&self.ubuf, &self.ins));
        self.index += 1;
    }
}

/// Catalog rules of `tests/catalog.rs` for the new kinds: documented, defaults everywhere (but `sigma`), ports fixed
/// (once inferred) and unit-tagged where the block knows the unit.
#[test]
fn new_kinds_are_registered_and_documented() {
    let r = ctrlgraph_blocks::registry();
    for (name, family) in [
        ("AugmentedKalman", "estimation"),
        ("Compensator", "control"),
        ("GaussianNoise", "generic"),
    ] {
        let k = r
            .get(name)
            .unwrap_or_else(|| panic!("{name} not registered"));
        assert_eq!(k.family, family);
        assert!(!k.doc.is_empty());
        for p in (k.params)() {
            assert!(!p.doc.is_empty(), "{name}.{} undocumented", p.name);
            assert!(
                p.default.is_some() || p.name == "sigma",
                "{name}.{} has no default",
                p.name
            );
        }
        let spec = k.example_spec().unwrap();
        for p in spec.inputs.iter().chain(&spec.outputs) {
            assert!(!p.doc.is_empty(), "{name}.{} undocumented", p.name);
            if family != "generic" {
                assert!(
                    matches!(p.shape, ctrlgraph_core::PortShape::Fixed(_)),
                    "{name}.{}",
                    p.name
                );
                assert!(p.unit.is_some(), "{name}.{} untagged", p.name);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// 1. Independent KF (S7.1–S7.2), dense matrices, written from the spec.

const G: [f64; 8] = [
    4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980,
];

/// F = I + T A(ψ), A = [[−D, 0], [I, 0]], D = R diag(γ2, γ4, γ6, γ8) Rᵀ; G = T [I; 0]; G_d = G Ξ (S2.1, S2.3).
fn ref_model(psi: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (s, c) = psi.sin_cos();
    let r = DMatrix::from_row_slice(
        4,
        4,
        &[c, -s, 0., 0., s, c, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.],
    );
    let lam = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![G[1], G[3], G[5], G[7]]));
    let d = &r * lam * r.transpose();
    let mut a = DMatrix::zeros(8, 8);
    for i in 0..4 {
        for j in 0..4 {
            a[(i, j)] = -d[(i, j)];
        }
        a[(4 + i, i)] = 1.0;
    }
    let f = DMatrix::identity(8, 8) + a * T;
    let mut g = DMatrix::zeros(8, 4);
    let mut gd = DMatrix::zeros(8, 4);
    let xi = [1.0 / 0.5, 1.0 / 0.5, 1.0 / 0.5, 1.0 / 0.0078];
    for i in 0..4 {
        g[(i, i)] = T;
        gd[(i, i)] = T * xi[i];
    }
    (f, g, gd)
}

/// Φ and B_a of S7.1.
fn ref_phi(psi: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (f, g, gd) = ref_model(psi);
    let mut phi = DMatrix::identity(16, 16);
    phi.view_mut((0, 0), (8, 8)).copy_from(&f);
    phi.view_mut((0, 8), (8, 4)).copy_from(&gd);
    for j in 0..4 {
        phi[(8 + j, 12 + j)] = T;
    }
    let mut ba = DMatrix::zeros(16, 4);
    ba.view_mut((0, 0), (8, 4)).copy_from(&g);
    (phi, ba)
}

/// Q_kf, R_kf, P₀ of S7.2.
fn ref_noise() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let mut q = DMatrix::zeros(16, 16);
    let sj = 2.0;
    for j in 0..4 {
        q[(j, j)] = (0.05 * T) * (0.05 * T);
        q[(4 + j, 4 + j)] = 1e-8;
        q[(8 + j, 8 + j)] = sj * T * T * T / 3.0;
        q[(8 + j, 12 + j)] = sj * T * T / 2.0;
        q[(12 + j, 8 + j)] = sj * T * T / 2.0;
        q[(12 + j, 12 + j)] = sj * T;
    }
    let mut r = DMatrix::zeros(12, 12);
    let mut p0 = DMatrix::zeros(16, 16);
    for j in 0..4 {
        r[(j, j)] = 0.02 * 0.02;
        r[(4 + j, 4 + j)] = 0.001 * 0.001;
        r[(8 + j, 8 + j)] = 0.05 * 0.05;
    }
    for k in 0..16 {
        p0[(k, k)] = if k < 8 { 1e-2 } else { 0.25 };
    }
    (q, r, p0)
}

/// The fixed measurement sequence: (x_i, d̂_DNN,i (with non-zero z, ψ entries the filter must ignore), u_eq,i−1, ψ_i).
fn sequence(i: usize) -> ([f64; 8], [f64; 4], [f64; 4], f64) {
    let fi = i as f64;
    let x = std::array::from_fn(|k| 0.05 * (1.3 * fi + k as f64).sin() + 0.01 * k as f64);
    let d = [0.1 + 0.02 * fi, -0.05 * fi, 0.3, -0.2];
    let u = std::array::from_fn(|k| 0.2 * (0.7 * fi - k as f64).cos());
    (x, d, u, 0.25 + 0.15 * fi)
}

/// Runs the independent filter over ticks 0..=n: tick 0 initialises; tick i ≥ 1 predicts with Φ(ψ_{i−1}) (or ψ_i
/// when `wrong_yaw`, to show the test can tell) and u_eq,i−1, then does the Joseph update with z_i.
fn ref_filter(n: usize, wrong_yaw: bool) -> (Vec<DMatrix<f64>>, DMatrix<f64>) {
    let (q, r, p0) = ref_noise();
    let mut omega = DMatrix::zeros(12, 16);
    for k in 0..12 {
        omega[(k, k)] = 1.0;
    }
    let mut s = DMatrix::zeros(16, 1);
    let mut p = p0.clone();
    let mut out = Vec::new();
    for i in 0..=n {
        let (x, d, u, psi) = sequence(i);
        let mut z = DMatrix::zeros(12, 1);
        for k in 0..8 {
            z[k] = x[k];
        }
        z[8] = d[0];
        z[9] = d[1];
        if i == 0 {
            for k in 0..8 {
                s[k] = x[k];
            }
            p = p0.clone();
        } else {
            let psi_prev = if wrong_yaw { psi } else { sequence(i - 1).3 };
            let (phi, ba) = ref_phi(psi_prev);
            let um = DMatrix::from_column_slice(4, 1, &u);
            let sp = &phi * &s + ba * um;
            let pp = &phi * &p * phi.transpose() + &q;
            let sinn = &omega * &pp * omega.transpose() + &r;
            let k = &pp * omega.transpose() * sinn.try_inverse().unwrap();
            s = &sp + &k * (&z - &omega * &sp);
            let ikh = DMatrix::identity(16, 16) - &k * &omega;
            p = &ikh * &pp * ikh.transpose() + &k * &r * k.transpose();
        }
        out.push(s.clone());
    }
    (out, p)
}

#[test]
fn kalman_five_updates_match_independent_computation() {
    let kf = AugmentedKalman::new(
        &AugmentedKalmanParams::from_params(&ParamMap::default()).unwrap(),
        T,
    )
    .unwrap();
    let mut drive = Drive::new(Box::new(kf.clone()), &[8, 4, 4, 1]);
    let (want, p_want) = ref_filter(5, false);
    let (wrong, _) = ref_filter(5, true);
    let mut worst = 0.0f64;
    let mut sep = 0.0f64;
    let mut kf_direct = kf;
    for (i, w) in want.iter().enumerate() {
        let (x, d, u, psi) = sequence(i);
        drive.output(&[&x, &d, &u, &[psi]]);
        let mut s = [0.0; 16];
        s[..8].copy_from_slice(drive.y(2));
        s[8..12].copy_from_slice(drive.y(0));
        s[12..].copy_from_slice(drive.y(1));
        for k in 0..16 {
            worst = worst.max((s[k] - w[k]).abs());
            sep = sep.max((wrong[i][k] - w[k]).abs());
        }
        drive.update();
        // the same block used directly, to read its committed covariance at the end
        let buf: Vec<f64> = x.iter().chain(&d).chain(&u).copied().chain([psi]).collect();
        let (ins, _) = layout(&[8, 4, 4, 1]);
        let (outs, _) = layout(&[4, 4, 8]);
        let mut y = [0.0; 16];
        let tick = Tick {
            index: i as u64,
            t: i as f64 * T,
            dt: T,
        };
        kf_direct.output(
            &tick,
            &Inputs::new(&buf, &ins),
            &mut Outputs::new(&mut y, &outs),
        );
        kf_direct.update(&tick, &Inputs::new(&buf, &ins));
    }
    let p = kf_direct.covariance();
    let p_err = (0..16)
        .flat_map(|i| (0..16).map(move |j| (i, j)))
        .map(|(i, j)| (p[(i, j)] - p_want[(i, j)]).abs())
        .fold(0.0, f64::max)
        / p_want.abs().max();
    println!("max |s − s_ref| = {worst:e}, rel |P − P_ref| = {p_err:e}, Φ_i-instead-of-Φ_(i−1) shifts s by {sep:e}");
    assert!(worst < 1e-12, "{worst}");
    assert!(p_err < 1e-12, "{p_err}");
    // the sequence is sensitive to the timing of Φ (S11.0 step 4): a filter using Φ_i would fail the 1e-12 check
    assert!(sep > 1e-9, "{sep}");
}

// ---------------------------------------------------------------------------------------------------------
// 2. S7.3: K_com = −Ξ for every controller's linear gain.

#[test]
fn kcom_is_minus_xi_for_every_gain() {
    let g = model::GAMMA;
    let (f, gm) = discretise(0.0, &g, T, Disc::Euler);
    let xi = xi_diag(model::MASS, model::IZ);
    let gd = gd_matrix(&gm, &xi);
    let minus_xi = -M4::from_diagonal(&xi);
    let ef = M48::from_fn(|i, j| model::EF_ROWS[i][j]);
    let eg = M4::from_diagonal(&V4::from(model::EG_DIAG));
    let q_w = M8::from_diagonal(&V8::from(model::Q_DIAG));
    let r_w = M4::from_diagonal(&V4::from(model::R_DIAG));
    let k_rlqr = rlqr_limit_gain(&ef, &eg);
    let (k_lqr, _, _) = dare(&f, &gm, &q_w, &r_w, 1e-15, 100_000);
    let pd = |kp: [f64; 4], kd: [f64; 4]| {
        let mut k = M48::zeros();
        for j in 0..4 {
            k[(j, j)] = -kd[j];
            k[(j, j + 4)] = -kp[j];
        }
        k
    };
    // PID direct: ν = −(K_p q̃ + K_d q̃̇) ⇒ u = Γ(0)ν, integral ignored; FL: u = −K_p q̃ − K_d q̃̇.
    let k_pid = gamma_mat(0.0, &g) * pd(model::PID_KP, model::PID_KD);
    let k_fl = pd(model::FL_KP, model::FL_KD);
    let scale = minus_xi.abs().max();
    let r = ctrlgraph_blocks::registry();
    for (name, k) in [
        ("RLQR K_inf", k_rlqr),
        ("LQR DARE", k_lqr),
        ("PID equiv.", k_pid),
        ("FL equiv.", k_fl),
    ] {
        let kc = kcom_dc(&f, &gm, &gd, &k).unwrap();
        let err = (kc - minus_xi).abs().max() / scale;
        // The printed form of eq 21 with (F, G) in place of (A, B) — for u = Kx: −[C(F+GK)⁻¹G]⁻¹C(F+GK)⁻¹G_d.
        let mp = (f + gm * k).try_inverse().unwrap();
        let cmg: M4 = (mp * gm).fixed_rows::<4>(4).into_owned();
        let cmgd: M4 = (mp * gd).fixed_rows::<4>(4).into_owned();
        let printed = -(cmg.try_inverse().unwrap() * cmgd);
        let err_p = (printed - minus_xi).abs().max() / scale;
        // and through the block's build-time option
        let rows: Vec<String> = (0..4)
            .map(|i| {
                format!(
                    "[{}]",
                    (0..8)
                        .map(|j| format!("{:e}", k[(i, j)]))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
            .collect();
        let text = format!(
            "kcom: \"dc\", alpha: 1.0, rho: 0.0, k: [{}]",
            rows.join(", ")
        );
        let b = r
            .get("Compensator")
            .unwrap()
            .build(
                &ctrlgraph_core::registry::parse_param_text(&text).unwrap(),
                &BuildCtx::for_tests(T),
            )
            .ok()
            .unwrap();
        let mut d = Drive::new(b, &[4, 4]);
        d.output(&[&[1.0, 2.0, 3.0, 4.0], &[0.0; 4]]);
        let want = minus_xi * V4::new(1.0, 2.0, 3.0, 4.0);
        let err_b = (0..4)
            .map(|j| (d.y(0)[j] - want[j]).abs())
            .fold(0.0, f64::max)
            / want.abs().max();
        println!("{name}: DC form {err:.1e}, printed form {err_p:.1e}, block {err_b:.1e}");
        assert!(
            err < 1e-12 && err_p < 1e-12 && err_b < 1e-12,
            "{name}: {err} {err_p} {err_b}"
        );
    }
}

// ---------------------------------------------------------------------------------------------------------
// 3. Closed loop, S11.0 with steps 4–5 of Architecture 2.

#[derive(Clone, Copy, Debug, PartialEq)]
enum Ctrl {
    Rlqr,
    Lqr,
    PidDirect,
    Fl,
}

impl Ctrl {
    /// (α, ϱ, units) of the S7.4 table.
    fn comp(self) -> (f64, f64, &'static str) {
        match self {
            Ctrl::Rlqr => (0.25, 0.01, "accel"),
            Ctrl::Lqr => (0.4, 0.001, "accel"),
            Ctrl::PidDirect => (0.06, 0.00025, "cmd"),
            Ctrl::Fl => (0.05, 0.001, "accel"),
        }
    }
}

/// Per-tick ℓ1 errors plus diagnostics of one run.
struct Run {
    errs: Vec<f64>,
    /// Σ|u_dist|₁ and Σ|u_ctrl|₁ (feedback part, in the units in which they are summed; S9 share metric).
    dist_sum: f64,
    ctrl_sum: f64,
    /// |d̂_a − d| over x, y: sum and count over the run, max over t ≥ 3 s (after the filter's start-up).
    kf_err: (f64, usize, f64),
    max_nu: f64,
}

fn ticks() -> usize {
    (4.0 * std::f64::consts::PI / model::CIRCLE_OMEGA / T).round() as usize
}

fn run(ctrl: Ctrl, arch2: bool, wind: &WindConfig, seed: u64) -> Run {
    let g = model::GAMMA;
    let circle = Circle::default();
    let q_w = M8::from_diagonal(&V8::from(model::Q_DIAG));
    let r_w = M4::from_diagonal(&V4::from(model::R_DIAG));
    let (hht, hn) = h_choice("velocity").unwrap();
    let rl = RlqrData::new(
        q_w,
        r_w,
        M48::from_fn(|i, j| model::EF_ROWS[i][j]),
        M4::from_diagonal(&V4::from(model::EG_DIAG)),
        hht,
        hn,
        model::MU,
        model::ALPHA_LAMBDA,
    );
    let (kp_pid, ki_pid, kd_pid) = (
        V4::from(model::PID_KP),
        V4::from(model::PID_KI),
        V4::from(model::PID_KD),
    );
    let (kp_fl, kd_fl) = (V4::from(model::FL_KP), V4::from(model::FL_KD));
    let cfg = WorldConfig {
        wind: wind.clone(),
        ..WorldConfig::default()
    };
    let mut w = BebopWorld::new(&cfg, T, seed);
    let (alpha, rho, units) = ctrl.comp();
    // Block ids as in a diagram (`"dnn": GaussianNoise(…)`, …): the id enters the noise seed, so `ctrlgraph run` of an
    // Arch-2 diagram with these ids reproduces this loop's numbers (checked: 1e-14 on the per-run MAE).
    let mut dnn = Drive::build("dnn", "GaussianNoise", "sigma: 0.05", seed, &[4]);
    let mut kf = Drive::build("kf", "AugmentedKalman", "", seed, &[8, 4, 4, 1]);
    let mut comp = Drive::build(
        "comp",
        "Compensator",
        &format!("alpha: {alpha}, rho: {rho}, units: \"{units}\""),
        seed,
        &[4, 4],
    );
    let mut p = M8::identity();
    let mut integral = V4::zeros();
    let mut u_eq_prev = V4::zeros(); // the UnitDelay's initial output
    let n = ticks();
    let mut out = Run {
        errs: Vec::with_capacity(n),
        dist_sum: 0.0,
        ctrl_sum: 0.0,
        kf_err: (0.0, 0, 0.0),
        max_nu: 0.0,
    };
    for i in 0..n {
        // 1.–2.
        let (qd, dqd, ddqd) = circle.eval(i as f64 * T);
        let (q, dq) = (V4::from(w.pose()), V4::from(w.vel()));
        let x = error_state(&q, &dq, &qd, &dqd);
        let psi = q[3];
        let (f, gm) = discretise(psi, &g, T, Disc::Euler);
        // 4. KF with z_i, Φ_{i−1}, u_eq,i−1 (the block stores ψ_{i−1}); u_dist
        let mut u_dist = V4::zeros();
        if arch2 {
            let d_true = w.force();
            dnn.output(&[&d_true]);
            let d_dnn: [f64; 4] = dnn.y(0).try_into().unwrap();
            kf.output(&[x.as_slice(), &d_dnn, u_eq_prev.as_slice(), &[psi]]);
            for (j, dj) in d_true.iter().enumerate().take(2) {
                let e = (kf.y(0)[j] - dj).abs();
                let late = i as f64 * T >= 3.0 - 1e-9;
                out.kf_err = (
                    out.kf_err.0 + e,
                    out.kf_err.1 + 1,
                    if late {
                        out.kf_err.2.max(e)
                    } else {
                        out.kf_err.2
                    },
                );
            }
            let (da, db) = (kf.y(0).to_vec(), kf.y(1).to_vec());
            comp.output(&[&da, &db]);
            u_dist = model::v4(comp.y(0));
        }
        // 3. + 5. controller and insertion point (S7.4)
        let (nu, u_ctrl) = match ctrl {
            Ctrl::Rlqr | Ctrl::Lqr => {
                let k = if ctrl == Ctrl::Rlqr {
                    let (_, k, pn) = rlqr_step(&p, &f, &gm, &rl);
                    p = pn;
                    k
                } else {
                    let (k, pn) = lqr_step(&p, &f, &gm, &q_w, &r_w);
                    p = pn;
                    k
                };
                let u = k * x;
                (eq4_nu(&(u + u_dist), &ddqd, &dqd, psi, &g), u)
            }
            Ctrl::PidDirect => {
                integral = pid_integrate(&integral, &x, T);
                let wv = pid_w(&x, &integral, &kp_pid, &ki_pid, &kd_pid);
                (wv + u_dist, wv)
            }
            Ctrl::Fl => {
                let (nu, v) = fl_law(&q, &dq, &qd, &dqd, &ddqd, &kp_fl, &kd_fl, &u_dist, &g);
                (nu, v - ddqd - u_dist)
            }
        };
        let nu = clip_cmd(&nu);
        let u_eq = applied_u(&nu, &ddqd, &dqd, psi, &g);
        out.max_nu = out.max_nu.max(nu.abs().max());
        out.dist_sum += u_dist.abs().sum();
        out.ctrl_sum += u_ctrl.abs().sum();
        // 6. log (true pose, analytic reference)
        let tp = w.true_pose();
        out.errs.push((0..3).map(|j| (tp[j] - qd[j]).abs()).sum());
        if arch2 {
            dnn.update();
            kf.update();
            comp.update();
        }
        u_eq_prev = u_eq;
        // 7.
        w.step(&nu.into());
    }
    out
}

struct Row {
    mae: f64,
    peak: f64,
    share: f64,
    kf_mean: f64,
    kf_max: f64,
}

/// J runs (seeds 0..J), E(i) averaged over runs, MAE over all ticks, peak over t ≥ 3 s (S9).
fn metrics(ctrl: Ctrl, arch2: bool, wind: &WindConfig, seeds: u64) -> Row {
    let n = ticks();
    let mut e = vec![0.0; n];
    let (mut ds, mut cs, mut ks, mut kn, mut km) = (0.0, 0.0, 0.0, 0usize, 0.0f64);
    for seed in 0..seeds {
        let r = run(ctrl, arch2, wind, seed);
        assert!(r.max_nu < 1.0, "saturation");
        for (a, b) in e.iter_mut().zip(&r.errs) {
            *a += b / seeds as f64;
        }
        ds += r.dist_sum;
        cs += r.ctrl_sum;
        ks += r.kf_err.0;
        kn += r.kf_err.1;
        km = km.max(r.kf_err.2);
    }
    let mae = e.iter().sum::<f64>() / n as f64;
    let peak = e
        .iter()
        .enumerate()
        .filter(|(i, _)| *i as f64 * T >= 3.0 - 1e-9)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    Row {
        mae,
        peak,
        share: if ds + cs > 0.0 { ds / (ds + cs) } else { 0.0 },
        kf_mean: if kn > 0 { ks / kn as f64 } else { 0.0 },
        kf_max: km,
    }
}

fn table(wind: &WindConfig, seeds: u64, label: &str) -> Vec<(Ctrl, Row, Row)> {
    let mut rows = Vec::new();
    let mut report = format!(
        "{label} ({seeds} runs)\ncontroller | standalone MAE / peak | Arch 2 MAE / peak | I % | u_dist share | |d̂_a − d| mean / max (t ≥ 3 s)\n"
    );
    for c in [Ctrl::Rlqr, Ctrl::Lqr, Ctrl::PidDirect, Ctrl::Fl] {
        let base = metrics(c, false, wind, seeds);
        let a2 = metrics(c, true, wind, seeds);
        let imp = (1.0 - a2.mae / base.mae) * 100.0;
        report.push_str(&format!(
            "{c:?} | {:.6} / {:.6} | {:.6} / {:.6} | {imp:.2} | {:.0} % | {:.4} / {:.4} N\n",
            base.mae,
            base.peak,
            a2.mae,
            a2.peak,
            a2.share * 100.0,
            a2.kf_mean,
            a2.kf_max
        ));
        rows.push((c, base, a2));
    }
    println!("{report}");
    rows
}

/// `gusts` scenario (S10 gusts, σ_w = 0; oracle noise seeded 0..4): the standalone loop on `BebopWorld` reproduces
/// the S11 deterministic values, and Architecture 2 improves the MAE of every controller (I % > 0).
#[test]
fn arch2_improves_every_controller_on_gusts() {
    let wind = WindConfig {
        sigma_w: 0.0,
        ..WindConfig::default()
    };
    let spec = [
        (Ctrl::Rlqr, 0.050735, 0.114103),
        (Ctrl::Lqr, 0.050901, 0.087508),
        (Ctrl::PidDirect, 0.100421, 0.164786),
        (Ctrl::Fl, 0.071065, 0.184913),
    ];
    for (c, base, a2) in table(&wind, 5, "gusts (sigma_w = 0)") {
        let (_, mae, peak) = spec.iter().find(|s| s.0 == c).unwrap();
        assert!(
            (base.mae - mae).abs() < 5e-7 && (base.peak - peak).abs() < 5e-7,
            "{c:?} baseline"
        );
        assert!(
            a2.mae < base.mae,
            "{c:?}: Arch 2 MAE {} ≥ standalone {}",
            a2.mae,
            base.mae
        );
        assert_filter_error(c, &a2);
    }
}

/// The filtered force of the oracle stand-in (docs/model.md S7.2 and S11.3: "|d̂_a − d| mean 0.016 N", printed to
/// 3 decimals). The documented max, 0.073 N, came from numpy's turbulence, which this stream does not reproduce
/// (S10; 0.085 N here), so the max is bounded instead: below 2σ = 0.1 N of the raw oracle N(0, 0.05²), whose own
/// largest error over these ~10⁴ samples per run is about 4σ.
fn assert_filter_error(c: Ctrl, a2: &Row) {
    assert!(
        (a2.kf_mean - 0.016).abs() <= 0.0005,
        "{c:?}: mean |d̂_a − d| = {:.5} N, documented 0.016 N",
        a2.kf_mean
    );
    assert!(
        a2.kf_max < 0.1,
        "{c:?}: max |d̂_a − d| = {:.4} N (t ≥ 3 s)",
        a2.kf_max
    );
}

/// docs/architectures.md, table "`gusts_turbulence` (5 runs)", columns "standalone" and "Arch 2, oracle": MAE / peak
/// (m, 4 decimals), I% (1 decimal), control share (%, whole). This loop is the diagrams' (same block ids, hence the
/// same noise streams; see `run`). FL's share is the one of docs/model.md S11.3, 5 %: this loop counts the feedback
/// part v − q̈ᵈ − u_dist, the diagram's metric counts q̈ᵈ as the controller's too (3 % there).
const PUBLISHED: [(Ctrl, [f64; 2], [f64; 4]); 4] = [
    (Ctrl::Rlqr, [0.0613, 0.1223], [0.0513, 0.0920, 16.3, 31.0]),
    (Ctrl::Lqr, [0.0570, 0.0904], [0.0476, 0.0895, 16.5, 42.0]),
    (
        Ctrl::PidDirect,
        [0.1015, 0.1710],
        [0.0957, 0.1382, 5.7, 10.0],
    ),
    (Ctrl::Fl, [0.0851, 0.2010], [0.0820, 0.1910, 3.6, 5.0]),
];

/// The S11 default scenario (gusts + turbulence σ_w = 0.015 N, seeds 0..4): the published MAE, peak, I% and share
/// of every controller with the oracle, and the filter's error.
#[test]
fn arch2_gusts_and_turbulence_give_the_published_numbers() {
    // A value printed with `d` decimals must round to the printed digits.
    let near =
        |got: f64, printed: f64, d: i32| (got - printed).abs() <= 0.5 * 10f64.powi(-d) + 1e-12;
    for (c, base, a2) in table(&WindConfig::default(), 5, "gusts + turbulence") {
        let (_, b, o) = PUBLISHED.iter().find(|p| p.0 == c).unwrap();
        let imp = (1.0 - a2.mae / base.mae) * 100.0;
        assert!(
            near(base.mae, b[0], 4) && near(base.peak, b[1], 4),
            "{c:?} standalone: {:.6} / {:.6}, published {b:?}",
            base.mae,
            base.peak
        );
        assert!(
            near(a2.mae, o[0], 4)
                && near(a2.peak, o[1], 4)
                && near(imp, o[2], 1)
                && near(a2.share * 100.0, o[3], 0),
            "{c:?} oracle: {:.6} / {:.6}, I% {imp:.3}, share {:.2} %; published {o:?}",
            a2.mae,
            a2.peak,
            a2.share * 100.0
        );
        assert_filter_error(c, &a2);
    }
}
