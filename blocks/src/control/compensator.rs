//! `Compensator`: the disturbance compensation of Architecture 2 (S7.3–S7.4, seed eq 21–22). From the filter's
//! disturbance estimate `d̂_a` and its derivative `d̂_b` (S7.1) it forms
//! `u_dist = K_com(α d̂_a + ϱ d̂_b)` (law "pd", default) or the literal OCR reading
//! `u_dist = α K_com d̂_a + ϱ(d̂_a + T d̂_b)` (law "literal", S7.4). `K_com = −Ξ` by default (S7.3 run-time rule);
//! `kcom: "dc"` evaluates the discrete DC-gain formula of S7.3 once, at build time, for a given gain K at ψ = 0.

use crate::ports::ports;
use crate::quad::model::{discretise, gd_matrix, v4, xi_diag, M4, M48, M8, M84, V4};
use crate::validate::{disc_param, finish, finite, gamma_param, positive, row, row_count};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick, Tunable,
};

ctrlgraph_core::params! {
    /// Parameters of `Compensator` (defaults: the RLQR row of S7.4).
    pub struct CompensatorParams {
        /// α of eq 22 (S7.4: RLQR 0.25, LQR 0.4, PID 0.06, FL 0.05).
        alpha: f64 = 0.25,
        /// ϱ of eq 22 (S7.4: RLQR 0.01, LQR 0.001, PID 0.00025, FL 0.001).
        rho: f64 = 0.01,
        /// "pd": u = K_com(α d̂_a + ϱ d̂_b) (default, S7.4); "literal": u = α K_com d̂_a + ϱ(d̂_a + T d̂_b).
        law: String = "pd".to_string(),
        /// "xi": K_com = −Ξ (default, S7.3 run-time rule); "dc": the S7.3 DC-gain formula for the gain `k`.
        kcom: String = "xi".to_string(),
        /// Gain K (u = Kx) as 4 rows of 8 numbers, used only with `kcom: "dc"`.
        k: Vec<Vec<f64>> = vec![],
        /// Mass in kg (Ξ, S1).
        mass: f64 = 0.5,
        /// Yaw inertia in kg·m² (Ξ, S1).
        iz: f64 = 0.0078,
        /// Model γ for F, G in the DC-gain formula (S1).
        gamma: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
        /// Discretisation for the DC-gain formula, "euler" or "zoh" (S2.3).
        disc: String = "euler".to_string(),
        /// Unit tag of `u_dist`: "accel" (added to u = Kx or to v of eq 18) or "cmd" (added to the PID's direct
        /// command ν = w + u_dist, S7.4 table). The numbers are the same.
        units: String = "accel".to_string(),
    }
}

/// The two readings of eq 22 (S7.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CompLaw {
    /// `K_com(α d̂_a + ϱ d̂_b)`.
    Pd,
    /// `α K_com d̂_a + ϱ(d̂_a + T d̂_b)`.
    Literal,
}

/// The discrete DC-gain compensation matrix of S7.3 for `u = Kx + u_dist`:
/// `K_com = −[C(I − F − GK)⁻¹G]⁻¹ C(I − F − GK)⁻¹G_d`, `C = [0 I₄]`. `None` when `I − F − GK` or
/// `C(I − F − GK)⁻¹G` is singular (e.g. a gain without position feedback).
pub fn kcom_dc(f: &M8, g: &M84, gd: &M84, k: &M48) -> Option<M4> {
    let m = (M8::identity() - f - g * k).try_inverse()?;
    let cmg: M4 = (m * g).fixed_rows::<4>(4).into_owned();
    let cmgd: M4 = (m * gd).fixed_rows::<4>(4).into_owned();
    let k = -(cmg.try_inverse()? * cmgd);
    k.iter().all(|v| v.is_finite()).then_some(k)
}

/// Eq 22 compensation (S7.3–S7.4).
#[derive(Clone, Debug)]
pub struct Compensator {
    kcom: M4,
    alpha: f64,
    rho: f64,
    law: CompLaw,
    period: f64,
    unit: &'static str,
}

