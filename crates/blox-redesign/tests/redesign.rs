//! Properties of the redesign: it never makes a stable design unstable, a design that
//! needs no change comes back bit for bit, moves stay small, the criteria fire where
//! they should, and bad input is an error, not a panic.

mod common;

use blox_core::{Block, Design};
use blox_redesign::{BlockStatus, Criterion, Outcome, ProbeMode, RedesignParams, redesign};
use blox_sim::{PhysicsParams, check_prefixes, surface_distance};
use common::*;
use rayon::prelude::*;

fn physics() -> PhysicsParams {
    PhysicsParams::default()
}

#[test]
fn a_design_needing_no_change_comes_back_bit_for_bit() {
    let d = load("redesign/spaced_ok.json");
    let r = redesign(&d, &RedesignParams::default(), &physics()).unwrap();
    assert_eq!(r.report.moves_applied, 0);
    assert_eq!(r.report.passes, 1, "one pass, nothing changed");
    for (a, b) in d.blocks.iter().zip(&r.design.blocks) {
        assert_eq!(a.position.x.to_bits(), b.position.x.to_bits(), "{}", a.name);
        assert_eq!(a.position.y.to_bits(), b.position.y.to_bits(), "{}", a.name);
        assert_eq!(a.z().to_bits(), b.z().to_bits(), "{}", a.name);
        assert_eq!(a.yaw.to_bits(), b.yaw.to_bits(), "{}", a.name);
    }
    assert_eq!(d.blocks, r.design.blocks);
    assert!(
        r.report
            .blocks
            .iter()
            .all(|b| b.status == BlockStatus::Unchanged && b.visits == 1)
    );
    // Probing visited 80 samples of every block without moving any of them.
    assert!(
        r.report
            .blocks
            .iter()
            .all(|b| b.records[0].samples.total == 80)
    );
    assert_eq!(r.report.mean_move_mm, 0.0);
    assert_eq!(r.report.seed, None);
}

#[test]
fn redesign_never_makes_a_stable_design_unstable_and_moves_stay_small() {
    let mut files = tight_files();
    assert!(
        files.len() >= 10,
        "the tight set has {} designs",
        files.len()
    );
    let stable = stable_stability_files();
    assert!(stable.len() >= 15);
    files.extend(stable);
    let physics = physics();
    let results: Vec<(String, bool, bool, f64, usize)> = files
        .par_iter()
        .map(|f| {
            let d = load(f);
            let before = check_prefixes(&d.blocks, &physics).stable;
            let r = redesign(&d, &RedesignParams::default(), &physics).unwrap();
            // Independent re-check of the output, not the report's word for it.
            let after = check_prefixes(&r.design.blocks, &physics).stable;
            assert_eq!(after, r.report.after.stable, "{f}: report disagrees");
            (
                f.clone(),
                before,
                after,
                r.report.mean_move_of_moved_mm,
                r.report.blocks_moved,
            )
        })
        .collect();
    let mut moved_means = Vec::new();
    for (f, before, after, mean, moved) in &results {
        if f.starts_with("redesign/") {
            assert!(*before, "{f}: the tight set must be stable as designed");
            assert!(*moved > 0, "{f}: a tight design needs some change");
        }
        if *before {
            assert!(*after, "{f}: redesign made a stable design unstable");
        }
        if *moved > 0 {
            moved_means.push(*mean);
        }
    }
    let mean = moved_means.iter().sum::<f64>() / moved_means.len() as f64;
    assert!(mean < 15.0, "mean move of moved blocks {mean:.2} mm");
}

fn cube(name: &str, x: f64, y: f64) -> Block {
    let d = Design::from_json_str(
        &format!(
            r#"[{{"name": "{name}", "shape": "cuboid", "dimensions": {{"x": 25, "y": 25, "z": 25}},
                 "position": {{"x": {x}, "y": {y}}}, "yaw": 0}}]"#
        ),
        "test",
    )
    .unwrap();
    d.blocks[0].clone()
}

#[test]
fn a_tight_gap_fires_criterion_one_and_is_widened_past_the_threshold() {
    let d = Design {
        name: Some("pair".into()),
        blocks: vec![cube("a", 0.0, 0.0), cube("b", 26.0, 0.0)],
        metadata: Default::default(),
    };
    let params = RedesignParams::default();
    let r = redesign(&d, &params, &physics()).unwrap();
    let a = &r.report.blocks[0];
    assert_eq!(a.records[0].fired, vec![Criterion::TooClose]);
    assert_eq!(a.records[0].too_close[0].index, 1);
    assert!((a.records[0].too_close[0].distance_mm - 1.0).abs() < 1e-3);
    assert!(matches!(a.records[0].outcome, Outcome::Moved { .. }));
    // Moved away from b, along -x, by the mean of the samples beyond the threshold.
    assert!(
        a.move_mm[0] < -5.0 && a.move_mm[1].abs() < 1e-9,
        "{:?}",
        a.move_mm
    );
    let gap = surface_distance(&r.design.blocks[0], &r.design.blocks[1]);
    assert!(gap >= params.threshold_mm, "gap {gap}");
    assert_eq!(a.status, BlockStatus::Moved);
    assert!(r.report.after.stable);
    // b needed nothing once a had moved.
    assert_eq!(r.report.blocks[1].move_distance_mm, 0.0);
}

