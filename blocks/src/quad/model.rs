//! The Bebop 2 simplified model and the error-state model built on it: the one place where the spec's matrices
//! (S1, S2) and the paper's parameters (S1, S3.8, S5, S6, S8, S10) live as code.
//!
//! Everything here is a pure function on nalgebra fixed-size (stack) types: no allocation, no panics, so the same
//! functions serve the blocks, the simulated world and hand-written benchmark loops. Conventions are those of S0.1:
//! pose `q = [x, y, z, ψ]`, error state `x = [q̇ − q̇ᵈ; q − qᵈ]` (velocity errors first), gain sign `u = K x`.

use nalgebra::{SMatrix, SVector};

/// A 4-vector (pose, twist, command, force, …).
pub type V4 = SVector<f64, 4>;
/// An 8-vector (error state).
pub type V8 = SVector<f64, 8>;
/// A 4×4 matrix.
pub type M4 = SMatrix<f64, 4, 4>;
/// An 8×8 matrix.
pub type M8 = SMatrix<f64, 8, 8>;
/// A 4×8 matrix (gains `K`, uncertainty `E_F`).
pub type M48 = SMatrix<f64, 4, 8>;
/// An 8×4 matrix (input matrices `G`, `G_d`).
pub type M84 = SMatrix<f64, 8, 4>;

/// Identified model parameters γ (seed §6.1, S1). Odd entries (γ1, γ3, γ5, γ7) are command gains (Γ), even entries
/// are damping coefficients (Λ). γ8 < 0 is kept literally (S1 "Decision (γ8 < 0)").
pub const GAMMA: [f64; 8] = [
    4.5922, 0.4349, 5.2157, 0.4364, 4.6026, 3.0992, 5.9388, -0.3980,
];
/// Bebop 2 mass in kg (S1).
pub const MASS: f64 = 0.5;
/// Bebop 2 yaw inertia in kg·m² (S1, BebopS).
pub const IZ: f64 = 0.0078;
/// Control period in seconds (S2.4).
pub const T_CONTROL: f64 = 0.01;
/// RK4 sub-steps per control period in the reference simulation (S1, S11.0 step 7).
pub const SUBSTEPS: usize = 10;

/// State weight diagonal `Q` of RLQR and LQR (seed §6.7, S3.8, S4).
pub const Q_DIAG: [f64; 8] = [1.2, 1.2, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0];
/// Input weight diagonal `R` (S3.8, S4).
pub const R_DIAG: [f64; 4] = [0.15; 4];
/// RLQR penalty μ (S3.8).
pub const MU: f64 = 1e15;
/// α of λ̂ = (1 + α)‖μ HᵀH‖₂ (S3.4).
pub const ALPHA_LAMBDA: f64 = 0.5;
/// Diagonal of `E_G` (S3.8).
pub const EG_DIAG: [f64; 4] = [0.01875; 4];
/// `E_F` (S3.8), rows = axes, columns in error-state order (velocity errors, then position errors).
pub const EF_ROWS: [[f64; 8]; 4] = [
    [0.0354, 0.0, 0.0, 0.0, 0.0285, 0.0, 0.0, 0.0],
    [0.0, 0.0354, 0.0, 0.0, 0.0, 0.0285, 0.0, 0.0],
    [0.0, 0.0, 0.0295, 0.0, 0.0, 0.0, 0.1425, 0.0],
    [0.0, 0.0, 0.0, 0.0295, 0.0, 0.0, 0.0, 0.1425],
];
/// PID proportional gains (S5).
pub const PID_KP: [f64; 4] = [0.35, 0.35, 3.0, 1.0];
/// PID derivative gains (S5).
pub const PID_KD: [f64; 4] = [0.4, 0.4, 0.4, 1.0];
/// PID integral gains (S5).
pub const PID_KI: [f64; 4] = [0.001, 0.0001, 0.01, 0.01];
/// Feedback-linearisation proportional gains (S6).
pub const FL_KP: [f64; 4] = [1.25, 1.25, 3.5, 1.0];
/// Feedback-linearisation derivative gains (S6).
pub const FL_KD: [f64; 4] = [1.1, 1.1, 2.0, 2.0];
/// Circle radius φ in m (S8).
pub const CIRCLE_RADIUS: f64 = 0.3;
/// Circle angular rate ω in rad/s (S8).
pub const CIRCLE_OMEGA: f64 = 0.5;
/// Ratio of the z amplitude to the radius (S8: φ/2).
pub const CIRCLE_Z_RATIO: f64 = 0.5;
/// Default gust table (S10): `(t_k [s], τ_k [s], A_k [N], β_k [deg])`.
pub const GUSTS_S10: [(f64, f64, f64, f64); 4] = [
    (4.0, 2.0, 0.12, 90.0),
    (8.5, 1.5, 0.10, 0.0),
    (13.0, 3.0, 0.15, 90.0),
    (19.0, 2.0, 0.12, 90.0),
];
/// Turbulence standard deviation σ_w in N (S10).
pub const SIGMA_W: f64 = 0.015;
/// Turbulence correlation time τ_w in s (S10).
pub const TAU_W: f64 = 0.5;
/// Turbulence sampling grid in s (S10: "exactly on a 1 ms grid").
pub const TURB_DT: f64 = 0.001;

