//! `ctrlgraph` runtime: everything that touches the outside world. I/O adapters ([`adapter`]), scenarios,
//! running and recording ([`run`]), metrics, drawing ([`dot`]), the block catalog, and a testing API for users'
//! own diagrams ([`testing`]). The `ctrlgraph` binary is a thin CLI over this library.

pub mod adapter;
pub mod bench;
pub mod catalog;
pub mod dataset;
pub mod dot;
pub mod experiment;
pub mod figures;
pub mod metrics;
pub mod nn;
pub mod realtime;
pub mod replay;
pub mod report;
#[cfg(feature = "ros1")]
pub mod ros1;
pub mod run;
pub mod scenario;
pub mod simflight;
pub mod sweep;
pub mod testing;
