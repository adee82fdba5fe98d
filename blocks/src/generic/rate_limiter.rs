//! `RateLimiter`: limits how fast a signal may rise and fall, per tick of the block's period.

use super::values::check_input_shape;
use super::values::same_shape_ports;
use crate::ports::ports;
use crate::validate::{finish, number};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`RateLimiter`].
    pub struct RateLimiterParams {
        /// Largest rate of increase in units per second (> 0).
        rising: f64,
        /// Largest rate of decrease in units per second (< 0).
        falling: f64,
        /// The previous output before the first tick, y_(-1) (every element).
        initial: f64 = 0.0,
    }
}

/// y_k = y_(k-1) + clamp(u_k − y_(k-1), falling·T, rising·T).
#[derive(Clone, Debug)]
pub struct RateLimiter {
    rising: f64,
    falling: f64,
    initial: f64,
    shape: Option<Shape>,
    /// The previous output y_(k-1) (sized once the shape is known).
    y: Vec<f64>,
}

impl RateLimiter {
    /// Checks the parameters.
    pub fn new(p: RateLimiterParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        if p.rising.is_nan() || p.rising <= 0.0 {
            errs.push(
                ParamError::new(
                    "rising",
                    format!("`rising` must be a positive rate, got {}", p.rising),
                )
                .hint("give the largest rate of increase in units per second, e.g. rising: 2.0 (inf for none)"),
            );
        }
        if p.falling.is_nan() || p.falling >= 0.0 {
            errs.push(
                ParamError::new(
                    "falling",
                    format!("`falling` must be a negative rate, got {}", p.falling),
                )
                .hint("give the largest rate of decrease as a negative number, e.g. falling: -2.0 (-inf for none)"),
            );
        }
        number(
            "initial",
            p.initial,
            false,
            "use a finite initial output",
            &mut errs,
        );
        finish(errs, || RateLimiter {
            rising: p.rising,
            falling: p.falling,
            initial: p.initial,
            shape: None,
            y: Vec::new(),
        })
    }

