//! Benchmarks of Phase II on 10-block designs, with the paper's parameters (8 x 10
//! samples, radii 1-15 mm, 10 visits): the redesign of fixtures/designs/shelf_10.json
//! and of the tight fixtures/redesign/tight_wall_10.json (targets: under 2 s each), and
//! 100 robustness trials of each (target: under 5 s). Also the shelf redesign with
//! exact probes (every sample simulated for 500 steps) for comparison.
//! `cargo bench -p blox-redesign`

use blox_core::Design;
use blox_redesign::{ProbeMode, RedesignParams, RobustnessParams, redesign, robustness};
use blox_sim::PhysicsParams;
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;
use std::time::Duration;

fn load(rel: &str) -> Design {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel);
    Design::from_file(&p).expect("fixture design")
}

fn bench(c: &mut Criterion) {
    let physics = PhysicsParams::default();
    let params = RedesignParams::default();
    // The paper's form beside the default (margin criterion and robustness checks):
    // what robust by default costs, as a ratio.
    let paper = RedesignParams::paper();
    let mut g = c.benchmark_group("redesign_10_blocks");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for (name, file) in [
        ("shelf_10", "designs/shelf_10.json"),
        ("tight_wall_10", "redesign/tight_wall_10.json"),
    ] {
        let d = load(file);
        g.bench_function(name, |b| {
            b.iter(|| redesign(&d, &params, &physics).unwrap())
        });
        g.bench_function(format!("{name}_paper_form"), |b| {
            b.iter(|| redesign(&d, &paper, &physics).unwrap())
        });
    }
    let exact = RedesignParams {
        probe: ProbeMode::Stands,
        ray_inference: false,
        ..Default::default()
    };
    let shelf = load("designs/shelf_10.json");
    g.bench_function("shelf_10_exact_probes", |b| {
        b.iter(|| redesign(&shelf, &exact, &physics).unwrap())
    });
    g.finish();

    let mut g = c.benchmark_group("robustness_100_trials_10_blocks");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    let rp = RobustnessParams {
        trials: 100,
        seed: 1,
        ..Default::default()
    };
    for (name, file) in [
        ("shelf_10", "designs/shelf_10.json"),
        ("tight_wall_10", "redesign/tight_wall_10.json"),
    ] {
        let d = load(file);
        g.bench_function(name, |b| b.iter(|| robustness(&d, &rp, &physics).unwrap()));
    }
    let full = RobustnessParams {
        rest_exit: false,
        ..rp.clone()
    };
    let d = load("redesign/tight_wall_10.json");
    g.bench_function("tight_wall_10_no_rest_exit", |b| {
        b.iter(|| robustness(&d, &full, &physics).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
