//! Per-tick cost of every shipped flight diagram (the 16 configurations of `graphs/experiments/paper.ron`: four
//! controllers standalone, Architecture 1, Architecture 2 with the trained DNN, and Architecture 1+2), flown against
//! the simulated Bebop (`gusts_turbulence`, seed 0, recording off, world included), and Monte Carlo throughput of the
//! `--quick` campaign (32 runs) on 1 and 2 worker threads (target: ≥ 1.8× on 2 threads).
//!
//! `cargo bench -p ctrlgraph --bench diagrams` (numbers in docs/performance.md).

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use ctrlgraph::campaign::experiment::{self, Campaign};
use ctrlgraph::world::{Adapter, SimBebop};
use std::path::Path;

const TICKS: u64 = 2513;

fn per_diagram(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exp =
        experiment::load(&root.join("graphs/experiments/paper.ron")).expect("paper.ron loads");
    let mut g = c.benchmark_group("diagrams");
    g.throughput(Throughput::Elements(TICKS));
    g.sample_size(10);
    for cfg in &exp.exp.configs {
        let file = exp.diagram(cfg);
        let plan = ctrlgraph::load::load(&file, &[], 0).expect("diagram").plan;
        let sc = ctrlgraph::scenario::load("gusts_turbulence", &file).expect("scenario");
        g.bench_function(format!("{}/{}", cfg.arch, cfg.controller), |b| {
            b.iter_batched(
                || {
                    let p = plan.clone();
                    let a = SimBebop::bind(&p, &sc, 0).expect("binds").expect("has Io");
                    (p, a)
                },
                |(mut p, mut a)| {
                    for _ in 0..TICKS {
                        a.sense(&mut p);
                        p.output_phase();
                        a.act(&p);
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

fn monte_carlo(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exp =
        experiment::load(&root.join("graphs/experiments/paper.ron")).expect("paper.ron loads");
    let campaign = Campaign {
        scenarios: exp.exp.quick.scenarios.clone(),
        seeds: exp.exp.quick.seeds,
    };
    let runs = (exp.exp.configs.len() * campaign.scenarios.len() * campaign.seeds as usize) as u64;
    let mut g = c.benchmark_group("montecarlo");
    g.throughput(Throughput::Elements(runs));
    g.sample_size(10);
    for threads in [1, 2] {
        g.bench_function(format!("quick/{threads}-threads"), |b| {
            b.iter(|| {
                black_box(
                    experiment::run(&exp, &campaign, threads)
                        .expect("runs")
                        .wall_s,
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, per_diagram, monte_carlo);
criterion_main!(benches);
