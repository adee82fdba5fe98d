//! Flights: the real-time loop ([`realtime`], entry point [`fly`]) driven by the safety state machine
//! ([`supervisor`]), against a vehicle [`Link`] ([`link`]): a simulated vehicle with injected faults
//! ([`simflight`]) or a real Bebop 2 over ROS 1 ([`ros1`]) or ROS 2 (`ros2`). Time comes from a [`Clock`] ([`clock`]); the log is
//! written off the control thread ([`log_queue`]); [`settings`] holds the flight's options.

pub mod clock;
pub mod link;
mod log_queue;
pub mod realtime;
#[cfg(feature = "ros1")]
pub mod ros1;
#[cfg(feature = "ros2")]
pub mod ros2;
pub mod settings;
pub mod simflight;
pub mod supervisor;

pub use clock::Clock;
pub use link::{Latest, Link};
pub use realtime::{fly, Flight, FlightReport};
pub use settings::{FlightOptions, LogFull};

use ctrlgraph_core::Code;
use std::fmt;
use std::path::PathBuf;

/// The adapter file of a real flight, fingerprinted from the text its loader parsed (the summary's `inputs`).
#[cfg(any(feature = "ros1", feature = "ros2"))]
pub(crate) fn adapter_input(path: &std::path::Path, text: &str) -> ctrlgraph_core::files::Input {
    ctrlgraph_core::files::Input::of(path, text.as_bytes())
        .as_role(ctrlgraph_core::files::Role::Adapter)
}

/// How a flight ended, as a pilot would say it.
#[derive(Clone, Debug, PartialEq)]
pub enum Ending {
    /// Flew the whole duration and landed.
    Completed,
    /// The safety machine stopped the flight: zero command held, then landed.
    Failsafe {
        /// What tripped it (stale pose, NaN, link lost…).
        reason: String,
        /// Flight time at which it tripped (s), when the flight log has it.
        at_s: Option<f64>,
    },
    /// SIGINT/SIGTERM: zero command sent, landing requested.
    Interrupted,
    /// SIGINT/SIGTERM before the flight started (while connecting): nothing was sent, there is no log.
    InterruptedBeforeFlight,
}

/// The outcome of a flight (ROS 1 or simulated): the result line, how it ended, and from that the exit code and
/// the message for stderr. One type for both, so the command line reports every flight the same way.
#[derive(Clone, Debug)]
pub struct FlightOutcome {
    /// How it ended.
    pub ending: Ending,
    /// The one-line result (ticks, timing, MAE, output folder).
    pub line: String,
    /// Zero command held before landing, for the failsafe message (s).
    pub hold_s: f64,
    /// The flight log.
    pub log: PathBuf,
    /// Messages to the vehicle the link failed to send (summary.json `send_errors`).
    pub send_errors: u64,
    /// Ticks whose log row was dropped because the log writer fell behind (summary.json `log_rows_dropped`).
    pub log_rows_dropped: u64,
}

impl FlightOutcome {
    /// Reads the ending off a flight report.
    pub fn new(rep: &FlightReport, line: String, hold_s: f64) -> FlightOutcome {
        let ending = if rep.interrupted {
            Ending::Interrupted
        } else if let Some(reason) = &rep.failsafe {
            let at_s = rep.summary["states"]
                .as_array()
                .and_then(|s| s.iter().find(|x| x["state"] == "failsafe"))
                .and_then(|x| x["t"].as_f64());
            Ending::Failsafe {
                reason: reason.clone(),
                at_s,
            }
        } else {
            Ending::Completed
        };
        FlightOutcome {
            ending,
            line,
            hold_s,
            log: rep.out_dir.join("log.csv"),
            send_errors: rep.summary["send_errors"].as_u64().unwrap_or(0),
            log_rows_dropped: rep.summary["log_rows_dropped"].as_u64().unwrap_or(0),
        }
    }

    /// A flight stopped by a signal before it started; `line` says where.
    pub fn interrupted_before_flight(line: String) -> FlightOutcome {
        FlightOutcome {
            ending: Ending::InterruptedBeforeFlight,
            line,
            hold_s: 0.0,
            log: PathBuf::new(),
            send_errors: 0,
            log_rows_dropped: 0,
        }
    }

    /// The process exit status: 0 completed, 3 failsafe, 130 interrupted (128 + SIGINT, as a shell reports it).
    pub fn exit_code(&self) -> u8 {
        match self.ending {
            Ending::Completed => 0,
            Ending::Failsafe { .. } => 3,
            Ending::Interrupted | Ending::InterruptedBeforeFlight => 130,
        }
    }

    /// What goes to stderr, if anything: how the flight ended, then a warning if messages to the vehicle failed,
    /// then one if log rows were dropped.
    pub fn message(&self) -> Option<String> {
        let ending = match &self.ending {
            Ending::Completed => None,
            Ending::Interrupted => {
                Some("interrupted: zero command sent, landing requested, log complete".into())
            }
            Ending::InterruptedBeforeFlight => Some(
                "interrupted before the flight started: nothing was sent, no log written".into(),
            ),
            Ending::Failsafe { reason, at_s } => {
                let at = at_s.map(|t| format!("at {t:.2} s: ")).unwrap_or_default();
                Some(format!(
                    "error[{code}]: {at}{reason}; zero command held {} s, then landed (log complete: {})",
                    self.hold_s,
                    self.log.display(),
                    code = Code::Failsafe,
                ))
            }
        };
        let warning = (self.send_errors > 0).then(|| {
            format!(
                "warning: {} message(s) to the vehicle could not be sent (the vehicle may have missed commands or \
                 the land request; `send_errors` in summary.json and in {} tells when)",
                self.send_errors,
                self.log.display()
            )
        });
        let dropped = (self.log_rows_dropped > 0).then(|| {
            format!(
                "warning: {} tick(s) have no row in {}: the log writer fell behind and the control loop dropped \
                 them rather than wait (`log_rows_dropped` in summary.json; a slow or full disk?)",
                self.log_rows_dropped,
                self.log.display()
            )
        });
        let lines: Vec<String> = [ending, warning, dropped].into_iter().flatten().collect();
        (!lines.is_empty()).then(|| lines.join("\n"))
    }
}

/// The result line, then the message on its own line.
impl fmt::Display for FlightOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.line)?;
        if let Some(m) = self.message() {
            write!(f, "\n{m}")?;
        }
        Ok(())
    }
}
