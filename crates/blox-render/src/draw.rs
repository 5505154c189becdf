//! The one place pictures are drawn in 2D: a 5x7 bitmap font (capitals, digits,
//! common punctuation; lower case is drawn as capitals) with text at any integer
//! scale (also turned 90 degrees), filled and outlined rectangles, anti-aliased
//! segments, discs, rings and triangles, and alpha blending, on any RGB8 buffer
//! ([`Canvas::new`]), a [`Frame`] or an `image::RgbImage`.
//!
//! Everything clips to the picture and skips non-finite coordinates, so callers can
//! hand it projected points straight from user data.

use crate::frame::Frame;
use glam::DVec2;
use image::RgbImage;

/// Glyph cell: 5 columns, 7 rows; text advances 6 columns a character.
pub const GLYPH_W: u32 = 5;
pub const GLYPH_H: u32 = 7;
pub const ADVANCE: u32 = 6;

/// Coordinates farther out than this are not drawn: a point projected from behind a
/// camera can land billions of pixels away, and walking to it would take forever.
const FAR: f64 = 1e5;

/// Rows of a glyph, `#` = ink. `None`: not in the font (drawn as `?`).
fn glyph(c: char) -> Option<[&'static str; 7]> {
    let c = c.to_ascii_uppercase();
    Some(match c {
        'A' => [
            " ### ", "#   #", "#   #", "#####", "#   #", "#   #", "#   #",
        ],
        'B' => [
            "#### ", "#   #", "#   #", "#### ", "#   #", "#   #", "#### ",
        ],
        'C' => [
            " ### ", "#   #", "#    ", "#    ", "#    ", "#   #", " ### ",
        ],
        'D' => [
            "#### ", "#   #", "#   #", "#   #", "#   #", "#   #", "#### ",
        ],
        'E' => [
            "#####", "#    ", "#    ", "#### ", "#    ", "#    ", "#####",
        ],
        'F' => [
            "#####", "#    ", "#    ", "#### ", "#    ", "#    ", "#    ",
        ],
        'G' => [
            " ### ", "#   #", "#    ", "# ###", "#   #", "#   #", " ####",
        ],
        'H' => [
            "#   #", "#   #", "#   #", "#####", "#   #", "#   #", "#   #",
        ],
        'I' => [
            " ### ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ",
        ],
        'J' => [
            "  ###", "   # ", "   # ", "   # ", "   # ", "#  # ", " ##  ",
        ],
        'K' => [
            "#   #", "#  # ", "# #  ", "##   ", "# #  ", "#  # ", "#   #",
        ],
        'L' => [
            "#    ", "#    ", "#    ", "#    ", "#    ", "#    ", "#####",
        ],
        'M' => [
            "#   #", "## ##", "# # #", "# # #", "#   #", "#   #", "#   #",
        ],
        'N' => [
            "#   #", "#   #", "##  #", "# # #", "#  ##", "#   #", "#   #",
        ],
        'O' => [
            " ### ", "#   #", "#   #", "#   #", "#   #", "#   #", " ### ",
        ],
        'P' => [
            "#### ", "#   #", "#   #", "#### ", "#    ", "#    ", "#    ",
        ],
        'Q' => [
            " ### ", "#   #", "#   #", "#   #", "# # #", "#  # ", " ## #",
        ],
        'R' => [
            "#### ", "#   #", "#   #", "#### ", "# #  ", "#  # ", "#   #",
        ],
        'S' => [
            " ####", "#    ", "#    ", " ### ", "    #", "    #", "#### ",
        ],
        'T' => [
            "#####", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ",
        ],
        'U' => [
            "#   #", "#   #", "#   #", "#   #", "#   #", "#   #", " ### ",
        ],
        'V' => [
            "#   #", "#   #", "#   #", "#   #", "#   #", " # # ", "  #  ",
        ],
        'W' => [
            "#   #", "#   #", "#   #", "# # #", "# # #", "# # #", " # # ",
        ],
        'X' => [
            "#   #", "#   #", " # # ", "  #  ", " # # ", "#   #", "#   #",
        ],
        'Y' => [
            "#   #", "#   #", " # # ", "  #  ", "  #  ", "  #  ", "  #  ",
        ],
        'Z' => [
            "#####", "    #", "   # ", "  #  ", " #   ", "#    ", "#####",
        ],
        '0' => [
            " ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### ",
        ],
        '1' => [
            "  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ",
        ],
        '2' => [
            " ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####",
        ],
        '3' => [
            "#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### ",
        ],
        '4' => [
            "   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # ",
        ],
        '5' => [
            "#####", "#    ", "#### ", "    #", "    #", "#   #", " ### ",
        ],
        '6' => [
            "  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### ",
        ],
        '7' => [
            "#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   ",
        ],
        '8' => [
            " ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### ",
        ],
        '9' => [
            " ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  ",
        ],
        ' ' => ["     "; 7],
        '.' => [
            "     ", "     ", "     ", "     ", "     ", " ##  ", " ##  ",
        ],
        ',' => [
            "     ", "     ", "     ", "     ", " ##  ", "  #  ", " #   ",
        ],
        '-' => [
            "     ", "     ", "     ", " ### ", "     ", "     ", "     ",
        ],
        '_' => [
            "     ", "     ", "     ", "     ", "     ", "     ", "#####",
        ],
        ':' => [
            "     ", " ##  ", " ##  ", "     ", " ##  ", " ##  ", "     ",
        ],
        ';' => [
            "     ", " ##  ", " ##  ", "     ", " ##  ", "  #  ", " #   ",
        ],
        '(' => [
            "   # ", "  #  ", " #   ", " #   ", " #   ", "  #  ", "   # ",
        ],
        ')' => [
            " #   ", "  #  ", "   # ", "   # ", "   # ", "  #  ", " #   ",
        ],
        '[' => [
            " ### ", " #   ", " #   ", " #   ", " #   ", " #   ", " ### ",
        ],
        ']' => [
            " ### ", "   # ", "   # ", "   # ", "   # ", "   # ", " ### ",
        ],
        '%' => [
            "##   ", "##  #", "   # ", "  #  ", " #   ", "#  ##", "   ##",
        ],
        '/' => [
            "    #", "    #", "   # ", "  #  ", " #   ", "#    ", "#    ",
        ],
        '\'' => [
            "  #  ", "  #  ", " #   ", "     ", "     ", "     ", "     ",
        ],
        '"' => [
            " # # ", " # # ", "     ", "     ", "     ", "     ", "     ",
        ],
        '!' => [
            "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", "     ", "  #  ",
        ],
        '?' => [
            " ### ", "#   #", "    #", "   # ", "  #  ", "     ", "  #  ",
        ],
        '+' => [
            "     ", "  #  ", "  #  ", "#####", "  #  ", "  #  ", "     ",
        ],
        '=' => [
            "     ", "     ", "#####", "     ", "#####", "     ", "     ",
        ],
        '#' => [
            " # # ", " # # ", "#####", " # # ", "#####", " # # ", " # # ",
        ],
        '&' => [
            " ##  ", "#  # ", "# #  ", " #   ", "# # #", "#  # ", " ## #",
        ],
        '*' => [
            "     ", "  #  ", "# # #", " ### ", "# # #", "  #  ", "     ",
        ],
        '<' => [
            "   # ", "  #  ", " #   ", "#    ", " #   ", "  #  ", "   # ",
        ],
        '>' => [
            " #   ", "  #  ", "   # ", "    #", "   # ", "  #  ", " #   ",
        ],
        _ => return None,
    })
}

