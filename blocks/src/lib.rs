//! `ctrlgraph-blocks`: the block library and its registry.
//!
//! Families (one folder each in `src/`): `generic` (sources, math, routing, discrete dynamics), `control`
//! (LQR, RLQR, PID, feedback linearisation, input maps), `design` (LQR, Kalman and pole-placement designs
//! computed at planning time, and the `Lqr` state feedback), `quad` (Bebop 2 model, plant, wind, trajectory),
//! `continuous` (continuous-time blocks integrated by the diagram's solver: transfer functions, filtered
//! derivatives), `fmi` (the `Fmu` block: FMI 2.0/3.0 FMUs, co-simulation and model exchange).
//! A new block is one file in its family folder plus one `register` line in the family's `mod.rs`; it names its
//! port indices as constants and builds its spec from them with `ports!` (module `ports`), and checks its
//! parameters with the shared checks of module `validate`.

pub mod continuous;
pub mod control;
pub mod design;
pub mod estimation;
pub mod fmi;
pub mod generic;
pub mod neural;
mod ports;
pub mod quad;
mod validate;

use ctrlgraph_core::Registry;

/// A registry holding every block kind of the library.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    generic::register(&mut r);
    control::register(&mut r);
    estimation::register(&mut r);
    quad::register(&mut r);
    design::register(&mut r);
    neural::register(&mut r);
    continuous::register(&mut r);
    fmi::register(&mut r);
    r
}
