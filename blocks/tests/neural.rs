//! The neural family: MLPs written by `neural::export` are read back by tract and compute what a plain-Rust MLP
//! computes; normalisation round-trips through the metadata; the `Onnx` block runs in a diagram, with f32 and f64
//! models; bad models give ParamErrors naming the file; and what a tick allocates is counted.

use ctrlgraph_blocks::neural::export::{mlp_model, mlp_to_onnx, Dense, Normalization};
use ctrlgraph_blocks::neural::onnx::{Dtype, OnnxModel};
use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{BuildCtx, Inputs, Outputs, ParamError, Slot, Tick};
use prost::Message;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use tract_onnx::pb;
use tract_onnx::prelude::*;

// ---- a counting allocator that counts only on the thread that armed it (tests run in parallel) ----

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! { static ARMED: Cell<bool> = const { Cell::new(false) }; }

fn armed() -> bool {
    ARMED.try_with(|a| a.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if armed() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if armed() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// Allocations made by `f` on this thread.
fn count_allocs(f: impl FnOnce()) -> usize {
    ALLOCS.store(0, Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ALLOCS.load(Ordering::Relaxed)
}

// ---- helpers ----

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/models")
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cg-neural-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Deterministic weights in [-1, 1).
fn lcg(seed: &mut u64) -> f32 {
    *seed = seed
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((*seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

fn dense(inputs: usize, outputs: usize, relu: bool, seed: &mut u64) -> Dense {
    Dense {
        inputs,
        outputs,
        weights: (0..inputs * outputs).map(|_| lcg(seed)).collect(),
        bias: (0..outputs).map(|_| 0.5 * lcg(seed)).collect(),
        relu,
    }
}

fn mlp(sizes: &[usize], seed: u64) -> Vec<Dense> {
    let mut s = seed;
    (0..sizes.len() - 1)
        .map(|i| dense(sizes[i], sizes[i + 1], i + 2 < sizes.len(), &mut s))
        .collect()
}

/// The MLP in plain Rust (f64 arithmetic on the f32 parameters).
fn reference(layers: &[Dense], x: &[f64]) -> Vec<f64> {
    let mut v = x.to_vec();
    for l in layers {
        let mut y = vec![0.0; l.outputs];
        for (o, yo) in y.iter_mut().enumerate() {
            let mut acc = f64::from(l.bias[o]);
            for (i, xi) in v.iter().enumerate() {
                acc += f64::from(l.weights[o * l.inputs + i]) * xi;
            }
            *yo = if l.relu { acc.max(0.0) } else { acc };
        }
        v = y;
    }
    v
}

fn norm_2_3() -> Normalization {
    Normalization {
        in_mean: vec![0.5, -1.0],
        in_std: vec![2.0, 0.25],
        out_mean: vec![1.0, 0.0, -3.0],
        out_std: vec![0.5, 10.0, 1.5],
    }
}

/// The 2 → 5 (ReLU) → 3 fixture.
fn mlp_2_5_3() -> Vec<Dense> {
    mlp(&[2, 5, 3], 7)
}

/// A one-layer f64 model written by hand: `output = Relu(input · Wᵀ + b)`, W [2, 3], as MatMul + Add + Relu with
/// DOUBLE tensors (no Gemm, to exercise other ops too).
fn f64_model() -> (pb::ModelProto, [[f64; 3]; 2], [f64; 2]) {
    use pb::tensor_proto::DataType;
    let w = [[0.25, -1.5, 2.0], [1.0, 0.125, -0.75]];
    let b = [0.1, -0.2];
    let wt: Vec<f64> = (0..3).flat_map(|i| (0..2).map(move |o| w[o][i])).collect(); // [3, 2]
    let t = |name: &str, dims: Vec<i64>, data: Vec<f64>| pb::TensorProto {
        name: name.into(),
        dims,
        data_type: DataType::Double as i32,
        double_data: data,
        ..Default::default()
    };
    let node = |op: &str, ins: &[&str], out: &str| pb::NodeProto {
        op_type: op.into(),
        input: ins.iter().map(|s| s.to_string()).collect(),
        output: vec![out.into()],
        name: format!("{op}_{out}"),
        ..Default::default()
    };
    let mut proto = mlp_model(
        &[Dense {
            inputs: 3,
            outputs: 2,
            weights: vec![0.0; 6],
            bias: vec![0.0; 2],
            relu: false,
        }],
        None,
        &[("purpose".into(), "f64 fixture".into())],
    )
    .unwrap();
    let g = proto.graph.as_mut().unwrap();
    g.node = vec![
        node("MatMul", &["x", "wt"], "xw"),
        node("Add", &["xw", "b"], "pre"),
        node("Relu", &["pre"], "y"),
    ];
    g.initializer = vec![t("wt", vec![3, 2], wt), t("b", vec![2], b.to_vec())];
    for (v, name) in [(&mut g.input[0], "x"), (&mut g.output[0], "y")] {
        v.name = name.into();
        if let Some(pb::type_proto::Value::TensorType(tt)) =
            v.r#type.as_mut().and_then(|t| t.value.as_mut())
        {
            tt.elem_type = DataType::Double as i32;
        }
    }
    (proto, w, b)
}

fn fixture_bytes() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        (
            "mlp_2_5_3.onnx",
            mlp_to_onnx(&mlp_2_5_3(), None, &[]).unwrap(),
        ),
        (
            "mlp_2_5_3_norm.onnx",
            mlp_to_onnx(
                &mlp_2_5_3(),
                Some(&norm_2_3()),
                &[("source".into(), "blocks/tests/neural.rs".into())],
            )
            .unwrap(),
        ),
        ("affine_relu_f64.onnx", f64_model().0.encode_to_vec()),
    ]
}

/// Rewrites tests/fixtures/models/ (`cargo test -p ctrlgraph-blocks --test neural -- --ignored`).
#[test]
#[ignore]
fn regenerate_fixtures() {
    std::fs::create_dir_all(fixtures()).unwrap();
    for (name, bytes) in fixture_bytes() {
        std::fs::write(fixtures().join(name), bytes).unwrap();
    }
}

#[test]
fn committed_fixtures_are_current() {
    for (name, bytes) in fixture_bytes() {
        let committed = std::fs::read(fixtures().join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}; run the ignored test regenerate_fixtures"));
        assert!(
            committed == bytes,
            "{name} is stale: run the ignored test regenerate_fixtures"
        );
    }
}

fn build(params: &str, dir: &Path) -> Result<Box<dyn ctrlgraph_core::Block>, Vec<ParamError>> {
    let r = ctrlgraph_blocks::registry();
    let mut ctx = BuildCtx::for_tests(0.01);
    ctx.dir = dir.to_path_buf();
    r.get("Onnx")
        .unwrap()
        .build(&parse_param_text(params).unwrap(), &ctx)
}

/// Runs one block's output phase on `u`.
fn tick(b: &mut dyn ctrlgraph_core::Block, u: &[f64], n_out: usize) -> Vec<f64> {
    let slots_in = [Slot {
        offset: 0,
        len: u.len(),
    }];
    let zeros = vec![0.0; u.len()];
    let inputs = Inputs::new(u, &slots_in, &zeros);
    let mut buf = vec![0.0; n_out];
    let slots_out = [Slot {
        offset: 0,
        len: n_out,
    }];
    let mut y = Outputs::new(&mut buf, &slots_out);
    let t = Tick {
        index: 0,
        t: 0.0,
        dt: 0.01,
    };
    b.output(&t, &inputs, &mut y);
    buf
}

const SAMPLES: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [1.0, -1.0],
    [0.3, 0.7],
    [-2.5, 4.0],
    [10.0, 3.0],
    [-0.01, -8.0],
];

// ---- tests ----

#[test]
fn tract_computes_the_exported_mlp() {
    let layers = mlp_2_5_3();
    let dir = tmp_dir("plain");
    let path = dir.join("m.onnx");
    std::fs::write(&path, mlp_to_onnx(&layers, None, &[]).unwrap()).unwrap();
    // Straight through tract, batch of all samples at once (the dynamic batch dimension).
    let plan = tract_onnx::onnx()
        .model_for_path(&path)
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let x: Vec<f32> = SAMPLES.iter().flatten().map(|v| *v as f32).collect();
    let input = Tensor::from_shape(&[SAMPLES.len(), 2], &x).unwrap();
    let out = plan.run(tvec!(input.into_tvalue())).unwrap();
    let got = out[0]
        .try_as_plain_ram()
        .unwrap()
        .as_slice::<f32>()
        .unwrap()
        .to_vec();
    assert_eq!(got.len(), SAMPLES.len() * 3);
    // And through the Runner, one sample at a time.
    let mut r = OnnxModel::load(&path).unwrap().runner(2).unwrap();
    let mut y = [0.0; 3];
    for (k, s) in SAMPLES.iter().enumerate() {
        let xs: Vec<f64> = s.iter().map(|v| f64::from(*v as f32)).collect();
        let want = reference(&layers, &xs);
        r.run(s, &mut y, true).unwrap();
        for o in 0..3 {
            let tol = 1e-6 * want[o].abs().max(1.0);
            assert!(
                (f64::from(got[k * 3 + o]) - want[o]).abs() < tol,
                "{k}/{o}: {} vs {}",
                got[k * 3 + o],
                want[o]
            );
            assert!(
                (y[o] - want[o]).abs() < tol,
                "{k}/{o}: {} vs {}",
                y[o],
                want[o]
            );
        }
    }
}

#[test]
fn normalisation_round_trips() {
    let layers = mlp_2_5_3();
    let n = norm_2_3();
    let m = OnnxModel::load(&fixtures().join("mlp_2_5_3_norm.onnx")).unwrap();
    let stored = m.norm.clone().expect("normalisation stored");
    for (a, b) in [
        (&n.in_mean, &stored.in_mean),
        (&n.in_std, &stored.in_std),
        (&n.out_mean, &stored.out_mean),
        (&n.out_std, &stored.out_std),
    ] {
        let b32: Vec<f32> = b.iter().map(|v| *v as f32).collect();
        assert_eq!(a, &b32);
    }
    assert!(m
        .metadata
        .contains(&("source".to_string(), "blocks/tests/neural.rs".to_string())));
    let mut r = m.runner(2).unwrap();
    let (mut y, mut raw) = ([0.0; 3], [0.0; 3]);
    for s in SAMPLES {
        r.run(&s, &mut y, true).unwrap();
        r.run(&s, &mut raw, false).unwrap();
        let xn: Vec<f64> = (0..2)
            .map(|i| f64::from(((s[i] - stored.in_mean[i]) / stored.in_std[i]) as f32))
            .collect();
        let net = reference(&layers, &xn);
        let xr: Vec<f64> = s.iter().map(|v| f64::from(*v as f32)).collect();
        let net_raw = reference(&layers, &xr);
        for o in 0..3 {
            let want = net[o] * stored.out_std[o] + stored.out_mean[o];
            assert!(
                (y[o] - want).abs() < 1e-5 * want.abs().max(1.0),
                "{y:?} vs {want}"
            );
            assert!((raw[o] - net_raw[o]).abs() < 1e-6 * net_raw[o].abs().max(1.0));
        }
    }
}

#[test]
fn onnx_block_runs_in_a_diagram() {
    let dir = tmp_dir("diagram");
    std::fs::copy(fixtures().join("mlp_2_5_3_norm.onnx"), dir.join("net.onnx")).unwrap();
    let file = dir.join("d.ron");
    std::fs::write(
        &file,
        r#"Diagram(
    name: "nn",
    period: 0.01,
    blocks: {
        "x": Constant(value: [0.3, 0.7]),
        "net": Onnx(model: "net.onnx", inputs: 2, outputs: 3),
        "raw": Onnx(model: "net.onnx", inputs: 2, outputs: 3, normalize: false, dtype: "f32"),
    },
    wires: [("x.y", "net.u"), ("x.y", "raw.u")],
    probes: ["net.y", "raw.y"],
)"#,
    )
    .unwrap();
    let reg = ctrlgraph_blocks::registry();
    let mut plan = ctrlgraph_core::load_plan(&file, &reg, &ctrlgraph_core::Overrides::default(), 0)
        .unwrap_or_else(|d| panic!("{}", d.render(false)));
    plan.run(3);
    let m = OnnxModel::load(&dir.join("net.onnx")).unwrap();
    let mut r = m.runner(2).unwrap();
    let mut want = [0.0; 3];
    r.run(&[0.3, 0.7], &mut want, true).unwrap();
    assert_eq!(plan.signal("net.y").unwrap(), want);
    r.run(&[0.3, 0.7], &mut want, false).unwrap();
    assert_eq!(plan.signal("raw.y").unwrap(), want);
    // A cloned plan runs on its own state and gives the same numbers.
    let mut c = plan.clone();
    c.run(2);
    assert_eq!(c.signal("raw.y").unwrap(), plan.signal("raw.y").unwrap());
    assert!(plan.check_finite().is_ok());
}

#[test]
fn f64_model_through_the_block() {
    let dir = fixtures();
    let m = OnnxModel::load(&dir.join("affine_relu_f64.onnx")).unwrap();
    assert_eq!(m.dtype, Dtype::F64);
    assert_eq!(m.ops, ["MatMul", "Add", "Relu"]);
    let (_, w, b) = f64_model();
    let mut blk = build(
        "model: \"affine_relu_f64.onnx\", inputs: 3, outputs: 2, dtype: \"f64\"",
        &dir,
    )
    .unwrap();
    let mut other = blk.clone();
    for u in [[1.0, 2.0, 3.0], [0.1, -0.3, 1e-3], [-4.0, 0.5, 0.25]] {
        let y = tick(&mut *blk, &u, 2);
        for o in 0..2 {
            let want = (b[o] + (0..3).map(|i| w[o][i] * u[i]).sum::<f64>()).max(0.0);
            assert!((y[o] - want).abs() < 1e-12, "{y:?} vs {want}");
        }
        assert_eq!(tick(&mut *other, &u, 2), y);
    }
    let e = build(
        "model: \"affine_relu_f64.onnx\", inputs: 3, outputs: 2, dtype: \"f32\"",
        &dir,
    )
    .err()
    .unwrap();
    assert_eq!(e[0].param.as_deref(), Some("dtype"));
    assert!(
        e[0].message
            .ends_with("affine_relu_f64.onnx: dtype: declared f32, model has f64"),
        "{}",
        e[0].message
    );
}

#[test]
fn bad_models_are_param_errors() {
    let dir = tmp_dir("bad");
    std::fs::copy(fixtures().join("mlp_2_5_3.onnx"), dir.join("m.onnx")).unwrap();
    std::fs::write(
        dir.join("garbage.onnx"),
        b"\xff\xfe this is not a protobuf \x00\x01",
    )
    .unwrap();
    std::fs::write(dir.join("text.onnx"), "hello, I am a text file\n").unwrap();
    let msg = |params: &str| -> ParamError {
        match build(params, &dir) {
            Ok(_) => panic!("{params} accepted"),
            Err(e) => e.into_iter().next().unwrap(),
        }
    };
    let e = msg("model: \"missing.onnx\", inputs: 2, outputs: 3");
    assert_eq!(e.param.as_deref(), Some("model"));
    assert!(
        e.message.starts_with("cannot read model ") && e.message.contains("missing.onnx"),
        "{}",
        e.message
    );
    for f in ["garbage.onnx", "text.onnx"] {
        let e = msg(&format!("model: \"{f}\", inputs: 2, outputs: 3"));
        assert!(
            e.message.contains(f) && e.message.contains("is not an ONNX model"),
            "{}",
            e.message
        );
    }
    let e = msg("model: \"m.onnx\", inputs: 3, outputs: 3");
    assert_eq!(e.param.as_deref(), Some("inputs"));
    assert!(
        e.message
            .ends_with("m.onnx: inputs: declared 3, model has 2"),
        "{}",
        e.message
    );
    assert_eq!(e.hint.as_deref(), Some("set `inputs: 2`"));
    let e = msg("model: \"m.onnx\", inputs: 2, outputs: 4");
    assert!(
        e.message
            .ends_with("m.onnx: outputs: declared 4, model has 3"),
        "{}",
        e.message
    );
    let e = msg("model: \"m.onnx\", inputs: 2, outputs: 3, dtype: \"int8\"");
    assert_eq!(e.message, "unknown dtype `int8`");
    // A rank-3 input.
    let mut p = mlp_model(&mlp_2_5_3(), None, &[]).unwrap();
    if let Some(pb::type_proto::Value::TensorType(t)) = p.graph.as_mut().unwrap().input[0]
        .r#type
        .as_mut()
        .and_then(|t| t.value.as_mut())
    {
        let d = t.shape.as_ref().unwrap().dim[1].clone();
        t.shape.as_mut().unwrap().dim.insert(1, d);
    }
    std::fs::write(dir.join("rank3.onnx"), p.encode_to_vec()).unwrap();
    let e = msg("model: \"rank3.onnx\", inputs: 2, outputs: 3");
    assert!(
        e.message
            .contains("rank3.onnx: model input `input` has rank 3 (shape [N, 2, 2])"),
        "{}",
        e.message
    );
    // Normalisation metadata that does not fit the model.
    let mut n = norm_2_3();
    n.out_std = vec![1.0];
    let mut p = mlp_model(&mlp_2_5_3(), None, &[]).unwrap();
    p.metadata_props = mlp_model(
        &mlp(&[2, 1], 1),
        Some(&Normalization {
            out_mean: vec![0.0],
            ..n
        }),
        &[],
    )
    .unwrap()
    .metadata_props;
    std::fs::write(dir.join("badnorm.onnx"), p.encode_to_vec()).unwrap();
    let e = msg("model: \"badnorm.onnx\", inputs: 2, outputs: 3");
    assert!(
        e.message
            .contains("metadata ctrlgraph.out_mean has 1 numbers, the model has 3 outputs"),
        "{}",
        e.message
    );
}

/// What one tick costs in allocations: measured and pinned, so a change is noticed (docs/neural.md quotes it).
#[test]
fn allocations_per_tick_are_counted() {
    let layers = mlp(&[8, 80, 50, 30, 4], 3);
    let dir = tmp_dir("alloc");
    std::fs::write(
        dir.join("a1.onnx"),
        mlp_to_onnx(&layers, None, &[]).unwrap(),
    )
    .unwrap();
    let mut blk = build("model: \"a1.onnx\", inputs: 8, outputs: 4", &dir).unwrap();
    let u = [0.1, -0.2, 0.3, 0.05, 0.0, 0.2, -0.1, 0.04];
    for _ in 0..3 {
        tick(&mut *blk, &u, 4);
    }
    // `tick` itself allocates its buffers: count the block's output() alone.
    let slots_in = [Slot { offset: 0, len: 8 }];
    let zeros = [0.0; 8];
    let inputs = Inputs::new(&u, &slots_in, &zeros);
    let mut buf = [0.0; 4];
    let slots_out = [Slot { offset: 0, len: 4 }];
    let t = Tick {
        index: 0,
        t: 0.0,
        dt: 0.01,
    };
    let ticks = 100;
    let n = count_allocs(|| {
        for _ in 0..ticks {
            let mut y = Outputs::new(&mut buf, &slots_out);
            blk.output(&t, &inputs, &mut y);
        }
    });
    let per_tick = n as f64 / ticks as f64;
    eprintln!("Onnx 8→80→50→30→4: {per_tick} allocations per tick");
    assert!(buf.iter().all(|v| v.is_finite()));
    // 13 with tract 0.23.10 (docs/neural.md); a rise means a regression in the block or in tract.
    assert!(per_tick <= 16.0, "{per_tick} allocations per tick");
}

/// Time per tick of the 8→80→50→30→4 network through the block (run in release:
/// `cargo test --release -p ctrlgraph-blocks --test neural time_per_tick -- --ignored --nocapture`).
#[test]
#[ignore]
fn time_per_tick() {
    let layers = mlp(&[8, 80, 50, 30, 4], 3);
    let dir = tmp_dir("time");
    std::fs::write(
        dir.join("a1.onnx"),
        mlp_to_onnx(&layers, None, &[]).unwrap(),
    )
    .unwrap();
    let mut blk = build("model: \"a1.onnx\", inputs: 8, outputs: 4", &dir).unwrap();
    let mut u = [0.1, -0.2, 0.3, 0.05, 0.0, 0.2, -0.1, 0.04];
    let slots_in = [Slot { offset: 0, len: 8 }];
    let zeros = [0.0; 8];
    let mut buf = [0.0; 4];
    let slots_out = [Slot { offset: 0, len: 4 }];
    let t = Tick {
        index: 0,
        t: 0.0,
        dt: 0.01,
    };
    let mut sum = 0.0;
    let mut run = |n: usize, u: &mut [f64; 8]| {
        for k in 0..n {
            u[0] = (k % 100) as f64 * 0.01;
            let inputs = Inputs::new(u, &slots_in, &zeros);
            let mut y = Outputs::new(&mut buf, &slots_out);
            blk.output(&t, &inputs, &mut y);
            sum += buf[0];
        }
    };
    run(1000, &mut u);
    let n = 10_000;
    let t0 = std::time::Instant::now();
    run(n, &mut u);
    let dt = t0.elapsed();
    eprintln!(
        "Onnx 8→80→50→30→4: {:.2} µs per tick over {n} ticks (checksum {sum})",
        dt.as_secs_f64() * 1e6 / n as f64
    );
}
