//! Analysis of a diagram's linear model (`ctrlgraph linearize`, `ctrlgraph analyze`): the operating point (the
//! diagram run to a time, against the simulated Bebop when it has an `Io` block), the model's files (RON, JSON,
//! MATLAB), eigenvalues, frequency responses, gain and phase margins of a loop broken at a port, and Bode plots.
//! The linearisation itself is `ctrlgraph_core::linearize`; dense algebra is `ctrlgraph_blocks::design::linalg`.

use crate::episode::{self, NoWorld, Nothing, Timing};
use crate::load::{load, locate_io};
use crate::scenario;
use crate::world::sim::SimBebop;
use crate::world::Adapter;
use ctrlgraph_blocks::design::linalg::faer::{c64, Mat};
use ctrlgraph_blocks::design::linalg::{self, M};
use ctrlgraph_core::linearize::{LinearModel, Matrix};
use ctrlgraph_core::{Diagnostics, Plan};
use serde::Serialize;
use std::path::Path;

/// Why an analysis could not be made.
pub enum AnalysisError {
    /// The diagram or scenario did not load.
    Load(Diagnostics),
    /// Anything else, with the message naming the block, port or matrix.
    Other(String),
}

impl From<String> for AnalysisError {
    fn from(s: String) -> Self {
        AnalysisError::Other(s)
    }
}

/// Loads `file` and brings it to time `at`: run tick by tick (against the scenario's simulated Bebop when the
/// diagram has an `Io` block, which then has sensed the state of the tick at `at`). At t = 0 without a scenario,
/// an `Io` block the Bebop cannot bind (a part's ports) is left as it is: its outputs are zero.
pub fn operating_point(
    file: &Path,
    sets: &[String],
    at: f64,
    scenario_name: Option<&str>,
    seed: u64,
) -> Result<Plan, AnalysisError> {
    if !(at.is_finite() && at >= 0.0) {
        return Err(format!(
            "--at {at}: give a time ≥ 0 in seconds, finite and at most {:e} ticks of the diagram's period",
            crate::run::MAX_TICKS
        )
        .into());
    }
    let l = load(file, sets, seed).map_err(AnalysisError::Load)?;
    let mut plan = l.plan;
    // The run to the operating point is a run: the same tick limit as `run --duration`.
    let ticks = crate::run::ticks_within_limit("--at", at, plan.period())
        .map_err(|d| AnalysisError::Load(Diagnostics(vec![d])))?;
    if plan.io().is_empty() {
        if let Some(s) = scenario_name {
            return Err(format!(
                "--scenario {s}: the diagram has no `Io` block, so there is no world to configure"
            )
            .into());
        }
        let ran = episode::run(&mut plan, &mut NoWorld, ticks, &mut Nothing, Timing::Off);
        check_ran(&ran, at)?;
        return Ok(plan);
    }
    let sc = scenario::load(scenario_name.unwrap_or(scenario::DEFAULT_SCENARIO), file)
        .map_err(|d| AnalysisError::Load(Diagnostics(vec![d])))?;
    let mut world = match SimBebop::bind(&plan, &sc, seed) {
        Ok(Some(w)) => w,
        // An `Io` block that is not a Bebop (a part's ports) at t = 0: nothing to fly, its outputs are zero.
        Ok(None) | Err(_) if ticks == 0 && scenario_name.is_none() => return Ok(plan),
        Ok(None) => {
            return Err("the diagram's `Io` block has nothing to bind"
                .to_string()
                .into())
        }
        Err(d) => {
            return Err(AnalysisError::Load(Diagnostics(vec![locate_io(
                &l.flat, d,
            )])))
        }
    };
    let ran = episode::run(&mut plan, &mut world, ticks, &mut Nothing, Timing::Off);
    check_ran(&ran, at)?;
    world.sense(&mut plan);
    Ok(plan)
}

