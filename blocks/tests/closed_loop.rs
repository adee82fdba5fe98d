//! Closed-loop verification against the spec's S11 numbers.
//!
//! 1. A plain hand-written loop that follows S11.0 step by step on the math of `quad::model` and `control::laws`
//!    (N = round(t_f/T) = 2513 ticks, T = 0.01 s, t_f = 4π/ω, RK4 with h = T/10 and d(t) at every stage, q(0) = 0,
//!    P = I₈, e_i logged before the plant step, MAE over all ticks of ‖e‖₁ over x, y, z, peak over t_i ≥ 3 s).
//! 2. The same loop driven through the `Block` trait objects built by the registry, calling `output`/`update` in
//!    the S11.0 order, must give the same MAE (1e-12): the blocks implement the math.

use ctrlgraph_blocks::control::laws::{
    fl_law, h_choice, lqr_step, pid_integrate, pid_w, rlqr_step, RlqrData,
};
use ctrlgraph_blocks::quad::model::{
    self, applied_u, clip_cmd, discretise, eq4_nu, error_state, rk4_step, Circle, Disc,
    PlantParams, M4, M48, M8, V4, V8,
};
use ctrlgraph_blocks::quad::world::{default_gusts, gust_shape, Gust};
use ctrlgraph_core::{Block, BuildCtx, Inputs, Outputs, Slot, Tick};

const T: f64 = 0.01;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Ctrl {
    Rlqr,
    Lqr,
    PidDirect,
    PidEq4,
    Fl,
}

/// Result of one run.
#[derive(Clone, Copy, Debug)]
struct Metrics {
    mae: f64,
    peak: f64,
    max_nu: f64,
}

fn ticks() -> usize {
    let tf = 4.0 * std::f64::consts::PI / model::CIRCLE_OMEGA;
    (tf / T).round() as usize
}

fn gust_force(gusts: &[Gust], t: f64) -> V4 {
    let mut d = V4::zeros();
    for g in gusts {
        let m = gust_shape(g, t);
        let b = g.beta_deg.to_radians();
        d[0] += m * b.cos();
        d[1] += m * b.sin();
    }
    d
}

fn diag8(v: &[f64; 8]) -> M8 {
    M8::from_diagonal(&V8::from(*v))
}
fn diag4(v: &[f64; 4]) -> M4 {
    M4::from_diagonal(&V4::from(*v))
}

/// Metrics from the logged errors (S9): ℓ1 over x, y, z; MAE over all ticks; peak over t_i ≥ 3 s.
fn metrics(errs: &[f64], max_nu: f64) -> Metrics {
    let mae = errs.iter().sum::<f64>() / errs.len() as f64;
    let peak = errs
        .iter()
        .enumerate()
        .filter(|(i, _)| *i as f64 * T >= 3.0 - 1e-9)
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    Metrics { mae, peak, max_nu }
}

fn l1_xyz(q: &V4, qd: &V4) -> f64 {
    (0..3).map(|j| (q[j] - qd[j]).abs()).sum()
}

