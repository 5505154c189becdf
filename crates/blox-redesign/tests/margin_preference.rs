//! The margin options of the redesign: the margin-weighted mean (issue 10, off by
//! default) leans moves towards sampled positions with a larger static-equilibrium
//! margin; the margin criterion (issue 20, on by default at 0.2) and the robustness
//! check are off in the paper's form, [`RedesignParams::paper`].

use blox_core::Design;
use blox_equilibrium::{EquilibriumOptions, MarginScope, check_equilibrium};
use blox_redesign::{RedesignParams, redesign};
use blox_sim::{PhysicsParams, drop_design};
use std::path::PathBuf;

fn fixture(name: &str) -> Design {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/redesign")
        .join(name);
    Design::from_file(&p).expect("fixture")
}

/// Each block's construction margin (least over the prefixes containing it).
fn margins(d: &Design) -> Vec<f64> {
    let mut d = d.clone();
    drop_design(&mut d);
    let opts = EquilibriumOptions::with_margins(MarginScope::AllPrefixes);
    let r = check_equilibrium(&d.blocks, &PhysicsParams::default(), &opts).unwrap();
    r.blocks
        .iter()
        .map(|b| b.weakest().and_then(|m| m.margin).unwrap_or(0.0))
        .collect()
}

#[test]
fn defaults_and_the_paper_form() {
    let p = RedesignParams::default();
    assert!(!p.margin_weighted_mean);
    assert_eq!(p.min_margin, 0.2);
    assert!(p.robust_check.is_some());
    let j: RedesignParams = serde_json::from_str("{}").unwrap();
    assert_eq!(j, p);
    let paper = RedesignParams::paper();
    assert_eq!(
        (paper.min_margin, paper.robust_check.is_none()),
        (0.0, true)
    );
    let bad = RedesignParams {
        min_margin: 2.0,
        ..Default::default()
    };
    assert!(bad.validate().is_err());
}

#[test]
fn weighting_by_margin_moves_the_offset_cube_towards_safety() {
    // A cube 2.5 mm inside its pillar's edge: the paper's mean of the stable samples
    // moves it inwards; weighting by margin moves it further in.
    let d = fixture("tight_tower_offsets.json");
    let physics = PhysicsParams::default();
    let plain = redesign(&d, &RedesignParams::paper(), &physics).unwrap();
    let weighted_params = RedesignParams {
        margin_weighted_mean: true,
        ..RedesignParams::paper()
    };
    let weighted = redesign(&d, &weighted_params, &physics).unwrap();
    assert!(weighted.report.after.stable);
    let (mp, mw) = (margins(&plain.design), margins(&weighted.design));
    // The cube sits on a pillar centred at the origin. Both redesigns bring its
    // margin up to the friction cap (0.25, sliding); weighting brings it closer to
    // the pillar's centre, away from tipping.
    let cube = d.index_of("cube").unwrap();
    let off = |d: &Design| d.blocks[cube].position.x.hypot(d.blocks[cube].position.y);
    assert!(
        off(&weighted.design) < off(&plain.design) - 0.2,
        "the cube ends {} mm off centre weighted, {} mm plain",
        off(&weighted.design),
        off(&plain.design)
    );
    for (w, p) in mw.iter().zip(&mp) {
        assert!(w >= &(p - 1e-6), "no margin lost: {mw:?} vs {mp:?}");
    }
    // A minimum margin that some good sample reaches also leaves out the weak ones.
    let strict = RedesignParams {
        min_margin: 0.2,
        ..RedesignParams::paper()
    };
    let s = redesign(&d, &strict, &physics).unwrap();
    let left_out: u32 = s
        .report
        .blocks
        .iter()
        .flat_map(|b| &b.records)
        .map(|r| r.samples.below_min_margin)
        .sum();
    assert!(left_out > 0);
    assert!(s.report.after.stable);
    assert!(margins(&s.design)[cube] >= mp[cube] - 1e-6);
}
