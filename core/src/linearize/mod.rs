//! Linearisation of a plan around its operating point: the discrete model x⁺ = A x + B w, z = C x + D w of one base
//! tick, where x is the state every block shows ([`Block::state_len`]) and the continuous states
//! ([`Block::cont_len`]), w perturbations injected at named ports and z named signals.
//!
//! Each block contributes its local Jacobians at the operating point: exact ones when it reports them
//! ([`Block::jacobian`]: the linear blocks), otherwise central finite differences of a clone's `output` and
//! `update`, one element at a time, with step h = [`FD_STEP`]·max(1, |v|). The local models are then connected
//! through the wires in the output phase's topological order, so no matrix is inverted: a feedthrough path is a
//! chain of products, and an algebraic loop cannot exist (the planner rejected it).
//!
//! A continuous part is linearised in continuous time (ẋ = F x + G z over the tick, with the discrete signals z
//! held as the solver holds them) and discretised exactly at the tick by the matrix exponential: see
//! [`continuous`].
//!
//! Ports named as inputs take an additive perturbation: at an input port only that block sees it, at an output
//! port every reader does. With `open`, an input port is cut from its driver instead (the loop opened there), which
//! is what a loop transfer function needs.
//!
//! [`Block::state_len`]: crate::Block::state_len
//! [`Block::cont_len`]: crate::Block::cont_len
//! [`Block::jacobian`]: crate::Block::jacobian

use crate::block::{Block, Inputs, Jacobian, Outputs, Slot, Tick};
use crate::plan::Plan;

mod continuous;
pub mod expm;

/// Relative step of the central differences: ∛ε of f64, which balances the O(h²) truncation error against the
/// O(ε/h) rounding error (the derivative of a smooth block comes out to about ε^⅔ ≈ 4e-11 relative).
pub const FD_STEP: f64 = 6.055454452393339e-6;

/// A dense row-major matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// `rows × cols` entries, row after row.
    pub data: Vec<f64>,
}

impl Matrix {
    /// A zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Matrix {
        Matrix {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// The rows as nested vectors (RON/JSON output, diagram parameters).
    pub fn to_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows).map(|i| self.row(i).to_vec()).collect()
    }
}

/// What to linearise.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// Ports that take a perturbation (`block.port`, `block.port[i]`, `block.port[a..b]`).
    pub inputs: Vec<String>,
    /// Signals to measure (an output port, or an input port meaning the signal it reads).
    pub outputs: Vec<String>,
    /// Cut the wire into every input port of `inputs` (open loop) instead of adding to it.
    pub open: bool,
    /// How messages name `inputs` (`--loop` for `analyze --loop`, `input` for a design block's parameter);
    /// empty: `--input`.
    pub label: &'static str,
}

/// The linear model of one base tick around the operating point.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearModel {
    /// Sample time: the plan's base period.
    pub dt: f64,
    /// Time of the operating point.
    pub t: f64,
    /// n × n.
    pub a: Matrix,
    /// n × m.
    pub b: Matrix,
    /// p × n.
    pub c: Matrix,
    /// p × m.
    pub d: Matrix,
    /// `block.state` for each of the n states.
    pub states: Vec<String>,
    /// `block.port[i]` for each of the m inputs.
    pub inputs: Vec<String>,
    /// `block.port[i]` for each of the p outputs.
    pub outputs: Vec<String>,
    /// The state at the operating point.
    pub x0: Vec<f64>,
    /// The signals at the inputs' ports at the operating point.
    pub u0: Vec<f64>,
    /// The outputs at the operating point.
    pub y0: Vec<f64>,
    /// x⁺ − x at the operating point: zero at an equilibrium.
    pub residual: Vec<f64>,
    /// Blocks whose exact Jacobians were used.
    pub exact: Vec<String>,
    /// Blocks differentiated by central finite differences.
    pub numeric: Vec<String>,
    /// Blocks with an internal state they do not show (held at its operating value in the model).
    pub held: Vec<String>,
    /// Blocks with continuous states, discretised over the tick by the zero-order hold of the continuous part.
    pub continuous: Vec<String>,
}

/// Where one element of the perturbation vector w enters.
#[derive(Clone, Copy, Debug)]
enum Entry {
    /// Added to (or, open, replacing) element `e` of input port `port` of block `block`.
    Input { block: usize, port: usize, e: usize },
    /// Added to buffer element `offset` (an output port), seen by every reader.
    Output { offset: usize },
}

