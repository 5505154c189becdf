//! The debug image of `bloxnet perceive --debug-image`: the colour frame with each
//! detection's top-face mask tinted, its oriented box outlined, its centre marked
//! and a label (id, then size: `W`x`L`x`H` for a cuboid, `D`..`H`.. for an upright
//! cylinder, `D`..`L`.. for a lying one, `?` when no type matched) in blox-render's
//! bitmap font; rejected regions get a small red cross.

use crate::camera::CameraModel;
use crate::frame::RgbdFrame;
use crate::report::PerceptionReport;
use blox_core::Dimensions;
use blox_render::draw::{Canvas, GLYPH_H, text_width};
use glam::{DVec2, DVec3};

/// Distinct tints, cycled by detection id.
const TINTS: [[u8; 3]; 8] = [
    [255, 64, 64],
    [64, 200, 64],
    [64, 128, 255],
    [255, 200, 0],
    [255, 0, 200],
    [0, 220, 220],
    [255, 128, 0],
    [160, 90, 255],
];

/// Draws the report over the frame; returns RGB8 of the frame's size.
pub fn debug_image(frame: &RgbdFrame, cam: &CameraModel, report: &PerceptionReport) -> Vec<u8> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let mut img = frame.rgb.clone();
    if img.len() != 3 * w * h {
        img = vec![0; 3 * w * h];
    }
    // Dim everything a little so the drawing stands out.
    for c in img.iter_mut() {
        *c = (*c as u16 * 3 / 4) as u8;
    }
    if report.labels.len() == w * h {
        for (k, &l) in report.labels.iter().enumerate() {
            if l > 0 {
                let t = TINTS[(l as usize - 1) % TINTS.len()];
                for i in 0..3 {
                    img[3 * k + i] = ((img[3 * k + i] as u16 + t[i] as u16) / 2) as u8;
                }
            }
        }
    }
    let mut canvas = Canvas::new(&mut img, w as u32, h as u32);
    for d in &report.detections {
        // Ids count from 1; a report edited by hand may hold 0.
        let t = TINTS[(d.id as usize).saturating_sub(1) % TINTS.len()];
        let pts: Vec<Option<DVec2>> = d
            .top
            .corners_mm
            .iter()
            .map(|c| cam.project(DVec3::from_array(*c)))
            .collect();
        for i in 0..4 {
            if let (Some(a), Some(b)) = (pts[i], pts[(i + 1) % 4]) {
                canvas.segment(a, b, LINE_HALF_W, t);
            }
        }
        let top = DVec3::from_array(d.position_mm) + DVec3::Z * (d.height_mm / 2.0);
        if let Some(p) = cam.project(top) {
            let (dx, dy) = (DVec2::new(4.0, 0.0), DVec2::new(0.0, 4.0));
            canvas.segment(p - dx, p + dx, LINE_HALF_W, [255, 255, 255]);
            canvas.segment(p - dy, p + dy, LINE_HALF_W, [255, 255, 255]);
        }
        let size = |x: f64| format!("{}", x.round() as i64);
        let mut label = match (d.dimensions, d.lying) {
            (Dimensions::Cuboid { x, y, z }, _) => {
                format!("{}:{}X{}X{}", d.id, size(y), size(x), size(z))
            }
            (Dimensions::Cylinder { radius, height }, false) => {
                format!("{}:D{}H{}", d.id, size(2.0 * radius), size(height))
            }
            (Dimensions::Cylinder { radius, height }, true) => {
                format!("{}:D{}L{}", d.id, size(2.0 * radius), size(height))
            }
        };
        if d.matched_type.is_none() {
            label.push('?');
        }
        let [u0, v0, _, _] = d.top.bbox_px;
        label_on_dark(&mut canvas, u0 as i64, v0 as i64 - 16, &label, t);
    }
    for r in &report.rejected {
        let p = DVec2::new(r.centroid_px[0], r.centroid_px[1]);
        let (a, b) = (DVec2::new(3.0, 3.0), DVec2::new(3.0, -3.0));
        canvas.segment(p - a, p + a, LINE_HALF_W, [255, 0, 0]);
        canvas.segment(p - b, p + b, LINE_HALF_W, [255, 0, 0]);
    }
    img
}

/// Half the width of the drawn lines: two pixels wide, to show on a busy frame.
const LINE_HALF_W: f64 = 1.0;

/// Text at twice the font size on a dark box for contrast, its top-left at (x0,
/// y0), kept below the image's top edge.
fn label_on_dark(c: &mut Canvas, x0: i64, y0: i64, s: &str, color: [u8; 3]) {
    const SCALE: u32 = 2;
    let y0 = y0.max(1);
    let (w, h) = (text_width(s, SCALE) as i64, (GLYPH_H * SCALE) as i64);
    c.fill_rect(x0 - 1, y0 - 1, w + 2, h + 2, [0, 0, 0]);
    c.text(x0, y0, s, SCALE, color);
}