impl Compensator {
    /// Builds the compensator for block period `period` (the T of the literal law and of the DC formula).
    pub fn new(p: &CompensatorParams, period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        positive("mass", p.mass, &mut errs);
        positive("iz", p.iz, &mut errs);
        positive("period", period, &mut errs);
        finite("alpha", p.alpha, &mut errs);
        finite("rho", p.rho, &mut errs);
        let gamma = gamma_param("gamma", &p.gamma, &mut errs);
        let disc = disc_param(&p.disc, &mut errs);
        let law = match p.law.as_str() {
            "pd" => CompLaw::Pd,
            "literal" => CompLaw::Literal,
            other => {
                errs.push(
                    ParamError::new("law", format!("unknown compensation law `{other}`"))
                        .hint("use \"pd\" or \"literal\" (S7.4)"),
                );
                CompLaw::Pd
            }
        };
        let unit = match p.units.as_str() {
            "accel" => "accel",
            "cmd" => "cmd",
            other => {
                errs.push(
                    ParamError::new("units", format!("unknown unit `{other}`"))
                        .hint("use \"accel\" (RLQR, LQR, FL) or \"cmd\" (PID direct)"),
                );
                "accel"
            }
        };
        let xi = xi_diag(p.mass, p.iz);
        let mut kcom = -M4::from_diagonal(&xi);
        match p.kcom.as_str() {
            "xi" => {
                if !p.k.is_empty() {
                    errs.push(
                        ParamError::new("k", "`k` is only used with `kcom: \"dc\"`")
                            .hint("remove `k`, or set `kcom: \"dc\"`"),
                    );
                }
            }
            "dc" => {
                let mut k = M48::zeros();
                let mut ok = row_count::<4>(
                    "k",
                    &p.k,
                    "write K (u = Kx) as 4 rows of 8 numbers",
                    &mut errs,
                );
                // The rows present are checked even when their number is wrong, to report them all at once.
                for (i, r) in p.k.iter().enumerate().take(4) {
                    match row::<8>("k", i, r, &mut errs) {
                        Some(r) => {
                            for (j, v) in r.iter().enumerate() {
                                k[(i, j)] = *v;
                            }
                        }
                        None => ok = false,
                    }
                }
                if ok && errs.is_empty() {
                    let (f, g) = discretise(0.0, &gamma, period, disc);
                    match kcom_dc(&f, &g, &gd_matrix(&g, &xi), &k) {
                        Some(m) => kcom = m,
                        None => errs.push(
                            ParamError::new("k", "the S7.3 DC-gain formula is singular for this `k`")
                                .hint("K needs position feedback on every axis (C(I − F − GK)⁻¹G invertible); \
                                       or use `kcom: \"xi\"`"),
                        ),
                    }
                }
            }
            other => errs.push(
                ParamError::new("kcom", format!("unknown K_com choice `{other}`"))
                    .hint("use \"xi\" (K_com = −Ξ) or \"dc\" (S7.3 formula for `k`)"),
            ),
        }
        finish(errs, || Compensator {
            kcom,
            alpha: p.alpha,
            rho: p.rho,
            law,
            period,
            unit,
        })
    }

    /// The compensation matrix in use.
    pub fn kcom(&self) -> &M4 {
        &self.kcom
    }

