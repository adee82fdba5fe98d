//! Run-time faults of a plan: a non-finite signal, a non-finite derivative, or a solver that cannot go on (step
//! underflow, step budget, chattering surface), named by the signal, continuous state or surface where it appeared.

/// What went wrong where a run stops early.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FaultKind {
    /// A block output became NaN or infinite.
    #[default]
    Signal,
    /// The derivative of a continuous state became NaN or infinite at a solver stage.
    Derivative,
    /// The adaptive solver's step fell below 10 ulp of t: the model is too stiff or discontinuous there.
    StepUnderflow,
    /// The adaptive solver took more than [`MAX_STEPS_PER_TICK`] steps in one tick: the model is stiff there.
    StepBudget,
    /// More than [`MAX_EVENTS_PER_TICK`] zero crossings in one tick: a surface chatters (a sliding mode, Zeno).
    Chattering,
    /// A block failed and said why ([`crate::Block::error`]): an FMU's function returned an error status.
    Block,
}

/// Most Dopri5 steps (accepted and rejected) in one base tick before the run stops with
/// [`FaultKind::StepBudget`]: a non-stiff model needs a handful; a stiff one would need millions, for minutes,
/// with no row logged.
pub const MAX_STEPS_PER_TICK: u64 = 100_000;

/// Most zero crossings located in one base tick before the run stops with [`FaultKind::Chattering`] (Simulink's
/// consecutive zero-crossing check has the same purpose): each crossing advances time by at most the event
/// tolerance, so a surface that the solution slides along would never finish the tick.
pub const MAX_EVENTS_PER_TICK: u64 = 1_000;

/// A non-finite value found in the plan's signals, or a solver failure.
#[derive(Clone, Debug, PartialEq)]
pub struct NonFinite {
    /// `block.port[i]`; for a solver fault, the continuous state `block.name`, or the surface `block.surface[i]`;
    /// for [`FaultKind::Block`], the block's id.
    pub signal: String,
    /// Value found (NaN or ±inf); for a step underflow, the step size; for a budget, the count reached.
    pub value: f64,
    /// Base tick at which it was found (the tick being integrated, for a solver fault).
    pub tick: u64,
    /// Time of that tick, or of the solver stage.
    pub t: f64,
    /// Which fault.
    pub kind: FaultKind,
    /// [`FaultKind::Block`]: the block's own message ([`crate::Block::error`]); empty otherwise.
    pub message: String,
}

impl std::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.kind {
            FaultKind::Signal => write!(
                f,
                "signal `{}` became {} at tick {} (t = {:.4} s)",
                self.signal, self.value, self.tick, self.t
            ),
            FaultKind::Derivative => write!(
                f,
                "the derivative of continuous state `{}` became {} at t = {:.6} s (solver stage in tick {})",
                self.signal, self.value, self.t, self.tick
            ),
            FaultKind::StepUnderflow => write!(
                f,
                "the solver's step size underflowed to {:e} s at t = {:.6} s (tick {}); `{}` has the largest \
                 error estimate: the model is stiff or discontinuous there; loosen rtol/atol, give the block a \
                 zero-crossing surface, or use `solver: Rk4(step: …)`",
                self.value, self.t, self.tick, self.signal
            ),
            FaultKind::StepBudget => write!(
                f,
                "the solver took more than {} steps in tick {} (stopped at t = {:.9} s); `{}` has the largest \
                 error estimate: the model is stiff there (a time constant far below the period); give that \
                 state a slower time constant, or use `solver: Rk4(step: …)` with a step below the fastest time \
                 constant",
                self.value, self.tick, self.t, self.signal
            ),
            FaultKind::Chattering => write!(
                f,
                "surface `{}` crossed zero more than {} times in tick {} (stopped at t = {:.9} s): the solution \
                 slides along it (a sliding mode or a Zeno loop), which an event-located solver cannot step \
                 over; add hysteresis or a boundary layer to the switch, or turn events off \
                 (`solver: Dopri5(events: false)`)",
                self.signal, self.value, self.tick, self.t
            ),
            FaultKind::Block => write!(
                f,
                "block `{}` failed (stopped in tick {}, t = {:.6} s): {}",
                self.signal, self.tick, self.t, self.message
            ),
        }
    }
}

impl std::error::Error for NonFinite {}
