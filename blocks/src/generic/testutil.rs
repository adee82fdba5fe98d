//! Test harness for single generic blocks: builds a block from RON parameter text through the registry, resolves
//! its shapes with `infer`, and steps it tick by tick in the executor's two-phase order (every `output`, then every
//! `update`) over given input sequences.
//!
//! During the output phase the harness fills inputs declared *without* feedthrough with NaN, so a block that reads
//! an input it promised not to read in `output` produces NaN and fails its test, instead of silently passing as it
//! would with the executor's zeros.

use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortShape, Registry, Shape, Slot, Tick,
};

/// Base period used by every test (the `BuildCtx::for_tests` period and `Tick::dt`).
pub const DT: f64 = 0.01;

/// A registry with the generic family and the design family (whose blocks these helpers also test), so these
/// tests do not depend on the other families compiling.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    super::register(&mut r);
    crate::design::register(&mut r);
    r
}

/// Builds `kind` from parameter text such as `"k: [[1.0, 2.0]]"`.
pub fn build(kind: &str, params: &str) -> Result<Box<dyn Block>, Vec<ParamError>> {
    let r = registry();
    let info = r
        .get(kind)
        .unwrap_or_else(|| panic!("kind `{kind}` is not registered"));
    let p = parse_param_text(params).unwrap_or_else(|e| panic!("bad RON in test: {e}"));
    info.build(&p, &ctrlgraph_core::BuildCtx::for_tests(DT))
}

/// The errors of a build that must fail, rendered as `param: message (hint)` lines.
pub fn build_err(kind: &str, params: &str) -> String {
    errors_of(kind, params, build(kind, params))
}

/// The errors of the failed build of `kind(params)` as `param: message (hint)` lines (shared with the other
/// families' test helpers).
pub fn errors_of(
    kind: &str,
    params: &str,
    built: Result<Box<dyn Block>, Vec<ParamError>>,
) -> String {
    match built {
        Ok(_) => panic!("{kind}({params}) built but should have failed"),
        Err(errs) => errs
            .iter()
            .map(|e| {
                format!(
                    "{}: {} ({})",
                    e.param.as_deref().unwrap_or("-"),
                    e.message,
                    e.hint.as_deref().unwrap_or("")
                )
            })
            .collect::<Vec<_>>()
            .join("\n"),
    }
}

/// Shape of a port that must be fixed by now.
fn fixed(spec: &BlockSpec, output: bool, i: usize) -> Shape {
    let p = if output {
        &spec.outputs[i]
    } else {
        &spec.inputs[i]
    };
    match p.shape {
        PortShape::Fixed(s) => s,
        PortShape::Inferred => panic!("port `{}` is still inferred after infer()", p.name),
    }
}

/// Consecutive slots for ports of the given shapes.
fn layout(shapes: &[Shape]) -> Vec<Slot> {
    let mut offset = 0;
    shapes
        .iter()
        .map(|s| {
            let slot = Slot {
                offset,
                len: s.len(),
            };
            offset += s.len();
            slot
        })
        .collect()
}

/// A block with its shapes resolved and its buffers laid out, stepped tick by tick.
pub struct Harness {
    /// The block under test.
    pub block: Box<dyn Block>,
    /// Resolved ports (every shape fixed).
    pub spec: BlockSpec,
    in_slots: Vec<Slot>,
    out_slots: Vec<Slot>,
    /// Index of the next tick.
    index: u64,
}

impl Harness {
    /// Builds `kind(params)` and resolves it for inputs of `shapes` (panics with the errors if either fails).
    pub fn new(kind: &str, params: &str, shapes: &[Shape]) -> Self {
        let block =
            build(kind, params).unwrap_or_else(|e| panic!("{kind}({params}) failed: {e:?}"));
        Self::from_block(block, shapes).unwrap_or_else(|e| panic!("infer failed: {e}"))
    }

