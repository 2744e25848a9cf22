//! One full CPU step of the dam break (bin, density rate, forces with walls and
//! gravity, XSPH, integrate) at about 10 k and 100 k fluid particles, Wendland C2 at
//! h = 1.3 dx, with the seed's method (`--preset seed`: Lennard-Jones walls, no
//! diffusion), the configuration of docs/performance.md, "The CPU solver".
//! Criterion's throughput line ("thrpt") is particle-steps per second.
//!
//!   cargo bench --bench step
//!   cargo bench --bench step -- --threads 1   (not a criterion flag: set RAYON_NUM_THREADS=1)

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sphlab::scene;
use sphlab::sim::Solver;

fn dam_break_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("dam_break_step");
    group.sample_size(20);
    // Column 20 m x 40 m: dx = 0.283 m gives ~10 k particles, 0.0894 m ~100 k.
    for (label, dx) in [("10k", 0.2828f32), ("100k", 0.08944)] {
        let sets = scene::presets::with_preset("dam-break", Some("seed"), &[format!("dx={dx}")]).expect("seed preset");
        let scene = scene::load("dam-break", &sets).expect("dam-break scene");
        let mut solver = Solver::new(&scene).expect("solver");
        // Let the column start to fall so the neighbour lists are those of a flow.
        for _ in 0..50 {
            solver.step(None).expect("warm-up step");
        }
        let n = solver.num_fluid() as u64;
        group.throughput(Throughput::Elements(n));
        group.bench_with_input(BenchmarkId::new("wendland_c2", format!("{label} ({n} particles)")), &n, |b, _| {
            b.iter(|| solver.step(None).expect("step"))
        });
    }
    group.finish();
}

criterion_group!(benches, dam_break_step);
criterion_main!(benches);
