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

use crate::plan::Plan;

mod continuous;
pub mod expm;
mod local;

use local::{Local, Part};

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
    /// Sample time: the plan's base period, or N of them for a multi-rate diagram lifted over N ticks.
    pub dt: f64,
    /// Base ticks one step of the model spans (1 unless the diagram is multi-rate).
    pub ticks: u64,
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
///
/// A multi-rate diagram (blocks with `every`) is periodic: its model is lifted over one period of its rates, N
/// base ticks (the least common multiple of the `every`s), from a tick where every block runs, with w held over
/// the period and z read at its first tick; `dt` is then N base periods.
pub fn linearize(plan: &Plan, req: &Request) -> Result<LinearModel, String> {
    check_states(plan)?;
    let ticks = lifted_ticks(plan)?;
    let (entries, input_names) = resolve_inputs(plan, &req.inputs, req.open, req.label)?;
    let (out_offsets, output_names) = resolve_outputs(plan, &req.outputs)?;

    let nb = plan.blocks.len();
    // A block shows discrete or continuous states (check_states refused both), in block order.
    let mut xo = vec![0; nb + 1];
    for b in 0..nb {
        xo[b + 1] = xo[b] + plan.blocks[b].state_len() + plan.blocks[b].cont_len();
    }
    let n = xo[nb];
    let k = entries.len();
    let cols = n + k;

    // Rows over [x₀; w]: of the states (x₀ itself at the start) and of every signal of the buffer. With neither
    // states nor inputs every row is empty and there is nothing to propagate.
    let mut x = vec![0.0; n * cols];
    for i in 0..n {
        x[i * cols + i] = 1.0;
    }
    let mut y = vec![0.0; plan.buf.len() * cols];
    let mut zrows = Vec::new();
    let mut kinds = local::Kinds::default();
    // The operating point moves along a copy, so the plan is untouched.
    let mut op = plan.clone();
    let (mut u0, mut y0) = (Vec::new(), Vec::new());
    for i in 0..ticks {
        op.output_phase();
        let active: Vec<bool> = plan.every.iter().map(|&e| op.tick % e == 0).collect();
        let jac = local::jacobians(&op, &active, (i == 0).then_some(&mut kinds))?;
        let model = Local {
            plan: &op,
            jac: &jac,
            active: &active,
            entries: &entries,
            open: req.open,
            xo: &xo,
            n,
        };
        if cols > 0 {
            model.outputs(&mut y, &x);
            let mut xn = x.clone();
            model.updates(&y, &x, &mut xn);
            continuous::discretise(&model, &y, &x, &mut xn)?;
            x = xn;
        }
        if i == 0 {
            zrows = out_offsets
                .iter()
                .flat_map(|&o| y[o * cols..(o + 1) * cols].iter().copied())
                .collect();
            u0 = entries
                .iter()
                .map(|e| match *e {
                    Entry::Input { block, port, e } => {
                        let s = plan.in_slots[plan.in_range[block].0 + port];
                        op.buf[s.offset + e]
                    }
                    Entry::Output { offset } => op.buf[offset],
                })
                .collect();
            y0 = out_offsets.iter().map(|&o| op.buf[o]).collect();
        }
        op.update_phase();
        if let Some(f) = op.cont.as_ref().and_then(|c| c.fault.as_ref()) {
            return Err(format!(
                "integrating from the operating point failed: {f}; move the operating point with --at"
            ));
        }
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
    let (a, bm) = split(&x, n);
    let (c, d) = split(&zrows, out_offsets.len());
    let (states, x0, residual) = states_at(plan, &op, &xo)?;
    Ok(LinearModel {
        dt: plan.base_period * ticks as f64,
        ticks,
        t: plan.tick as f64 * plan.base_period,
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
        exact: kinds.exact,
        numeric: kinds.numeric,
        held: kinds.held,
        continuous: kinds.continuous,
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

/// A block with both discrete and continuous states would need its two parts told apart by every kind.
fn check_states(plan: &Plan) -> Result<(), String> {
    match (0..plan.blocks.len())
        .find(|&b| plan.blocks[b].cont_len() > 0 && plan.blocks[b].state_len() > 0)
    {
        Some(b) => Err(format!(
            "block `{}` ({}) shows both discrete and continuous states: linearize handles a block with one kind \
             of state; split it into a discrete and a continuous block",
            plan.ids[b], plan.kinds[b]
        )),
        None => Ok(()),
    }
}

/// Most base ticks a lifted model spans: the rates of a diagram whose `every`s have a larger common multiple
/// would make a model of minutes of propagation, and such a period is rarely meant.
pub const MAX_LIFTED_TICKS: u64 = 10_000;

/// The period of the diagram's rates in base ticks (1 when single-rate), checked to start at the operating point.
fn lifted_ticks(plan: &Plan) -> Result<u64, String> {
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let mut ticks: u64 = 1;
    for (b, &e) in plan.every.iter().enumerate() {
        ticks = (ticks / gcd(ticks, e))
            .checked_mul(e)
            .filter(|&t| t <= MAX_LIFTED_TICKS)
            .ok_or_else(|| {
                format!(
                    "the blocks' rates repeat only after more than {MAX_LIFTED_TICKS} ticks (block `{}` runs \
                     every {e}): linearize lifts a multi-rate diagram over one period of its rates; give the \
                     blocks `every`s with a smaller common multiple",
                    plan.ids[b]
                )
            })?;
    }
    if plan.tick % ticks != 0 {
        let at = |k: u64| k as f64 * plan.base_period;
        let next = plan.tick.div_ceil(ticks) * ticks;
        return Err(format!(
            "the operating point t = {} s (tick {}) is not a tick where every block runs: this multi-rate diagram \
             repeats every {ticks} ticks ({} s), and its model is lifted over that period from such a tick; \
             choose --at a multiple of {} s, e.g. {} s",
            at(plan.tick),
            plan.tick,
            at(ticks),
            at(ticks),
            at(next)
        ));
    }
    Ok(ticks)
}

/// State names, values and x⁺ − x.
type StatesAt = (Vec<String>, Vec<f64>, Vec<f64>);

/// Every state element's name and value at the operating point, and x⁺ − x: `next` is the copy of the plan
/// advanced over the model's step (its discrete updates and the solver's integration), as a run takes it.
fn states_at(plan: &Plan, next: &Plan, xo: &[usize]) -> Result<StatesAt, String> {
    let n = *xo.last().unwrap_or(&0);
    let (mut names, mut x0, mut residual) = (Vec::with_capacity(n), vec![0.0; n], vec![0.0; n]);
    for (b, blk) in plan.blocks.iter().enumerate() {
        let nbk = xo[b + 1] - xo[b];
        if nbk == 0 {
            continue;
        }
        let part = Part::of(&**blk);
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
