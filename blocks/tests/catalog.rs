//! Catalog and construction checks for the `quad` and `control` families: every kind builds from its example,
//! every parameter is documented, ports are fixed and tagged, and bad parameters come back as `ParamError`s.

mod fmus;

use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{BuildCtx, Inputs, Outputs, PortShape, Slot, Tick};

const KINDS: [(&str, &str); 11] = [
    ("CircleTrajectory", "quad"),
    ("Lissajous", "quad"),
    ("BebopPlant", "quad"),
    ("WindGusts", "quad"),
    ("ErrorState", "control"),
    ("InputMap", "control"),
    ("AppliedInput", "control"),
    ("FeedbackLinearization", "control"),
    ("Pid", "control"),
    ("RecursiveLqr", "control"),
    ("Rlqr", "control"),
];

#[test]
fn examples_build_with_fixed_tagged_ports() {
    let r = ctrlgraph_blocks::registry();
    for (name, family) in KINDS {
        let k = r
            .get(name)
            .unwrap_or_else(|| panic!("{name} not registered"));
        assert_eq!(k.family, family);
        assert!(!k.doc.is_empty());
        for p in (k.params)() {
            assert!(!p.doc.is_empty(), "{name}.{} undocumented", p.name);
            assert!(p.default.is_some(), "{name}.{} has no default", p.name);
        }
        let spec = k.example_spec().unwrap_or_else(|e| panic!("{name}: {e}"));
        for p in spec.inputs.iter().chain(&spec.outputs) {
            assert!(matches!(p.shape, PortShape::Fixed(_)), "{name}.{}", p.name);
            assert!(!p.doc.is_empty(), "{name}.{} undocumented", p.name);
            assert!(
                p.unit.is_some() || p.name == "k",
                "{name}.{} untagged",
                p.name
            );
        }
    }
}

fn build_err(kind: &str, params: &str) -> Vec<ctrlgraph_core::ParamError> {
    let r = ctrlgraph_blocks::registry();
    match r.get(kind).unwrap().build(
        &parse_param_text(params).unwrap(),
        &BuildCtx::for_tests(0.01),
    ) {
        Ok(_) => panic!("{kind}({params}) was accepted"),
        Err(e) => e,
    }
}

#[test]
fn bad_parameters_are_param_errors() {
    let e = build_err("RecursiveLqr", "q: [1, 1, 1, 1, 1, 1, 1]");
    assert_eq!(e[0].message, "`q` must have 8 entries, got 7");
    // A NaN weight or an infinite R would only show up as a non-finite gain at run time.
    let e = build_err("RecursiveLqr", "q: [1, 1, 1, 1, NaN, 1, 1, 1], r: [inf]");
    let params: Vec<_> = e.iter().map(|e| e.param.as_deref()).collect();
    assert_eq!(params, [Some("r"), Some("q")], "{e:?}");
    // A bare number for a list parameter is a list of one: broadcast where the block broadcasts (`r`), a length
    // error naming the need where it does not (`q`).
    let r = ctrlgraph_blocks::registry();
    let lqr = r.get("RecursiveLqr").unwrap();
    let ctx = BuildCtx::for_tests(0.01);
    assert!(lqr
        .build(&parse_param_text("r: 0.15").unwrap(), &ctx)
        .is_ok());
    let e = build_err("RecursiveLqr", "q: 1.0");
    assert_eq!(e[0].message, "`q` must have 8 entries, got 1");
    let e = build_err("Rlqr", "h: \"diag\", disc: \"tustin\", ef: [[1.0]]");
    assert_eq!(e.len(), 3, "{e:?}");
    let e = build_err("Rlqr", "limit: true, eg: [0.0]");
    assert_eq!(e[0].param.as_deref(), Some("eg"));
    let e = build_err("Pid", "mode: \"eq5\"");
    assert_eq!(e[0].hint.as_deref(), Some("use \"direct\" or \"eq4\""));
    let e = build_err(
        "BebopPlant",
        "gamma_true: [1.0, 2.0], substeps: 0, mass: -1.0",
    );
    assert_eq!(e.len(), 3, "{e:?}");
    let e = build_err(
        "WindGusts",
        "gusts: [(t0: 1.0, tau: 0.0, amp: 1.0, beta_deg: 0.0)]",
    );
    assert_eq!(e[0].param.as_deref(), Some("gusts"));
    let e = build_err("InputMap", "gamma: [0, 1, 1, 1, 1, 1, 1, 1]");
    assert_eq!(e[0].param.as_deref(), Some("gamma"));
    let e = build_err("CircleTrajectory", "hold_steps: 0");
    assert_eq!(e[0].param.as_deref(), Some("hold_steps"));
}

