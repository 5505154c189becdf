//! The offline designer end to end on real benchmark objects: stable at every prefix
//! (full simulation), within the inventory, close to the silhouette; the letter U;
//! the front-view projection against the renderer; the acceptance sample.

mod support;

use blox_core::BlockSet;
use blox_offline::fit::iou_of_rects;
use blox_offline::font::text_silhouette;
use blox_offline::images::front_rect;
use blox_offline::{FitOptions, Library, OfflineDesign, design_candidate};
use blox_render::{OrthoOptions, Style, View, render_ortho, scene_from_blocks};
use std::time::Instant;
use support::assert_buildable;

fn design(name: &str) -> (OfflineDesign, f64) {
    let lib = Library::builtin();
    let r = lib.resolve(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    let t0 = Instant::now();
    let d = design_candidate(&r, &BlockSet::printed(), name, 0, &FitOptions::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    (d, t0.elapsed().as_secs_f64())
}

#[test]
fn letter_u_is_two_posts_and_a_bottom_bar() {
    let (d, _) = design("letter U");
    assert_buildable("letter U", &d.design);
    let rects: Vec<[f64; 4]> = d.design.blocks.iter().map(front_rect).collect();
    let glyph = text_silhouette("U", "U").unwrap();
    let iou = iou_of_rects(&glyph, glyph.fixed_mm_per_px.unwrap(), &rects);
    assert!(iou >= 0.8, "IoU with the U glyph {iou}");
    // Its front view: something at the bottom across the whole width, two posts up
    // the sides, nothing in between above the bar.
    let covered = |x: f64, z: f64| {
        rects
            .iter()
            .any(|r| x > r[0] && x < r[1] && z > r[2] && z < r[3])
    };
    for x in [-40.0, -20.0, 0.0, 20.0, 40.0] {
        assert!(covered(x, 10.0), "bottom bar at x = {x}");
    }
    for z in [40.0, 70.0, 110.0] {
        assert!(covered(-40.0, z) && covered(40.0, z), "posts at z = {z}");
        assert!(!covered(0.0, z), "open between the posts at z = {z}");
    }
}

#[test]
fn benchmark_objects_are_buildable_and_close_to_their_silhouettes() {
    let mut ious = Vec::new();
    for name in ["giraffe", "table", "sofa", "lighthouse", "shark"] {
        let (d, secs) = design(name);
        assert_buildable(name, &d.design);
        assert!(secs < 30.0, "{name}: {secs} s");
        assert!(d.fit.iou > 0.5, "{name}: IoU {}", d.fit.iou);
        // The reported IoU is the one of the written blocks.
        let rects: Vec<[f64; 4]> = d.design.blocks.iter().map(front_rect).collect();
        let again = iou_of_rects(&d.silhouette, d.fit.mm_per_px, &rects);
        assert!(
            (again - d.fit.iou).abs() < 1e-9,
            "{name}: {again} vs {}",
            d.fit.iou
        );
        ious.push(d.fit.iou);
    }
    ious.sort_by(f64::total_cmp);
    assert!(ious[2] >= 0.6, "median IoU {ious:?}");
}

#[test]
fn giraffe_takes_its_colours_from_the_icon() {
    let (d, _) = design("giraffe");
    assert!(d.silhouette.colors.is_some());
    // The fluent giraffe is yellow-orange: red > blue on every block.
    for b in &d.design.blocks {
        assert!(b.color[0] > b.color[2] + 0.2, "{}: {:?}", b.name, b.color);
    }
    assert_eq!(d.design.metadata["colors"], "from the icon");
}

#[test]
fn front_view_projection_matches_the_renderer() {
    for name in ["giraffe", "letter U", "sofa"] {
        let (d, _) = design(name);
        let rects: Vec<[f64; 4]> = d.design.blocks.iter().map(front_rect).collect();
        let scene = scene_from_blocks(&d.design.blocks, &Style::Design);
        let mut o = OrthoOptions::new(View::Y, 400);
        o.mm_per_px = Some(1.0);
        o.center = Some(glam::DVec3::new(0.0, 0.0, 150.0));
        let cam = o.camera(&scene).unwrap();
        let frame = render_ortho(&scene, &o).unwrap();
        let (mut ours, mut disagree) = (0usize, 0usize);
        for py in 0..frame.height {
            for px in 0..frame.width {
                let p = cam.ray_origin(px as f64, py as f64);
                let mine = rects
                    .iter()
                    .any(|r| p.x > r[0] && p.x < r[1] && p.z > r[2] && p.z < r[3]);
                let theirs = frame.id_at(px, py).unwrap() != 0;
                ours += mine as usize;
                if mine != theirs {
                    // Pixels whose centre lies within half a pixel of an edge may go
                    // either way.
                    let near_edge = rects.iter().any(|r| {
                        ((p.x - r[0]).abs() < 0.6 || (p.x - r[1]).abs() < 0.6)
                            && p.z > r[2] - 0.6
                            && p.z < r[3] + 0.6
                            || ((p.z - r[2]).abs() < 0.6 || (p.z - r[3]).abs() < 0.6)
                                && p.x > r[0] - 0.6
                                && p.x < r[1] + 0.6
                    });
                    if !near_edge {
                        disagree += 1;
                    }
                }
            }
        }
        assert!(ours > 1000, "{name}: the design is in the picture");
        assert_eq!(
            disagree, 0,
            "{name}: {disagree} of {ours} pixels differ away from edges"
        );
    }
}

#[test]
fn words_build_the_first_letters_that_fit() {
    let lib = Library::builtin();
    let r = lib.resolve("word HELLO").unwrap();
    let d = design_candidate(&r, &BlockSet::printed(), "HELLO", 0, &FitOptions::default()).unwrap();
    assert_buildable("HELLO", &d.design);
    if let Some(note) = &d.note {
        assert!(note.contains("built the first"), "{note}");
    } else {
        assert!(d.fit.iou >= blox_offline::designer::WORD_IOU);
    }
}

/// The acceptance over the benchmark sample (every sixth object, 34 of 200; see
/// `blox_offline::bench`): every design stable at every prefix and within the
/// inventory, median IoU at least 0.6, at most 10 s an object. About 45 s in the dev
/// profile; `-- --nocapture` prints the table (docs/offline.md has the numbers).
#[test]
fn acceptance_over_the_benchmark_sample() {
    let lib = Library::builtin();
    let names = blox_offline::bench::sample(&lib);
    assert!(names.len() >= 30, "{names:?}");
    let mut rows = Vec::new();
    for n in &names {
        let (d, secs) = design(n);
        assert_buildable(n, &d.design);
        println!(
            "{n:<24} {:<32} IoU {:.3} {:>2} blocks {secs:.1} s",
            d.silhouette.attribution.source,
            d.fit.iou,
            d.design.blocks.len()
        );
        assert!(secs <= 10.0, "{n}: {secs} s");
        rows.push((n.clone(), d.fit.iou));
    }
    rows.sort_by(|a, b| a.1.total_cmp(&b.1));
    let median = rows[rows.len() / 2].1;
    println!("median IoU {median:.3}; five worst: {:?}", &rows[..5]);
    assert!(median >= 0.6, "median {median}");
}
