//! `StateSpace`: a linear time-invariant continuous system ẋ = A x + B u, y = C x + D u.

use crate::generic::state_space::Lti;
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`StateSpace`]; matrices are lists of rows.
    pub struct StateSpaceParams {
        /// State matrix A (n × n).
        a: Vec<Vec<f64>>,
        /// Input matrix B (n × m).
        b: Vec<Vec<f64>>,
        /// Output matrix C (p × n).
        c: Vec<Vec<f64>>,
        /// Feedthrough matrix D (p × m); `[]` (the default) means zeros. Any non-zero entry makes `u` feed through.
        d: Vec<Vec<f64>> = Vec::new(),
        /// Initial state x(0) (n entries); `[]` (the default) means zeros.
        x0: Vec<f64> = Vec::new(),
    }
}

/// ẋ = A x + B u, y = C x + D u.
#[derive(Clone, Debug)]
pub struct StateSpace {
    lti: Lti,
    x: Vec<f64>,
}

impl StateSpace {
    /// Checks the parameters and their dimensions.
    pub fn new(p: StateSpaceParams) -> Result<Self, Vec<ParamError>> {
        let lti = Lti::new(&p.a, &p.b, &p.c, &p.d, &p.x0)?;
        let x = lti.x0.clone();
        Ok(StateSpace { lti, x })
    }
}

/// Port indices (see [`crate::ports`]).
impl StateSpace {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for StateSpace {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: ports![Self::IN_U => self.lti.input_port()],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::vector(self.lti.outputs())).doc("C x + D u"),
            ],
        }
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        self.lti
            .output(&self.x, u.get(Self::IN_U), y.get(Self::OUT_Y));
    }
    fn has_update(&self) -> bool {
        false
    }
    fn reset(&mut self) {
        self.x.copy_from_slice(&self.lti.x0);
    }
    fn cont_len(&self) -> usize {
        self.x.len()
    }
    fn read_cont(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn write_cont(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
    fn derivatives(&self, _tick: &Tick, u: &Inputs, dx: &mut [f64]) {
        self.lti.state_eq(&self.x, u.get(Self::IN_U), dx);
    }
    fn cont_jacobian(&self, _: &Tick, _: &Inputs) -> Option<Jacobian> {
        Some(self.lti.jacobian())
    }
}

/// Registers `StateSpace`.
pub fn register(r: &mut Registry) {
    r.register::<StateSpaceParams, StateSpace, _>(
        "StateSpace",
        "continuous",
        "A linear continuous-time system: ẋ = A x + B u, y = C x + D u, x(0) = `x0`, integrated by the diagram's \
         solver between ticks. A is n×n, B n×m, C p×n, D p×m (matrices as lists of rows); input `u` is [m], \
         output `y` is [p]. `u` has direct feedthrough only when D has a non-zero entry. For a discrete system \
         use `DiscreteStateSpace`.",
        "a: [[0.0, 1.0], [-4.0, -0.4]], b: [[0.0], [1.0]], c: [[1.0, 0.0]]",
        |p, _| StateSpace::new(p),
    );
}
