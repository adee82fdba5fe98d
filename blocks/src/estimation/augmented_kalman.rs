//! `AugmentedKalman`: the augmented Kalman filter of Architecture 2 (S7.1, seed eq 19–20) with the noise defaults
//! of S7.2. State `s = [x; d_a; d_b]` (16): error state, disturbance (N, N·m) and its time derivative;
//! measurement `z = [x^meas; d̂^DNN]` (12) with the z and ψ entries of d̂^DNN set to 0 (S7.1: the DNN estimates
//! the x and y forces only).
//!
//! Timing (S11.0 step 4): at tick i the filter predicts with `Φ_{i−1}` (the yaw of the previous tick, stored by the
//! block) and `u_{eq,i−1}` (input `u_prev`, wired from `AppliedInput` through a `UnitDelay`), then corrects with
//! `z_i`. `output` computes that posterior and writes `d̂_a`, `d̂_b`, `x̂`, so that a compensator downstream uses it
//! in the same tick; `update` commits it and stores `ψ_i` for the next prediction. The first tick only sets
//! `x̂ = z_{1:8}`, `d̂_a = d̂_b = 0`, `P = P₀` (S7.1).

use crate::ports::ports;
use crate::quad::model::{
    discretise, gd_matrix, v4, v8, wrap_angle, xi_diag, Disc, M8, M84, V4, V8,
};
use crate::validate::{
    broadcast_len_ok, disc_param, entries, finish, fixed_or_scalar, gamma_param, non_negative,
    positive,
};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use nalgebra::{SMatrix, SVector};

/// A 16-vector (augmented state `s`).
pub type V16 = SVector<f64, 16>;
/// A 12-vector (measurement `z`).
pub type V12 = SVector<f64, 12>;
/// A 16×16 matrix (Φ, P, Q).
pub type M16 = SMatrix<f64, 16, 16>;
/// 12×12 (innovation covariance).
type M12 = SMatrix<f64, 12, 12>;
/// 16×12 (gain, `PΩᵀ`).
type M1612 = SMatrix<f64, 16, 12>;

ctrlgraph_core::params! {
    /// Parameters of `AugmentedKalman` (defaults: S7.2).
    pub struct AugmentedKalmanParams {
        /// σ_a of the velocity rows of Q_kf, (σ_a T)² I₄, in m/s² (model error of the linear Bebop model).
        sigma_a: f64 = 0.05,
        /// Standard deviation of the position rows of Q_kf in m (the kinematic rows are exact).
        sigma_pos: f64 = 1e-4,
        /// S_j of the white-noise "force acceleration" model, Q_(d_a,d_b) = S_j [[T³/3, T²/2], [T²/2, T]] per axis,
        /// in N²/s³ (4 entries, or 1 broadcast).
        s_j: Vec<f64> = vec![2.0, 2.0, 2.0, 2.0],
        /// Standard deviation of the measured velocity errors in m/s (R_kf).
        r_vel: f64 = 0.02,
        /// Standard deviation of the measured position errors in m (R_kf; Vicon).
        r_pos: f64 = 0.001,
        /// Standard deviation of the DNN force estimate in N (R_kf).
        r_dnn: f64 = 0.05,
        /// Initial covariance of the error-state entries, P₀ = diag(p0_x I₈, p0_d I₈).
        p0_x: f64 = 1e-2,
        /// Initial covariance of the disturbance entries (d_a, d_b).
        p0_d: f64 = 0.25,
        /// Mass in kg (Ξ, S1).
        mass: f64 = 0.5,
        /// Yaw inertia in kg·m² (Ξ, S1).
        iz: f64 = 0.0078,
        /// Model γ for F (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
        /// Discretisation of the error model, "euler" or "zoh" (S2.3).
        disc: String = "euler".to_string(),
    }
}

/// Augmented transition matrix of S7.1, `Φ = [[F, G_d, 0], [0, I, T I], [0, 0, I]]`.
#[inline]
pub fn phi_matrix(f: &M8, gd: &M84, t: f64) -> M16 {
    let mut phi = M16::identity();
    phi.fixed_view_mut::<8, 8>(0, 0).copy_from(f);
    phi.fixed_view_mut::<8, 4>(0, 8).copy_from(gd);
    for j in 0..4 {
        phi[(8 + j, 12 + j)] = t;
    }
    phi
}