/// Discretisation of the error model (S2.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Disc {
    /// `F = I + T A`, `G = T B` (seed eq 5, default).
    Euler,
    /// `F = e^{AT}`, `G = ∫₀ᵀ e^{As} ds B`, by the group code's 30-term series.
    Zoh,
}

impl Disc {
    /// Parses `"euler"` / `"zoh"`.
    pub fn parse(s: &str) -> Option<Disc> {
        match s {
            "euler" => Some(Disc::Euler),
            "zoh" => Some(Disc::Zoh),
            _ => None,
        }
    }
}

/// Yaw rotation body → world, `R(ψ) = blkdiag([[c, −s], [s, c]], 1, 1)` (S0.1).
#[inline]
pub fn rot(psi: f64) -> M4 {
    let (s, c) = psi.sin_cos();
    let mut r = M4::identity();
    r[(0, 0)] = c;
    r[(0, 1)] = -s;
    r[(1, 0)] = s;
    r[(1, 1)] = c;
    r
}

/// Command-gain matrix `Γ(ψ) = R(ψ) diag(γ1, γ3, γ5, γ7)` (S1).
#[inline]
pub fn gamma_mat(psi: f64, g: &[f64; 8]) -> M4 {
    rot(psi) * M4::from_diagonal(&V4::new(g[0], g[2], g[4], g[6]))
}

/// `Γ(ψ)⁻¹ = diag(1/γ1, 1/γ3, 1/γ5, 1/γ7) R(ψ)ᵀ` in closed form (R is orthogonal), used by eq 4 and eq 18.
#[inline]
pub fn gamma_inv(psi: f64, g: &[f64; 8]) -> M4 {
    M4::from_diagonal(&V4::new(1.0 / g[0], 1.0 / g[2], 1.0 / g[4], 1.0 / g[6]))
        * rot(psi).transpose()
}

/// World-frame damping `D(ψ) = R(ψ) diag(γ2, γ4, γ6, γ8) R(ψ)ᵀ = Λ(ψ) R(ψ)ᵀ` (S1).
#[inline]
pub fn damping(psi: f64, g: &[f64; 8]) -> M4 {
    let r = rot(psi);
    r * M4::from_diagonal(&V4::new(g[1], g[3], g[5], g[7])) * r.transpose()
}

/// Diagonal of `Ξ = diag(1/m, 1/m, 1/m, 1/I_z)` (seed eq 3, S1).
#[inline]
pub fn xi_diag(mass: f64, iz: f64) -> V4 {
    V4::new(1.0 / mass, 1.0 / mass, 1.0 / mass, 1.0 / iz)
}

/// Continuous error-model matrix `A(ψ) = [[−D(ψ), 0], [I, 0]]` (S2.1).
#[inline]
pub fn a_matrix(psi: f64, g: &[f64; 8]) -> M8 {
    let mut a = M8::zeros();
    a.fixed_view_mut::<4, 4>(0, 0)
        .copy_from(&(-damping(psi, g)));
    a.fixed_view_mut::<4, 4>(4, 0).copy_from(&M4::identity());
    a
}

/// `B = [I₄; 0]` (S2.1).
#[inline]
pub fn b_matrix() -> M84 {
    let mut b = M84::zeros();
    b.fixed_view_mut::<4, 4>(0, 0).copy_from(&M4::identity());
    b
}

