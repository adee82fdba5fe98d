//! `DiscreteIntegrator`: accumulates its input over time by forward or backward Euler, with optional limits.

use super::values::{check_input_shape, Array, Dense};
use crate::ports::ports;
use crate::validate::{limits, number};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`DiscreteIntegrator`].
    pub struct DiscreteIntegratorParams {
        /// Gain K applied to the input.
        gain: f64 = 1.0,
        /// Initial state: a number (broadcast; shape inferred from the input) or a list (fixes the shape).
        initial: Array = Array::number(0.0),
        /// `"forward"` (y_k = x_k, no feedthrough) or `"backward"` (y_k = x_(k-1) + K T u_k, feedthrough).
        method: String = "forward".to_string(),
        /// Lower limit of the state and output (`-inf`: none).
        lower: f64 = f64::NEG_INFINITY,
        /// Upper limit of the state and output (`inf`: none).
        upper: f64 = f64::INFINITY,
    }
}

/// Forward or backward Euler.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Method {
    Forward,
    Backward,
}

/// Forward: y_k = x_k, x_(k+1) = x_k + K T u_k. Backward: y_k = x_k = x_(k-1) + K T u_k. Both clamped.
#[derive(Clone, Debug)]
pub struct DiscreteIntegrator {
    gain: f64,
    method: Method,
    lower: f64,
    upper: f64,
    initial: Dense,
    shape: Option<Shape>,
    /// Forward: x_k. Backward: x_(k-1), the previous output.
    x: Vec<f64>,
}

impl DiscreteIntegrator {
    /// Checks the parameters.
    pub fn new(p: DiscreteIntegratorParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        number("gain", p.gain, false, "use a finite number", &mut errs);
        let method = match p.method.as_str() {
            "forward" => Some(Method::Forward),
            "backward" => Some(Method::Backward),
            other => {
                let hint = match ctrlgraph_core::suggest::closest(other, ["forward", "backward"]) {
                    Some(s) => format!("did you mean \"{s}\"? use \"forward\" or \"backward\""),
                    None => "use \"forward\" or \"backward\"".to_string(),
                };
                errs.push(
                    ParamError::new("method", format!("unknown method \"{other}\"")).hint(hint),
                );
                None
            }
        };
        for (name, x) in [("lower", p.lower), ("upper", p.upper)] {
            number(
                name,
                x,
                true,
                "use a number, or inf/-inf for no limit",
                &mut errs,
            );
        }
        if let Err(e) = limits(&[p.lower], &[p.upper]) {
            errs.push(e);
        }
        let initial = p
            .initial
            .dense("initial", false)
            .map_err(|e| errs.push(e))
            .ok();
        if let Some(d) = &initial {
            if let Some(x) = d.data.iter().find(|x| **x < p.lower || **x > p.upper) {
                errs.push(
                    ParamError::new(
                        "initial",
                        format!("`initial` ({x}) is outside [{}, {}]", p.lower, p.upper),
                    )
                    .hint("start the integrator within its limits"),
                );
            }
        }
        let (Some(method), Some(initial), true) = (method, initial, errs.is_empty()) else {
            return Err(errs);
        };
        let mut b = DiscreteIntegrator {
            gain: p.gain,
            method,
            lower: p.lower,
            upper: p.upper,
            shape: None,
            x: Vec::new(),
            initial,
        };
        if let Some(s) = b.initial.shape {
            b.resize(s);
        }
        Ok(b)
    }

    /// Fixes the shape and starts from `initial` (defined once, in `reset`).
    fn resize(&mut self, s: Shape) {
        self.shape = Some(s);
        self.reset();
    }
}

/// `x` limited to `[lower, upper]`; max/min rather than `f64::clamp`, which panics when lower > upper (excluded at
/// load) and would be the only panic path on the hot loop.
#[inline]
fn clamp(x: f64, lower: f64, upper: f64) -> f64 {
    x.max(lower).min(upper)
}

