//! `ctrlgraph run FILE`: one diagram against a world (`--io`): the simulated Bebop, a simulated flight through
//! the real-flight loop, a recorded log (replay) or a real Bebop 2 over ROS 1.

use super::{Failure, Outcome};
use ctrlgraph::flight::FlightOutcome;
use ctrlgraph::run::{RunError, RunOptions};
use ctrlgraph_core::diag::printable;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;

/// The world a run is bound to (`--io`).
#[derive(Clone, Debug, PartialEq)]
pub enum Io {
    /// The simulated Bebop of the scenario, as fast as possible (a scenario with faults flies as `simflight`).
    Sim,
    /// The simulated Bebop flown through the real-flight loop (takeoff, failsafe, landing, faults).
    SimFlight,
    /// Open loop, fed from the pose stream of a recorded run's `DIR/log.csv`.
    Replay(PathBuf),
    /// A real Bebop 2 over ROS 1.
    Ros1,
    /// A real vehicle over ROS 2 (DDS).
    Ros2,
}

impl FromStr for Io {
    type Err = String;
    fn from_str(s: &str) -> Result<Io, String> {
        match s {
            "sim" => Ok(Io::Sim),
            "simflight" => Ok(Io::SimFlight),
            "ros1" => Ok(Io::Ros1),
            "ros2" => Ok(Io::Ros2),
            _ => match s.strip_prefix("replay:") {
                Some(dir) if !dir.is_empty() => Ok(Io::Replay(PathBuf::from(dir))),
                _ => Err(format!(
                    "unknown --io `{s}`; use `sim` (default), `simflight`, `replay:DIR` (a folder holding a recorded log.csv) or `ros1`"
                )),
            },
        }
    }
}

/// The world as `--io` spells it (`replay:DIR` with its folder), so messages name it as the user typed it.
impl std::fmt::Display for Io {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Io::Sim => f.write_str("sim"),
            Io::SimFlight => f.write_str("simflight"),
            Io::Replay(d) => write!(f, "replay:{}", d.display()),
            Io::Ros1 => f.write_str("ros1"),
            Io::Ros2 => f.write_str("ros2"),
        }
    }
}

/// `--record`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Record {
    /// log.csv.
    Csv,
    /// log.mcap.
    Mcap,
    /// Both.
    Both,
}

impl Record {
    fn formats(self) -> ctrlgraph::record::Formats {
        ctrlgraph::record::Formats {
            csv: self != Record::Mcap,
            mcap: self != Record::Csv,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    /// Diagram file.
    file: PathBuf,
    /// Scenario name (graphs/scenarios/NAME.ron) or path; default gusts_turbulence.
    #[arg(long)]
    scenario: Option<String>,
    /// Seed of the (first) run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of runs with seeds seed, seed+1, … (files log-seedK.csv); metrics averaged as in docs/model.md S9.
    #[arg(long, default_value_t = 1)]
    runs: u32,
    /// Run length in seconds (default: the scenario's, or 10 s without a world).
    // A negative value is a bad duration (told as such), not an unknown flag.
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Override a parameter or constant: `--set ctrl.alpha=0.3`, `--set alpha=0.3`.
    #[arg(long = "set", value_name = "ID.PARAM=VALUE")]
    sets: Vec<String>,
    /// Apply the timed parameter changes of FILE (`Changes([(t: 2.0, set: {"ctrl.kp": [...]}), ...])`) at tick
    /// boundaries; the applied ones are recorded in OUT/changes.ron, which replays them (docs/tuning.md).
    #[arg(long, value_name = "FILE")]
    changes: Option<PathBuf>,
    /// Record an extra signal (`block.port`), in addition to the diagram's probes.
    #[arg(long = "probe", value_name = "BLOCK.PORT")]
    probes: Vec<String>,
    /// Output folder (default runs/<diagram name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not write log.csv (summary.json only). Refused for a real flight (`--io ros1`/`ros2`), whose log is the
    /// record of what was sent to the vehicle.
    #[arg(long)]
    no_log: bool,
    /// Which log to write: `csv` (log.csv, the default), `mcap` (log.mcap, for Foxglove, Lichtblick or
    /// PlotJuggler: one channel per probe, a flight's state and tick timing, the diagram and the summary inside;
    /// docs/monitoring.md) or `both`.
    #[arg(long, value_enum, default_value_t = Record::Csv, value_name = "csv|mcap|both")]
    record: Record,
    /// With `--io simflight --realtime` or `--io ros1`: serve a live view of the flight on the Foxglove WebSocket
    /// protocol (every probe, the safety state, tick timing, a 3-D scene), at ADDR (default 127.0.0.1:8765);
    /// open it in Foxglove or Lichtblick (docs/monitoring.md). A slow viewer loses messages, never a tick.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = ctrlgraph::record::live::DEFAULT_ADDR)]
    live: Option<String>,
    /// The world: `sim` (the simulated Bebop of the scenario, default), `simflight` (the same Bebop flown
    /// through the real-flight loop: takeoff, failsafe, landing, the scenario's faults; chosen by itself when
    /// the scenario has faults), `replay:DIR` (open loop, fed from the pose stream of a recorded run's
    /// DIR/log.csv), `ros1` (a real Bebop 2 over ROS 1) or `ros2` (a real vehicle over ROS 2; docs/adapters.md).
    #[arg(
        long,
        default_value = "sim",
        value_name = "sim|simflight|replay:DIR|ros1|ros2"
    )]
    io: Io,
    /// With `--io simflight`: pace the flight by the wall clock, as a real one (default: a virtual clock, as
    /// fast as the CPU allows, same results).
    #[arg(long)]
    realtime: bool,
    /// With `--io ros1` or `--io simflight --realtime`: run the control thread on SCHED_FIFO at priority N
    /// (1–99) for the flight. Needs CAP_SYS_NICE (root) or `ulimit -r N`; without it the flight goes on with the
    /// normal scheduler and a warning (summary.json `realtime`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
    /// With `--io ros1` or `--io simflight`: lock the process's memory (mlockall) so no tick waits on a page
    /// fault. Needs CAP_IPC_LOCK (root) or `ulimit -l unlimited`; without it, a warning and the flight goes on.
    #[arg(long)]
    mlockall: bool,
    /// With `--io ros1`: the ROS master URI (default: the adapter file's, then ROS_MASTER_URI).
    #[arg(long)]
    master: Option<String>,
    /// With `--io ros1` or `--io ros2`: adapter file (topics, types, QoS, watchdog and failsafe timings;
    /// docs/adapters.md).
    #[arg(long)]
    adapter: Option<PathBuf>,
}

