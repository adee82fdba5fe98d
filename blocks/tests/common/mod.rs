//! The 50-tick runner the per-kind tests share (`has_update.rs`, `reset.rs`): every kind built from its catalog
//! example, its inferred inputs fixed at 4 elements, and driven by inputs that change every tick.

use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{Block, BuildCtx, Inputs, Outputs, PortShape, Shape, Slot, Tick};
use std::path::PathBuf;

/// Base period of the runs (s).
pub const DT: f64 = 0.01;
/// Ticks per run.
pub const TICKS: u64 = 50;

/// One block kind, built from its catalog example and with every port's shape fixed.
pub struct Built {
    /// The kind's name.
    pub kind: &'static str,
    /// The block.
    pub block: Box<dyn Block>,
    /// Shapes of its inputs.
    pub ins: Vec<Shape>,
    /// Shapes of its outputs.
    pub outs: Vec<Shape>,
}

/// Every registered kind, built from its catalog example, inferred inputs given 4 elements.
pub fn every_kind() -> Vec<Built> {
    let reg = ctrlgraph_blocks::registry();
    let mut ctx = BuildCtx::for_tests(DT);
    // Catalog examples name files relative to the repository root (the Onnx model, the Fmu's FMU).
    ctx.dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    super::fmus::ensure(&ctx.dir);
    reg.kinds()
        .map(|k| {
            let p = parse_param_text(k.example).unwrap();
            let mut block = k
                .build(&p, &ctx)
                .unwrap_or_else(|e| panic!("{}: {e:?}", k.name));
            let ins: Vec<Shape> = block
                .spec()
                .inputs
                .iter()
                .map(|p| match p.shape {
                    PortShape::Fixed(s) => s,
                    PortShape::Inferred => Shape::vector(4),
                })
                .collect();
            block.infer(&ins).unwrap();
            let outs = block.spec().outputs.iter().map(fixed).collect();
            Built {
                kind: k.name,
                block,
                ins,
                outs,
            }
        })
        .collect()
}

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

/// The bits of all outputs of `TICKS` ticks on inputs that change every tick, calling `update` after each `output`
/// when `update` is true.
pub fn run(b: &mut dyn Block, in_shapes: &[Shape], out_shapes: &[Shape], update: bool) -> Vec<u64> {
    let (ins, outs) = (layout(in_shapes), layout(out_shapes));
    let n_in: usize = in_shapes.iter().map(|s| s.len()).sum();
    let n_out: usize = out_shapes.iter().map(|s| s.len()).sum();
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
            &Inputs::new(&u, &ins),
            &mut Outputs::new(&mut y, &outs),
        );
        if update {
            b.update(&tick, &Inputs::new(&u, &ins));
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
