//! Phase II on every 9- and 10-block design of fixtures/stability (random designs,
//! most with unstable prefixes): the time of each redesign with the default
//! parameters (the paper's budget: 8 x 10 samples, 10 visits) and `Hybrid`
//! probes, beside the same redesign with `Settle` probes, and whether the two
//! give the same design. Wall times on a shared machine: compare the columns of one
//! run. `cargo run --release -p blox-redesign --example fixture_times [-- ROUNDS]`

use blox_core::Design;
use blox_core::fixtures::labelled_designs;
use blox_redesign::{ProbeMode, RedesignParams, redesign};
use blox_sim::PhysicsParams;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map_or(1, |a| a.parse().expect("ROUNDS"));
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/stability");
    let mut files = labelled_designs(&dir, 9).unwrap();
    // FILTER=substring: only the designs whose name contains it.
    if let Ok(f) = std::env::var("FILTER") {
        files.retain(|p| p.file_name().unwrap().to_string_lossy().contains(&f));
    }
    let physics = PhysicsParams::default();
    let default = RedesignParams {
        probe: ProbeMode::Hybrid,
        ..RedesignParams::default()
    };
    let settle = RedesignParams {
        probe: ProbeMode::Settle,
        ..RedesignParams::default()
    };
    println!(
        "{:<18} {:>6} {:>10} {:>10} {:>7}  same design",
        "design", "blocks", "hybrid s", "settle s", "ratio"
    );
    let mut worst: f64 = 0.0;
    for path in files {
        let f = path.file_name().unwrap().to_string_lossy();
        let d = Design::from_file(&path).unwrap();
        let time = |p: &RedesignParams| {
            let mut best = f64::INFINITY;
            let mut out = None;
            for _ in 0..rounds {
                let t = Instant::now();
                let r = redesign(&d, p, &physics).unwrap();
                best = best.min(t.elapsed().as_secs_f64());
                out = Some(r);
            }
            (best, out.unwrap())
        };
        let (a, ra) = time(&default);
        let (b, rb) = time(&settle);
        worst = worst.max(a);
        let same = ra
            .design
            .blocks
            .iter()
            .zip(&rb.design.blocks)
            .all(|(x, y)| x.position == y.position);
        println!(
            "{f:<18} {:>6} {a:>10.3} {b:>10.3} {:>6.1}x  {same}  (probes {} / {}, block-steps {} / {}, visits {} / {})",
            d.blocks.len(),
            b / a,
            ra.report.probes.simulated,
            rb.report.probes.simulated,
            ra.report.probes.steps,
            rb.report.probes.steps,
            ra.report.visits,
            rb.report.visits,
        );
    }
    println!("slowest with hybrid probes: {worst:.3} s");
}
