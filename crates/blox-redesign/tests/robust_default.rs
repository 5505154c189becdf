//! Robust by default (issue 20): the redesign treats a block whose own margin is
//! below 0.2 like an unstable one (criterion 4), never trades a block's footing for
//! a wider gap, re-checks the result with the robustness verdict and names the
//! blocks it could not make robust. Designs from fixtures/vlm (a capable VLM's).

use blox_core::Design;
use blox_redesign::{Criterion, RedesignParams, redesign};
use blox_sim::PhysicsParams;
use std::path::PathBuf;

fn vlm(name: &str) -> Design {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/vlm")
        .join(name);
    Design::from_file(&p).expect("fixture")
}

#[test]
fn the_kettle_comes_out_robust_where_the_paper_form_leaves_it_on_a_knife_edge() {
    let d = vlm("kettle.json");
    let physics = PhysicsParams::default();
    let ours = redesign(&d, &RedesignParams::default(), &physics).unwrap();
    let r = &ours.report;
    assert!(r.after.stable);
    assert!(
        !r.robustness_before.as_ref().unwrap().robust,
        "the VLM's kettle has 0.5 mm gaps"
    );
    let after = r.robustness_after.as_ref().unwrap();
    assert!(after.robust, "{:#?}", r.not_robust);
    assert!(r.not_robust.is_empty());
    assert!(after.least_margin.unwrap() >= 0.2);
    // The side bars were moved off their neighbours, but not past the slab's edge.
    let bar = d.index_of("body middle left side bar").unwrap();
    let y = ours.design.blocks[bar].position.y.abs();
    assert!((31.0..=32.6).contains(&y), "bar at |y| = {y}");
    // The paper's form widens the same gap and leaves the bar at margin 0.178.
    let paper = redesign(&d, &RedesignParams::paper(), &physics).unwrap();
    assert!(paper.report.robustness_after.is_none());
    let y = paper.design.blocks[bar].position.y.abs();
    assert!(y > 32.6, "paper form: bar at |y| = {y}");
}

#[test]
fn a_block_it_cannot_make_robust_is_named_with_the_reason() {
    // The crown's points stand 0.186 from tipping and every firmer spot is taken.
    let d = vlm("crown.json");
    let r = redesign(&d, &RedesignParams::default(), &PhysicsParams::default())
        .unwrap()
        .report;
    assert!(r.after.stable);
    assert!(!r.robustness_after.as_ref().unwrap().robust);
    let first = &r.not_robust[0];
    assert_eq!(first.name, "back-left point");
    assert!(first.margin.unwrap() < 0.2);
    assert!(first.reason.contains("static margin"), "{}", first.reason);
    // Criterion 4 fired on it: the report shows the redesign tried.
    let b = &r.blocks[first.index];
    assert!(
        b.records
            .iter()
            .any(|v| v.fired.contains(&Criterion::LowMargin)),
        "{:#?}",
        b.records
    );
}

#[test]
fn a_robust_design_comes_back_unchanged() {
    let d = vlm("letter_t.json");
    let r = redesign(&d, &RedesignParams::default(), &PhysicsParams::default()).unwrap();
    assert_eq!(r.report.moves_applied, 0);
    assert!(r.report.robustness_after.as_ref().unwrap().robust);
    for (a, b) in d.blocks.iter().zip(&r.design.blocks) {
        assert_eq!((a.position.x, a.position.y), (b.position.x, b.position.y));
    }
}

/// The redesign of `name` is the committed fixtures/vlm/<name>_redesigned.json, and
/// PyBullet (fixtures/vlm/labels.json, scripts/label-fixtures.py) holds every prefix
/// of that file stable in all five of its settings: the paper's, a finer step, more
/// solver iterations, and every block 0.5 mm off with two seeds.
fn reproduces_a_design_pybullet_holds(name: &str) {
    let d = vlm(&format!("{name}.json"));
    let r = redesign(&d, &RedesignParams::default(), &PhysicsParams::default()).unwrap();
    let want = vlm(&format!("{name}_redesigned.json"));
    for (a, b) in r.design.blocks.iter().zip(&want.blocks) {
        let off = (a.position.x - b.position.x).hypot(a.position.y - b.position.y);
        assert!(
            off < 1e-6,
            "{name}: {:?} is {off} mm from the labelled design",
            a.name
        );
    }
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/vlm");
    let labels: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("labels.json")).unwrap()).unwrap();
    let classes = labels[format!("{name}_redesigned.json")]["prefix_class"]
        .as_array()
        .unwrap()
        .clone();
    assert_eq!(classes.len(), want.blocks.len());
    assert!(classes.iter().all(|c| c == "stable"), "{name}: {classes:?}");
}

#[test]
fn quick_vlm_designs_redesign_to_what_pybullet_holds() {
    for name in ["giraffe", "letter_t", "letter_l"] {
        reproduces_a_design_pybullet_holds(name);
    }
}

/// All ten (about 2 minutes in release):
/// `cargo test --release -p blox-redesign --test robust_default -- --ignored`.
#[test]
#[ignore]
fn all_ten_vlm_designs_redesign_to_what_pybullet_holds() {
    for name in [
        "apple", "bridge", "crown", "dresser", "giraffe", "kettle", "letter_l", "letter_t",
        "sailboat", "shelf",
    ] {
        reproduces_a_design_pybullet_holds(name);
    }
}
