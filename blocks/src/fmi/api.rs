//! What the `Fmu` block asks of an FMU instance, the same for FMI 2 and 3 ([`Api`], implemented in `fmi2/`
//! and `fmi3/`), the per-instance log that the FMU's logger callback fills, and the error of a failed call.

#![allow(unsafe_code)] // one `unsafe fn` in the trait: `Api::set_raw_state` takes a raw FMU state.

use super::model::VarType;
use std::collections::VecDeque;
use std::sync::Mutex;

/// Messages kept per instance (the last ones; older are dropped).
const LOG_KEEP: usize = 16;

/// The messages an instance's logger callback received. Boxed, so its address (the callback's environment
/// pointer) is stable while the instance lives.
#[derive(Debug, Default)]
pub struct Log(Mutex<VecDeque<String>>);

impl Log {
    /// Keeps `msg` (the last [`LOG_KEEP`]).
    pub fn push(&self, msg: String) {
        let mut q = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if q.len() == LOG_KEEP {
            q.pop_front();
        }
        q.push_back(msg);
    }

    /// The messages so far, joined by "; ", and forgets them.
    pub fn take(&self) -> String {
        let mut q = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let s = q.iter().cloned().collect::<Vec<_>>().join("; ");
        q.clear();
        s
    }
}

/// A failed FMI call: the function, the status it returned, and what the FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct CallError {
    /// `fmi2DoStep`, `fmi3GetFloat64`, ….
    pub func: &'static str,
    /// `Error`, `Fatal`, `Discard`, or why the call could not be made.
    pub status: String,
    /// The FMU's log messages up to the failure (may be empty).
    pub log: String,
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} returned {}", self.func, self.status)?;
        if self.log.is_empty() {
            f.write_str(" (the FMU logged nothing)")
        } else {
            write!(f, "; the FMU logged: {}", self.log)
        }
    }
}

/// The status names shared by FMI 2 and 3 (0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal, 5 Pending).
pub fn status_name(s: i32) -> &'static str {
    match s {
        0 => "OK",
        1 => "Warning",
        2 => "Discard",
        3 => "Error",
        4 => "Fatal",
        5 => "Pending",
        _ => "an unknown status",
    }
}

/// The result of an FMI call.
pub type R<T = ()> = Result<T, CallError>;

/// What the event iteration's last call said.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventInfo {
    /// Another round of newDiscreteStates/updateDiscreteStates is needed.
    pub again: bool,
    /// The model asks to stop the simulation.
    pub terminate: bool,
    /// The next time event, when one is defined.
    pub next_time: Option<f64>,
}

/// One FMU instance. Methods take `&self`: the instance lives behind a C pointer, and the block's `derivatives`
/// and `surface` (which take `&self`) must call it; the instance is never shared between threads (the block is
/// `Send`, not `Sync`).
pub trait Api: Send {
    /// `fmi2SetupExperiment` + `fmi2EnterInitializationMode`, or `fmi3EnterInitializationMode`.
    fn enter_init(&self, tolerance: Option<f64>, t0: f64) -> R;
    /// `ExitInitializationMode`.
    fn exit_init(&self) -> R;
    /// Sets variables of type `ty` (their value references `vr`, their values flattened in `v`).
    fn set(&self, ty: VarType, vr: &[u32], v: &[f64]) -> R;
    /// Gets variables of type `ty` into `v`.
    fn get(&self, ty: VarType, vr: &[u32], v: &mut [f64]) -> R;
    /// Co-simulation: `DoStep(t, h)`.
    fn do_step(&self, t: f64, h: f64) -> R;
    /// Model exchange: `SetTime`.
    fn set_time(&self, t: f64) -> R;
    /// `SetContinuousStates`.
    fn set_states(&self, x: &[f64]) -> R;
    /// `GetContinuousStates`.
    fn get_states(&self, x: &mut [f64]) -> R;
    /// `GetDerivatives` / `GetContinuousStateDerivatives`.
    fn derivatives(&self, dx: &mut [f64]) -> R;
    /// `GetEventIndicators`.
    fn indicators(&self, g: &mut [f64]) -> R;
    /// `CompletedIntegratorStep`: true when the FMU asks for an event.
    fn completed_step(&self) -> R<bool>;
    /// `EnterEventMode`.
    fn enter_event(&self) -> R;
    /// `NewDiscreteStates` / `UpdateDiscreteStates`.
    fn update_discrete(&self) -> R<EventInfo>;
    /// `EnterContinuousTimeMode`.
    fn enter_cont(&self) -> R;
    /// `Reset`: back to the state after instantiation.
    fn reset(&self) -> R;
    /// Copies this instance's FMU state into `other` (`GetFMUstate` here, `SetFMUstate` there); `Ok(false)`
    /// when the FMU cannot get and set its state.
    fn copy_state_to(&self, other: &dyn Api) -> R<bool>;
    /// `SetFMUstate` of a state taken by another instance of the same FMU (see `copy_state_to`).
    ///
    /// # Safety
    /// `state` must come from `GetFMUstate` of an instance of the same library and still be allocated.
    unsafe fn set_raw_state(&self, state: *mut std::ffi::c_void) -> R;
    /// A fresh instance of the same FMU, interface and name.
    fn fresh(&self) -> R<Box<dyn Api>>;
    /// The messages logged so far (and forgets them).
    fn log(&self) -> String;
}
