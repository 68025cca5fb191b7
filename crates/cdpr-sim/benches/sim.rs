//! Simulation costs: one gait cycle of the full loop, the work of `reproduce --summary-only`,
//! and a batch on 1 and 2 threads (the parallel speed-up).
#![allow(missing_docs, clippy::unwrap_used)]

use cdpr_core::robot::CableRobot;
use cdpr_sim::simulation::Simulation;
use cdpr_sim::{RunOptions, Scenario};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn simulation(s: &Scenario) -> Simulation<4> {
    let resolved = cdpr_sim::run::Resolved::load(s, None).unwrap();
    cdpr_sim::run::build(&resolved, &CableRobot::paper()).unwrap()
}

fn gait_cycle(c: &mut Criterion) {
    let s = Scenario::builtin("sim1").unwrap();
    let mut g = c.benchmark_group("simulation");
    g.sample_size(30);
    g.bench_function("gait_cycle_3000_steps", |b| {
        b.iter_batched(
            || simulation(&s),
            |mut sim| {
                for _ in 0..3000 {
                    black_box(sim.step().unwrap());
                }
                sim
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.sample_size(10);
    g.bench_function("reproduce_summary_only", |b| {
        b.iter(|| {
            black_box(
                cdpr_sim::paper::Reproduction::run().unwrap().sims[2]
                    .cycles
                    .len(),
            )
        })
    });
    let batch: Vec<Scenario> = (1..=8)
        .map(|seed| {
            let mut s = Scenario::builtin("sim1").unwrap();
            s.cycles = 4;
            s.faults.seed = seed;
            s.faults.noise_position = 5e-4;
            s
        })
        .collect();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("batch_8_runs_{threads}_threads"), |b| {
            b.iter(|| {
                pool.install(|| {
                    cdpr_sim::batch::run_batch(&batch, &RunOptions::default(), &|| {}).len()
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, gait_cycle);
criterion_main!(benches);
