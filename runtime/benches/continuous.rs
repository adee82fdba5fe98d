//! Cost of a tick with a continuous plant: the peer-benchmark LQR loop with its S1 plant as a continuous
//! `StateSpace` (graphs/bench/lqr_cont.ron: RK4 in 10 sub-steps of 1 ms per tick; lqr_cont_dopri.ron: Dopri5 at
//! rtol 1e-8), against the same loop with the Euler-discretised plant (lqr_euler.ron), over one 60 s episode
//! (6000 ticks at 100 Hz). The set-up prints the solver's steps and derivative evaluations per tick.
//!
//! `cargo bench -p ctrlgraph --bench continuous` (numbers in docs/performance.md, "Continuous plant").

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use std::path::Path;

const TICKS: u64 = 6000;

fn continuous(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut g = c.benchmark_group("continuous");
    g.throughput(Throughput::Elements(TICKS));
    g.sample_size(20);
    for (name, file) in [
        ("euler-discrete", "graphs/bench/lqr_euler.ron"),
        ("rk4-1ms", "graphs/bench/lqr_cont.ron"),
        ("dopri5-1e-8", "graphs/bench/lqr_cont_dopri.ron"),
    ] {
        let plan = ctrlgraph::load::load(&root.join(file), &[], 0)
            .unwrap_or_else(|e| panic!("{file}: {e}"))
            .plan;
        // One episode up front: the solver's work per tick, and a check that the loop runs.
        let mut p = plan.clone();
        for _ in 0..TICKS {
            p.output_phase();
            p.update_phase();
        }
        p.check_finite().expect("finite");
        if let Some(s) = p.solver_stats() {
            println!(
                "continuous/{name}: {:.2} steps, {:.2} derivative evaluations, {:.3} rejected per tick",
                s.steps as f64 / TICKS as f64,
                s.evals as f64 / TICKS as f64,
                s.rejected as f64 / TICKS as f64
            );
        }
        g.bench_function(name, |b| {
            b.iter_batched(
                || plan.clone(),
                |mut p| {
                    for _ in 0..TICKS {
                        p.output_phase();
                        p.update_phase();
                    }
                    black_box(p.time())
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, continuous);
criterion_main!(benches);
