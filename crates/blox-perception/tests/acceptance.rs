//! The acceptance numbers of Phase III-a, computed over 50 seeded synthetic frames
//! (1 to 21 printed blocks, touching neighbours included, stereo-like noise):
//! detection recall and precision, position / yaw / size errors, shape and up-axis
//! accuracy, and the block set read from a frame of all 21 printed blocks.

use blox_core::BlockSet;
use blox_perception::eval::{score_frame, summarize};
use blox_perception::synth::{SynthParams, generate};
use blox_perception::{PerceptionParams, perceive, same_blocks, to_blockset};
use std::sync::mpsc;

/// Frames of the acceptance set, perceived two at a time (the machine has 2 cores).
fn run(frames: u64) -> Vec<blox_perception::eval::FrameScore> {
    let set = BlockSet::printed();
    let (tx, rx) = mpsc::channel();
    std::thread::scope(|s| {
        for lane in 0..2u64 {
            let (tx, set) = (tx.clone(), &set);
            s.spawn(move || {
                for i in (lane..frames).step_by(2) {
                    let f = generate(set, &SynthParams::trial(i)).expect("frame renders");
                    let r = perceive(
                        &f.frame,
                        &f.camera,
                        &f.tray,
                        Some(set),
                        &PerceptionParams::default(),
                    )
                    .expect("perception runs");
                    tx.send((i, score_frame(&f.truth.blocks, &r.detections)))
                        .unwrap();
                }
            });
        }
    });
    drop(tx);
    let mut scores: Vec<_> = rx.into_iter().collect();
    scores.sort_by_key(|s| s.0);
    scores.into_iter().map(|s| s.1).collect()
}

/// The number in "`key`N %" on the README's perception line.
fn published_pct(readme: &str, key: &str) -> Option<f64> {
    let line = readme
        .lines()
        .find(|l| l.contains("Perception on 50 synthetic frames"))?;
    let rest = &line[line.find(key)? + key.len()..];
    rest.split(" %").next()?.trim().parse().ok()
}

#[test]
fn acceptance_on_50_synthetic_frames() {
    let scores = run(50);
    let s = summarize(&scores);
    println!("{}", serde_json::to_string_pretty(&s).unwrap());
    assert_eq!(s.frames, 50);
    assert!(s.truth_blocks > 400, "enough blocks: {}", s.truth_blocks);
    assert!(
        s.touching_blocks > 100,
        "touching neighbours included: {}",
        s.touching_blocks
    );
    assert!(s.recall >= 0.98, "recall {}", s.recall);
    assert!(s.precision >= 0.98, "precision {}", s.precision);
    // The README's figures ("recall 99.85 %, precision 100 %") are this run's, to
    // within a point.
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"),
    )
    .expect("README.md");
    for (what, measured) in [("recall", s.recall), ("precision", s.precision)] {
        let published = published_pct(&readme, &format!("{what} "))
            .unwrap_or_else(|| panic!("the README publishes no {what}"));
        assert!(
            (100.0 * measured - published).abs() <= 1.0,
            "{what}: measured {:.2} %, the README says {published} %",
            100.0 * measured
        );
    }
    assert!(
        s.position_median_mm <= 1.5,
        "position median {}",
        s.position_median_mm
    );
    assert!(
        s.position_p95_mm <= 3.0,
        "position p95 {}",
        s.position_p95_mm
    );
    assert!(s.yaw_median_deg <= 1.5, "yaw median {}", s.yaw_median_deg);
    assert!(
        s.dimension_max_mm <= 2.0,
        "dimension max {}",
        s.dimension_max_mm
    );
    assert_eq!(s.shape_accuracy, 1.0, "shape accuracy");
    assert_eq!(s.up_axis_accuracy, 1.0, "up-axis accuracy");
}

#[test]
fn all_21_printed_blocks_give_the_printed_block_set() {
    let set = BlockSet::printed();
    for seed in [7u64, 8, 9] {
        let f = generate(
            &set,
            &SynthParams {
                seed,
                blocks: 21,
                ..SynthParams::default()
            },
        )
        .unwrap();
        assert!(
            f.truth.unplaced.is_empty(),
            "all 21 placed: {:?}",
            f.truth.unplaced
        );
        let r = perceive(
            &f.frame,
            &f.camera,
            &f.tray,
            Some(&set),
            &PerceptionParams::default(),
        )
        .unwrap();
        assert_eq!(r.detections.len(), 21, "seed {seed}: {:?}", r.rejected);
        // Matched to the printed set: exactly the printed set back, names and all.
        let matched = to_blockset(&r.detections, Some(&set), 1.0);
        assert_eq!(matched.to_value(), set.to_value(), "seed {seed}");
        // Without a reference: the same shapes and counts, sizes within 1 mm (what
        // the measurement supports; they are rounded to 1 mm), other names.
        let seen = perceive(
            &f.frame,
            &f.camera,
            &f.tray,
            None,
            &PerceptionParams::default(),
        )
        .unwrap();
        let inferred = to_blockset(&seen.detections, None, 1.0);
        assert!(
            same_blocks(&inferred, &set, 1.0),
            "seed {seed}: {}",
            serde_json::to_string_pretty(&inferred.to_value()).unwrap()
        );
    }
}

/// The hard case, reported rather than required: no seam is drawn where blocks
/// meet, so touching blocks of the same colour and height are one flat region. A
/// region that is k copies of one type's footprint is cut into k; any other union
/// (a cube against a 25x25x50 bar lying: 75x25, which is also three cubes) stays
/// ambiguous. `cargo test -p blox-perception --test acceptance -- --ignored`.
#[test]
#[ignore]
fn hard_case_without_seams() {
    let set = BlockSet::printed();
    let scores: Vec<_> = (0..50)
        .map(|i| {
            let p = SynthParams {
                seams: false,
                ..SynthParams::trial(i)
            };
            let f = generate(&set, &p).unwrap();
            let r = perceive(
                &f.frame,
                &f.camera,
                &f.tray,
                Some(&set),
                &PerceptionParams::default(),
            )
            .unwrap();
            score_frame(&f.truth.blocks, &r.detections)
        })
        .collect();
    let s = summarize(&scores);
    println!("{}", serde_json::to_string_pretty(&s).unwrap());
    assert!(s.recall >= 0.9 && s.precision >= 0.95, "{s:?}");
}
