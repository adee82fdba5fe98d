//! Time to validate and plan a long chain, split into flattening and planning:
//! `cargo run --release -p ctrlgraph-core --example plan-timing [N]` (default N = 100 000; the median of 5 runs).
//!
//! The chain is the one of `hundred_thousand_block_chain_plans` (core/tests/schedule_props.rs): declared against
//! the signal flow, every input feeding through.

use ctrlgraph_core::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use ctrlgraph_core::{flatten, params, plan, BuildCtx, Overrides, ParamError, Registry, Shape};
use std::path::Path;
use std::time::Instant;

params! {
    /// Parameters of the chain's block.
    pub struct TParams {
        /// Feedthrough flag per input.
        ft: Vec<bool>,
    }
}

/// y = 1 + the largest feedthrough input.
#[derive(Clone)]
struct T {
    ft: Vec<bool>,
}

impl Block for T {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: (0..self.ft.len())
                .map(|i| PortSpec::input(&format!("in{i}"), Shape::SCALAR))
                .collect(),
            outputs: vec![PortSpec::output("y", Shape::SCALAR)],
        }
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        let m = (0..self.ft.len()).map(|i| u.scalar(i)).fold(0.0, f64::max);
        y.set_scalar(0, 1.0 + m);
    }
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(100_000, |a| a.parse().expect("N"));
    let mut s = String::from("Diagram(name: \"chain\", period: 0.01, blocks: {\n");
    for i in (0..n).rev() {
        s.push_str(&format!(
            "\"b{i}\": T(ft: [{}]),\n",
            if i == 0 { "" } else { "true" }
        ));
    }
    s.push_str("}, wires: [\n");
    for i in 1..n {
        s.push_str(&format!("(\"b{}.y\", \"b{i}.in0\"),\n", i - 1));
    }
    s.push_str("])\n");
    let mut reg = Registry::new();
    reg.register::<TParams, T, _>(
        "T",
        "test",
        "test block",
        "ft: [true]",
        |p, _: &BuildCtx| Ok::<_, Vec<ParamError>>(T { ft: p.ft }),
    );
    let mut runs = vec![];
    for _ in 0..5 {
        let t0 = Instant::now();
        let flat = flatten::load_str(Path::new("chain.ron"), &s, &Overrides::default())
            .unwrap_or_else(|d| panic!("{d:?}"));
        let t1 = Instant::now();
        let p = plan::build(&flat, &reg, 0).unwrap_or_else(|d| panic!("{d:?}"));
        let t2 = Instant::now();
        drop(p);
        drop(flat);
        let t3 = Instant::now();
        runs.push([t1 - t0, t2 - t1, t3 - t2, t2 - t0].map(|d| d.as_secs_f64()));
    }
    runs.sort_by(|a, b| a[3].total_cmp(&b[3]));
    let [f, p, d, total] = runs[runs.len() / 2];
    println!(
        "{n} blocks: validate + plan {total:.3} s (flatten {f:.3} s, plan {p:.3} s; dropping both {d:.3} s), median of 5"
    );
}
