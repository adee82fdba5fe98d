//! `VelocityEstimator`: the velocity q̇ of a pose stream [x, y, z, ψ] that has no velocity (a motion-capture
//! tracker gives pose only). Backward difference with the yaw step wrapped to (−π, π], then a first-order low-pass
//! with time constant τ, discretised exactly: v_k = a v_{k−1} + (1 − a) Δq_k / T, a = exp(−T/τ). τ = 0 gives the
//! raw difference. [`VelocityFilter`] is the same math without the block, used by the real-time adapters.

use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use std::f64::consts::PI;

ctrlgraph_core::params! {
    /// Parameters of [`VelocityEstimator`].
    pub struct VelocityEstimatorParams {
        /// Low-pass time constant τ (s); 0 disables the filter. The tracker's 100 Hz pose has millimetre noise,
        /// which a raw difference turns into ±0.1 m/s: 0.03 s keeps the lag below the controllers' time scale.
        tau: f64 = 0.03,
    }
}

/// Differencing filter state for a 4-element pose.
#[derive(Clone, Debug)]
pub struct VelocityFilter {
    tau: f64,
    prev: Option<[f64; 4]>,
    v: [f64; 4],
}

impl VelocityFilter {
    /// A filter with time constant `tau` (s, ≥ 0).
    pub fn new(tau: f64) -> Self {
        VelocityFilter {
            tau,
            prev: None,
            v: [0.0; 4],
        }
    }

    /// The velocity after pose `q`, `dt` seconds after the previous one (the first call gives 0).
    pub fn push(&mut self, q: &[f64], dt: f64) -> [f64; 4] {
        let q4 = [q[0], q[1], q[2], q[3]];
        if let (Some(p), true) = (self.prev, dt > 0.0) {
            let a = if self.tau > 0.0 {
                (-dt / self.tau).exp()
            } else {
                0.0
            };
            for j in 0..4 {
                let mut d = q4[j] - p[j];
                if j == 3 {
                    d = wrap(d);
                }
                self.v[j] = a * self.v[j] + (1.0 - a) * d / dt;
            }
        }
        self.prev = Some(q4);
        self.v
    }

    /// The latest estimate.
    pub fn current(&self) -> [f64; 4] {
        self.v
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        *self = VelocityFilter::new(self.tau);
    }
}

/// An angle step wrapped to (−π, π].
pub fn wrap(d: f64) -> f64 {
    let w = (d + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}

/// Yaw ψ of a unit quaternion (x, y, z, w), for a body whose roll and pitch are small (the tracker's pose).
pub fn yaw_of_quaternion(x: f64, y: f64, z: f64, w: f64) -> f64 {
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The block around [`VelocityFilter`].
#[derive(Clone, Debug)]
pub struct VelocityEstimator {
    filter: VelocityFilter,
    /// The estimate of the current tick (state: the filter only moves in `update`).
    current: [f64; 4],
}

impl VelocityEstimator {
    /// An estimator with low-pass time constant `tau` (s, ≥ 0), before its first pose.
    fn new(tau: f64) -> Self {
        VelocityEstimator {
            filter: VelocityFilter::new(tau),
            current: [0.0; 4],
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl VelocityEstimator {
    /// Input `pose`.
    const IN_POSE: usize = 0;
    /// Output `vel`.
    const OUT_VEL: usize = 0;
}

impl Block for VelocityEstimator {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![
                Self::IN_POSE => PortSpec::input("pose", Shape::vector(4))
                    .unit("pose")
                    .doc("measured pose [x, y, z, ψ]"),
            ],
            outputs: ports![
                Self::OUT_VEL => PortSpec::output("vel", Shape::vector(4))
                    .unit("twist")
                    .doc("estimated velocity [ẋ, ẏ, ż, ψ̇]"),
            ],
        }
    }
    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        // Direct feedthrough: this tick's pose is differenced against the previous one.
        let mut f = self.filter.clone();
        self.current = f.push(u.get(Self::IN_POSE), tick.dt);
        y.set(Self::OUT_VEL, &self.current);
    }
    fn update(&mut self, tick: &Tick, u: &Inputs) {
        self.filter.push(u.get(Self::IN_POSE), tick.dt);
    }
    fn reset(&mut self) {
        *self = VelocityEstimator::new(self.filter.tau);
    }
}

/// Registers `VelocityEstimator`.
pub fn register(r: &mut Registry) {
    r.register::<VelocityEstimatorParams, VelocityEstimator, _>(
        "VelocityEstimator",
        "quad",
        "Velocity of a pose-only stream (a motion-capture tracker): backward difference, yaw step wrapped to \
         (−π, π], then a first-order low-pass v_k = a v_(k−1) + (1 − a) Δq/T with a = exp(−T/τ). The ROS 1 adapter \
         uses the same filter to give a diagram's `Io` block its `vel` output.",
        "tau: 0.03",
        |p, _| {
            if !(p.tau.is_finite() && p.tau >= 0.0) {
                return Err(vec![ParamError::new("tau", format!("`tau` must be ≥ 0 s, got {}", p.tau))]);
            }
            Ok(VelocityEstimator::new(p.tau))
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_a_ramp_and_wraps_yaw() {
        let mut f = VelocityFilter::new(0.0);
        let dt = 0.01;
        assert_eq!(f.push(&[0.0, 0.0, 0.0, PI - 0.005], dt), [0.0; 4]);
        let v = f.push(&[0.01, -0.02, 0.003, -PI + 0.005], dt);
        let want = [1.0, -2.0, 0.3, 1.0];
        for j in 0..4 {
            assert!((v[j] - want[j]).abs() < 1e-9, "{v:?}");
        }
    }

    #[test]
    fn low_pass_converges_to_a_constant_rate_with_the_exact_pole() {
        let (dt, tau) = (0.01, 0.05);
        let mut f = VelocityFilter::new(tau);
        let mut v = [0.0; 4];
        for k in 0..=200 {
            let t = k as f64 * dt;
            v = f.push(&[0.5 * t, 0.0, 0.0, 0.0], dt);
            if k == 1 {
                // First difference: (1 − a)·0.5 with a = e^(−0.2).
                assert!((v[0] - (1.0 - (-0.2f64).exp()) * 0.5).abs() < 1e-12);
            }
        }
        assert!((v[0] - 0.5).abs() < 1e-9, "{v:?}");
    }

    #[test]
    fn yaw_from_quaternion() {
        for psi in [-3.0, -1.0, 0.0, 0.7, 3.1] {
            let (s, c) = (psi / 2.0f64).sin_cos();
            assert!((yaw_of_quaternion(0.0, 0.0, s, c) - psi).abs() < 1e-12);
        }
    }
}
