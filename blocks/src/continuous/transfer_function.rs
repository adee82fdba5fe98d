//! `TransferFunction`: a single-input single-output rational transfer function num(s)/den(s), integrated by the
//! diagram's solver, or run as a discrete system (coefficients in z, or discretised by zero-order hold or
//! Tustin at the block's period).

use crate::generic::values::check_numbers;
use crate::ports::ports;
use crate::validate::positive;
use ctrlgraph_core::linearize::expm::zoh;
use ctrlgraph_core::{
    Block, BlockSpec, BuildCtx, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape,
    Tick,
};
use nalgebra::DMatrix;

ctrlgraph_core::params! {
    /// Parameters of [`TransferFunction`].
    pub struct TransferFunctionParams {
        /// Numerator coefficients in descending powers of s (of z with `dt`), e.g. [1.0, 2.0] for s + 2.
        num: Vec<f64>,
        /// Denominator coefficients in descending powers of s (of z with `dt`); the first must be non-zero and
        /// the degree at least that of `num`.
        den: Vec<f64>,
        /// The coefficients are in z, for a sampling period of `dt` seconds, which must be the block's period.
        dt: Option<f64> = None,
        /// Discretise the TF in s at the block's period: "zoh" (exact for inputs held over each tick) or
        /// "tustin" (bilinear).
        c2d: Option<String> = None,
    }
}

/// How the block runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Form {
    /// Continuous state, integrated by the diagram's solver: ẋ = A x + B u.
    Continuous,
    /// Discrete state, advanced once per tick in `update`: x⁺ = A x + B u.
    Discrete,
}

/// y = num/den · u, realised as ẋ (or x⁺) = A x + B u, y = C x + D u.
#[derive(Clone, Debug)]
pub struct TransferFunction {
    form: Form,
    /// n × n, row-major.
    a: Vec<f64>,
    /// n.
    b: Vec<f64>,
    /// n.
    c: Vec<f64>,
    d: f64,
    x: Vec<f64>,
    /// Scratch for the next discrete state, so `update` does not allocate.
    next: Vec<f64>,
}

/// The controllable canonical realisation of num/den (descending powers, `den[0]` ≠ 0, `num` no longer than
/// `den`), as scipy's `tf2ss`: with den normalised to s^n + a₁s^(n−1) + … + aₙ and num padded to b₀s^n + … + bₙ,
/// A has first row [−a₁ … −aₙ] and ones below the diagonal, B = e₁, C_i = b_i − a_i b₀, D = b₀.
pub fn canonical(num: &[f64], den: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, f64) {
    let n = den.len() - 1;
    let a0 = den[0];
    let a: Vec<f64> = den.iter().map(|x| x / a0).collect();
    let mut b = vec![0.0; n + 1 - num.len()];
    b.extend(num.iter().map(|x| x / a0));
    let mut am = DMatrix::zeros(n, n);
    for j in 0..n {
        am[(0, j)] = -a[j + 1];
    }
    for i in 1..n {
        am[(i, i - 1)] = 1.0;
    }
    let mut bm = DMatrix::zeros(n, 1);
    if n > 0 {
        bm[(0, 0)] = 1.0;
    }
    let cm = DMatrix::from_fn(1, n, |_, j| b[j + 1] - a[j + 1] * b[0]);
    (am, bm, cm, b[0])
}

/// Tustin (bilinear) discretisation at period `t`, as scipy's `cont2discrete(method="bilinear")`: with
/// M = I − A t/2, A_d = M⁻¹(I + A t/2), B_d = M⁻¹ B t, C_d = C M⁻¹, D_d = D + C B_d / 2. The discrete transfer
/// function is num/den with s = (2/t)(z − 1)/(z + 1). Refused, with the cause, when M is singular to working
/// precision: A then has an eigenvalue at s = 2/t, which Tustin maps to z = ∞.
#[allow(clippy::type_complexity)]
pub fn tustin(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: f64,
    t: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, f64), String> {
    let n = a.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let m = &id - a * (t / 2.0);
    singular_for_tustin(a, &m, t)?;
    let lu = m.clone().lu();
    let cause = || singular_message(a, t, 0.0);
    let ad = lu.solve(&(&id + a * (t / 2.0))).ok_or_else(cause)?;
    let bd = lu.solve(&(b * t)).ok_or_else(cause)?;
    let cd = m
        .transpose()
        .lu()
        .solve(&c.transpose())
        .ok_or_else(cause)?
        .transpose();
    let dd = d + (c * &bd)[(0, 0)] / 2.0;
    Ok((ad, bd, cd, dd))
}

