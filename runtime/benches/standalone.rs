//! Standalone-controller benchmark: the framework's overhead on real control work.
//!
//! For each of `graphs/standalone/{rlqr,lqr,pid,fl}.ron`, flown against the simulated Bebop 2 (the `SimBebop`
//! adapter, scenario `gusts_turbulence`, seed 0, recording off), two loops run one whole episode of 2513 ticks
//! (two laps of the S8 circle at T = 0.01 s):
//!
//! * `standalone/<ctrl>/framework` — the diagram through the executor, exactly as `ctrlgraph run` ticks it minus
//!   the recorder and metrics: `adapter.sense`, `plan.output_phase`, `adapter.act`, `plan.update_phase`.
//! * `standalone/<ctrl>/hand` — the same math as one hand-written Rust loop: the blocks crate's pure functions
//!   (`Circle::eval`, `error_state`, `discretise`, `rlqr_step` / `lqr_step` / `pid_*` / `fl_law`, `eq4_nu`) and
//!   `BebopWorld` called directly, no framework.
//!
//! Both include the simulated world (10 RK4 sub-steps with wind per tick), which is most of the work. Each
//! iteration starts from a fresh clone of the plan / world made outside the timed part. Criterion reports
//! throughput in ticks per second (`Throughput::Elements(2513)`); the set-up also prints µs per tick of both loops
//! and the framework-overhead ratio (framework ÷ hand, target ≤ 1.25×), best of 21 interleaved episodes.
//!
//! Before timing, the set-up checks that both loops give the same tracking MAE over the episode (to 1e-9 m), so
//! the comparison is of the same work. Run it with `cargo bench -p ctrlgraph --bench standalone` (see
//! `docs/performance.md`).

use criterion::{
    black_box, criterion_group, criterion_main, BatchSize, Criterion, SamplingMode, Throughput,
};
use ctrlgraph::scenario::{self, Scenario};
use ctrlgraph::world::{Adapter, SimBebop};
use ctrlgraph_blocks::control::laws::{
    fl_law, h_choice, lqr_step, pid_integrate, pid_w, rlqr_step, RlqrData,
};
use ctrlgraph_blocks::quad::model::{
    self, discretise, eq4_nu, error_state, Circle, Disc, M4, M48, M8, V4, V8,
};
use ctrlgraph_blocks::quad::world::BebopWorld;
use ctrlgraph_core::{Plan, Slot};
use std::path::PathBuf;
use std::time::Instant;

const SEED: u64 = 0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Ctrl {
    Rlqr,
    Lqr,
    Pid,
    Fl,
}

