//! Agreement with the paper's simulator (PyBullet 3.2.7, paper parameters) on the
//! labelled fixture designs: the 80 random designs of `fixtures/stability` and the
//! hand-made ones of `fixtures/handmade` (centred stacks, bridges, overhangs on both
//! sides of the tipping point, labelled with ../shared/tools/label_designs.py).
//! Resting heights of the drop and per-prefix stability verdicts are compared; the
//! test prints a full report, listing every disagreement, and asserts the thresholds.

use blox_core::Design;
use blox_sim::footprint::{Footprint, overlap_depth};
use blox_sim::{PhysicsParams, check_prefixes, drop_design, land};
use rayon::prelude::*;
use serde_json::Value;
use std::path::PathBuf;

fn fixtures_dir(set: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(set)
}

struct Label {
    file: String,
    resting_z: Vec<f64>,
    stable: Vec<bool>,
    class: Vec<String>,
    disp: Vec<f64>,
    rot: Vec<f64>,
}

fn read_labels(set: &str) -> Vec<Label> {
    let text = std::fs::read_to_string(fixtures_dir(set).join("labels.json")).expect("labels.json");
    let v: Value = serde_json::from_str(&text).unwrap();
    let nums = |x: &Value| {
        x.as_array()
            .unwrap()
            .iter()
            .map(|y| y.as_f64().unwrap())
            .collect::<Vec<_>>()
    };
    let mut out: Vec<Label> = v
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, r)| Label {
            file: format!("{set}/{k}"),
            resting_z: nums(&r["resting_z_mm"]),
            stable: r["prefix_stable"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_bool().unwrap())
                .collect(),
            class: r["prefix_class"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_str().unwrap().to_owned())
                .collect(),
            disp: nums(&r["max_disp_mm"]),
            rot: nums(&r["max_rot_rad"]),
        })
        .collect();
    out.sort_by(|a, b| a.file.cmp(&b.file));
    out
}

#[test]
fn agrees_with_the_paper_simulator() {
    let mut labels = read_labels("stability");
    assert_eq!(labels.len(), 80, "fixture labels present");
    let handmade = read_labels("handmade");
    assert!(handmade.len() >= 20);
    labels.extend(handmade);
    let params = PhysicsParams::default();
    let results: Vec<_> = labels
        .par_iter()
        .map(|l| {
            let mut d =
                Design::from_file(&fixtures_dir("").join(&l.file)).expect("fixture design parses");
            drop_design(&mut d);
            let report = check_prefixes(&d.blocks, &params);
            (d, report)
        })
        .collect();

    let (mut z_total, mut z_half, mut z_max) = (0usize, 0usize, 0f64);
    let mut z_off = Vec::new();
    let (mut clear, mut clear_agree, mut marg, mut marg_agree) = (0, 0, 0, 0);
    let mut disagreements = Vec::new();
    for (l, (d, r)) in labels.iter().zip(&results) {
        for (i, b) in d.blocks.iter().enumerate() {
            let err = (b.z() - l.resting_z[i]).abs();
            z_total += 1;
            if err <= 0.5 {
                z_half += 1;
            } else {
                // Say what it rests on and by how much the footprints overlap: PyBullet's
                // contact margins let a block landing on an edge slip down a little.
                let landing = land(&d.blocks[..i], b);
                let on: Vec<String> = landing
                    .supports
                    .iter()
                    .map(|&s| {
                        let o = overlap_depth(&Footprint::of(b), &Footprint::of(&d.blocks[s]));
                        let low = (d.blocks[s].z() - l.resting_z[s]).abs() > 0.5;
                        let note = if low {
                            ", itself low in PyBullet"
                        } else if o < 1.0 {
                            ": an edge landing"
                        } else {
                            ""
                        };
                        format!(
                            "{} with {:.2} mm footprint overlap{note}",
                            d.blocks[s].name, o
                        )
                    })
                    .collect();
                z_off.push(format!(
                    "{} block {} ({}): ours {:.2} mm, PyBullet {:.2} mm; rests on {}",
                    l.file,
                    i,
                    b.name,
                    b.z(),
                    l.resting_z[i],
                    if on.is_empty() {
                        "the ground".to_owned()
                    } else {
                        on.join(", ")
                    }
                ));
            }
            z_max = z_max.max(err);
        }
        for (i, p) in r.prefixes.iter().enumerate() {
            let agree = p.stable == l.stable[i];
            if l.class[i] == "marginal" {
                marg += 1;
                marg_agree += agree as usize;
            } else {
                clear += 1;
                clear_agree += agree as usize;
            }
            if !agree {
                disagreements.push(format!(
                    "{} prefix {} [{}]: ours {} ({:.1} mm, {:.3} rad, worst {:?}), PyBullet {} ({:.1} mm, {:.3} rad)",
                    l.file,
                    p.n,
                    l.class[i],
                    if p.stable { "stable" } else { "unstable" },
                    p.max_disp_mm,
                    p.max_rot_rad,
                    p.worst_block,
                    if l.stable[i] { "stable" } else { "unstable" },
                    l.disp[i],
                    l.rot[i]
                ));
            }
        }
    }
    println!(
        "== agreement with the paper simulator ({} designs: fixtures/stability and fixtures/handmade) ==",
        labels.len()
    );
    println!(
        "resting z: {z_half}/{z_total} = {:.2}% within 0.5 mm; max error {z_max:.3} mm",
        100.0 * z_half as f64 / z_total as f64
    );
    for s in &z_off {
        println!("  off by more than 0.5 mm: {s}");
    }
    println!(
        "clear prefixes (stable/unstable in all PyBullet variants): {clear_agree}/{clear} = {:.2}% agree",
        100.0 * clear_agree as f64 / clear as f64
    );
    println!(
        "marginal prefixes (PyBullet itself flips): {marg_agree}/{marg} = {:.2}% agree",
        100.0 * marg_agree as f64 / marg.max(1) as f64
    );
    for s in &disagreements {
        println!("  disagreement: {s}");
    }
    assert!(
        z_half as f64 >= 0.98 * z_total as f64,
        "resting z within 0.5 mm for 98% of blocks"
    );
    assert!(z_max <= 2.0, "resting z within 2 mm for every block");
    assert_eq!(
        clear_agree, clear,
        "every clear prefix agrees, as the README says"
    );
    // The README prints these very counts.
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"),
    )
    .expect("README.md");
    let readme = readme.replace("\n  ", " ");
    for published in [
        format!("resting heights: {z_half}/{z_total} blocks within 0.5 mm"),
        format!("**{clear_agree}/{clear} agree**"),
        format!(
            "on the {marg} knife-edge prefixes where PyBullet itself flips between variants, {marg_agree} agree"
        ),
    ] {
        assert!(readme.contains(&published), "README lacks {published:?}");
    }
}
