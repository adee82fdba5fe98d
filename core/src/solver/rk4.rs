//! The classical fourth-order Runge–Kutta method in equal sub-steps per base period.

use super::{Integrator, OdeSystem, Step};

impl Integrator {
    /// The sub-steps of one period `[t0, t1]`.
    pub(super) fn rk4_period(
        &mut self,
        sys: &mut impl OdeSystem,
        t0: f64,
        t1: f64,
        substeps: u32,
        h: f64,
    ) -> Step {
        for j in 0..substeps {
            // Sub-step j starts at t0 + j·h, as the simulated world's; the last ends exactly on t1.
            let a = t0 + j as f64 * h;
            let b = if j + 1 == substeps {
                t1
            } else {
                t0 + (j + 1) as f64 * h
            };
            self.span(sys, a, b)?;
        }
        Ok(())
    }

    /// One RK4 step of `h` from `(t, x)` with k1 known, into `xn`.
    // Index loops: each element combines the same index of several stage vectors.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn rk4_trial(&mut self, sys: &mut impl OdeSystem, t: f64, h: f64) -> Step {
        let h2 = 0.5 * h;
        let n = self.x.len();
        for i in 0..n {
            self.xs[i] = self.x[i] + self.k[0][i] * h2;
        }
        self.f(sys, t + h2, 1, true)?;
        for i in 0..n {
            self.xs[i] = self.x[i] + self.k[1][i] * h2;
        }
        self.f(sys, t + h2, 2, true)?;
        for i in 0..n {
            self.xs[i] = self.x[i] + self.k[2][i] * h;
        }
        self.f(sys, t + h, 3, true)?;
        let k = &self.k;
        for i in 0..n {
            // The order of the simulated world's RK4 (`model::rk4_step`), so both agree to rounding.
            self.xn[i] =
                self.x[i] + (k[0][i] + k[1][i] * 2.0 + k[2][i] * 2.0 + k[3][i]) * (h / 6.0);
        }
        Ok(())
    }
}