/// M = I − A t/2 with σ_min ≤ 1e-10·σ_max: solving with it would lose more than ten digits, and the pole that
/// makes it so maps to a huge (or infinite) z, so the "discretisation" is not one.
fn singular_for_tustin(a: &DMatrix<f64>, m: &DMatrix<f64>, t: f64) -> Result<(), String> {
    let sv = m.clone().svd(false, false).singular_values;
    let smax = sv.max();
    let smin = sv.min();
    if sv.is_empty() || smin > 1e-10 * smax {
        return Ok(());
    }
    Err(singular_message(
        a,
        t,
        if smax > 0.0 { smin / smax } else { 0.0 },
    ))
}

/// The cause, in numbers: the eigenvalue of A (a pole of the transfer function) nearest 2/t.
fn singular_message(a: &DMatrix<f64>, t: f64, ratio: f64) -> String {
    let at = 2.0 / t;
    let pole = a
        .complex_eigenvalues()
        .iter()
        .copied()
        .min_by(|p, q| {
            let dist = |z: &nalgebra::Complex<f64>| (z.re - at).hypot(z.im);
            dist(p).total_cmp(&dist(q))
        })
        .map(|z| {
            // Nine decimals: the root finder's last bits (100.00000000000001) say nothing.
            let r = |x: f64| (x * 1e9).round() / 1e9;
            if r(z.im) == 0.0 {
                format!("{}", r(z.re))
            } else {
                let sign = if z.im < 0.0 { '-' } else { '+' };
                format!("{} {sign} {}i", r(z.re), r(z.im.abs()))
            }
        })
        .unwrap_or_else(|| "?".into());
    format!(
        "the matrix (I − T/2·A) is singular (σ_min/σ_max = {ratio:.1e}) because A has an eigenvalue at s = {pole}, \
         a pole of the transfer function at 2/T = {at} for T = {t} s: Tustin maps s = 2/T to z = ∞"
    )
}

/// Checks `num` and `den` and returns them with `num`'s leading zeros dropped.
fn polynomials(
    num: &[f64],
    den: &[f64],
    errs: &mut Vec<ParamError>,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let mut ok = true;
    for (name, p, example) in [
        ("num", num, "num: [1.0]"),
        ("den", den, "den: [1.0, 2.0] for s + 2"),
    ] {
        if p.is_empty() {
            errs.push(
                ParamError::new(name, format!("`{name}` is empty")).hint(format!(
                    "give the coefficients in descending powers of s, e.g. {example}"
                )),
            );
            ok = false;
        } else if let Err(e) = check_numbers(name, p, false) {
            errs.push(e);
            ok = false;
        }
    }
    if !ok {
        return None;
    }
    if den[0] == 0.0 {
        errs.push(
            ParamError::new(
                "den",
                "the leading coefficient of `den` is 0: it must be non-zero",
            )
            .hint("drop leading zeros: the first coefficient multiplies the highest power of s"),
        );
        return None;
    }
    // Leading zeros of the numerator only hide its true degree.
    let first = num.iter().position(|x| *x != 0.0).unwrap_or(num.len() - 1);
    let num = num[first..].to_vec();
    if num.len() > den.len() {
        errs.push(
            ParamError::new(
                "num",
                format!(
                    "the transfer function is improper: `num` has degree {} but `den` has degree {}",
                    num.len() - 1,
                    den.len() - 1
                ),
            )
            .hint(
                "a causal block needs deg num ≤ deg den; add poles far beyond the bandwidth (e.g. multiply \
                 `den` by τs + 1 with a small τ), or use a Derivative block for s",
            ),
        );
        return None;
    }
    Some((num, den.to_vec()))
}