impl Ctrl {
    fn file(self) -> &'static str {
        match self {
            Ctrl::Rlqr => "rlqr",
            Ctrl::Lqr => "lqr",
            Ctrl::Pid => "pid",
            Ctrl::Fl => "fl",
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// The framework loop.

/// A planned standalone diagram, its world and the slots the MAE check reads.
struct Framework {
    plan: Plan,
    scenario: Scenario,
    ticks: usize,
    pose: Slot,
    qd_exact: Slot,
}

impl Framework {
    fn load(c: Ctrl) -> Framework {
        let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../graphs/standalone")
            .join(format!("{}.ron", c.file()));
        let plan = match ctrlgraph::load::load(&file, &[], SEED) {
            Ok(l) => l.plan,
            Err(d) => panic!("{}:\n{}", file.display(), d.render(false)),
        };
        let scenario = scenario::load(scenario::DEFAULT_SCENARIO, &file).expect("scenario");
        assert_eq!(scenario.name, "gusts_turbulence");
        let ticks = (scenario.duration / plan.period()).round() as usize;
        assert_eq!(ticks, 2513);
        let pose = plan.probe_slot("drone.pose[0..3]").unwrap();
        let qd_exact = plan.probe_slot("traj.qd_exact[0..3]").unwrap();
        Framework {
            plan,
            scenario,
            ticks,
            pose,
            qd_exact,
        }
    }

    /// A fresh run: a clone of the planned diagram bound to a new world.
    fn fresh(&self) -> (Plan, SimBebop) {
        let plan = self.plan.clone();
        let a = SimBebop::bind(&plan, &self.scenario, SEED)
            .expect("bind")
            .expect("an Io block");
        (plan, a)
    }
}

/// One tick as `ctrlgraph run` does it, without the recorder and the metrics.
#[inline]
fn framework_tick(plan: &mut Plan, a: &mut SimBebop) {
    a.sense(plan);
    plan.output_phase();
    a.act(plan);
    plan.update_phase();
}

fn framework_episode(plan: &mut Plan, a: &mut SimBebop, ticks: usize) {
    for _ in 0..ticks {
        framework_tick(plan, a);
    }
}

/// MAE (spec S9: mean over ticks of ‖q − qᵈ‖₁ over x, y, z) of one framework episode.
fn framework_mae(fw: &Framework) -> f64 {
    let (mut plan, mut a) = fw.fresh();
    let mut sum = 0.0;
    for _ in 0..fw.ticks {
        a.sense(&mut plan);
        plan.output_phase();
        let q = plan.read(fw.pose);
        let qd = plan.read(fw.qd_exact);
        sum += (0..3).map(|j| (q[j] - qd[j]).abs()).sum::<f64>();
        a.act(&plan);
        plan.update_phase();
    }
    sum / fw.ticks as f64
}

// ---------------------------------------------------------------------------------------------------------
// The hand-written loop.

/// Everything a hand-written controller loop holds: the world, the reference, the gains and the controller state.
#[derive(Clone)]
struct Hand {
    ctrl: Ctrl,
    world: BebopWorld,
    circle: Circle,
    gamma: [f64; 8],
    period: f64,
    tick: u64,
    // RLQR / LQR
    rl: RlqrData,
    q_w: M8,
    r_w: M4,
    p: M8,
    // PID
    integral: V4,
    kp_pid: V4,
    ki_pid: V4,
    kd_pid: V4,
    // FL
    kp_fl: V4,
    kd_fl: V4,
}

impl Hand {
    fn new(ctrl: Ctrl, sc: &Scenario, period: f64) -> Hand {
        let q_w = M8::from_diagonal(&V8::from(model::Q_DIAG));
        let r_w = M4::from_diagonal(&V4::from(model::R_DIAG));
        let (hht, hn) = h_choice("velocity").unwrap();
        let rl = RlqrData::new(
            q_w,
            r_w,
            M48::from_fn(|i, j| model::EF_ROWS[i][j]),
            M4::from_diagonal(&V4::from(model::EG_DIAG)),
            hht,
            hn,
            model::MU,
            model::ALPHA_LAMBDA,
        );
        Hand {
            ctrl,
            world: BebopWorld::new(&sc.world, period, SEED),
            circle: Circle::default(),
            gamma: model::GAMMA,
            period,
            tick: 0,
            rl,
            q_w,
            r_w,
            p: M8::identity(),
            integral: V4::zeros(),
            kp_pid: V4::from(model::PID_KP),
            ki_pid: V4::from(model::PID_KI),
            kd_pid: V4::from(model::PID_KD),
            kp_fl: V4::from(model::FL_KP),
            kd_fl: V4::from(model::FL_KD),
        }
    }

    /// One tick: reference, measurement, control law, world step.
    #[inline]
    fn step(&mut self) {
        let t = self.tick as f64 * self.period;
        let (qd, dqd, ddqd) = self.circle.eval(t);
        let q = V4::from(self.world.pose());
        let dq = V4::from(self.world.vel());
        let g = &self.gamma;
        let nu = match self.ctrl {
            Ctrl::Rlqr => {
                let x = error_state(&q, &dq, &qd, &dqd);
                let (f, gm) = discretise(q[3], g, self.period, Disc::Euler);
                let (_, k, pn) = rlqr_step(&self.p, &f, &gm, &self.rl);
                self.p = pn;
                eq4_nu(&(k * x), &ddqd, &dqd, q[3], g)
            }
            Ctrl::Lqr => {
                let x = error_state(&q, &dq, &qd, &dqd);
                let (f, gm) = discretise(q[3], g, self.period, Disc::Euler);
                let (k, pn) = lqr_step(&self.p, &f, &gm, &self.q_w, &self.r_w);
                self.p = pn;
                eq4_nu(&(k * x), &ddqd, &dqd, q[3], g)
            }
            Ctrl::Pid => {
                let x = error_state(&q, &dq, &qd, &dqd);
                self.integral = pid_integrate(&self.integral, &x, self.period);
                pid_w(&x, &self.integral, &self.kp_pid, &self.ki_pid, &self.kd_pid)
            }
            Ctrl::Fl => {
                fl_law(
                    &q,
                    &dq,
                    &qd,
                    &dqd,
                    &ddqd,
                    &self.kp_fl,
                    &self.kd_fl,
                    &V4::zeros(),
                    g,
                )
                .0
            }
        };
        // The world saturates the command itself (as it does for the diagram).
        self.world.step(&[nu[0], nu[1], nu[2], nu[3]]);
        self.tick += 1;
    }

    fn episode(&mut self, ticks: usize) {
        for _ in 0..ticks {
            self.step();
        }
    }

    /// MAE of one episode from this (fresh) state, as [`framework_mae`].
    fn mae(mut self, ticks: usize) -> f64 {
        let mut sum = 0.0;
        for _ in 0..ticks {
            let (qd, _, _) = self.circle.eval(self.tick as f64 * self.period);
            let q = self.world.pose();
            sum += (0..3).map(|j| (q[j] - qd[j]).abs()).sum::<f64>();
            self.step();
        }
        sum / ticks as f64
    }
}

// ---------------------------------------------------------------------------------------------------------

/// Best (minimum) µs per tick of both loops over `reps` interleaved episodes. Interleaving shares slow drifts of
/// the machine between the two; the minimum discards episodes slowed by other processes (noise only adds time).
fn quick_ratio(fw: &Framework, hand0: &Hand, reps: usize) -> (f64, f64) {
    let mut f_us = Vec::with_capacity(reps);
    let mut h_us = Vec::with_capacity(reps);
    // Warm both up (caches, branch predictors, page faults of the fresh clones).
    let (mut plan, mut a) = fw.fresh();
    framework_episode(&mut plan, &mut a, fw.ticks);
    hand0.clone().episode(fw.ticks);
    for _ in 0..reps {
        let (mut plan, mut a) = fw.fresh();
        let t = Instant::now();
        framework_episode(&mut plan, &mut a, fw.ticks);
        f_us.push(t.elapsed().as_secs_f64() * 1e6 / fw.ticks as f64);
        black_box(plan.buffer());
        let mut h = hand0.clone();
        let t = Instant::now();
        h.episode(fw.ticks);
        h_us.push(t.elapsed().as_secs_f64() * 1e6 / fw.ticks as f64);
        black_box(h.world.pose());
    }
    let best = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    (best(&f_us), best(&h_us))
}

fn bench_standalone(c: &mut Criterion) {
    for ctrl in [Ctrl::Rlqr, Ctrl::Lqr, Ctrl::Pid, Ctrl::Fl] {
        let name = ctrl.file();
        let fw = Framework::load(ctrl);
        let hand0 = Hand::new(ctrl, &fw.scenario, fw.plan.period());

        // Same work: same MAE over one episode.
        let mae_fw = framework_mae(&fw);
        let mae_hand = hand0.clone().mae(fw.ticks);
        assert!(
            (mae_fw - mae_hand).abs() < 1e-9,
            "{name}: framework MAE {mae_fw} vs hand-written {mae_hand}"
        );
        let (f_us, h_us) = quick_ratio(&fw, &hand0, 21);
        println!(
            "standalone/{name}: MAE {mae_fw:.6} m (framework) = {mae_hand:.6} m (hand) | \
             best of 21: framework {f_us:.3} µs/tick, hand {h_us:.3} µs/tick, overhead ratio {:.3}×",
            f_us / h_us
        );

        let mut g = c.benchmark_group(format!("standalone/{name}"));
        g.throughput(Throughput::Elements(fw.ticks as u64));
        // One episode (10–20 ms) per iteration; flat sampling keeps the run short.
        g.sample_size(20);
        g.sampling_mode(SamplingMode::Flat);
        g.bench_function("framework", |b| {
            b.iter_batched_ref(
                || fw.fresh(),
                |(plan, a)| framework_episode(plan, a, fw.ticks),
                BatchSize::LargeInput,
            )
        });
        g.bench_function("hand", |b| {
            b.iter_batched_ref(
                || hand0.clone(),
                |h| h.episode(fw.ticks),
                BatchSize::LargeInput,
            )
        });
        g.finish();
    }
}

criterion_group!(benches, bench_standalone);
criterion_main!(benches);
