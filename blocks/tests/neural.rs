//! The neural family: MLPs written by `neural::export` are read back by tract and compute what a plain-Rust MLP
//! computes; normalisation round-trips through the metadata; the `Onnx` block runs in a diagram, with f32 and f64
//! models; bad models give ParamErrors naming the file; and what a tick allocates is counted.

// A counting global allocator is unsafe to implement.
#![allow(unsafe_code)]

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

// SAFETY: every call is forwarded unchanged to the system allocator, which upholds GlobalAlloc's contract.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if armed() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout and pointer are passed through as GlobalAlloc received them.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: the caller's layout and pointer are passed through as GlobalAlloc received them.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if armed() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout and pointer are passed through as GlobalAlloc received them.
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
    let inputs = Inputs::new(u, &slots_in);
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
    // Expected values from the fixture's weights and normalisation by the plain-loop MLP (the file is checked
    // against those weights by `committed_fixtures_are_current`), not from the runner the block uses: the input is
    // normalised, rounded to f32 like the model's input, and the output de-normalised.
    let (layers, n) = (mlp_2_5_3(), norm_2_3());
    let x = [0.3, 0.7];
    let xn: Vec<f64> = (0..2)
        .map(|i| f64::from(((x[i] - f64::from(n.in_mean[i])) / f64::from(n.in_std[i])) as f32))
        .collect();
    let net = reference(&layers, &xn);
    let raw = reference(&layers, &x.map(|v| f64::from(v as f32)));
    let (got, got_raw) = (plan.signal("net.y").unwrap(), plan.signal("raw.y").unwrap());
    for o in 0..3 {
        let want = net[o] * f64::from(n.out_std[o]) + f64::from(n.out_mean[o]);
        assert!(
            (got[o] - want).abs() < 1e-5 * want.abs().max(1.0),
            "net.y {got:?}: output {o} should be {want}"
        );
        assert!(
            (got_raw[o] - raw[o]).abs() < 1e-6 * raw[o].abs().max(1.0),
            "raw.y {got_raw:?}: output {o} should be {}",
            raw[o]
        );
    }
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

/// What one tick costs in allocations: none on the dense path (the default for this model); tract's count is
/// pinned so a change is noticed (docs/neural.md quotes it).
#[test]
fn allocations_per_tick_are_counted() {
    let layers = mlp(&[8, 80, 50, 30, 4], 3);
    let dir = tmp_dir("alloc");
    std::fs::write(
        dir.join("a1.onnx"),
        mlp_to_onnx(&layers, None, &[]).unwrap(),
    )
    .unwrap();
    let mut per_engine = Vec::new();
    for engine in ["auto", "tract"] {
        let mut blk = build(
            &format!("model: \"a1.onnx\", inputs: 8, outputs: 4, engine: \"{engine}\""),
            &dir,
        )
        .unwrap();
        let u = [0.1, -0.2, 0.3, 0.05, 0.0, 0.2, -0.1, 0.04];
        for _ in 0..3 {
            tick(&mut *blk, &u, 4);
        }
        // `tick` itself allocates its buffers: count the block's output() alone.
        let slots_in = [Slot { offset: 0, len: 8 }];
        let inputs = Inputs::new(&u, &slots_in);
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
        assert!(buf.iter().all(|v| v.is_finite()));
        let per_tick = n as f64 / ticks as f64;
        eprintln!("Onnx 8→80→50→30→4, engine {engine}: {per_tick} allocations per tick");
        per_engine.push(per_tick);
    }
    assert_eq!(per_engine[0], 0.0, "the dense path must not allocate");
    // 13 with tract 0.23.10 (docs/neural.md); a rise means a regression in the block or in tract.
    assert!(
        per_engine[1] <= 16.0,
        "{} allocations per tick through tract",
        per_engine[1]
    );
}

/// Every `.onnx` under `dir`, recursively, sorted.
fn onnx_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            onnx_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "onnx") {
            out.push(p);
        }
    }
}

