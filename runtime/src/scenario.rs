//! Scenarios: RON files in `graphs/scenarios/` that describe the simulated world a controller diagram flies in
//! (plant parameters, wind, sensor model) and how long a run lasts.

use ctrlgraph_blocks::quad::world::WorldConfig;
use ctrlgraph_core::{Code, Diagnostic, SourceFileExt};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A simulated world and a run length.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename = "Scenario", deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name (`gusts_turbulence`).
    pub name: String,
    /// What it is for.
    #[serde(default)]
    pub description: String,
    /// Run length in seconds (default: two laps of the paper's circle, 4π/0.5 s, spec S8).
    #[serde(default = "two_laps")]
    pub duration: f64,
    /// Plant and wind.
    #[serde(default)]
    pub world: WorldConfig,
    /// Faults injected into a simulated flight ([`crate::flight::simflight`]); a scenario with faults is flown through
    /// the real-flight loop (takeoff, failsafe, landing).
    #[serde(default)]
    pub faults: Vec<Fault>,
    /// Failsafe settings of a simulated flight (the `safety` of an adapter file, docs/adapters.md); every field
    /// defaults.
    #[serde(default)]
    pub safety: Safety,
    /// The file it was read from, fingerprinted (a summary's `inputs`; a sweep's merge compares it).
    #[serde(skip)]
    pub source: Option<ctrlgraph_core::files::Input>,
}

fn two_laps() -> f64 {
    4.0 * std::f64::consts::PI / 0.5
}

/// The scenario used when none is given.
pub const DEFAULT_SCENARIO: &str = "gusts_turbulence";

/// Folder of the shipped scenarios, found from the current folder or next to the diagram.
pub fn scenario_dirs(diagram: &Path) -> Vec<PathBuf> {
    let mut v = vec![PathBuf::from("graphs/scenarios")];
    let mut d = diagram.parent();
    while let Some(p) = d {
        v.push(p.join("scenarios"));
        v.push(p.join("graphs/scenarios"));
        d = p.parent();
    }
    v.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../graphs/scenarios"));
    v
}

/// Resolves `NAME` (a shipped scenario) or a path to a scenario file, and parses it.
pub fn load(name_or_path: &str, diagram: &Path) -> Result<Scenario, Diagnostic> {
    let p = Path::new(name_or_path);
    let path = if p.extension().is_some_and(|e| e == "ron") || name_or_path.contains('/') {
        p.to_path_buf()
    } else {
        match scenario_dirs(diagram)
            .into_iter()
            .map(|d| d.join(format!("{name_or_path}.ron")))
            .find(|f| f.is_file())
        {
            Some(f) => f,
            None => {
                let known = list_shipped(diagram);
                return Err(Diagnostic::new(
                    Code::UnknownScenario,
                    format!("no scenario named `{name_or_path}`"),
                )
                .hint(
                    match ctrlgraph_core::suggest::closest(
                        name_or_path,
                        known.iter().map(String::as_str),
                    ) {
                        Some(s) => format!(
                            "did you mean `{s}`? shipped scenarios: {}",
                            known.join(", ")
                        ),
                        None => format!(
                            "shipped scenarios: {}; or give a path to a .ron file",
                            known.join(", ")
                        ),
                    },
                ));
            }
        }
    };
    let text = ctrlgraph_core::files::read_text(&path).map_err(|e| {
        Diagnostic::new(
            Code::FileUnreadable,
            format!("cannot read scenario `{}`: {e}", path.display()),
        )
        .hint("give a shipped scenario name (e.g. `gusts`) or a path to a .ron file")
    })?;
    let src = ctrlgraph_core::source::SourceFile::new(&path, text);
    let mut s: Scenario = ron::Options::default()
        .with_recursion_limit(ctrlgraph_core::diag::MAX_RON_DEPTH)
        .from_str(&src.text)
        .map_err(|e| src.ron_error(&e, "see docs/scenarios.md for the scenario fields"))?;
    if !(s.duration.is_finite() && s.duration > 0.0) {
        return Err(Diagnostic::new(
            Code::BadParam,
            format!("scenario `{}`: `duration` must be positive", s.name),
        )
        .at(&src, None));
    }
    s.source = Some(
        ctrlgraph_core::files::Input::of(&path, src.text.as_bytes())
            .as_role(ctrlgraph_core::files::Role::Scenario),
    );
    Ok(s)
}

/// Names of the shipped scenarios.
pub fn list_shipped(diagram: &Path) -> Vec<String> {
    for d in scenario_dirs(diagram) {
        if let Ok(rd) = std::fs::read_dir(&d) {
            let mut v: Vec<String> = rd
                .filter_map(|e| e.ok())
                .filter_map(|e| {
                    e.path()
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                })
                .collect();
            if !v.is_empty() {
                v.sort();
                return v;
            }
        }
    }
    vec![]
}