/// Discrete error model `(F_i, G)` at yaw ψ with period `t` (S2.3). Euler: `F = I + T A(ψ)`, `G = T B`; ZOH: the
/// group code's 30-term series of `e^{AT}` and of its integral (`Conversion::c2d`).
#[inline]
pub fn discretise(psi: f64, g: &[f64; 8], t: f64, disc: Disc) -> (M8, M84) {
    let a = a_matrix(psi, g);
    match disc {
        Disc::Euler => (M8::identity() + a * t, b_matrix() * t),
        Disc::Zoh => {
            // term_k = (AT)^k / k!; the integral's k-th term is A^k T^{k+1}/(k+1)! = term_k · T/(k+1).
            let at = a * t;
            let mut term = M8::identity();
            let mut f = M8::identity();
            let mut s = M8::identity() * t;
            for k in 1..30 {
                term = term * at / k as f64;
                f += term;
                s += term * (t / (k + 1) as f64);
            }
            (f, s * b_matrix())
        }
    }
}

/// Disturbance input matrix `G_d = G Ξ` (S2.3; exact for both discretisations because `B_d = B Ξ`).
#[inline]
pub fn gd_matrix(g: &M84, xi: &V4) -> M84 {
    g * M4::from_diagonal(xi)
}

/// Wraps an angle to `(−π, π]` (S0.1).
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    if a > -PI && a <= PI {
        return a;
    }
    // ceil makes +π map to itself and −π to +π, i.e. the half-open interval (−π, π].
    a - 2.0 * PI * ((a - PI) / (2.0 * PI)).ceil()
}

/// Error state `x = [q̇ − q̇ᵈ; q − qᵈ]` with the yaw error wrapped (S0.1, S2, S11.0 step 2).
#[inline]
pub fn error_state(q: &V4, dq: &V4, qd: &V4, dqd: &V4) -> V8 {
    let mut x = V8::zeros();
    error_state_into(
        q.as_slice(),
        dq.as_slice(),
        qd.as_slice(),
        dqd.as_slice(),
        x.as_mut_slice(),
    );
    x
}

/// [`error_state`] written into `x` (8 entries) from 4-entry slices: the `ErrorState` block's output, without
/// copies through nalgebra vectors.
#[inline]
pub fn error_state_into(q: &[f64], dq: &[f64], qd: &[f64], dqd: &[f64], x: &mut [f64]) {
    let a4 = |s: &[f64]| -> [f64; 4] { s[..4].try_into().expect("4 entries") };
    let (q, dq, qd, dqd) = (a4(q), a4(dq), a4(qd), a4(dqd));
    let x: &mut [f64; 8] = (&mut x[..8]).try_into().expect("8 entries");
    for i in 0..4 {
        x[i] = dq[i] - dqd[i];
        x[4 + i] = q[i] - qd[i];
    }
    x[7] = wrap_angle(x[7]);
}

/// The circle reference of S8 (seed eq 23–24), generalised with a centre and a constant yaw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Radius φ in m.
    pub radius: f64,
    /// Angular rate ω in rad/s.
    pub omega: f64,
    /// z amplitude as a fraction of φ (paper: 0.5).
    pub z_ratio: f64,
    /// Constant desired yaw ψᵈ in rad.
    pub yaw: f64,
    /// Centre `[x, y, z]` in m.
    pub center: [f64; 3],
}

impl Default for Circle {
    fn default() -> Self {
        Circle {
            radius: CIRCLE_RADIUS,
            omega: CIRCLE_OMEGA,
            z_ratio: CIRCLE_Z_RATIO,
            yaw: 0.0,
            center: [0.0; 3],
        }
    }
}

impl Circle {
    /// `(qᵈ, q̇ᵈ, q̈ᵈ)` at time `t`, analytic (S8; q̈ᵈ = −ω²(qᵈ − centre) as in the group code).
    #[inline]
    pub fn eval(&self, t: f64) -> (V4, V4, V4) {
        let (s, c) = (self.omega * t).sin_cos();
        let (r, w, zr) = (self.radius, self.omega, self.z_ratio);
        let qd = V4::new(
            self.center[0] + r * c,
            self.center[1] + r * s,
            self.center[2] + zr * r * s,
            self.yaw,
        );
        let dqd = V4::new(-w * r * s, w * r * c, w * zr * r * c, 0.0);
        let ddqd = V4::new(-w * w * r * c, -w * w * r * s, -w * w * zr * r * s, 0.0);
        (qd, dqd, ddqd)
    }
}

