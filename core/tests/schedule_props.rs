//! Property tests of the planner over random diagrams: the output phase computes every block after all of its
//! feedthrough predecessors; cycles through inputs without feedthrough are accepted; cycles of feedthrough inputs
//! are rejected as algebraic loops naming their path.

use ctrlgraph_core::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use ctrlgraph_core::{params, BuildCtx, Overrides, ParamError, Registry, Shape};
use proptest::prelude::*;
use std::path::Path;

params! {
    /// Test block parameters.
    pub struct TParams {
        /// Feedthrough flag per input.
        ft: Vec<bool>,
    }
}

/// y = 1 + max over feedthrough inputs (0 without any): with every buffer zero at tick 0, the output equals the
/// length of the longest feedthrough chain ending at the block, *if and only if* predecessors ran first.
#[derive(Clone)]
struct T {
    ft: Vec<bool>,
}

impl Block for T {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: self
                .ft
                .iter()
                .enumerate()
                .map(|(i, f)| {
                    let p = PortSpec::input(&format!("in{i}"), Shape::SCALAR);
                    if *f {
                        p
                    } else {
                        p.no_feedthrough()
                    }
                })
                .collect(),
            outputs: vec![PortSpec::output("y", Shape::SCALAR)],
        }
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        let mut m = 0.0f64;
        for (i, f) in self.ft.iter().enumerate() {
            if *f {
                m = m.max(u.scalar(i));
            }
        }
        y.set_scalar(0, 1.0 + m);
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register::<TParams, T, _>(
        "T",
        "test",
        "test block",
        "ft: [true]",
        |p, _: &BuildCtx| Ok::<_, Vec<ParamError>>(T { ft: p.ft }),
    );
    r
}

/// A random diagram: block `i` has inputs wired from random blocks; inputs from earlier blocks may feed through,
/// inputs from the same or later blocks (back edges) never do, so the feedthrough graph is acyclic by construction.
fn diagram() -> impl Strategy<Value = Vec<Vec<(usize, bool)>>> {
    (1usize..25).prop_flat_map(|n| {
        proptest::collection::vec(proptest::collection::vec((0..n, any::<bool>()), 0..4), n)
            .prop_map(move |blocks| {
                blocks
                    .into_iter()
                    .enumerate()
                    .map(|(i, ins)| {
                        ins.into_iter()
                            .map(|(src, ft)| (src, ft && src < i))
                            .collect()
                    })
                    .collect()
            })
    })
}

