//! The local models of one tick and the propagation of signal and state rows through them: each block's
//! Jacobians (exact when it reports them, else central differences on a copy of the block), its output phase and
//! its discrete update, for the blocks that run at that tick.

use super::{Entry, FD_STEP};
use crate::block::{Block, Inputs, Jacobian, Outputs, Slot, Tick};
use crate::plan::Plan;

/// Which of a block's states a local model is about: the discrete ones `update` advances, or the continuous ones
/// the solver integrates (then the model's A and B are ∂ẋ/∂x and ∂ẋ/∂u).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Part {
    Discrete,
    Continuous,
}

impl Part {
    pub(super) fn of(blk: &dyn Block) -> Part {
        if blk.cont_len() > 0 {
            Part::Continuous
        } else {
            Part::Discrete
        }
    }
    pub(super) fn len(self, blk: &dyn Block) -> usize {
        match self {
            Part::Discrete => blk.state_len(),
            Part::Continuous => blk.cont_len(),
        }
    }
    pub(super) fn names(self, blk: &dyn Block) -> Vec<String> {
        match self {
            Part::Discrete => blk.state_names(),
            Part::Continuous => blk.cont_names(),
        }
    }
    pub(super) fn read(self, blk: &dyn Block, x: &mut [f64]) {
        match self {
            Part::Discrete => blk.read_state(x),
            Part::Continuous => blk.read_cont(x),
        }
    }
    pub(super) fn write(self, blk: &mut dyn Block, x: &[f64]) {
        match self {
            Part::Discrete => blk.write_state(x),
            Part::Continuous => blk.write_cont(x),
        }
    }
}

/// The local models of one tick and the perturbation entries: the rows of the signals and states over [x₀; w]
/// (x₀ the model's state, w its perturbations) are propagated through them, tick after tick.
pub(super) struct Local<'a> {
    /// The plan at this tick's operating point (its output phase run).
    pub(super) plan: &'a Plan,
    /// Per block: its local model at this tick (empty for a block that does not run now).
    pub(super) jac: &'a [Jacobian],
    /// Per block: whether it runs at this tick (`every`).
    pub(super) active: &'a [bool],
    pub(super) entries: &'a [Entry],
    pub(super) open: bool,
    /// Offsets of each block's states in x.
    pub(super) xo: &'a [usize],
    /// Number of states.
    pub(super) n: usize,
}

impl Local<'_> {
    /// Columns of a row: [x₀; w].
    pub(super) fn cols(&self) -> usize {
        self.n + self.entries.len()
    }

    /// Rows (of `cols` columns, w's first at column `wcol`) of block `b`'s input elements, in port order, read
    /// from the signal rows `y`; an entry at one of them adds its column (or, open, replaces the signal).
    pub(super) fn inputs(&self, b: usize, y: &[f64], cols: usize, wcol: usize) -> Vec<f64> {
        let plan = self.plan;
        let (i0, i1) = plan.in_range[b];
        let mut u = Vec::new();
        for (port, s) in plan.in_slots[i0..i1].iter().enumerate() {
            for e in 0..s.len {
                let start = u.len();
                u.extend_from_slice(&y[(s.offset + e) * cols..(s.offset + e + 1) * cols]);
                for (w, en) in self.entries.iter().enumerate() {
                    if let Entry::Input {
                        block,
                        port: p,
                        e: el,
                    } = *en
                    {
                        if block == b && p == port && el == e {
                            if self.open {
                                u[start..start + cols].fill(0.0);
                            }
                            u[start + wcol + w] += 1.0;
                        }
                    }
                }
            }
        }
        u
    }

    /// The output phase: the signal rows of every block that runs now, in topological order, from its state
    /// rows `x` and its inputs; a block that does not run holds its rows.
    pub(super) fn outputs(&self, y: &mut [f64], x: &[f64]) {
        let (plan, cols, n) = (self.plan, self.cols(), self.n);
        for &b in plan.order.iter().filter(|&&b| self.active[b]) {
            let u = self.inputs(b, y, cols, n);
            let (o0, o1) = plan.out_region[b];
            let m = u.len() / cols;
            let nbk = self.xo[b + 1] - self.xo[b];
            let j = &self.jac[b];
            for r in 0..o1 - o0 {
                let row = &mut y[(o0 + r) * cols..(o0 + r + 1) * cols];
                row.fill(0.0);
                for s in 0..nbk {
                    axpy(row, j.c[r * nbk + s], state_row(x, self.xo[b] + s, cols));
                }
                for (q, urow) in u.chunks(cols).enumerate().take(m) {
                    axpy(row, j.d[r * m + q], urow);
                }
            }
            for (w, e) in self.entries.iter().enumerate() {
                if let Entry::Output { offset } = *e {
                    if (o0..o1).contains(&offset) {
                        y[offset * cols + n + w] += 1.0;
                    }
                }
            }
        }
    }

    /// The update phase of the discrete states: x⁺ = A x + B u of every block that runs now, into `xn` (which
    /// holds `x` for the others), from the complete signal rows (inputs without feedthrough may come from later
    /// blocks).
    pub(super) fn updates(&self, y: &[f64], x: &[f64], xn: &mut [f64]) {
        let (plan, cols, n) = (self.plan, self.cols(), self.n);
        for b in 0..plan.blocks.len() {
            let nbk = self.xo[b + 1] - self.xo[b];
            if nbk == 0 || !self.active[b] || plan.blocks[b].cont_len() > 0 {
                continue;
            }
            let u = self.inputs(b, y, cols, n);
            let m = u.len() / cols;
            let j = &self.jac[b];
            for r in 0..nbk {
                let row = &mut xn[(self.xo[b] + r) * cols..(self.xo[b] + r + 1) * cols];
                row.fill(0.0);
                for s in 0..nbk {
                    axpy(row, j.a[r * nbk + s], state_row(x, self.xo[b] + s, cols));
                }
                for (q, urow) in u.chunks(cols).enumerate().take(m) {
                    axpy(row, j.b[r * m + q], urow);
                }
            }
        }
    }
}

