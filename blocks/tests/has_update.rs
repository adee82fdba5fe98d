//! `Block::has_update`: every kind that answers false (so the executor never calls its `update`) gives the same
//! outputs, bit for bit, whether its `update` is called each tick or never, and the kinds that answer false are
//! exactly the stateless ones listed here.

use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{Block, BuildCtx, Inputs, Outputs, PortShape, Shape, Slot, Tick};
use std::path::PathBuf;

const DT: f64 = 0.01;
const TICKS: u64 = 50;

/// The kinds whose `update` is the default no-op.
const WITHOUT_UPDATE: &[&str] = &[
    "AppliedInput",
    "CircleTrajectory",
    "Clock",
    "Compensator",
    "Concat",
    "Constant",
    "ErrorState",
    "FeedbackLinearization",
    "Gain",
    "InputMap",
    "Onnx",
    "Probe",
    "Product",
    "Saturation",
    "Select",
    "Sine",
    "Split",
    "Step",
    "Sum",
    "WindGusts",
];

/// Consecutive slots for `shapes` in one buffer.
fn layout(shapes: &[Shape]) -> Vec<Slot> {
    let mut at = 0;
    shapes
        .iter()
        .map(|s| {
            let slot = Slot {
                offset: at,
                len: s.len(),
            };
            at += s.len();
            slot
        })
        .collect()
}

/// All outputs of `TICKS` ticks on inputs that change every tick, calling `update` after each `output` or not.
fn run(b: &mut dyn Block, in_shapes: &[Shape], out_shapes: &[Shape], update: bool) -> Vec<u64> {
    let (ins, outs) = (layout(in_shapes), layout(out_shapes));
    let n_in: usize = in_shapes.iter().map(|s| s.len()).sum();
    let n_out: usize = out_shapes.iter().map(|s| s.len()).sum();
    let zeros = vec![0.0; in_shapes.iter().map(|s| s.len()).max().unwrap_or(0)];
    let mut u = vec![0.0; n_in];
    let mut y = vec![0.0; n_out];
    let mut bits = Vec::new();
    for k in 0..TICKS {
        for (i, x) in u.iter_mut().enumerate() {
            *x = 0.1 * (0.37 * k as f64 + i as f64).sin();
        }
        let tick = Tick {
            index: k,
            t: k as f64 * DT,
            dt: DT,
        };
        b.output(
            &tick,
            &Inputs::new(&u, &ins, &zeros),
            &mut Outputs::new(&mut y, &outs),
        );
        if update {
            b.update(&tick, &Inputs::new(&u, &ins, &zeros));
        }
        bits.extend(y.iter().map(|v| v.to_bits()));
    }
    bits
}

fn fixed(p: &ctrlgraph_core::PortSpec) -> Shape {
    match p.shape {
        PortShape::Fixed(s) => s,
        PortShape::Inferred => panic!("port `{}` still inferred", p.name),
    }
}

#[test]
fn kinds_without_update_do_not_change_when_updated() {
    let reg = ctrlgraph_blocks::registry();
    let mut ctx = BuildCtx::for_tests(DT);
    // Catalog examples name files relative to the repository root (the Onnx model).
    ctx.dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut without = Vec::new();
    for k in reg.kinds() {
        let p = parse_param_text(k.example).unwrap();
        let mut b = k
            .build(&p, &ctx)
            .unwrap_or_else(|e| panic!("{}: {e:?}", k.name));
        let spec = b.spec();
        let in_shapes: Vec<Shape> = spec
            .inputs
            .iter()
            .map(|p| match p.shape {
                PortShape::Fixed(s) => s,
                PortShape::Inferred => Shape::vector(4),
            })
            .collect();
        b.infer(&in_shapes).unwrap();
        if b.has_update() {
            continue;
        }
        without.push(k.name.to_string());
        let out_shapes: Vec<Shape> = b.spec().outputs.iter().map(fixed).collect();
        let mut never = b.clone();
        let updated = run(&mut *b, &in_shapes, &out_shapes, true);
        let skipped = run(&mut *never, &in_shapes, &out_shapes, false);
        assert!(
            updated == skipped,
            "{}: has_update() is false but calling update changes its outputs",
            k.name
        );
    }
    without.sort();
    assert_eq!(without, WITHOUT_UPDATE);
}
