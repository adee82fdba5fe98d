//! `Fmu(path: "plant.fmu")`: an FMI 2.0 or 3.0 FMU as a block (docs/fmi.md).
//!
//! Co-simulation: `update` sets the inputs and calls `doStep(t, dt)` (dt: the block's own period, `every`
//! included); the outputs read after the step are the next tick's outputs, so no input has direct feedthrough.
//! Model exchange: the diagram's solver integrates the FMU's continuous states (`cont_len`, `derivatives`); its
//! event indicators, and the next time event as `t_next − t`, are zero-crossing surfaces; at each accepted state
//! (`project_cont`) the block calls completedIntegratorStep and, on a sign change, a time event or the FMU's
//! request, runs the event iteration and writes the re-initialised states back.
//!
//! An FMI call that fails makes the block write NaN and return the function, status and the FMU's log messages
//! from [`Block::error`], which the run reports; the block then calls the FMU no more.

use super::api::{Api, CallError, R};
use super::load::{load, Interface, Port, Shared, StartValue};
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::Arc;

ctrlgraph_core::params! {
    /// Parameters of [`Fmu`].
    pub struct FmuParams {
        /// The `.fmu` file, relative to the diagram.
        path: String,
        /// `"auto"` (model exchange when the FMU has it with continuous states, else co-simulation), `"cs"` or
        /// `"me"`.
        interface: Interface = Interface::Auto,
        /// Start values of parameters and inputs by variable name, set before initialisation:
        /// `{"c": 0.8}` (a list for an FMI 3 array, true/false for a Boolean).
        params: BTreeMap<String, StartValue> = BTreeMap::new(),
        /// Tolerance passed to the FMU (setupExperiment / enterInitializationMode); default: the FMU's
        /// DefaultExperiment tolerance, else none.
        tolerance: Option<f64> = None,
    }
}

/// An FMU instance as a block.
pub struct Fmu {
    sh: Arc<Shared>,
    inst: Option<Box<dyn Api>>,
    /// Why the block stopped (set at most once; then the FMU is not called again).
    failed: RefCell<Option<String>>,
    /// Co-simulation: the outputs read after the last step, flattened in port order.
    y: Vec<f64>,
    /// Model exchange: the continuous state, the event indicators at the last accepted state (and a scratch
    /// for new ones), the next time event.
    x: Vec<f64>,
    z: Vec<f64>,
    zn: Vec<f64>,
    next_time: Option<f64>,
    /// The base period and the block's `every`: a co-simulation step ends on the next tick's time.
    base: f64,
    every: u64,
}