/// A named port resolved to a block and a direction: input (block, port) or an output.
enum PortRef {
    Input(usize, usize),
    Output(usize, usize),
}

/// Linearises `plan` at its current tick. The `Io` blocks' outputs are taken as they are in the buffer (an adapter
/// has sensed them, or they are zero) and are constant in the model unless named in `inputs`.
pub fn linearize(plan: &Plan, req: &Request) -> Result<LinearModel, String> {
    check_rates(plan)?;
    let (entries, input_names) = resolve_inputs(plan, &req.inputs, req.open, req.label)?;
    let (out_offsets, output_names) = resolve_outputs(plan, &req.outputs)?;

    // The operating point: the signals of this tick's output phase, computed on a copy so the plan is untouched.
    let mut op = plan.clone();
    op.output_phase();
    let tick = plan.tick;
    let t = tick as f64 * plan.base_period;

    let nb = plan.blocks.len();
    // A block shows discrete or continuous states (check_rates refused both), in block order.
    let mut xo = vec![0; nb + 1];
    for b in 0..nb {
        xo[b + 1] = xo[b] + plan.blocks[b].state_len() + plan.blocks[b].cont_len();
    }
    let n = xo[nb];
    let k = entries.len();
    let cols = n + k;

    let mut exact = Vec::new();
    let mut numeric = Vec::new();
    let mut held = Vec::new();
    let mut continuous = Vec::new();
    let mut jac = Vec::with_capacity(nb);
    for b in 0..nb {
        let ti = Tick {
            index: tick,
            t,
            dt: plan.base_period,
        };
        let blk = &plan.blocks[b];
        let part = if blk.cont_len() > 0 {
            continuous.push(plan.ids[b].clone());
            Part::Continuous
        } else {
            Part::Discrete
        };
        let (i0, i1) = plan.in_range[b];
        let u = Inputs::new(&op.buf, &plan.in_slots[i0..i1]);
        let reported = match part {
            Part::Discrete => blk.jacobian(&ti, &u),
            Part::Continuous => blk.cont_jacobian(&ti, &u),
        };
        let j = match reported {
            Some(j) => {
                exact.push(plan.ids[b].clone());
                j
            }
            None => {
                let j = finite_differences(plan, &op.buf, b, &ti, part);
                let m: usize = plan.in_slots[i0..i1].iter().map(|s| s.len).sum();
                if m + part.len(&**blk) > 0 {
                    numeric.push(plan.ids[b].clone());
                }
                j
            }
        };
        check_jacobian(plan, b, &j, part)?;
        if blk.has_update() && blk.state_len() == 0 && part == Part::Discrete {
            held.push(plan.ids[b].clone());
        }
        jac.push(j);
    }
    let model = Local {
        plan,
        jac: &jac,
        entries: &entries,
        open: req.open,
        xo: &xo,
        n,
    };

    // Each signal of the buffer as a row over [x; w], filled in the output phase's order. With neither states nor
    // inputs every row is empty and there is nothing to propagate.
    let mut y = vec![0.0; plan.buf.len() * cols];
    for &b in plan.order.iter().filter(|_| cols > 0) {
        let u = model.inputs(b, &y, cols, n);
        let (o0, o1) = plan.out_region[b];
        let p = o1 - o0;
        let m = u.len() / cols;
        let nbk = xo[b + 1] - xo[b];
        let j = &jac[b];
        for r in 0..p {
            let row = &mut y[(o0 + r) * cols..(o0 + r + 1) * cols];
            for s in 0..nbk {
                row[xo[b] + s] += j.c[r * nbk + s];
            }
            for (q, urow) in u.chunks(cols).enumerate().take(m) {
                let d = j.d[r * m + q];
                if d != 0.0 {
                    row.iter_mut().zip(urow).for_each(|(o, v)| *o += d * v);
                }
            }
        }
        for (w, e) in entries.iter().enumerate() {
            if let Entry::Output { offset } = *e {
                if (o0..o1).contains(&offset) {
                    y[offset * cols + n + w] += 1.0;
                }
            }
        }
    }

    // x⁺ from the complete signal rows (inputs without feedthrough may come from later blocks); the continuous
    // states' rows come from the zero-order hold of the continuous part.
    let mut xp = vec![0.0; n * cols];
    for b in (0..nb).filter(|_| cols > 0) {
        let nbk = xo[b + 1] - xo[b];
        if nbk == 0 || plan.blocks[b].cont_len() > 0 {
            continue;
        }
        let u = model.inputs(b, &y, cols, n);
        let m = u.len() / cols;
        let j = &jac[b];
        for r in 0..nbk {
            let row = &mut xp[(xo[b] + r) * cols..(xo[b] + r + 1) * cols];
            for s in 0..nbk {
                row[xo[b] + s] += j.a[r * nbk + s];
            }
            for (q, urow) in u.chunks(cols).enumerate().take(m) {
                let bb = j.b[r * m + q];
                if bb != 0.0 {
                    row.iter_mut().zip(urow).for_each(|(o, v)| *o += bb * v);
                }
            }
        }
    }

    if cols > 0 {
        continuous::discretise(&model, &y, &mut xp)?;
    }

    let split = |rows: &[f64], nrows: usize| {
        let mut l = Matrix::zeros(nrows, n);
        let mut r = Matrix::zeros(nrows, k);
        for i in 0..nrows {
            l.data[i * n..(i + 1) * n].copy_from_slice(&rows[i * cols..i * cols + n]);
            r.data[i * k..(i + 1) * k].copy_from_slice(&rows[i * cols + n..(i + 1) * cols]);
        }
        (l, r)
    };
    let (a, bm) = split(&xp, n);
    let zrows: Vec<f64> = out_offsets
        .iter()
        .flat_map(|&o| y[o * cols..(o + 1) * cols].iter().copied())
        .collect();
    let (c, d) = split(&zrows, out_offsets.len());

    let (states, x0, residual) = states_at(plan, &op, &xo)?;
    let u0 = entries
        .iter()
        .map(|e| match *e {
            Entry::Input { block, port, e } => {
                let s = plan.in_slots[plan.in_range[block].0 + port];
                op.buf[s.offset + e]
            }
            Entry::Output { offset } => op.buf[offset],
        })
        .collect();
    let y0 = out_offsets.iter().map(|&o| op.buf[o]).collect();
    Ok(LinearModel {
        dt: plan.base_period,
        t,
        a,
        b: bm,
        c,
        d,
        states,
        inputs: input_names,
        outputs: output_names,
        x0,
        u0,
        y0,
        residual,
        exact,
        numeric,
        held,
        continuous,
    })
}

