//! The `Settle` verdict (`blox_sim::simulate_until_settled`: early exits once fallen
//! or at rest, a converged solver after the impact) equals the paper's verdict
//! (`blox_sim::stands`, itself equal to the full check) on every prefix of every
//! fixture design, stable and unstable, as designed and in two jittered copies
//! (1 mm, 2 degrees; seeds 1 and 2), and it costs fewer steps.

mod common;

use blox_equilibrium::jittered;
use blox_redesign::probe::settle_verdict;
use blox_sim::{PhysicsParams, stands};
use common::*;
use rayon::prelude::*;

#[test]
fn settle_verdict_equals_stands_on_all_fixture_prefixes() {
    let mut files: Vec<String> = std::fs::read_dir(fixtures().join("stability"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".json") && n != "labels.json")
        .map(|n| format!("stability/{n}"))
        .collect();
    files.extend(tight_files());
    files.sort();
    assert!(files.len() >= 90);
    let physics = PhysicsParams::default();
    let configs: Vec<(String, Vec<blox_core::Block>)> = files
        .iter()
        .flat_map(|f| {
            let d = load(f);
            [0u64, 1, 2].map(|seed| {
                let blocks = if seed == 0 {
                    d.blocks.clone()
                } else {
                    jittered(&d.blocks, 1.0, 2.0, seed)
                };
                (format!("{f} (jitter seed {seed})"), blocks)
            })
        })
        .collect();
    let (checked, steps, mismatches): (usize, u64, Vec<String>) = configs
        .par_iter()
        .map(|(name, blocks)| {
            let (mut bad, mut steps) = (Vec::new(), 0);
            for n in 1..=blocks.len() {
                let (fast, s) = settle_verdict(&blocks[..n], &physics);
                steps += s as u64;
                if fast != stands(&blocks[..n], &physics) {
                    bad.push(format!("{name} prefix {n}"));
                }
            }
            (blocks.len(), steps, bad)
        })
        .reduce(
            || (0, 0, Vec::new()),
            |(a, s, mut x), (b, t, y)| {
                x.extend(y);
                (a + b, s + t, x)
            },
        );
    assert!(checked > 1000, "{checked} prefixes");
    assert!(mismatches.is_empty(), "settle differs: {mismatches:?}");
    // The paper's check runs 500 steps a prefix; the early exits save most of them.
    let mean = steps as f64 / checked as f64;
    println!("{checked} prefixes, {mean:.0} steps each on average");
    assert!(mean < 200.0, "{mean:.0} steps a prefix");
}
