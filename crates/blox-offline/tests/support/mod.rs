//! What the acceptance asks of every offline design, shared by the tests of
//! words (`offline.rs`) and of pictures (`picture.rs`).
#![allow(dead_code)]

use blox_core::{BlockSet, Design, match_inventory};
use blox_equilibrium::{RobustOptions, check_robust};
use blox_sim::{PhysicsParams, check_prefixes};

/// What the acceptance asks of every design: every prefix stands in the simulation,
/// the inventory holds it (also after a JSON round trip, as `bloxnet check` reads it).
pub fn assert_buildable(name: &str, d: &Design) {
    let set = BlockSet::printed();
    let text = d.to_json_pretty();
    let back = Design::from_json_str(&text, name).unwrap();
    match_inventory(&back, &set).unwrap_or_else(|p| panic!("{name}: inventory: {p:?}"));
    let mut dropped = back.clone();
    blox_sim::drop_design(&mut dropped);
    for (a, b) in dropped.blocks.iter().zip(&d.blocks) {
        assert_eq!(
            a.position.z, b.position.z,
            "{name}: the drop is the design's"
        );
    }
    let report = check_prefixes(&dropped.blocks, &PhysicsParams::default());
    assert!(
        report.stable,
        "{name}: prefix {:?} falls",
        report.first_unstable
    );
    assert_eq!(back.metadata["designer"], "offline");
    assert!(back.metadata["silhouette"]["license"].is_string());
    // Robust: a static margin of at least 0.2 at every prefix, and jittered copies
    // (other seeds than the designer's own check) stand.
    assert_eq!(back.metadata["robustness"]["robust"], true, "{name}");
    let r = check_robust(
        &dropped.blocks,
        &PhysicsParams::default(),
        &RobustOptions {
            seed: 1000,
            ..RobustOptions::default()
        },
    )
    .unwrap();
    assert!(
        r.robust,
        "{name}: prefix {:?} is fragile: {:?}",
        r.first_fragile,
        r.prefixes.iter().find(|p| !p.robust)
    );
    assert_robot_friendly(name, &dropped);
}

/// Buildable by the robot: blocks side by side keep the redesign's 6 mm, and no
/// block stands within the gripper's 42 mm (body 35 mm + wrist, clearance
/// included) of a later block's centre higher than 58 mm over that block's top.
pub fn assert_robot_friendly(name: &str, d: &Design) {
    let span = |b: &blox_core::Block| {
        let (hx, _) = b.dimensions.half_footprint();
        let hz = b.dimensions.height() / 2.0;
        (b.position.x - hx, b.position.x + hx, b.z() - hz, b.z() + hz)
    };
    for (i, a) in d.blocks.iter().enumerate() {
        let (al, ar, az0, az1) = span(a);
        for b in &d.blocks[..i] {
            let (bl, br, bz0, bz1) = span(b);
            if az1.min(bz1) - az0.max(bz0) > 0.5 {
                let gap = (al - br).max(bl - ar);
                assert!(
                    gap >= 6.0 - 1e-6,
                    "{name}: {} and {} are {gap:.1} mm apart",
                    a.name,
                    b.name
                );
            }
            let x = a.position.x;
            let dx = if x < bl {
                bl - x
            } else if x > br {
                x - br
            } else {
                0.0
            };
            assert!(
                bz1 <= az1 + 58.0 + 1e-6 || dx >= 42.0 - 1e-6,
                "{name}: the gripper putting down {} would hit {}",
                a.name,
                b.name
            );
        }
    }
}