fn check_ran(ran: &episode::Ran, at: f64) -> Result<(), AnalysisError> {
    match &ran.stop {
        None => Ok(()),
        Some(episode::Stop::NonFinite { error, .. }) => Err(format!(
            "the run to the operating point (--at {at}) stopped: {error}; choose an earlier --at"
        )
        .into()),
        Some(episode::Stop::Observer { message, .. }) => Err(message.clone().into()),
    }
}

/// A matrix for faer.
pub fn to_faer(m: &Matrix) -> M {
    M::from_fn(m.rows, m.cols, |i, j| m.get(i, j))
}

/// The model as written to a file: names, operating point and matrices as rows.
#[derive(Serialize)]
pub struct ModelFile<'a> {
    /// Sample time, s.
    pub dt: f64,
    /// Base ticks one step of the model spans (a multi-rate diagram is lifted over its period).
    pub ticks: u64,
    /// Time of the operating point, s.
    pub t: f64,
    /// State names.
    pub states: &'a [String],
    /// Input names.
    pub inputs: &'a [String],
    /// Output names.
    pub outputs: &'a [String],
    /// n × n.
    pub a: Vec<Vec<f64>>,
    /// n × m.
    pub b: Vec<Vec<f64>>,
    /// p × n.
    pub c: Vec<Vec<f64>>,
    /// p × m.
    pub d: Vec<Vec<f64>>,
    /// The operating point: state, input-port values, outputs.
    pub x0: &'a [f64],
    /// Input-port values at the operating point.
    pub u0: &'a [f64],
    /// Outputs at the operating point.
    pub y0: &'a [f64],
    /// x⁺ − x at the operating point (zero at an equilibrium).
    pub residual: &'a [f64],
    /// Blocks with exact Jacobians.
    pub exact: &'a [String],
    /// Blocks differentiated by central differences.
    pub numeric: &'a [String],
    /// Blocks whose hidden state is held.
    pub held: &'a [String],
    /// Blocks with continuous states, discretised over the tick by a zero-order hold.
    pub continuous: &'a [String],
}

impl<'a> ModelFile<'a> {
    /// The file view of `m`.
    pub fn of(m: &'a LinearModel) -> Self {
        ModelFile {
            dt: m.dt,
            ticks: m.ticks,
            t: m.t,
            states: &m.states,
            inputs: &m.inputs,
            outputs: &m.outputs,
            a: m.a.to_rows(),
            b: m.b.to_rows(),
            c: m.c.to_rows(),
            d: m.d.to_rows(),
            x0: &m.x0,
            u0: &m.u0,
            y0: &m.y0,
            residual: &m.residual,
            exact: &m.exact,
            numeric: &m.numeric,
            held: &m.held,
            continuous: &m.continuous,
        }
    }
}

/// The model as RON (one matrix row per line).
pub fn to_ron(m: &LinearModel) -> String {
    let cfg = ron::ser::PrettyConfig::new()
        .compact_arrays(false)
        .depth_limit(2)
        .struct_names(false);
    ron::ser::to_string_pretty(&ModelFile::of(m), cfg).unwrap_or_else(|e| format!("<{e}>"))
}

/// The model as JSON.
pub fn to_json(m: &LinearModel) -> String {
    serde_json::to_string_pretty(&ModelFile::of(m)).unwrap_or_else(|e| format!("<{e}>"))
}