/// Eq 4, sign-corrected (S2.1): `ν = Γ(ψ)⁻¹ (u + q̈ᵈ + D(ψ) q̇ᵈ)`.
#[inline]
pub fn eq4_nu(u: &V4, ddqd: &V4, dqd: &V4, psi: f64, g: &[f64; 8]) -> V4 {
    gamma_inv_of_sum(psi, g, &(u + ddqd), dqd)
}

/// `Γ(ψ)⁻¹ (a + D(ψ) b)`, the product of eq 4 (S2.1) and of the feedback-linearising law (S6), in closed form with
/// one `sin_cos`: the bits of `gamma_inv(ψ, g) * (a + damping(ψ, g) * b)` (nalgebra's 4×4 products) for finite
/// inputs, at a tenth of the work (test `eq4_closed_form_has_the_matrix_bits`).
///
/// Why the odd `+ 0.0` and `0.0 * x` terms: nalgebra sums the products of each row in column order, zeros
/// included. A zero product changes a sum only when the running sum is itself ±0 (it decides the sign of a zero
/// result), so an entry that is one product plus structural zeros is that product `+ 0.0` (at least one of the
/// zeros is +0), and the matrix–vector products keep their zero terms where the sum can be zero.
#[inline]
pub fn gamma_inv_of_sum(psi: f64, g: &[f64; 8], a: &V4, b: &V4) -> V4 {
    let (s, c) = psi.sin_cos();
    let (l0, l1) = (g[1], g[3]);
    // R Λ (upper 2×2 block), then D = (R Λ) Rᵀ; D₂₂ = λ₃ + 0, D₃₃ = λ₄ + 0.
    let (rl00, rl01, rl10, rl11) = (c * l0 + 0.0, -s * l1 + 0.0, s * l0 + 0.0, c * l1 + 0.0);
    let d00 = rl00 * c + rl01 * -s + 0.0;
    let d01 = rl00 * s + rl01 * c + 0.0;
    let d10 = rl10 * c + rl11 * -s + 0.0;
    let d11 = rl10 * s + rl11 * c + 0.0;
    let (d22, d33) = (g[5] + 0.0, g[7] + 0.0);
    let db = [
        d00 * b[0] + d01 * b[1] + 0.0 * b[2] + 0.0 * b[3],
        d10 * b[0] + d11 * b[1] + 0.0 * b[2] + 0.0 * b[3],
        0.0 * b[0] + 0.0 * b[1] + d22 * b[2] + 0.0 * b[3],
        0.0 * b[0] + 0.0 * b[1] + 0.0 * b[2] + d33 * b[3],
    ];
    let w = [a[0] + db[0], a[1] + db[1], a[2] + db[2], a[3] + db[3]];
    // Γ⁻¹ = diag(1/γ₁, 1/γ₃, 1/γ₅, 1/γ₇) Rᵀ.
    let (i0, i1) = (1.0 / g[0], 1.0 / g[2]);
    let (gi00, gi01, gi10, gi11) = (i0 * c + 0.0, i0 * s + 0.0, i1 * -s + 0.0, i1 * c + 0.0);
    let (gi22, gi33) = (1.0 / g[4] + 0.0, 1.0 / g[6] + 0.0);
    V4::new(
        gi00 * w[0] + gi01 * w[1] + 0.0 * w[2] + 0.0 * w[3],
        gi10 * w[0] + gi11 * w[1] + 0.0 * w[2] + 0.0 * w[3],
        0.0 * w[0] + 0.0 * w[1] + gi22 * w[2] + 0.0 * w[3],
        0.0 * w[0] + 0.0 * w[1] + 0.0 * w[2] + gi33 * w[3],
    )
}

/// Inverse of eq 4 (S2.1): the virtual input actually applied, `u_eq = Γ(ψ) ν − q̈ᵈ − D(ψ) q̇ᵈ`.
#[inline]
pub fn applied_u(nu: &V4, ddqd: &V4, dqd: &V4, psi: f64, g: &[f64; 8]) -> V4 {
    gamma_mat(psi, g) * nu - ddqd - damping(psi, g) * dqd
}

