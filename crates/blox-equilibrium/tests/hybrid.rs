//! The hybrid verdict (`check_stability`) against the paper's simulator, and the
//! calibration of its band from the labelled fixtures (fixtures/stability and
//! fixtures/handmade, PyBullet in five settings).
//!
//! - `the_band_separates_the_labels`: recomputes from the data what the band's
//!   edges must at least be (the largest tilt held by a clear prefix that PyBullet
//!   calls unstable; the largest residual of a clear prefix it calls stable) and
//!   checks `Band::CALIBRATED` clears both with a safety factor of 1.4; prints the
//!   table docs/equilibrium.md quotes.
//! - `hybrid_agrees_with_every_clear_label`: the default verdict, prefix by prefix,
//!   against every clear label (as the dynamic verdict does), and the share of
//!   prefixes the static check decides.

use blox_core::Design;
use blox_equilibrium::{
    Band, EquilibriumOptions, StabilityOptions, Verdict, check_equilibrium, check_stability_with,
};
use blox_sim::{Decider, PhysicsParams, drop_design};
use rayon::prelude::*;
use serde_json::Value;
use std::path::PathBuf;

fn fixtures(set: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(set)
}

struct Labelled {
    file: String,
    design: Design,
    stable: Vec<bool>,
    /// "stable", "unstable" (held in every PyBullet setting) or "marginal".
    class: Vec<String>,
}

fn labelled(set: &str) -> Vec<Labelled> {
    let text = std::fs::read_to_string(fixtures(set).join("labels.json")).expect("labels.json");
    let v: Value = serde_json::from_str(&text).unwrap();
    let mut out: Vec<Labelled> = v
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, r)| {
            let mut design = Design::from_file(&fixtures(set).join(k)).expect("fixture parses");
            drop_design(&mut design);
            let strs = |key: &str| -> Vec<Value> { r[key].as_array().unwrap().clone() };
            Labelled {
                file: format!("{set}/{k}"),
                design,
                stable: strs("prefix_stable")
                    .iter()
                    .map(|b| b.as_bool().unwrap())
                    .collect(),
                class: strs("prefix_class")
                    .iter()
                    .map(|c| c.as_str().unwrap().to_owned())
                    .collect(),
            }
        })
        .collect();
    out.sort_by(|a, b| a.file.cmp(&b.file));
    out
}

fn all_labelled() -> Vec<Labelled> {
    let mut v = labelled("stability");
    v.extend(labelled("handmade"));
    v
}

/// Tilts at which the certificate is evaluated for the calibration.
const GRID: [f64; 12] = [
    0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.1, 0.15, 0.2,
];

/// Per clear prefix: (file, n, PyBullet stable, verdict, residual, the largest grid
/// tilt it holds).
type Row = (String, usize, bool, Verdict, Option<f64>, f64);

