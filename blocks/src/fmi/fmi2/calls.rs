//! [`Api`] over the FMI 2 functions of [`super::Lib`]: each call checks its status (OK and Warning pass;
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

impl Api for Inst {
    fn enter_init(&self, tolerance: Option<f64>, t0: f64) -> R {
        // SAFETY: (this and every call below) `comp` is a live component of this library, and every pointer
        // passed points at as many elements as the count passed with it.
        let s = unsafe {
            (self.lib.fns.setup_experiment)(
                self.comp,
                c_int::from(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                t0,
                0,
                0.0,
            )
        };
        self.check("fmi2SetupExperiment", s)?;
        // SAFETY: as above.
        self.check("fmi2EnterInitializationMode", unsafe {
            (self.lib.fns.enter_init)(self.comp)
        })
    }
    fn exit_init(&self) -> R {
        // SAFETY: as in `enter_init`.
        self.check("fmi2ExitInitializationMode", unsafe {
            (self.lib.fns.exit_init)(self.comp)
        })
    }
    fn set(&self, ty: VarType, vr: &[u32], v: &[f64]) -> R {
        debug_assert_eq!(vr.len(), v.len());
        // SAFETY: as in `enter_init`; FMI 2 variables are scalars, so `v` has one value per reference.
        unsafe {
            match ty {
                VarType::Real => self.check(
                    "fmi2SetReal",
                    (self.lib.fns.set_real)(self.comp, vr.as_ptr(), vr.len(), v.as_ptr()),
                ),
                VarType::Integer | VarType::Boolean => {
                    for (r, x) in vr.iter().zip(v) {
                        let i = if ty == VarType::Boolean {
                            c_int::from(*x != 0.0)
                        } else {
                            *x as c_int
                        };
                        if ty == VarType::Integer {
                            self.check(
                                "fmi2SetInteger",
                                (self.lib.fns.set_integer)(self.comp, r, 1, &i),
                            )?;
                        } else {
                            self.check(
                                "fmi2SetBoolean",
                                (self.lib.fns.set_boolean)(self.comp, r, 1, &i),
                            )?;
                        }
                    }
                    Ok(())
                }
            }
        }
    }
    fn get(&self, ty: VarType, vr: &[u32], v: &mut [f64]) -> R {
        debug_assert_eq!(vr.len(), v.len());
        // SAFETY: as in `set`.
        unsafe {
            match ty {
                VarType::Real => self.check(
                    "fmi2GetReal",
                    (self.lib.fns.get_real)(self.comp, vr.as_ptr(), vr.len(), v.as_mut_ptr()),
                ),
                VarType::Integer | VarType::Boolean => {
                    for (r, x) in vr.iter().zip(v) {
                        let mut i: c_int = 0;
                        if ty == VarType::Integer {
                            self.check(
                                "fmi2GetInteger",
                                (self.lib.fns.get_integer)(self.comp, r, 1, &mut i),
                            )?;
                        } else {
                            self.check(
                                "fmi2GetBoolean",
                                (self.lib.fns.get_boolean)(self.comp, r, 1, &mut i),
                            )?;
                        }
                        *x = if ty == VarType::Boolean {
                            f64::from(u8::from(i != 0))
                        } else {
                            f64::from(i)
                        };
                    }
                    Ok(())
                }
            }
        }
    }
    fn do_step(&self, t: f64, h: f64) -> R {
        let f = opt!(self, do_step, "fmi2DoStep");
        // SAFETY: as in `enter_init`.
        self.check("fmi2DoStep", unsafe { f(self.comp, t, h, 1) })
    }
    fn set_time(&self, t: f64) -> R {
        let f = opt!(self, set_time, "fmi2SetTime");
        // SAFETY: as in `enter_init`.
        self.check("fmi2SetTime", unsafe { f(self.comp, t) })
    }
    fn set_states(&self, x: &[f64]) -> R {
        let f = opt!(self, set_states, "fmi2SetContinuousStates");
        // SAFETY: as in `enter_init`.
        self.check("fmi2SetContinuousStates", unsafe {
            f(self.comp, x.as_ptr(), x.len())
        })
    }
    fn get_states(&self, x: &mut [f64]) -> R {
        let f = opt!(self, get_states, "fmi2GetContinuousStates");
        // SAFETY: as in `enter_init`.
        self.check("fmi2GetContinuousStates", unsafe {
            f(self.comp, x.as_mut_ptr(), x.len())
        })
    }
    fn derivatives(&self, dx: &mut [f64]) -> R {
        let f = opt!(self, get_derivatives, "fmi2GetDerivatives");
        // SAFETY: as in `enter_init`.
        self.check("fmi2GetDerivatives", unsafe {
            f(self.comp, dx.as_mut_ptr(), dx.len())
        })
    }
    fn indicators(&self, g: &mut [f64]) -> R {
        let f = opt!(self, get_indicators, "fmi2GetEventIndicators");
        // SAFETY: as in `enter_init`.
        self.check("fmi2GetEventIndicators", unsafe {
            f(self.comp, g.as_mut_ptr(), g.len())
        })
    }
    fn completed_step(&self) -> R<bool> {
        let f = opt!(self, completed, "fmi2CompletedIntegratorStep");
        let (mut event, mut stop) = (0, 0);
        // SAFETY: as in `enter_init`.
        self.check("fmi2CompletedIntegratorStep", unsafe {
            f(self.comp, 1, &mut event, &mut stop)
        })?;
        Ok(event != 0)
    }
    fn enter_event(&self) -> R {
        let f = opt!(self, enter_event, "fmi2EnterEventMode");
        // SAFETY: as in `enter_init`.
        self.check("fmi2EnterEventMode", unsafe { f(self.comp) })
    }
    fn update_discrete(&self) -> R<EventInfo> {
        let f = opt!(self, new_discrete, "fmi2NewDiscreteStates");
        let mut e = EventInfo2::default();
        // SAFETY: as in `enter_init`.
        self.check("fmi2NewDiscreteStates", unsafe { f(self.comp, &mut e) })?;
        Ok(EventInfo {
            again: e.new_discrete_states_needed != 0,
            terminate: e.terminate_simulation != 0,
            next_time: (e.next_event_time_defined != 0).then_some(e.next_event_time),
        })
    }
    fn enter_cont(&self) -> R {
        let f = opt!(self, enter_cont, "fmi2EnterContinuousTimeMode");
        // SAFETY: as in `enter_init`.
        self.check("fmi2EnterContinuousTimeMode", unsafe { f(self.comp) })
    }
    fn reset(&self) -> R {
        // SAFETY: as in `enter_init`.
        self.check("fmi2Reset", unsafe { (self.lib.fns.reset)(self.comp) })
    }
    fn copy_state_to(&self, other: &dyn Api) -> R<bool> {
        let (Some(get), Some(free)) = (self.lib.fns.get_state, self.lib.fns.free_state) else {
            return Ok(false);
        };
        let mut st: *mut c_void = std::ptr::null_mut();
        // SAFETY: as in `enter_init`; the state is freed below by the instance that allocated it.
        self.check("fmi2GetFMUstate", unsafe { get(self.comp, &mut st) })?;
        // SAFETY: `st` was just taken from an instance of the same library and is freed only after.
        let r = unsafe { other.set_raw_state(st) };
        // SAFETY: as in `enter_init`.
        let f = unsafe { free(self.comp, &mut st) };
        r?;
        self.check("fmi2FreeFMUstate", f)?;
        Ok(true)
    }
    unsafe fn set_raw_state(&self, state: *mut c_void) -> R {
        let f = opt!(self, set_state, "fmi2SetFMUstate");
        // SAFETY: the caller hands a live state of this library.
        self.check("fmi2SetFMUstate", unsafe { f(self.comp, state) })
    }
    fn fresh(&self) -> R<Box<dyn Api>> {
        Ok(Box::new(instantiate(&self.lib)?))
    }
    fn log(&self) -> String {
        self.log.take()
    }
}