/// A fault injected into a simulated flight, at world time `at` (s after takeoff).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Fault {
    /// The tracker publishes nothing in `[at, at + duration)` (lost markers, a dead tracker): the pose goes
    /// stale, and the failsafe starts once it is older than `pose_timeout_s`.
    Dropout {
        /// Start (s).
        at: f64,
        /// Length (s).
        duration: f64,
    },
    /// The tracker republishes its last pose with fresh timestamps in `[at, at + duration)` (a hung tracker
    /// process): caught by `frozen_pose_s`.
    Freeze {
        /// Start (s).
        at: f64,
        /// Length (s).
        duration: f64,
    },
    /// The tracker publishes NaN poses in `[at, at + duration)`: failsafe at the first one.
    NanBurst {
        /// Start (s).
        at: f64,
        /// Length (s).
        duration: f64,
    },
    /// Commands sent in `[at, at + duration)` reach the vehicle `delay` seconds late (a congested Wi-Fi link);
    /// delivery stays in order, as over TCP, so later commands queue behind them.
    Latency {
        /// Start (s).
        at: f64,
        /// Length (s).
        duration: f64,
        /// Extra delay (s).
        delay: f64,
    },
    /// From `at` on the plant's command gains change sign (Γ → −Γ: e.g. a motor mapping wrong after a repair),
    /// which turns every feedback loop unstable: caught by `max_speed_mps` / `max_distance_m` (with both set to
    /// 0 nothing stops it: keep them on).
    Diverge {
        /// Start (s).
        at: f64,
    },
}

impl Fault {
    /// Is the fault active at world time `t`?
    pub fn active(&self, t: f64) -> bool {
        match *self {
            Fault::Dropout { at, duration }
            | Fault::Freeze { at, duration }
            | Fault::NanBurst { at, duration }
            | Fault::Latency { at, duration, .. } => t >= at && t < at + duration,
            Fault::Diverge { at } => t >= at,
        }
    }

    /// `Err(why)` for a fault whose numbers make no sense.
    pub fn check(&self) -> Result<(), String> {
        let finite_pos = |name: &str, v: f64, zero_ok: bool| {
            if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
                Ok(())
            } else {
                Err(format!(
                    "`{name}` must be a finite number {}, got {v}",
                    if zero_ok { "≥ 0" } else { "> 0" }
                ))
            }
        };
        match *self {
            Fault::Dropout { at, duration }
            | Fault::Freeze { at, duration }
            | Fault::NanBurst { at, duration } => {
                finite_pos("at", at, true)?;
                finite_pos("duration", duration, false)
            }
            Fault::Latency {
                at,
                duration,
                delay,
            } => {
                finite_pos("at", at, true)?;
                finite_pos("duration", duration, false)?;
                finite_pos("delay", delay, true)?;
                if delay > 10.0 {
                    return Err(format!(
                        "`delay` of {delay} s is more than the 10 s the simulated link queues"
                    ));
                }
                Ok(())
            }
            Fault::Diverge { at } => finite_pos("at", at, true),
        }
    }

    /// Short name for summaries.
    pub fn describe(&self) -> String {
        match *self {
            Fault::Dropout { at, duration } => format!("dropout {at}–{} s", at + duration),
            Fault::Freeze { at, duration } => format!("frozen pose {at}–{} s", at + duration),
            Fault::NanBurst { at, duration } => format!("NaN poses {at}–{} s", at + duration),
            Fault::Latency {
                at,
                duration,
                delay,
            } => format!("+{delay} s command latency {at}–{} s", at + duration),
            Fault::Diverge { at } => format!("Γ → −Γ from {at} s"),
        }
    }
}

/// Timing and safety settings (part of the adapter RON file, docs/adapters.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Safety {
    /// A pose older than this is stale: failsafe (s).
    pub pose_timeout_s: f64,
    /// How long to wait for the first pose before giving up (s).
    pub first_pose_timeout_s: f64,
    /// Time between takeoff and the first control tick (s).
    pub takeoff_s: f64,
    /// Zero command held in failsafe before landing (s).
    pub hold_s: f64,
    /// Zero command after the land request, before exiting (s).
    pub land_s: f64,
    /// Low-pass time constant of the velocity estimate (s).
    pub velocity_tau_s: f64,
    /// A pose that stays bit-identical for this long while its timestamps advance is frozen (a tracker that
    /// republishes its last value): failsafe (s; 0 turns the check off). A real tracker's pose always carries
    /// sub-millimetre noise; a noise-free simulation hovering at rest can trip it, so set 0 there.
    pub frozen_pose_s: f64,
    /// Speed above this is divergence: failsafe (m/s, from the link's velocity or the estimate; 0 = off).
    pub max_speed_mps: f64,
    /// Distance from the takeoff point above this is divergence: failsafe (m; 0 = off).
    pub max_distance_m: f64,
}

impl Default for Safety {
    fn default() -> Self {
        Safety {
            pose_timeout_s: 0.05,
            first_pose_timeout_s: 5.0,
            takeoff_s: 3.0,
            hold_s: 2.0,
            land_s: 1.0,
            velocity_tau_s: 0.03,
            frozen_pose_s: 0.3,
            max_speed_mps: 3.0,
            max_distance_m: 5.0,
        }
    }
}
