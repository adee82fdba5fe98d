//! Many runs at once: experiment files and `reproduce` ([`experiment`], [`report`], [`figures`]), parameter
//! sweeps and their shards ([`sweep`]), parameter searches ([`optimize`]), and training datasets drawn from the simulator ([`dataset`], and the iterative-learning
//! oracle behind Architecture 1's correction network, [`correction`]).

pub mod correction;
pub mod dataset;
pub mod experiment;
pub mod figures;
pub mod optimize;
pub mod report;
pub mod sweep;
