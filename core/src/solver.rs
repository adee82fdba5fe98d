//! Continuous time: the diagram's `solver` setting and the integrator that advances every continuous state of a
//! plan over one base period.
//!
//! A tick is a major step: the output phase and the discrete updates run as in a discrete diagram; then the solver
//! integrates all continuous states together from `t_k` to `t_{k+1}`, landing exactly on `t_{k+1}`. At every solver
//! stage (a minor step) it writes the stage's state into the continuous blocks and re-evaluates, in the output
//! phase's order, the *continuous part* of the graph: the blocks whose outputs can change between ticks and reach
//! the input of a continuous block (continuous blocks, and stateless `every: 1` blocks fed by them or by time, such
//! as Gain, Sum, Expr, Sine, Step). Everything else (blocks with a discrete update, `every: N > 1`, `Io` outputs)
//! is held at its value of the major step, a zero-order hold.
//!
//! Two methods: fixed RK4 sub-steps, and Dormand–Prince 5(4) with SciPy's `RK45` error control. With `events` on,
//! the zero-crossing surfaces of the blocks in the continuous part ([`Block::surfaces`](crate::Block::surfaces))
//! are watched: a sign change inside a step is bracketed by bisection to [`EVENT_TOL`] and the solver steps to the
//! left end, then across, so a step edge or a limit lands on its time instead of being smeared over a step.
//! Nothing here allocates per tick.

use crate::block::{Inputs, Slot, Tick};
use crate::exec::{run_output, FaultKind, NonFinite, Step};
use crate::Block;
use serde::Deserialize;

/// The `solver:` field of a diagram.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SolverDecl {
    /// Not written: `Rk4(step: 0.001)` when the diagram has continuous blocks, nothing otherwise.
    #[default]
    Auto,
    /// Discrete time only: a continuous block is a load error.
    Discrete,
    /// Classical fourth-order Runge–Kutta in `⌈period / step⌉` equal sub-steps per base tick.
    Rk4 {
        /// Largest sub-step in s.
        step: f64,
        /// Locate zero crossings of the blocks' switching surfaces (default true).
        #[serde(default = "yes")]
        events: bool,
    },
    /// Dormand–Prince 5(4), adaptive, error per step below `atol + rtol·|x|` (RMS norm), stepping onto every tick.
    Dopri5 {
        /// Relative tolerance (default 1e-6).
        #[serde(default = "default_rtol")]
        rtol: f64,
        /// Absolute tolerance (default 1e-9).
        #[serde(default = "default_atol")]
        atol: f64,
        /// Largest step in s (default: unlimited; steps never cross a tick).
        #[serde(default = "unlimited")]
        max_step: f64,
        /// Locate zero crossings (default true).
        #[serde(default = "yes")]
        events: bool,
    },
}

fn yes() -> bool {
    true
}
fn default_rtol() -> f64 {
    1e-6
}
fn default_atol() -> f64 {
    1e-9
}
fn unlimited() -> f64 {
    f64::INFINITY
}

/// The RK4 sub-step used when a diagram with continuous blocks does not choose a solver (1 ms, the spec's plant
/// step).
pub const DEFAULT_RK4_STEP: f64 = 1e-3;

/// Width, in s relative to max(1, |t|), to which a zero crossing is bracketed.
pub const EVENT_TOL: f64 = 1e-12;

impl SolverDecl {
    /// Checks the numbers; the message says what to write instead.
    pub fn check(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("`{name}` must be a positive number, got {v}"))
            }
        };
        match *self {
            SolverDecl::Auto | SolverDecl::Discrete => Ok(()),
            SolverDecl::Rk4 { step, .. } => pos("step", step),
            SolverDecl::Dopri5 {
                rtol,
                atol,
                max_step,
                ..
            } => {
                pos("rtol", rtol)?;
                if rtol < 100.0 * f64::EPSILON {
                    return Err(format!(
                        "`rtol` {rtol} is below 100 ε (2.2e-14): no step can meet it"
                    ));
                }
                if !(atol.is_finite() && atol >= 0.0) {
                    return Err(format!("`atol` must be ≥ 0, got {atol}"));
                }
                if max_step.is_nan() || max_step <= 0.0 {
                    return Err(format!("`max_step` must be positive, got {max_step}"));
                }
                Ok(())
            }
        }
    }
}