    /// Resolves an already built block for inputs of `shapes`, as the planner would.
    pub fn from_block(mut block: Box<dyn Block>, shapes: &[Shape]) -> Result<Self, String> {
        let before = block.spec();
        assert_eq!(
            before.inputs.len(),
            shapes.len(),
            "wrong number of input shapes"
        );
        for (p, s) in before.inputs.iter().zip(shapes) {
            if let PortShape::Fixed(f) = p.shape {
                assert_eq!(f, *s, "input `{}` is fixed to {f}", p.name);
            }
        }
        block.infer(shapes)?;
        let spec = block.spec();
        let outs: Vec<Shape> = (0..spec.outputs.len())
            .map(|i| fixed(&spec, true, i))
            .collect();
        for (i, s) in shapes.iter().enumerate() {
            if let PortShape::Fixed(f) = spec.inputs[i].shape {
                assert_eq!(
                    f, *s,
                    "infer() fixed input `{}` to {f}",
                    spec.inputs[i].name
                );
            }
        }
        Ok(Harness {
            block,
            in_slots: layout(shapes),
            out_slots: layout(&outs),
            spec,
            index: 0,
        })
    }

    /// Runs `n` ticks. `inputs[i]` is input `i`'s sequence, tick after tick, flattened (tick `k` of an input of
    /// length `len` is `inputs[i][k * len..(k + 1) * len]`). Returns each output's sequence in the same layout.
    pub fn run(&mut self, inputs: &[&[f64]], n: usize) -> Vec<Vec<f64>> {
        assert_eq!(inputs.len(), self.in_slots.len(), "one sequence per input");
        let in_len: usize = self.in_slots.iter().map(|s| s.len).sum();
        let out_len: usize = self.out_slots.iter().map(|s| s.len).sum();
        let mut ubuf = vec![0.0; in_len];
        let mut masked = vec![0.0; in_len];
        let mut ybuf = vec![0.0; out_len];
        let mut seqs = vec![Vec::new(); self.out_slots.len()];
        for _ in 0..n {
            let k = self.index as usize;
            for (i, s) in self.in_slots.iter().enumerate() {
                let src = &inputs[i][k * s.len..(k + 1) * s.len];
                ubuf[s.offset..s.offset + s.len].copy_from_slice(src);
                let feed = self.spec.inputs[i].feedthrough;
                let dst = &mut masked[s.offset..s.offset + s.len];
                if feed {
                    dst.copy_from_slice(src);
                } else {
                    dst.fill(f64::NAN);
                }
            }
            let tick = Tick {
                index: self.index,
                t: self.index as f64 * DT,
                dt: DT,
            };
            {
                let u = Inputs::new(&masked, &self.in_slots);
                let mut y = Outputs::new(&mut ybuf, &self.out_slots);
                self.block.output(&tick, &u, &mut y);
            }
            let u = Inputs::new(&ubuf, &self.in_slots);
            self.block.update(&tick, &u);
            for (i, s) in self.out_slots.iter().enumerate() {
                seqs[i].extend_from_slice(&ybuf[s.offset..s.offset + s.len]);
            }
            self.index += 1;
        }
        seqs
    }

    /// Resets the block and the tick counter, as a fresh run would start.
    pub fn reset(&mut self) {
        self.block.reset();
        self.index = 0;
    }

    /// Whether input `i` is declared with direct feedthrough.
    pub fn feedthrough(&self, i: usize) -> bool {
        self.spec.inputs[i].feedthrough
    }
}

/// Asserts two sequences agree to 1e-12 (relative to their magnitude), printing both on failure.
#[track_caller]
pub fn assert_close(actual: &[f64], expected: &[f64]) {
    let ok = actual.len() == expected.len()
        && actual
            .iter()
            .zip(expected)
            .all(|(a, e)| (a - e).abs() <= 1e-12 * e.abs().max(1.0));
    assert!(ok, "\n  actual:   {actual:?}\n  expected: {expected:?}");
}

/// The shape of a column vector of length `n` (short for tests).
pub fn v(n: usize) -> Shape {
    Shape::vector(n)
}
