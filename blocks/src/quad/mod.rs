//! Quadrotor family: the Bebop 2 model math ([`model`]), the simulated world ([`world`]), and the blocks that
//! expose them in a diagram (`CircleTrajectory`, `Lissajous`, `BebopPlant`, `WindGusts`, `VelocityEstimator`).

pub mod bebop_plant;
pub mod circle_trajectory;
pub mod lissajous;
pub mod model;
mod trajectory;
pub mod velocity;
pub mod wind_gusts;
pub mod world;

use ctrlgraph_core::Registry;

/// Registers the family's kinds.
pub fn register(r: &mut Registry) {
    circle_trajectory::register(r);
    lissajous::register(r);
    bebop_plant::register(r);
    wind_gusts::register(r);
    velocity::register(r);
}