    /// `u_dist` for estimates `(d̂_a, d̂_b)` (S7.4).
    #[inline]
    pub fn law(&self, da: &V4, db: &V4) -> V4 {
        match self.law {
            CompLaw::Pd => self.kcom * (da * self.alpha + db * self.rho),
            CompLaw::Literal => self.kcom * da * self.alpha + (da + db * self.period) * self.rho,
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl Compensator {
    /// Input `d_hat`.
    const IN_D_HAT: usize = 0;
    /// Input `dd_hat`.
    const IN_DD_HAT: usize = 1;
    /// Output `u_dist`.
    const OUT_U_DIST: usize = 0;
}

impl Block for Compensator {
    /// The law's weights α and ϱ.
    fn tunables(&self) -> Vec<Tunable> {
        vec![
            Tunable::new("alpha", &[self.alpha]),
            Tunable::new("rho", &[self.rho]),
        ]
    }
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        match name {
            "alpha" => self.alpha = value[0],
            _ => self.rho = value[0],
        }
        Ok(())
    }
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![
                Self::IN_D_HAT => PortSpec::input("d_hat", Shape::vector(4))
                    .unit("force")
                    .doc("disturbance estimate d̂_a"),
                Self::IN_DD_HAT => PortSpec::input("dd_hat", Shape::vector(4))
                    .unit("force")
                    .doc("disturbance-derivative estimate d̂_b"),
            ],
            outputs: ports![
                Self::OUT_U_DIST => PortSpec::output("u_dist", Shape::vector(4))
                    .unit(self.unit)
                    .doc("compensation u_dist (eq 22)"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let ud = self.law(&v4(u.get(Self::IN_D_HAT)), &v4(u.get(Self::IN_DD_HAT)));
        y.set(Self::OUT_U_DIST, ud.as_slice());
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Compensator`.
pub fn register(r: &mut Registry) {
    r.register::<CompensatorParams, Compensator, _>(
        "Compensator",
        "control",
        "Disturbance compensation of Architecture 2 (S7.3–S7.4, eq 21–22): u_dist = K_com(α d̂_a + ϱ d̂_b) \
         (law \"pd\") or α K_com d̂_a + ϱ(d̂_a + T d̂_b) (law \"literal\"); K_com = −Ξ (kcom \"xi\") or the discrete \
         DC-gain formula −[C(I−F−GK)⁻¹G]⁻¹C(I−F−GK)⁻¹G_d for a gain `k` (kcom \"dc\", evaluated once at ψ = 0). \
         Insert u_dist into u = Kx + u_dist (RLQR, LQR), v of eq 18 (FL, units \"accel\") or the PID's direct \
         command ν = w + u_dist (units \"cmd\").",
        "",
        |p, ctx| Compensator::new(&p, ctx.period),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quad::model::GAMMA;
    use ctrlgraph_core::{BuildCtx, FromParams, ParamMap};

    fn build(text: &str) -> Result<Compensator, Vec<ParamError>> {
        let p = ctrlgraph_core::registry::parse_param_text(text).unwrap();
        Compensator::new(&CompensatorParams::from_params(&p).unwrap(), 0.01)
    }

    /// S7.4: both readings of eq 22 on hand-computed numbers.
    #[test]
    fn pd_and_literal_laws() {
        let c = build("").unwrap();
        let da = V4::new(0.1, -0.2, 0.0, 0.001);
        let db = V4::new(1.0, 0.5, 0.0, 0.0);
        let u = c.law(&da, &db);
        // −2(0.25·0.1 + 0.01·1) = −0.07; −2(−0.05 + 0.005) = 0.09; ψ: −(1/0.0078)(0.25e-3)
        assert!((u[0] + 0.07).abs() < 1e-15 && (u[1] - 0.09).abs() < 1e-15);
        assert!((u[3] + 0.25e-3 / 0.0078).abs() < 1e-12);
        let c = build("law: \"literal\", alpha: 0.4, rho: 0.001").unwrap();
        let u = c.law(&da, &db);
        // 0.4·(−2)(0.1) + 0.001(0.1 + 0.01·1) = −0.08 + 0.00011
        assert!((u[0] - (-0.08 + 0.00011)).abs() < 1e-15, "{}", u[0]);
    }

    /// S7.3: the DC formula for an LQR-like gain is −Ξ; a gain without position feedback is rejected.
    #[test]
    fn dc_option_and_errors() {
        let (f, g) = discretise(0.0, &GAMMA, 0.01, crate::quad::model::Disc::Euler);
        let gd = gd_matrix(&g, &xi_diag(0.5, 0.0078));
        let mut k = M48::zeros();
        for j in 0..4 {
            k[(j, j)] = -3.0;
            k[(j, j + 4)] = -2.0;
        }
        let kc = kcom_dc(&f, &g, &gd, &k).unwrap();
        assert!((kc + M4::from_diagonal(&xi_diag(0.5, 0.0078))).abs().max() < 1e-9);
        let rows =
            "[[-3,0,0,0,-2,0,0,0],[0,-3,0,0,0,-2,0,0],[0,0,-3,0,0,0,-2,0],[0,0,0,-3,0,0,0,-2]]";
        let c = build(&format!("kcom: \"dc\", k: {rows}")).unwrap();
        assert!((c.kcom() - kc).abs().max() < 1e-12);
        let e = build("kcom: \"dc\", k: [[-1,0,0,0,0,0,0,0],[0,-1,0,0,0,0,0,0],[0,0,-1,0,0,0,0,0],[0,0,0,-1,0,0,0,0]]")
            .err()
            .unwrap();
        assert!(e[0].message.contains("singular"), "{e:?}");
        let e = build("kcom: \"dc\"").err().unwrap();
        assert_eq!(e[0].message, "`k` must have 4 rows, got 0");
        let e = build("kcom: \"xx\", law: \"p\", units: \"N\"")
            .err()
            .unwrap();
        assert_eq!(e.len(), 3, "{e:?}");
        let e = build("k: [[1]]").err().unwrap();
        assert!(e[0].message.contains("only used"), "{e:?}");
    }

    #[test]
    fn unit_tag_follows_units() {
        let mut r = Registry::new();
        register(&mut r);
        let mut p = ParamMap::default();
        p.set("units", ron::Value::String("cmd".into()));
        let b = r
            .get("Compensator")
            .unwrap()
            .build(&p, &BuildCtx::for_tests(0.01))
            .ok()
            .unwrap();
        assert_eq!(b.spec().outputs[0].unit, Some("cmd"));
    }
}