/// Process noise Q_kf of S7.2 for period `t`: `(σ_a t)²` on the velocity rows, `σ_pos²` on the position rows and
/// `S_j [[t³/3, t²/2], [t²/2, t]]` on each axis' (d_a, d_b) pair.
pub fn process_noise(sigma_a: f64, sigma_pos: f64, s_j: &[f64; 4], t: f64) -> M16 {
    let mut q = M16::zeros();
    for j in 0..4 {
        q[(j, j)] = (sigma_a * t).powi(2);
        q[(4 + j, 4 + j)] = sigma_pos * sigma_pos;
        let (a, b) = (8 + j, 12 + j);
        q[(a, a)] = s_j[j] * t.powi(3) / 3.0;
        q[(a, b)] = s_j[j] * t * t / 2.0;
        q[(b, a)] = q[(a, b)];
        q[(b, b)] = s_j[j] * t;
    }
    q
}

/// Diagonal of R_kf of S7.2: `(r_vel² I₄, r_pos² I₄, r_dnn² I₄)`.
pub fn measurement_noise(r_vel: f64, r_pos: f64, r_dnn: f64) -> V12 {
    V12::from_fn(|i, _| match i / 4 {
        0 => r_vel * r_vel,
        1 => r_pos * r_pos,
        _ => r_dnn * r_dnn,
    })
}

/// One filter step (S7.1): predict `s⁻ = Φ s + B_a u`, `P⁻ = Φ P Φᵀ + Q` (`B_a u = [G u; 0; 0]`), then correct with
/// `z` (Ω = [I₁₂ 0]): `K = P⁻Ωᵀ(ΩP⁻Ωᵀ + R)⁻¹`, `s = s⁻ + K(z − Ωs⁻)`, Joseph form
/// `P = (I − KΩ)P⁻(I − KΩ)ᵀ + K R Kᵀ` (symmetrised). The yaw entry of the innovation (index 7) is wrapped to
/// (−π, π] like the measured yaw error (S0.1). Returns `(s, P)`. No allocation.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn kf_step(
    s: &V16,
    p: &M16,
    phi: &M16,
    g: &M84,
    u: &V4,
    z: &V12,
    q: &M16,
    r: &V12,
) -> (V16, M16) {
    let mut sp = phi * s;
    let gu = g * u;
    for k in 0..8 {
        sp[k] += gu[k];
    }
    let pp = phi * p * phi.transpose() + q;
    let mut sm: M12 = pp.fixed_view::<12, 12>(0, 0).into_owned();
    for k in 0..12 {
        sm[(k, k)] += r[k];
    }
    let pht: M1612 = pp.fixed_view::<16, 12>(0, 0).into_owned();
    // S is symmetric: Kᵀ = S⁻¹ (PΩᵀ)ᵀ.
    let kt = match sm.cholesky() {
        Some(c) => c.solve(&pht.transpose()),
        None => sm
            .lu()
            .solve(&pht.transpose())
            .unwrap_or_else(SMatrix::zeros),
    };
    let k = kt.transpose();
    let mut innov = z - sp.fixed_rows::<12>(0);
    innov[7] = wrap_angle(innov[7]);
    let sn = sp + k * innov;
    let mut ikh = M16::identity();
    {
        let mut left = ikh.fixed_view_mut::<16, 12>(0, 0);
        left -= k;
    }
    let kr = k * SMatrix::<f64, 12, 12>::from_diagonal(r);
    let pn = ikh * pp * ikh.transpose() + kr * kt;
    (sn, (pn + pn.transpose()) * 0.5)
}

/// The augmented Kalman filter of S7.1–S7.2.
#[derive(Clone, Debug)]
pub struct AugmentedKalman {
    q: M16,
    r: V12,
    p0: M16,
    xi: V4,
    gamma: [f64; 8],
    disc: Disc,
    period: f64,
    /// Everything `reset` restores.
    state: FilterState,
}

