//! `Integrator`: the continuous integrator 1/s, with optional limits and a reset input.

use crate::generic::values::{check_input_shape, common_shape, Array, Dense};
use crate::ports::ports;
use crate::validate::limits;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Integrator`]. Each is a number (every element) or a list (one per element).
    pub struct IntegratorParams {
        /// Initial state x(0), also the value a reset restores: a number (broadcast; shape inferred from `u`) or
        /// a list (fixes the shape, which an integrator in a feedback loop of shape-inferring blocks needs:
        /// `initial: [1.0]`, not `1.0`).
        initial: Array = Array::number(0.0),
        /// Lower limit of the state (`-inf`: none).
        lower: Array = Array::number(f64::NEG_INFINITY),
        /// Upper limit of the state (`inf`: none).
        upper: Array = Array::number(f64::INFINITY),
    }
}

/// ẋ = u, y = x, with x held in [lower, upper] and reset to `initial` on a rising edge of `reset`.
#[derive(Clone, Debug)]
pub struct Integrator {
    initial: Dense,
    lower: Dense,
    upper: Dense,
    /// Fixed by list parameters, else inferred from `u`.
    shape: Option<Shape>,
    x0: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    x: Vec<f64>,
    /// `reset` at the previous major step (a rising edge is ≤ 0 then, > 0 now).
    reset_was: f64,
    /// Per element: −1 at the lower limit, +1 at the upper, 0 inside; fixed at each accepted solver step.
    mode: Vec<i8>,
}

impl Integrator {
    /// Checks the parameters.
    pub fn new(p: IntegratorParams) -> Result<Self, Vec<ParamError>> {
        let initial = p.initial.dense("initial", false);
        let lower = p.lower.dense("lower", true);
        let upper = p.upper.dense("upper", true);
        let (initial, lower, upper) = match (initial, lower, upper) {
            (Ok(i), Ok(l), Ok(u)) => (i, l, u),
            (i, l, u) => return Err(i.err().into_iter().chain(l.err()).chain(u.err()).collect()),
        };
        let shape = common_shape(&[("initial", &initial), ("lower", &lower), ("upper", &upper)])
            .map_err(|e| vec![e])?;
        let mut b = Integrator {
            initial,
            lower,
            upper,
            shape: None,
            x0: vec![],
            lo: vec![],
            hi: vec![],
            x: vec![],
            reset_was: 0.0,
            mode: vec![],
        };
        b.resize(shape.unwrap_or(Shape::SCALAR))?;
        b.shape = shape;
        Ok(b)
    }

    fn resize(&mut self, s: Shape) -> Result<(), Vec<ParamError>> {
        let n = s.len();
        self.x0 = self.initial.expand(n);
        self.lo = self.lower.expand(n);
        self.hi = self.upper.expand(n);
        limits(&self.lo, &self.hi).map_err(|e| vec![e])?;
        if let Some(i) = (0..n).find(|&i| !(self.lo[i]..=self.hi[i]).contains(&self.x0[i])) {
            return Err(vec![ParamError::new(
                "initial",
                format!(
                    "`initial` element {i} is {} but the limits are [{}, {}]",
                    self.x0[i], self.lo[i], self.hi[i]
                ),
            )
            .hint("start the state inside [lower, upper]")]);
        }
        self.x = self.x0.clone();
        self.mode = vec![0; n];
        self.set_mode();
        Ok(())
    }

    fn set_mode(&mut self) {
        for (i, m) in self.mode.iter_mut().enumerate() {
            let x = self.x[i];
            *m = if x >= self.hi[i] {
                1
            } else if x <= self.lo[i] {
                -1
            } else {
                0
            };
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl Integrator {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Input `reset`.
    const IN_RESET: usize = 1;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Integrator {
    fn spec(&self) -> BlockSpec {
        let s = self.shape.unwrap_or(Shape::SCALAR);
        let (mut u, mut y) = (PortSpec::input("u", s), PortSpec::output("y", s));
        if self.shape.is_none() {
            (u, y) = (u.inferred(), y.inferred());
        }
        BlockSpec {
            inputs: ports![
                Self::IN_U => u.no_feedthrough().doc("derivative of the state"),
                Self::IN_RESET => PortSpec::input("reset", Shape::SCALAR)
                    .no_feedthrough()
                    .optional()
                    .doc("a rising edge (≤ 0 to > 0) at a tick sets the state back to `initial`"),
            ],
            outputs: ports![Self::OUT_Y => y.doc("the state x")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = check_input_shape(self.shape, "u", inputs[Self::IN_U])?;
        self.resize(s).map_err(|e| {
            e.into_iter()
                .map(|e| e.message)
                .collect::<Vec<_>>()
                .join("; ")
        })?;
        self.shape = Some(s);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        y.set(Self::OUT_Y, &self.x);
    }
    /// The reset, at major steps only (the solver then integrates from the restored state).
    fn update(&mut self, _tick: &Tick, u: &Inputs) {
        let r = u.scalar(Self::IN_RESET);
        if r > 0.0 && self.reset_was <= 0.0 {
            self.x.copy_from_slice(&self.x0);
            self.set_mode();
        }
        self.reset_was = r;
    }
    fn reset(&mut self) {
        self.x.copy_from_slice(&self.x0);
        self.reset_was = 0.0;
        self.set_mode();
    }
    fn cont_len(&self) -> usize {
        self.x.len()
    }
    fn read_cont(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn write_cont(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    /// ẋ = u, except 0 at a limit while u pushes outwards (Simulink's limited integrator). Whether the state is
    /// at a limit is the mode of the step, not read from each stage's state: a stage past the limit inside a
    /// step that starts below it still integrates u, the step overshoots, and the limit's surface lands the
    /// solver on the time it is reached.
    fn derivatives(&self, _tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        for (i, (d, &v)) in dx.iter_mut().zip(u.get(Self::IN_U)).enumerate() {
            *d = if (self.mode[i] > 0 && v > 0.0) || (self.mode[i] < 0 && v < 0.0) {
                0.0
            } else {
                v
            };
        }
    }
    /// ẋ = u and y = x, with ∂ẋ/∂u = 0 for an element held at a limit that u pushes against (as `derivatives`);
    /// the `reset` input (edges at ticks) has no derivative.
    fn cont_jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let n = self.x.len();
        let m: usize = (0..u.len()).map(|i| u.get(i).len()).sum();
        let mut j = Jacobian::zeros(n, m, n);
        for (i, &v) in u.get(Self::IN_U).iter().enumerate() {
            let held = (self.mode[i] > 0 && v > 0.0) || (self.mode[i] < 0 && v < 0.0);
            j.b[i * m + i] = if held { 0.0 } else { 1.0 };
            j.c[i * n + i] = 1.0;
        }
        Some(j)
    }
    fn project_cont(&mut self, _tick: &Tick, x: &mut [f64]) {
        for (i, v) in x.iter_mut().enumerate() {
            *v = v.max(self.lo[i]).min(self.hi[i]);
        }
        self.x.copy_from_slice(x);
        self.set_mode();
    }
    /// x_i − lower_i and x_i − upper_i (a constant for an open side), so the solver lands on the time a limit is
    /// reached.
    fn surfaces(&self) -> usize {
        // None without a finite limit: each tracked surface costs the solver an evaluation per step.
        if self.lo.iter().chain(&self.hi).any(|v| v.is_finite()) {
            2 * self.x.len()
        } else {
            0
        }
    }
    fn surface(&self, _tick: &Tick, _u: &Inputs, g: &mut [f64]) {
        for (i, g) in g.chunks_exact_mut(2).enumerate() {
            g[0] = if self.lo[i].is_finite() {
                self.x[i] - self.lo[i]
            } else {
                1.0
            };
            g[1] = if self.hi[i].is_finite() {
                self.x[i] - self.hi[i]
            } else {
                -1.0
            };
        }
    }
}

/// Registers `Integrator`.
pub fn register(r: &mut Registry) {
    r.register::<IntegratorParams, Integrator, _>(
        "Integrator",
        "continuous",
        "Continuous integrator: ẋ = u, y = x, x(0) = `initial`, integrated by the diagram's solver between ticks. \
         With `lower`/`upper` the state stays in [lower, upper] (ẋ = 0 at a limit while u pushes outwards) and \
         the solver locates the time a limit is reached. A rising edge of the optional `reset` input at a tick \
         (≤ 0 before, > 0 now) sets x back to `initial`. `u` has no feedthrough, so an integrator may close a \
         feedback loop. Parameters are numbers (every element; the shape is inferred from `u`) or lists; in a loop \
         where no block fixes the shape (Integrator → Gain → Integrator), give a list: `initial: [1.0]`.",
        "initial: 0.0, upper: 1.0",
        |p, _| Integrator::new(p),
    );
}
