//! The `Block` trait every block kind implements, its port declarations, and the views through which a block reads
//! its inputs and writes its outputs during a tick.
//!
//! A block is two-phase, as in Simulink and Drake: [`Block::output`] computes outputs from state and, for inputs
//! declared `feedthrough`, from this tick's inputs; [`Block::update`] then advances the state with this tick's
//! inputs. Feedback through a block without feedthrough (a plant, a unit delay) is therefore legal, and a cycle of
//! feedthrough ports is an algebraic loop.

#![allow(unsafe_code)]

use crate::shape::Shape;
use dyn_clone::DynClone;
use std::marker::PhantomData;

/// The shape a port declares: fixed, or inferred from the wire connected to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PortShape {
    /// A shape known from the block's parameters.
    Fixed(Shape),
    /// Taken from whatever is wired to it (inputs) or decided by [`Block::infer`] (outputs).
    Inferred,
}

/// Largest number of elements one signal may have (2²⁰, 8 MiB of f64). A diagram asking for more is almost
/// certainly a typo (an extra digit in a size) and would otherwise exhaust memory before any message is shown.
pub const MAX_WIDTH: usize = 1 << 20;

/// Largest number of input or output ports of one block (a `count`, a `sizes` list).
pub const MAX_PORTS: usize = 1024;

/// Largest signal buffer of a whole plan, in elements (2²⁶, 512 MiB of f64).
pub const MAX_BUFFER: usize = 1 << 26;

/// Declaration of one input or output port.
#[derive(Clone, Debug, PartialEq)]
pub struct PortSpec {
    /// Port name as written in wires (`block.name`).
    pub name: String,
    /// Declared shape.
    pub shape: PortShape,
    /// Quantity/unit tag (`"m"`, `"m/s"`, `"N"`, `"cmd"`…); two tagged ends of a wire must agree.
    pub unit: Option<&'static str>,
    /// Inputs only: this input is read by [`Block::output`] (direct feedthrough).
    pub feedthrough: bool,
    /// Inputs only: the port may be left unconnected (it then reads zeros).
    pub optional: bool,
    /// One-line description for the block catalog.
    pub doc: &'static str,
}

impl PortSpec {
    /// A required input with direct feedthrough.
    pub fn input(name: &str, shape: Shape) -> Self {
        PortSpec {
            name: name.to_string(),
            shape: PortShape::Fixed(shape),
            unit: None,
            feedthrough: true,
            optional: false,
            doc: "",
        }
    }
    /// An output.
    pub fn output(name: &str, shape: Shape) -> Self {
        PortSpec {
            feedthrough: false,
            ..PortSpec::input(name, shape)
        }
    }
    /// A port whose shape is inferred from its connection.
    pub fn inferred(mut self) -> Self {
        self.shape = PortShape::Inferred;
        self
    }
    /// Marks an input as read only by `update` (no direct feedthrough).
    pub fn no_feedthrough(mut self) -> Self {
        self.feedthrough = false;
        self
    }
    /// Marks an input as optional (reads zeros when unconnected).
    pub fn optional(mut self) -> Self {
        self.optional = true;
        self
    }
    /// Attaches a unit tag.
    pub fn unit(mut self, unit: &'static str) -> Self {
        self.unit = Some(unit);
        self
    }
    /// Attaches a catalog description.
    pub fn doc(mut self, doc: &'static str) -> Self {
        self.doc = doc;
        self
    }
}

/// Everything a block declares about itself.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BlockSpec {
    /// Input ports, in index order.
    pub inputs: Vec<PortSpec>,
    /// Output ports, in index order.
    pub outputs: Vec<PortSpec>,
}

/// Timing of the current step, as seen by one block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    /// Base-tick index since the start of the run.
    pub index: u64,
    /// Time of this tick, `index * base_period`, in seconds.
    pub t: f64,
    /// The block's own period (`every × base period`), in seconds.
    pub dt: f64,
}

/// Location of a signal in the plan's buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot {
    /// Offset of the first element.
    pub offset: usize,
    /// Number of elements.
    pub len: usize,
}

