//! Per-call latency of the `Onnx` block's network evaluation for the paper's two network sizes, on the shipped
//! models: `graphs/models/arch1_rlqr.onnx` (Table 1: 8 → 80 → 50 → 30 → 4) and `graphs/models/arch2.onnx`
//! (Table 2: 2 → 50 → 25 → 2), each through the dense fast path (`engine: "auto"`, the default for these models)
//! and through tract (`engine: "tract"`). One call is what the block's `output` does per tick: normalise the input,
//! evaluate, denormalise. Target: ≤ 2.5 µs per call for 8-80-50-30-4.
//!
//! `cargo bench -p ctrlgraph --bench onnx` (numbers in docs/performance.md).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use ctrlgraph_blocks::neural::onnx::OnnxModel;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut g = c.benchmark_group("onnx");
    for (name, file) in [
        ("8-80-50-30-4", "graphs/models/arch1_rlqr.onnx"),
        ("2-50-25-2", "graphs/models/arch2.onnx"),
    ] {
        let model = OnnxModel::load(&root.join(file)).expect("shipped model");
        let n_in = model.inputs().expect("fixed width");
        let dense = model.runner(n_in).expect("runner");
        assert_eq!(dense.engine(), "dense", "{file} should take the dense path");
        let tract = dense.clone().tract_only();
        for (engine, mut r) in [("dense", dense), ("tract", tract)] {
            let n_out = r.outputs();
            // Inputs near the training mean (what a flight feeds), varied per call so nothing is constant-folded.
            let mean = r.norm().map_or(vec![0.0; n_in], |n| n.in_mean.clone());
            let mut u = mean.clone();
            let mut y = vec![0.0; n_out];
            let mut k = 0u32;
            g.bench_function(format!("{name}/{engine}"), |b| {
                b.iter(|| {
                    k = k.wrapping_add(1);
                    u[0] = mean[0] + f64::from(k % 64) * 1e-3;
                    r.run(black_box(&u), &mut y, true).expect("runs");
                    black_box(y[0])
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
