//! `AugmentedKalman` (S7.1–S7.2) over a long run and its `disc: "zoh"` option.
//!
//! 1. With the shipped parameters (the defaults; `graphs/parts/dobc.ron` writes `AugmentedKalman()`), 100 000 ticks
//!    with the yaw turning through every angle: the committed covariance stays symmetric (1e-12 relative), has a
//!    Cholesky factor at every tick, and its smallest eigenvalue never falls below the information-form bound
//!    `λ_min(P) ≥ 1 / (1/λ_min(Q) + 1/min r)`, with Q built here from the S7.2 table.
//! 2. `discretise(.., Disc::Zoh)` against the closed form of `e^{AT}` and `∫₀ᵀ e^{As} ds B`: A = [[−D, 0], [I, 0]]
//!    with `D = R Λ Rᵀ` is block-rotated to one 2×2 system per axis, `[[−c, 0], [1, 0]]`, whose exponential is
//!    elementary. Then the block built with `disc: "zoh"` predicts with those matrices, not Euler's.

use ctrlgraph_blocks::estimation::augmented_kalman::{
    kf_step, measurement_noise, phi_matrix, process_noise, AugmentedKalman, AugmentedKalmanParams,
    M16,
};
use ctrlgraph_blocks::quad::model::{self, discretise, gd_matrix, rot, xi_diag, Disc, M8, M84, V4};
use ctrlgraph_core::{Block, FromParams, Inputs, Outputs, ParamMap, Slot, Tick};
use nalgebra::{SMatrix, SVector};

const T: f64 = 0.01;

fn filter(params: &[(&str, &str)]) -> AugmentedKalman {
    let mut pm = ParamMap::default();
    for (k, v) in params {
        pm.set(k, ron::Value::String(v.to_string()));
    }
    AugmentedKalman::new(&AugmentedKalmanParams::from_params(&pm).unwrap(), T).unwrap()
}

/// Inputs x [8], d_dnn [4], u_prev [4], psi [1]; outputs d_hat [4], dd_hat [4], x_hat [8].
const IN: [Slot; 4] = [
    Slot { offset: 0, len: 8 },
    Slot { offset: 8, len: 4 },
    Slot { offset: 12, len: 4 },
    Slot { offset: 16, len: 1 },
];
const OUT: [Slot; 3] = [
    Slot { offset: 0, len: 4 },
    Slot { offset: 4, len: 4 },
    Slot { offset: 8, len: 8 },
];

/// One tick (output then update) on the 17 input values; returns the 16 outputs.
fn tick(b: &mut AugmentedKalman, i: u64, u: &[f64; 17]) -> [f64; 16] {
    let t = Tick {
        index: i,
        t: i as f64 * T,
        dt: T,
    };
    let mut y = [0.0; 16];
    b.output(&t, &Inputs::new(u, &IN), &mut Outputs::new(&mut y, &OUT));
    b.update(&t, &Inputs::new(u, &IN));
    y
}

/// Deterministic values in [-1, 1).
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Measurements of plausible size (cm, cm/s, 0.1 N), the yaw turning at 0.2 rad/s and wrapped to (−π, π].
fn inputs(i: u64, seed: &mut u64) -> [f64; 17] {
    let mut u = [0.0; 17];
    for (k, v) in u.iter_mut().enumerate().take(16) {
        *v = lcg(seed)
            * match k {
                0..=7 => 0.02,
                8..=11 => 0.1,
                _ => 0.3,
            };
    }
    u[16] = model::wrap_angle(0.002 * i as f64);
    u
}

#[test]
fn covariance_stays_symmetric_positive_definite_for_100000_ticks() {
    let mut kf = filter(&[]);
    // S7.2 by hand: Q = diag((σ_a T)² I₄, σ_pos² I₄) ⊕ S_j [[T³/3, T²/2], [T²/2, T]] per axis; R's smallest entry
    // is r_pos² = (0.001 m)².
    let (sigma_a, sigma_pos, s_j) = (0.05, 1e-4, 2.0);
    let mut q = M16::zeros();
    for j in 0..4 {
        q[(j, j)] = (sigma_a * T) * (sigma_a * T);
        q[(4 + j, 4 + j)] = sigma_pos * sigma_pos;
        q[(8 + j, 8 + j)] = s_j * T * T * T / 3.0;
        q[(8 + j, 12 + j)] = s_j * T * T / 2.0;
        q[(12 + j, 8 + j)] = s_j * T * T / 2.0;
        q[(12 + j, 12 + j)] = s_j * T;
    }
    let lq = q.symmetric_eigenvalues().min();
    assert!(lq > 0.0, "Q of S7.2 is positive definite: {lq:e}");
    // Posterior information P⁻¹ = (P⁻)⁻¹ + ΩᵀR⁻¹Ω with P⁻ = ΦPΦᵀ + Q ⪰ Q.
    let floor = 1.0 / (1.0 / lq + 1.0 / (0.001 * 0.001));
    let mut seed = 1;
    let (mut worst_sym, mut min_eig, mut max_eig) = (0.0f64, f64::INFINITY, 0.0f64);
    for i in 0..100_000u64 {
        let y = tick(&mut kf, i, &inputs(i, &mut seed));
        assert!(y.iter().all(|v| v.is_finite()), "tick {i}: {y:?}");
        let p = *kf.covariance();
        let scale = p.abs().max();
        let asym = (p - p.transpose()).abs().max() / scale;
        worst_sym = worst_sym.max(asym);
        assert!(asym <= 1e-12, "tick {i}: |P − Pᵀ|/|P| = {asym:e}");
        assert!(p.cholesky().is_some(), "tick {i}: P has no Cholesky factor");
        // The eigenvalues cost more than the tick: every 97th tick (co-prime with the yaw's period in ticks).
        if i % 97 == 0 || i == 99_999 {
            let e = p.symmetric_eigenvalues();
            min_eig = min_eig.min(e.min());
            max_eig = max_eig.max(e.max());
            assert!(
                e.min() >= 0.999 * floor,
                "tick {i}: λ_min(P) = {:e} below the bound {floor:e}",
                e.min()
            );
        }
    }
    eprintln!("100 000 ticks: max asymmetry {worst_sym:e}, λ(P) in [{min_eig:e}, {max_eig:e}], floor {floor:e}");
}

