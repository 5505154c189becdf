//! The speed of the default (hybrid) verdict, issue 18: `check_stability` on every
//! 9- and 10-block design of fixtures/stability and fixtures/handmade, all of them
//! per iteration, against the dynamic check of every prefix
//! (`blox_sim::check_prefixes`) on the same designs. The PyBullet oracle's time on
//! the same files, measured in the same run, comes from
//! `scripts/check-vs-pybullet.py` (README, "Performance").
//!
//! `cargo bench -p blox-equilibrium --bench hybrid`

use blox_core::Design;
use blox_core::fixtures::labelled_designs;
use blox_equilibrium::check_stability;
use blox_sim::{PhysicsParams, check_prefixes, drop_design};
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;

fn designs() -> Vec<Design> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures");
    let mut out = Vec::new();
    for set in ["stability", "handmade"] {
        for path in labelled_designs(&root.join(set), 9).unwrap() {
            let mut d = Design::from_file(&path).unwrap();
            drop_design(&mut d);
            out.push(d);
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let ds = designs();
    let physics = PhysicsParams::default();
    let mut g = c.benchmark_group(format!(
        "all_prefix_check_{}_designs_of_9_10_blocks",
        ds.len()
    ));
    g.sample_size(10);
    g.bench_function("hybrid", |b| {
        b.iter(|| {
            ds.iter()
                .map(|d| check_stability(&d.blocks, &physics).stable as usize)
                .sum::<usize>()
        })
    });
    g.bench_function("dynamic", |b| {
        b.iter(|| {
            ds.iter()
                .map(|d| check_prefixes(&d.blocks, &physics).stable as usize)
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