/// The plain S11.0 loop.
fn plain_loop(ctrl: Ctrl, gusts: &[Gust]) -> Metrics {
    let g = model::GAMMA;
    let plant = PlantParams::default();
    let circle = Circle::default();
    let n = ticks();
    assert_eq!(n, 2513);
    let q_w = diag8(&model::Q_DIAG);
    let r_w = diag4(&model::R_DIAG);
    let (hht, hn) = h_choice("velocity").unwrap();
    let ef = M48::from_fn(|i, j| model::EF_ROWS[i][j]);
    let rl = RlqrData::new(
        q_w,
        r_w,
        ef,
        diag4(&model::EG_DIAG),
        hht,
        hn,
        model::MU,
        model::ALPHA_LAMBDA,
    );
    let (kp_pid, ki_pid, kd_pid) = (
        V4::from(model::PID_KP),
        V4::from(model::PID_KI),
        V4::from(model::PID_KD),
    );
    let (kp_fl, kd_fl) = (V4::from(model::FL_KP), V4::from(model::FL_KD));

    let (mut q, mut dq) = (V4::zeros(), V4::zeros());
    let mut p = M8::identity();
    let mut integral = V4::zeros();
    let mut errs = Vec::with_capacity(n);
    let mut max_nu = 0.0f64;
    let h = T / model::SUBSTEPS as f64;
    for i in 0..n {
        let t = i as f64 * T;
        // 1. reference
        let (qd, dqd, ddqd) = circle.eval(t);
        // 2. error state, ψ, (F_i, G)
        let x = error_state(&q, &dq, &qd, &dqd);
        let psi = q[3];
        let (f, gm) = discretise(psi, &g, T, Disc::Euler);
        // 3.–5. controller and map to ν
        let nu = match ctrl {
            Ctrl::Rlqr => {
                let (_, k, pn) = rlqr_step(&p, &f, &gm, &rl);
                p = pn;
                eq4_nu(&(k * x), &ddqd, &dqd, psi, &g)
            }
            Ctrl::Lqr => {
                let (k, pn) = lqr_step(&p, &f, &gm, &q_w, &r_w);
                p = pn;
                eq4_nu(&(k * x), &ddqd, &dqd, psi, &g)
            }
            Ctrl::PidDirect | Ctrl::PidEq4 => {
                integral = pid_integrate(&integral, &x, T);
                let w = pid_w(&x, &integral, &kp_pid, &ki_pid, &kd_pid);
                if ctrl == Ctrl::PidDirect {
                    w
                } else {
                    eq4_nu(&w, &ddqd, &dqd, psi, &g)
                }
            }
            Ctrl::Fl => fl_law(&q, &dq, &qd, &dqd, &ddqd, &kp_fl, &kd_fl, &V4::zeros(), &g).0,
        };
        let nu = clip_cmd(&nu);
        let _u_eq = applied_u(&nu, &ddqd, &dqd, psi, &g);
        max_nu = max_nu.max(nu.abs().max());
        // 6. log against the analytic reference
        errs.push(l1_xyz(&q, &qd));
        // 7. plant: 10 RK4 sub-steps, ν held, d at every stage time
        for j in 0..model::SUBSTEPS {
            let (qn, dqn) = rk4_step(&q, &dq, &nu, t + j as f64 * h, h, &plant, |s| {
                gust_force(gusts, s)
            });
            q = qn;
            dq = dqn;
        }
    }
    metrics(&errs, max_nu)
}

#[test]
fn s11_gusts_only_and_nominal() {
    let gusts = default_gusts();
    // (controller, spec gusts-only MAE, peak, spec no-wind MAE)
    let cases = [
        (Ctrl::Rlqr, 0.050735, 0.114103, 0.0227),
        (Ctrl::Lqr, 0.050901, 0.087508, 0.0345),
        (Ctrl::PidDirect, 0.100421, 0.164786, 0.0871),
        (Ctrl::Fl, 0.071065, 0.184913, 0.0266),
    ];
    let mut report = String::new();
    let mut bad = Vec::new();
    for (c, mae_g, peak_g, mae_0) in cases {
        let mg = plain_loop(c, &gusts);
        let m0 = plain_loop(c, &[]);
        report.push_str(&format!(
            "{c:?}: gusts MAE {:.9} (spec {mae_g}) peak {:.9} (spec {peak_g}) | no wind MAE {:.9} (spec {mae_0}) \
             peak {:.9} | max|nu| {:.4}\n",
            mg.mae, mg.peak, m0.mae, m0.peak, mg.max_nu
        ));
        // "to the digits printed": half a unit of the last printed digit.
        if (mg.mae - mae_g).abs() > 5e-7
            || (mg.peak - peak_g).abs() > 5e-7
            || (m0.mae - mae_0).abs() > 5e-5
        {
            bad.push(format!("{c:?}"));
        }
    }
    let m = plain_loop(Ctrl::PidEq4, &[]);
    report.push_str(&format!("PidEq4: no wind MAE {:.9} (spec 0.0533)\n", m.mae));
    if (m.mae - 0.0533).abs() > 5e-5 {
        bad.push("PidEq4".into());
    }
    println!("{report}");
    assert!(bad.is_empty(), "mismatch for {bad:?}\n{report}");
}

// ---------------------------------------------------------------------------------------------------------
// The same loop through the Block trait objects.

/// A minimal test executor: a flat signal buffer, blocks with their input/output locations.
struct Node {
    b: Box<dyn Block>,
    ins: Vec<Slot>,
    outs: Vec<Slot>,
}

struct Net {
    sig: Vec<f64>,
    zero: Slot,
    nodes: Vec<Node>,
}

