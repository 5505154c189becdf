//! The Phase II acceptance measurement (docs/redesign.md), shared by the
//! `acceptance` example (which prints the table) and `tests/acceptance.rs` (which
//! holds the README's figures): per design, the robustness before and after the
//! default redesign, the moves and the time.
// Each of the two users reads a different part of it.
#![allow(dead_code)]

use blox_core::Design;
use blox_redesign::{RedesignParams, RedesignReport, RobustnessParams, RobustnessReport};
use blox_redesign::{redesign, robustness};
use blox_sim::{PhysicsParams, check_prefixes, drop_design};
use std::path::Path;
use std::time::Instant;

/// One design of the measurement.
pub struct Row {
    pub name: String,
    pub blocks: usize,
    pub stable: bool,
    pub before: RobustnessReport,
    /// `None` with `redesign: false`.
    pub after: Option<(RobustnessReport, RedesignReport, f64)>,
}

/// Measures the design in `file`: robustness as designed, then (with `redesign`)
/// redesigned with `rp` and measured again with the same trials.
pub fn measure(
    file: &Path,
    rp: &RedesignParams,
    tp: &RobustnessParams,
    physics: &PhysicsParams,
    redesign_it: bool,
) -> Row {
    let mut d = Design::from_file(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    drop_design(&mut d);
    let stable = check_prefixes(&d.blocks, physics).stable;
    let before = robustness(&d, tp, physics).expect("valid robustness parameters");
    let after = redesign_it.then(|| {
        let t = Instant::now();
        let r = redesign(&d, rp, physics).expect("valid redesign parameters");
        let secs = t.elapsed().as_secs_f64();
        let after = robustness(&r.design, tp, physics).expect("valid robustness parameters");
        (after, r.report, secs)
    });
    Row {
        name: file.file_stem().unwrap().to_string_lossy().into_owned(),
        blocks: d.blocks.len(),
        stable,
        before,
        after,
    }
}

/// The tight set's means: completion before and after (%), and the mean of the
/// per-design mean moves (mm); `None` without tight designs measured both ways.
pub fn tight_means(rows: &[Row]) -> Option<(f64, f64, f64)> {
    let tight: Vec<&Row> = rows
        .iter()
        .filter(|r| r.name.starts_with("tight_") && r.after.is_some())
        .collect();
    if tight.is_empty() {
        return None;
    }
    let n = tight.len() as f64;
    let mean = |f: &dyn Fn(&Row) -> f64| tight.iter().map(|r| f(r)).sum::<f64>() / n;
    Some((
        mean(&|r| r.before.completion_pct),
        mean(&|r| r.after.as_ref().unwrap().0.completion_pct),
        mean(&|r| r.after.as_ref().unwrap().1.mean_move_of_moved_mm),
    ))
}

/// The measurement's settings: 100 trials, seed 1, the default noise.
pub fn trials(trials: u32, seed: u64) -> RobustnessParams {
    RobustnessParams {
        trials,
        seed,
        ..Default::default()
    }
}
