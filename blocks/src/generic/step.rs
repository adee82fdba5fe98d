//! `Step`: a source that switches from one value to another at a given time.

use super::values::{common_shape, Array};
use crate::ports::ports;
use crate::validate::number;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Step`].
    pub struct StepParams {
        /// Switching time in seconds.
        time: f64 = 1.0,
        /// Value before `time`: a number (broadcast) or a list.
        before: Array = Array::number(0.0),
        /// Value from `time` on: a number (broadcast) or a list.
        after: Array = Array::number(1.0),
    }
}

/// y = `before` while t < `time`, `after` from then on.
#[derive(Clone, Debug)]
pub struct Step {
    time: f64,
    shape: Shape,
    before: Vec<f64>,
    after: Vec<f64>,
}

impl Step {
    /// Checks the parameters.
    pub fn new(p: StepParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        number(
            "time",
            p.time,
            false,
            "use a finite time in seconds",
            &mut errs,
        );
        let before = p
            .before
            .dense("before", false)
            .map_err(|e| errs.push(e))
            .ok();
        let after = p.after.dense("after", false).map_err(|e| errs.push(e)).ok();
        let (Some(before), Some(after)) = (before, after) else {
            return Err(errs);
        };
        let shape = match common_shape(&[("before", &before), ("after", &after)]) {
            Ok(s) => s.unwrap_or(Shape::SCALAR),
            Err(e) => {
                errs.push(e);
                return Err(errs);
            }
        };
        if !errs.is_empty() {
            return Err(errs);
        }
        Ok(Step {
            time: p.time,
            shape,
            before: before.expand(shape.len()),
            after: after.expand(shape.len()),
        })
    }
}

impl Step {
    /// The switching time as `output` applies it: `time` less a tolerance far below the period.
    fn edge(&self, tick: &Tick) -> f64 {
        self.time - 1e-9 * tick.dt.max(f64::MIN_POSITIVE)
    }
}

/// Port indices (see [`crate::ports`]).
impl Step {
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Step {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", self.shape)
                    .doc("`before`, then `after` from `time` on"),
            ],
        }
    }
    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        // Tick times are index × period, so a step written at 0.3 s may land on 0.30000000000000004 or on
        // 0.29999999999999999; a tolerance far below any period makes it switch on the tick the user meant.
        let switched = tick.t >= self.edge(tick);
        y.set(
            Self::OUT_Y,
            if switched { &self.after } else { &self.before },
        );
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// The edge, t − `time`: a continuous solver steps onto it instead of smearing the step over a step.
    fn surfaces(&self) -> usize {
        1
    }
    fn surface(&self, tick: &Tick, _u: &Inputs, g: &mut [f64]) {
        g[0] = tick.t - self.edge(tick);
    }
}

/// Registers `Step`.
pub fn register(r: &mut Registry) {
    r.register::<StepParams, Step, _>(
        "Step",
        "generic",
        "A step: y = `before` for t < `time`, y = `after` for t ≥ `time` (t is the tick's time, index × base \
         period). `before` and `after` are numbers or lists; a bare number is broadcast to the length of the \
         other, and two bare numbers give a [1] signal. No inputs.",
        "time: 0.5, before: 0.0, after: [1.0, 2.0]",
        |p, _| Step::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::{Inputs, Outputs, Slot, Tick};

    #[test]
    fn switches_on_the_tick_of_its_time() {
        // time 0.03 s with a 0.01 s period: ticks 0, 1, 2 are before, 3 onwards after.
        let mut h = Harness::new("Step", "time: 0.03, before: 0.5, after: [1, 2]", &[]);
        assert_close(
            &h.run(&[], 5)[0],
            &[0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0, 2.0, 1.0, 2.0],
        );
    }

    #[test]
    fn switches_despite_rounding_of_tick_times() {
        // With a 0.3 s period, tick 3 is at 3 × 0.3 = 0.8999999999999999 s: a step at 0.9 s must switch there.
        let mut b = build("Step", "time: 0.9").unwrap();
        let mut y = [0.0];
        let slots = [Slot { offset: 0, len: 1 }];
        let tick = Tick {
            index: 3,
            t: 3.0 * 0.3,
            dt: 0.3,
        };
        assert!(tick.t < 0.9);
        b.output(
            &tick,
            &Inputs::new(&[], &[]),
            &mut Outputs::new(&mut y, &slots),
        );
        assert_eq!(y, [1.0]);
    }

    #[test]
    fn surface_is_time_to_the_edge() {
        let b = build("Step", "time: 0.25").unwrap();
        assert_eq!(b.surfaces(), 1);
        let mut g = [0.0];
        // Zero where `output` switches: 1e-9 periods before `time`, so at t = `time` it is already positive.
        let edge = 0.25 - 1e-9 * 0.01;
        for t in [0.0, 0.25, 1.0] {
            let tick = Tick {
                index: 0,
                t,
                dt: 0.01,
            };
            b.surface(&tick, &Inputs::new(&[], &[]), &mut g);
            assert_eq!(g, [t - edge]);
        }
        assert!(g[0] > 0.0);
        b.surface(
            &Tick {
                index: 0,
                t: 0.25,
                dt: 0.01,
            },
            &Inputs::new(&[], &[]),
            &mut g,
        );
        assert!(g[0] > 0.0 && g[0] < 1e-10, "{g:?}");
    }

    #[test]
    fn rejects_disagreeing_lengths() {
        let e = build_err("Step", "before: [0, 0], after: [1, 1, 1]");
        assert!(
            e.contains("`after` has shape [3] but `before` has shape [2]"),
            "{e}"
        );
    }
}