impl Net {
    fn new() -> Self {
        Net {
            sig: vec![0.0; 8],
            zero: Slot { offset: 0, len: 8 },
            nodes: Vec::new(),
        }
    }
    fn alloc(&mut self, len: usize) -> Slot {
        let s = Slot {
            offset: self.sig.len(),
            len,
        };
        self.sig.resize(self.sig.len() + len, 0.0);
        s
    }
    /// Adds a block built by the registry from RON parameter text; returns its output slots.
    fn add(&mut self, kind: &str, params: &str, ins: Vec<Option<Slot>>) -> (usize, Vec<Slot>) {
        let r = ctrlgraph_blocks::registry();
        let p = ctrlgraph_core::registry::parse_param_text(params).unwrap();
        let b = match r.get(kind).unwrap().build(&p, &BuildCtx::for_tests(T)) {
            Ok(b) => b,
            Err(e) => panic!("{kind}: {e:?}"),
        };
        let spec = b.spec();
        assert_eq!(spec.inputs.len(), ins.len(), "{kind} inputs");
        let outs: Vec<Slot> = spec
            .outputs
            .iter()
            .map(|o| match o.shape {
                ctrlgraph_core::PortShape::Fixed(s) => self.alloc(s.len()),
                _ => panic!("inferred"),
            })
            .collect();
        let zero = self.zero;
        let ins = ins
            .into_iter()
            .zip(&spec.inputs)
            .map(|(s, ps)| match s {
                Some(s) => s,
                None => {
                    assert!(ps.optional, "{kind}.{} is required", ps.name);
                    Slot {
                        offset: zero.offset,
                        len: 4,
                    }
                }
            })
            .collect();
        self.nodes.push(Node {
            b,
            ins,
            outs: outs.clone(),
        });
        (self.nodes.len() - 1, outs)
    }
    fn output(&mut self, k: usize, tick: &Tick) {
        let node = &mut self.nodes[k];
        // Outputs get their own scratch buffer (the executor's buffer would alias the inputs' borrow).
        let lo = node.outs.iter().map(|s| s.offset).min().unwrap();
        let hi = node.outs.iter().map(|s| s.offset + s.len).max().unwrap();
        let rel: Vec<Slot> = node
            .outs
            .iter()
            .map(|s| Slot {
                offset: s.offset - lo,
                len: s.len,
            })
            .collect();
        let mut out = vec![0.0; hi - lo];
        node.b.output(
            tick,
            &Inputs::new(&self.sig, &node.ins),
            &mut Outputs::new(&mut out, &rel),
        );
        self.sig[lo..hi].copy_from_slice(&out);
    }
    fn update(&mut self, k: usize, tick: &Tick) {
        let node = &mut self.nodes[k];
        node.b.update(tick, &Inputs::new(&self.sig, &node.ins));
    }
    fn get(&self, s: Slot) -> &[f64] {
        &self.sig[s.offset..s.offset + s.len]
    }
}

/// The S11.0 loop through blocks: CircleTrajectory → BebopPlant (outputs) → ErrorState → controller (→ InputMap)
/// → log → controller.update, plant.update.
fn block_loop(ctrl: Ctrl, gusts: bool) -> Metrics {
    block_loop_with(ctrl, gusts, "", "")
}