fn rows(sets: &[Labelled]) -> Vec<Row> {
    let physics = PhysicsParams::default();
    sets.par_iter()
        .flat_map_iter(|l| {
            // The verdicts and residuals the hybrid sees: with the tilt test on,
            // determinate stacks are decided without a program (their residual:
            // the overhang in sizes of the block).
            let hybrid = EquilibriumOptions {
                tilt_check: Some(Band::CALIBRATED.tilt),
                ..EquilibriumOptions::default()
            };
            let base =
                check_equilibrium(&l.design.blocks, &physics, &hybrid).expect("analysis runs");
            let mut held = vec![0.0f64; l.design.blocks.len()];
            for t in GRID {
                let opts = EquilibriumOptions {
                    tilt_check: Some(t),
                    ..EquilibriumOptions::default()
                };
                let r = check_equilibrium(&l.design.blocks, &physics, &opts).unwrap();
                for (k, p) in r.prefixes.iter().enumerate() {
                    if p.tilt_holds == Some(true) && held[k] == t_prev(t) {
                        held[k] = t;
                    }
                }
            }
            base.prefixes
                .into_iter()
                .enumerate()
                .filter(|(k, _)| l.class[*k] != "marginal")
                .map(|(k, p)| {
                    (
                        l.file.clone(),
                        p.n,
                        l.stable[k],
                        p.verdict,
                        p.residual,
                        held[k],
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The grid point before `t` (0 before the first): a tilt counts as held when
/// every smaller grid tilt is held too.
fn t_prev(t: f64) -> f64 {
    GRID.iter().rev().find(|&&g| g < t).copied().unwrap_or(0.0)
}

const SAFETY: f64 = 1.4;

#[test]
fn the_band_separates_the_labels() {
    let data = all_labelled();
    let rows = rows(&data);
    // Stable by equilibrium, unstable in PyBullet: the band must hold them all.
    let mut optimistic: Vec<&Row> = rows
        .iter()
        .filter(|r| r.3 == Verdict::Stable && !r.2)
        .collect();
    optimistic.sort_by(|a, b| b.5.total_cmp(&a.5));
    println!("clear prefixes: {}", rows.len());
    println!("equilibrium stable, PyBullet unstable (largest tilt held):");
    for r in &optimistic {
        println!("  {} {}: {:.3}", r.0, r.1, r.5);
    }
    let tilt_needed = optimistic.iter().map(|r| r.5).fold(0.0, f64::max);
    let stable_rows: Vec<&Row> = rows
        .iter()
        .filter(|r| r.3 == Verdict::Stable && r.2)
        .collect();
    for t in GRID {
        let simulated = stable_rows.iter().filter(|r| r.5 < t).count();
        println!(
            "  band tilt {t:<5}: {simulated} of {} stable prefixes simulated",
            stable_rows.len()
        );
    }
    // Unstable by equilibrium: PyBullet stable ones must be inside the band.
    let unstable: Vec<&Row> = rows.iter().filter(|r| r.3 == Verdict::Unstable).collect();
    let residual_needed = unstable
        .iter()
        .filter(|r| r.2)
        .filter_map(|r| r.4)
        .fold(0.0, f64::max);
    let mut res: Vec<f64> = unstable.iter().filter_map(|r| r.4).collect();
    res.sort_by(f64::total_cmp);
    println!(
        "equilibrium unstable: {} prefixes ({} PyBullet stable, largest residual {residual_needed:.2e}); smallest residuals {:?}",
        unstable.len(),
        unstable.iter().filter(|r| r.2).count(),
        &res[..res.len().min(6)]
    );
    let band = Band::CALIBRATED;
    println!(
        "needed: tilt > {tilt_needed}, residual > {residual_needed:.2e}; calibrated: {band:?}"
    );
    assert!(
        band.tilt >= SAFETY * tilt_needed,
        "tilt {} < {SAFETY} x {tilt_needed}",
        band.tilt
    );
    assert!(band.residual >= SAFETY * residual_needed);
    // Nothing separates the unstable side (no clear prefix that cannot be balanced
    // stood): the edge keeps near misses, far above the solver's tolerance, for the
    // simulation, below every residual seen.
    assert!(band.residual >= 100.0 * EquilibriumOptions::default().tolerance);
    assert!(res.first().is_none_or(|&r| band.residual < r));
    assert!(rows.iter().all(|r| r.3 != Verdict::SolverFailed));
}

#[test]
fn hybrid_agrees_with_every_clear_label() {
    let physics = PhysicsParams::default();
    let data = all_labelled();
    let results: Vec<(String, Vec<(bool, Decider)>)> = data
        .par_iter()
        .map(|l| {
            let r = check_stability_with(&l.design.blocks, &physics, &StabilityOptions::default());
            let v = r
                .report
                .prefixes
                .iter()
                .map(|p| (p.stable, p.method))
                .collect();
            (l.file.clone(), v)
        })
        .collect();
    let (mut clear, mut agree, mut statically, mut total) = (0, 0, 0, 0);
    let (mut marginal, mut marginal_agree) = (0, 0);
    let mut wrong = Vec::new();
    for (l, (file, v)) in data.iter().zip(&results) {
        for (k, &(stable, method)) in v.iter().enumerate() {
            total += 1;
            statically += (method == Decider::Equilibrium) as usize;
            if l.class[k] == "marginal" {
                marginal += 1;
                marginal_agree += (stable == l.stable[k]) as usize;
                continue;
            }
            clear += 1;
            if stable == l.stable[k] {
                agree += 1;
            } else {
                wrong.push(format!("{file} {} ({method:?})", k + 1));
            }
        }
    }
    println!(
        "hybrid: {agree}/{clear} clear prefixes agree, marginal {marginal_agree}/{marginal}; {statically}/{total} prefixes decided statically"
    );
    assert!(wrong.is_empty(), "disagreements: {wrong:?}");
}
