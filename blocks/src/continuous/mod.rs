//! The `continuous` family: continuous-time blocks, integrated by the diagram's solver.
//!
//! Each block keeps its continuous state itself and shows it through `cont_len`, `read_cont`, `write_cont` and
//! `derivatives` (see `ctrlgraph_core::Block`); the solver integrates it between base ticks. A block here may also
//! run as a discrete system (a `TransferFunction` with `dt` or `c2d`), its state then advanced in `update`.

pub mod derivative;
pub mod integrator;
pub mod ode;
pub mod state_space;
pub mod transfer_function;

#[cfg(test)]
mod testutil;

use ctrlgraph_core::Registry;

/// Registers every continuous kind.
pub fn register(r: &mut Registry) {
    integrator::register(r);
    state_space::register(r);
    transfer_function::register(r);
    derivative::register(r);
    ode::register(r);
}
