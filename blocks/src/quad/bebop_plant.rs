//! `BebopPlant`: the S1 Bebop 2 plant as a diagram block, a thin wrapper over [`BebopWorld`] so that a diagram and
//! the runtime's simulation adapter integrate the same model the same way (RK4, ν held, S11.0 step 7).

use super::world::{BebopWorld, Gust, PlantConfig, WindConfig, WorldConfig};
use crate::ports::ports;
use crate::validate::{at_least_one, finish, fixed, gamma_param, non_negative, positive};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of `BebopPlant`.
    pub struct BebopPlantParams {
        /// γ of the simulated plant (S1; change it for model-mismatch studies).
        gamma_true: Vec<f64> = crate::quad::model::GAMMA.to_vec(),
        /// Mass m in kg (S1).
        mass: f64 = 0.5,
        /// Yaw inertia I_z in kg·m² (S1, BebopS).
        iz: f64 = 0.0078,
        /// RK4 sub-steps per block period (S1: 10, i.e. 1 ms at 100 Hz).
        substeps: u64 = 10,
        /// First-order command lag time constant in s (0 = none).
        lag_tau: f64 = 0.0,
        /// Command latency in block periods.
        latency_ticks: u64 = 0,
        /// Pose measurement noise σ (m, rad), Gaussian, seeded from the block seed.
        pose_noise: f64 = 0.0,
        /// Velocity measurement noise σ (m/s, rad/s).
        vel_noise: f64 = 0.0,
        /// Initial position [x, y, z] in m (S8: origin).
        q0: Vec<f64> = vec![0.0, 0.0, 0.0],
        /// Initial yaw ψ in rad.
        psi0: f64 = 0.0,
        /// Initial velocity [ẋ, ẏ, ż, ψ̇].
        dq0: Vec<f64> = vec![0.0, 0.0, 0.0, 0.0],
        /// Internal wind gusts (S10), evaluated at every RK4 stage time; none by default (wire `WindGusts` to
        /// `force` instead, or set these for the exact stage-time wind).
        gusts: Vec<Gust> = vec![],
        /// Internal turbulence σ_w in N (S10; 0 = off).
        sigma_w: f64 = 0.0,
        /// Internal turbulence correlation time τ_w in s.
        tau_w: f64 = 0.5,
        /// Factor on the internal gust amplitudes.
        amplitude_scale: f64 = 1.0,
    }
}

/// The simulated Bebop 2 (S1) with command path (latency, lag, |ν| ≤ 1) and optional sensor noise.
#[derive(Clone, Debug)]
pub struct BebopPlant {
    world: BebopWorld,
}

impl BebopPlant {
    /// Builds the plant for block period `period` and random seed `seed`.
    pub fn new(p: &BebopPlantParams, period: f64, seed: u64) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let gamma = gamma_param("gamma_true", &p.gamma_true, &mut errs);
        let q0: [f64; 3] = fixed("q0", &p.q0, &mut errs);
        let dq0: [f64; 4] = fixed("dq0", &p.dq0, &mut errs);
        positive("mass", p.mass, &mut errs);
        positive("iz", p.iz, &mut errs);
        positive("period", period, &mut errs);
        for (n, v) in [
            ("lag_tau", p.lag_tau),
            ("pose_noise", p.pose_noise),
            ("vel_noise", p.vel_noise),
            ("sigma_w", p.sigma_w),
            ("tau_w", p.tau_w),
        ] {
            non_negative(n, v, &mut errs);
        }
        at_least_one("substeps", p.substeps, Some("the spec uses 10"), &mut errs);
        finish(errs, || {
            let cfg = WorldConfig {
                plant: PlantConfig {
                    gamma,
                    mass: p.mass,
                    iz: p.iz,
                    substeps: p.substeps as usize,
                    lag_tau: p.lag_tau,
                    latency_ticks: p.latency_ticks as usize,
                    pose_noise: p.pose_noise,
                    vel_noise: p.vel_noise,
                    q0: [q0[0], q0[1], q0[2], p.psi0],
                    dq0,
                },
                wind: WindConfig {
                    gusts: p.gusts.clone(),
                    sigma_w: p.sigma_w,
                    tau_w: p.tau_w,
                    amplitude_scale: p.amplitude_scale,
                },
            };
            BebopPlant {
                world: BebopWorld::new(&cfg, period, seed),
            }
        })
    }

    /// The simulated world inside (true state, wind force), for tests and metrics.
    pub fn world(&self) -> &BebopWorld {
        &self.world
    }
}

/// Port indices (see [`crate::ports`]).
impl BebopPlant {
    /// Input `cmd`.
    const IN_CMD: usize = 0;
    /// Input `force`.
    const IN_FORCE: usize = 1;
    /// Output `pose`.
    const OUT_POSE: usize = 0;
    /// Output `vel`.
    const OUT_VEL: usize = 1;
}

impl Block for BebopPlant {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![
                Self::IN_CMD => PortSpec::input("cmd", Shape::vector(4))
                    .unit("cmd")
                    .no_feedthrough()
                    .doc("Bebop command ν, held over the period, clipped to [−1, 1]"),
                Self::IN_FORCE => PortSpec::input("force", Shape::vector(4))
                    .unit("force")
                    .no_feedthrough()
                    .optional()
                    .doc("external disturbance d (N, N·m), held over the period"),
            ],
            outputs: ports![
                Self::OUT_POSE => PortSpec::output("pose", Shape::vector(4))
                    .unit("pose")
                    .doc("measured pose q"),
                Self::OUT_VEL => PortSpec::output("vel", Shape::vector(4))
                    .unit("twist")
                    .doc("measured velocity q̇"),
            ],
        }
    }

    fn output(&mut self, _tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        y.set(Self::OUT_POSE, &self.world.pose());
        y.set(Self::OUT_VEL, &self.world.vel());
    }

    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        let nu: [f64; 4] = u.array(Self::IN_CMD);
        let f: [f64; 4] = u.array(Self::IN_FORCE);
        self.world.step_with_force(&nu, &f);
    }

    fn reset(&mut self) {
        self.world.reset();
    }

    /// [q; q̇] (8); a command lag or latency queue is held at its operating value by `linearize`.
    fn state_len(&self) -> usize {
        8
    }
    fn state_names(&self) -> Vec<String> {
        ["x", "y", "z", "psi", "dx", "dy", "dz", "dpsi"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
    fn read_state(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.world.plant_state());
    }
    fn write_state(&mut self, x: &[f64]) {
        self.world.set_plant_state(x);
    }
}

/// Registers `BebopPlant`.
pub fn register(r: &mut Registry) {
    r.register::<BebopPlantParams, BebopPlant, _>(
        "BebopPlant",
        "quad",
        "Bebop 2 simplified model of S1, q̈ = Γ(ψ)ν − D(ψ)q̇ + Ξd, integrated by RK4 with `substeps` sub-steps per \
         period, ν held (zero-order hold), |ν| ≤ 1; optional latency, first-order lag, sensor noise and internal S10 \
         wind evaluated at every RK4 stage. No feedthrough: it can close a loop.",
        "",
        |p, ctx| BebopPlant::new(&p, ctx.period, ctx.block_seed()),
    );
}