/// A flight's outcome as the command line reports it: the result line on stdout, the failsafe or interruption
/// (if any) on stderr, the flight's exit status.
fn flight_exit(o: FlightOutcome) -> ExitCode {
    println!("{}", printable(&o.line));
    if let Some(m) = o.message() {
        eprintln!("{}", printable(&m));
    }
    ExitCode::from(o.exit_code())
}

fn stem(file: &Path) -> String {
    file.file_stem()
        .map_or("flight".into(), |s| s.to_string_lossy().into_owned())
}

impl Args {
    pub fn execute(self) -> Outcome {
        if self.realtime && self.io != Io::SimFlight {
            return Err(Failure::usage(
                "`--realtime` paces a simulated flight",
                "add `--io simflight`",
            ));
        }
        if self.rt_priority.is_some() && self.io == Io::SimFlight && !self.realtime {
            return Err(Failure::usage(
                "`--rt-priority` is for a flight paced by the wall clock (a virtual-clock flight never sleeps, so \
                 SCHED_FIFO would only starve the machine)",
                "add `--realtime`, or drop `--rt-priority`",
            ));
        }
        if self.no_log && self.record != Record::Csv {
            return Err(Failure::usage(
                "`--no-log` writes no log, `--record` names the log to write",
                "drop one of them",
            ));
        }
        if self.no_log && matches!(self.io, Io::Ros1 | Io::Ros2) {
            return Err(Failure::usage(
                "a real flight always writes its log: it is the record of every command sent to the vehicle and of \
                 the safety states",
                "drop `--no-log` (a flight's log is a few MB per minute)",
            ));
        }
        if matches!(self.io, Io::Replay(_)) && self.record != Record::Csv {
            return Err(Failure::usage(
                "a replay writes log.csv only",
                "drop `--record`, or record the run itself with `--record mcap`",
            ));
        }
        if self.live.is_some()
            && !(matches!(self.io, Io::Ros1 | Io::Ros2)
                || (self.io == Io::SimFlight && self.realtime))
        {
            return Err(Failure::usage(
                "`--live` shows a flight as it flies: a real-time simulated flight or a real one",
                "add `--io simflight --realtime`, `--io ros1` or `--io ros2`",
            ));
        }
        if self.changes.is_some() && self.io != Io::Sim {
            return Err(Failure::usage(
                "`--changes` applies timed changes to a simulated run (`--io sim`); flights and replays do not take \
                 them yet",
                "drop `--io`, or drop `--changes`",
            ));
        }
        let rt_asked = self.rt_priority.is_some() || self.mlockall;
        match &self.io {
            Io::Ros1 => return self.ros1(),
            Io::Ros2 => return self.ros2(),
            Io::Sim | Io::SimFlight => {
                if let Some(outcome) = self.simflight()? {
                    return Ok(flight_exit(outcome));
                }
            }
            Io::Replay(_) => {}
        }
        if rt_asked {
            return Err(Failure::usage(
                "`--rt-priority` and `--mlockall` apply to a real-time flight",
                "add `--io simflight --realtime`, `--io ros1` or `--io ros2`, or drop them",
            ));
        }
        let opts = RunOptions {
            file: self.file,
            scenario: self.scenario,
            seed: self.seed,
            runs: self.runs,
            duration: self.duration,
            sets: self.sets,
            out: self.out,
            record: !self.no_log && self.record.formats().csv,
            probes: self.probes,
            changes: self.changes,
        };
        let line = match &self.io {
            Io::Replay(dir) => {
                ctrlgraph::replay::run(&opts, dir)
                    .map_err(Failure::Error)?
                    .line
            }
            _ => match ctrlgraph::run::run_with(&opts, self.record.formats().mcap) {
                Ok(r) => r.line,
                Err(RunError::Load(d)) => return Err(Failure::Diagnostics(d)),
                Err(e) => return Err(Failure::Error(e.to_string())),
            },
        };
        // The diagram's name and the output path are the user's text: no escape sequence reaches the terminal.
        println!("{}", printable(&line));
        Ok(ExitCode::SUCCESS)
    }

