//! The block of docs/writing-blocks.md, verbatim between the markers (a test compares them), with its tests: a new
//! block kind written outside the library, registered, used in a diagram, checked against the closed form.

// --- the block (docs/writing-blocks.md) ---
use ctrlgraph_core::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use ctrlgraph_core::{params, ParamError, Registry, Shape};

params! {
    /// Parameters of [`Smooth`].
    pub struct SmoothParams {
        /// Time constant τ in seconds (> 0).
        tau: f64,
        /// Output of the first tick.
        initial: f64 = 0.0,
    }
}

/// First-order low-pass filter, discretised exactly: y = x, x⁺ = a x + (1 − a) u with a = e^(−T/τ).
#[derive(Clone, Debug)]
pub struct Smooth {
    a: f64,
    x0: f64,
    x: f64,
}

impl Smooth {
    /// Checks the parameters; `period` is the block's own period T.
    pub fn new(p: SmoothParams, period: f64) -> Result<Self, Vec<ParamError>> {
        if !(p.tau.is_finite() && p.tau > 0.0) {
            return Err(vec![ParamError::new(
                "tau",
                format!("`tau` must be a positive number of seconds, got {}", p.tau),
            )
            .hint("e.g. tau: 0.05")]);
        }
        let a = (-period / p.tau).exp();
        Ok(Smooth {
            a,
            x0: p.initial,
            x: p.initial,
        })
    }
}

impl Block for Smooth {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            // `output` reads only the state: no feedthrough, so the block may close a feedback loop.
            inputs: vec![PortSpec::input("u", Shape::SCALAR)
                .no_feedthrough()
                .doc("signal to smooth")],
            outputs: vec![PortSpec::output("y", Shape::SCALAR).doc("the filtered signal")],
        }
    }
    fn output(&mut self, _: &Tick, _: &Inputs, y: &mut Outputs) {
        y.set_scalar(0, self.x);
    }
    fn update(&mut self, _: &Tick, u: &Inputs) {
        self.x = self.a * self.x + (1.0 - self.a) * u.scalar(0);
    }
    fn reset(&mut self) {
        self.x = self.x0;
    }
}

/// Adds `Smooth` to a registry (next to the library's blocks: `ctrlgraph_blocks::registry()`).
pub fn register(r: &mut Registry) {
    r.register::<SmoothParams, Smooth, _>(
        "Smooth",
        "mine",
        "First-order low-pass filter y = x, x⁺ = a x + (1 − a) u, a = e^(−T/τ); no feedthrough.",
        "tau: 0.05",
        |p, ctx| Smooth::new(p, ctx.period),
    );
}
// --- end of the block ---

use ctrlgraph_core::{load_plan_str, Overrides};
use std::path::Path;

fn registry() -> Registry {
    let mut r = ctrlgraph_blocks::registry();
    register(&mut r);
    r
}

fn plan(text: &str) -> Result<ctrlgraph_core::Plan, String> {
    load_plan_str(
        Path::new("smooth.ron"),
        text,
        &registry(),
        &Overrides::default(),
        0,
    )
    .map_err(|d| d.render(false))
}

#[test]
fn smooth_follows_the_closed_form_step_response() {
    // A unit step through τ = 0.05 s at T = 0.01 s: y_k = 1 − a^k, a = e^(−0.2).
    let mut p = plan(
        r#"Diagram(name: "s", period: 0.01, blocks: { "one": Constant(value: 1.0), "f": Smooth(tau: 0.05) },
           wires: [("one.y", "f.u")])"#,
    )
    .unwrap();
    let a = (-0.2f64).exp();
    for k in 0..50 {
        p.output_phase();
        let y = p.signal("f.y").unwrap()[0];
        assert!((y - (1.0 - a.powi(k))).abs() < 1e-14, "tick {k}: {y}");
        p.update_phase();
    }
    // reset() restores the initial state.
    p.reset();
    p.output_phase();
    assert_eq!(p.signal("f.y").unwrap()[0], 0.0);
}

#[test]
fn a_bad_tau_is_a_located_error_and_every_slows_the_block_down() {
    let e = plan(
        r#"Diagram(name: "s", period: 0.01, blocks: { "one": Constant(value: 1.0), "f": Smooth(tau: -1.0) },
           wires: [("one.y", "f.u")])"#,
    )
    .err()
    .unwrap();
    assert!(
        e.contains("`tau` must be a positive number of seconds, got -1")
            && e.contains("smooth.ron:1:"),
        "{e}"
    );
    // With `every: 2` the block's own period is 0.02 s: a = e^(−0.4) per update.
    let mut p = plan(
        r#"Diagram(name: "s", period: 0.01, blocks: { "one": Constant(value: 1.0), "f": Smooth(tau: 0.05, every: 2) },
           wires: [("one.y", "f.u")])"#,
    )
    .unwrap();
    p.run(2);
    p.output_phase();
    assert!((p.signal("f.y").unwrap()[0] - (1.0 - (-0.4f64).exp())).abs() < 1e-14);
}

#[test]
fn the_page_shows_this_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let src = std::fs::read_to_string(root.join("tests/tests/writing_blocks.rs")).unwrap();
    let page = std::fs::read_to_string(root.join("docs/writing-blocks.md")).unwrap();
    let a = src
        .find("// --- the block (docs/writing-blocks.md) ---\n")
        .unwrap();
    let b = src.find("// --- end of the block ---").unwrap();
    let code = &src[a + "// --- the block (docs/writing-blocks.md) ---\n".len()..b];
    assert!(
        page.contains(code),
        "docs/writing-blocks.md must show the block of tests/tests/writing_blocks.rs verbatim"
    );
}
