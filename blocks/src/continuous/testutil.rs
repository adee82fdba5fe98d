//! Test helpers for the continuous blocks: building through this family's registry, and integrating a block's
//! own `derivatives` with a fine fixed-step RK4, independently of the diagram's solver.

use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{Block, BuildCtx, Inputs, Outputs, ParamError, Registry, Slot, Tick};

/// Builds `kind(params)` for a block period of `period` seconds.
pub fn build_at(kind: &str, params: &str, period: f64) -> Result<Box<dyn Block>, Vec<ParamError>> {
    let mut r = Registry::new();
    super::register(&mut r);
    let info = r
        .get(kind)
        .unwrap_or_else(|| panic!("kind `{kind}` is not registered"));
    let p = parse_param_text(params).unwrap_or_else(|e| panic!("bad RON in test: {e}"));
    info.build(&p, &BuildCtx::for_tests(period))
}

/// The errors of a build at period 0.01 s that must fail, as `param: message (hint)` lines.
pub fn build_err(kind: &str, params: &str) -> String {
    crate::generic::testutil::errors_of(kind, params, build_at(kind, params, 0.01))
}

/// Integrates a block with one input and one output (shapes already resolved, state as last written) from
/// t = 0 with classic RK4 of step `h`, the input `u(t)` evaluated at every stage. Returns the output at
/// t = 0, h, 2h, … `steps`·h, each evaluated from the state at that time.
pub fn simulate(
    b: &mut dyn Block,
    u: impl Fn(f64) -> Vec<f64>,
    out_len: usize,
    h: f64,
    steps: usize,
) -> Vec<Vec<f64>> {
    let n = b.cont_len();
    let in_len = u(0.0).len();
    let in_slots = [Slot {
        offset: 0,
        len: in_len,
    }];
    let out_slots = [Slot {
        offset: 0,
        len: out_len,
    }];
    let mut x = vec![0.0; n];
    b.read_cont(&mut x);
    let tick = |t: f64| Tick { index: 0, t, dt: h };
    let mut ys = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 * h;
        b.write_cont(&x);
        let ut = u(t);
        let mut y = vec![0.0; out_len];
        b.output(
            &tick(t),
            &Inputs::new(&ut, &in_slots),
            &mut Outputs::new(&mut y, &out_slots),
        );
        ys.push(y);
        if k == steps {
            break;
        }
        // One RK4 stage: the derivative at time ts from state xs.
        let mut stage = |ts: f64, xs: &[f64]| -> Vec<f64> {
            b.write_cont(xs);
            let ut = u(ts);
            let mut dx = vec![0.0; n];
            b.derivatives(&tick(ts), &Inputs::new(&ut, &in_slots), &mut dx);
            dx
        };
        let axpy =
            |a: f64, d: &[f64]| -> Vec<f64> { x.iter().zip(d).map(|(x, d)| x + a * d).collect() };
        let k1 = stage(t, &x);
        let k2 = stage(t + h / 2.0, &axpy(h / 2.0, &k1));
        let k3 = stage(t + h / 2.0, &axpy(h / 2.0, &k2));
        let k4 = stage(t + h, &axpy(h, &k3));
        for i in 0..n {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    b.write_cont(&x);
    ys
}