/// Row `i` of the state rows `x`.
pub(super) fn state_row(x: &[f64], i: usize, cols: usize) -> &[f64] {
    &x[i * cols..(i + 1) * cols]
}

/// row += a · v (skipped for a = 0: most local entries are).
pub(super) fn axpy(row: &mut [f64], a: f64, v: &[f64]) {
    if a != 0.0 {
        row.iter_mut().zip(v).for_each(|(o, v)| *o += a * v);
    }
}

/// How each block was linearised, as [`LinearModel`](super::LinearModel) lists them.
#[derive(Default)]
pub(super) struct Kinds {
    pub(super) exact: Vec<String>,
    pub(super) numeric: Vec<String>,
    pub(super) held: Vec<String>,
    pub(super) continuous: Vec<String>,
}

/// The local models at `plan`'s operating point of the blocks that run now (`active`), and, with `kinds`, how
/// each block was linearised.
pub(super) fn jacobians(
    plan: &Plan,
    active: &[bool],
    mut kinds: Option<&mut Kinds>,
) -> Result<Vec<Jacobian>, String> {
    let mut jac = Vec::with_capacity(plan.blocks.len());
    for (b, blk) in plan.blocks.iter().enumerate() {
        if !active[b] {
            jac.push(Jacobian::default());
            continue;
        }
        let ti = Tick {
            index: plan.tick,
            t: plan.tick as f64 * plan.base_period,
            dt: plan.base_period * plan.every[b] as f64,
        };
        let part = Part::of(&**blk);
        let (i0, i1) = plan.in_range[b];
        let u = Inputs::new(&plan.buf, &plan.in_slots[i0..i1]);
        let reported = match part {
            Part::Discrete => blk.jacobian(&ti, &u),
            Part::Continuous => blk.cont_jacobian(&ti, &u),
        };
        let id = || plan.ids[b].clone();
        let exact = reported.is_some();
        let j = match reported {
            Some(j) => j,
            None => finite_differences(plan, &plan.buf, b, &ti, part),
        };
        check_jacobian(plan, b, &j, part)?;
        if let Some(k) = kinds.as_deref_mut() {
            let m: usize = plan.in_slots[i0..i1].iter().map(|s| s.len).sum();
            if exact {
                k.exact.push(id());
            } else if m + part.len(&**blk) > 0 {
                k.numeric.push(id());
            }
            match part {
                Part::Continuous => k.continuous.push(id()),
                Part::Discrete if blk.has_update() && blk.state_len() == 0 => k.held.push(id()),
                Part::Discrete => {}
            }
        }
        jac.push(j);
    }
    Ok(jac)
}

