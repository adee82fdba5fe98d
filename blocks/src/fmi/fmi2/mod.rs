//! The FMI 2.0 C API, declared by hand from the standard's headers (fmi2FunctionTypes.h), and [`Api`] over it.
//! The shared library is opened once per block (and shared by its clones through an `Arc`); each instance holds
//! its component pointer and its log.

#![allow(unsafe_code)]

use super::api::{status_name, Api, CallError, EventInfo, Log, R};
use super::archive::Unpacked;
use super::model::VarType;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::sync::Arc;

mod calls;

type Comp = *mut c_void;
type Status = c_int;
type Simple = unsafe extern "C" fn(Comp) -> Status;
type GetR = unsafe extern "C" fn(Comp, *const c_uint, usize, *mut f64) -> Status;
type GetI = unsafe extern "C" fn(Comp, *const c_uint, usize, *mut c_int) -> Status;
type SetR = unsafe extern "C" fn(Comp, *const c_uint, usize, *const f64) -> Status;
type SetI = unsafe extern "C" fn(Comp, *const c_uint, usize, *const c_int) -> Status;
type Vec_ = unsafe extern "C" fn(Comp, *mut f64, usize) -> Status;

/// `fmi2CallbackLogger` is variadic (printf-style). It is declared here with its five fixed arguments only: on
/// x86-64 System V (the one platform the block loads binaries for) a variadic call passes the fixed arguments
/// exactly as a non-variadic one, so the callee may ignore the rest. The message is kept unformatted (a `%g`
/// stays `%g`): stable Rust cannot read C varargs.
type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char);

/// `fmi2CallbackFunctions`.
#[repr(C)]
struct Callbacks {
    logger: Logger,
    allocate: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    free: unsafe extern "C" fn(*mut c_void),
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    env: *mut c_void,
}

/// `fmi2EventInfo`.
#[repr(C)]
#[derive(Default)]
struct EventInfo2 {
    new_discrete_states_needed: c_int,
    terminate_simulation: c_int,
    nominals_changed: c_int,
    values_changed: c_int,
    next_event_time_defined: c_int,
    next_event_time: f64,
}

extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

unsafe extern "C" fn logger(
    env: *mut c_void,
    _name: *const c_char,
    status: Status,
    cat: *const c_char,
    msg: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: `env` is the `Log` boxed by the instance, alive until after `fmi2FreeInstance`; the strings are
    // NUL-terminated C strings from the FMU (or null, checked).
    let (log, cat, msg) = unsafe {
        let s = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        };
        (&*(env as *const Log), s(cat), s(msg))
    };
    // The message is the format string itself (see `Logger`): a literal `%` in it is written `%%`.
    log.push(format!(
        "[{} {cat}] {}",
        status_name(status),
        msg.replace("%%", "%")
    ));
}

/// The FMI 2 functions (the optional ones: by interface or capability).
struct Fns {
    instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const Callbacks,
        c_int,
        c_int,
    ) -> Comp,
    free_instance: unsafe extern "C" fn(Comp),
    setup_experiment: unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> Status,
    enter_init: Simple,
    exit_init: Simple,
    reset: Simple,
    get_real: GetR,
    get_integer: GetI,
    get_boolean: GetI,
    set_real: SetR,
    set_integer: SetI,
    set_boolean: SetI,
    get_state: Option<unsafe extern "C" fn(Comp, *mut *mut c_void) -> Status>,
    set_state: Option<unsafe extern "C" fn(Comp, *mut c_void) -> Status>,
    free_state: Option<unsafe extern "C" fn(Comp, *mut *mut c_void) -> Status>,
    do_step: Option<unsafe extern "C" fn(Comp, f64, f64, c_int) -> Status>,
    enter_event: Option<Simple>,
    new_discrete: Option<unsafe extern "C" fn(Comp, *mut EventInfo2) -> Status>,
    enter_cont: Option<Simple>,
    completed: Option<unsafe extern "C" fn(Comp, c_int, *mut c_int, *mut c_int) -> Status>,
    set_time: Option<unsafe extern "C" fn(Comp, f64) -> Status>,
    set_states: Option<unsafe extern "C" fn(Comp, *const f64, usize) -> Status>,
    get_states: Option<Vec_>,
    get_derivatives: Option<Vec_>,
    get_indicators: Option<Vec_>,
}

/// An opened FMI 2 binary. Field order is drop order: the library is closed before its folder is removed.
pub struct Lib {
    fns: Fns,
    cs: bool,
    name: CString,
    token: CString,
    resources: CString,
    _lib: libloading::Library,
    _dir: Arc<Unpacked>,
}

