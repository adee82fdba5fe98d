//! Executor benchmark: what the framework itself costs, independent of any control law.
//!
//! The diagram is a chain `Constant → Gain(k: 1.0) → Gain → … → Gain` of N gain blocks, generated as RON text in
//! memory. Two things are measured:
//!
//! * `executor/step/N` — one `Plan::step()` (output phase then update phase over all N + 1 blocks), for
//!   N = 10, 1 000 and 100 000. Criterion reports throughput in blocks per second (`Throughput::Elements(N)`);
//!   the set-up also prints ns per block-step measured over a fixed number of steps. The target is a cost
//!   linear in N.
//! * `executor/plan/N` — text → `Plan` (parse, flatten, validate, schedule, lay out the buffer) through
//!   `ctrlgraph_core::load_plan_str`, for N = 1 000 and 100 000. The target is under 1 s for 100 000 blocks.
//!
//! Run it with `cargo bench -p ctrlgraph --bench executor` (see `docs/performance.md`).

use criterion::{
    black_box, criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use ctrlgraph_core::{load_plan_str, Overrides, Plan, Registry};
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

/// RON text of a chain of `n` unit gains fed by a constant.
fn chain_text(n: usize) -> String {
    let mut s = String::with_capacity(64 * n + 256);
    s.push_str("Diagram(\n    name: \"gain_chain\",\n    period: 0.01,\n    blocks: {\n");
    s.push_str("        \"c\": Constant(value: 1.0),\n");
    for i in 0..n {
        let _ = writeln!(s, "        \"g{i}\": Gain(k: 1.0),");
    }
    s.push_str("    },\n    wires: [\n        (\"c.y\", \"g0.u\"),\n");
    for i in 1..n {
        let _ = writeln!(s, "        (\"g{}.y\", \"g{i}.u\"),", i - 1);
    }
    s.push_str("    ],\n)\n");
    s
}

/// Text → checked plan (the registry is built once, outside the timed part).
fn plan_of(text: &str, reg: &Registry) -> Plan {
    match load_plan_str(
        Path::new("gain_chain.ron"),
        text,
        reg,
        &Overrides::default(),
        0,
    ) {
        Ok(p) => p,
        Err(d) => panic!("gain chain does not plan:\n{}", d.render(false)),
    }
}

/// Stack of the thread that plans. Planning a 100 000-block chain recurses once per block in
/// `petgraph::algo::tarjan_scc` (the algebraic-loop check in `core/src/plan.rs`, `build`, step 6) and overflows
/// the 8 MiB main-thread stack; see `docs/performance.md`. Until that is iterative, plan on a big stack.
const PLAN_STACK: usize = 1 << 30;

/// [`plan_of`] on a thread with a [`PLAN_STACK`]-byte stack (spawning it costs microseconds, planning milliseconds).
fn plan_big_stack(text: &str, reg: &Registry) -> Plan {
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .stack_size(PLAN_STACK)
            .spawn_scoped(s, || plan_of(text, reg))
            .expect("spawn planning thread")
            .join()
            .expect("planning thread panicked")
    })
}

fn bench_step(c: &mut Criterion) {
    let reg = ctrlgraph_blocks::registry();
    let mut g = c.benchmark_group("executor/step");
    for n in [10usize, 1_000, 100_000] {
        let text = chain_text(n);
        let t0 = Instant::now();
        let mut plan = plan_big_stack(&text, &reg);
        let planned = t0.elapsed();
        assert_eq!(plan.len(), n + 1);
        // The chain really propagates: after one step the last gain outputs the constant.
        plan.step();
        let last = plan.signal(&format!("g{}.y", n - 1)).unwrap()[0];
        assert_eq!(last, 1.0);
        // ns per block-step over a fixed amount of work (~2·10⁷ block-steps), printed next to criterion's numbers.
        let steps = (20_000_000 / n).max(10);
        let t = Instant::now();
        for _ in 0..steps {
            plan.step();
        }
        let ns = t.elapsed().as_nanos() as f64 / (steps * n) as f64;
        println!(
            "executor/step/{n}: {ns:.2} ns per block-step ({steps} steps; planned in {:.1} ms)",
            planned.as_secs_f64() * 1e3
        );
        g.throughput(Throughput::Elements(n as u64));
        if n >= 100_000 {
            g.sample_size(20);
        } else {
            g.sample_size(100);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                plan.step();
                black_box(plan.buffer().last().copied())
            })
        });
    }
    g.finish();
}

fn bench_plan(c: &mut Criterion) {
    let reg = ctrlgraph_blocks::registry();
    let mut g = c.benchmark_group("executor/plan");
    for n in [1_000usize, 100_000] {
        let text = chain_text(n);
        let t0 = Instant::now();
        let p = plan_big_stack(&text, &reg);
        let once = t0.elapsed();
        println!(
            "executor/plan/{n}: validate+plan once in {:.1} ms ({:.0} ns per block; text {} KiB)",
            once.as_secs_f64() * 1e3,
            once.as_nanos() as f64 / n as f64,
            text.len() / 1024
        );
        drop(p);
        g.throughput(Throughput::Elements(n as u64));
        if n >= 100_000 {
            // Ten plans of a 100 000-block diagram, one per sample.
            g.sample_size(10);
            g.sampling_mode(SamplingMode::Flat);
            g.measurement_time(Duration::from_secs(3).max(once * 12));
        } else {
            g.sample_size(30);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &text, |b, text| {
            b.iter(|| black_box(plan_big_stack(text, &reg)).len())
        });
    }
    g.finish();
}

criterion_group!(benches, bench_step, bench_plan);
criterion_main!(benches);
