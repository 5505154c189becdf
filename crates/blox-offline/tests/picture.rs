//! Designs from pictures (`design --image`), on pictures drawn here: a filled
//! silhouette, the same outline as a line sketch with gaps, a two-colour clip art and
//! a noisy photo-like render on a plain floor (a JPEG). Each design must stand at
//! every prefix (the acceptance's full check) and cover the shape that was drawn with
//! a front-view IoU of at least 0.7; the clip art's colours must be on the blocks.
//!
//! With `BLOXNET_DOC_IMAGES=1` the inputs, what was understood and the designs' iso
//! renders are written to `docs/img/picture-*.png` (the pictures of docs/offline.md).

mod support;

use blox_core::BlockSet;
use blox_offline::fit::iou_of_rects;
use blox_offline::images::front_rect;
use blox_offline::picture::picture_from_bytes;
use blox_offline::raster::crop;
use blox_offline::{
    Attribution, FitOptions, OfflineDesign, Picture, Resolved, Silhouette, Target, design_candidate,
};
use image::{ImageFormat, Rgb, RgbImage};
use rand::Rng;
use std::io::Cursor;
use std::sync::Arc;
use support::assert_buildable;

const W: u32 = 320;
const H: u32 = 320;

/// Rectangles `[x0, x1) x [y0, y1)` (px, y down): a shape that is their union.
type Rects = &'static [[u32; 4]];

/// A house front: walls, a stepped roof wider than the walls, a chimney.
const HOUSE: Rects = &[
    [80, 240, 170, 292],
    [65, 255, 140, 170],
    [95, 225, 110, 140],
    [125, 195, 80, 110],
    [200, 222, 84, 110],
];

/// A rocket: a red body; blue fins, nose and tip.
const ROCKET_BODY: Rects = &[[125, 195, 80, 250]];
const ROCKET_TRIM: Rects = &[[95, 225, 250, 292], [140, 180, 52, 80], [152, 168, 32, 52]];

/// A castle tower: a base, the tower, a wider top and three merlons.
const TOWER: Rects = &[
    [100, 220, 255, 292],
    [115, 205, 110, 255],
    [100, 220, 82, 110],
    [100, 128, 55, 82],
    [146, 174, 55, 82],
    [192, 220, 55, 82],
];

fn inside(rects: &[[u32; 4]], x: u32, y: u32) -> bool {
    rects
        .iter()
        .any(|r| x >= r[0] && x < r[1] && y >= r[2] && y < r[3])
}

/// The mask the test expects: the drawn shape, as a silhouette (cropped, bottom on
/// the table), to compare the design's front view with.
fn expected(on: impl Fn(u32, u32) -> bool) -> Silhouette {
    let mask = (0..H)
        .flat_map(|y| (0..W).map(move |x| (x, y)))
        .map(|(x, y)| on(x, y))
        .collect();
    crop(Silhouette {
        width: W as usize,
        height: H as usize,
        mask,
        colors: None,
        fixed_mm_per_px: None,
        attribution: Attribution::block_font(),
        label: "expected".into(),
    })
    .expect("a shape")
}

fn encode(img: &RgbImage, format: ImageFormat) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    match format {
        ImageFormat::Jpeg => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
                .encode_image(img)
                .unwrap();
        }
        _ => img.write_to(&mut out, format).unwrap(),
    }
    out.into_inner()
}

/// The picture understood, designed, checked; its IoU against `want`.
fn design_picture(
    bytes: Vec<u8>,
    file: &str,
    name: &str,
    want: &Silhouette,
) -> (Picture, OfflineDesign, f64) {
    let p = picture_from_bytes(bytes, file, name).unwrap_or_else(|e| panic!("{file}: {e}"));
    let r = Resolved {
        query: name.into(),
        target: Target::Picture(Arc::new(p.silhouette.clone())),
        object: None,
        how: format!("picture {file}"),
    };
    let d = design_candidate(&r, &BlockSet::printed(), name, 0, &FitOptions::default())
        .unwrap_or_else(|e| panic!("{file}: {e}"));
    assert_buildable(file, &d.design);
    let rects: Vec<[f64; 4]> = d.design.blocks.iter().map(front_rect).collect();
    // The fit's scale, applied to the shape that was drawn (same pixels).
    let iou = iou_of_rects(want, d.fit.mm_per_px, &rects);
    println!(
        "{file}: {}; IoU {iou:.3} against the drawn shape ({:.3} against the understood \
         silhouette), {} blocks",
        p.seen.summary(),
        d.fit.iou,
        d.design.blocks.len()
    );
    write_doc_images(file, &p, &d);
    assert!(iou >= 0.7, "{file}: IoU {iou:.3} against the drawn shape");
    (p, d, iou)
}

/// docs/img/picture-STEM-{input.png|jpg, understood.png, iso.png} (see the module doc).
fn write_doc_images(file: &str, p: &Picture, d: &OfflineDesign) {
    if std::env::var_os("BLOXNET_DOC_IMAGES").is_none() {
        return;
    }
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/img");
    let stem = file.split('.').next().unwrap();
    let iso = blox_design::views::render_view(
        &d.design.blocks,
        &blox_render::Style::Design,
        blox_render::View::Iso,
        200,
    )
    .unwrap();
    std::fs::write(
        dir.join(format!("picture-{stem}-understood.png")),
        p.understood_png(160),
    )
    .unwrap();
    std::fs::write(dir.join(format!("picture-{stem}-iso.png")), iso).unwrap();
}

