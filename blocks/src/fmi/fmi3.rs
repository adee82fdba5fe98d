//! The FMI 3.0 C API, declared by hand from the standard's headers (fmi3FunctionTypes.h), and [`Api`] over it.
//! Only what the `Fmu` block uses: Float64, Int32 and Boolean variables (scalars and arrays), model exchange and
//! co-simulation (no event mode, no early return, no clocks).

#![allow(unsafe_code)]

use super::api::{status_name, Api, CallError, EventInfo, Log, R};
use super::archive::Unpacked;
use super::model::VarType;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::Arc;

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
    // SAFETY: the strings are NUL-terminated and live in `lib`; the log is boxed and outlives the instance.
    let inst = unsafe {
        match (lib.cs, lib.fns.inst_cs, lib.fns.inst_me) {
            (true, Some(f), _) => f(
                n,
                t,
                r,
                false,
                true,
                false,
                false,
                std::ptr::null(),
                0,
                env,
                logger,
                None,
            ),
            (false, _, Some(f)) => f(n, t, r, false, true, env, logger),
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

impl Inst {
    fn check(&self, func: &'static str, s: Status) -> R {
        if (0..=1).contains(&s) {
            Ok(())
        } else {
            Err(CallError {
                func,
                status: status_name(s).into(),
                log: self.log.take(),
            })
        }
    }
}

fn absent(func: &'static str) -> CallError {
    CallError {
        func,
        status: "nothing: the binary does not export it".into(),
        log: String::new(),
    }
}

macro_rules! opt {
    ($self:ident, $f:ident, $name:literal) => {
        $self.lib.fns.$f.ok_or_else(|| absent($name))?
    };
}

/// Values converted per element for Int32 and Boolean, in chunks on the stack (no allocation).
const CHUNK: usize = 64;

impl Api for Inst {
    fn enter_init(&self, tolerance: Option<f64>, t0: f64) -> R {
        // SAFETY: (this and every call below) `inst` is a live instance of this library, and every pointer passed
        // points at as many elements as the count passed with it.
        let s = unsafe {
            (self.lib.fns.enter_init)(
                self.inst,
                tolerance.is_some(),
                tolerance.unwrap_or(0.0),
                t0,
                false,
                0.0,
            )
        };
        self.check("fmi3EnterInitializationMode", s)
    }
    fn exit_init(&self) -> R {
        // SAFETY: as in `enter_init`.
        self.check("fmi3ExitInitializationMode", unsafe {
            (self.lib.fns.exit_init)(self.inst)
        })
    }
    fn set(&self, ty: VarType, vr: &[u32], v: &[f64]) -> R {
        // SAFETY: as in `enter_init`. Int32 and Boolean go one scalar reference at a time (the block sets arrays
        // of those types element by element only when each reference is a scalar; see `Fmu`).
        unsafe {
            match ty {
                VarType::Real => self.check(
                    "fmi3SetFloat64",
                    (self.lib.fns.set_f)(self.inst, vr.as_ptr(), vr.len(), v.as_ptr(), v.len()),
                ),
                VarType::Integer => {
                    let mut a = [0i32; CHUNK];
                    for c in v.chunks(CHUNK) {
                        for (d, x) in a.iter_mut().zip(c) {
                            *d = *x as i32;
                        }
                        self.check(
                            "fmi3SetInt32",
                            (self.lib.fns.set_i)(
                                self.inst,
                                vr.as_ptr(),
                                vr.len(),
                                a.as_ptr(),
                                c.len(),
                            ),
                        )?;
                    }
                    Ok(())
                }
                VarType::Boolean => {
                    let mut a = [false; CHUNK];
                    for c in v.chunks(CHUNK) {
                        for (d, x) in a.iter_mut().zip(c) {
                            *d = *x != 0.0;
                        }
                        self.check(
                            "fmi3SetBoolean",
                            (self.lib.fns.set_b)(
                                self.inst,
                                vr.as_ptr(),
                                vr.len(),
                                a.as_ptr(),
                                c.len(),
                            ),
                        )?;
                    }
                    Ok(())
                }
            }
        }
    }
    fn get(&self, ty: VarType, vr: &[u32], v: &mut [f64]) -> R {
        // SAFETY: as in `set`.
        unsafe {
            match ty {
                VarType::Real => self.check(
                    "fmi3GetFloat64",
                    (self.lib.fns.get_f)(self.inst, vr.as_ptr(), vr.len(), v.as_mut_ptr(), v.len()),
                ),
                VarType::Integer => {
                    let mut a = [0i32; CHUNK];
                    for c in v.chunks_mut(CHUNK) {
                        self.check(
                            "fmi3GetInt32",
                            (self.lib.fns.get_i)(
                                self.inst,
                                vr.as_ptr(),
                                vr.len(),
                                a.as_mut_ptr(),
                                c.len(),
                            ),
                        )?;
                        for (d, x) in c.iter_mut().zip(a) {
                            *d = f64::from(x);
                        }
                    }
                    Ok(())
                }
                VarType::Boolean => {
                    let mut a = [false; CHUNK];
                    for c in v.chunks_mut(CHUNK) {
                        self.check(
                            "fmi3GetBoolean",
                            (self.lib.fns.get_b)(
                                self.inst,
                                vr.as_ptr(),
                                vr.len(),
                                a.as_mut_ptr(),
                                c.len(),
                            ),
                        )?;
                        for (d, x) in c.iter_mut().zip(a) {
                            *d = f64::from(u8::from(x));
                        }
                    }
                    Ok(())
                }
            }
        }
    }
    fn do_step(&self, t: f64, h: f64) -> R {
        let f = opt!(self, do_step, "fmi3DoStep");
        let (mut ev, mut term, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: as in `enter_init`.
        self.check("fmi3DoStep", unsafe {
            f(
                self.inst, t, h, true, &mut ev, &mut term, &mut early, &mut last,
            )
        })
    }
    fn set_time(&self, t: f64) -> R {
        let f = opt!(self, set_time, "fmi3SetTime");
        // SAFETY: as in `enter_init`.
        self.check("fmi3SetTime", unsafe { f(self.inst, t) })
    }
    fn set_states(&self, x: &[f64]) -> R {
        let f = opt!(self, set_states, "fmi3SetContinuousStates");
        // SAFETY: as in `enter_init`.
        self.check("fmi3SetContinuousStates", unsafe {
            f(self.inst, x.as_ptr(), x.len())
        })
    }
    fn get_states(&self, x: &mut [f64]) -> R {
        let f = opt!(self, get_states, "fmi3GetContinuousStates");
        // SAFETY: as in `enter_init`.
        self.check("fmi3GetContinuousStates", unsafe {
            f(self.inst, x.as_mut_ptr(), x.len())
        })
    }
    fn derivatives(&self, dx: &mut [f64]) -> R {
        let f = opt!(self, get_derivatives, "fmi3GetContinuousStateDerivatives");
        // SAFETY: as in `enter_init`.
        self.check("fmi3GetContinuousStateDerivatives", unsafe {
            f(self.inst, dx.as_mut_ptr(), dx.len())
        })
    }
    fn indicators(&self, g: &mut [f64]) -> R {
        let f = opt!(self, get_indicators, "fmi3GetEventIndicators");
        // SAFETY: as in `enter_init`.
        self.check("fmi3GetEventIndicators", unsafe {
            f(self.inst, g.as_mut_ptr(), g.len())
        })
    }
    fn completed_step(&self) -> R<bool> {
        let f = opt!(self, completed, "fmi3CompletedIntegratorStep");
        let (mut event, mut stop) = (false, false);
        // SAFETY: as in `enter_init`.
        self.check("fmi3CompletedIntegratorStep", unsafe {
            f(self.inst, true, &mut event, &mut stop)
        })?;
        Ok(event)
    }
    fn enter_event(&self) -> R {
        let f = opt!(self, enter_event, "fmi3EnterEventMode");
        // SAFETY: as in `enter_init`.
        self.check("fmi3EnterEventMode", unsafe { f(self.inst) })
    }
    fn update_discrete(&self) -> R<EventInfo> {
        let f = opt!(self, update_discrete, "fmi3UpdateDiscreteStates");
        let (mut again, mut term, mut nom, mut val, mut defined, mut next) =
            (false, false, false, false, false, 0.0);
        // SAFETY: as in `enter_init`.
        self.check("fmi3UpdateDiscreteStates", unsafe {
            f(
                self.inst,
                &mut again,
                &mut term,
                &mut nom,
                &mut val,
                &mut defined,
                &mut next,
            )
        })?;
        Ok(EventInfo {
            again,
            terminate: term,
            next_time: defined.then_some(next),
        })
    }
    fn enter_cont(&self) -> R {
        let f = opt!(self, enter_cont, "fmi3EnterContinuousTimeMode");
        // SAFETY: as in `enter_init`.
        self.check("fmi3EnterContinuousTimeMode", unsafe { f(self.inst) })
    }
    fn reset(&self) -> R {
        // SAFETY: as in `enter_init`.
        self.check("fmi3Reset", unsafe { (self.lib.fns.reset)(self.inst) })
    }
    fn copy_state_to(&self, other: &dyn Api) -> R<bool> {
        let (Some(get), Some(free)) = (self.lib.fns.get_state, self.lib.fns.free_state) else {
            return Ok(false);
        };
        let mut st: *mut c_void = std::ptr::null_mut();
        // SAFETY: as in `enter_init`; the state is freed below by the instance that allocated it.
        self.check("fmi3GetFMUState", unsafe { get(self.inst, &mut st) })?;
        // SAFETY: `st` was just taken from an instance of the same library and is freed only after.
        let r = unsafe { other.set_raw_state(st) };
        // SAFETY: as in `enter_init`.
        let f = unsafe { free(self.inst, &mut st) };
        r?;
        self.check("fmi3FreeFMUState", f)?;
        Ok(true)
    }
    unsafe fn set_raw_state(&self, state: *mut c_void) -> R {
        let f = opt!(self, set_state, "fmi3SetFMUState");
        // SAFETY: the caller hands a live state of this library.
        self.check("fmi3SetFMUState", unsafe { f(self.inst, state) })
    }
    fn fresh(&self) -> R<Box<dyn Api>> {
        Ok(Box::new(instantiate(&self.lib)?))
    }
    fn log(&self) -> String {
        self.log.take()
    }
}
