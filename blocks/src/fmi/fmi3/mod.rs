//! The FMI 3.0 C API, declared by hand from the standard's headers (fmi3FunctionTypes.h), and [`Api`] over it.
//! Only what the `Fmu` block uses: Float64, Int32 and Boolean variables (scalars and arrays), model exchange and
//! co-simulation (no event mode, no early return, no clocks).

#![allow(unsafe_code)]

use super::api::{status_name, Api, CallError, EventInfo, Log, R};
use super::archive::Unpacked;
use super::model::VarType;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::Arc;

mod calls;

type Inst_ = *mut c_void;
type Status = c_int;
type Simple = unsafe extern "C" fn(Inst_) -> Status;
type GetF = unsafe extern "C" fn(Inst_, *const u32, usize, *mut f64, usize) -> Status;
type GetI = unsafe extern "C" fn(Inst_, *const u32, usize, *mut i32, usize) -> Status;
type GetB = unsafe extern "C" fn(Inst_, *const u32, usize, *mut bool, usize) -> Status;
type SetF = unsafe extern "C" fn(Inst_, *const u32, usize, *const f64, usize) -> Status;
type SetI = unsafe extern "C" fn(Inst_, *const u32, usize, *const i32, usize) -> Status;
type SetB = unsafe extern "C" fn(Inst_, *const u32, usize, *const bool, usize) -> Status;
type Vec_ = unsafe extern "C" fn(Inst_, *mut f64, usize) -> Status;
type Logger = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);
type Intermediate =
    unsafe extern "C" fn(*mut c_void, f64, bool, bool, bool, bool, *mut bool, *mut f64);

unsafe extern "C" fn logger(
    env: *mut c_void,
    status: Status,
    cat: *const c_char,
    msg: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: `env` is the `Log` boxed by the instance, alive until after `fmi3FreeInstance`; the strings are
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
    log.push(format!("[{} {cat}] {msg}", status_name(status)));
}

struct Fns {
    inst_me: Option<
        unsafe extern "C" fn(
            *const c_char,
            *const c_char,
            *const c_char,
            bool,
            bool,
            *mut c_void,
            Logger,
        ) -> Inst_,
    >,
    #[allow(clippy::type_complexity)]
    inst_cs: Option<
        unsafe extern "C" fn(
            *const c_char,
            *const c_char,
            *const c_char,
            bool,
            bool,
            bool,
            bool,
            *const u32,
            usize,
            *mut c_void,
            Logger,
            Option<Intermediate>,
        ) -> Inst_,
    >,
    free_instance: unsafe extern "C" fn(Inst_),
    enter_init: unsafe extern "C" fn(Inst_, bool, f64, f64, bool, f64) -> Status,
    exit_init: Simple,
    reset: Simple,
    get_f: GetF,
    get_i: GetI,
    get_b: GetB,
    set_f: SetF,
    set_i: SetI,
    set_b: SetB,
    get_state: Option<unsafe extern "C" fn(Inst_, *mut *mut c_void) -> Status>,
    set_state: Option<unsafe extern "C" fn(Inst_, *mut c_void) -> Status>,
    free_state: Option<unsafe extern "C" fn(Inst_, *mut *mut c_void) -> Status>,
    #[allow(clippy::type_complexity)]
    do_step: Option<
        unsafe extern "C" fn(
            Inst_,
            f64,
            f64,
            bool,
            *mut bool,
            *mut bool,
            *mut bool,
            *mut f64,
        ) -> Status,
    >,
    enter_event: Option<Simple>,
    #[allow(clippy::type_complexity)]
    update_discrete: Option<
        unsafe extern "C" fn(
            Inst_,
            *mut bool,
            *mut bool,
            *mut bool,
            *mut bool,
            *mut bool,
            *mut f64,
        ) -> Status,
    >,
    enter_cont: Option<Simple>,
    completed: Option<unsafe extern "C" fn(Inst_, bool, *mut bool, *mut bool) -> Status>,
    set_time: Option<unsafe extern "C" fn(Inst_, f64) -> Status>,
    set_states: Option<unsafe extern "C" fn(Inst_, *const f64, usize) -> Status>,
    get_states: Option<Vec_>,
    get_derivatives: Option<Vec_>,
    get_indicators: Option<Vec_>,
}

