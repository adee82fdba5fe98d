//! `CircleTrajectory`: the desired circle of S8 (seed eq 23–24) with an optional hold that reproduces the 50 Hz
//! trajectory topic (S2.4 `traj_hold_steps`).

use super::model::Circle;
use super::trajectory;
use crate::validate::{at_least_one, finish, fixed, non_negative};
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, ParamError, Registry, Tick};

ctrlgraph_core::params! {
    /// Parameters of `CircleTrajectory`.
    pub struct CircleTrajectoryParams {
        /// Radius φ in m (S8).
        radius: f64 = 0.3,
        /// Angular rate ω in rad/s (S8: v/φ = 0.15/0.3).
        omega: f64 = 0.5,
        /// z amplitude as a fraction of the radius (S8: 0.5).
        z_ratio: f64 = 0.5,
        /// Constant desired yaw ψᵈ in rad.
        yaw: f64 = 0.0,
        /// Hold the reference for this many base ticks (S2.4; 2 = the 50 Hz topic at 100 Hz control).
        hold_steps: u64 = 1,
        /// Centre [x, y, z] of the circle in m.
        center: Vec<f64> = vec![0.0, 0.0, 0.0],
    }
}

/// The S8 circle; outputs the (possibly held) reference and the analytic reference at `tick.t`.
#[derive(Clone, Debug)]
pub struct CircleTrajectory {
    circle: Circle,
    hold: u64,
    base_period: f64,
}

impl CircleTrajectory {
    /// Builds the block; `base_period` converts held tick indices back to time.
    pub fn new(p: &CircleTrajectoryParams, base_period: f64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let center: [f64; 3] = fixed("center", &p.center, &mut errs);
        non_negative("radius", p.radius, &mut errs);
        at_least_one("hold_steps", p.hold_steps, Some("1 = no hold"), &mut errs);
        finish(errs, || CircleTrajectory {
            circle: Circle {
                radius: p.radius,
                omega: p.omega,
                z_ratio: p.z_ratio,
                yaw: p.yaw,
                center,
            },
            hold: p.hold_steps,
            base_period,
        })
    }
}

impl Block for CircleTrajectory {
    fn spec(&self) -> BlockSpec {
        trajectory::spec()
    }

    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        let c = &self.circle;
        trajectory::write(tick, self.hold, self.base_period, y, |t| {
            let (q, dq, ddq) = c.eval(t);
            [q.into(), dq.into(), ddq.into()]
        });
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `CircleTrajectory`.
pub fn register(r: &mut Registry) {
    r.register::<CircleTrajectoryParams, CircleTrajectory, _>(
        "CircleTrajectory",
        "quad",
        "Desired circle of S8: qᵈ = [φ cos ωt, φ sin ωt, z_ratio·φ sin ωt, ψᵈ] + centre, with analytic q̇ᵈ and \
         q̈ᵈ = −ω²(qᵈ − centre); optionally held for `hold_steps` base ticks (S2.4). `qd_exact` is never held.",
        "",
        |p, ctx| CircleTrajectory::new(&p, ctx.base_period),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use ctrlgraph_core::Slot;

    #[test]
    fn held_reference() {
        let p = CircleTrajectoryParams {
            radius: 0.3,
            omega: 0.5,
            z_ratio: 0.5,
            yaw: 0.0,
            hold_steps: 2,
            center: vec![0.0; 3],
        };
        let mut b = CircleTrajectory::new(&p, 0.01).unwrap();
        let slots: Vec<Slot> = (0..4)
            .map(|i| Slot {
                offset: 4 * i,
                len: 4,
            })
            .collect();
        let mut buf = [0.0; 16];
        let tick = Tick {
            index: 3,
            t: 0.03,
            dt: 0.01,
        };
        b.output(
            &tick,
            &Inputs::new(&[], &[]),
            &mut Outputs::new(&mut buf, &slots),
        );
        let (q2, _, _) = Circle::default().eval(0.02);
        let (q3, _, _) = Circle::default().eval(0.03);
        assert_eq!(&buf[0..4], q2.as_slice());
        assert_eq!(&buf[12..16], q3.as_slice());
        let bad = CircleTrajectoryParams {
            center: vec![0.0],
            ..p
        };
        let e = CircleTrajectory::new(&bad, 0.01).unwrap_err();
        assert_eq!(e[0].message, "`center` must have 3 entries, got 1");
    }
}