/// Read access to a block's inputs. Each input is a slice of the producer's output: wires copy nothing.
///
/// The view is a raw pointer into the plan's buffer because, during `output`, the block's own output region is
/// borrowed mutably beside it. The planner makes that sound and cheap: every slot lies inside the buffer (checked
/// by [`Inputs::new`] for views built by hand), and the output phase's slot table points an input wired from the
/// block's own outputs at the buffer's zero region instead, so no slot it hands out overlaps the region being
/// written and each `get` is two loads, with no comparison or bounds check on the buffer (docs/performance.md §1).
pub struct Inputs<'a> {
    buf: *const f64,
    slots: &'a [Slot],
    _buf: PhantomData<&'a [f64]>,
}

impl<'a> Inputs<'a> {
    /// Builds a view over a whole buffer (used for the update phase and by tests of single blocks).
    ///
    /// # Panics
    /// When a slot lies outside `buf`.
    pub fn new(buf: &'a [f64], slots: &'a [Slot]) -> Self {
        for s in slots {
            assert!(
                s.offset + s.len <= buf.len(),
                "input slot {s:?} outside a buffer of {}",
                buf.len()
            );
        }
        // SAFETY: every slot was just checked to lie inside `buf`, which outlives the view and is borrowed shared.
        unsafe { Inputs::from_raw(buf.as_ptr(), slots) }
    }

    /// A view over the buffer at `buf`.
    ///
    /// # Safety
    /// Every slot must lie inside the buffer, and no element a slot covers may be written for `'a` (the plan
    /// guarantees both for its own views: see the type's description).
    #[inline]
    pub(crate) unsafe fn from_raw(buf: *const f64, slots: &'a [Slot]) -> Self {
        Inputs {
            buf,
            slots,
            _buf: PhantomData,
        }
    }

    /// Input `i` as a slice. During `output`, a port wired from the block's own output reads zeros (only legal for
    /// inputs without feedthrough, which `output` does not read).
    #[inline]
    pub fn get(&self, i: usize) -> &'a [f64] {
        let s = self.slots[i];
        // SAFETY: the slot lies inside the buffer and nothing writes it while the view lives (see `from_raw`).
        unsafe { std::slice::from_raw_parts(self.buf.add(s.offset), s.len) }
    }

    /// Input `i` as a scalar (its first element).
    #[inline]
    pub fn scalar(&self, i: usize) -> f64 {
        self.get(i)[0]
    }

    /// Input `i` copied into a fixed-size array (its shape was checked at planning time).
    #[inline]
    pub fn array<const N: usize>(&self, i: usize) -> [f64; N] {
        let mut a = [0.0; N];
        a.copy_from_slice(&self.get(i)[..N]);
        a
    }

    /// Number of inputs.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// True when the block has no inputs.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }
}

/// Write access to a block's outputs. Every slot lies inside the block's output region (checked by
/// [`Outputs::new`], or by the planner), so `get` needs no bounds check, and the view is two words and a pointer.
pub struct Outputs<'a> {
    buf: *mut f64,
    slots: &'a [Slot],
    _buf: PhantomData<&'a mut [f64]>,
}

impl<'a> Outputs<'a> {
    /// A view over `buf` where `slots` are relative to `buf` (used by tests of single blocks).
    ///
    /// # Panics
    /// When a slot lies outside `buf`.
    pub fn new(buf: &'a mut [f64], slots: &'a [Slot]) -> Self {
        for s in slots {
            assert!(
                s.offset + s.len <= buf.len(),
                "output slot {s:?} outside a buffer of {}",
                buf.len()
            );
        }
        // SAFETY: every slot was just checked to lie inside `buf`, which the view borrows mutably.
        unsafe { Outputs::from_raw(buf.as_mut_ptr(), slots) }
    }

    /// A view of the region starting at `buf`, which `slots` are relative to.
    ///
    /// # Safety
    /// Every slot must lie inside the region, and nothing else may read or write the region for `'a`.
    #[inline]
    pub(crate) unsafe fn from_raw(buf: *mut f64, slots: &'a [Slot]) -> Self {
        Outputs {
            buf,
            slots,
            _buf: PhantomData,
        }
    }

