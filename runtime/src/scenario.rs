//! Scenarios: RON files in `graphs/scenarios/` that describe the simulated world a controller diagram flies in
//! (plant parameters, wind, sensor model) and how long a run lasts.

use ctrlgraph_blocks::quad::world::WorldConfig;
use ctrlgraph_core::{Diagnostic, SourceFileExt};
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
    /// Faults injected into a simulated flight ([`crate::simflight`]); a scenario with faults is flown through
    /// the real-flight loop (takeoff, failsafe, landing).
    #[serde(default)]
    pub faults: Vec<crate::simflight::Fault>,
    /// Failsafe settings of a simulated flight (the `safety` of an adapter file, docs/adapters.md); every field
    /// defaults.
    #[serde(default)]
    pub safety: crate::realtime::Safety,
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
                    "unknown-scenario",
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
            "file-unreadable",
            format!("cannot read scenario `{}`: {e}", path.display()),
        )
        .hint("give a shipped scenario name (e.g. `gusts`) or a path to a .ron file")
    })?;
    let src = ctrlgraph_core::source::SourceFile::new(&path, text);
    let s: Scenario = ron::Options::default()
        .with_recursion_limit(64)
        .from_str(&src.text)
        .map_err(|e| src.ron_error(&e, "see docs/scenarios.md for the scenario fields"))?;
    if !(s.duration.is_finite() && s.duration > 0.0) {
        return Err(Diagnostic::new(
            "bad-param",
            format!("scenario `{}`: `duration` must be positive", s.name),
        )
        .at(&src, None));
    }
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
