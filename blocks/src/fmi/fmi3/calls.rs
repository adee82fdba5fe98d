//! [`Api`] over the FMI 3 functions of [`super::Lib`]: each call checks its status (OK and Warning pass;
//! Discard, Error and Fatal are a [`CallError`] with the FMU's log).

#![allow(unsafe_code)]

use super::*;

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
        })?;
        if term {
            return Err(CallError {
                func: "fmi3DoStep",
                status: "terminateSimulation = true (the FMU asks to stop the simulation)".into(),
                log: self.log.take(),
            });
        }
        Ok(())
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