/// An opened FMI 3 binary. Field order is drop order: the library is closed before its folder is removed.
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
            // SAFETY: the symbol is declared with the signature of the FMI 3.0 standard's header; the pointer is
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
    macro_rules! when {
        ($on:expr, $name:literal) => {
            if $on {
                req!($name)
            } else {
                None
            }
        };
    }
    let me = !cs;
    let fns = (|| {
        Some(Fns {
            inst_me: when!(me, "fmi3InstantiateModelExchange"),
            inst_cs: when!(cs, "fmi3InstantiateCoSimulation"),
            free_instance: req!("fmi3FreeInstance")?,
            enter_init: req!("fmi3EnterInitializationMode")?,
            exit_init: req!("fmi3ExitInitializationMode")?,
            reset: req!("fmi3Reset")?,
            get_f: req!("fmi3GetFloat64")?,
            get_i: req!("fmi3GetInt32")?,
            get_b: req!("fmi3GetBoolean")?,
            set_f: req!("fmi3SetFloat64")?,
            set_i: req!("fmi3SetInt32")?,
            set_b: req!("fmi3SetBoolean")?,
            get_state: sym!("fmi3GetFMUState"),
            set_state: sym!("fmi3SetFMUState"),
            free_state: sym!("fmi3FreeFMUState"),
            do_step: when!(cs, "fmi3DoStep"),
            enter_event: when!(me, "fmi3EnterEventMode"),
            update_discrete: when!(me, "fmi3UpdateDiscreteStates"),
            enter_cont: when!(me, "fmi3EnterContinuousTimeMode"),
            completed: when!(me, "fmi3CompletedIntegratorStep"),
            set_time: when!(me, "fmi3SetTime"),
            set_states: when!(me, "fmi3SetContinuousStates"),
            get_states: when!(me, "fmi3GetContinuousStates"),
            get_derivatives: when!(me, "fmi3GetContinuousStateDerivatives"),
            get_indicators: when!(me, "fmi3GetEventIndicators"),
        })
    })();
    let fns = match fns {
        Some(f) if missing.is_empty() => f,
        _ => {
            return Err(format!(
                "the FMU's binary {} lacks {}",
                path.display(),
                missing.join(", ")
            ))
        }
    };
    let res = format!("{}/resources/", dir.dir().display());
    let c = |s: &str| CString::new(s).map_err(|_| format!("`{s}` holds a NUL byte"));
    Ok(Arc::new(Lib {
        fns,
        cs,
        name: c(name)?,
        token: c(token)?,
        resources: c(&res)?,
        _lib: lib,
        _dir: dir,
    }))
}

/// One FMI 3 instance.
pub struct Inst {
    lib: Arc<Lib>,
    inst: Inst_,
    // Boxed: the FMU keeps a pointer to it (its instance environment) for the instance's lifetime.
    log: Box<Log>,
}

// SAFETY: FMI 3 lets an instance be called from any thread as long as no two calls on it run at once; the block
// owning `Inst` is `Send` but not `Sync`, and `Inst` is not `Clone`, so calls never overlap.
unsafe impl Send for Inst {}

impl Drop for Inst {
    fn drop(&mut self) {
        // SAFETY: `inst` came from an fmi3Instantiate… of this library and is freed once.
        unsafe { (self.lib.fns.free_instance)(self.inst) }
    }
}

/// A new instance of `lib`.
pub fn instantiate(lib: &Arc<Lib>) -> R<Inst> {
    let log = Box::<Log>::default();
    let env = &*log as *const Log as *mut c_void;
    let (n, t, r) = (
        lib.name.as_ptr(),
        lib.token.as_ptr(),
        lib.resources.as_ptr(),
    );
    // visible = false, loggingOn = false (errors are logged regardless; debug logging may log every call), and for
    // co-simulation no event mode, no early return, no intermediate variables.
    // SAFETY: the strings are NUL-terminated and live in `lib`; the log is boxed and outlives the instance.
    let inst = unsafe {
        match (lib.cs, lib.fns.inst_cs, lib.fns.inst_me) {
            (true, Some(f), _) => f(
                n,
                t,
                r,
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                env,
                logger,
                None,
            ),
            (false, _, Some(f)) => f(n, t, r, false, false, env, logger),
            _ => std::ptr::null_mut(),
        }
    };
    let func = if lib.cs {
        "fmi3InstantiateCoSimulation"
    } else {
        "fmi3InstantiateModelExchange"
    };
    if inst.is_null() {
        return Err(CallError {
            func,
            status: "NULL".into(),
            log: log.take(),
        });
    }
    Ok(Inst {
        lib: lib.clone(),
        inst,
        log,
    })
}