/// Clips each command entry to `[−1, 1]` (S1 saturation).
#[inline]
pub fn clip_cmd(nu: &V4) -> V4 {
    nu.map(|v| v.clamp(-1.0, 1.0))
}

/// Plant parameters needed by the S1 dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantParams {
    /// γ of the simulated (true) plant.
    pub gamma: [f64; 8],
    /// Diagonal of Ξ.
    pub xi: V4,
}

impl Default for PlantParams {
    fn default() -> Self {
        PlantParams {
            gamma: GAMMA,
            xi: xi_diag(MASS, IZ),
        }
    }
}

/// S1 plant acceleration `q̈ = Γ(ψ) ν − D(ψ) q̇ + Ξ d`, with ψ = q₄.
#[inline]
pub fn plant_accel(q: &V4, dq: &V4, nu: &V4, d: &V4, p: &PlantParams) -> V4 {
    gamma_mat(q[3], &p.gamma) * nu - damping(q[3], &p.gamma) * dq + p.xi.component_mul(d)
}

/// One classical RK4 step of the S1 plant over `h` from time `t`, command held, with the disturbance `d(τ)`
/// evaluated at every stage time `t, t + h/2, t + h/2, t + h` (S1, S11.0 step 7). Returns `(q, q̇)`.
#[inline]
pub fn rk4_step<Fd: FnMut(f64) -> V4>(
    q: &V4,
    dq: &V4,
    nu: &V4,
    t: f64,
    h: f64,
    p: &PlantParams,
    mut d: Fd,
) -> (V4, V4) {
    let h2 = 0.5 * h;
    let k1q = *dq;
    let k1v = plant_accel(q, dq, nu, &d(t), p);
    let q2 = q + k1q * h2;
    let k2q = dq + k1v * h2;
    let k2v = plant_accel(&q2, &k2q, nu, &d(t + h2), p);
    let q3 = q + k2q * h2;
    let k3q = dq + k2v * h2;
    let k3v = plant_accel(&q3, &k3q, nu, &d(t + h2), p);
    let q4 = q + k3q * h;
    let k4q = dq + k3v * h;
    let k4v = plant_accel(&q4, &k4q, nu, &d(t + h), p);
    (
        q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0),
        dq + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0),
    )
}

/// Copies a slice into a [`V4`] (blocks read inputs as slices; shapes are checked at planning time).
#[inline]
pub fn v4(s: &[f64]) -> V4 {
    V4::from_column_slice(&s[..4])
}

/// Copies a slice into a [`V8`].
#[inline]
pub fn v8(s: &[f64]) -> V8 {
    V8::from_column_slice(&s[..8])
}

