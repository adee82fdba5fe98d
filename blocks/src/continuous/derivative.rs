//! `Derivative`: the filtered derivative s/(τs + 1), element-wise, integrated by the diagram's solver.

use crate::generic::values::same_shape_ports;
use crate::ports::ports;
use crate::validate::positive;
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Shape, Tick};

ctrlgraph_core::params! {
    /// Parameters of [`Derivative`].
    pub struct DerivativeParams {
        /// Filter time constant τ in seconds (> 0): the derivative is followed by a first-order lag 1/(τs + 1).
        tau: f64 = 0.01,
    }
}

/// y = s/(τs + 1) u per element: ẋ = (u − x)/τ, y = (u − x)/τ, x(0) = 0.
#[derive(Clone, Debug)]
pub struct Derivative {
    tau: f64,
    shape: Option<Shape>,
    /// The lagged input x (one per element, sized once the shape is known).
    x: Vec<f64>,
}

impl Derivative {
    /// Checks the parameters.
    pub fn new(p: DerivativeParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        positive("tau", p.tau, &mut errs);
        if let Some(e) = errs.pop() {
            return Err(vec![e.hint(
                "τ sets the filter's bandwidth 1/τ; take it well below the period of the signal you \
                 differentiate, e.g. tau: 0.01",
            )]);
        }
        Ok(Derivative {
            tau: p.tau,
            shape: None,
            x: Vec::new(),
        })
    }
}

/// Port indices (see [`crate::ports`]).
impl Derivative {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Derivative {
    fn spec(&self) -> BlockSpec {
        let (u, y) = same_shape_ports(self.shape);
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal to differentiate")],
            outputs: ports![Self::OUT_Y => y.doc("filtered derivative (u − x)/τ")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = inputs[Self::IN_U];
        // Only (re)size when the shape changes, so inferring twice keeps the state.
        if self.shape != Some(s) {
            self.shape = Some(s);
            self.x = vec![0.0; s.len()];
        }
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        for ((o, u), x) in out.iter_mut().zip(u.get(Self::IN_U)).zip(&self.x) {
            *o = (u - x) / self.tau;
        }
    }
    /// The state is continuous: the solver advances it, `update` has nothing to do.
    fn has_update(&self) -> bool {
        false
    }
    fn reset(&mut self) {
        self.x.fill(0.0);
    }
    fn cont_len(&self) -> usize {
        self.x.len()
    }
    fn read_cont(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn write_cont(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    fn derivatives(&self, _tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        for ((d, u), x) in dx.iter_mut().zip(u.get(Self::IN_U)).zip(&self.x) {
            *d = (u - x) / self.tau;
        }
    }
}

/// Registers `Derivative`.
pub fn register(r: &mut Registry) {
    r.register::<DerivativeParams, Derivative, _>(
        "Derivative",
        "continuous",
        "A filtered derivative s/(τs + 1), element-wise: one continuous state x per element with \
         ẋ = (u − x)/τ and y = (u − x)/τ, starting from x = 0 (so a non-zero input at t = 0 gives a spike of \
         u(0)/τ that decays with τ). `tau` > 0; the pure derivative is the limit τ → 0. The shape is inferred \
         from the input, which feeds through.",
        "tau: 0.01",
        |p, _| Derivative::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::Shape;

    #[test]
    fn ramp_gives_one_minus_exponential() {
        // u = t (and 3t in the second element): y = 1 − e^(−t/τ) (and 3 times that).
        let tau = 0.2;
        let mut b = build_at("Derivative", &format!("tau: {tau}"), 0.01).unwrap();
        assert_eq!(b.cont_len(), 0, "no state before the shape is known");
        b.infer(&[Shape::vector(2)]).unwrap();
        assert_eq!(b.cont_len(), 2);
        assert!(b.spec().inputs[0].feedthrough && !b.has_update());
        let h = 1e-3;
        let ys = simulate(&mut *b, |t| vec![t, 3.0 * t], 2, h, 1000);
        for (k, y) in ys.iter().enumerate() {
            let e = 1.0 - (-(k as f64) * h / tau).exp();
            assert!((y[0] - e).abs() < 1e-10, "k = {k}: {y:?} vs {e}");
            assert!((y[1] - 3.0 * e).abs() < 3e-10, "k = {k}: {y:?}");
        }
        // The lagged input is x = t − τ(1 − e^(−t/τ)) at t = 1.
        let mut x = [0.0; 2];
        b.read_cont(&mut x);
        let want = 1.0 - tau * (1.0 - (-1.0f64 / tau).exp());
        assert!((x[0] - want).abs() < 1e-12, "{x:?} vs {want}");
        b.reset();
        b.read_cont(&mut x);
        assert_eq!(x, [0.0, 0.0]);
    }

    #[test]
    fn sine_settles_to_the_filtered_derivative() {
        // u = sin ωt: once the transient e^(−t/τ) has died out, y is the steady-state response of
        // s/(τs + 1), amplitude ω/√(1 + (ωτ)²), phase π/2 − atan(ωτ).
        let (tau, w, h) = (0.05f64, 3.0f64, 1e-3);
        let mut b = build_at("Derivative", &format!("tau: {tau}"), 0.01).unwrap();
        b.infer(&[Shape::SCALAR]).unwrap();
        let ys = simulate(&mut *b, |t| vec![(w * t).sin()], 1, h, 3000);
        let (amp, phase) = (
            w / (1.0 + (w * tau).powi(2)).sqrt(),
            std::f64::consts::FRAC_PI_2 - (w * tau).atan(),
        );
        for (k, y) in ys.iter().enumerate().skip(2000) {
            let t = k as f64 * h;
            let want = amp * (w * t + phase).sin();
            assert!((y[0] - want).abs() < 1e-9, "t = {t}: {} vs {want}", y[0]);
        }
    }

    #[test]
    fn tau_must_be_positive() {
        for tau in ["0", "-0.1", "NaN", "inf"] {
            let e = build_err("Derivative", &format!("tau: {tau}"));
            assert!(e.contains("tau: `tau` must be a positive number"), "{e}");
            assert!(e.contains("bandwidth"), "{e}");
        }
    }
}
