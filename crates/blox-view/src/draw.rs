//! 2D marks drawn over rendered frames for the build instructions: an outline around
//! one instance (from the id buffer, so it follows the exact silhouette) and a
//! downward arrow pointing at where a block goes, drawn with blox-render's
//! [`blox_render::draw`].

use blox_render::Frame;
use blox_render::draw::Canvas;
use glam::DVec2;

/// Red of the instruction marks (outline and arrow).
pub const MARK_RED: [u8; 3] = [215, 25, 32];

/// Paints the pixels of instance `id` that lie within `width` pixels of its
/// silhouette's edge (inside or outside). Returns how many pixels were painted.
pub fn outline(frame: &mut Frame, id: u32, width: u32, color: [u8; 3]) -> usize {
    let (w, h) = (frame.width as i64, frame.height as i64);
    if frame.ids.len() != (w * h) as usize {
        return 0;
    }
    let is = |x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w && y < h && frame.ids[(y * w + x) as usize] == id
    };
    let r = width as i64;
    // Only the instance's bounding box (grown by r) can hold edge pixels.
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, -1i64, -1i64);
    for (k, &i) in frame.ids.iter().enumerate() {
        if i == id {
            let (x, y) = (k as i64 % w, k as i64 / w);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    let mut paint: Vec<(i64, i64)> = Vec::new();
    for y in (y0 - r).max(0)..=(y1 + r).min(h - 1) {
        for x in (x0 - r).max(0)..=(x1 + r).min(w - 1) {
            let inside = is(x, y);
            // An edge pixel: within r of a pixel on the other side of the silhouette.
            let edge = (-r..=r).any(|dy| {
                (-r..=r).any(|dx| dx * dx + dy * dy <= r * r && is(x + dx, y + dy) != inside)
            });
            if edge {
                paint.push((x, y));
            }
        }
    }
    let mut c = Canvas::of_frame(frame);
    for &(x, y) in &paint {
        c.put(x, y, color);
    }
    paint.len()
}

/// A downward arrow whose tip is at `tip` (pixels), `length` pixels long, kept inside
/// the image (a tip near the top edge gets a shorter arrow).
pub fn arrow_down(frame: &mut Frame, tip: DVec2, length: f64, color: [u8; 3]) {
    let tail_y = (tip.y - length).max(2.0);
    let len = tip.y - tail_y;
    if len < 4.0 {
        return;
    }
    let head = (0.35 * len).clamp(4.0, 18.0);
    let half_w = (0.045 * length).clamp(1.0, 3.0);
    let mut c = Canvas::of_frame(frame);
    c.segment(
        DVec2::new(tip.x, tail_y),
        DVec2::new(tip.x, tip.y - head * 0.8),
        half_w,
        color,
    );
    c.triangle(
        [
            tip,
            DVec2::new(tip.x - head * 0.6, tip.y - head),
            DVec2::new(tip.x + head * 0.6, tip.y - head),
        ],
        color,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outline_rings_the_silhouette_and_leaves_the_middle() {
        let mut f = Frame::filled(40, 40, [255; 3]);
        for y in 10..30 {
            for x in 10..30 {
                f.ids[y * 40 + x] = 7;
            }
        }
        let n = outline(&mut f, 7, 2, MARK_RED);
        assert!(n > 0);
        assert_eq!(f.rgb_at(10, 20), Some(MARK_RED), "edge painted");
        assert_eq!(f.rgb_at(20, 20), Some([255; 3]), "middle untouched");
        assert_eq!(f.rgb_at(2, 2), Some([255; 3]), "far outside untouched");
    }

    #[test]
    fn arrow_points_down_at_its_tip() {
        let mut f = Frame::filled(60, 60, [255; 3]);
        arrow_down(&mut f, DVec2::new(30.0, 50.0), 30.0, MARK_RED);
        let red = |x, y| f.rgb_at(x, y).unwrap()[1] < 128;
        assert!(red(30, 48), "near the tip");
        assert!(red(30, 25), "the shaft");
        assert!(!red(30, 55), "nothing below the tip");
        // The head is wider than the shaft.
        assert!(red(27, 44) && !red(27, 25));
    }
}