    /// `--io simflight`, or `--io sim` with a scenario that has faults; `None` to go on with the plain simulation.
    fn simflight(&self) -> Result<Option<FlightOutcome>, Failure> {
        let asked = self.io == Io::SimFlight;
        let name = self
            .scenario
            .as_deref()
            .unwrap_or(ctrlgraph::scenario::DEFAULT_SCENARIO);
        let sc = match ctrlgraph::scenario::load(name, &self.file) {
            Ok(s) => s,
            // The plain run reports a bad scenario with its full diagnostic.
            Err(_) if !asked => return Ok(None),
            Err(d) => return Err(Failure::Diagnostics(ctrlgraph_core::Diagnostics(vec![d]))),
        };
        if !asked && sc.faults.is_empty() {
            return Ok(None);
        }
        if self.changes.is_some() {
            return Err(Failure::usage(
                "`--changes` applies to a plain simulated run, and this scenario's faults fly it through the \
                 real-flight loop",
                "choose a scenario without faults, or drop `--changes`",
            ));
        }
        if self.runs > 1 {
            return Err(Failure::usage(
                "a simulated flight flies one seed",
                "drop `--runs`, or loop over `--seed`",
            ));
        }
        let r = ctrlgraph::flight::simflight::SimFlightRun {
            file: self.file.clone(),
            sets: self.sets.clone(),
            duration: self.duration.unwrap_or(sc.duration),
            out: self.out.clone().unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}-{}", stem(&self.file), sc.name))
            }),
            scenario: sc,
            seed: self.seed,
            realtime: self.realtime,
            options: self.flight_options(),
        };
        ctrlgraph::flight::simflight::run(&r)
            .map(Some)
            .map_err(Failure::Error)
    }

    /// The flight's options from `--rt-priority`, `--mlockall`, `--record` and `--live`.
    fn flight_options(&self) -> ctrlgraph::flight::FlightOptions {
        ctrlgraph::flight::FlightOptions {
            rt_priority: self.rt_priority,
            mlockall: self.mlockall,
            // `--no-log`: neither file; the rows still pass the ring (the live view and the metrics read them).
            formats: if self.no_log {
                ctrlgraph::record::Formats {
                    csv: false,
                    mcap: false,
                }
            } else {
                self.record.formats()
            },
            live: self.live.clone(),
            ..Default::default()
        }
    }

    #[cfg(feature = "ros1")]
    fn ros1(self) -> Outcome {
        let options = self.flight_options();
        let r = ctrlgraph::flight::ros1::Ros1Run {
            out: self.out.unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}-ros1", stem(&self.file)))
            }),
            file: self.file,
            sets: self.sets,
            // Two laps of the circle, as in simulation.
            duration: self.duration.unwrap_or(4.0 * std::f64::consts::PI / 0.5),
            master: self.master,
            adapter: self.adapter,
            options,
        };
        let o = ctrlgraph::flight::ros1::run(&r).map_err(Failure::Error)?;
        Ok(flight_exit(o))
    }

    #[cfg(feature = "ros2")]
    fn ros2(self) -> Outcome {
        if self.master.is_some() {
            return Err(Failure::usage(
                "ROS 2 has no master: `--master` is for `--io ros1`",
                "drop `--master`; the adapter file's `domain_id` and `discovery` say where the robot is (docs/adapters.md)",
            ));
        }
        let options = self.flight_options();
        let r = ctrlgraph::flight::ros2::Ros2Run {
            out: self.out.unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}-ros2", stem(&self.file)))
            }),
            file: self.file,
            sets: self.sets,
            duration: self.duration.unwrap_or(4.0 * std::f64::consts::PI / 0.5),
            adapter: self.adapter,
            options,
        };
        let o = ctrlgraph::flight::ros2::run(&r).map_err(Failure::Error)?;
        Ok(flight_exit(o))
    }

    #[cfg(not(feature = "ros2"))]
    fn ros2(self) -> Outcome {
        Err(Failure::usage(
            "this ctrlgraph was built without ROS 2 support",
            "rebuild with the `ros2` feature: cargo run --release --features ros2 -- run FILE --io ros2 (docs/adapters.md)",
        ))
    }

    #[cfg(not(feature = "ros1"))]
    fn ros1(self) -> Outcome {
        Err(Failure::usage(
            "this ctrlgraph was built without ROS 1 support",
            "rebuild with the `ros1` feature: cargo run --release --features ros1 -- run FILE --io ros1 (docs/adapters.md)",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn io_prints_as_it_is_spelled() {
        for s in ["sim", "simflight", "ros1", "replay:runs/rlqr"] {
            assert_eq!(Io::from_str(s).unwrap().to_string(), s);
        }
    }
}