/// The running part of an [`AugmentedKalman`].
#[derive(Clone, Debug)]
struct FilterState {
    /// Committed posterior `(s_{i−1}, P_{i−1})`.
    s: V16,
    p: M16,
    /// ψ of the previous tick (for `Φ_{i−1}`).
    psi_prev: f64,
    /// Whether the first tick has been committed.
    started: bool,
    /// Posterior of this tick, computed by `output`, committed by `update`.
    s_pending: V16,
    p_pending: M16,
}

impl FilterState {
    /// Before the first tick: no posterior yet, P = P₀.
    fn initial(p0: &M16) -> Self {
        FilterState {
            s: V16::zeros(),
            p: *p0,
            psi_prev: 0.0,
            started: false,
            s_pending: V16::zeros(),
            p_pending: *p0,
        }
    }
}

impl AugmentedKalman {
    /// Builds the filter for block period `period` (the T of F, G and Φ).
    pub fn new(p: &AugmentedKalmanParams, period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let s_j: [f64; 4] = fixed_or_scalar("s_j", &p.s_j, &mut errs);
        if broadcast_len_ok::<4>(&p.s_j) {
            entries(
                "s_j",
                &s_j,
                |v| v >= 0.0 && v.is_finite(),
                "`s_j` entries must be zero or positive",
                &mut errs,
            );
        }
        non_negative("sigma_a", p.sigma_a, &mut errs);
        non_negative("sigma_pos", p.sigma_pos, &mut errs);
        for (name, v) in [
            ("r_vel", p.r_vel),
            ("r_pos", p.r_pos),
            ("r_dnn", p.r_dnn),
            ("p0_x", p.p0_x),
            ("p0_d", p.p0_d),
            ("mass", p.mass),
            ("iz", p.iz),
            ("period", period),
        ] {
            positive(name, v, &mut errs);
        }
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        let disc = disc_param(&p.disc, &mut errs);
        finish(errs, || {
            let mut p0 = M16::zeros();
            for k in 0..16 {
                p0[(k, k)] = if k < 8 { p.p0_x } else { p.p0_d };
            }
            AugmentedKalman {
                q: process_noise(p.sigma_a, p.sigma_pos, &s_j, period),
                r: measurement_noise(p.r_vel, p.r_pos, p.r_dnn),
                p0,
                xi: xi_diag(p.mass, p.iz),
                gamma,
                disc,
                period,
                state: FilterState::initial(&p0),
            }
        })
    }

    /// The measurement `z = [x; d_x, d_y, 0, 0]` (S7.1).
    #[inline]
    fn measurement(x: &V8, d: &V4) -> V12 {
        let mut z = V12::zeros();
        z.fixed_rows_mut::<8>(0).copy_from(x);
        z[8] = d[0];
        z[9] = d[1];
        z
    }

    /// Covariance of the committed posterior (for tests and diagnostics).
    pub fn covariance(&self) -> &M16 {
        &self.state.p
    }
}

/// Port indices (see [`crate::ports`]).
impl AugmentedKalman {
    /// Input `x`.
    const IN_X: usize = 0;
    /// Input `d_dnn`.
    const IN_D_DNN: usize = 1;
    /// Input `u_prev`.
    const IN_U_PREV: usize = 2;
    /// Input `psi`.
    const IN_PSI: usize = 3;
    /// Output `d_hat`.
    const OUT_D_HAT: usize = 0;
    /// Output `dd_hat`.
    const OUT_DD_HAT: usize = 1;
    /// Output `x_hat`.
    const OUT_X_HAT: usize = 2;
}