/// The dense fast path computes what tract computes on every shipped model, to 1e-6 on the block's output (what a
/// diagram sees: metres and m/s for Arch 1, newtons for Arch 2), normalised as the block does by default and raw;
/// and on the fixture models, whose made-up weights and normalisations are far from unit scale, to 2e-6 relative
/// on the network's own output (17 f32 spacings). 2000 seeded inputs per model, spread over ±3 standard deviations of the training inputs
/// where the model stores them. tract computes in f32 (spacing 9.5e-7 at 8.0), the dense path in f64: the
/// difference is tract's rounding.
#[test]
fn dense_path_equals_tract_on_every_shipped_model() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut shipped = Vec::new();
    onnx_files(&root.join("graphs/models"), &mut shipped);
    assert!(
        shipped.len() >= 5,
        "expected the shipped models, found {shipped:?}"
    );
    let mut all = shipped.clone();
    onnx_files(&fixtures(), &mut all);
    let mut seed = 0x5eed_u64;
    let mut dense_count = 0;
    for path in &all {
        let model = OnnxModel::load(path).unwrap();
        let n_in = model.inputs().unwrap();
        let mut r = model.runner(n_in).unwrap();
        let is_shipped = shipped.contains(path);
        if is_shipped {
            assert_eq!(
                r.engine(),
                "dense",
                "{} should take the dense path",
                path.display()
            );
        }
        if r.engine() != "dense" {
            continue;
        }
        dense_count += 1;
        let n_out = r.outputs();
        let (mean, std) = match r.norm() {
            Some(n) => (n.in_mean.clone(), n.in_std.clone()),
            None => (vec![0.0; n_in], vec![1.0; n_in]),
        };
        let (mut abs_out, mut rel_net): (f64, f64) = (0.0, 0.0);
        for _ in 0..2000 {
            let u: Vec<f64> = (0..n_in)
                .map(|i| mean[i] + 3.0 * std[i] * f64::from(lcg(&mut seed)))
                .collect();
            for normalize in [false, true] {
                let (mut a, mut b) = (vec![0.0; n_out], vec![0.0; n_out]);
                r.run(&u, &mut a, normalize).unwrap();
                r.run_tract(&u, &mut b, normalize).unwrap();
                for (j, (x, y)) in a.iter().zip(&b).enumerate() {
                    abs_out = abs_out.max((x - y).abs());
                    // The network's own output: undo the (shared, exact-in-f64) denormalisation.
                    let (xn, yn) = match (normalize, r.norm()) {
                        (true, Some(n)) => (
                            (x - n.out_mean[j]) / n.out_std[j],
                            (y - n.out_mean[j]) / n.out_std[j],
                        ),
                        _ => (*x, *y),
                    };
                    rel_net = rel_net.max((xn - yn).abs() / yn.abs().max(1.0));
                }
            }
        }
        eprintln!(
            "{}: dense vs tract: block output max |Δ| = {abs_out:.2e}; network output max |Δ|/max(1, |y|) = {rel_net:.2e}",
            path.display()
        );
        if is_shipped {
            assert!(
                abs_out <= 1e-6,
                "{}: dense and tract outputs differ by {abs_out:e}",
                path.display()
            );
        } else {
            assert!(
                rel_net <= 2e-6,
                "{}: dense and tract differ by {rel_net:e} (relative)",
                path.display()
            );
        }
    }
    assert!(
        dense_count > shipped.len(),
        "the fixtures too should exercise the dense path"
    );
}

/// A model that is not a plain dense chain (here a Sigmoid between the layers) stays on tract, and tract computes it.
#[test]
fn other_models_stay_on_tract() {
    let mut layers = mlp_2_5_3();
    layers[0].relu = false;
    let mut proto = mlp_model(&layers, None, &[]).unwrap();
    let g = proto.graph.as_mut().unwrap();
    // Put a Sigmoid after the first Gemm.
    let first_out = g.node[0].output[0].clone();
    g.node[0].output[0] = "pre_sigmoid".into();
    g.node.insert(
        1,
        pb::NodeProto {
            input: vec!["pre_sigmoid".into()],
            output: vec![first_out],
            op_type: "Sigmoid".into(),
            name: "sigmoid".into(),
            ..Default::default()
        },
    );
    let dir = tmp_dir("sigmoid");
    let f = dir.join("sigmoid.onnx");
    std::fs::write(&f, proto.encode_to_vec()).unwrap();
    let mut r = OnnxModel::load(&f).unwrap().runner(2).unwrap();
    assert_eq!(r.engine(), "tract");
    let x = [0.4, -1.3];
    let mut y = [0.0; 3];
    r.run(&x, &mut y, false).unwrap();
    // Independent: the same layers in plain f64, with the sigmoid.
    let l0 = &layers[0];
    let h: Vec<f64> = (0..l0.outputs)
        .map(|o| {
            let z = f64::from(l0.bias[o])
                + (0..l0.inputs)
                    .map(|i| f64::from(l0.weights[o * l0.inputs + i]) * x[i])
                    .sum::<f64>();
            1.0 / (1.0 + (-z).exp())
        })
        .collect();
    let want = reference(&layers[1..], &h);
    for (a, b) in y.iter().zip(&want) {
        assert!((a - b).abs() < 1e-5, "{y:?} vs {want:?}");
    }
}

/// A model written by the Python `onnx` package (tests/fixtures/models/python/make_fixture.py: MatMul + Add + Relu,
/// then Gemm with transB), against the outputs numpy computed when it wrote the file, through the `Onnx` block in
/// both engines.
#[test]
fn python_onnx_fixture_matches_its_expected_outputs() {
    let dir = fixtures().join("python");
    let csv = |name: &str| -> Vec<Vec<f64>> {
        std::fs::read_to_string(dir.join(name))
            .unwrap()
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|v| v.trim().parse().unwrap()).collect())
            .collect()
    };
    let (inputs, expected) = (csv("mlp_3_6_2.inputs.csv"), csv("mlp_3_6_2.expected.csv"));
    assert_eq!(inputs.len(), 6);
    assert_eq!(expected.len(), 6);
    let model = OnnxModel::load(&dir.join("mlp_3_6_2.onnx")).unwrap();
    assert_eq!(model.ops, ["MatMul", "Add", "Relu", "Gemm"]);
    assert!(
        model.producer.starts_with("onnx-python"),
        "{}",
        model.producer
    );
    for engine in ["auto", "tract"] {
        let mut blk = build(
            &format!("model: \"mlp_3_6_2.onnx\", inputs: 3, outputs: 2, engine: \"{engine}\""),
            &dir,
        )
        .unwrap();
        for (u, want) in inputs.iter().zip(&expected) {
            let y = tick(&mut *blk, u, 2);
            for (a, b) in y.iter().zip(want) {
                assert!(
                    (a - b).abs() <= 1e-5,
                    "engine {engine}, input {u:?}: {y:?} vs {want:?}"
                );
            }
        }
    }
    assert_eq!(model.runner(3).unwrap().dense_widths(), Some(vec![3, 6, 2]));
}