impl TransferFunction {
    /// Checks the parameters; a discrete form is checked against (and discretised at) the block's period.
    pub fn new(p: TransferFunctionParams, ctx: &BuildCtx) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let polys = polynomials(&p.num, &p.den, &mut errs);
        let period = ctx.period;
        let method = match p.c2d.as_deref() {
            None => None,
            Some(m @ ("zoh" | "tustin")) => Some(m),
            Some(other) => {
                errs.push(
                    ParamError::new("c2d", format!("unknown discretisation `{other}`"))
                        .hint("use \"zoh\" (zero-order hold) or \"tustin\" (bilinear), or leave `c2d` out"),
                );
                None
            }
        };
        if let Some(dt) = p.dt {
            positive("dt", dt, &mut errs);
            if dt > 0.0 && dt.is_finite() && (dt - period).abs() > 1e-9 * period {
                errs.push(
                    ParamError::new(
                        "dt",
                        format!("`dt` is {dt} s but the block runs every {period} s"),
                    )
                    .hint(format!(
                        "coefficients in z hold for one sampling period: run the block every {dt} s (its \
                         `every` × the diagram's `period`), or write dt: {period} with coefficients for it"
                    )),
                );
            }
        }
        if p.dt.is_some() && p.c2d.is_some() {
            errs.push(
                ParamError::block("`dt` and `c2d` are both given").hint(
                    "`dt` says num/den are already in z; `c2d` discretises a TF in s at the block's period: \
                     keep one",
                ),
            );
        }
        let (Some((num, den)), true) = (polys, errs.is_empty()) else {
            return Err(errs);
        };
        let (a, b, c, d) = canonical(&num, &den);
        let (form, (a, b, c, d)) = match (p.dt, method) {
            (Some(_), _) => (Form::Discrete, (a, b, c, d)),
            (None, None) => (Form::Continuous, (a, b, c, d)),
            (None, Some(m)) => {
                let discrete = if m == "zoh" {
                    zoh(&a, &b, period).map(|(ad, bd)| (ad, bd, c, d))
                } else {
                    match tustin(&a, &b, &c, d, period) {
                        Ok(disc) => Some(disc),
                        Err(cause) => {
                            return Err(vec![ParamError::new(
                                "c2d",
                                format!(
                                    "`tustin` discretisation at the block's period {period} s failed: {cause}"
                                ),
                            )
                            .hint(
                                "move that pole (check `den`), change the period so 2/T is not a pole, or use \
                                 c2d: \"zoh\"",
                            )]);
                        }
                    }
                };
                let Some(disc) = discrete.filter(|(a, b, c, d)| {
                    a.iter()
                        .chain(b.iter())
                        .chain(c.iter())
                        .all(|x| x.is_finite())
                        && d.is_finite()
                }) else {
                    return Err(vec![ParamError::new(
                        "c2d",
                        format!("`{m}` discretisation at the block's period {period} s failed"),
                    )
                    .hint(if m == "zoh" {
                        "the poles are too fast for this period (e^(pole·T) overflows); check `den` or run \
                         the block faster"
                    } else {
                        "Tustin maps a pole at s = 2/T to infinity; change the period or use \"zoh\""
                    })]);
                };
                (Form::Discrete, disc)
            }
        };
        let n = a.nrows();
        // nalgebra is column-major; the block and `Jacobian` are row-major.
        let a = a.transpose().as_slice().to_vec();
        let mut tf = TransferFunction {
            form,
            a,
            b: b.as_slice().to_vec(),
            c: c.as_slice().to_vec(),
            d,
            x: vec![0.0; n],
            next: vec![0.0; n],
        };
        tf.reset();
        Ok(tf)
    }

    /// A, B, C, D as a [`Jacobian`] (the block's own, discrete or continuous).
    fn realisation(&self) -> Jacobian {
        let mut j = Jacobian::zeros(self.x.len(), 1, 1);
        j.a.copy_from_slice(&self.a);
        j.b.copy_from_slice(&self.b);
        j.c.copy_from_slice(&self.c);
        j.d[0] = self.d;
        j
    }

    /// out = A x + B u.
    #[inline]
    fn dynamics(&self, x: &[f64], u: f64, out: &mut [f64]) {
        let n = x.len();
        for (i, o) in out.iter_mut().enumerate() {
            let row = &self.a[i * n..(i + 1) * n];
            *o = row.iter().zip(x).map(|(a, x)| a * x).sum::<f64>() + self.b[i] * u;
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl TransferFunction {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for TransferFunction {
    fn spec(&self) -> BlockSpec {
        let mut u = PortSpec::input("u", Shape::SCALAR).doc("input");
        // Strictly proper (D = 0): `output` reads only the state, so the block may close a loop.
        if self.d == 0.0 {
            u = u.no_feedthrough();
        }
        BlockSpec {
            inputs: ports![Self::IN_U => u],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::SCALAR).doc("num/den applied to u: C x + D u"),
            ],
        }
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let cx: f64 = self.c.iter().zip(&self.x).map(|(c, x)| c * x).sum();
        let du = if self.d == 0.0 {
            0.0
        } else {
            self.d * u.scalar(Self::IN_U)
        };
        y.set_scalar(Self::OUT_Y, cx + du);
    }
    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        if self.form == Form::Discrete {
            let mut next = std::mem::take(&mut self.next);
            self.dynamics(&self.x, u.scalar(Self::IN_U), &mut next);
            self.next = std::mem::replace(&mut self.x, next);
        }
    }
    fn has_update(&self) -> bool {
        self.form == Form::Discrete && !self.x.is_empty()
    }
    fn reset(&mut self) {
        self.x.fill(0.0);
    }
    fn state_len(&self) -> usize {
        match self.form {
            Form::Discrete => self.x.len(),
            Form::Continuous => 0,
        }
    }
    fn read_state(&self, x: &mut [f64]) {
        if self.form == Form::Discrete {
            x.copy_from_slice(&self.x);
        }
    }
    fn write_state(&mut self, x: &[f64]) {
        if self.form == Form::Discrete {
            self.x.copy_from_slice(x);
        }
    }
    /// The discrete forms' own A, B, C, D. The continuous form has no discrete state to show (`None`).
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<Jacobian> {
        (self.form == Form::Discrete).then(|| self.realisation())
    }
    /// The continuous form's A, B, C, D (the realisation it integrates).
    fn cont_jacobian(&self, _: &Tick, _: &Inputs) -> Option<Jacobian> {
        (self.form == Form::Continuous).then(|| self.realisation())
    }
    fn cont_len(&self) -> usize {
        match self.form {
            Form::Continuous => self.x.len(),
            Form::Discrete => 0,
        }
    }
    fn read_cont(&self, x: &mut [f64]) {
        if self.form == Form::Continuous {
            x.copy_from_slice(&self.x);
        }
    }
    fn write_cont(&mut self, x: &[f64]) {
        if self.form == Form::Continuous {
            self.x.copy_from_slice(x);
        }
    }
    fn derivatives(&self, _tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        if self.form == Form::Continuous {
            self.dynamics(&self.x, u.scalar(Self::IN_U), dx);
        }
    }
}

