//! `ctrlgraph` runtime: everything that touches the outside world, in layers that each import only the ones
//! below (checked by `cargo test -p ctrlgraph-tests --test architecture`):
//!
//! | layer | modules | what |
//! |---|---|---|
//! | 5 | `main.rs` (the CLI) | parses the command line, calls one function below |
//! | 4 | [`campaign`], [`tools`] | experiments, sweeps, reports, datasets, figures; bench, dot, catalog, nn |
//! | 3 | [`run`], [`replay`], [`flight`], [`testing`] | a run of N seeds, an open-loop replay, the real-time flight loop, the testing API |
//! | 2 | [`episode`] | the one tick loop (sense → output → check finite → observe → act → update) |
//! | 1 | [`world`], [`record`] | the simulated Bebop; the CSV log and the metrics |
//! | 0 | [`load`], [`scenario`], [`stats`] | loading a diagram; scenarios, faults and safety settings (data); percentiles |

pub mod campaign;
pub mod episode;
pub mod flight;
pub mod load;
pub mod record;
pub mod replay;
pub mod run;
pub mod scenario;
pub mod stats;
pub mod testing;
pub mod tools;
pub mod tuning;
pub mod world;
