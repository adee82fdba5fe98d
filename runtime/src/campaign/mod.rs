//! Many runs at once: experiment files and `reproduce` ([`experiment`], [`report`], [`figures`]), parameter
//! sweeps and their shards ([`sweep`]), and training datasets drawn from the simulator ([`dataset`]).

pub mod dataset;
pub mod experiment;
pub mod figures;
pub mod report;
pub mod sweep;