    /// The output for input `u` after previous output `prev`, at period `dt`; and whether it is limited.
    #[inline]
    fn step(&self, prev: f64, u: f64, dt: f64) -> (f64, bool) {
        let d = u - prev;
        let (lo, hi) = (self.falling * dt, self.rising * dt);
        if d > hi {
            (prev + hi, true)
        } else if d < lo {
            (prev + lo, true)
        } else {
            // u itself rather than prev + d, so an unlimited output is the input bit for bit.
            (u, false)
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl RateLimiter {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for RateLimiter {
    fn spec(&self) -> BlockSpec {
        let (u, y) = same_shape_ports(self.shape);
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal to rate-limit")],
            outputs: ports![
                Self::OUT_Y => y.doc("follows u, moving at most rising·T up and |falling|·T down per tick"),
            ],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = check_input_shape(None, "u", inputs[Self::IN_U])?;
        // Only (re)size when the shape changes, so inferring twice does not reset a running limiter.
        if self.shape != Some(s) {
            self.shape = Some(s);
            self.reset();
        }
        Ok(())
    }
    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        for ((o, prev), x) in out.iter_mut().zip(&self.y).zip(u.get(Self::IN_U)) {
            *o = self.step(*prev, *x, tick.dt).0;
        }
    }
    fn update(&mut self, tick: &Tick, u: &Inputs) {
        for i in 0..self.y.len() {
            self.y[i] = self.step(self.y[i], u.get(Self::IN_U)[i], tick.dt).0;
        }
    }
    fn reset(&mut self) {
        if let Some(s) = self.shape {
            self.y = vec![self.initial; s.len()];
        }
    }
    fn state_len(&self) -> usize {
        self.y.len()
    }
    fn state_names(&self) -> Vec<String> {
        (0..self.y.len()).map(|i| format!("y_prev[{i}]")).collect()
    }
    fn read_state(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.y);
    }
    fn write_state(&mut self, x: &[f64]) {
        self.y.copy_from_slice(x);
    }
    /// Per element, with x = y_(k-1): following (y = u) gives D = B = 1; limited (y = x ± rate·T) gives
    /// C = A = 1.
    fn jacobian(&self, tick: &Tick, u: &Inputs) -> Option<Jacobian> {
        let n = self.y.len();
        let mut j = Jacobian::zeros(n, n, n);
        for (i, x) in u.get(Self::IN_U).iter().enumerate() {
            let k = i * n + i;
            if self.step(self.y[i], *x, tick.dt).1 {
                j.a[k] = 1.0;
                j.c[k] = 1.0;
            } else {
                j.b[k] = 1.0;
                j.d[k] = 1.0;
            }
        }
        Some(j)
    }
}

/// Registers `RateLimiter`.
pub fn register(r: &mut Registry) {
    r.register::<RateLimiterParams, RateLimiter, _>(
        "RateLimiter",
        "generic",
        "A discrete rate limiter: y_k = y_(k-1) + clamp(u_k − y_(k-1), falling·T, rising·T), with T the block's \
         period (`every` × base period) and y_(-1) = `initial`. `rising` > 0 and `falling` < 0 are rates in \
         units per second (inf/-inf leave a direction free). Element-wise; the shape is inferred from the input, \
         which feeds through.",
        "rising: 2.0, falling: -1.0",
        |p, _| RateLimiter::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::{Inputs, Slot, Tick};

    #[test]
    fn limits_rise_and_fall_per_tick() {
        // T = 0.01 s: at most +0.02 (rising 2) and −0.01 (falling −1) per tick, from y_(-1) = 0.5.
        let mut h = Harness::new(
            "RateLimiter",
            "rising: 2, falling: -1, initial: 0.5",
            &[v(2)],
        );
        assert!(h.feedthrough(0));
        // Ticks 0 and 1 are limited (up 0.02, down 0.01 each); on tick 2 u is where y already is.
        let u = [1.0, 0.0, 1.0, 0.0, 0.54, 0.48];
        let y = h.run(&[&u], 3);
        assert_close(&y[0], &[0.52, 0.49, 0.54, 0.48, 0.54, 0.48]);
        h.reset();
        assert_close(&h.run(&[&u], 1)[0], &[0.52, 0.49]);
    }

    #[test]
    fn follows_within_the_limits_and_reports_its_state() {
        // A ramp of slope 1.5 per second is within rising = 2: y = u from the first tick on.
        let mut h = Harness::new("RateLimiter", "rising: 2, falling: -inf", &[v(1)]);
        let u: Vec<f64> = (0..5).map(|k| 1.5 * k as f64 * DT).collect();
        assert_close(&h.run(&[&u], 5)[0], &u);
        let mut x = [0.0];
        h.block.read_state(&mut x);
        assert_close(&x, &[u[4]]);
        h.block.write_state(&[10.0]);
        // A drop of any size passes at once with falling = -inf.
        let y = h.run(&[&[0.0; 6]], 1);
        assert_close(&y[0], &[0.0]);
    }

    #[test]
    fn jacobian_switches_with_the_limit() {
        let h = Harness::new("RateLimiter", "rising: 1, falling: -1", &[v(2)]);
        let slots = [Slot { offset: 0, len: 2 }];
        // From y_(-1) = 0: 0.005 is within 0.01 of it, 1.0 is not.
        let buf = [0.005, 1.0];
        let u = Inputs::new(&buf, &slots);
        let tick = Tick {
            index: 0,
            t: 0.0,
            dt: DT,
        };
        let j = h.block.jacobian(&tick, &u).unwrap();
        assert_eq!(j.a, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(j.b, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(j.c, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(j.d, [1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn rejects_bad_rates() {
        let e = build_err("RateLimiter", "rising: 0, falling: 1, initial: NaN");
        assert!(
            e.contains("rising: `rising` must be a positive rate, got 0"),
            "{e}"
        );
        assert!(
            e.contains("falling: `falling` must be a negative rate, got 1"),
            "{e}"
        );
        assert!(e.contains("initial: `initial` is NaN"), "{e}");
        let e = build_err("RateLimiter", "rising: NaN, falling: -1");
        assert!(
            e.contains("`rising` must be a positive rate, got NaN"),
            "{e}"
        );
    }
}