impl Fmu {
    /// Loads the FMU and initialises a first instance; every error names the file.
    pub fn new(p: FmuParams, ctx: &ctrlgraph_core::BuildCtx) -> Result<Fmu, Vec<ParamError>> {
        if let Some(t) = p.tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(vec![ParamError::new(
                    "tolerance",
                    format!("`tolerance` is {t}"),
                )
                .hint("give a positive number, e.g. 1e-6")]);
            }
        }
        let sh = Arc::new(load(&p.path, p.interface, &p.params, p.tolerance, ctx)?);
        let inst = sh.first.lock().unwrap_or_else(|e| e.into_inner()).take();
        let mut b = Fmu::empty(sh, inst);
        b.base = ctx.base_period;
        b.every = (ctx.period / ctx.base_period).round().max(1.0) as u64;
        if let Err(e) = b.init() {
            let file = b.sh.file.clone();
            return Err(vec![ParamError::new("path", format!("{file}: initialising the FMU failed: {e}"))
                .hint("check `params` against the FMU's description (the variables its binary accepts), or check the FMU with FMPy")]);
        }
        Ok(b)
    }

    fn empty(sh: Arc<Shared>, inst: Option<Box<dyn Api>>) -> Fmu {
        let ny = sh.outputs.iter().map(|p| p.len).sum();
        Fmu {
            inst,
            failed: RefCell::new(None),
            y: vec![0.0; ny],
            x: vec![0.0; sh.nx],
            z: vec![0.0; sh.nz],
            zn: vec![0.0; sh.nz],
            next_time: None,
            base: 0.0,
            every: 1,
            sh,
        }
    }

    /// The step from this tick to the block's next one, `t_{k+N} − t_k` with `t_k = k · base period` (as the
    /// executor computes tick times): the FMU's time after the step is the next tick's time to the bit, and the
    /// steps are FMPy's (`doStep(t_n, t_{n+1} − t_n)`), not a constant `dt` that drifts from `k · dt` by ulps.
    fn step_to_next(&self, tick: &Tick) -> f64 {
        if self.base > 0.0 {
            (tick.index + self.every) as f64 * self.base - tick.t
        } else {
            tick.dt
        }
    }

    fn api(&self) -> R<&dyn Api> {
        api_of(&self.inst)
    }

    /// Sets the start values, initialises, and (model exchange) runs the initial event iteration; reads the
    /// state and the outputs.
    fn init(&mut self) -> R {
        let f = self.api()?;
        for (ty, vr, v) in &self.sh.starts {
            f.set(*ty, vr, v)?;
        }
        f.enter_init(self.sh.tolerance, 0.0)?;
        f.exit_init()?;
        if self.sh.cs {
            let mut y = std::mem::take(&mut self.y);
            let r = self.read_outputs(&mut y);
            self.y = y;
            return r;
        }
        self.next_time = self.event_iteration()?;
        let f = api_of(&self.inst)?;
        f.enter_cont()?;
        f.get_states(&mut self.x)?;
        f.set_time(0.0)?;
        f.indicators(&mut self.z)?;
        // Every output once (the block reads them at each output phase): a variable the binary does not know
        // fails here, at load.
        let mut y = std::mem::take(&mut self.y);
        let r = self.read_outputs(&mut y);
        self.y = y;
        r
    }

    /// newDiscreteStates / updateDiscreteStates until the FMU is done; the next time event.
    fn event_iteration(&self) -> R<Option<f64>> {
        let f = self.api()?;
        for _ in 0..1000 {
            let e = f.update_discrete()?;
            if e.terminate {
                return Err(CallError {
                    func: if self.sh.version == super::model::Version::V2 {
                        "fmi2NewDiscreteStates"
                    } else {
                        "fmi3UpdateDiscreteStates"
                    },
                    status: "terminateSimulation = true (the FMU asks to stop the simulation)"
                        .into(),
                    log: f.log(),
                });
            }
            if !e.again {
                return Ok(e.next_time);
            }
        }
        Err(CallError {
            func: "the event iteration",
            status: "no fixed point after 1000 rounds".into(),
            log: f.log(),
        })
    }

    fn read_outputs(&self, y: &mut [f64]) -> R {
        let f = self.api()?;
        let mut k = 0;
        for p in &self.sh.outputs {
            f.get(p.ty, &p.vr, &mut y[k..k + p.len])?;
            k += p.len;
        }
        Ok(())
    }

    fn set_inputs(&self, u: &Inputs, only_feedthrough: bool) -> R {
        let f = self.api()?;
        for (i, p) in self.sh.inputs.iter().enumerate() {
            if !only_feedthrough || self.sh.feedthrough[i] {
                f.set(p.ty, &p.vr, u.get(i))?;
            }
        }
        Ok(())
    }

    /// Model exchange: time, state and inputs into the FMU.
    fn stage(&self, t: f64, u: &Inputs, only_feedthrough: bool) -> R {
        let f = self.api()?;
        f.set_time(t)?;
        f.set_states(&self.x)?;
        self.set_inputs(u, only_feedthrough)
    }

    /// Records the first failure (the message names the FMU, the function and the log) and returns whether
    /// `r` failed.
    fn fail<T>(&self, r: R<T>, t: f64) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                let mut f = self.failed.borrow_mut();
                if f.is_none() {
                    *f = Some(format!("{} at t = {t} s: {e}", self.sh.file));
                }
                None
            }
        }
    }

    fn is_failed(&self) -> bool {
        self.failed.borrow().is_some()
    }

    fn project(&mut self, t: f64, x: &mut [f64]) -> R {
        self.x.copy_from_slice(x);
        let f = api_of(&self.inst)?;
        f.set_time(t)?;
        f.set_states(x)?;
        let asked = f.completed_step()?;
        let mut zn = std::mem::take(&mut self.zn);
        let r = f.indicators(&mut zn);
        let crossed = self
            .z
            .iter()
            .zip(&zn)
            .any(|(&a, &b)| (a < 0.0 && b >= 0.0) || (a > 0.0 && b <= 0.0));
        std::mem::swap(&mut self.z, &mut zn);
        self.zn = zn;
        r?;
        if asked || crossed || self.next_time.is_some_and(|te| t >= te) {
            api_of(&self.inst)?.enter_event()?;
            self.next_time = self.event_iteration()?;
            let f = api_of(&self.inst)?;
            f.enter_cont()?;
            f.get_states(x)?;
            self.x.copy_from_slice(x);
            f.indicators(&mut self.z)?;
        }
        Ok(())
    }
}