    /// Output `i` as a mutable slice.
    #[inline]
    pub fn get(&mut self, i: usize) -> &mut [f64] {
        let s = self.slots[i];
        // SAFETY: every slot lies inside the region the view owns (see `new` and `from_raw`); `&mut self` keeps
        // two slices of it from living at once.
        unsafe { std::slice::from_raw_parts_mut(self.buf.add(s.offset), s.len) }
    }

    /// Writes `v` into output `i`.
    #[inline]
    pub fn set(&mut self, i: usize, v: &[f64]) {
        self.get(i).copy_from_slice(v);
    }

    /// Writes a scalar into output `i`.
    #[inline]
    pub fn set_scalar(&mut self, i: usize, v: f64) {
        self.get(i)[0] = v;
    }
}

/// A block of a diagram. Object-safe and clonable (through `dyn-clone`) so a whole plan can be cloned for parallel
/// runs. Implementations must not allocate in `output` or `update`.
pub trait Block: DynClone + Send {
    /// Port declarations. Called at planning time, never per tick.
    fn spec(&self) -> BlockSpec;

    /// Called at planning time once the shapes of all inputs are known, for blocks with inferred ports; the block
    /// fixes its output shapes (so that a later `spec()` returns them) or explains why the inputs are unacceptable.
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let _ = inputs;
        Ok(())
    }

    /// Computes this tick's outputs from the state and the feedthrough inputs.
    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs);

    /// Advances the state with this tick's inputs. Blocks without state keep the default.
    fn update(&mut self, tick: &Tick, u: &Inputs) {
        let _ = (tick, u);
    }

    /// Whether `update` does anything. A block whose `update` is a no-op returns false so the executor skips it
    /// (asked once, at planning time).
    fn has_update(&self) -> bool {
        true
    }

    /// Restores the initial state (a clone of a fresh plan is equivalent).
    fn reset(&mut self) {}

    /// Number of state elements the block shows to analysis (`linearize`, `analyze`): the values its `update`
    /// changes and its outputs depend on, as Drake's discrete state. A block with an `update` that shows none has
    /// its state held at the operating point; `linearize` lists such blocks.
    fn state_len(&self) -> usize {
        0
    }

    /// Names of the state elements (`state_len` of them), e.g. `"x[0]"` or `"dq.x"`; the model names a state
    /// `block.name`.
    fn state_names(&self) -> Vec<String> {
        (0..self.state_len()).map(|i| format!("x[{i}]")).collect()
    }

    /// Copies the state into `x` (`state_len` elements). Analysis only: may allocate.
    fn read_state(&self, x: &mut [f64]) {
        let _ = x;
    }

    /// Sets the state from `x` (`state_len` elements). Analysis only: may allocate.
    fn write_state(&mut self, x: &[f64]) {
        let _ = x;
    }

    /// The block's exact Jacobians at the current state and inputs `u`, for blocks that know them (linear ones,
    /// and bilinear ones such as a state feedback with a gain input); `None` makes `linearize` use central finite
    /// differences of `output` and `update` instead.
    fn jacobian(&self, tick: &Tick, u: &Inputs) -> Option<Jacobian> {
        let _ = (tick, u);
        None
    }

    /// The exact Jacobians of the continuous part at the current continuous state and inputs `u`, for blocks
    /// that know them: A = ∂ẋ/∂x and B = ∂ẋ/∂u of [`Block::derivatives`], C = ∂y/∂x and D = ∂y/∂u of `output`,
    /// with x the [`Block::cont_len`] continuous states. `None` makes `linearize` use central differences.
    fn cont_jacobian(&self, tick: &Tick, u: &Inputs) -> Option<Jacobian> {
        let _ = (tick, u);
        None
    }

    /// The parameters that may change between ticks (gains, limits, set-points, weights of an online design), with
    /// their current values; structural ones (sizes, models, modes) are never listed. Asked at a tick boundary,
    /// never per tick: may allocate.
    fn tunables(&self) -> Vec<Tunable> {
        Vec::new()
    }

    /// Sets tunable parameter `name` (one of [`Block::tunables`], `value` of its length and finite: the caller
    /// checked both) at a tick boundary, before the next output phase; the state is kept. `Err` (the reason) when
    /// the value is not acceptable to the block, which then keeps its old value. May allocate.
    fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), String> {
        let _ = value;
        Err(format!("`{name}` is not tunable"))
    }

    /// Number of continuous state elements (Drake's continuous state, Simulink's `NumContStates`): values the
    /// diagram's solver integrates between base ticks from [`Block::derivatives`]. The block keeps them itself;
    /// the solver reads them with [`Block::read_cont`] and sets them before every stage with
    /// [`Block::write_cont`], so `output` computes from the state of the stage being evaluated. Asked once, at
    /// planning time.
    fn cont_len(&self) -> usize {
        0
    }

    /// Names of the continuous state elements (`cont_len` of them); messages name a state `block.name`.
    fn cont_names(&self) -> Vec<String> {
        (0..self.cont_len()).map(|i| format!("x[{i}]")).collect()
    }

    /// Copies the continuous state into `x` (`cont_len` elements). Must not allocate.
    fn read_cont(&self, x: &mut [f64]) {
        let _ = x;
    }

    /// Sets the continuous state from `x` (`cont_len` elements). Must not allocate.
    fn write_cont(&mut self, x: &[f64]) {
        let _ = x;
    }

    /// The time derivative of the continuous state at `tick.t`, from the state last written and the inputs `u`
    /// (every input may be read here, feedthrough or not). Must not allocate.
    fn derivatives(&self, tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        let _ = (tick, u, dx);
    }

    /// Called with every state the solver accepts (the end of each step, never a stage): brings it back into
    /// the block's feasible set (an integrator's limits) and lets the block fix its mode for the next step, so a
    /// discontinuity in the derivative switches at a step boundary, not between the stages of one step.
    /// `tick.t` is the time of the accepted state (a model-exchange FMU handles its events there).
    fn project_cont(&mut self, tick: &Tick, x: &mut [f64]) {
        let _ = (tick, x);
    }

    /// Why the block failed, when it did: a block that calls code which can fail at run time (an FMU, an external
    /// library) writes NaN into its outputs (or derivatives) and returns the reason here. The executor asks only
    /// after it found a non-finite value or a solver fault ([`crate::Plan::check_finite`]), so the happy path
    /// costs nothing; the run then stops with [`crate::fault::FaultKind::Block`] and this message.
    fn error(&self) -> Option<String> {
        None
    }

    /// Number of zero-crossing surfaces (Simulink's zero crossings): functions of time, inputs and state whose
    /// sign change marks a discontinuity in the block's output or derivative (a step edge, a saturation limit, a
    /// switch threshold). The solver locates each sign change to a tolerance and steps onto it, so the edge is
    /// not smeared over a step. Asked once, at planning time, after `infer`.
    fn surfaces(&self) -> usize {
        0
    }

    /// Values of the surfaces (`surfaces` of them) at `tick.t` with inputs `u` and the state last written. Must
    /// not allocate.
    fn surface(&self, tick: &Tick, u: &Inputs, g: &mut [f64]) {
        let _ = (tick, u, g);
    }
}

