//! Control-law math of the spec, shared by the control blocks and usable from hand-written loops and benchmarks:
//! PID (S5), feedback linearisation (S6), the recursive LQR Riccati step (S4), its DARE limit, and the robust RLQR
//! step in closed form (S3.3) and in the μ → ∞ limit (S3.5).
//!
//! All functions work on nalgebra fixed-size (stack) matrices and never allocate. Gain sign: `u = K x` (S0.1).

use crate::quad::model::{gamma_inv_of_sum, wrap_angle, M4, M48, M8, M84, V4, V8};
use nalgebra::SMatrix;

/// 12×8 stacked matrices `[F; E_F]`, `[I; 0]` of S3.2.
type M128 = SMatrix<f64, 12, 8>;
/// 12×4 stacked `[G; E_G]` of S3.2.
type M124 = SMatrix<f64, 12, 4>;

/// Inverse of a symmetric positive-definite matrix by Cholesky, falling back to LU; a singular input (never the
/// case for a Riccati `P ⪰ Q ≻ 0`) yields zeros rather than a panic on the hot path.
#[inline]
fn spd_inverse<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    match m.cholesky() {
        Some(c) => c.inverse(),
        None => m.try_inverse().unwrap_or_else(SMatrix::zeros),
    }
}

#[inline]
fn symmetrise(p: &M8) -> M8 {
    (p + p.transpose()) * 0.5
}

/// PID integrator step `I_i = I_{i−1} + T q̃_i` (S5; S11.0 step 3: the integral includes the current error).
#[inline]
pub fn pid_integrate(integral: &V4, x: &V8, t: f64) -> V4 {
    integral + x.fixed_rows::<4>(4) * t
}

/// PID law `w = −(K_p q̃ + K_d q̃̇ + K_i I)` (S5; the minus sign makes it negative feedback for q̃ = q − qᵈ).
/// `integral` must already include this tick's error ([`pid_integrate`]).
#[inline]
pub fn pid_w(x: &V8, integral: &V4, kp: &V4, ki: &V4, kd: &V4) -> V4 {
    -(kp.component_mul(&x.fixed_rows::<4>(4))
        + kd.component_mul(&x.fixed_rows::<4>(0))
        + ki.component_mul(integral))
}

/// Feedback linearisation, eq 18 with the damping sign of S1 (S6):
/// `v = q̈ᵈ − K_p q̃ − K_d q̃̇ + v_extra`, `ν = Γ(ψ)⁻¹ (v + D(ψ) q̇)`, ψ = q₄. Returns `(ν, v)`.
/// The yaw error is wrapped (S0.1). `v_extra` is the Architecture 2 compensation (S7.4, inside eq 18).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn fl_law(
    q: &V4,
    dq: &V4,
    qd: &V4,
    dqd: &V4,
    ddqd: &V4,
    kp: &V4,
    kd: &V4,
    v_extra: &V4,
    g: &[f64; 8],
) -> (V4, V4) {
    let mut e = q - qd;
    e[3] = wrap_angle(e[3]);
    let de = dq - dqd;
    let v = ddqd - kp.component_mul(&e) - kd.component_mul(&de) + v_extra;
    let nu = gamma_inv_of_sum(q[3], g, &v, dq);
    (nu, v)
}

/// One step of the recursive LQR (S4): from the stored `P` (playing `P_{i+1}`) and `F_i`,
/// `K_i = −(R + GᵀPG)⁻¹ GᵀPF_i`, `P_i = Q + F_iᵀPF_i + F_iᵀPGK_i`, symmetrised. Returns `(K_i, P_i)`.
#[inline]
pub fn lqr_step(p: &M8, f: &M8, g: &M84, q: &M8, r: &M4) -> (M48, M8) {
    let pg = p * g;
    let gtp = pg.transpose();
    let s = r + gtp * g;
    let rhs = gtp * f;
    let k = match s.cholesky() {
        Some(c) => -c.solve(&rhs),
        None => -(spd_inverse(&s) * rhs),
    };
    let pf = p * f;
    let pn = q + f.transpose() * pf + f.transpose() * pg * k;
    (k, symmetrise(&pn))
}

