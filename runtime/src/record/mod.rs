//! What a run leaves behind: the CSV log of the probes ([`csv`]), the metrics ([`metrics`]) and
//! `summary.json` ([`summary`]).

pub mod csv;
pub mod metrics;
pub mod summary;

pub use csv::Recorder;
pub use metrics::Metrics;
pub use summary::Summary;