/// Counters of the integration so far (since the plan was built or reset).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected Dopri5 steps.
    pub rejected: u64,
    /// Evaluations of the derivatives (stages).
    pub evals: u64,
    /// Zero crossings located.
    pub events: u64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Method {
    Rk4 { substeps: u32, h: f64 },
    Dopri5 { rtol: f64, atol: f64, max_step: f64 },
}

/// The continuous states of one block: `x[x0..x0 + n]`.
#[derive(Clone, Copy, Debug)]
struct StateRange {
    block: usize,
    x0: usize,
    n: usize,
}

/// The tracked surfaces of one block: `g[g0..g0 + n]`.
#[derive(Clone, Copy, Debug)]
struct SurfRange {
    block: usize,
    g0: usize,
    n: usize,
}

/// The integrator of a plan with continuous states, worked out when the plan is built.
#[derive(Clone, Debug)]
pub(crate) struct Continuous {
    method: Method,
    states: Vec<StateRange>,
    /// Indices into the schedule's output list of the blocks re-evaluated at every stage, in its order.
    eval: Vec<usize>,
    surf: Vec<SurfRange>,
    /// State, stage state, candidate state, and the seven stage derivatives.
    x: Vec<f64>,
    xs: Vec<f64>,
    xn: Vec<f64>,
    k: [Vec<f64>; 7],
    /// Surfaces at the start of the step, and at a candidate.
    g0: Vec<f64>,
    g1: Vec<f64>,
    /// Dopri5's step proposal (0: not chosen yet).
    h: f64,
    stats: SolverStats,
    fault: Option<NonFinite>,
}

/// What the solver reads and writes of a plan during one tick.
pub(crate) struct Sys<'a> {
    pub blocks: &'a mut [Box<dyn Block>],
    pub buf: &'a mut [f64],
    pub steps: &'a [Step],
    pub in_slots: &'a [Slot],
    /// The output phase's view of the input slots (`Plan::in_slots_out`).
    pub in_slots_out: &'a [Slot],
    pub in_range: &'a [(usize, usize)],
    pub out_rel: &'a [Slot],
    pub every: &'a [u64],
    pub ids: &'a [String],
    pub tick: u64,
    pub period: f64,
}

impl Sys<'_> {
    fn block_tick(&self, b: usize, t: f64) -> Tick {
        Tick {
            index: self.tick,
            t,
            dt: self.period * self.every[b] as f64,
        }
    }

    fn inputs(&self, b: usize) -> Inputs<'_> {
        let (i0, i1) = self.in_range[b];
        // SAFETY: the planner laid every input slot inside the buffer, which is not written while `Inputs` lives.
        unsafe { Inputs::from_raw(self.buf.as_ptr(), &self.in_slots[i0..i1]) }
    }
}

/// Why a plan cannot integrate: the block and the message.
pub(crate) struct SolverError {
    pub block: Option<usize>,
    pub message: String,
    pub hint: String,
}

