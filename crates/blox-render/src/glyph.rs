//! The axis triad drawn into the lower-left corner of ortho images: world x (red),
//! y (green), z (blue) projected with the view, with X/Y/Z letters in the bitmap
//! font of [`crate::draw`].

use crate::draw::{Canvas, GLYPH_H, GLYPH_W};
use crate::frame::Frame;
use glam::{DVec2, DVec3};

const RED: [u8; 3] = [220, 30, 30];
const GREEN: [u8; 3] = [20, 160, 40];
const BLUE: [u8; 3] = [30, 60, 220];

/// Draws the triad for a view with screen basis `right`, `up` and view direction
/// `forward` (all world unit vectors).
pub(crate) fn draw_axis_glyph(frame: &mut Frame, right: DVec3, up: DVec3, forward: DVec3) {
    let (w, h) = (frame.width as f64, frame.height as f64);
    let len = (0.07 * w.min(h)).clamp(10.0, 70.0);
    let font = (len / 16.0).round().max(1.0);
    let pad = 1.6 * len + 2.0;
    // Keep the glyph inside tiny images too.
    let origin = DVec2::new(pad.min(w * 0.5), (h - 1.0 - pad).max(h * 0.5));
    let half_w = (len / 22.0).max(0.8);

    let mut axes = [
        (DVec3::X, RED, "X"),
        (DVec3::Y, GREEN, "Y"),
        (DVec3::Z, BLUE, "Z"),
    ];
    // Far axes first, so the axis pointing at the viewer is drawn on top.
    axes.sort_by(|a, b| b.0.dot(forward).total_cmp(&a.0.dot(forward)));
    let mut c = Canvas::of_frame(frame);
    for (axis, color, name) in axes {
        let s = DVec2::new(axis.dot(right), -axis.dot(up));
        let tip = origin + s * len;
        if s.length() < 0.25 {
            // Pointing at (or away from) the viewer: a dot, or a ring if it points away.
            if axis.dot(forward) < 0.0 {
                c.disc(origin, 2.5 * half_w, color);
            } else {
                c.ring(origin, 3.0 * half_w, half_w * 0.7, color);
            }
            let at = origin + DVec2::new(0.35 * len, -0.35 * len);
            letter(&mut c, name, at, font, color);
            continue;
        }
        c.segment(origin, tip, half_w, color);
        let dir = s.normalize();
        let side = DVec2::new(-dir.y, dir.x);
        let head = 0.28 * len;
        c.segment(tip, tip - dir * head + side * head * 0.5, half_w, color);
        c.segment(tip, tip - dir * head - side * head * 0.5, half_w, color);
        let at = tip + dir * (0.25 * len + 3.5 * font);
        letter(&mut c, name, at, font, color);
    }
}

/// A letter centred at `at`, each font pixel `scale` image pixels.
fn letter(c: &mut Canvas, name: &str, at: DVec2, scale: f64, color: [u8; 3]) {
    let x0 = (at.x - 0.5 * GLYPH_W as f64 * scale).round() as i64;
    let y0 = (at.y - 0.5 * GLYPH_H as f64 * scale).round() as i64;
    c.text(x0, y0, name, scale as u32, color);
}