/// Stationary solution of the discrete algebraic Riccati equation for fixed `(F, G)` by iterating [`lqr_step`]
/// from `P = I` until the relative change of P is below `tol` (or `max_iter` steps). Returns `(K, P, steps)`.
pub fn dare(f: &M8, g: &M84, q: &M8, r: &M4, tol: f64, max_iter: usize) -> (M48, M8, usize) {
    let mut p = M8::identity();
    let mut k = M48::zeros();
    for it in 0..max_iter {
        let (kn, pn) = lqr_step(&p, f, g, q, r);
        let change = (pn - p).abs().max() / pn.abs().max().max(1e-300);
        p = pn;
        k = kn;
        if change < tol {
            return (k, p, it + 1);
        }
    }
    (k, p, max_iter)
}

/// The data of the robust regulator that does not change from tick to tick (S3.1, S3.4, S3.8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RlqrData {
    /// State weight Q (8×8).
    pub q: M8,
    /// Input weight inverse R⁻¹ (4×4).
    pub r_inv: M4,
    /// Input weight R (4×4).
    pub r: M4,
    /// Uncertainty matrix E_F (l×n = 4×8).
    pub ef: M48,
    /// Uncertainty matrix E_G (l×m = 4×4).
    pub eg: M4,
    /// `H Hᵀ` (8×8; only this product enters Σ).
    pub hht: M8,
    /// μ⁻¹ (0 for the limit μ = ∞, which gives Σ = 0).
    pub mu_inv: f64,
    /// λ̂⁻¹ with λ̂ = (1 + α)‖μ HᵀH‖₂ (S3.4); 0 in the limit.
    pub lambda_inv: f64,
}

impl RlqrData {
    /// The same data with other weights (Q ⪰ 0 and R ≻ 0 diagonal, checked by the caller).
    pub fn with_weights(mut self, q: M8, r: M4) -> Self {
        self.q = q;
        self.r_inv = spd_inverse(&r);
        self.r = r;
        self
    }

    /// Builds the data; `h_norm` is ‖HᵀH‖₂ (= largest eigenvalue of HHᵀ), `mu` may be `f64::INFINITY`.
    /// With H = 0 (`h_norm = 0`) λ̂ would be 0: the l extra rows are then dropped by giving them a zero Σ block
    /// and a zero `E` (as `Recursive_LQR_c.m`, S3.6) — the caller should pass `E_F = E_G = 0` in that case.
    #[allow(clippy::too_many_arguments)]
    pub fn new(q: M8, r: M4, ef: M48, eg: M4, hht: M8, h_norm: f64, mu: f64, alpha: f64) -> Self {
        let lambda = (1.0 + alpha) * mu * h_norm;
        let lambda_inv = if lambda > 0.0 && lambda.is_finite() {
            1.0 / lambda
        } else {
            0.0
        };
        RlqrData {
            q,
            r_inv: spd_inverse(&r),
            r,
            ef,
            eg,
            hht,
            mu_inv: if mu.is_finite() { 1.0 / mu } else { 0.0 },
            lambda_inv,
        }
    }
}