/// Width in pixels of `text` at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().count() as u32;
    if n == 0 { 0 } else { (n * ADVANCE - 1) * scale }
}

/// `text` cut to at most `max_px` wide at `scale`, with a trailing "." when cut.
pub fn fit_text(text: &str, scale: u32, max_px: u32) -> String {
    if text_width(text, scale) <= max_px {
        return text.to_owned();
    }
    let fits = ((max_px / scale.max(1) + 1) / ADVANCE).max(1) as usize;
    let mut s: String = text.chars().take(fits.saturating_sub(1)).collect();
    s.push('.');
    s
}

/// `a` of `over` on top of `under` (a in 0-1, clamped), rounded.
pub fn blend_color(under: [u8; 3], over: [u8; 3], a: f64) -> [u8; 3] {
    let a = a.clamp(0.0, 1.0);
    let mut out = under;
    for (c, &t) in out.iter_mut().zip(&over) {
        *c = (*c as f64 * (1.0 - a) + t as f64 * a + 0.5) as u8;
    }
    out
}

/// An RGB8 picture being drawn on, row-major, three bytes a pixel.
pub struct Canvas<'a> {
    rgb: &'a mut [u8],
    width: u32,
    height: u32,
}

impl<'a> Canvas<'a> {
    /// Draws into `rgb` as a `width` x `height` picture. A buffer shorter than that
    /// is drawn on as far as its whole rows go.
    pub fn new(rgb: &'a mut [u8], width: u32, height: u32) -> Canvas<'a> {
        let rows = if width == 0 {
            0
        } else {
            (rgb.len() / (3 * width as usize)).min(height as usize) as u32
        };
        Canvas {
            rgb,
            width,
            height: rows,
        }
    }

    /// Draws into a frame's colour image.
    pub fn of_frame(frame: &'a mut Frame) -> Canvas<'a> {
        Canvas::new(&mut frame.rgb, frame.width, frame.height)
    }

    /// Draws into an `image::RgbImage`.
    pub fn of_image(img: &'a mut RgbImage) -> Canvas<'a> {
        let (w, h) = img.dimensions();
        Canvas::new(img, w, h)
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        (x >= 0 && y >= 0 && x < self.width as i64 && y < self.height as i64)
            .then(|| 3 * (y as usize * self.width as usize + x as usize))
    }

    /// The colour at (x, y), `None` outside the picture.
    pub fn get(&self, x: i64, y: i64) -> Option<[u8; 3]> {
        self.index(x, y)
            .map(|k| [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]])
    }

    /// One pixel; outside the picture nothing happens.
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if let Some(k) = self.index(x, y) {
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    /// Blends `c` into pixel (x, y) with coverage `a` (0-1; 0 or less leaves it).
    pub fn blend(&mut self, x: i64, y: i64, c: [u8; 3], a: f64) {
        if a <= 0.0 || a.is_nan() {
            return;
        }
        if let Some(under) = self.get(x, y) {
            self.put(x, y, blend_color(under, c, a));
        }
    }

    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        for yy in y.max(0)..y.saturating_add(h).min(self.height as i64) {
            for xx in x.max(0)..x.saturating_add(w).min(self.width as i64) {
                self.put(xx, yy, c);
            }
        }
    }

    /// The outline of a rectangle, `t` pixels thick, inside `x..x+w`, `y..y+h`.
    pub fn stroke_rect(&mut self, x: i64, y: i64, w: i64, h: i64, t: i64, c: [u8; 3]) {
        self.fill_rect(x, y, w, t, c);
        self.fill_rect(x, y + h - t, w, t, c);
        self.fill_rect(x, y, t, h, c);
        self.fill_rect(x + w - t, y, t, h, c);
    }

    /// Visits the pixels of the box `lo..hi` that are in the picture, giving each its
    /// centre. Boxes with non-finite or far-off corners are skipped.
    fn for_pixels(&mut self, lo: DVec2, hi: DVec2, mut f: impl FnMut(&mut Self, i64, i64, DVec2)) {
        let ok = |p: DVec2| p.is_finite() && p.abs().max_element() < FAR;
        if !ok(lo) || !ok(hi) {
            return;
        }
        let (x0, x1) = (
            (lo.x.floor() as i64).max(0),
            (hi.x.ceil() as i64).min(self.width as i64 - 1),
        );
        let (y0, y1) = (
            (lo.y.floor() as i64).max(0),
            (hi.y.ceil() as i64).min(self.height as i64 - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                f(self, x, y, DVec2::new(x as f64, y as f64));
            }
        }
    }

    /// An anti-aliased segment from `a` to `b`, `half_w` pixels each side of it.
    pub fn segment(&mut self, a: DVec2, b: DVec2, half_w: f64, c: [u8; 3]) {
        let pad = DVec2::splat(half_w + 1.0);
        let ab = b - a;
        let l2 = ab.length_squared().max(1e-12);
        self.for_pixels(a.min(b) - pad, a.max(b) + pad, |cv, x, y, p| {
            let t = ((p - a).dot(ab) / l2).clamp(0.0, 1.0);
            let d = (p - (a + ab * t)).length();
            cv.blend(x, y, c, half_w + 0.5 - d);
        });
    }

    /// An anti-aliased filled disc.
    pub fn disc(&mut self, centre: DVec2, r: f64, c: [u8; 3]) {
        let e = DVec2::splat(r + 1.0);
        self.for_pixels(centre - e, centre + e, |cv, x, y, p| {
            cv.blend(x, y, c, r + 0.5 - (p - centre).length())
        });
    }

    /// An anti-aliased ring of radius `r`, `half_w` pixels each side of it.
    pub fn ring(&mut self, centre: DVec2, r: f64, half_w: f64, c: [u8; 3]) {
        let e = DVec2::splat(r + half_w + 1.0);
        self.for_pixels(centre - e, centre + e, |cv, x, y, p| {
            cv.blend(x, y, c, half_w + 0.5 - ((p - centre).length() - r).abs())
        });
    }

    /// A filled triangle with anti-aliased edges (either winding).
    pub fn triangle(&mut self, p: [DVec2; 3], c: [u8; 3]) {
        let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        // A degenerate (or NaN) triangle covers nothing.
        if area.is_nan() || area.abs() < 1e-9 {
            return;
        }
        let lo = p[0].min(p[1]).min(p[2]) - DVec2::ONE;
        let hi = p[0].max(p[1]).max(p[2]) + DVec2::ONE;
        self.for_pixels(lo, hi, |cv, x, y, q| {
            // Signed distance to each edge, positive inside.
            let mut cover = f64::INFINITY;
            for k in 0..3 {
                let (a, b) = (p[k], p[(k + 1) % 3]);
                let e = b - a;
                let d = e.perp_dot(q - a) / e.length() * area.signum();
                cover = cover.min(d + 0.5);
            }
            cv.blend(x, y, c, cover.clamp(0.0, 1.0));
        });
    }

    /// Text with its top-left corner at (x, y), each font pixel `scale` pixels.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: u32, c: [u8; 3]) {
        self.text_any(x, y, text, scale, c, false);
    }

    /// Text centred on `cx`.
    pub fn text_centered(&mut self, cx: i64, y: i64, text: &str, scale: u32, c: [u8; 3]) {
        self.text(cx - text_width(text, scale) as i64 / 2, y, text, scale, c);
    }

    /// Text turned 90 degrees counter-clockwise (read from bottom to top), its
    /// baseline's start at (x, y): the text runs upwards from y.
    pub fn text_up(&mut self, x: i64, y: i64, text: &str, scale: u32, c: [u8; 3]) {
        self.text_any(x, y, text, scale, c, true);
    }

    fn text_any(&mut self, x: i64, y: i64, text: &str, scale: u32, c: [u8; 3], up: bool) {
        let s = scale as i64;
        for (k, ch) in text.chars().enumerate() {
            let Some(rows) = glyph(ch).or_else(|| glyph('?')) else {
                continue;
            };
            let ox = k as i64 * ADVANCE as i64 * s;
            for (ry, row) in rows.iter().enumerate() {
                for (rx, px) in row.bytes().enumerate() {
                    if px != b'#' {
                        continue;
                    }
                    let (gx, gy) = (ox + rx as i64 * s, ry as i64 * s);
                    if up {
                        // (gx, gy) -> (gy, -gx): the glyph's top faces left.
                        self.fill_rect(x + gy, y - gx - s, s, s, c);
                    } else {
                        self.fill_rect(x + gx, y + gy, s, s, c);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ink_box(c: &Canvas, bg: [u8; 3]) -> Option<(i64, i64, i64, i64)> {
        let mut b: Option<(i64, i64, i64, i64)> = None;
        for y in 0..c.height() as i64 {
            for x in 0..c.width() as i64 {
                if c.get(x, y) != Some(bg) {
                    b = Some(match b {
                        None => (x, y, x, y),
                        Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
                    });
                }
            }
        }
        b
    }

    #[test]
    fn every_glyph_is_5x7_and_the_alphabet_is_there() {
        for c in (' '..='~').filter(|c| glyph(*c).is_some()) {
            for row in glyph(c).unwrap() {
                assert_eq!(row.len(), GLYPH_W as usize, "{c:?}");
            }
        }
        for c in ('A'..='Z').chain('a'..='z').chain('0'..='9') {
            assert!(glyph(c).is_some(), "{c}");
        }
        // Distinct capitals and digits (no copy-paste slips), O and 0 included.
        let all: Vec<[&str; 7]> = ('A'..='Z')
            .chain('0'..='9')
            .map(|c| glyph(c).unwrap())
            .collect();
        for i in 0..all.len() {
            for j in i + 1..all.len() {
                assert_ne!(all[i], all[j], "glyphs {i} and {j}");
            }
        }
    }

    #[test]
    fn text_ink_fills_its_cell_and_lands_where_asked() {
        let mut buf = vec![255; 3 * 80 * 30];
        let mut c = Canvas::new(&mut buf, 80, 30);
        c.text(4, 3, "HM", 2, [0; 3]);
        // H and M touch all four sides of their cells: the ink box is the text box.
        assert_eq!(
            ink_box(&c, [255; 3]),
            Some((
                4,
                3,
                4 + text_width("HM", 2) as i64 - 1,
                3 + 2 * GLYPH_H as i64 - 1
            ))
        );
        assert_eq!(text_width("ab", 1), 11);
        assert_eq!(fit_text("giraffe", 1, 20), "gi.");
        // Characters not in the font are drawn as '?', not skipped.
        let mut q = vec![255; 3 * 20 * 10];
        let mut c = Canvas::new(&mut q, 20, 10);
        c.text(0, 0, "\u{e9}", 1, [0; 3]);
        assert!(ink_box(&c, [255; 3]).is_some());

        let mut u = RgbImage::from_pixel(20, 40, image::Rgb([255; 3]));
        let mut c = Canvas::of_image(&mut u);
        c.text_up(2, 38, "L", 1, [0; 3]);
        // L's vertical stroke (column 0) becomes the bottom row of the turned glyph.
        assert_eq!(c.get(2, 37), Some([0; 3]));
        assert_eq!(c.get(8, 37), Some([0; 3]));
        assert_eq!(ink_box(&c, [255; 3]), Some((2, 33, 8, 37)));
    }

    #[test]
    fn a_segment_touches_both_ends_and_not_beyond() {
        let mut f = Frame::filled(40, 40, [255; 3]);
        let mut c = Canvas::of_frame(&mut f);
        c.segment(DVec2::new(5.0, 5.0), DVec2::new(30.0, 20.0), 1.0, [0; 3]);
        assert_eq!(c.get(5, 5), Some([0; 3]));
        assert_eq!(c.get(30, 20), Some([0; 3]));
        assert_eq!(c.get(33, 22), Some([255; 3]));
        assert_eq!(c.get(20, 30), Some([255; 3]));
    }

    #[test]
    fn far_or_non_finite_shapes_draw_nothing_and_do_not_hang() {
        let mut f = Frame::filled(10, 10, [255; 3]);
        let mut c = Canvas::of_frame(&mut f);
        c.segment(DVec2::new(f64::NAN, 0.0), DVec2::new(5.0, 5.0), 1.0, [0; 3]);
        c.segment(DVec2::new(-1e12, 0.0), DVec2::new(5.0, 5.0), 1.0, [0; 3]);
        c.disc(DVec2::new(f64::INFINITY, 1.0), 3.0, [0; 3]);
        c.triangle([DVec2::ZERO, DVec2::ONE, DVec2::new(2.0, 2.0)], [0; 3]);
        c.fill_rect(i64::MAX - 1, 0, i64::MAX, 3, [0; 3]);
        assert_eq!(ink_box(&c, [255; 3]), None);
        // A buffer shorter than its size says is drawn on only where it has rows.
        let mut short = vec![0; 3 * 10 * 2 + 5];
        let mut c = Canvas::new(&mut short, 10, 10);
        assert_eq!(c.height(), 2);
        c.fill_rect(0, 0, 10, 10, [9; 3]);
        assert_eq!(short[3 * 10 * 2 - 1], 9);
        assert_eq!(short[3 * 10 * 2], 0);
    }

    #[test]
    fn blend_mixes_by_coverage() {
        assert_eq!(blend_color([0; 3], [200, 100, 50], 0.5), [100, 50, 25]);
        assert_eq!(blend_color([10; 3], [200; 3], 0.0), [10; 3]);
        assert_eq!(blend_color([10; 3], [200; 3], 7.0), [200; 3]);
        let mut f = Frame::filled(2, 1, [100; 3]);
        let mut c = Canvas::of_frame(&mut f);
        c.blend(0, 0, [200; 3], 0.25);
        c.blend(1, 0, [200; 3], -1.0);
        c.blend(5, 0, [200; 3], 1.0);
        assert_eq!(c.get(0, 0), Some([125; 3]));
        assert_eq!(c.get(1, 0), Some([100; 3]));
    }
}