/// WindGusts block: output = S10 formula (σ_w = 0), and the same seed gives the same turbulence.
#[test]
fn wind_gusts_block() {
    let r = ctrlgraph_blocks::registry();
    let run = |params: &str, seed: u64| {
        let mut ctx = BuildCtx::for_tests(0.01);
        ctx.seed = seed;
        let mut b = r
            .get("WindGusts")
            .unwrap()
            .build(&parse_param_text(params).unwrap(), &ctx)
            .unwrap();
        let slots = [Slot { offset: 0, len: 4 }];
        let mut out = Vec::new();
        for i in 0..2000u64 {
            let mut buf = [0.0; 4];
            let tick = Tick {
                index: i,
                t: i as f64 * 0.01,
                dt: 0.01,
            };
            b.output(
                &tick,
                &Inputs::new(&[], &[]),
                &mut Outputs::new(&mut buf, &slots),
            );
            out.push(buf);
        }
        out
    };
    let g = run("sigma_w: 0.0", 0);
    let pi2 = 2.0 * std::f64::consts::PI;
    assert!((g[500][1] - 0.12).abs() < 1e-12 && g[500][0].abs() < 1e-12); // gust 1 peak at 5 s
    assert!((g[450][1] - 0.06 * (1.0 - (pi2 * 0.5 / 2.0).cos())).abs() < 1e-12);
    assert!((g[925][0] - 0.10).abs() < 1e-12); // gust 2 peak at 9.25 s, along +x
    assert_eq!(g[300], [0.0; 4]);
    assert_eq!(run("", 3), run("", 3));
    assert_ne!(run("", 3), run("", 4));
    let t = run("", 3);
    assert!(t.iter().all(|d| d[2] == 0.0 && d[3] == 0.0));
}

/// Twenty ticks of a block's outputs under constant inputs (each input element a different value), as bits.
/// Inferred inputs are given 8 elements, or 1 when the block refuses 8.
fn trace(mut b: Box<dyn ctrlgraph_core::Block>) -> Vec<u64> {
    use ctrlgraph_core::Shape;
    let given = |n: usize| {
        move |p: &ctrlgraph_core::PortSpec| match p.shape {
            PortShape::Fixed(s) => s,
            PortShape::Inferred => Shape::vector(n),
        }
    };
    let spec = b.spec();
    let wide: Vec<Shape> = spec.inputs.iter().map(given(8)).collect();
    if b.infer(&wide).is_err() {
        let narrow: Vec<Shape> = spec.inputs.iter().map(given(1)).collect();
        b.infer(&narrow).expect("scalar inputs accepted");
    }
    let fixed = given(1);
    let spec = b.spec();
    let slots = |ports: &[ctrlgraph_core::PortSpec]| {
        let mut at = 0;
        ports
            .iter()
            .map(|p| {
                let len = fixed(p).len();
                at += len;
                Slot {
                    offset: at - len,
                    len,
                }
            })
            .collect::<Vec<_>>()
    };
    let (ins, outs) = (slots(&spec.inputs), slots(&spec.outputs));
    let n_in: usize = ins.iter().map(|s| s.len).sum();
    let n_out: usize = outs.iter().map(|s| s.len).sum();
    let u: Vec<f64> = (0..n_in).map(|i| 0.1 * (i + 1) as f64).collect();
    let mut y = vec![0.0; n_out];
    let mut bits = Vec::new();
    for i in 0..20u64 {
        let tick = Tick {
            index: i,
            t: i as f64 * 0.01,
            dt: 0.01,
        };
        let inputs = Inputs::new(&u, &ins);
        b.output(&tick, &inputs, &mut Outputs::new(&mut y, &outs));
        b.update(&tick, &inputs);
        bits.extend(y.iter().map(|v| v.to_bits()));
    }
    bits
}

/// The catalog's defaults are rendered from the values themselves, so each one must read back as diagram RON: for
/// every kind, its example with every defaulted parameter written out as the catalog shows it is the same block
/// (same ports, bit-identical outputs over twenty ticks).
#[test]
fn rendered_defaults_read_back_as_the_same_block() {
    let r = ctrlgraph_blocks::registry();
    let mut checked = 0;
    for k in r.kinds() {
        let example = parse_param_text(k.example).unwrap_or_else(|e| panic!("{}: {e}", k.name));
        let mut explicit = example.clone();
        for p in (k.params)() {
            let Some(d) = &p.default else { continue };
            if explicit.entries.iter().any(|(n, _)| n == p.name) {
                continue;
            }
            let v = parse_param_text(&format!("{}: {d}", p.name))
                .unwrap_or_else(|e| panic!("{}.{} default `{d}` is not RON: {e}", k.name, p.name));
            explicit.entries.extend(v.entries);
            checked += 1;
        }
        let mut ctx = BuildCtx::for_tests(0.01);
        // Examples name files relative to the repository root (the Onnx example's model, the Fmu's FMU).
        ctx.dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        fmus::ensure(&ctx.dir);
        let a = k
            .build(&example, &ctx)
            .unwrap_or_else(|e| panic!("{}: {e:?}", k.name));
        let b = k
            .build(&explicit, &ctx)
            .unwrap_or_else(|e| panic!("{} with its defaults written out: {e:?}", k.name));
        assert_eq!(
            format!("{:?}", a.spec()),
            format!("{:?}", b.spec()),
            "{}",
            k.name
        );
        assert!(
            trace(a) == trace(b),
            "{}: outputs differ with the defaults written out",
            k.name
        );
    }
    assert!(checked > 75, "only {checked} defaults checked");
    // The γ default is the model constant itself, not a copy of its digits.
    let rlqr = (r.get("Rlqr").unwrap().params)();
    let gamma = rlqr.iter().find(|p| p.name == "gamma").unwrap();
    let expect: Vec<String> = ctrlgraph_blocks::quad::model::GAMMA
        .iter()
        .map(|g| format!("{g:?}"))
        .collect();
    assert_eq!(
        gamma.default.as_deref(),
        Some(format!("[{}]", expect.join(", ")).as_str())
    );
}