/// Central differences of block `b`'s `output` and `update` (or, for its continuous part, `derivatives`) with
/// respect to its state and each input element.
fn finite_differences(plan: &Plan, buf: &[f64], b: usize, ti: &Tick, part: Part) -> Jacobian {
    let blk = &plan.blocks[b];
    let nbk = part.len(&**blk);
    let (i0, i1) = plan.in_range[b];
    let slots = &plan.in_slots[i0..i1];
    // The block's inputs copied into a buffer of its own, so one element moves without moving another port that
    // reads the same signal.
    let mut local = Vec::with_capacity(slots.len());
    let mut u0 = Vec::new();
    for s in slots {
        local.push(Slot {
            offset: u0.len(),
            len: s.len,
        });
        u0.extend_from_slice(&buf[s.offset..s.offset + s.len]);
    }
    let m = u0.len();
    let (o0, o1) = plan.out_region[b];
    let p = o1 - o0;
    let (r0, r1) = plan.out_range[b];
    let out_rel = &plan.out_rel[r0..r1];
    let mut x0 = vec![0.0; nbk];
    part.read(&**blk, &mut x0);

    // (x⁺ or ẋ, y) at state x and inputs u.
    let eval = |x: &[f64], u: &[f64]| -> (Vec<f64>, Vec<f64>) {
        let mut c = dyn_clone::clone_box(&**blk);
        if nbk > 0 {
            part.write(&mut *c, x);
        }
        let mut y = buf[o0..o1].to_vec();
        let inputs = Inputs::new(u, &local);
        c.output(ti, &inputs, &mut Outputs::new(&mut y, out_rel));
        let mut xp = vec![0.0; nbk];
        match part {
            Part::Discrete => {
                c.update(ti, &inputs);
                c.read_state(&mut xp);
            }
            Part::Continuous => c.derivatives(ti, &inputs, &mut xp),
        }
        (xp, y)
    };

    let mut j = Jacobian::zeros(nbk, m, p);
    for col in 0..nbk + m {
        let (mut xa, mut xb, mut ua, mut ub) = (x0.clone(), x0.clone(), u0.clone(), u0.clone());
        let v = if col < nbk { x0[col] } else { u0[col - nbk] };
        let h = FD_STEP * v.abs().max(1.0);
        if col < nbk {
            xa[col] += h;
            xb[col] -= h;
        } else {
            ua[col - nbk] += h;
            ub[col - nbk] -= h;
        }
        // The step actually taken, after rounding of v ± h.
        let width = if col < nbk {
            xa[col] - xb[col]
        } else {
            ua[col - nbk] - ub[col - nbk]
        };
        let (xpa, ya) = eval(&xa, &ua);
        let (xpb, yb) = eval(&xb, &ub);
        for r in 0..nbk {
            let v = (xpa[r] - xpb[r]) / width;
            if col < nbk {
                j.a[r * nbk + col] = v;
            } else {
                j.b[r * m + col - nbk] = v;
            }
        }
        for r in 0..p {
            let v = (ya[r] - yb[r]) / width;
            if col < nbk {
                j.c[r * nbk + col] = v;
            } else {
                j.d[r * m + col - nbk] = v;
            }
        }
    }
    j
}

/// A Jacobian of the wrong size is a bug in a block kind; a non-finite one means the model is not differentiable
/// at this point (or a parameter is NaN): both are reported with the block named.
fn check_jacobian(plan: &Plan, b: usize, j: &Jacobian, part: Part) -> Result<(), String> {
    let n = part.len(&*plan.blocks[b]);
    let (i0, i1) = plan.in_range[b];
    let m: usize = plan.in_slots[i0..i1].iter().map(|s| s.len).sum();
    let (o0, o1) = plan.out_region[b];
    let p = o1 - o0;
    let id = &plan.ids[b];
    for (name, mat, len) in [
        ("A", &j.a, n * n),
        ("B", &j.b, n * m),
        ("C", &j.c, p * n),
        ("D", &j.d, p * m),
    ] {
        if mat.len() != len {
            return Err(format!(
                "block `{id}` reported a local {name} of {} entries where {len} were expected: a bug in its kind",
                mat.len()
            ));
        }
        if let Some(i) = mat.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "block `{id}`: its local {name} has {} at entry {i}: the model is not differentiable at this \
                 operating point (a NaN in its signals or parameters, or a kink exactly here); move the \
                 operating point with --at",
                mat[i]
            ));
        }
    }
    Ok(())
}