/// Port indices (see [`crate::ports`]).
impl DiscreteIntegrator {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for DiscreteIntegrator {
    fn spec(&self) -> BlockSpec {
        let s = self.shape.unwrap_or(Shape::SCALAR);
        let (mut u, mut y) = (PortSpec::input("u", s), PortSpec::output("y", s));
        if self.shape.is_none() {
            (u, y) = (u.inferred(), y.inferred());
        }
        if self.method == Method::Forward {
            u = u.no_feedthrough();
        }
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal to integrate")],
            outputs: ports![Self::OUT_Y => y.doc("the integral (clamped to [lower, upper])")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = check_input_shape(self.initial.shape, "u", inputs[Self::IN_U])?;
        if self.shape != Some(s) {
            self.resize(s);
        }
        Ok(())
    }
    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        match self.method {
            Method::Forward => out.copy_from_slice(&self.x),
            Method::Backward => {
                let kt = self.gain * tick.dt;
                for ((o, x), u) in out.iter_mut().zip(&self.x).zip(u.get(Self::IN_U)) {
                    *o = clamp(x + kt * u, self.lower, self.upper);
                }
            }
        }
    }
    fn update(&mut self, tick: &Tick, u: &Inputs) {
        // Both methods store x + K T u_k: for forward Euler it is the next state, for backward Euler it is this
        // tick's output, the x_(k-1) of the next tick. Recomputed rather than cached from `output` so the state
        // never depends on how often `output` ran.
        let kt = self.gain * tick.dt;
        for (x, u) in self.x.iter_mut().zip(u.get(Self::IN_U)) {
            *x = clamp(*x + kt * u, self.lower, self.upper);
        }
    }
    fn reset(&mut self) {
        if let Some(s) = self.shape {
            self.x = self.initial.expand(s.len());
        }
    }
    fn state_len(&self) -> usize {
        self.x.len()
    }
    fn read_state(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn write_state(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    /// Away from the limits: x⁺ = x + K T u with y = x (forward) or y = x + K T u (backward). At a limit the
    /// one-sided slopes differ, so `linearize` falls back to central differences (which report the average).
    fn jacobian(&self, tick: &Tick, u: &Inputs) -> Option<Jacobian> {
        let kt = self.gain * tick.dt;
        let inside = |v: f64| v > self.lower && v < self.upper;
        let free = self
            .x
            .iter()
            .zip(u.get(Self::IN_U))
            .all(|(x, u)| inside(*x) && inside(x + kt * u));
        if !free {
            return None;
        }
        let n = self.x.len();
        let mut j = Jacobian::zeros(n, n, n);
        for i in 0..n {
            j.a[i * n + i] = 1.0;
            j.b[i * n + i] = kt;
            j.c[i * n + i] = 1.0;
            if self.method == Method::Backward {
                j.d[i * n + i] = kt;
            }
        }
        Some(j)
    }
}

/// Registers `DiscreteIntegrator`.
pub fn register(r: &mut Registry) {
    r.register::<DiscreteIntegratorParams, DiscreteIntegrator, _>(
        "DiscreteIntegrator",
        "generic",
        "Discrete-time integrator with gain K = `gain` and T = the block's period. Forward Euler (default): \
         y_k = x_k, x_(k+1) = x_k + K T u_k, x_0 = `initial`; `u` has no direct feedthrough, so the integrator \
         may close a feedback loop. Backward Euler: y_k = x_(k-1) + K T u_k with x_(-1) = `initial` and x_k = y_k; \
         `u` feeds through. With `lower`/`upper` the state and output are clamped after each step (no windup). \
         A bare-number `initial` takes its shape from the input; a list fixes it.",
        "gain: 2.0, initial: [0.0, 1.0], method: \"backward\", lower: -5.0, upper: 5.0",
        |p, _| DiscreteIntegrator::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    // T = 0.01, K = 10, so K T = 0.1; u = 1, 2, 3, 4; initial 1.
    const U: [f64; 4] = [1.0, 2.0, 3.0, 4.0];

    #[test]
    fn forward_euler() {
        let mut h = Harness::new("DiscreteIntegrator", "gain: 10, initial: 1", &[v(1)]);
        assert!(!h.feedthrough(0));
        // y0 = 1, y1 = 1 + 0.1, y2 = 1.1 + 0.2, y3 = 1.3 + 0.3
        assert_close(&h.run(&[&U], 4)[0], &[1.0, 1.1, 1.3, 1.6]);
        h.reset();
        assert_close(&h.run(&[&U], 2)[0], &[1.0, 1.1]);
    }

    #[test]
    fn backward_euler() {
        let mut h = Harness::new(
            "DiscreteIntegrator",
            "gain: 10, initial: 1, method: \"backward\"",
            &[v(1)],
        );
        assert!(h.feedthrough(0));
        // y0 = 1 + 0.1, y1 = 1.1 + 0.2, y2 = 1.3 + 0.3, y3 = 1.6 + 0.4
        assert_close(&h.run(&[&U], 4)[0], &[1.1, 1.3, 1.6, 2.0]);
    }

    #[test]
    fn limits_clamp_the_state() {
        let mut h = Harness::new(
            "DiscreteIntegrator",
            "gain: 10, initial: [1, 0], upper: 1.2, lower: -0.15",
            &[v(2)],
        );
        let u = [1.0, -1.0, 2.0, -1.0, 3.0, -1.0, -10.0, 0.0];
        // x: [1, 0] → [1.1, -0.1] → [1.2 (1.3 clamped), -0.15 (-0.2 clamped)] → [1.2, -0.15] → [0.2, -0.15]
        assert_close(
            &h.run(&[&u], 4)[0],
            &[1.0, 0.0, 1.1, -0.1, 1.2, -0.15, 1.2, -0.15],
        );
        assert_close(&h.run(&[&[0.0; 10]], 1)[0], &[0.2, -0.15]);
    }

    #[test]
    fn rejects_bad_params() {
        let e = build_err("DiscreteIntegrator", "method: \"backwards\"");
        assert!(
            e.contains("unknown method \"backwards\" (did you mean \"backward\"?"),
            "{e}"
        );
        assert!(build_err("DiscreteIntegrator", "lower: 1, upper: 0")
            .contains("`lower` (1) is above `upper` (0)"));
        assert!(build_err("DiscreteIntegrator", "initial: 3, upper: 2")
            .contains("`initial` (3) is outside"));
    }
}