/// One RLQR step in the closed form of S3.3, from the stored `P` (playing `P_{i+1}`):
/// `M = Σ + 𝓘P⁻¹𝓘ᵀ + 𝓖R⁻¹𝓖ᵀ`, `L = P⁻¹𝓘ᵀM⁻¹𝓕`, `K = −R⁻¹𝓖ᵀM⁻¹𝓕`, `P_i = Q + 𝓕ᵀM⁻¹𝓕` (symmetrised).
/// Never forms Σ⁻¹, so it is valid for μ = ∞ (Σ = 0) under the rank condition of S3.5. Returns `(L, K, P_i)`.
#[inline]
pub fn rlqr_step(p: &M8, f: &M8, g: &M84, d: &RlqrData) -> (M8, M48, M8) {
    let p_inv = spd_inverse(p);
    let mut cf = M128::zeros();
    cf.fixed_view_mut::<8, 8>(0, 0).copy_from(f);
    cf.fixed_view_mut::<4, 8>(8, 0).copy_from(&d.ef);
    let mut cg = M124::zeros();
    cg.fixed_view_mut::<8, 4>(0, 0).copy_from(g);
    cg.fixed_view_mut::<4, 4>(8, 0).copy_from(&d.eg);
    let mut m = cg * d.r_inv * cg.transpose();
    // Σ (S3.2) and 𝓘P⁻¹𝓘ᵀ occupy the top-left n×n block; λ̂⁻¹I the bottom-right l×l block.
    let top = M8::identity() * d.mu_inv - d.hht * d.lambda_inv + p_inv;
    let mut tl = m.fixed_view_mut::<8, 8>(0, 0);
    tl += top;
    for j in 8..12 {
        m[(j, j)] += d.lambda_inv;
    }
    let x = m.lu().solve(&cf).unwrap_or_else(M128::zeros);
    let k = -(d.r_inv * cg.transpose() * x);
    let pn = d.q + cf.transpose() * x;
    let l = p_inv * x.fixed_view::<8, 8>(0, 0);
    (l, k, symmetrise(&pn))
}

/// The H choices of S3.9 by name, as `(H Hᵀ, ‖HᵀH‖₂)`: `"velocity"` = `[I₄; 0]` (default), `"group"` = the
/// group code's x–y coupled `[[1,1,0,0],[1,1,0,0],[0,0,1,0],[0,0,0,1]; 0]`, `"identity"` = `I₈`.
pub fn h_choice(name: &str) -> Option<(M8, f64)> {
    let mut h = M8::zeros();
    match name {
        "velocity" => h.fixed_view_mut::<4, 4>(0, 0).fill_with_identity(),
        "group" => {
            h.fixed_view_mut::<4, 4>(0, 0).fill_with_identity();
            h[(0, 1)] = 1.0;
            h[(1, 0)] = 1.0;
        }
        "identity" => h.fill_with_identity(),
        _ => return None,
    }
    let hht = h * h.transpose();
    // ‖HᵀH‖₂ = largest eigenvalue of the symmetric HHᵀ (same non-zero spectrum).
    let norm = hht.symmetric_eigen().eigenvalues.max();
    Some((hht, norm))
}

/// `K_∞ = −E_G⁻¹E_F` of S3.5 (requires E_G invertible; a singular E_G yields zeros).
#[inline]
pub fn rlqr_limit_gain(ef: &M48, eg: &M4) -> M48 {
    match eg.try_inverse() {
        Some(i) => -(i * ef),
        None => M48::zeros(),
    }
}