impl Block for AugmentedKalman {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![
                Self::IN_X => PortSpec::input("x", Shape::vector(8))
                    .unit("state")
                    .doc("measured error state x_i"),
                Self::IN_D_DNN => PortSpec::input("d_dnn", Shape::vector(4))
                    .unit("force")
                    .doc("DNN force estimate (only x, y used; z, ψ read as 0, S7.1)"),
                Self::IN_U_PREV => PortSpec::input("u_prev", Shape::vector(4))
                    .unit("accel")
                    .doc("applied virtual input of the previous tick u_eq,i−1 (AppliedInput → UnitDelay)"),
                Self::IN_PSI => PortSpec::input("psi", Shape::vector(1))
                    .unit("rad")
                    .no_feedthrough()
                    .doc("measured yaw ψ_i, stored for the next prediction's Φ_i"),
            ],
            outputs: ports![
                Self::OUT_D_HAT => PortSpec::output("d_hat", Shape::vector(4))
                    .unit("force")
                    .doc("disturbance estimate d̂_a (N, N·m)"),
                Self::OUT_DD_HAT => PortSpec::output("dd_hat", Shape::vector(4))
                    .unit("force")
                    .doc("disturbance-derivative estimate d̂_b (N/s, N·m/s)"),
                Self::OUT_X_HAT => PortSpec::output("x_hat", Shape::vector(8))
                    .unit("state")
                    .doc("filtered error state x̂"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let z = Self::measurement(&v8(u.get(Self::IN_X)), &v4(u.get(Self::IN_D_DNN)));
        if self.state.started {
            let (f, g) = discretise(self.state.psi_prev, &self.gamma, self.period, self.disc);
            let phi = phi_matrix(&f, &gd_matrix(&g, &self.xi), self.period);
            let (s, p) = kf_step(
                &self.state.s,
                &self.state.p,
                &phi,
                &g,
                &v4(u.get(Self::IN_U_PREV)),
                &z,
                &self.q,
                &self.r,
            );
            self.state.s_pending = s;
            self.state.p_pending = p;
        } else {
            self.state.s_pending = V16::zeros();
            self.state
                .s_pending
                .fixed_rows_mut::<8>(0)
                .copy_from(&z.fixed_rows::<8>(0));
            self.state.p_pending = self.p0;
        }
        let s = &self.state.s_pending;
        y.set(Self::OUT_D_HAT, s.fixed_rows::<4>(8).as_slice());
        y.set(Self::OUT_DD_HAT, s.fixed_rows::<4>(12).as_slice());
        y.set(Self::OUT_X_HAT, s.fixed_rows::<8>(0).as_slice());
    }

    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        self.state.s = self.state.s_pending;
        self.state.p = self.state.p_pending;
        self.state.psi_prev = u.scalar(Self::IN_PSI);
        self.state.started = true;
    }

    fn reset(&mut self) {
        self.state = FilterState::initial(&self.p0);
    }
}