/// The model as a MATLAB level-5 MAT-file with double matrices A, B, C, D, dt, t, x0, u0, y0 (readable by MATLAB,
/// Octave and `scipy.io.loadmat`; names stay in the RON/JSON forms).
pub fn to_mat(m: &LinearModel) -> Vec<u8> {
    let mut out = Vec::new();
    let mut header = format!(
        "MATLAB 5.0 MAT-file, written by ctrlgraph linearize, t = {} s",
        m.t
    )
    .into_bytes();
    header.resize(116, b' ');
    out.extend_from_slice(&header);
    out.extend_from_slice(&[0u8; 8]); // subsystem data offset
    out.extend_from_slice(&0x0100u16.to_le_bytes()); // version
    out.extend_from_slice(b"IM"); // little-endian marker
    let col = |v: &[f64]| Matrix {
        rows: v.len(),
        cols: 1,
        data: v.to_vec(),
    };
    let scalar = |x: f64| Matrix {
        rows: 1,
        cols: 1,
        data: vec![x],
    };
    for (name, mat) in [
        ("A", m.a.clone()),
        ("B", m.b.clone()),
        ("C", m.c.clone()),
        ("D", m.d.clone()),
        ("dt", scalar(m.dt)),
        ("t", scalar(m.t)),
        ("x0", col(&m.x0)),
        ("u0", col(&m.u0)),
        ("y0", col(&m.y0)),
    ] {
        mat_matrix(&mut out, name, &mat);
    }
    out
}

/// One miMATRIX element of class double.
fn mat_matrix(out: &mut Vec<u8>, name: &str, m: &Matrix) {
    let pad8 = |n: usize| n.div_ceil(8) * 8;
    let mut body = Vec::new();
    let tag = |b: &mut Vec<u8>, ty: u32, n: usize| {
        b.extend_from_slice(&ty.to_le_bytes());
        b.extend_from_slice(&(n as u32).to_le_bytes());
    };
    // Array flags: class mxDOUBLE_CLASS (6).
    tag(&mut body, 6, 8);
    body.extend_from_slice(&6u32.to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes());
    // Dimensions.
    tag(&mut body, 5, 8);
    body.extend_from_slice(&(m.rows as i32).to_le_bytes());
    body.extend_from_slice(&(m.cols as i32).to_le_bytes());
    // Name (miINT8).
    tag(&mut body, 1, name.len());
    body.extend_from_slice(name.as_bytes());
    body.resize(body.len() + pad8(name.len()) - name.len(), 0);
    // Real part, column-major (miDOUBLE).
    tag(&mut body, 9, 8 * m.rows * m.cols);
    for j in 0..m.cols {
        for i in 0..m.rows {
            body.extend_from_slice(&m.get(i, j).to_le_bytes());
        }
    }
    tag(out, 14, body.len());
    out.extend_from_slice(&body);
}

/// The frequency response H(e^{jωT}) = C (e^{jωT} I − A)⁻¹ B + D of input `i` to output `o` at each ω (rad/s).
pub fn frequency_response(m: &LinearModel, i: usize, o: usize, w: &[f64]) -> Vec<c64> {
    let n = m.a.rows;
    w.iter()
        .map(|&wk| {
            let z = c64::new((wk * m.dt).cos(), (wk * m.dt).sin());
            let zi_a = Mat::<c64>::from_fn(n, n, |r, c| {
                let a = c64::new(-m.a.get(r, c), 0.0);
                if r == c {
                    a + z
                } else {
                    a
                }
            });
            let b = Mat::<c64>::from_fn(n, 1, |r, _| c64::new(m.b.get(r, i), 0.0));
            let x = if n > 0 {
                use ctrlgraph_blocks::design::linalg::faer::linalg::solvers::Solve;
                zi_a.partial_piv_lu().solve(&b)
            } else {
                b
            };
            let mut h = c64::new(m.d.get(o, i), 0.0);
            for r in 0..n {
                h += c64::new(m.c.get(o, r), 0.0) * x[(r, 0)];
            }
            h
        })
        .collect()
}

/// Gain and phase margins of a loop's return ratio L.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Margins {
    /// Gain margin (factor; `None`: the phase never crosses −180°, infinite).
    pub gain_margin: Option<f64>,
    /// The gain margin in dB.
    pub gain_margin_db: Option<f64>,
    /// Phase crossover frequency, rad/s.
    pub phase_crossover: Option<f64>,
    /// Phase margin in degrees (`None`: |L| never crosses 1).
    pub phase_margin_deg: Option<f64>,
    /// Gain crossover frequency, rad/s.
    pub gain_crossover: Option<f64>,
}