/// One RLQR step in the exact μ → ∞ limit (S3.5): `K = K_∞`, `L = F + G K_∞`,
/// `P_i = Q + K_∞ᵀ R K_∞ + Lᵀ P L` (symmetrised). Returns `(L, K, P_i)`.
#[inline]
pub fn rlqr_limit_step(p: &M8, f: &M8, g: &M84, k_inf: &M48, d: &RlqrData) -> (M8, M48, M8) {
    let l = f + g * k_inf;
    let pn = d.q + k_inf.transpose() * d.r * k_inf + l.transpose() * p * l;
    (l, *k_inf, symmetrise(&pn))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quad::model::{discretise, Disc, EF_ROWS, EG_DIAG, GAMMA, MU, Q_DIAG, R_DIAG};
    use nalgebra::{DMatrix, SVector};

    fn qm() -> M8 {
        M8::from_diagonal(&SVector::<f64, 8>::from_column_slice(&Q_DIAG))
    }
    fn rm() -> M4 {
        M4::from_diagonal(&V4::from_column_slice(&R_DIAG))
    }
    fn ef() -> M48 {
        M48::from_fn(|i, j| EF_ROWS[i][j])
    }
    fn eg() -> M4 {
        M4::from_diagonal(&V4::from_column_slice(&EG_DIAG))
    }
    /// The three H choices of S3.9 as (HHᵀ, ‖HᵀH‖₂).
    fn hs() -> Vec<(M8, f64)> {
        let mut hv = SMatrix::<f64, 8, 4>::zeros();
        hv.fixed_view_mut::<4, 4>(0, 0).copy_from(&M4::identity());
        let mut hg = hv;
        hg[(0, 1)] = 1.0;
        hg[(1, 0)] = 1.0;
        let out: Vec<(M8, f64)> = ["velocity", "group", "identity"]
            .iter()
            .map(|n| h_choice(n).unwrap())
            .collect();
        // ‖HᵀH‖₂ by hand: 1 for [I; 0] and I₈, 4 for the group H ([[1,1],[1,1]] block has HᵀH eigenvalue 4).
        assert!(
            (out[0].1 - 1.0).abs() < 1e-12
                && (out[1].1 - 4.0).abs() < 1e-12
                && (out[2].1 - 1.0).abs() < 1e-12
        );
        assert!((out[0].0 - hv * hv.transpose()).abs().max() < 1e-15);
        assert!((out[1].0 - hg * hg.transpose()).abs().max() < 1e-15);
        out
    }
    fn data(mu: f64, hht: M8, hn: f64) -> RlqrData {
        RlqrData::new(qm(), rm(), ef(), eg(), hht, hn, mu, 0.5)
    }

    /// S3.2: the 44×44 block form, solved densely (test only).
    fn rlqr_block_form(
        p: &M8,
        f: &M8,
        g: &M84,
        d: &RlqrData,
        mu: f64,
        hht: &M8,
        hn: f64,
    ) -> (M8, M48, M8) {
        let (n, m, l) = (8usize, 4usize, 4usize);
        let sizes = [n, m, n, n + l, n, m];
        let mut off = [0usize; 6];
        for i in 1..6 {
            off[i] = off[i - 1] + sizes[i - 1];
        }
        let tot = off[5] + sizes[5];
        assert_eq!(tot, 44);
        let lambda = 1.5 * mu * hn;
        let mut w = DMatrix::<f64>::zeros(tot, tot);
        let put = |w: &mut DMatrix<f64>, r0: usize, c0: usize, blk: &DMatrix<f64>| {
            for i in 0..blk.nrows() {
                for j in 0..blk.ncols() {
                    w[(r0 + i, c0 + j)] += blk[(i, j)];
                }
            }
        };
        let dm = |x: &dyn Fn(usize, usize) -> f64, r: usize, c: usize| DMatrix::from_fn(r, c, x);
        let pinv = p.try_inverse().unwrap();
        let qinv = d.q.try_inverse().unwrap();
        let eye = |k: usize| DMatrix::<f64>::identity(k, k);
        // 𝓘, 𝓖, 𝓕, Σ
        let cal_i = dm(&|i, j| if i == j && i < n { 1.0 } else { 0.0 }, n + l, n);
        let cal_g = dm(
            &|i, j| if i < n { g[(i, j)] } else { d.eg[(i - n, j)] },
            n + l,
            m,
        );
        let cal_f = dm(
            &|i, j| if i < n { f[(i, j)] } else { d.ef[(i - n, j)] },
            n + l,
            n,
        );
        let sigma = dm(
            &|i, j| {
                if i < n && j < n {
                    (if i == j { 1.0 / mu } else { 0.0 }) - hht[(i, j)] / lambda
                } else if i >= n && i == j {
                    1.0 / lambda
                } else {
                    0.0
                }
            },
            n + l,
            n + l,
        );
        put(&mut w, off[0], off[0], &dm(&|i, j| pinv[(i, j)], n, n));
        put(&mut w, off[0], off[4], &eye(n));
        put(&mut w, off[1], off[1], &dm(&|i, j| d.r_inv[(i, j)], m, m));
        put(&mut w, off[1], off[5], &eye(m));
        put(&mut w, off[2], off[2], &dm(&|i, j| qinv[(i, j)], n, n));
        put(&mut w, off[3], off[3], &sigma);
        put(&mut w, off[3], off[4], &cal_i);
        put(&mut w, off[3], off[5], &(-&cal_g));
        put(&mut w, off[4], off[0], &eye(n));
        put(&mut w, off[4], off[3], &cal_i.transpose());
        put(&mut w, off[5], off[1], &eye(m));
        put(&mut w, off[5], off[3], &(-cal_g.transpose()));
        let mut u = DMatrix::<f64>::zeros(tot, n);
        put(&mut u, off[2], 0, &(-eye(n)));
        put(&mut u, off[3], 0, &cal_f);
        let y = w.full_piv_lu().solve(&u).unwrap();
        let lg = M8::from_fn(|i, j| y[(off[4] + i, j)]);
        let kg = M48::from_fn(|i, j| y[(off[5] + i, j)]);
        let y3 = y.rows(off[2], n).into_owned();
        let y4 = y.rows(off[3], n + l).into_owned();
        let pd = -y3 + cal_f.transpose() * y4;
        (lg, kg, M8::from_fn(|i, j| pd[(i, j)]))
    }

    /// S3.5: at μ = 1e15 the closed form gives K_∞ = −E_G⁻¹E_F (to 1e-10), and the limit step agrees.
    #[test]
    fn rlqr_mu_1e15_is_limit() {
        let (f, g) = discretise(0.0, &GAMMA, 0.01, Disc::Euler);
        let kinf = rlqr_limit_gain(&ef(), &eg());
        assert!((kinf[(0, 0)] + 1.888).abs() < 1e-12 && (kinf[(0, 4)] + 1.52).abs() < 1e-12);
        assert!(
            (kinf[(2, 6)] + 7.6).abs() < 1e-12 && (kinf[(3, 3)] + 0.0295 / 0.01875).abs() < 1e-12
        );
        for (hht, hn) in hs() {
            let d = data(MU, hht, hn);
            let mut p = M8::identity();
            let mut pl = M8::identity();
            for _ in 0..300 {
                let (_, k, pn) = rlqr_step(&p, &f, &g, &d);
                assert!((k - kinf).abs().max() < 1e-10, "{}", (k - kinf).abs().max());
                let (_, kl, pln) = rlqr_limit_step(&pl, &f, &g, &kinf, &d);
                assert_eq!(kl, kinf);
                p = pn;
                pl = pln;
            }
            assert!((p - pl).abs().max() / pl.abs().max() < 1e-9);
        }
    }

    /// S3.3 vs S3.2: the closed form equals the 44×44 block form (relative 1e-12), μ ∈ {1e2, 1e6, 1e15}, all H.
    #[test]
    fn rlqr_closed_form_equals_block_form() {
        let (f, g) = discretise(0.3, &GAMMA, 0.01, Disc::Euler);
        for &mu in &[1e2, 1e6, 1e15] {
            for (hht, hn) in hs() {
                let d = data(mu, hht, hn);
                // from P = I and from a non-trivial P (a few steps on)
                let mut p = M8::identity();
                for _ in 0..3 {
                    let (l, k, pn) = rlqr_step(&p, &f, &g, &d);
                    let (lb, kb, pb) = rlqr_block_form(&p, &f, &g, &d, mu, &hht, hn);
                    let rel = |a: f64, b: f64| a / b.max(1e-300);
                    assert!(
                        rel((k - kb).abs().max(), kb.abs().max()) < 1e-12,
                        "K mu={mu}"
                    );
                    assert!(
                        rel((l - lb).abs().max(), lb.abs().max()) < 1e-12,
                        "L mu={mu}"
                    );
                    let pbs = (pb + pb.transpose()) * 0.5;
                    assert!(
                        rel((pn - pbs).abs().max(), pbs.abs().max()) < 1e-12,
                        "P mu={mu}"
                    );
                    p = pn;
                }
            }
        }
    }

    /// S3.6: with E_F = E_G = 0 the RLQR recursion is the recursive LQR (2000 steps from P = I, 1e-9).
    #[test]
    fn rlqr_without_uncertainty_is_lqr() {
        let (f, g) = discretise(0.0, &GAMMA, 0.01, Disc::Euler);
        let (hht, hn) = hs()[0];
        let d = RlqrData::new(qm(), rm(), M48::zeros(), M4::zeros(), hht, hn, MU, 0.5);
        let (mut p1, mut p2) = (M8::identity(), M8::identity());
        let mut worst = 0.0f64;
        for _ in 0..2000 {
            let (_, k1, n1) = rlqr_step(&p1, &f, &g, &d);
            let (k2, n2) = lqr_step(&p2, &f, &g, &qm(), &rm());
            worst = worst.max((k1 - k2).abs().max());
            p1 = n1;
            p2 = n2;
        }
        assert!(worst < 1e-9, "max |ΔK| = {worst}");
    }

    /// S3.5: first-step k_p,x from P = I against μ (H = [I; 0], α = 0.5).
    #[test]
    fn rlqr_first_step_vs_mu() {
        let (f, g) = discretise(0.0, &GAMMA, 0.01, Disc::Euler);
        let (hht, hn) = hs()[0];
        for &(mu, kp, tol) in &[
            (1e2, 0.395, 5e-4),
            (1e3, 1.183, 5e-4),
            (1e4, 1.478, 5e-4),
            (1e6, 1.5196, 5e-5),
            (1e9, 1.52, 5e-5),
        ] {
            let (_, k, _) = rlqr_step(&M8::identity(), &f, &g, &data(mu, hht, hn));
            assert!(
                (-k[(0, 4)] - kp).abs() < tol,
                "mu={mu}: k_p,x = {}",
                -k[(0, 4)]
            );
        }
    }

    /// S6: with eq 18 the tracking error obeys q̃̈ = −K_p q̃ − K_d q̃̇ + v_extra + Ξd exactly (1e-12), at any yaw.
    #[test]
    fn fl_error_dynamics() {
        use crate::quad::model::{plant_accel, Circle, PlantParams, FL_KD, FL_KP};
        let p = PlantParams::default();
        let (kp, kd) = (V4::from(FL_KP), V4::from(FL_KD));
        let (qd, dqd, ddqd) = Circle::default().eval(2.7);
        for &psi in &[0.0, 0.4, -2.9] {
            let q = V4::new(0.12, -0.3, 0.05, psi);
            let dq = V4::new(0.2, 0.1, -0.05, 0.3);
            let d = V4::new(0.1, -0.12, 0.0, 0.002);
            let extra = V4::new(0.01, -0.02, 0.03, 0.0);
            let (nu, v) = fl_law(&q, &dq, &qd, &dqd, &ddqd, &kp, &kd, &extra, &p.gamma);
            let acc_err = plant_accel(&q, &dq, &nu, &d, &p) - ddqd;
            let mut e = q - qd;
            e[3] = wrap_angle(e[3]);
            let want = -kp.component_mul(&e) - kd.component_mul(&(dq - dqd))
                + extra
                + p.xi.component_mul(&d);
            assert!(
                (acc_err - want).abs().max() < 1e-12,
                "{}",
                (acc_err - want).abs().max()
            );
            assert!(
                (v - (ddqd - kp.component_mul(&e) - kd.component_mul(&(dq - dqd)) + extra))
                    .abs()
                    .max()
                    < 1e-15
            );
        }
    }

    /// S5: the integral includes the current error before w is formed (S11.0 step 3).
    #[test]
    fn pid_integral_includes_current_error() {
        let x = V8::from([0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]);
        let i0 = pid_integrate(&V4::zeros(), &x, 0.01);
        assert_eq!(i0, V4::new(0.01, 0.02, 0.03, 0.04));
        let w = pid_w(
            &x,
            &i0,
            &V4::from([1.0; 4]),
            &V4::from([10.0; 4]),
            &V4::from([0.0; 4]),
        );
        assert!((w - V4::new(-1.1, -2.2, -3.3, -4.4)).abs().max() < 1e-15);
    }

    /// S4: the Riccati recursion converges to the DARE; the stationary P satisfies the DARE written in the
    /// other standard form `P = Q + FᵀPF − FᵀPG(R + GᵀPG)⁻¹GᵀPF`; steady gains match S4 to the digits printed.
    #[test]
    fn lqr_converges_to_dare_and_s4_gains() {
        let (f, g) = discretise(0.0, &GAMMA, 0.01, Disc::Euler);
        let (k, p, steps) = dare(&f, &g, &qm(), &rm(), 1e-15, 100_000);
        assert!(steps < 100_000);
        let s = rm() + g.transpose() * p * g;
        let res = qm() + f.transpose() * p * f
            - f.transpose() * p * g * s.try_inverse().unwrap() * g.transpose() * p * f
            - p;
        assert!(
            res.abs().max() / p.abs().max() < 1e-12,
            "DARE residual {}",
            res.abs().max()
        );
        let kk = -(s.try_inverse().unwrap() * g.transpose() * p * f);
        assert!((kk - k).abs().max() < 1e-9);
        // S4 prints one "x,y" pair; it is the x value (y differs in the 4th digit because γ4 ≠ γ2: 3.1835). The ψ
        // k_d is 4.6444987, which S4 prints as 4.645 (a double rounding, 4.6445 → 4.645): checked to 0.02 %.
        let want = [
            (0, 3.185, 2.541),
            (1, 3.185, 2.541),
            (2, 2.158, 5.711),
            (3, 4.645, 5.640),
        ];
        for (ax, kd, kp) in want {
            let tol = if ax == 0 || ax == 2 { 5e-4 } else { 2e-3 };
            assert!(
                (-k[(ax, ax)] - kd).abs() < tol,
                "kd axis {ax}: {}",
                -k[(ax, ax)]
            );
            assert!(
                (-k[(ax, ax + 4)] - kp).abs() < tol,
                "kp axis {ax}: {}",
                -k[(ax, ax + 4)]
            );
        }
        // S4 warm-up from P = I: k_p,x = 0.03, 0.56, 1.39, 2.31, 2.50 at t = 0.1, 0.5, 1, 2, 3 s, where t = n·T is
        // the time after n Riccati steps (the n-th gain, which the online loop applies at tick n − 1). Checked to
        // the printed digits and, for the values ≥ 0.5, to 1 % (0.03 is 0.0290: 3 % off, but 2 digits only).
        let mut pp = M8::identity();
        let marks = [
            (10usize, 0.03),
            (50, 0.56),
            (100, 1.39),
            (200, 2.31),
            (300, 2.50),
        ];
        let mut settled = None;
        for n in 1..=1000usize {
            let (kn, pn) = lqr_step(&pp, &f, &g, &qm(), &rm());
            pp = pn;
            let kp = -kn[(0, 4)];
            if let Some(&(_, w)) = marks.iter().find(|m| m.0 == n) {
                assert!(
                    (kp - w).abs() <= 0.005,
                    "t = {} s: k_p,x = {kp}, spec {w}",
                    n as f64 * 0.01
                );
                if w >= 0.5 {
                    assert!(
                        (kp - w).abs() <= 0.01 * w,
                        "t = {} s: k_p,x = {kp}, spec {w}",
                        n as f64 * 0.01
                    );
                }
            }
            if settled.is_none() && (kn - k).abs().max() < 1e-3 * k.abs().max() {
                settled = Some(n);
            }
        }
        // "within 0.1 % of the DARE gain after 3.98 s": max |K_n − K| < 1e-3 max |K| from n = 398 on.
        assert_eq!(settled, Some(398));
    }

    /// S4 option `lqr_q_scale = 0.1`: steady k_p,x = 0.812, k_d,x = 1.182, 0.1 % warm-up after 6.6 s.
    #[test]
    fn lqr_q_scale_tenth() {
        let (f, g) = discretise(0.0, &GAMMA, 0.01, Disc::Euler);
        let q = qm() * 0.1;
        let (k, _, _) = dare(&f, &g, &q, &rm(), 1e-15, 100_000);
        assert!((-k[(0, 4)] - 0.812).abs() < 5e-4 && (-k[(0, 0)] - 1.182).abs() < 5e-4);
        let mut p = M8::identity();
        let mut settled = 0;
        for n in 1..=2000usize {
            let (kn, pn) = lqr_step(&p, &f, &g, &q, &rm());
            p = pn;
            if (kn - k).abs().max() < 1e-3 * k.abs().max() {
                settled = n;
                break;
            }
        }
        assert!((settled as f64 * 0.01 - 6.6).abs() < 0.05, "{settled}");
    }
}
