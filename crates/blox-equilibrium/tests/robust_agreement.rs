//! The robustness verdict against the paper's simulator (issue 20): on every labelled
//! fixture set (fixtures/stability, fixtures/handmade, fixtures/vlm: the ten designs a
//! capable VLM made, their redesigns, and the paper-form redesign of the kettle that
//! rapier calls stable and PyBullet does not), a clear prefix (one whose PyBullet
//! verdict is the same in all five labelled settings) that the verdict calls robust
//! never falls in PyBullet. The verdict may be stricter than PyBullet (it is meant
//! to be), never looser.

use blox_core::Design;
use blox_equilibrium::{RobustOptions, Robustness, check_robust};
use blox_sim::{PhysicsParams, drop_design};
use serde_json::Value;
use std::path::PathBuf;

fn fixtures(set: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(set)
}

/// A fixture dropped afresh (its file's z ignored) and its robustness verdict.
fn robust_of(set: &str, name: &str) -> (Design, Robustness) {
    let mut d = Design::from_file(&fixtures(set).join(name)).unwrap();
    for b in &mut d.blocks {
        b.position.z = None;
    }
    drop_design(&mut d);
    let r = check_robust(
        &d.blocks,
        &PhysicsParams::default(),
        &RobustOptions::default(),
    )
    .unwrap();
    (d, r)
}

struct Tally {
    prefixes: usize,
    robust: usize,
    robust_marginal: usize,
    /// (file, prefix size) robust here yet fell in PyBullet's paper setting,
    /// clear prefixes only.
    robust_but_fell: Vec<(String, usize)>,
}

fn tally(set: &str) -> Tally {
    let dir = fixtures(set);
    let labels: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("labels.json")).unwrap()).unwrap();
    let mut t = Tally {
        prefixes: 0,
        robust: 0,
        robust_marginal: 0,
        robust_but_fell: Vec::new(),
    };
    let mut names: Vec<&String> = labels.as_object().unwrap().keys().collect();
    names.sort();
    for name in names {
        let l = &labels[name];
        let (_, r) = robust_of(set, name);
        for (k, p) in r.prefixes.iter().enumerate() {
            t.prefixes += 1;
            if !p.robust {
                continue;
            }
            t.robust += 1;
            if l["prefix_class"][k] == "marginal" {
                t.robust_marginal += 1;
            } else if l["prefix_stable"][k] == false {
                t.robust_but_fell.push((name.clone(), p.n));
            }
        }
    }
    println!(
        "{set}: {} prefixes, {} robust ({} of them marginal in PyBullet's variants), robust but fell: {:?}",
        t.prefixes, t.robust, t.robust_marginal, t.robust_but_fell
    );
    t
}

#[test]
fn no_robust_prefix_falls_in_pybullet() {
    for set in ["stability", "handmade", "vlm"] {
        let t = tally(set);
        assert!(t.robust > 0, "{set}: the verdict passes something");
        assert!(
            t.robust_but_fell.is_empty(),
            "{set}: robust yet fell in PyBullet: {:?}",
            t.robust_but_fell
        );
    }
}

#[test]
fn the_kettle_where_the_simulators_part_is_not_robust() {
    // The paper-form redesign widened the side bars' gaps to 6 mm and left each
    // bar's centre 2.2 mm inside the slab's edge (margin 0.178). Rapier holds it;
    // in PyBullet the rear filler, pinched under the top slab whose supports are
    // those near-tipping bars, creeps past 0.1 rad at 10 blocks (in the paper's
    // setting only: the prefix is marginal across PyBullet's own settings). The
    // verdict is conservative there: the design is not robust from the first bar.
    let dir = fixtures("vlm");
    let (d, r) = robust_of("vlm", "kettle_paper_redesign.json");
    assert_eq!(r.first_fragile, Some(2), "{r:#?}");
    let bars = [
        d.index_of("body middle left side bar").unwrap(),
        d.index_of("body middle right side bar").unwrap(),
    ];
    assert!(bars.contains(&r.least_margin_block.unwrap()), "{r:#?}");
    let m = r.least_margin.unwrap();
    assert!((0.15..0.2).contains(&m), "margin {m}");
    let labels: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("labels.json")).unwrap()).unwrap();
    let k = &labels["kettle_paper_redesign.json"];
    assert_eq!(k["first_unstable"], 9);
    assert_eq!(k["prefix_class"][9], "marginal");
    // The default redesign keeps the bars' margins and stands everywhere.
    let l = &labels["kettle_redesigned.json"];
    assert!(
        l["prefix_class"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c == "stable")
    );
}
