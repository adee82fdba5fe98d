//! `ctrlgraph analyze FILE [--loop B.P] [--input B.P --output B.P] [--bode DIR] [--json]`: closed-loop
//! eigenvalues and spectral radius of the diagram's linear model, gain and phase margins of a loop broken at a
//! port, and Bode plots (docs/analysis.md).

use super::linearize::{describe, Point};
use super::{Failure, Outcome};
use ctrlgraph::tools::analysis::{self, Margins};
use ctrlgraph_core::linearize::Request;
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    point: Point,
    /// Break the loop at this input port (one element, e.g. `plant.u[0]`) and report the gain and phase margins
    /// of the return ratio L = −(signal fed back to the cut)/(signal injected).
    #[arg(long = "loop", value_name = "BLOCK.PORT")]
    loop_at: Option<String>,
    /// With --output: the input of the transfer function drawn by --bode (an element).
    #[arg(long = "input", value_name = "BLOCK.PORT")]
    input: Option<String>,
    /// With --input: its output (an element).
    #[arg(long = "output", value_name = "BLOCK.PORT")]
    output: Option<String>,
    /// Write Bode plots (PNG + SVG) into this folder: `loop` for --loop, `bode` for --input/--output.
    #[arg(long, value_name = "DIR")]
    bode: Option<PathBuf>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// The report (`--json`).
#[derive(Serialize)]
struct Report {
    t: f64,
    dt: f64,
    states: Vec<String>,
    /// Eigenvalues of the closed loop's A, as [re, im], largest modulus first.
    eigenvalues: Vec<[f64; 2]>,
    /// `None` when the diagram shows no state (the loop closes through an `Io` block's world).
    spectral_radius: Option<f64>,
    stable: Option<bool>,
    exact: Vec<String>,
    numeric: Vec<String>,
    held: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    loop_at: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    margins: Option<Margins>,
    figures: Vec<String>,
}