/// Sets state elements by their model names (`block.state`, as [`LinearModel::states`] lists them), e.g. the
/// `states` and `x0` of a model written by `ctrlgraph linearize`, to linearise around another point. Every name must
/// exist; states not named keep their values.
pub fn set_states(plan: &mut Plan, names: &[String], values: &[f64]) -> Result<(), String> {
    if names.len() != values.len() {
        return Err(format!(
            "{} state names but {} values: give one value per name",
            names.len(),
            values.len()
        ));
    }
    for (name, v) in names.iter().zip(values) {
        if !v.is_finite() {
            return Err(format!("state `{name}` = {v}: give a finite value"));
        }
        let found = plan.blocks.iter().enumerate().find_map(|(b, blk)| {
            let local = name.strip_prefix(&format!("{}.", plan.ids[b]))?;
            blk.state_names()
                .iter()
                .position(|s| s == local)
                .map(|i| (b, i))
        });
        let Some((b, i)) = found else {
            let ids = &plan.ids;
            let known: Vec<String> = plan
                .blocks
                .iter()
                .zip(ids)
                .flat_map(|(blk, id)| {
                    blk.state_names()
                        .into_iter()
                        .map(move |s| format!("{id}.{s}"))
                })
                .collect();
            return Err(format!(
                "no state `{name}` in the diagram; its states: {}",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            ));
        };
        let blk = &mut plan.blocks[b];
        let mut x = vec![0.0; blk.state_len()];
        blk.read_state(&mut x);
        x[i] = *v;
        blk.write_state(&x);
    }
    Ok(())
}

