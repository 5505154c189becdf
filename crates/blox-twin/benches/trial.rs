//! One digital-twin trial of a 10-block design (fixtures/designs/shelf_10.json, as
//! designed), with the tilt-plate reset and singulated, each with the idle-step skip
//! on (the default) and off: the measurement behind `TwinParams::skip_idle_steps`
//! (docs/robot.md, "The twin's speed"). One thread, so the figures are per core.

use blox_core::{BlockSet, Design, match_inventory};
use blox_robot::workcell::Workcell;
use blox_twin::{TwinParams, trial::run_trial};
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/designs/shelf_10.json");
    let mut design = Design::from_file(&p).expect("fixture design");
    let set = BlockSet::printed();
    blox_sim::drop_design(&mut design);
    let assignments = match_inventory(&design, &set).expect("the shelf matches the set");
    let w = Workcell::default();
    let mut g = c.benchmark_group("twin_trial_10_blocks");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for singulated in [false, true] {
        for skip in [true, false] {
            let params = TwinParams {
                singulated,
                skip_idle_steps: skip,
                ..TwinParams::default()
            };
            let name = format!(
                "{}_{}",
                if singulated { "singulated" } else { "reset" },
                if skip { "skip" } else { "every_step" }
            );
            let mut k = 0;
            g.bench_function(&name, |b| {
                b.iter(|| {
                    k += 1;
                    run_trial(&design, &assignments, &set, &w, &params, 0, k % 4, None)
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