/// Closed-form ZOH of the S2.1 error model at yaw ψ, period `t`: `(F, G)`.
fn zoh_exact(psi: f64, g: &[f64; 8], t: f64) -> (M8, M84) {
    let r = rot(psi);
    let (mut f11, mut f21, mut g1, mut g2) = (V4::zeros(), V4::zeros(), V4::zeros(), V4::zeros());
    for j in 0..4 {
        let c = g[2 * j + 1];
        // e^{[[−c, 0], [1, 0]] t} = [[e^{−ct}, 0], [(1 − e^{−ct})/c, 1]]; its integral times [1; 0] is
        // [(1 − e^{−ct})/c; (t − (1 − e^{−ct})/c)/c].
        let a = -(-c * t).exp_m1() / c;
        f11[j] = (-c * t).exp();
        f21[j] = a;
        g1[j] = a;
        g2[j] = (t - a) / c;
    }
    let rot_diag = |d: &V4| r * SMatrix::<f64, 4, 4>::from_diagonal(d) * r.transpose();
    let mut f = M8::identity();
    f.fixed_view_mut::<4, 4>(0, 0).copy_from(&rot_diag(&f11));
    f.fixed_view_mut::<4, 4>(4, 0).copy_from(&rot_diag(&f21));
    let mut gm = M84::zeros();
    gm.fixed_view_mut::<4, 4>(0, 0).copy_from(&rot_diag(&g1));
    gm.fixed_view_mut::<4, 4>(4, 0).copy_from(&rot_diag(&g2));
    (f, gm)
}

#[test]
fn zoh_discretisation_matches_the_closed_form() {
    let g = model::GAMMA;
    for &psi in &[0.0, 0.3, -2.0, 3.1] {
        for &t in &[0.01, 0.1, 0.5] {
            let (f, gm) = discretise(psi, &g, t, Disc::Zoh);
            let (fx, gx) = zoh_exact(psi, &g, t);
            let (ef, eg) = ((f - fx).abs().max(), (gm - gx).abs().max());
            assert!(
                ef < 1e-13 && eg < 1e-13,
                "ψ = {psi}, T = {t}: |ΔF| = {ef:e}, |ΔG| = {eg:e}"
            );
            // Euler differs at second order, so the comparison above can tell the two apart.
            let (fe, ge) = discretise(psi, &g, t, Disc::Euler);
            assert!((fe - fx).abs().max() > 1e-5 && (ge - gx).abs().max() > 1e-6);
        }
    }
}

#[test]
fn the_zoh_option_reaches_the_filter() {
    let mut zoh = filter(&[("disc", "zoh")]);
    let mut euler = filter(&[]);
    let mut seed = 7;
    let u0 = inputs(150, &mut seed); // ψ = 0.3 rad: the second tick predicts with Φ(0.3)
    let u1 = inputs(151, &mut seed);
    for b in [&mut zoh, &mut euler] {
        tick(b, 0, &u0);
    }
    let (yz, ye) = (tick(&mut zoh, 1, &u1), tick(&mut euler, 1, &u1));
    // The expected posterior from the closed-form F, G (kf_step itself is checked against an independent filter in
    // tests/arch2.rs): s₀ = [x₀; 0], P₀ = diag(1e-2 I₈, 0.25 I₈).
    let (f, gm) = zoh_exact(u0[16], &model::GAMMA, T);
    let phi = phi_matrix(&f, &gd_matrix(&gm, &xi_diag(0.5, 0.0078)), T);
    let mut s0 = SVector::<f64, 16>::zeros();
    s0.fixed_rows_mut::<8>(0).copy_from_slice(&u0[..8]);
    let p0 = M16::from_diagonal(&SVector::<f64, 16>::from_fn(|k, _| {
        if k < 8 {
            1e-2
        } else {
            0.25
        }
    }));
    let mut z = SVector::<f64, 12>::zeros();
    z.fixed_rows_mut::<8>(0).copy_from_slice(&u1[..8]);
    z[8] = u1[8];
    z[9] = u1[9];
    let (s, _) = kf_step(
        &s0,
        &p0,
        &phi,
        &gm,
        &V4::from_column_slice(&u1[12..16]),
        &z,
        &process_noise(0.05, 1e-4, &[2.0; 4], T),
        &measurement_noise(0.02, 0.001, 0.05),
    );
    // Outputs: d̂_a = s[8..12], d̂_b = s[12..16], x̂ = s[0..8].
    let want: Vec<f64> = s
        .rows(8, 8)
        .iter()
        .chain(s.rows(0, 8).iter())
        .copied()
        .collect();
    let dz = yz
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let de = ye
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dz < 1e-12, "zoh filter vs closed-form prediction: {dz:e}");
    assert!(
        de > 1e-9,
        "the Euler filter must differ from it ({de:e}), or the check above proves nothing"
    );
}
