//! The continuous part of a plan: which blocks hold continuous states (and where in the state vector), which
//! blocks the solver must re-evaluate at every stage, which switching surfaces it watches, and the integrator
//! chosen by the diagram's `solver:` field. Worked out once, when the plan is built.
//!
//! The continuous part is the set of blocks whose outputs can change between ticks and reach the input of a
//! continuous block: continuous blocks, and stateless `every: 1` blocks fed by them or by time (Gain, Sum, Expr,
//! Sine, Step…). Everything else (blocks with a discrete update, `every: N > 1`, `Io` outputs) is held at its
//! value of the major step, a zero-order hold.

use super::schedule::Step;
use super::{Plan, PlanWire};
use crate::diagram::{SolverDecl, DEFAULT_RK4_STEP};
use crate::fault::{NonFinite, MAX_STEPS_PER_TICK};
use crate::solver::{Integrator, Method, MAX_RK4_SUBSTEPS};

/// The continuous states of one block: `x[x0..x0 + n]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StateRange {
    pub(crate) block: usize,
    pub(crate) x0: usize,
    pub(crate) n: usize,
}

/// The tracked surfaces of one block: `g[g0..g0 + n]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SurfRange {
    pub(crate) block: usize,
    pub(crate) g0: usize,
    pub(crate) n: usize,
}

/// The continuous part and its integrator.
#[derive(Clone, Debug)]
pub(crate) struct Continuous {
    pub(crate) states: Vec<StateRange>,
    /// Indices into the schedule's output list of the blocks re-evaluated at every stage, in its order.
    pub(crate) eval: Vec<usize>,
    pub(crate) surf: Vec<SurfRange>,
    pub(crate) solver: Integrator,
    /// The fault that stopped the integration, named; no tick is integrated after it.
    pub(crate) fault: Option<NonFinite>,
}

/// Why a plan cannot integrate: the block and the message.
pub(crate) struct SolverError {
    pub block: Option<usize>,
    pub message: String,
    pub hint: String,
}

impl Continuous {
    /// The continuous part of a plan (its schedule built), or `None` when it has no continuous state.
    pub(crate) fn new(
        p: &Plan,
        steps: &[Step],
        decl: SolverDecl,
        world_io: &[bool],
    ) -> Result<Option<Continuous>, SolverError> {
        let states = state_ranges(p);
        if states.is_empty() {
            return Ok(None);
        }
        let method = method(p, &states, decl)?;
        let events = match decl {
            SolverDecl::Rk4 { events, .. } | SolverDecl::Dopri5 { events, .. } => events,
            _ => true,
        };
        let needed = needed(p, world_io);
        let eval: Vec<usize> = steps
            .iter()
            .enumerate()
            .filter(|(_, s)| needed[s.block as usize])
            .map(|(i, _)| i)
            .collect();
        let mut surf = Vec::new();
        let mut ng = 0;
        if events {
            for (b, blk) in p.blocks.iter().enumerate() {
                if needed[b] || blk.cont_len() > 0 {
                    let len = blk.surfaces();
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
        let n = states.last().map_or(0, |s| s.x0 + s.n);
        // The integrator reads the blocks' states when it first advances.
        Ok(Some(Continuous {
            states,
            eval,
            surf,
            solver: Integrator::new(method, n, ng),
            fault: None,
        }))
    }

    /// Restarts the solver's counters and step proposal, and forgets a fault (the blocks restore their state).
    pub(crate) fn reset(&mut self) {
        self.solver.reset();
        self.fault = None;
    }
}

/// The blocks with continuous state, and their places in the state vector.
fn state_ranges(p: &Plan) -> Vec<StateRange> {
    let mut states = Vec::new();
    let mut n = 0;
    for b in 0..p.blocks.len() {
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
    states
}

/// The integrator the `solver:` field asks for; a continuous block under `every` or `solver: Discrete` is an
/// error.
fn method(p: &Plan, states: &[StateRange], decl: SolverDecl) -> Result<Method, SolverError> {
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
    let m = match decl {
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
        SolverDecl::Auto => Method::rk4(p.base_period, DEFAULT_RK4_STEP),
        SolverDecl::Rk4 { step, .. } => Method::rk4(p.base_period, step),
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
    let step = match decl {
        SolverDecl::Rk4 { step, .. } => step,
        _ => DEFAULT_RK4_STEP,
    };
    check_work(p, m, step)?;
    Ok(m)
}

/// Refuses a method whose settings alone ask for more work per tick than the solver's budgets allow (`step`: the
/// RK4 step as written).
fn check_work(p: &Plan, m: Method, step: f64) -> Result<(), SolverError> {
    let period = p.base_period;
    let refuse = |message: String, hint: String| {
        Err(SolverError {
            block: None,
            message,
            hint,
        })
    };
    match m {
        Method::Rk4 { substeps, .. } if substeps > MAX_RK4_SUBSTEPS => refuse(
            format!(
                "`Rk4(step: {step:e})` takes {}{substeps} sub-steps per tick of {period} s, more than \
                 {MAX_RK4_SUBSTEPS}: a run would spend minutes on every tick",
                if substeps == u32::MAX { "over " } else { "" }
            ),
            format!(
                "choose `step` of at least {:e} s (period / {MAX_RK4_SUBSTEPS}); a stiff model wants a smaller \
                 period or slower time constants rather than a tinier step",
                period / MAX_RK4_SUBSTEPS as f64
            ),
        ),
        Method::Dopri5 { max_step, .. } if period / max_step > MAX_STEPS_PER_TICK as f64 => refuse(
            format!(
                "`Dopri5(max_step: {max_step:e})` needs more than {MAX_STEPS_PER_TICK} steps per tick of \
                 {period} s, the solver's budget per tick"
            ),
            format!(
                "choose `max_step` of at least {:e} s (period / {MAX_STEPS_PER_TICK}), or leave it out",
                period / MAX_STEPS_PER_TICK as f64
            ),
        ),
        _ => Ok(()),
    }
}

/// Per block: whether the solver must re-evaluate it at every stage: its output varies inside a tick and is read
/// by a continuous block (any input) or by a needed block (through feedthrough).
fn needed(p: &Plan, world_io: &[bool]) -> Vec<bool> {
    let nb = p.blocks.len();
    let cont: Vec<bool> = (0..nb).map(|b| p.blocks[b].cont_len() > 0).collect();
    // A stateless block run every tick inherits continuous time from its inputs; the adapter's `Io` block
    // (`world_io`: the top level's, not a part's pass-through boundary) is written once per tick.
    let inherits: Vec<bool> = (0..nb)
        .map(|b| !cont[b] && !p.blocks[b].has_update() && p.every[b] == 1 && !world_io[b])
        .collect();
    let feeds = |w: &PlanWire| p.specs[w.dst].inputs[w.dst_port].feedthrough;
    // Varying: its output can change inside a tick (forward over feedthrough wires, in topological order).
    let mut has_input = vec![false; nb];
    let mut outs: Vec<Vec<&PlanWire>> = vec![Vec::new(); nb];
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
    let mut needed = vec![false; nb];
    for &b in p.order.iter().rev() {
        needed[b] = varying[b]
            && outs[b]
                .iter()
                .any(|w| cont[w.dst] || (needed[w.dst] && feeds(w)));
    }
    needed
}