#[test]
fn stacked_blocks_are_not_too_close() {
    // A cube on a cube: touching, but not side by side.
    let mut top = cube("top", 0.0, 0.0);
    top.position.x = 2.0;
    let d = Design {
        name: None,
        blocks: vec![cube("bottom", 0.0, 0.0), top],
        metadata: Default::default(),
    };
    let r = redesign(&d, &RedesignParams::default(), &physics()).unwrap();
    assert!(r.report.blocks[0].records[0].too_close.is_empty());
    assert!(r.report.blocks[1].records[0].too_close.is_empty());
}

#[test]
fn an_edge_block_fires_criterion_three_and_moves_inwards() {
    let d = load("redesign/tight_edge_cubes.json");
    let r = redesign(&d, &RedesignParams::paper(), &physics()).unwrap();
    let cube = &r.report.blocks[1];
    assert_eq!(cube.records[0].fired, vec![Criterion::UnstableNearby]);
    // By default its thin margin fires criterion 4 as well.
    let ours = redesign(&d, &RedesignParams::default(), &physics()).unwrap();
    assert_eq!(
        ours.report.blocks[1].records[0].fired,
        vec![Criterion::UnstableNearby, Criterion::LowMargin]
    );
    let s = cube.records[0].samples;
    assert!(s.unstable > 0 && s.stable > 0, "{s:?}");
    assert_eq!(s.total, 80);
    // It sat 1.5 mm inside the plate's +x edge: it moves towards -x.
    assert!(cube.move_mm[0] < -3.0, "{:?}", cube.move_mm);
    assert!(r.report.after.stable);
}

#[test]
fn the_settle_exit_and_ray_inference_give_the_same_redesign_as_exact_probes() {
    // Exact: every sample simulated for the paper's full verdict.
    let exact = RedesignParams {
        probe: ProbeMode::Stands,
        ray_inference: false,
        ..Default::default()
    };
    for f in [
        "redesign/tight_beam_end_barely.json",
        "redesign/tight_cylinders_bridge.json",
    ] {
        let d = load(f);
        let fast = redesign(&d, &RedesignParams::default(), &physics()).unwrap();
        let slow = redesign(&d, &exact, &physics()).unwrap();
        let moves = |r: &blox_redesign::Redesign| -> Vec<[f64; 3]> {
            r.report.blocks.iter().map(|b| b.move_mm).collect()
        };
        let (mf, ms) = (moves(&fast), moves(&slow));
        for (a, b) in mf.iter().zip(&ms) {
            assert!(
                (a[0] - b[0]).abs() < 1.0 && (a[1] - b[1]).abs() < 1.0,
                "{f}: fast {mf:?} vs exact {ms:?}"
            );
        }
        assert!(slow.report.probes.simulated > fast.report.probes.simulated);
    }
}

#[test]
fn redesign_is_deterministic() {
    let d = load("redesign/tight_sofa.json");
    let a = redesign(&d, &RedesignParams::default(), &physics()).unwrap();
    let b = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| redesign(&d, &RedesignParams::default(), &physics()).unwrap());
    assert_eq!(a.design, b.design);
    assert_eq!(
        serde_json::to_string(&a.report).unwrap(),
        serde_json::to_string(&b.report).unwrap()
    );
}

#[test]
fn bad_parameters_and_numbers_are_errors_not_panics() {
    let d = load("redesign/spaced_ok.json");
    let bad = RedesignParams {
        samples_per_circle: 0,
        max_radius_mm: f64::INFINITY,
        ..Default::default()
    };
    let e = redesign(&d, &bad, &physics()).unwrap_err();
    assert_eq!(e.problems.len(), 2, "{e}");
    let mut nan = d.clone();
    nan.blocks[1].position.x = f64::NAN;
    let e = redesign(&nan, &RedesignParams::default(), &physics()).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    // An empty design is simply nothing to do.
    let empty = Design::default();
    let r = redesign(&empty, &RedesignParams::default(), &physics()).unwrap();
    assert!(r.design.blocks.is_empty() && r.report.after.stable);
}

#[test]
fn the_report_serialises_with_criteria_per_visit() {
    let d = load("redesign/tight_side_by_side.json");
    let r = redesign(&d, &RedesignParams::default(), &physics()).unwrap();
    let v = serde_json::to_value(&r.report).unwrap();
    let rec = &v["blocks"][1]["records"][0];
    assert_eq!(rec["visit"], 1);
    assert_eq!(rec["fired"][0], "too_close");
    assert_eq!(rec["outcome"]["kind"], "moved");
    assert_eq!(v["params"]["threshold_mm"], 6.0);
    assert!(v["before"]["stable"].as_bool().unwrap());
    // The written design is form (b) with z.
    let out = r.design.to_value();
    assert!(out["blocks"][0]["position"]["z"].is_number());
}