impl Args {
    pub fn execute(self) -> Outcome {
        if self.input.is_some() != self.output.is_some() {
            return Err(Failure::usage(
                "--input and --output go together",
                "name both ends of the transfer function, e.g. --input plant.u[0] --output plant.y[0]",
            ));
        }
        if self.input.is_some() && self.bode.is_none() {
            return Err(Failure::usage(
                "--input/--output choose the pair drawn by --bode",
                "add --bode DIR",
            ));
        }
        let closed = self.point.model(&Request::default())?;
        let poles = analysis::poles(&closed).map_err(Failure::Error)?;
        let rho = poles.iter().map(|(r, i)| r.hypot(*i)).fold(0.0, f64::max);
        let mut figures = Vec::new();
        let mut margins = None;
        if let Some(at) = &self.loop_at {
            let l = self.point.model(&Request {
                inputs: vec![at.clone()],
                outputs: vec![at.clone()],
                open: true,
                label: "--loop",
            })?;
            if l.inputs.len() != 1 {
                return Err(Failure::usage(
                    format!(
                        "--loop {at} has {} elements; margins are for one loop",
                        l.inputs.len()
                    ),
                    // The element names the model gives (`plant.u[0]`): a selection of a selection
                    // (`plant.u[0..2][0]`) does not parse.
                    format!(
                        "select one element, e.g. --loop {} (the elements: {})",
                        l.inputs[0],
                        l.inputs.join(", ")
                    ),
                ));
            }
            margins = Some(analysis::margins(&l, 0, 0));
            if let Some(dir) = &self.bode {
                let w = bode_grid(l.dt);
                // The return ratio L = −H.
                let h: Vec<_> = analysis::frequency_response(&l, 0, 0, &w)
                    .into_iter()
                    .map(|z| -z)
                    .collect();
                let stem = dir.join("loop");
                analysis::bode_plot(&stem, &format!("return ratio L at {at}"), &w, &h)
                    .map_err(Failure::Error)?;
                figures.extend(["png", "svg"].map(|e| format!("{}.{e}", stem.display())));
            }
        }
        if let (Some(i), Some(o), Some(dir)) = (&self.input, &self.output, &self.bode) {
            let m = self.point.model(&Request {
                inputs: vec![i.clone()],
                outputs: vec![o.clone()],
                open: false,
                label: "",
            })?;
            if m.inputs.len() != 1 || m.outputs.len() != 1 {
                return Err(Failure::usage(
                    format!(
                        "--input {i} has {} elements and --output {o} has {}; a Bode plot is of one pair",
                        m.inputs.len(),
                        m.outputs.len()
                    ),
                    "select one element of each, e.g. block.port[0]",
                ));
            }
            let w = bode_grid(m.dt);
            let h = analysis::frequency_response(&m, 0, 0, &w);
            let stem = dir.join("bode");
            analysis::bode_plot(&stem, &format!("{o} / {i}"), &w, &h).map_err(Failure::Error)?;
            figures.extend(["png", "svg"].map(|e| format!("{}.{e}", stem.display())));
        }
        let report = Report {
            t: closed.t,
            dt: closed.dt,
            states: closed.states.clone(),
            eigenvalues: poles.iter().map(|&(r, i)| [r, i]).collect(),
            spectral_radius: (!poles.is_empty()).then_some(rho),
            stable: (!poles.is_empty()).then_some(rho < 1.0),
            exact: closed.exact.clone(),
            numeric: closed.numeric.clone(),
            held: closed.held.clone(),
            loop_at: self.loop_at.clone(),
            margins,
            figures,
        };
        if self.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&report).unwrap_or_default()
            );
            eprintln!("{}", describe(&closed));
        } else {
            println!("{}", describe(&closed));
            print_report(&report);
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// 600 points from 10⁻³ of the Nyquist frequency to just below it.
fn bode_grid(dt: f64) -> Vec<f64> {
    let nyq = std::f64::consts::PI / dt;
    analysis::log_grid(nyq * 1e-3, nyq * 0.999, 600)
}

fn print_report(r: &Report) {
    println!(
        "closed-loop eigenvalues (discrete, dt = {} s; largest modulus first):",
        r.dt
    );
    if r.eigenvalues.is_empty() {
        println!(
            "  none: the diagram shows no state. A loop closed through an `Io` block runs through its world, which \
             analysis cannot see; put the plant in the diagram (BebopPlant, DiscreteStateSpace, a part) to analyse \
             the loop"
        );
    }
    for [re, im] in &r.eigenvalues {
        let z = re.hypot(*im);
        // The continuous equivalent s = ln(z)/dt gives a time constant a control engineer reads directly.
        let sigma = z.ln() / r.dt;
        println!(
            "  {re:>12.8} {} {:>11.8}i   |λ| = {z:.8}   s = ln(λ)/dt: Re = {sigma:.5} /s",
            if *im < 0.0 { '-' } else { '+' },
            im.abs()
        );
    }
    if let Some(rho) = r.spectral_radius {
        println!(
            "spectral radius {rho:.8}: {}",
            if rho < 1.0 {
                "stable (every |λ| < 1)"
            } else {
                "NOT stable (an eigenvalue on or outside the unit circle)"
            }
        );
    }
    if let (Some(at), Some(m)) = (&r.loop_at, &r.margins) {
        match (m.gain_margin, m.gain_margin_db, m.phase_crossover) {
            (Some(g), Some(db), Some(w)) => {
                println!("loop broken at {at}: gain margin {g:.6} ({db:.3} dB) at {w:.6} rad/s")
            }
            _ => println!(
                "loop broken at {at}: gain margin infinite (the phase never crosses −180°)"
            ),
        }
        match (m.phase_margin_deg, m.gain_crossover) {
            (Some(p), Some(w)) => println!("  phase margin {p:.4}° at {w:.6} rad/s"),
            _ => println!("  phase margin: |L| never crosses 1 below the Nyquist frequency"),
        }
    }
    for f in &r.figures {
        println!("wrote {f}");
    }
}