/// The model is of one base tick: a block running every N > 1 ticks would make it periodic, not time-invariant.
/// A block with both discrete and continuous states would need its two parts told apart by every kind.
fn check_rates(plan: &Plan) -> Result<(), String> {
    if let Some(b) = (0..plan.blocks.len())
        .find(|&b| plan.blocks[b].cont_len() > 0 && plan.blocks[b].state_len() > 0)
    {
        return Err(format!(
            "block `{}` ({}) shows both discrete and continuous states: linearize handles a block with one kind \
             of state; split it into a discrete and a continuous block",
            plan.ids[b], plan.kinds[b]
        ));
    }
    match plan.every.iter().position(|&e| e != 1) {
        Some(b) => Err(format!(
            "block `{}` runs every {} ticks: linearize handles single-rate diagrams; remove `every` (or give the \
             block the base period) to linearise this diagram",
            plan.ids[b], plan.every[b]
        )),
        None => Ok(()),
    }
}

/// State names, values and x⁺ − x.
type StatesAt = (Vec<String>, Vec<f64>, Vec<f64>);

/// Every state element's name and value, and x⁺ − x at the operating point: one tick of a copy of the plan (its
/// discrete updates and the solver's integration), as a run would take it.
fn states_at(plan: &Plan, op: &Plan, xo: &[usize]) -> Result<StatesAt, String> {
    let n = *xo.last().unwrap_or(&0);
    let (mut names, mut x0, mut residual) = (Vec::with_capacity(n), vec![0.0; n], vec![0.0; n]);
    let mut next = op.clone();
    next.update_phase();
    if let Some(f) = next.cont.as_ref().and_then(|c| c.fault.as_ref()) {
        return Err(format!(
            "integrating one tick from the operating point failed: {f}; move the operating point with --at"
        ));
    }
    for (b, blk) in plan.blocks.iter().enumerate() {
        let nbk = xo[b + 1] - xo[b];
        if nbk == 0 {
            continue;
        }
        let part = if blk.cont_len() > 0 {
            Part::Continuous
        } else {
            Part::Discrete
        };
        let local = part.names(&**blk);
        if local.len() != nbk {
            return Err(format!(
                "block `{}` names {} state elements but shows {}: a bug in its kind",
                plan.ids[b],
                local.len(),
                nbk
            ));
        }
        names.extend(local.iter().map(|s| format!("{}.{s}", plan.ids[b])));
        part.read(&**blk, &mut x0[xo[b]..xo[b + 1]]);
        part.read(&*next.blocks[b], &mut residual[xo[b]..xo[b + 1]]);
        for i in xo[b]..xo[b + 1] {
            residual[i] -= x0[i];
        }
    }
    Ok((names, x0, residual))
}

/// Which of a block's states a local model is about: the discrete ones `update` advances, or the continuous ones
/// the solver integrates (then the model's A and B are ∂ẋ/∂x and ∂ẋ/∂u).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Part {
    Discrete,
    Continuous,
}

impl Part {
    fn len(self, blk: &dyn Block) -> usize {
        match self {
            Part::Discrete => blk.state_len(),
            Part::Continuous => blk.cont_len(),
        }
    }
    fn names(self, blk: &dyn Block) -> Vec<String> {
        match self {
            Part::Discrete => blk.state_names(),
            Part::Continuous => blk.cont_names(),
        }
    }
    fn read(self, blk: &dyn Block, x: &mut [f64]) {
        match self {
            Part::Discrete => blk.read_state(x),
            Part::Continuous => blk.read_cont(x),
        }
    }
    fn write(self, blk: &mut dyn Block, x: &[f64]) {
        match self {
            Part::Discrete => blk.write_state(x),
            Part::Continuous => blk.write_cont(x),
        }
    }
}

/// The local models and the perturbation entries, shared by the output phase and the continuous part.
struct Local<'a> {
    plan: &'a Plan,
    jac: &'a [Jacobian],
    entries: &'a [Entry],
    open: bool,
    /// Offsets of each block's states in x.
    xo: &'a [usize],
    /// Number of states.
    n: usize,
}