/// Margins of the return ratio L(e^{jωT}) = −H (the loop is negative feedback when L's sign is), over
/// [0, π/T] (both ends included, where L is real): the smallest gain margin over every phase crossover and the smallest phase margin over every gain
/// crossover (python-control's `stability_margins`), each crossing found on a log grid and refined by bisection
/// to machine precision.
pub fn margins(m: &LinearModel, i: usize, o: usize) -> Margins {
    let nyq = std::f64::consts::PI / m.dt;
    let grid = log_grid(nyq * 1e-6, nyq * (1.0 - 1e-12), 4000);
    let l = |w: f64| -frequency_response(m, i, o, &[w])[0];
    let vals: Vec<c64> = grid.iter().map(|&w| l(w)).collect();
    // Phase crossover: Im L changes sign with Re L < 0; gain crossover: |L| − 1 changes sign.
    let refine = |a: f64, b: f64, f: &dyn Fn(f64) -> f64| {
        let (mut a, mut b) = (a, b);
        let fa0 = f(a);
        for _ in 0..200 {
            let c = 0.5 * (a + b);
            if c == a || c == b {
                break;
            }
            if (f(c) > 0.0) == (fa0 > 0.0) {
                a = c;
            } else {
                b = c;
            }
        }
        0.5 * (a + b)
    };
    let mut gm: Option<(f64, f64)> = None;
    let mut pm: Option<(f64, f64)> = None;
    for k in 1..grid.len() {
        let (v0, v1) = (vals[k - 1], vals[k]);
        if (v0.im > 0.0) != (v1.im > 0.0) && (v0.re < 0.0 || v1.re < 0.0) {
            let w = refine(grid[k - 1], grid[k], &|w| l(w).im);
            let lw = l(w);
            if lw.re < 0.0 {
                let g = 1.0 / lw.norm();
                if gm.is_none_or(|(g0, _)| g < g0) {
                    gm = Some((g, w));
                }
            }
        }
        if (v0.norm() > 1.0) != (v1.norm() > 1.0) {
            let w = refine(grid[k - 1], grid[k], &|w| l(w).norm() - 1.0);
            let lw = l(w);
            let p = 180.0 + lw.im.atan2(lw.re).to_degrees();
            let p = if p > 180.0 { p - 360.0 } else { p };
            if pm.is_none_or(|(p0, _)| p.abs() < p0.abs()) {
                pm = Some((p, w));
            }
        }
    }
    // At ω = 0 (z = 1) and at the Nyquist frequency (z = −1) L is real: a negative value there is a phase
    // crossover the open interval above cannot see (a one-tick delay in the loop puts it at Nyquist).
    for w in [0.0, nyq] {
        let lw = l(w);
        if lw.re.is_finite() && lw.re < 0.0 && lw.im.abs() <= 1e-9 * lw.norm() {
            let g = 1.0 / lw.norm();
            if gm.is_none_or(|(g0, _)| g < g0) {
                gm = Some((g, w));
            }
        }
    }
    Margins {
        gain_margin: gm.map(|g| g.0),
        gain_margin_db: gm.map(|g| 20.0 * g.0.log10()),
        phase_crossover: gm.map(|g| g.1),
        phase_margin_deg: pm.map(|p| p.0),
        gain_crossover: pm.map(|p| p.1),
    }
}

/// `n` logarithmically spaced points from `a` to `b`.
pub fn log_grid(a: f64, b: f64, n: usize) -> Vec<f64> {
    let (la, lb) = (a.ln(), b.ln());
    (0..n)
        .map(|k| (la + (lb - la) * k as f64 / (n - 1) as f64).exp())
        .collect()
}