/// [`block_loop`] with extra controller and trajectory parameters (RON text).
fn block_loop_with(ctrl: Ctrl, gusts: bool, ctrl_params: &str, traj_params: &str) -> Metrics {
    let mut net = Net::new();
    let (traj, t_out) = net.add("CircleTrajectory", traj_params, vec![]);
    let (qd, dqd, ddqd, qd_exact) = (t_out[0], t_out[1], t_out[2], t_out[3]);
    // The command wire is allocated first because the plant reads it (without feedthrough) before it is written.
    let cmd = net.alloc(4);
    let plant_params = if gusts {
        "sigma_w: 0.0, gusts: [(t0: 4.0, tau: 2.0, amp: 0.12, beta_deg: 90.0), (t0: 8.5, tau: 1.5, amp: 0.10, beta_deg: 0.0), (t0: 13.0, tau: 3.0, amp: 0.15, beta_deg: 90.0), (t0: 19.0, tau: 2.0, amp: 0.12, beta_deg: 90.0)]"
    } else {
        ""
    };
    let (plant, p_out) = net.add("BebopPlant", plant_params, vec![Some(cmd), None]);
    let (pose, vel) = (p_out[0], p_out[1]);
    let (es, e_out) = net.add(
        "ErrorState",
        "",
        vec![Some(pose), Some(vel), Some(qd), Some(dqd)],
    );
    let (x, psi) = (e_out[0], e_out[1]);
    let (ctl, map, nu) = match ctrl {
        Ctrl::Rlqr | Ctrl::Lqr => {
            let kind = if ctrl == Ctrl::Rlqr {
                "Rlqr"
            } else {
                "RecursiveLqr"
            };
            let (c, c_out) = net.add(kind, ctrl_params, vec![Some(x), Some(psi)]);
            let (m, m_out) = net.add(
                "InputMap",
                "",
                vec![Some(c_out[0]), Some(ddqd), Some(dqd), Some(psi)],
            );
            (c, Some(m), m_out[0])
        }
        Ctrl::PidDirect | Ctrl::PidEq4 => {
            let params = if ctrl == Ctrl::PidEq4 {
                "mode: \"eq4\""
            } else {
                ""
            };
            let (c, c_out) = net.add(
                "Pid",
                params,
                vec![Some(x), Some(ddqd), Some(dqd), Some(psi)],
            );
            (c, None, c_out[0])
        }
        Ctrl::Fl => {
            let (c, c_out) = net.add(
                "FeedbackLinearization",
                "",
                vec![Some(pose), Some(vel), Some(qd), Some(dqd), Some(ddqd), None],
            );
            (c, None, c_out[0])
        }
    };
    let n = ticks();
    let mut errs = Vec::with_capacity(n);
    let mut max_nu = 0.0f64;
    for i in 0..n {
        let tick = Tick {
            index: i as u64,
            t: i as f64 * T,
            dt: T,
        };
        for k in [traj, plant, es, ctl] {
            net.output(k, &tick);
        }
        if let Some(m) = map {
            net.output(m, &tick);
        }
        // wire ν → plant.cmd
        let v: Vec<f64> = net.get(nu).to_vec();
        net.sig[cmd.offset..cmd.offset + 4].copy_from_slice(&v);
        max_nu = v.iter().fold(max_nu, |a, b| a.max(b.abs()));
        let q = model::v4(net.get(pose));
        errs.push(l1_xyz(&q, &model::v4(net.get(qd_exact))));
        net.update(ctl, &tick);
        net.update(plant, &tick);
    }
    metrics(&errs, max_nu)
}

#[test]
fn blocks_reproduce_the_plain_loop() {
    let gusts = default_gusts();
    for c in [
        Ctrl::Rlqr,
        Ctrl::Lqr,
        Ctrl::PidDirect,
        Ctrl::PidEq4,
        Ctrl::Fl,
    ] {
        for wind in [false, true] {
            let a = plain_loop(c, if wind { &gusts } else { &[] });
            let b = block_loop(c, wind);
            println!(
                "{c:?} wind={wind}: plain {:.12} blocks {:.12}",
                a.mae, b.mae
            );
            assert!(
                (a.mae - b.mae).abs() < 1e-12,
                "{c:?} wind={wind}: {} vs {}",
                a.mae,
                b.mae
            );
            assert!((a.peak - b.peak).abs() < 1e-12);
        }
    }
}

/// S3.5 / S11 sweeps through the blocks: the exact limit equals μ = 1e15 in closed loop; ZOH discretisation and a
/// 50 Hz held reference change the no-wind MAE by < 1e-3 m (S2.3, S2.4); the fixed DARE gain removes the LQR
/// warm-up (lower MAE).
#[test]
fn variants_through_blocks() {
    let base = block_loop(Ctrl::Rlqr, true);
    let lim = block_loop_with(Ctrl::Rlqr, true, "limit: true", "");
    println!("RLQR limit {:.12} vs mu=1e15 {:.12}", lim.mae, base.mae);
    assert!((lim.mae - base.mae).abs() < 1e-9 && (lim.peak - base.peak).abs() < 1e-9);
    for c in [Ctrl::Rlqr, Ctrl::Lqr] {
        let e = block_loop(c, false);
        let z = block_loop_with(c, false, "disc: \"zoh\"", "");
        let h = block_loop_with(c, false, "", "hold_steps: 2");
        println!(
            "{c:?} no wind: euler {:.6} zoh {:.6} held {:.6}",
            e.mae, z.mae, h.mae
        );
        assert!((z.mae - e.mae).abs() < 1e-3 && (h.mae - e.mae).abs() < 1e-3);
    }
    let warm = block_loop(Ctrl::Lqr, false);
    let fixed = block_loop_with(Ctrl::Lqr, false, "fixed_gain: true", "");
    println!(
        "LQR no wind: recursive {:.6} fixed DARE gain {:.6}",
        warm.mae, fixed.mae
    );
    assert!(fixed.mae < warm.mae);
}