/// Registers `TransferFunction`.
pub fn register(r: &mut Registry) {
    r.register::<TransferFunctionParams, TransferFunction, _>(
        "TransferFunction",
        "continuous",
        "A SISO transfer function y/u = num(s)/den(s), coefficients in descending powers (den: [1.0, 2.0, 5.0] \
         is s² + 2s + 5); it must be proper (deg num ≤ deg den) with a non-zero leading `den` coefficient. By \
         default it is continuous: realised in controllable canonical form (as scipy's tf2ss) with deg den \
         continuous states, integrated by the diagram's solver from x = 0. `c2d: \"zoh\"` or `\"tustin\"` \
         discretises it at the block's period (`every` × base period) and `dt: T` reads num/den as a TF in z \
         for period T (which must be the block's period); both then run as a discrete state-space advanced \
         once per tick. `u` feeds through only when the (discrete) D is non-zero, i.e. the TF is biproper.",
        "num: [1.0], den: [0.1, 1.0]",
        TransferFunction::new,
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use crate::generic::testutil::{assert_close, v, Harness};
    use ctrlgraph_core::{Block, Inputs};

    /// Largest difference between simulated outputs and `f(t)` at t = k·h.
    fn max_err(ys: &[Vec<f64>], h: f64, f: impl Fn(f64) -> f64) -> f64 {
        ys.iter()
            .enumerate()
            .map(|(k, y)| (y[0] - f(k as f64 * h)).abs())
            .fold(0.0, f64::max)
    }

    fn continuous(params: &str) -> Box<dyn Block> {
        build_at("TransferFunction", params, 0.01).unwrap()
    }

    #[test]
    fn first_order_step_response() {
        // 2/(0.5 s + 1) = 4/(s + 2): y = 2(1 − e^(−2t)).
        let mut b = continuous("num: [2], den: [0.5, 1]");
        assert_eq!((b.cont_len(), b.state_len()), (1, 0));
        assert!(!b.has_update());
        assert!(!b.spec().inputs[0].feedthrough);
        let ys = simulate(&mut *b, |_| vec![1.0], 1, 1e-3, 3000);
        assert!(max_err(&ys, 1e-3, |t| 2.0 * (1.0 - (-2.0 * t).exp())) < 1e-11);
    }

    #[test]
    fn second_order_step_response() {
        // ω²/(s² + 2ζωs + ω²), ζ = 0.3, ω = 4: y = 1 − e^(−ζωt)(cos ω_d t + ζ/√(1 − ζ²) sin ω_d t).
        let (z, w) = (0.3f64, 4.0f64);
        let mut b = continuous(&format!(
            "num: [{}], den: [1, {}, {}]",
            w * w,
            2.0 * z * w,
            w * w
        ));
        assert_eq!(b.cont_len(), 2);
        let ys = simulate(&mut *b, |_| vec![1.0], 1, 1e-3, 4000);
        let wd = w * (1.0 - z * z).sqrt();
        let exact = |t: f64| {
            1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
        };
        assert!(max_err(&ys, 1e-3, exact) < 1e-10);
    }

    #[test]
    fn biproper_feeds_through() {
        // (s + 3)/(s + 1) = 1 + 2/(s + 1): y = 1 + 2(1 − e^(−t)) = 3 − 2e^(−t) for a unit step; D = 1.
        let mut b = continuous("num: [1, 3], den: [1, 1]");
        assert!(b.spec().inputs[0].feedthrough);
        let ys = simulate(&mut *b, |_| vec![1.0], 1, 1e-3, 2000);
        assert!(max_err(&ys, 1e-3, |t| 3.0 - 2.0 * (-t).exp()) < 1e-11);
        // Leading zeros of num change nothing; a static gain has no state.
        let b = continuous("num: [0, 0, 5], den: [1, 1]");
        assert!(!b.spec().inputs[0].feedthrough);
        let mut b = continuous("num: [6], den: [2]");
        assert_eq!(b.cont_len(), 0);
        assert_close(&simulate(&mut *b, |_| vec![1.5], 1, 0.1, 1)[1], &[4.5]);
    }

    #[test]
    fn zoh_of_a_first_order_lag_is_exact() {
        // 1/(s + a) held at T: pole e^(−aT), gain (1 − e^(−aT))/a; the step response at the ticks is
        // (1 − e^(−akT))/a.
        let (a, t) = (3.0f64, 0.1f64);
        let b = build_at(
            "TransferFunction",
            &format!("num: [1], den: [1, {a}], c2d: \"zoh\""),
            t,
        )
        .unwrap();
        assert_eq!((b.state_len(), b.cont_len()), (1, 0));
        let mut h = Harness::from_block(b, &[v(1)]).unwrap();
        assert!(!h.feedthrough(0));
        let j = h.block.jacobian(&TICK, &Inputs::new(&[], &[])).unwrap();
        assert_close(&j.a, &[(-a * t).exp()]);
        assert_close(&j.b, &[(1.0 - (-a * t).exp()) / a]);
        assert_close(&[j.c[0], j.d[0]], &[1.0, 0.0]);
        let y = h.run(&[&[1.0; 20]], 20);
        let want: Vec<f64> = (0..20)
            .map(|k| (1.0 - (-a * k as f64 * t).exp()) / a)
            .collect();
        assert_close(&y[0], &want);
    }

    #[test]
    fn zoh_of_a_second_order_system_samples_its_step_response() {
        // A held step is exactly a step: the ZOH model's output at the ticks is the continuous step response.
        let (z, w, t) = (0.3f64, 4.0f64, 0.05f64);
        let b = build_at(
            "TransferFunction",
            &format!(
                "num: [{}], den: [1, {}, {}], c2d: \"zoh\"",
                w * w,
                2.0 * z * w,
                w * w
            ),
            t,
        )
        .unwrap();
        let mut h = Harness::from_block(b, &[v(1)]).unwrap();
        let y = h.run(&[&[1.0; 40]], 40);
        let wd = w * (1.0 - z * z).sqrt();
        for (k, y) in y[0].iter().enumerate() {
            let tk = k as f64 * t;
            let exact = 1.0
                - (-z * w * tk).exp()
                    * ((wd * tk).cos() + z / (1.0 - z * z).sqrt() * (wd * tk).sin());
            assert!((y - exact).abs() < 1e-13, "k = {k}: {y} vs {exact}");
        }
    }

    #[test]
    fn tustin_of_a_first_order_lag() {
        // 1/(s + 1) with s = (2/T)(z − 1)/(z + 1): g (z + 1)/(z − p), g = T/(2 + T), p = (2 − T)/(2 + T); its
        // impulse response is g, g(1 + p), g(1 + p)p, g(1 + p)p², …
        let t = 0.2f64;
        let b = build_at(
            "TransferFunction",
            "num: [1], den: [1, 1], c2d: \"tustin\"",
            t,
        )
        .unwrap();
        let mut h = Harness::from_block(b, &[v(1)]).unwrap();
        assert!(
            h.feedthrough(0),
            "Tustin makes a strictly proper TF biproper"
        );
        let (g, p) = (t / (2.0 + t), (2.0 - t) / (2.0 + t));
        let j = h.block.jacobian(&TICK, &Inputs::new(&[], &[])).unwrap();
        assert_close(&j.a, &[p]);
        assert_close(&[j.d[0]], &[g]);
        let mut u = vec![0.0; 6];
        u[0] = 1.0;
        let y = h.run(&[&u], 6);
        let want: Vec<f64> = (0..6i32)
            .map(|k| {
                if k == 0 {
                    g
                } else {
                    g * (1.0 + p) * p.powi(k - 1)
                }
            })
            .collect();
        assert_close(&y[0], &want);
    }

    #[test]
    fn discrete_coefficients_in_z() {
        // (0.5 z)/(z − 0.8) = 0.5 + 0.4/(z − 0.8): impulse response 0.5, 0.4, 0.32, 0.256.
        let b = build_at(
            "TransferFunction",
            "num: [0.5, 0], den: [1, -0.8], dt: 0.1",
            0.1,
        )
        .unwrap();
        let mut h = Harness::from_block(b, &[v(1)]).unwrap();
        assert!(h.feedthrough(0));
        assert_close(
            &h.run(&[&[1.0, 0.0, 0.0, 0.0]], 4)[0],
            &[0.5, 0.4, 0.32, 0.256],
        );
        // 1/(z − 0.5): one tick of delay, then 0.5^(k − 1).
        let b = build_at("TransferFunction", "num: [1], den: [1, -0.5], dt: 0.1", 0.1).unwrap();
        let mut h = Harness::from_block(b, &[v(1)]).unwrap();
        assert!(!h.feedthrough(0));
        assert_close(
            &h.run(&[&[1.0, 0.0, 0.0, 0.0]], 4)[0],
            &[0.0, 1.0, 0.5, 0.25],
        );
        h.block.write_state(&[2.0]);
        let mut x = [0.0];
        h.block.read_state(&mut x);
        assert_eq!(x, [2.0]);
    }

    #[test]
    fn bad_polynomials_are_explained() {
        let e = build_err("TransferFunction", "num: [1, 0, 0], den: [1, 1]");
        assert!(
            e.contains(
                "num: the transfer function is improper: `num` has degree 2 but `den` has degree 1"
            ),
            "{e}"
        );
        let e = build_err("TransferFunction", "num: [1], den: [0, 1]");
        assert!(
            e.contains("den: the leading coefficient of `den` is 0"),
            "{e}"
        );
        let e = build_err("TransferFunction", "num: [], den: []");
        assert!(e.contains("num: `num` is empty"), "{e}");
        assert!(e.contains("den: `den` is empty"), "{e}");
        let e = build_err("TransferFunction", "num: [NaN], den: [1, inf]");
        assert!(e.contains("num: `num` is NaN"), "{e}");
        assert!(e.contains("den: `den` has inf at element 1"), "{e}");
    }

    #[test]
    fn bad_discrete_settings_are_explained() {
        let e = build_err(
            "TransferFunction",
            "num: [1], den: [1, 1], dt: 0.01, c2d: \"zoh\"",
        );
        assert!(e.contains("-: `dt` and `c2d` are both given"), "{e}");
        let e = build_err("TransferFunction", "num: [1], den: [1, 1], dt: 0.02");
        assert!(
            e.contains("dt: `dt` is 0.02 s but the block runs every 0.01 s"),
            "{e}"
        );
        let e = build_err("TransferFunction", "num: [1], den: [1, 1], dt: -1");
        assert!(e.contains("`dt` must be a positive number, got -1"), "{e}");
        let e = build_err("TransferFunction", "num: [1], den: [1, 1], c2d: \"euler\"");
        assert!(e.contains("c2d: unknown discretisation `euler`"), "{e}");
        // A pole at s = 2/T is where Tustin is singular: 4 at T = 0.5.
        let e = build_at(
            "TransferFunction",
            "num: [1], den: [1, -4], c2d: \"tustin\"",
            0.5,
        )
        .err()
        .expect("a pole at 2/T must be refused");
        assert_eq!(e[0].param.as_deref(), Some("c2d"));
        assert!(e[0]
            .message
            .contains("`tustin` discretisation at the block's period 0.5 s failed"));
    }

    const TICK: ctrlgraph_core::Tick = ctrlgraph_core::Tick {
        index: 0,
        t: 0.0,
        dt: 0.01,
    };
}
