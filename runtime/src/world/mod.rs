//! Worlds a diagram's `Io` block is bound to. The simulated Bebop ([`sim`]: plant + wind + sensor model,
//! deterministic, as fast as possible) is the default; the same controller diagram runs unchanged against any world.

pub mod replay;
pub mod sim;

pub use sim::SimBebop;

use ctrlgraph_core::Plan;

/// A world the diagram talks to through its `Io` block.
pub trait Adapter {
    /// Writes the world's signals (pose, velocity…) into the plan before the output phase of a tick.
    fn sense(&mut self, plan: &mut Plan);
    /// Reads the diagram's commands after the output phase and advances the world by one period.
    fn act(&mut self, plan: &Plan);
    /// One line for the run summary.
    fn describe(&self) -> String;
}