impl Continuous {
    /// The integrator of a plan (its schedule built), or `None` when it has no continuous state.
    pub(crate) fn new(
        p: &crate::Plan,
        steps: &[Step],
        decl: SolverDecl,
        world_io: &[bool],
    ) -> Result<Option<Continuous>, SolverError> {
        let nb = p.blocks.len();
        let mut states = Vec::new();
        let mut n = 0;
        for b in 0..nb {
            let len = p.blocks[b].cont_len();
            if len > 0 {
                states.push(StateRange {
                    block: b,
                    x0: n,
                    n: len,
                });
                n += len;
            }
        }
        if states.is_empty() {
            return Ok(None);
        }
        if let Some(s) = states.iter().find(|s| p.every[s.block] != 1) {
            let b = s.block;
            return Err(SolverError {
                block: Some(b),
                message: format!(
                    "block `{}` ({}) has continuous state but `every: {}`: its state moves in continuous time, \
                     not on ticks",
                    p.ids[b], p.kinds[b], p.every[b]
                ),
                hint: "remove `every` from the continuous block (a discrete block reading it may keep its own \
                       `every`), or use its discrete form (`DiscreteStateSpace`, `TransferFunction(c2d: \"zoh\")`)"
                    .into(),
            });
        }
        let first = states[0].block;
        let method = match decl {
            SolverDecl::Discrete => {
                return Err(SolverError {
                    block: Some(first),
                    message: format!(
                        "block `{}` ({}) has continuous state, but the diagram sets `solver: Discrete`",
                        p.ids[first], p.kinds[first]
                    ),
                    hint: "remove `solver: Discrete` (RK4 in 1 ms steps is the default) or choose \
                           `solver: Rk4(step: 0.001)` or `solver: Dopri5(rtol: 1e-8, atol: 1e-10)`"
                        .into(),
                });
            }
            SolverDecl::Auto => rk4(p.base_period, DEFAULT_RK4_STEP),
            SolverDecl::Rk4 { step, .. } => rk4(p.base_period, step),
            SolverDecl::Dopri5 {
                rtol,
                atol,
                max_step,
                ..
            } => Method::Dopri5 {
                rtol,
                atol,
                max_step,
            },
        };
        let events = match decl {
            SolverDecl::Rk4 { events, .. } | SolverDecl::Dopri5 { events, .. } => events,
            _ => true,
        };
        let cont: Vec<bool> = (0..nb).map(|b| p.blocks[b].cont_len() > 0).collect();
        // A stateless block run every tick inherits continuous time from its inputs; the adapter's `Io` block
        // (`world_io`: the top level's, not a part's pass-through boundary) is written once per tick.
        let inherits: Vec<bool> = (0..nb)
            .map(|b| !cont[b] && !p.blocks[b].has_update() && p.every[b] == 1 && !world_io[b])
            .collect();
        let feeds = |w: &crate::plan::PlanWire| p.specs[w.dst].inputs[w.dst_port].feedthrough;
        // Varying: its output can change inside a tick (forward over feedthrough wires, in topological order).
        let mut has_input = vec![false; nb];
        let mut outs: Vec<Vec<&crate::plan::PlanWire>> = vec![Vec::new(); nb];
        for w in &p.wires {
            has_input[w.dst] = true;
            outs[w.src].push(w);
        }
        let mut varying = cont.clone();
        for &b in &p.order {
            if inherits[b] && !has_input[b] {
                varying[b] = true;
            }
            if varying[b] {
                for w in &outs[b] {
                    if inherits[w.dst] && feeds(w) {
                        varying[w.dst] = true;
                    }
                }
            }
        }
        // Needed: varying, and read by a continuous block (any input) or by a needed block (feedthrough).
        let mut needed = vec![false; nb];
        for &b in p.order.iter().rev() {
            needed[b] = varying[b]
                && outs[b]
                    .iter()
                    .any(|w| cont[w.dst] || (needed[w.dst] && feeds(w)));
        }
        let eval: Vec<usize> = steps
            .iter()
            .enumerate()
            .filter(|(_, s)| needed[s.block as usize])
            .map(|(i, _)| i)
            .collect();
        let mut surf = Vec::new();
        let mut ng = 0;
        if events {
            for b in 0..nb {
                if needed[b] || cont[b] {
                    let len = p.blocks[b].surfaces();
                    if len > 0 {
                        surf.push(SurfRange {
                            block: b,
                            g0: ng,
                            n: len,
                        });
                        ng += len;
                    }
                }
            }
        }
        let mut c = Continuous {
            method,
            states,
            eval,
            surf,
            x: vec![0.0; n],
            xs: vec![0.0; n],
            xn: vec![0.0; n],
            k: std::array::from_fn(|_| vec![0.0; n]),
            g0: vec![0.0; ng],
            g1: vec![0.0; ng],
            h: 0.0,
            stats: SolverStats::default(),
            fault: None,
        };
        c.gather(&p.blocks);
        Ok(Some(c))
    }

    /// Restarts the counters and the step proposal (the blocks restore their own state).
    pub(crate) fn reset(&mut self) {
        self.h = 0.0;
        self.stats = SolverStats::default();
        self.fault = None;
    }