/// Registers `AugmentedKalman`.
pub fn register(r: &mut Registry) {
    r.register::<AugmentedKalmanParams, AugmentedKalman, _>(
        "AugmentedKalman",
        "estimation",
        "Augmented Kalman filter of Architecture 2 (S7.1, seed eq 19–20; noise defaults S7.2): s = [x; d_a; d_b], \
         Φ = [[F, G_d, 0], [0, I, TI], [0, 0, I]], B_a = [G; 0; 0], z = [x; d̂_DNN with z, ψ entries 0], Ω = [I₁₂ 0]. \
         At tick i it predicts with Φ_{i−1} (stored ψ) and u_prev = u_eq,{i−1}, corrects with z_i (Joseph form) and \
         outputs the posterior d̂_a, d̂_b, x̂; the first tick only sets x̂ = x, d̂ = 0.",
        "",
        |p, ctx| AugmentedKalman::new(&p, ctx.period),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use ctrlgraph_core::{BuildCtx, ParamMap, Slot};

    fn step(
        b: &mut AugmentedKalman,
        x: &[f64; 8],
        d: &[f64; 4],
        u: &[f64; 4],
        psi: f64,
    ) -> [f64; 16] {
        let mut buf = Vec::new();
        buf.extend_from_slice(x);
        buf.extend_from_slice(d);
        buf.extend_from_slice(u);
        buf.push(psi);
        let slots = [
            Slot { offset: 0, len: 8 },
            Slot { offset: 8, len: 4 },
            Slot { offset: 12, len: 4 },
            Slot { offset: 16, len: 1 },
        ];
        let oslots = [
            Slot { offset: 0, len: 4 },
            Slot { offset: 4, len: 4 },
            Slot { offset: 8, len: 8 },
        ];
        let mut out = [0.0; 16];
        let tick = Tick {
            index: 0,
            t: 0.0,
            dt: 0.01,
        };
        // psi has no feedthrough: output must not read it.
        let mut masked = buf.clone();
        masked[16] = f64::NAN;
        b.output(
            &tick,
            &Inputs::new(&masked, &slots),
            &mut Outputs::new(&mut out, &oslots),
        );
        b.update(&tick, &Inputs::new(&buf, &slots));
        out
    }

    fn default_kf() -> AugmentedKalman {
        AugmentedKalman::new(
            &AugmentedKalmanParams::from_params(&ParamMap::default()).unwrap(),
            0.01,
        )
        .unwrap()
    }

    use ctrlgraph_core::FromParams;

    /// S7.1: the first call only copies x and zeroes the disturbance estimates; z, ψ entries of d̂_DNN are ignored.
    #[test]
    fn first_call_initialises_and_zpsi_are_ignored() {
        let mut kf = default_kf();
        let x = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8];
        let out = step(&mut kf, &x, &[0.3, 0.2, 9.0, 9.0], &[1.0; 4], 0.0);
        assert_eq!(&out[..8], &[0.0; 8]);
        assert_eq!(&out[8..], &x);
        // A constant measured force is tracked on x, y; the z and ψ entries stay near 0 whatever d_dnn says.
        let mut kf = default_kf();
        let mut o = [0.0; 16];
        for _ in 0..600 {
            o = step(&mut kf, &[0.0; 8], &[0.1, -0.2, 5.0, 5.0], &[0.0; 4], 0.0);
        }
        assert!(
            (o[0] - 0.1).abs() < 0.02 && (o[1] + 0.2).abs() < 0.02,
            "{o:?}"
        );
        assert!(o[2].abs() < 1e-3 && o[3].abs() < 1e-3, "{o:?}");
        assert!(o.iter().all(|v| v.is_finite()));
    }

    /// With the DNN measurement switched off (r_dnn = 1e3 N), a constant force is still recovered from the state
    /// alone, through G_d in Φ (sign and scale of Ξ); with the default r_dnn the pseudo-measurement "0" on the
    /// z axis dominates (S7.1: the z, ψ entries are pinned near 0).
    #[test]
    fn force_seen_through_the_dynamics() {
        use crate::quad::model::GAMMA;
        let mut pm = ParamMap::default();
        pm.set("r_dnn", ron::Value::Number(1e3.into()));
        let mut blind =
            AugmentedKalman::new(&AugmentedKalmanParams::from_params(&pm).unwrap(), 0.01).unwrap();
        let mut kf = default_kf();
        let (f, g) = discretise(0.0, &GAMMA, 0.01, Disc::Euler);
        let gd = gd_matrix(&g, &xi_diag(0.5, 0.0078));
        let d = V4::new(0.08, 0.0, 0.1, 0.0);
        let mut x = V8::zeros();
        let (mut o, mut ob) = ([0.0; 16], [0.0; 16]);
        for _ in 0..1500 {
            o = step(&mut kf, &x.into(), &[0.0; 4], &[0.0; 4], 0.0);
            ob = step(&mut blind, &x.into(), &[0.0; 4], &[0.0; 4], 0.0);
            x = f * x + gd * d;
        }
        assert!(
            (ob[0] - 0.08).abs() < 5e-3 && (ob[2] - 0.1).abs() < 5e-3,
            "{ob:?}"
        );
        assert!(o[2].abs() < 0.01 && o[0].abs() < 0.01, "{o:?}");
    }

    #[test]
    fn bad_parameters() {
        let mut r = Registry::new();
        register(&mut r);
        let mut p = ParamMap::default();
        p.set("r_dnn", ron::Value::Number(0.0.into()));
        p.set(
            "s_j",
            ron::Value::Seq(vec![ron::Value::Number(1.0.into()); 3]),
        );
        p.set("disc", ron::Value::String("rk4".into()));
        let e = match r
            .get("AugmentedKalman")
            .unwrap()
            .build(&p, &BuildCtx::for_tests(0.01))
        {
            Err(e) => e,
            Ok(_) => panic!("accepted"),
        };
        assert_eq!(e.len(), 3, "{e:?}");
    }
}