/// The S11 default scenario (gusts + turbulence, 5 seeds) on `BebopWorld`. numpy's random numbers cannot be
/// reproduced (S10), so the spec's 5-run MAE/peak are matched statistically only: within 5 % (MAE) and 10 %
/// (peak) of the spec, which is several standard errors of a 5-run mean of σ_w = 0.015 N turbulence here.
#[test]
fn default_scenario_with_turbulence() {
    use ctrlgraph_blocks::quad::world::{BebopWorld, WorldConfig};
    let g = model::GAMMA;
    let circle = Circle::default();
    let q_w = diag8(&model::Q_DIAG);
    let r_w = diag4(&model::R_DIAG);
    let (hht, hn) = h_choice("velocity").unwrap();
    let ef = M48::from_fn(|i, j| model::EF_ROWS[i][j]);
    let rl = RlqrData::new(
        q_w,
        r_w,
        ef,
        diag4(&model::EG_DIAG),
        hht,
        hn,
        model::MU,
        0.5,
    );
    let cases = [
        (Ctrl::Rlqr, 0.0587, 0.1217),
        (Ctrl::Lqr, 0.0547, 0.0860),
        (Ctrl::PidDirect, 0.1026, 0.1627),
        (Ctrl::Fl, 0.0850, 0.1980),
    ];
    let mut report = String::new();
    for (c, mae_s, peak_s) in cases {
        let n = ticks();
        let mut e_avg = vec![0.0; n];
        for seed in 0..5u64 {
            let mut w = BebopWorld::new(&WorldConfig::default(), T, seed);
            let mut p = M8::identity();
            let mut integral = V4::zeros();
            for (i, e) in e_avg.iter_mut().enumerate() {
                let (qd, dqd, ddqd) = circle.eval(i as f64 * T);
                let (q, dq) = (V4::from(w.pose()), V4::from(w.vel()));
                let x = error_state(&q, &dq, &qd, &dqd);
                let (f, gm) = discretise(q[3], &g, T, Disc::Euler);
                let nu = match c {
                    Ctrl::Rlqr => {
                        let (_, k, pn) = rlqr_step(&p, &f, &gm, &rl);
                        p = pn;
                        eq4_nu(&(k * x), &ddqd, &dqd, q[3], &g)
                    }
                    Ctrl::Lqr => {
                        let (k, pn) = lqr_step(&p, &f, &gm, &q_w, &r_w);
                        p = pn;
                        eq4_nu(&(k * x), &ddqd, &dqd, q[3], &g)
                    }
                    Ctrl::PidDirect => {
                        integral = pid_integrate(&integral, &x, T);
                        let kp = V4::from(model::PID_KP);
                        pid_w(
                            &x,
                            &integral,
                            &kp,
                            &V4::from(model::PID_KI),
                            &V4::from(model::PID_KD),
                        )
                    }
                    _ => {
                        let (kp, kd) = (V4::from(model::FL_KP), V4::from(model::FL_KD));
                        fl_law(&q, &dq, &qd, &dqd, &ddqd, &kp, &kd, &V4::zeros(), &g).0
                    }
                };
                *e += l1_xyz(&V4::from(w.true_pose()), &qd) / 5.0;
                w.step(&clip_cmd(&nu).into());
            }
        }
        let m = metrics(&e_avg, 0.0);
        report.push_str(&format!(
            "{c:?}: MAE {:.4} (spec {mae_s}) peak {:.4} (spec {peak_s})\n",
            m.mae, m.peak
        ));
        assert!((m.mae - mae_s).abs() < 0.05 * mae_s, "{report}");
        assert!((m.peak - peak_s).abs() < 0.10 * peak_s, "{report}");
    }
    println!("{report}");
}
