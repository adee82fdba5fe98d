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
//!   The set-up also prints one plan each for N = 1 000 … 16 000 (`executor/plan-scaling/N`), which shows
//!   whether planning is linear. A size whose single plan takes longer than 3 s is reported, not repeated.
//!
//! Run it with `cargo bench -p ctrlgraph --bench executor` (see `docs/performance.md`).

use criterion::{
    black_box, criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use ctrlgraph_core::{load_plan_str, Overrides, Plan, Registry};
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

/// RON text of a chain of `n` unit gains fed by a constant, declared in chain order (or in reverse order).
fn chain_text_ordered(n: usize, reversed: bool) -> String {
    let mut s = String::with_capacity(64 * n + 256);
    s.push_str("Diagram(\n    name: \"gain_chain\",\n    period: 0.01,\n    blocks: {\n");
    s.push_str("        \"c\": Constant(value: 1.0),\n");
    for k in 0..n {
        let i = if reversed { n - 1 - k } else { k };
        let _ = writeln!(s, "        \"g{i}\": Gain(k: 1.0),");
    }
    s.push_str("    },\n    wires: [\n        (\"c.y\", \"g0.u\"),\n");
    for i in 1..n {
        let _ = writeln!(s, "        (\"g{}.y\", \"g{i}.u\"),", i - 1);
    }
    s.push_str("    ],\n)\n");
    s
}

/// RON text of a chain of `n` unit gains fed by a constant, declared in chain order.
fn chain_text(n: usize) -> String {
    chain_text_ordered(n, false)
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

/// Planning slower than this (once) is reported and not repeated by criterion, so that `cargo bench` stays quick
/// while planning is far off its 1 s target.
const PLAN_REPEAT_LIMIT: Duration = Duration::from_secs(3);

/// One diagram of the benchmark: its text, its plan and how long planning it once took.
struct Chain {
    n: usize,
    text: String,
    plan: Plan,
    planned: Duration,
}

fn chain(n: usize, reg: &Registry) -> Chain {
    let text = chain_text(n);
    let t0 = Instant::now();
    let plan = plan_big_stack(&text, reg);
    let planned = t0.elapsed();
    assert_eq!(plan.len(), n + 1);
    Chain {
        n,
        text,
        plan,
        planned,
    }
}

fn bench_step(c: &mut Criterion, chains: &mut [Chain]) {
    let mut g = c.benchmark_group("executor/step");
    for ch in chains.iter_mut() {
        let n = ch.n;
        let plan = &mut ch.plan;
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
        println!("executor/step/{n}: {ns:.2} ns per block-step ({steps} steps)");
        g.throughput(Throughput::Elements(n as u64));
        g.sample_size(if n >= 100_000 { 20 } else { 100 });
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                plan.step();
                black_box(plan.buffer().last().copied())
            })
        });
    }
    g.finish();
}

fn bench_plan(c: &mut Criterion, chains: &[Chain], reg: &Registry) {
    let mut g = c.benchmark_group("executor/plan");
    for ch in chains.iter().filter(|ch| ch.n >= 1_000) {
        let n = ch.n;
        let once = ch.planned;
        println!(
            "executor/plan/{n}: validate+plan once in {:.1} ms ({:.0} ns per block; text {} KiB)",
            once.as_secs_f64() * 1e3,
            once.as_nanos() as f64 / n as f64,
            ch.text.len() / 1024
        );
        if once > PLAN_REPEAT_LIMIT {
            println!(
                "executor/plan/{n}: NOT REPEATED: one plan took {:.1} s (target < 1 s, limit for repeating {} s)",
                once.as_secs_f64(),
                PLAN_REPEAT_LIMIT.as_secs()
            );
            continue;
        }
        g.throughput(Throughput::Elements(n as u64));
        if n >= 100_000 {
            // Ten plans of a 100 000-block diagram, one per sample.
            g.sample_size(10);
            g.sampling_mode(SamplingMode::Flat);
            g.measurement_time(Duration::from_secs(3).max(once * 12));
        } else {
            g.sample_size(30);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &ch.text, |b, text| {
            b.iter(|| black_box(plan_big_stack(text, reg)).len())
        });
    }
    g.finish();
}

/// How planning time grows with N (one plan each): linear means constant ns per block. The chain declared in
/// reverse order checks that planning does not depend on the order blocks are written in.
fn plan_scaling(reg: &Registry) {
    for n in [1_000usize, 2_000, 4_000, 8_000, 16_000] {
        let ch = chain(n, reg);
        print!(
            "executor/plan-scaling/{n}: {:.1} ms once ({:.0} ns per block)",
            ch.planned.as_secs_f64() * 1e3,
            ch.planned.as_nanos() as f64 / n as f64
        );
        // Kept small: a planner that resolves one block per pass is quadratic here.
        if n <= 4_000 {
            let rev = chain_text_ordered(n, true);
            let t0 = Instant::now();
            let p = plan_big_stack(&rev, reg);
            let t_rev = t0.elapsed();
            assert_eq!(p.len(), n + 1);
            print!("; declared in reverse: {:.1} ms", t_rev.as_secs_f64() * 1e3);
        }
        println!();
    }
}

fn benches(c: &mut Criterion) {
    let reg = ctrlgraph_blocks::registry();
    plan_scaling(&reg);
    // Each diagram is planned once and shared by both groups (the 100 000-block plan is the slow part).
    let mut chains: Vec<Chain> = [10usize, 1_000, 100_000]
        .into_iter()
        .map(|n| chain(n, &reg))
        .collect();
    bench_step(c, &mut chains);
    bench_plan(c, &chains, &reg);
}

criterion_group!(executor, benches);
criterion_main!(executor);
