//! `Probe`: a sink that marks a signal for recording.

use crate::ports::ports;
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, PortSpec, Registry, Shape, Tick};

/// One input of any shape, no outputs; does nothing per tick (the recorder reads the wired signal).
#[derive(Clone, Debug, Default)]
pub struct Probe {
    shape: Option<Shape>,
}

/// Port indices (see [`crate::ports`]).
impl Probe {
    /// Input `u`.
    const IN_U: usize = 0;
}

impl Block for Probe {
    fn spec(&self) -> BlockSpec {
        let u = match self.shape {
            Some(s) => PortSpec::input("u", s),
            None => PortSpec::input("u", Shape::SCALAR).inferred(),
        };
        // No feedthrough: `output` does not read the input, so a probe never constrains the schedule.
        BlockSpec {
            inputs: ports![Self::IN_U => u.no_feedthrough().doc("signal to record")],
            outputs: vec![],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.shape = Some(inputs[Self::IN_U]);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, _u: &Inputs, _y: &mut Outputs) {}
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Probe`.
pub fn register(r: &mut Registry) {
    r.register::<(), Probe, _>(
        "Probe",
        "generic",
        "A sink with one input `u` of any (inferred) shape and no outputs. It computes nothing; the signal wired \
         to it is what the recorder logs. `u` is declared without direct feedthrough, so a probe adds no \
         scheduling constraint.",
        "",
        |(), _| Ok(Probe::default()),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::Shape;

    #[test]
    fn takes_any_shape_and_outputs_nothing() {
        let mut h = Harness::new("Probe", "", &[Shape::matrix(2, 3)]);
        assert!(h.run(&[&[0.0; 6]], 1).is_empty());
    }
}