#[cfg(test)]
mod tests {
    /// The closed form of eq 4 gives nalgebra's bits, signed zeros included, for finite inputs: ψ = ±0 (s = ±0),
    /// |ψ| > π/2 (c < 0), vectors with ±0 entries, the model's γ and random γ of both signs.
    #[test]
    fn eq4_closed_form_has_the_matrix_bits() {
        // The crate's own seeded stream (as the noise blocks use), not a hand-written generator.
        let mut rng =
            <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0x2545_f491_4f6c_dd1d);
        let mut next = || rand::RngCore::next_u64(&mut rng);
        let mut pick = |special: &[f64]| {
            let r = next();
            if r % 3 == 0 {
                special[(r >> 8) as usize % special.len()]
            } else {
                ((r >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 8.0
            }
        };
        let specials = [0.0, -0.0, 1.0, -1.0, 1e-300, -3.5, std::f64::consts::PI];
        for n in 0..200_000 {
            let psi = pick(&specials);
            let g: [f64; 8] = if n % 2 == 0 {
                GAMMA
            } else {
                std::array::from_fn(|_| {
                    let x = pick(&[0.5, -2.0, 1e-3]);
                    if x == 0.0 {
                        0.7
                    } else {
                        x
                    }
                })
            };
            let a = V4::from_fn(|_, _| pick(&specials));
            let b = V4::from_fn(|_, _| pick(&specials));
            let matrix = gamma_inv(psi, &g) * (a + damping(psi, &g) * b);
            let closed = gamma_inv_of_sum(psi, &g, &a, &b);
            let bits = |v: &V4| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            if matrix.iter().all(|x| x.is_finite()) {
                assert_eq!(
                    bits(&closed),
                    bits(&matrix),
                    "ψ {psi:e}, γ {g:?}, a {a:?}, b {b:?}"
                );
            }
        }
    }

    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5 + 4.0 * PI) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-0.5 - 2.0 * PI) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn gamma_inverse_and_damping() {
        for &psi in &[0.0, 0.3, -2.0, 3.1] {
            let e = gamma_mat(psi, &GAMMA) * gamma_inv(psi, &GAMMA) - M4::identity();
            assert!(e.abs().max() < 1e-15);
            let d = damping(psi, &GAMMA);
            // D = Λ Rᵀ with Λ = R diag(γ2, γ4, γ6, γ8) (S1)
            let lambda =
                rot(psi) * M4::from_diagonal(&V4::new(GAMMA[1], GAMMA[3], GAMMA[5], GAMMA[7]));
            assert!((d - lambda * rot(psi).transpose()).abs().max() < 1e-15);
            assert!((d - d.transpose()).abs().max() < 1e-15);
        }
    }

    /// S2.1: with eq 4, the plant's error dynamics are q̈ − q̈ᵈ = −D(q̇ − q̇ᵈ) + u + Ξd exactly (1e-12).
    #[test]
    fn eq4_error_dynamics() {
        let p = PlantParams::default();
        let q = V4::new(0.1, -0.2, 0.3, 0.7);
        let dq = V4::new(0.05, 0.2, -0.1, 0.3);
        let c = Circle::default();
        let (_, dqd, ddqd) = c.eval(1.3);
        let u = V4::new(0.3, -0.1, 0.2, 0.05);
        let d = V4::new(0.1, 0.2, 0.0, 0.001);
        let nu = eq4_nu(&u, &ddqd, &dqd, q[3], &p.gamma);
        let lhs = plant_accel(&q, &dq, &nu, &d, &p) - ddqd;
        let rhs = -damping(q[3], &p.gamma) * (dq - dqd) + u + p.xi.component_mul(&d);
        assert!(
            (lhs - rhs).abs().max() < 1e-12,
            "{}",
            (lhs - rhs).abs().max()
        );
        // and the inverse map recovers u exactly
        let ueq = applied_u(&nu, &ddqd, &dqd, q[3], &p.gamma);
        assert!((ueq - u).abs().max() < 1e-12);
    }

    /// S2.3: the ZOH series agrees with Euler to first order and has the exact kinematic structure.
    #[test]
    fn zoh_close_to_euler() {
        let (fe, ge) = discretise(0.3, &GAMMA, 0.01, Disc::Euler);
        let (fz, gz) = discretise(0.3, &GAMMA, 0.01, Disc::Zoh);
        assert!((fe - fz).abs().max() < 1e-3);
        assert!((ge - gz).abs().max() < 1e-3);
        // G_zoh position rows = T²/2 I for the double integrator part
        assert!((gz[(4, 0)] - 0.5e-4).abs() < 1e-6);
        // exact for a pure integrator: A with zero damping → F = [[I,0],[TI,I]]
        let g0 = [1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        let (f0, gz0) = discretise(0.0, &g0, 0.01, Disc::Zoh);
        assert!((f0[(4, 0)] - 0.01).abs() < 1e-15 && (f0[(0, 0)] - 1.0).abs() < 1e-15);
        assert!((gz0[(0, 0)] - 0.01).abs() < 1e-15 && (gz0[(4, 0)] - 0.5e-4).abs() < 1e-15);
    }

    #[test]
    fn circle_derivatives() {
        let c = Circle::default();
        let h = 1e-5;
        let (q0, dq0, ddq0) = c.eval(2.0);
        let (qp, dqp, _) = c.eval(2.0 + h);
        let (qm, dqm, _) = c.eval(2.0 - h);
        assert!(((qp - qm) / (2.0 * h) - dq0).abs().max() < 1e-9);
        assert!(((dqp - dqm) / (2.0 * h) - ddq0).abs().max() < 1e-9);
        let (q, dq, _) = c.eval(0.0);
        assert_eq!(q, V4::new(0.3, 0.0, 0.0, 0.0));
        assert!((dq - V4::new(0.0, 0.15, 0.075, 0.0)).abs().max() < 1e-15);
        let _ = q0;
    }
}