#[test]
fn a_filled_silhouette() {
    let img = RgbImage::from_fn(W, H, |x, y| {
        Rgb(if inside(HOUSE, x, y) {
            [35, 35, 35]
        } else {
            [255, 255, 255]
        })
    });
    let want = expected(|x, y| inside(HOUSE, x, y));
    let (p, d, _) = design_picture(encode(&img, ImageFormat::Png), "filled.png", "house", &want);
    assert_eq!(p.seen.kind, "filled shape");
    assert!(!p.seen.colours, "one ink: the palette colours the blocks");
    assert_eq!(
        d.design.metadata["silhouette"]["source"],
        "picture filled.png"
    );
}

/// The house's outline as 2 px strokes, broken every 24 px by a gap of 2 px.
#[test]
fn a_line_sketch_with_gaps_is_closed_and_filled() {
    let on = |x: i64, y: i64| x >= 0 && y >= 0 && inside(HOUSE, x as u32, y as u32);
    let img = RgbImage::from_fn(W, H, |x, y| {
        let (x, y) = (x as i64, y as i64);
        // The pixel just inside or just outside the edge: a stroke 2 px wide.
        let near = [(-1, 0), (1, 0), (0, -1), (0, 1)]
            .iter()
            .any(|(dx, dy)| on(x + dx, y + dy) != on(x, y));
        let gap = (x + y) % 24 < 2;
        Rgb(if near && !gap {
            [20, 20, 20]
        } else {
            [255, 255, 255]
        })
    });
    let want = expected(|x, y| inside(HOUSE, x, y));
    let (p, _, _) = design_picture(encode(&img, ImageFormat::Png), "sketch.png", "house", &want);
    assert_eq!(p.seen.kind, "line sketch (closed and filled)");
    assert!(
        p.seen.foreground_share < 0.05,
        "strokes only: {}",
        p.seen.foreground_share
    );
}

const RED: [u8; 3] = [205, 40, 35];
const BLUE: [u8; 3] = [35, 70, 175];

#[test]
fn a_two_colour_clip_art_gives_its_colours_to_the_blocks() {
    let img = RgbImage::from_fn(W, H, |x, y| {
        Rgb(if inside(ROCKET_TRIM, x, y) {
            BLUE
        } else if inside(ROCKET_BODY, x, y) {
            RED
        } else {
            [255, 255, 255]
        })
    });
    let want = expected(|x, y| inside(ROCKET_TRIM, x, y) || inside(ROCKET_BODY, x, y));
    let (p, d, _) = design_picture(
        encode(&img, ImageFormat::Png),
        "clipart.png",
        "rocket",
        &want,
    );
    assert!(p.seen.colours);
    assert_eq!(d.design.metadata["colors"], "from the picture");
    let near =
        |c: [f64; 4], want: [u8; 3]| (0..3).all(|i| (c[i] * 255.0 - want[i] as f64).abs() < 24.0);
    let colours: Vec<[f64; 4]> = d.design.blocks.iter().map(|b| b.color).collect();
    let reds = colours.iter().filter(|c| near(**c, RED)).count();
    let blues = colours.iter().filter(|c| near(**c, BLUE)).count();
    assert!(
        reds >= 1 && blues >= 1,
        "red {reds}, blue {blues}: {colours:?}"
    );
    assert_eq!(
        reds + blues,
        colours.len(),
        "only the picture's colours: {colours:?}"
    );
    // The fins are the bottom: the lowest block is blue.
    let lowest = d
        .design
        .blocks
        .iter()
        .min_by(|a, b| a.z().total_cmp(&b.z()))
        .unwrap();
    assert!(
        near(lowest.color, BLUE),
        "{}: {:?}",
        lowest.name,
        lowest.color
    );
}

/// A shaded sandstone tower on a floor whose tone falls off towards the camera,
/// a soft shadow beside it, sensor noise, saved as JPEG.
#[test]
fn a_noisy_photo_like_render_on_a_plain_floor() {
    let mut rng = blox_core::rng::seeded(17);
    let mut noise = |a: f64| rng.random_range(-a..=a);
    let img = RgbImage::from_fn(W, H, |x, y| {
        let (fx, fy) = (x as f64 / W as f64, y as f64 / H as f64);
        let c = if inside(TOWER, x, y) {
            // Light from the right, a little less at the bottom.
            let light = 0.72 + 0.38 * (x as f64 - 100.0) / 120.0 - 0.08 * fy;
            [190.0 * light, 140.0 * light, 85.0 * light]
        } else {
            let floor = 222.0 - 30.0 * fy - 8.0 * fx;
            // A contact shadow to the right of the base.
            let (dx, dy) = ((x as f64 - 245.0) / 40.0, (y as f64 - 288.0) / 8.0);
            let shadow = 12.0 * (-(dx * dx + dy * dy)).exp();
            [floor - shadow, floor - shadow - 2.0, floor - shadow - 6.0]
        };
        let n = noise(9.0);
        Rgb(c.map(|v| (v + n).round().clamp(0.0, 255.0) as u8))
    });
    let want = expected(|x, y| inside(TOWER, x, y));
    let (p, d, _) = design_picture(encode(&img, ImageFormat::Jpeg), "photo.jpg", "tower", &want);
    assert_eq!(p.extension, "jpg");
    assert!(p.seen.colours);
    // Sandstone: every block more red than blue.
    for b in &d.design.blocks {
        assert!(b.color[0] > b.color[2] + 0.15, "{}: {:?}", b.name, b.color);
    }
}
