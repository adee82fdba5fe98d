//! `Clock`: outputs the simulation time.

use crate::ports::ports;
use ctrlgraph_core::{Block, BlockSpec, Inputs, Outputs, PortSpec, Registry, Shape, Tick};

/// y = t, the tick's time in seconds.
#[derive(Clone, Debug, Default)]
pub struct Clock;

/// Port indices (see [`crate::ports`]).
impl Clock {
    /// Output `t`.
    const OUT_T: usize = 0;
}

impl Block for Clock {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: ports![
                Self::OUT_T => PortSpec::output("t", Shape::SCALAR)
                    .unit("s")
                    .doc("time of the tick in seconds"),
            ],
        }
    }
    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        y.set_scalar(Self::OUT_T, tick.t);
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Clock`.
pub fn register(r: &mut Registry) {
    r.register::<(), Clock, _>(
        "Clock",
        "generic",
        "Outputs the time of the current tick, t = index × base period, in seconds, on port `t` ([1], unit `s`). \
         No parameters, no inputs.",
        "",
        |(), _| Ok(Clock),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn counts_time() {
        let mut h = Harness::new("Clock", "", &[]);
        assert_close(&h.run(&[], 3)[0], &[0.0, 0.01, 0.02]);
        assert!(build_err("Clock", "x: 1").contains("takes no parameters"));
    }
}