impl Clone for Fmu {
    /// A new instance of the same FMU (the library is shared), initialised with the same parameters; its FMU
    /// state copied from this one with Get/SetFMUstate when the FMU can, else as after initialisation (a plan is
    /// cloned before it runs, when the two agree).
    fn clone(&self) -> Fmu {
        let inst = self.inst.as_ref().map(|i| i.fresh());
        let mut b = Fmu::empty(self.sh.clone(), None);
        (b.base, b.every) = (self.base, self.every);
        match inst {
            Some(Ok(i)) => b.inst = Some(i),
            Some(Err(e)) => {
                *b.failed.borrow_mut() = Some(format!("{}: a clone's instance: {e}", self.sh.file))
            }
            None => *b.failed.borrow_mut() = self.failed.borrow().clone(),
        }
        if b.inst.is_some() {
            let r = b.init().and_then(|()| {
                if self.sh.can_get_set_state && !self.is_failed() {
                    if let (Some(src), Some(dst)) = (self.inst.as_deref(), b.inst.as_deref()) {
                        src.copy_state_to(dst)?;
                    }
                    b.x.clone_from(&self.x);
                    b.z.clone_from(&self.z);
                    b.y.clone_from(&self.y);
                    b.next_time = self.next_time;
                }
                Ok(())
            });
            b.fail(r, 0.0);
        }
        if self.is_failed() {
            *b.failed.borrow_mut() = self.failed.borrow().clone();
        }
        b
    }
}

/// The instance (a free function, so that it borrows the one field only).
fn api_of(inst: &Option<Box<dyn Api>>) -> R<&dyn Api> {
    inst.as_deref().ok_or_else(|| CallError {
        func: "fmiInstantiate",
        status: "no instance".into(),
        log: String::new(),
    })
}

fn nan(y: &mut Outputs, ports: &[Port]) {
    for i in 0..ports.len() {
        y.get(i).fill(f64::NAN);
    }
}