fn text(blocks: &[Vec<(usize, bool)>]) -> String {
    let mut s = String::from("Diagram(name: \"rand\", period: 0.01, blocks: {\n");
    for (i, ins) in blocks.iter().enumerate() {
        let ft: Vec<&str> = ins
            .iter()
            .map(|(_, f)| if *f { "true" } else { "false" })
            .collect();
        s.push_str(&format!("  \"b{i}\": T(ft: [{}]),\n", ft.join(", ")));
    }
    s.push_str("}, wires: [\n");
    for (i, ins) in blocks.iter().enumerate() {
        for (k, (src, _)) in ins.iter().enumerate() {
            s.push_str(&format!("  (\"b{src}.y\", \"b{i}.in{k}\"),\n"));
        }
    }
    s.push_str("])\n");
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn outputs_follow_feedthrough_predecessors(blocks in diagram()) {
        let reg = registry();
        let plan = ctrlgraph_core::load_plan_str(Path::new("rand.ron"), &text(&blocks), &reg, &Overrides::default(), 0);
        let mut plan = match plan {
            Ok(p) => p,
            Err(d) => panic!("a diagram without feedthrough cycles must plan: {d}"),
        };
        // Position in the schedule respects every feedthrough edge.
        let pos: Vec<usize> = {
            let mut p = vec![0; blocks.len()];
            for (k, &b) in plan.order().iter().enumerate() {
                p[b] = k;
            }
            p
        };
        for (i, ins) in blocks.iter().enumerate() {
            for (src, ft) in ins {
                if *ft {
                    prop_assert!(pos[*src] < pos[i], "b{src} must run before b{i}");
                }
            }
        }
        // And the values computed at tick 0 equal the longest feedthrough chain, computed independently.
        prop_assert_eq!(plan.check_layout(), Ok(()));
        plan.output_phase();
        let mut depth = vec![0.0f64; blocks.len()];
        for i in 0..blocks.len() {
            let m = blocks[i].iter().filter(|(_, f)| *f).map(|(s, _)| depth[*s]).fold(0.0, f64::max);
            depth[i] = 1.0 + m;
        }
        for (i, d) in depth.iter().enumerate() {
            prop_assert_eq!(plan.signal(&format!("b{i}.y")).unwrap()[0], *d);
        }
    }

    #[test]
    fn feedthrough_cycles_are_algebraic_loops(blocks in diagram(), from in 0usize..25, to in 0usize..25) {
        // Add a feedthrough back edge b_hi → b_lo when a feedthrough path b_lo ⇝ b_hi exists (or a self loop).
        let n = blocks.len();
        let (lo, hi) = (from % n, to % n);
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        let mut reach = vec![false; n];
        reach[lo] = true;
        for i in lo..n {
            if blocks[i].iter().any(|(s, f)| *f && reach[*s]) {
                reach[i] = true;
            }
        }
        prop_assume!(reach[hi]);
        let mut blocks = blocks;
        blocks[lo].push((hi, true));
        let reg = registry();
        let err = ctrlgraph_core::load_plan_str(Path::new("rand.ron"), &text(&blocks), &reg, &Overrides::default(), 0)
            .err()
            .expect("a feedthrough cycle must be rejected");
        let d = err.0.iter().find(|d| d.code == "algebraic-loop").expect("algebraic-loop diagnostic");
        prop_assert!(d.hint.as_ref().unwrap().contains("UnitDelay"));
        // The named path is a real cycle of this diagram: wire after wire, each into a feedthrough input, each
        // leaving the block the previous one entered, the last entering the block the first leaves.
        let path = loop_wires(&d.message).map_err(|e| TestCaseError::fail(format!("{e}: {}", d.message)))?;
        prop_assert!(!path.is_empty());
        for (k, &(src, dst, port)) in path.iter().enumerate() {
            prop_assert_eq!(
                blocks.get(dst).and_then(|b| b.get(port)).copied(),
                Some((src, true)),
                "b{}.y → b{}.in{} is not a feedthrough wire of the diagram: {}", src, dst, port, &d.message
            );
            let next = path[(k + 1) % path.len()].0;
            prop_assert_eq!(dst, next, "the path does not continue from b{}: {}", dst, &d.message);
        }
    }
}

/// The wires of an `algebraic loop: b1.y → b2.in0 → b2.y → b1.in1` message as `(source block, destination block,
/// destination input)`.
fn loop_wires(message: &str) -> Result<Vec<(usize, usize, usize)>, String> {
    let text = message
        .strip_prefix("algebraic loop: ")
        .ok_or("no `algebraic loop: ` prefix")?;
    let ends: Vec<&str> = text.split(" → ").collect();
    if ends.len() % 2 != 0 {
        return Err(format!(
            "{} endpoints, not source/destination pairs",
            ends.len()
        ));
    }
    let block = |e: &str, port: &str| -> Result<(usize, String), String> {
        let (b, p) = e
            .split_once('.')
            .ok_or(format!("`{e}` is not block.port"))?;
        let n = b
            .strip_prefix('b')
            .and_then(|n| n.parse().ok())
            .ok_or(format!("`{b}` is not a block of the diagram"))?;
        if !p.starts_with(port) {
            return Err(format!("`{e}`: expected a `{port}…` port"));
        }
        Ok((n, p[port.len()..].to_string()))
    };
    ends.chunks(2)
        .map(|w| {
            let (src, out) = block(w[0], "y")?;
            let (dst, input) = block(w[1], "in")?;
            if !out.is_empty() {
                return Err(format!("`{}` is not an output", w[0]));
            }
            let input = input
                .parse()
                .map_err(|_| format!("`{}`: bad input index", w[1]))?;
            Ok((src, dst, input))
        })
        .collect()
}

/// A 100 000-block chain, declared against the signal flow, plans without deep recursion (test threads have small
/// stacks) and in linear time; the timing itself is measured by the `executor` criterion bench.
#[test]
fn hundred_thousand_block_chain_plans() {
    let n = 100_000;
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
    let reg = registry();
    let t0 = std::time::Instant::now();
    let mut plan =
        ctrlgraph_core::load_plan_str(Path::new("chain.ron"), &s, &reg, &Overrides::default(), 0)
            .unwrap_or_else(|d| panic!("{d}"));
    eprintln!(
        "validate + plan of {n} blocks: {:.3} s",
        t0.elapsed().as_secs_f64()
    );
    plan.output_phase();
    assert_eq!(plan.signal(&format!("b{}.y", n - 1)).unwrap()[0], n as f64);
}
