//! `ZeroOrderHold`: samples its input every N ticks and holds it in between.

use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`ZeroOrderHold`].
    pub struct ZeroOrderHoldParams {
        /// Sample every `steps` base ticks (at least 1; 1 passes the input through).
        steps: u64 = 1,
    }
}

/// y_k = u_k on ticks with k mod N = 0, else the last sample.
#[derive(Clone, Debug)]
pub struct ZeroOrderHold {
    steps: u64,
    shape: Option<Shape>,
    /// The last sample (sized in `infer`).
    held: Vec<f64>,
}

impl ZeroOrderHold {
    /// Checks the parameters.
    pub fn new(p: ZeroOrderHoldParams) -> Result<Self, Vec<ParamError>> {
        if p.steps == 0 {
            return Err(vec![ParamError::new("steps", "`steps` is 0")
                .hint("sample every 1 or more ticks, e.g. steps: 10")]);
        }
        Ok(ZeroOrderHold {
            steps: p.steps,
            shape: None,
            held: Vec::new(),
        })
    }

    fn samples(&self, tick: &Tick) -> bool {
        tick.index % self.steps == 0
    }
}

/// Port indices (see [`crate::ports`]).
impl ZeroOrderHold {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for ZeroOrderHold {
    fn spec(&self) -> BlockSpec {
        let s = self.shape.unwrap_or(Shape::SCALAR);
        let (mut u, mut y) = (PortSpec::input("u", s), PortSpec::output("y", s));
        if self.shape.is_none() {
            (u, y) = (u.inferred(), y.inferred());
        }
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal to sample")],
            outputs: ports![Self::OUT_Y => y.doc("the last sample of u")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.shape = Some(inputs[Self::IN_U]);
        // Sized here; the held value is set by `reset`.
        self.held.resize(inputs[Self::IN_U].len(), 0.0);
        self.reset();
        Ok(())
    }
    fn output(&mut self, tick: &Tick, u: &Inputs, y: &mut Outputs) {
        // The sample is written straight through on sampling ticks and stored in `update`, keeping `output` free
        // of state changes (it may be evaluated more than once per tick).
        if self.samples(tick) {
            y.set(Self::OUT_Y, u.get(Self::IN_U));
        } else {
            y.set(Self::OUT_Y, &self.held);
        }
    }
    fn update(&mut self, tick: &Tick, u: &Inputs) {
        if self.samples(tick) {
            self.held.copy_from_slice(u.get(Self::IN_U));
        }
    }
    /// y = u on a sampling tick (D = I), the held sample otherwise (D = 0, its state held by analysis).
    fn jacobian(&self, tick: &Tick, _: &Inputs) -> Option<Jacobian> {
        let n = self.held.len();
        let mut j = Jacobian::zeros(0, n, n);
        if self.samples(tick) {
            for i in 0..n {
                j.d[i * n + i] = 1.0;
            }
        }
        Some(j)
    }
    fn reset(&mut self) {
        self.held.fill(0.0);
    }
}

/// Registers `ZeroOrderHold`.
pub fn register(r: &mut Registry) {
    r.register::<ZeroOrderHoldParams, ZeroOrderHold, _>(
        "ZeroOrderHold",
        "generic",
        "Samples and holds: on base ticks k with k mod `steps` = 0, y_k = u_k (direct feedthrough); on the others y \
         keeps the last sample. The shape is inferred from the input. `steps` counts base ticks (tick.index), \
         whatever the block's own period.",
        "steps: 3",
        |p, _| ZeroOrderHold::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn holds_for_three_ticks() {
        let mut h = Harness::new("ZeroOrderHold", "steps: 3", &[v(1)]);
        assert!(h.feedthrough(0));
        let u: Vec<f64> = (0..8).map(|k| k as f64 * 10.0).collect();
        assert_close(
            &h.run(&[&u], 8)[0],
            &[0.0, 0.0, 0.0, 30.0, 30.0, 30.0, 60.0, 60.0],
        );
        assert!(build_err("ZeroOrderHold", "steps: 0").contains("`steps` is 0"));
    }
}