impl Local<'_> {
    /// Rows (of `cols` columns, w's first at column `wcol`) of block `b`'s input elements, in port order, read
    /// from the signal rows `y`; an entry at one of them adds its column (or, open, replaces the signal).
    fn inputs(&self, b: usize, y: &[f64], cols: usize, wcol: usize) -> Vec<f64> {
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

/// A port, its element selection and its `block.port` label.
type Resolved = (PortRef, Option<(usize, usize)>, String);

/// Resolves `block.port` (with an optional selection) to a block and a port.
fn resolve(plan: &Plan, name: &str) -> Result<Resolved, String> {
    let e = crate::diagram::Endpoint::parse(name)?;
    let b = plan.block_of(&e)?;
    let spec = &plan.specs[b];
    let pref = if let Some(k) = spec.outputs.iter().position(|p| p.name == e.port) {
        PortRef::Output(b, k)
    } else if let Some(k) = spec.inputs.iter().position(|p| p.name == e.port) {
        PortRef::Input(b, k)
    } else {
        // The same message as a probe of a missing port.
        return Err(plan
            .probe_slot(name)
            .err()
            .map(String::from)
            .unwrap_or_default());
    };
    Ok((pref, e.sel, format!("{}.{}", e.block, e.port)))
}

/// The perturbation entries of `names`; `open` (a loop broken there, `--loop`) needs input ports: the wire into
/// an input is what gets cut, while a perturbation added at an output would leave the loop closed and give the
/// margins of another transfer function.
fn resolve_inputs(
    plan: &Plan,
    names: &[String],
    open: bool,
    label: &str,
) -> Result<(Vec<Entry>, Vec<String>), String> {
    let flag = if label.is_empty() { "--input" } else { label };
    let mut entries = Vec::new();
    let mut labels = Vec::new();
    for name in names {
        let (pref, sel, base) = resolve(plan, name).map_err(|e| format!("{flag} {name}: {e}"))?;
        if let (true, PortRef::Output(b, k)) = (open, &pref) {
            return Err(output_loop_error(plan, flag, name, *b, *k, sel));
        }
        let slot = plan
            .probe_slot(name)
            .map_err(|e| format!("{flag} {name}: {e}"))?;
        let first = sel.map_or(0, |s| s.0);
        for i in 0..slot.len {
            labels.push(format!("{base}[{}]", first + i));
            entries.push(match pref {
                PortRef::Input(b, port) => Entry::Input {
                    block: b,
                    port,
                    e: first + i,
                },
                PortRef::Output(..) => Entry::Output {
                    offset: slot.offset + i,
                },
            });
        }
    }
    let mut seen = std::collections::HashSet::new();
    if let Some(dup) = labels.iter().find(|l| !seen.insert(l.as_str())) {
        return Err(format!(
            "{flag} names `{dup}` twice: give each port (or element) once"
        ));
    }
    Ok((entries, labels))
}

/// An open loop (`--loop`, `--open`) at output port `k` of block `b`: refused, naming the inputs that port drives.
fn output_loop_error(
    plan: &Plan,
    flag: &str,
    name: &str,
    b: usize,
    k: usize,
    sel: Option<(usize, usize)>,
) -> String {
    // Each reader named as a wire end, with the same selection (Endpoint's own `[i]`/`[a..b]` form).
    let readers: Vec<String> = plan
        .wires
        .iter()
        .filter(|w| w.src == b && w.src_port == k)
        .map(|w| {
            let end = crate::diagram::Endpoint {
                block: plan.ids[w.dst].clone(),
                port: plan.specs[w.dst].inputs[w.dst_port].name.clone(),
                sel,
            };
            format!("{flag} {end}")
        })
        .collect();
    let hint = if readers.is_empty() {
        "no input reads it".to_string()
    } else {
        format!(
            "break it where this signal enters a block: {}",
            readers.join(" or ")
        )
    };
    format!(
        "{flag} {name}: `{name}` is an output port, and a loop is broken at an input port (the wire into it is \
         cut); {hint}"
    )
}

fn resolve_outputs(plan: &Plan, names: &[String]) -> Result<(Vec<usize>, Vec<String>), String> {
    let mut offsets = Vec::new();
    let mut labels = Vec::new();
    for name in names {
        let (_, sel, base) = resolve(plan, name).map_err(|e| format!("--output {name}: {e}"))?;
        let slot = plan
            .probe_slot(name)
            .map_err(|e| format!("--output {name}: {e}"))?;
        let first = sel.map_or(0, |s| s.0);
        for i in 0..slot.len {
            labels.push(format!("{base}[{}]", first + i));
            offsets.push(slot.offset + i);
        }
    }
    Ok((offsets, labels))
}