    pub(crate) fn method_name(&self) -> &'static str {
        match self.method {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5 { .. } => "dopri5",
        }
    }

    pub(crate) fn stats(&self) -> SolverStats {
        self.stats
    }

    pub(crate) fn fault(&self) -> Option<&NonFinite> {
        self.fault.as_ref()
    }

    /// Indices (into the output schedule) of the blocks evaluated at every stage.
    pub(crate) fn stage_blocks(&self) -> &[usize] {
        &self.eval
    }

    fn gather(&mut self, blocks: &[Box<dyn Block>]) {
        for s in &self.states {
            blocks[s.block].read_cont(&mut self.x[s.x0..s.x0 + s.n]);
        }
    }

    /// Integrates from this tick's time to the next one. After a fault the state stays where it was.
    pub(crate) fn advance(&mut self, sys: &mut Sys) {
        if self.fault.is_some() {
            return;
        }
        // A discrete update (an integrator's reset) may have changed a block's state.
        self.gather(sys.blocks);
        let t0 = sys.tick as f64 * sys.period;
        let t1 = (sys.tick + 1) as f64 * sys.period;
        match self.method {
            Method::Rk4 { substeps, h } => {
                for j in 0..substeps {
                    // Sub-step j starts at t0 + j·h, as the simulated world's; the last ends exactly on t1.
                    let a = t0 + j as f64 * h;
                    let b = if j + 1 == substeps {
                        t1
                    } else {
                        t0 + (j + 1) as f64 * h
                    };
                    if !self.span(sys, a, b) {
                        break;
                    }
                }
            }
            Method::Dopri5 { .. } => {
                self.span(sys, t0, t1);
            }
        }
        scatter(&self.states, sys, &self.x);
    }

    /// Integrates `[a, b]`: one RK4 step, or as many Dopri5 steps as the tolerance needs; stops at and steps over
    /// every zero crossing inside. False after a fault.
    fn span(&mut self, sys: &mut Sys, a: f64, b: f64) -> bool {
        let mut t = a;
        let mut fresh = true;
        while t < b {
            // k1 at (t, x); the buffer then holds the stage at (t, x), where the surfaces start.
            if fresh && !self.f(sys, t, 0, None) {
                return false;
            }
            fresh = true;
            self.surfaces(sys, t, false);
            let (h, last) = match self.method {
                Method::Rk4 { .. } => (b - t, true),
                Method::Dopri5 {
                    rtol,
                    atol,
                    max_step,
                } => match self.dopri_accept(sys, t, b, rtol, atol, max_step) {
                    Some(step) => step,
                    None => return false,
                },
            };
            if let Method::Rk4 { .. } = self.method {
                if !self.trial(sys, t, h) {
                    return false;
                }
            }
            // The candidate is in `xn`; with surfaces, find whether one changed sign inside the step.
            if !self.surf.is_empty() {
                if let Method::Rk4 { .. } = self.method {
                    stage(&self.states, &self.eval, sys, t + h, &self.xn);
                }
                self.surfaces(sys, t + h, true);
                if self.crossed() {
                    match self.locate(sys, t, h) {
                        Some(t_next) => {
                            t = t_next;
                            continue;
                        }
                        None => return false,
                    }
                }
            }
            let projected = self.project(sys);
            std::mem::swap(&mut self.x, &mut self.xn);
            self.stats.steps += 1;
            t = if last { b } else { t + h };
            // Dopri5's last stage is f(t + h, x_new): reuse it as the next k1 (FSAL) unless projection moved x.
            if let Method::Dopri5 { .. } = self.method {
                if !projected {
                    let (k1, k7) = self.k.split_at_mut(6);
                    k1[0].copy_from_slice(&k7[0]);
                    fresh = false;
                }
            }
        }
        true
    }

    /// A Dopri5 step from `t` (k1 known) towards `b` that meets the tolerance, leaving the candidate in `xn`:
    /// `(h, lands_on_b)`. SciPy's `RK45` controller: safety 0.9, factor in [0.2, 10], no growth after a rejection.
    fn dopri_accept(
        &mut self,
        sys: &mut Sys,
        t: f64,
        b: f64,
        rtol: f64,
        atol: f64,
        max_step: f64,
    ) -> Option<(f64, bool)> {
        if self.h == 0.0 {
            self.h = self.initial_step(sys, t, b, rtol, atol, max_step)?;
        }
        let proposal = self.h.min(max_step);
        let mut h = proposal;
        let mut rejected = false;
        loop {
            let min_step = 10.0 * (next_up(t) - t);
            if h < min_step {
                self.underflow(sys, t, h, rtol, atol);
                return None;
            }
            // Stretch by a hair rather than leave a sliver of a step before the tick.
            let last = t + h * (1.0 + 1e-8) >= b;
            if last {
                h = b - t;
            }
            if !self.trial(sys, t, h) {
                return None;
            }
            // A step across a switching surface goes to `locate` before the error test, which the jump would
            // fail however short the step.
            if !self.surf.is_empty() {
                self.surfaces(sys, t + h, true);
                if self.crossed() {
                    return Some((h, last));
                }
            }
            let norm = self.error_norm(h, rtol, atol);
            if norm < 1.0 {
                let mut factor = if norm == 0.0 {
                    MAX_FACTOR
                } else {
                    MAX_FACTOR.min(SAFETY * norm.powf(ERROR_EXPONENT))
                };
                if rejected {
                    factor = factor.min(1.0);
                }
                // A step shortened to land on the tick says nothing against the longer proposal.
                self.h = if last && !rejected {
                    (h * factor).max(proposal)
                } else {
                    h * factor
                };
                return Some((h, last));
            }
            h *= MIN_FACTOR.max(SAFETY * norm.powf(ERROR_EXPONENT));
            self.stats.rejected += 1;
            rejected = true;
        }
    }

    /// SciPy's `select_initial_step` (Hairer, Nørsett & Wanner II.4) for order 4.
    fn initial_step(
        &mut self,
        sys: &mut Sys,
        t: f64,
        b: f64,
        rtol: f64,
        atol: f64,
        max_step: f64,
    ) -> Option<f64> {
        let n = self.x.len() as f64;
        let (mut d0, mut d1) = (0.0, 0.0);
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs() * rtol;
            d0 += (self.x[i] / sc).powi(2);
            d1 += (self.k[0][i] / sc).powi(2);
        }
        let (d0, d1) = ((d0 / n).sqrt(), (d1 / n).sqrt());
        let interval = b - t;
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(interval);
        for i in 0..self.x.len() {
            self.xs[i] = self.x[i] + h0 * self.k[0][i];
        }
        let (k, rest) = self.k.split_at_mut(1);
        if !deriv(
            &self.states,
            &self.eval,
            sys,
            t + h0,
            &self.xs,
            &mut rest[0],
            &mut self.fault,
            &mut self.stats,
        ) {
            return None;
        }
        let mut d2 = 0.0;
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs() * rtol;
            d2 += ((rest[0][i] - k[0][i]) / sc).powi(2);
        }
        let d2 = (d2 / n).sqrt() / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / 5.0)
        };
        Some((100.0 * h0).min(h1).min(interval).min(max_step))
    }

    /// One step of the method from `(t, x)` with k1 known, leaving the result in `xn` (Dopri5: and k7 =
    /// f(t + h, xn), the buffer holding that stage). False after a fault.
    // Index loops: each element combines the same index of several stage vectors.
    #[allow(clippy::needless_range_loop)]
    fn trial(&mut self, sys: &mut Sys, t: f64, h: f64) -> bool {
        match self.method {
            Method::Rk4 { .. } => {
                let h2 = 0.5 * h;
                let n = self.x.len();
                for i in 0..n {
                    self.xs[i] = self.x[i] + self.k[0][i] * h2;
                }
                if !self.f(sys, t + h2, 1, Some(())) {
                    return false;
                }
                for i in 0..n {
                    self.xs[i] = self.x[i] + self.k[1][i] * h2;
                }
                if !self.f(sys, t + h2, 2, Some(())) {
                    return false;
                }
                for i in 0..n {
                    self.xs[i] = self.x[i] + self.k[2][i] * h;
                }
                if !self.f(sys, t + h, 3, Some(())) {
                    return false;
                }
                let k = &self.k;
                for i in 0..n {
                    // The order of the simulated world's RK4 (`model::rk4_step`), so both agree to rounding.
                    self.xn[i] =
                        self.x[i] + (k[0][i] + k[1][i] * 2.0 + k[2][i] * 2.0 + k[3][i]) * (h / 6.0);
                }
                true
            }
            Method::Dopri5 { .. } => {
                let n = self.x.len();
                for s in 1..6 {
                    for i in 0..n {
                        let mut acc = 0.0;
                        for (j, a) in DP_A[s].iter().enumerate().take(s) {
                            acc += a * self.k[j][i];
                        }
                        self.xs[i] = self.x[i] + h * acc;
                    }
                    if !self.f(sys, t + DP_C[s] * h, s, Some(())) {
                        return false;
                    }
                }
                for i in 0..n {
                    let mut acc = 0.0;
                    for (j, bj) in DP_B.iter().enumerate() {
                        acc += bj * self.k[j][i];
                    }
                    self.xn[i] = self.x[i] + h * acc;
                }
                deriv(
                    &self.states,
                    &self.eval,
                    sys,
                    t + h,
                    &self.xn,
                    &mut self.k[6],
                    &mut self.fault,
                    &mut self.stats,
                )
            }
        }
    }

    /// k[slot] = f(t, x) (`stage` None) or f(t, xs) (`Some`).
    fn f(&mut self, sys: &mut Sys, t: f64, slot: usize, stage_state: Option<()>) -> bool {
        let x = if stage_state.is_some() {
            &self.xs
        } else {
            &self.x
        };
        deriv(
            &self.states,
            &self.eval,
            sys,
            t,
            x,
            &mut self.k[slot],
            &mut self.fault,
            &mut self.stats,
        )
    }

    /// RMS of the Dopri5 error estimate scaled by `atol + rtol·max(|x|, |x_new|)`.
    fn error_norm(&self, h: f64, rtol: f64, atol: f64) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs().max(self.xn[i].abs()) * rtol;
            sum += (self.error(i, h) / sc).powi(2);
        }
        (sum / self.x.len() as f64).sqrt()
    }

    fn error(&self, i: usize, h: f64) -> f64 {
        let mut e = 0.0;
        for (j, ej) in DP_E.iter().enumerate() {
            e += ej * self.k[j][i];
        }
        e * h
    }

    /// Records a step-size underflow, naming the state with the largest scaled error.
    fn underflow(&mut self, sys: &Sys, t: f64, h: f64, rtol: f64, atol: f64) {
        let mut worst = (0, -1.0);
        for i in 0..self.x.len() {
            let sc = atol + self.x[i].abs().max(self.xn[i].abs()) * rtol;
            let e = (self.error(i, h) / sc).abs();
            if e > worst.1 || e.is_nan() {
                worst = (i, e);
            }
        }
        self.fault = Some(NonFinite {
            signal: state_name(&self.states, sys, worst.0),
            value: h,
            tick: sys.tick,
            t,
            kind: FaultKind::StepUnderflow,
        });
    }

    /// Evaluates the tracked surfaces at the stage in the buffer, into `g1` (`candidate`) or `g0`.
    fn surfaces(&mut self, sys: &mut Sys, t: f64, candidate: bool) {
        let g = if candidate {
            &mut self.g1
        } else {
            &mut self.g0
        };
        for s in &self.surf {
            let tick = sys.block_tick(s.block, t);
            let u = sys.inputs(s.block);
            sys.blocks[s.block].surface(&tick, &u, &mut g[s.g0..s.g0 + s.n]);
        }
    }

    fn crossed(&self) -> bool {
        self.g0
            .iter()
            .zip(&self.g1)
            .any(|(&a, &b)| (a < 0.0 && b >= 0.0) || (a > 0.0 && b <= 0.0))
    }

    /// A surface changed sign inside `[t, t + h]`: brackets the first crossing by bisection, steps to its left
    /// end and then across it. Returns the time reached (the right end), None after a fault.
    fn locate(&mut self, sys: &mut Sys, t: f64, h: f64) -> Option<f64> {
        self.stats.events += 1;
        let tol = EVENT_TOL * t.abs().max(1.0);
        let (mut lo, mut hi) = (0.0, h);
        while hi - lo > tol {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if !self.trial_with_surfaces(sys, t, mid) {
                return None;
            }
            if self.crossed() {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        // Step to the left end (the old mode throughout), then over the crossing (a step of at most `tol`).
        let mut tn = t;
        if lo > 0.0 {
            match self.method {
                // A fixed step is at most a sub-step long: one step of it to the left end.
                Method::Rk4 { .. } => {
                    if !self.trial(sys, t, lo) {
                        return None;
                    }
                    self.project(sys);
                    std::mem::swap(&mut self.x, &mut self.xn);
                    self.stats.steps += 1;
                }
                // The adaptive step that crossed may be long: reach the left end under error control (a crossing
                // found earlier on the way is located there; each nested interval is shorter).
                Method::Dopri5 { .. } => {
                    if !self.span(sys, t, t + lo) {
                        return None;
                    }
                }
            }
            tn = t + lo;
            if !self.f(sys, tn, 0, None) {
                return None;
            }
        }
        let across = (t + hi) - tn;
        if !self.trial(sys, tn, across) {
            return None;
        }
        self.project(sys);
        std::mem::swap(&mut self.x, &mut self.xn);
        self.stats.steps += 1;
        Some(t + hi)
    }

    /// A trial step of size `h` from `(t, x)`, then the surfaces at its end into `g1`.
    fn trial_with_surfaces(&mut self, sys: &mut Sys, t: f64, h: f64) -> bool {
        if !self.trial(sys, t, h) {
            return false;
        }
        if let Method::Rk4 { .. } = self.method {
            stage(&self.states, &self.eval, sys, t + h, &self.xn);
        }
        self.surfaces(sys, t + h, true);
        true
    }

    /// Applies the blocks' projections to the candidate `xn`; true when one changed it.
    fn project(&mut self, sys: &mut Sys) -> bool {
        let mut changed = false;
        for s in &self.states {
            let r = s.x0..s.x0 + s.n;
            self.xs[r.clone()].copy_from_slice(&self.xn[r.clone()]);
            sys.blocks[s.block].project_cont(&mut self.xn[r.clone()]);
            changed |= self.xs[r.clone()] != self.xn[r];
        }
        changed
    }
}

/// The name `block.state` of element `i` of the state vector.
fn state_name(states: &[StateRange], sys: &Sys, i: usize) -> String {
    let s = states
        .iter()
        .find(|s| (s.x0..s.x0 + s.n).contains(&i))
        .expect("index inside the state");
    let names = sys.blocks[s.block].cont_names();
    let local = names
        .get(i - s.x0)
        .cloned()
        .unwrap_or_else(|| format!("x[{}]", i - s.x0));
    format!("{}.{local}", sys.ids[s.block])
}

fn rk4(period: f64, step: f64) -> Method {
    // ⌈T / step⌉ equal sub-steps; the tolerance keeps T = 10 × step at 10, not 11, after rounding.
    let n = ((period / step) * (1.0 - 1e-12)).ceil().max(1.0);
    let substeps = if n > u32::MAX as f64 {
        u32::MAX
    } else {
        n as u32
    };
    Method::Rk4 {
        substeps,
        h: period / substeps as f64,
    }
}

/// Writes `x` into the continuous blocks.
fn scatter(states: &[StateRange], sys: &mut Sys, x: &[f64]) {
    for s in states {
        sys.blocks[s.block].write_cont(&x[s.x0..s.x0 + s.n]);
    }
}

/// Writes the stage state and re-evaluates the continuous part of the graph at `t`.
fn stage(states: &[StateRange], eval: &[usize], sys: &mut Sys, t: f64, x: &[f64]) {
    scatter(states, sys, x);
    for &i in eval {
        let s = &sys.steps[i];
        let tick = Tick {
            index: sys.tick,
            t,
            dt: s.dt,
        };
        run_output(s, sys.blocks, sys.buf, sys.in_slots_out, sys.out_rel, &tick);
    }
}

/// dx = f(t, x): the stage, then every block's derivatives. False (and the fault recorded) when one is not finite.
#[allow(clippy::too_many_arguments)]
fn deriv(
    states: &[StateRange],
    eval: &[usize],
    sys: &mut Sys,
    t: f64,
    x: &[f64],
    dx: &mut [f64],
    fault: &mut Option<NonFinite>,
    stats: &mut SolverStats,
) -> bool {
    stage(states, eval, sys, t, x);
    stats.evals += 1;
    for s in states {
        let tick = sys.block_tick(s.block, t);
        let u = sys.inputs(s.block);
        let d = &mut dx[s.x0..s.x0 + s.n];
        sys.blocks[s.block].derivatives(&tick, &u, d);
        if let Some(k) = d.iter().position(|v| !v.is_finite()) {
            *fault = Some(NonFinite {
                signal: state_name(states, sys, s.x0 + k),
                value: d[k],
                tick: sys.tick,
                t,
                kind: FaultKind::Derivative,
            });
            return false;
        }
    }
    true
}

/// The next float above `t` (for SciPy's smallest step, 10 ulp).
fn next_up(t: f64) -> f64 {
    if t.is_nan() || t == f64::INFINITY {
        return t;
    }
    let bits = t.to_bits();
    if t == 0.0 {
        f64::from_bits(1)
    } else if t > 0.0 {
        f64::from_bits(bits + 1)
    } else {
        f64::from_bits(bits - 1)
    }
}

const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
const ERROR_EXPONENT: f64 = -1.0 / 5.0;

/// Dormand–Prince 5(4) tableau (as SciPy's `RK45`).
const DP_C: [f64; 6] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];
const DP_A: [[f64; 5]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
];
const DP_B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
const DP_E: [f64; 7] = [
    -71.0 / 57600.0,
    0.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
];