/// Eigenvalues of A as (re, im), largest modulus first.
pub fn poles(m: &LinearModel) -> Result<Vec<(f64, f64)>, String> {
    linalg::eigenvalues(&to_faer(&m.a)).map_err(|e| format!("eigenvalues of A: {e}"))
}

/// Writes the Bode plot of `h` at `w` (magnitude in dB and unwrapped phase in degrees over log₁₀ ω) as
/// `stem.png` and `stem.svg`, with the figures' shared look (`campaign::figures::panels`).
pub fn bode_plot(stem: &Path, title: &str, w: &[f64], h: &[c64]) -> Result<(), String> {
    use crate::campaign::figures::{panels, Series};
    let mut ph = Vec::with_capacity(h.len());
    let mut last = 0.0f64;
    for (k, z) in h.iter().enumerate() {
        let mut p = z.im.atan2(z.re).to_degrees();
        if k > 0 {
            // Unwrapped, so a lag past −180° stays one curve.
            while p - last > 180.0 {
                p -= 360.0;
            }
            while p - last < -180.0 {
                p += 360.0;
            }
        }
        last = p;
        ph.push(p);
    }
    let curve = |v: &mut dyn Iterator<Item = f64>| Series {
        label: String::new(),
        points: w.iter().map(|w| w.log10()).zip(v).collect(),
    };
    let mag = curve(&mut h.iter().map(|z| 20.0 * z.norm().log10()));
    let phase = curve(&mut ph.into_iter());
    panels(
        stem,
        title,
        "log₁₀ ω (ω in rad/s)",
        &[
            ("magnitude (dB)".to_string(), vec![mag]),
            ("phase (deg)".to_string(), vec![phase]),
        ],
    )
    .map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ctrlgraph_core::linearize::Matrix;

    fn m(rows: usize, cols: usize, data: &[f64]) -> Matrix {
        Matrix {
            rows,
            cols,
            data: data.to_vec(),
        }
    }

    /// x⁺ = a x + u, y = c x: H(z) = c / (z − a), at dt = 0.02 s.
    fn first_order(a: f64, c: f64) -> LinearModel {
        LinearModel {
            dt: 0.02,
            ticks: 1,
            t: 0.0,
            a: m(1, 1, &[a]),
            b: m(1, 1, &[1.0]),
            c: m(1, 1, &[c]),
            d: m(1, 1, &[0.0]),
            states: vec!["x".into()],
            inputs: vec!["u".into()],
            outputs: vec!["y".into()],
            x0: vec![0.0],
            u0: vec![0.0],
            y0: vec![0.0],
            residual: vec![0.0],
            exact: vec![],
            numeric: vec![],
            held: vec![],
            continuous: vec![],
        }
    }

    #[test]
    fn a_phase_crossover_at_nyquist_is_a_gain_margin() {
        // L = −H = k / z (a one-tick delay times k): L(−1) = −k, real and negative at ω = π/dt only.
        let k = 0.3;
        let g = margins(&first_order(0.0, -k), 0, 0);
        let gm = g.gain_margin.expect("a finite gain margin");
        assert!((gm - 1.0 / k).abs() < 1e-12, "{g:?}");
        assert_eq!(g.phase_crossover, Some(std::f64::consts::PI / 0.02));
        // |L| = k < 1 everywhere: no gain crossover.
        assert_eq!(g.phase_margin_deg, None);
    }

    #[test]
    fn a_phase_crossover_at_dc_is_a_gain_margin() {
        // L = −H = −0.25 / (z − 0.5): L(1) = −0.5, real and negative at ω = 0; Im L > 0 on (0, π/dt), so no
        // crossover inside; L(−1) = +1/6.
        let g = margins(&first_order(0.5, 0.25), 0, 0);
        assert_eq!(g.phase_crossover, Some(0.0), "{g:?}");
        assert!((g.gain_margin.unwrap() - 2.0).abs() < 1e-12, "{g:?}");
    }
}