impl Block for Fmu {
    fn spec(&self) -> BlockSpec {
        let shape = |p: &Port| {
            if p.len == 1 {
                Shape::SCALAR
            } else {
                Shape::vector(p.len)
            }
        };
        let spec = |p: &Port, doc: &'static str| PortSpec {
            unit: p.unit,
            ..PortSpec::output(&p.name, shape(p)).doc(doc)
        };
        BlockSpec {
            inputs: self
                .sh
                .inputs
                .iter()
                .enumerate()
                .map(|(i, p)| PortSpec {
                    feedthrough: self.sh.feedthrough[i],
                    ..spec(p, "an input variable of the FMU")
                })
                .collect(),
            outputs: self
                .sh
                .outputs
                .iter()
                .map(|p| spec(p, "an output variable of the FMU"))
                .collect(),
        }
    }

    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        if self.is_failed() {
            return nan(y, &self.sh.outputs);
        }
        if self.sh.cs {
            let mut k = 0;
            for (i, p) in self.sh.outputs.iter().enumerate() {
                y.set(i, &self.y[k..k + p.len]);
                k += p.len;
            }
            return;
        }
        let r = self.stage(tick.t, u, true).and_then(|()| {
            let f = self.api()?;
            for (i, p) in self.sh.outputs.iter().enumerate() {
                f.get(p.ty, &p.vr, y.get(i))?;
            }
            Ok(())
        });
        if self.fail(r, tick.t).is_none() {
            nan(y, &self.sh.outputs);
        }
    }

    fn update(&mut self, tick: &Tick, u: &Inputs) {
        if !self.sh.cs || self.is_failed() {
            return;
        }
        let mut y = std::mem::take(&mut self.y);
        let r = self
            .set_inputs(u, false)
            .and_then(|()| self.api()?.do_step(tick.t, self.step_to_next(tick)))
            .and_then(|()| self.read_outputs(&mut y));
        self.y = y;
        self.fail(r, tick.t);
    }

    fn has_update(&self) -> bool {
        self.sh.cs
    }

    fn reset(&mut self) {
        *self.failed.borrow_mut() = None;
        self.next_time = None;
        let r = self
            .api()
            .and_then(|f| f.reset())
            .and_then(|()| self.init());
        self.fail(r, 0.0);
    }

    fn cont_len(&self) -> usize {
        if self.sh.cs {
            0
        } else {
            self.sh.nx
        }
    }

    fn cont_names(&self) -> Vec<String> {
        self.sh.state_names.clone()
    }

    fn read_cont(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }

    fn write_cont(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }

    fn derivatives(&self, tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        if !self.is_failed() {
            let r = self
                .stage(tick.t, u, false)
                .and_then(|()| self.api()?.derivatives(dx));
            if self.fail(r, tick.t).is_some() {
                return;
            }
        }
        dx.fill(f64::NAN);
    }

    fn project_cont(&mut self, tick: &Tick, x: &mut [f64]) {
        if !self.is_failed() {
            let r = self.project(tick.t, x);
            self.fail(r, tick.t);
        }
    }

    /// The event indicators, and `t_next − t` for the next time event (1 when none is defined).
    fn surfaces(&self) -> usize {
        if self.sh.cs {
            0
        } else {
            self.sh.nz + 1
        }
    }

    fn surface(&self, tick: &Tick, u: &Inputs, g: &mut [f64]) {
        let nz = self.sh.nz;
        g[nz] = self.next_time.map_or(1.0, |te| te - tick.t);
        if self.is_failed() || nz == 0 {
            return;
        }
        let r = self
            .stage(tick.t, u, false)
            .and_then(|()| self.api()?.indicators(&mut g[..nz]));
        self.fail(r, tick.t);
    }

    fn error(&self) -> Option<String> {
        self.failed.borrow().clone()
    }
}

/// Registers `Fmu`.
pub fn register(r: &mut Registry) {
    r.register::<FmuParams, Fmu, _>(
        "Fmu",
        "fmi",
        "Runs an FMI 2.0 or 3.0 FMU (Linux x86-64 binary) inside the diagram: one input port per causality=\"input\" \
         variable and one output port per causality=\"output\" variable, named after the variable (characters other \
         than letters, digits and `_` become `_`), with the variable's unit; Real/Float64, Integer/Int32 and \
         Boolean as numbers, FMI 3 arrays as vectors. `interface: \"cs\"` steps the FMU's own solver once per tick \
         (doStep over the block's period; no feedthrough); `\"me\"` lets the diagram's solver integrate its \
         continuous states, its event indicators and time events located as zero crossings; `\"auto\"` (default) \
         takes model exchange when the FMU has it with continuous states. `params` sets start values of parameters and inputs before \
         initialisation. An FMI error stops the run naming the block, the function and the FMU's log. See \
         docs/fmi.md.",
        "path: \"target/fmi/fmi2/MassSpringDamper.fmu\", interface: \"me\", params: {\"c\": 0.4}",
        Fmu::new,
    );
}