/// A parameter a block lets change between ticks ([`Block::tunables`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Tunable {
    /// Its name, as the diagram writes it (`kp`).
    pub name: &'static str,
    /// Its current value, flattened (a matrix row after row); its length is fixed.
    pub value: Vec<f64>,
}

impl Tunable {
    /// Parameter `name` at `value`.
    pub fn new(name: &'static str, value: &[f64]) -> Self {
        Tunable {
            name,
            value: value.to_vec(),
        }
    }
}

/// A block's local linear model around its operating point: x⁺ = A x + B u, y = C x + D u, with x its
/// [`Block::state_len`] state elements, u all its input elements and y all its output elements, each in port order.
/// Matrices are dense, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Jacobian {
    /// n × n.
    pub a: Vec<f64>,
    /// n × m.
    pub b: Vec<f64>,
    /// p × n.
    pub c: Vec<f64>,
    /// p × m.
    pub d: Vec<f64>,
}

impl Jacobian {
    /// All-zero matrices for `n` states, `m` input and `p` output elements.
    pub fn zeros(n: usize, m: usize, p: usize) -> Self {
        Jacobian {
            a: vec![0.0; n * n],
            b: vec![0.0; n * m],
            c: vec![0.0; p * n],
            d: vec![0.0; p * m],
        }
    }
}

dyn_clone::clone_trait_object!(Block);