/// Loads `path` (in the unpacked `dir`) for `cs` (co-simulation) or model exchange.
pub fn open(
    path: &std::path::Path,
    dir: Arc<Unpacked>,
    cs: bool,
    token: &str,
    name: &str,
) -> Result<Arc<Lib>, String> {
    // SAFETY: opening a shared library runs its initialisers: that is what importing an FMU means (docs/fmi.md
    // says what cannot be contained).
    let lib = unsafe { libloading::Library::new(path) }
        .map_err(|e| format!("cannot load the FMU's binary {}: {e}", path.display()))?;
    let mut missing = Vec::new();
    macro_rules! sym {
        ($name:literal) => {{
            // SAFETY: the symbol is declared with the signature of the FMI 2.0 standard's header; the pointer is
            // copied out and used only while the library (kept in `Lib`) is loaded.
            match unsafe { lib.get(concat!($name, "\0").as_bytes()) } {
                Ok(s) => Some(*s),
                Err(_) => None,
            }
        }};
    }
    macro_rules! req {
        ($name:literal) => {{
            let s = sym!($name);
            if s.is_none() {
                missing.push($name);
            }
            s
        }};
    }
    let instantiate = req!("fmi2Instantiate");
    let free_instance = req!("fmi2FreeInstance");
    let setup_experiment = req!("fmi2SetupExperiment");
    let enter_init = req!("fmi2EnterInitializationMode");
    let exit_init = req!("fmi2ExitInitializationMode");
    let reset = req!("fmi2Reset");
    let get_real = req!("fmi2GetReal");
    let get_integer = req!("fmi2GetInteger");
    let get_boolean = req!("fmi2GetBoolean");
    let set_real = req!("fmi2SetReal");
    let set_integer = req!("fmi2SetInteger");
    let set_boolean = req!("fmi2SetBoolean");
    let (
        do_step,
        enter_event,
        new_discrete,
        enter_cont,
        completed,
        set_time,
        set_states,
        get_states,
        get_derivatives,
        get_indicators,
    );
    if cs {
        do_step = req!("fmi2DoStep");
        (
            enter_event,
            new_discrete,
            enter_cont,
            completed,
            set_time,
            set_states,
            get_states,
            get_derivatives,
            get_indicators,
        ) = (None, None, None, None, None, None, None, None, None);
    } else {
        do_step = None;
        enter_event = req!("fmi2EnterEventMode");
        new_discrete = req!("fmi2NewDiscreteStates");
        enter_cont = req!("fmi2EnterContinuousTimeMode");
        completed = req!("fmi2CompletedIntegratorStep");
        set_time = req!("fmi2SetTime");
        set_states = req!("fmi2SetContinuousStates");
        get_states = req!("fmi2GetContinuousStates");
        get_derivatives = req!("fmi2GetDerivatives");
        get_indicators = req!("fmi2GetEventIndicators");
    }
    if !missing.is_empty() {
        return Err(format!(
            "the FMU's binary {} lacks {}",
            path.display(),
            missing.join(", ")
        ));
    }
    let (
        Some(instantiate),
        Some(free_instance),
        Some(setup_experiment),
        Some(enter_init),
        Some(exit_init),
        Some(reset),
    ) = (
        instantiate,
        free_instance,
        setup_experiment,
        enter_init,
        exit_init,
        reset,
    )
    else {
        unreachable!("checked above")
    };
    let (
        Some(get_real),
        Some(get_integer),
        Some(get_boolean),
        Some(set_real),
        Some(set_integer),
        Some(set_boolean),
    ) = (
        get_real,
        get_integer,
        get_boolean,
        set_real,
        set_integer,
        set_boolean,
    )
    else {
        unreachable!("checked above")
    };
    let fns = Fns {
        instantiate,
        free_instance,
        setup_experiment,
        enter_init,
        exit_init,
        reset,
        get_real,
        get_integer,
        get_boolean,
        set_real,
        set_integer,
        set_boolean,
        get_state: sym!("fmi2GetFMUstate"),
        set_state: sym!("fmi2SetFMUstate"),
        free_state: sym!("fmi2FreeFMUstate"),
        do_step,
        enter_event,
        new_discrete,
        enter_cont,
        completed,
        set_time,
        set_states,
        get_states,
        get_derivatives,
        get_indicators,
    };
    let uri = format!("file://{}/resources", dir.dir().display());
    let c = |s: &str| CString::new(s).map_err(|_| format!("`{s}` holds a NUL byte"));
    Ok(Arc::new(Lib {
        fns,
        cs,
        name: c(name)?,
        token: c(token)?,
        resources: c(&uri)?,
        _lib: lib,
        _dir: dir,
    }))
}

/// One FMI 2 component.
pub struct Inst {
    lib: Arc<Lib>,
    comp: Comp,
    // Boxed: the FMU keeps pointers to both for the component's lifetime.
    log: Box<Log>,
    _callbacks: Box<Callbacks>,
}

// SAFETY: an FMI 2 component may be called from any thread as long as no two calls on it run at once; the block
// owning `Inst` is `Send` but not `Sync`, and `Inst` is not `Clone`, so calls never overlap.
unsafe impl Send for Inst {}

impl Drop for Inst {
    fn drop(&mut self) {
        // SAFETY: `comp` came from fmi2Instantiate of this library and is freed once.
        unsafe { (self.lib.fns.free_instance)(self.comp) }
    }
}

/// A new component of `lib`.
pub fn instantiate(lib: &Arc<Lib>) -> R<Inst> {
    let log = Box::<Log>::default();
    let callbacks = Box::new(Callbacks {
        logger,
        allocate: calloc,
        free,
        step_finished: None,
        env: &*log as *const Log as *mut c_void,
    });
    // SAFETY: the strings are NUL-terminated and live in `lib`; the callbacks and the log are boxed and live as
    // long as the component (dropped after fmi2FreeInstance).
    let comp = unsafe {
        (lib.fns.instantiate)(
            lib.name.as_ptr(),
            c_int::from(lib.cs),
            lib.token.as_ptr(),
            lib.resources.as_ptr(),
            &*callbacks,
            0,
            // loggingOn: debug logging off (errors are logged regardless; on, every call may log).
            0,
        )
    };
    if comp.is_null() {
        return Err(CallError {
            func: "fmi2Instantiate",
            status: "NULL".into(),
            log: log.take(),
        });
    }
    Ok(Inst {
        lib: lib.clone(),
        comp,
        log,
        _callbacks: callbacks,
    })
}
