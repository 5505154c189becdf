//! Benchmarks of the physics verdict on a 10-block design (fixtures/designs/shelf_10.json):
//! drop placement, and the all-prefix stability check (all prefixes in parallel, and
//! on one thread for the per-core cost). Compare with the PyBullet oracle on the same
//! file: `python3 ../shared/tools/pybullet_oracle.py fixtures/designs/shelf_10.json`.
//! `world_10_blocks`: what building a world costs against running it (500 steps),
//! the measurement behind not keeping one prepared world per design (docs/equilibrium.md).

use blox_core::Design;
use blox_sim::{BlockWorld, PhysicsParams, check_prefixes, drop_design};
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;

fn shelf() -> Design {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/designs/shelf_10.json");
    Design::from_file(&p).expect("fixture design")
}

fn bench(c: &mut Criterion) {
    let design = shelf();
    let params = PhysicsParams::default();
    c.bench_function("drop_10_blocks", |b| {
        b.iter(|| {
            let mut d = design.clone();
            drop_design(&mut d)
        })
    });
    let mut dropped = design.clone();
    drop_design(&mut dropped);
    let mut g = c.benchmark_group("all_prefix_stability_10_blocks");
    g.sample_size(20);
    g.bench_function("parallel", |b| {
        b.iter(|| check_prefixes(&dropped.blocks, &params))
    });
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    g.bench_function("one_thread", |b| {
        b.iter(|| one.install(|| check_prefixes(&dropped.blocks, &params)))
    });
    g.finish();
    let mut g = c.benchmark_group("world_10_blocks");
    g.sample_size(20);
    let build = || {
        let mut w = BlockWorld::new(&params);
        for b in &dropped.blocks {
            w.add_block(b);
        }
        w
    };
    // Building plus the first step (broad phase and contacts set up).
    g.bench_function("build_and_first_step", |b| {
        b.iter(|| {
            let mut w = build();
            w.step();
            w
        })
    });
    g.bench_function("build_and_500_steps", |b| {
        b.iter(|| {
            let mut w = build();
            w.run(params.steps);
            w
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
