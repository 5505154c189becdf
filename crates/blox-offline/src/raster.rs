//! Silhouettes: an icon rasterised to an occupancy mask (side view, x right, z up),
//! cleaned so that it is the outline a block model can aim for.
//!
//! The icon body is drawn with resvg (currentColor as black), cropped to what it
//! covers, then: thin cuts closed (a morphological closing of about 1% of its size:
//! the white detail lines of game-icons would otherwise split a shape into slivers),
//! specks dropped, and small enclosed holes filled (an eye, a window: no block can
//! show them). Large holes, and every opening that reaches the border (the space
//! under a table), stay. Colours are kept per pixel when the icon has them.

use crate::OfflineError;
use crate::icon::{Attribution, Icon, IconData};
use resvg::{tiny_skia, usvg};

/// Pixels along the longer side of a silhouette raster.
pub const DEFAULT_LONG_SIDE_PX: u32 = 400;

/// An occupancy mask with optional colours. Row 0 is the top; the bottom row sits
/// on the table.
#[derive(Clone, Debug)]
pub struct Silhouette {
    pub width: usize,
    pub height: usize,
    pub mask: Vec<bool>,
    /// sRGB per pixel, when the icon has colours of its own (not one ink).
    pub colors: Option<Vec<[u8; 3]>>,
    /// Millimetres per pixel when the scale is fixed (the block font); else the fit
    /// chooses it.
    pub fixed_mm_per_px: Option<f64>,
    pub attribution: Attribution,
    /// What it shows ("giraffe", "letter U").
    pub label: String,
}

impl Silhouette {
    pub fn area_px(&self) -> usize {
        self.mask.iter().filter(|&&m| m).count()
    }
    pub fn at(&self, x: usize, y: usize) -> bool {
        self.mask[y * self.width + x]
    }
    /// Filled fraction of the bounding box.
    pub fn fill(&self) -> f64 {
        self.area_px() as f64 / (self.width * self.height).max(1) as f64
    }
    /// IoU of the mask with its mirror image (1: left-right symmetric).
    pub fn mirror_iou(&self) -> f64 {
        let (mut both, mut either) = (0usize, 0usize);
        for y in 0..self.height {
            let row = &self.mask[y * self.width..(y + 1) * self.width];
            for (u, &m) in row.iter().enumerate() {
                let n = row[self.width - 1 - u];
                both += (m && n) as usize;
                either += (m || n) as usize;
            }
        }
        both as f64 / either.max(1) as f64
    }

    /// The same silhouette mirrored left-right.
    pub fn mirrored(&self) -> Silhouette {
        let mut s = self.clone();
        for y in 0..self.height {
            let row = y * self.width;
            s.mask[row..row + self.width].reverse();
            if let Some(c) = &mut s.colors {
                c[row..row + self.width].reverse();
            }
        }
        s
    }
}

/// An RGBA raster: alpha 0-1 and un-premultiplied colour.
struct Rgba {
    w: usize,
    h: usize,
    alpha: Vec<f32>,
    rgb: Vec<[u8; 3]>,
}

fn svg_for(d: &IconData, view: [f64; 4], px: (u32, u32)) -> String {
    let body = d.body.replace("currentColor", "#000000");
    let (l, t, w, h) = (d.left, d.top, d.width, d.height);
    let (cx, cy) = (l + w / 2.0, t + h / 2.0);
    let mut tf = Vec::new();
    if d.rotate != 0 {
        tf.push(format!("rotate({} {cx} {cy})", 90 * d.rotate as u32));
    }
    if d.h_flip {
        tf.push(format!("translate({} 0) scale(-1 1)", 2.0 * l + w));
    }
    if d.v_flip {
        tf.push(format!("translate(0 {}) scale(1 -1)", 2.0 * t + h));
    }
    let inner = if tf.is_empty() {
        body
    } else {
        format!("<g transform=\"{}\">{body}</g>", tf.join(" "))
    };
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" \
         viewBox=\"{} {} {} {}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"none\">{inner}</svg>",
        view[0], view[1], view[2], view[3], px.0, px.1
    )
}

fn render(d: &IconData, view: [f64; 4], px: (u32, u32)) -> Result<Rgba, OfflineError> {
    let svg = svg_for(d, view, px);
    let tree = usvg::Tree::from_str(&svg, &usvg::Options::default()).map_err(OfflineError::Svg)?;
    let mut pm = tiny_skia::Pixmap::new(px.0, px.1).ok_or(OfflineError::EmptyRaster)?;
    resvg::render(&tree, tiny_skia::Transform::identity(), &mut pm.as_mut());
    let n = (px.0 * px.1) as usize;
    let mut alpha = Vec::with_capacity(n);
    let mut rgb = Vec::with_capacity(n);
    for p in pm.pixels() {
        let c = p.demultiply();
        alpha.push(c.alpha() as f32 / 255.0);
        rgb.push([c.red(), c.green(), c.blue()]);
    }
    Ok(Rgba {
        w: px.0 as usize,
        h: px.1 as usize,
        alpha,
        rgb,
    })
}

/// Bounding box `[x0, y0, x1, y1)` of the set pixels, `None` if there are none.
fn bbox(w: usize, h: usize, on: impl Fn(usize, usize) -> bool) -> Option<[usize; 4]> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if on(x, y) {
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x + 1);
                y1 = y1.max(y + 1);
            }
        }
    }
    (x0 != usize::MAX).then_some([x0, y0, x1, y1])
}

/// Rasterises `icon` to a cleaned silhouette `long_side` pixels on its longer side.
pub fn silhouette_of(icon: &Icon, label: &str, long_side: u32) -> Result<Silhouette, OfflineError> {
    let d = &icon.data;
    let (vw, vh) = if d.rotate % 2 == 1 {
        (d.height, d.width)
    } else {
        (d.width, d.height)
    };
    if !(vw > 0.0 && vh > 0.0) {
        return Err(OfflineError::EmptyViewBox(icon.attribution.source.clone()));
    }
    let view = [
        d.left + (d.width - vw) / 2.0,
        d.top + (d.height - vh) / 2.0,
        vw,
        vh,
    ];
    // First pass: find what the icon covers in its viewBox.
    let probe = 512.0;
    let k = probe / vw.max(vh);
    let pw = ((vw * k).round() as u32).max(1);
    let ph = ((vh * k).round() as u32).max(1);
    let first = render(d, view, (pw, ph))?;
    let Some([x0, y0, x1, y1]) = bbox(first.w, first.h, |x, y| first.alpha[y * first.w + x] >= 0.5)
    else {
        return Err(OfflineError::DrawsNothing(icon.attribution.source.clone()));
    };
    // Second pass: just the covered part, at the requested resolution (one pixel of
    // slack on each side, since the probe's pixels are coarse).
    let upx = vw / pw as f64;
    let upy = vh / ph as f64;
    let bx = view[0] + (x0 as f64 - 1.0).max(0.0) * upx;
    let by = view[1] + (y0 as f64 - 1.0).max(0.0) * upy;
    let bw = ((x1 as f64 + 1.0).min(pw as f64) * upx + view[0]) - bx;
    let bh = ((y1 as f64 + 1.0).min(ph as f64) * upy + view[1]) - by;
    let s = long_side as f64 / bw.max(bh);
    let w = ((bw * s).round() as u32).max(1);
    let h = ((bh * s).round() as u32).max(1);
    let img = render(d, [bx, by, bw, bh], (w, h))?;
    let drawn: Vec<bool> = img.alpha.iter().map(|&a| a >= 0.5).collect();
    let (w, h) = (img.w, img.h);
    let mask = clean(&drawn, w, h);
    let colors =
        has_own_colours(&drawn, &img.rgb).then(|| fill_colours(w, h, &drawn, &img.rgb, &mask));
    crop(Silhouette {
        width: w,
        height: h,
        mask,
        colors,
        fixed_mm_per_px: None,
        attribution: icon.attribution.clone(),
        label: label.to_owned(),
    })
    .ok_or_else(|| OfflineError::NothingLeft(icon.attribution.source.clone()))
}

/// The cleaning every silhouette gets, icon or picture (`drawn`: what it covers,
/// `w` x `h`, row-major): thin cuts closed (radius 1% of the longer side), specks
/// below 1% of the area dropped, enclosed holes below 2% of the raster filled.
pub(crate) fn clean(drawn: &[bool], w: usize, h: usize) -> Vec<bool> {
    let r = ((w.max(h) as f64 * 0.01).round() as usize).max(1);
    let mut mask = close(drawn, w, h, r);
    drop_specks(&mut mask, w, h, 0.01);
    fill_small_holes(&mut mask, w, h, 0.02);
    mask
}

/// Whether the drawn pixels have colours of their own: more than 15% of them are
/// not the one dark ink (an icon's black, a silhouette's fill).
pub(crate) fn has_own_colours(drawn: &[bool], rgb: &[[u8; 3]]) -> bool {
    let (mut n, mut coloured) = (0usize, 0usize);
    for (&d, c) in drawn.iter().zip(rgb) {
        if d {
            n += 1;
            coloured += (c.iter().copied().max().unwrap_or(0) > 60) as usize;
        }
    }
    n > 0 && coloured as f64 > 0.15 * n as f64
}

/// Colours of the mask's pixels: the source's own where it is drawn, else the
/// nearest drawn pixel's along the row (filled holes and closed cuts get their
/// neighbours').
pub(crate) fn fill_colours(
    w: usize,
    h: usize,
    drawn: &[bool],
    rgb: &[[u8; 3]],
    mask: &[bool],
) -> Vec<[u8; 3]> {
    let mut out = vec![[255, 255, 255]; w * h];
    for y in 0..h {
        let row = y * w;
        let mut last: Option<[u8; 3]> = None;
        for x in 0..w {
            let i = row + x;
            if drawn[i] {
                last = Some(rgb[i]);
            }
            if mask[i] {
                out[i] = if drawn[i] {
                    rgb[i]
                } else {
                    last.unwrap_or([128, 128, 128])
                };
            }
        }
    }
    out
}

/// Crops to the mask's bounding box (bottom row = table).
pub fn crop(s: Silhouette) -> Option<Silhouette> {
    let [x0, y0, x1, y1] = bbox(s.width, s.height, |x, y| s.mask[y * s.width + x])?;
    if [x0, y0, x1, y1] == [0, 0, s.width, s.height] {
        return Some(s);
    }
    let (w, h) = (x1 - x0, y1 - y0);
    let mut mask = Vec::with_capacity(w * h);
    let mut colors = s.colors.as_ref().map(|_| Vec::with_capacity(w * h));
    for y in y0..y1 {
        for x in x0..x1 {
            mask.push(s.mask[y * s.width + x]);
            if let (Some(c), Some(src)) = (colors.as_mut(), s.colors.as_ref()) {
                c.push(src[y * s.width + x]);
            }
        }
    }
    Some(Silhouette {
        width: w,
        height: h,
        mask,
        colors,
        ..s
    })
}

/// Max (dilate) or min (erode) over a (2r+1)-square, separably.
pub(crate) fn morph(m: &[bool], w: usize, h: usize, r: usize, dilate: bool) -> Vec<bool> {
    let pass = |src: &[bool], horizontal: bool| -> Vec<bool> {
        let mut out = vec![false; w * h];
        let (n_lines, len) = if horizontal { (h, w) } else { (w, h) };
        for line in 0..n_lines {
            let idx = |k: usize| {
                if horizontal {
                    line * w + k
                } else {
                    k * w + line
                }
            };
            // Prefix counts of set pixels along the line.
            let mut pre = vec![0u32; len + 1];
            for k in 0..len {
                pre[k + 1] = pre[k] + src[idx(k)] as u32;
            }
            for k in 0..len {
                let a = k.saturating_sub(r);
                let b = (k + r + 1).min(len);
                let set = pre[b] - pre[a];
                // Outside the raster counts as empty for both operations.
                let full = (2 * r + 1) as u32;
                out[idx(k)] = if dilate { set > 0 } else { set == full };
            }
        }
        out
    };
    let a = pass(m, true);
    pass(&a, false)
}

/// Morphological closing: thin gaps (up to about 2r pixels) are filled.
pub fn close(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    // Pad so that the erosion does not eat shapes that touch the border.
    let (pw, ph) = (w + 2 * r, h + 2 * r);
    let mut p = vec![false; pw * ph];
    for y in 0..h {
        for x in 0..w {
            p[(y + r) * pw + x + r] = m[y * w + x];
        }
    }
    let d = morph(&p, pw, ph, r, true);
    let e = morph(&d, pw, ph, r, false);
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = e[(y + r) * pw + x + r] || m[y * w + x];
        }
    }
    out
}

/// 4-connected components of pixels equal to `value`: (label per pixel, sizes,
/// whether each touches the border).
pub(crate) fn components(
    m: &[bool],
    w: usize,
    h: usize,
    value: bool,
) -> (Vec<u32>, Vec<usize>, Vec<bool>) {
    let mut label = vec![u32::MAX; w * h];
    let mut sizes = Vec::new();
    let mut border = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if m[start] != value || label[start] != u32::MAX {
            continue;
        }
        let id = sizes.len() as u32;
        let (mut size, mut touches) = (0, false);
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = (i % w, i / w);
            if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                touches = true;
            }
            let mut visit = |j: usize| {
                if m[j] == value && label[j] == u32::MAX {
                    label[j] = id;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        sizes.push(size);
        border.push(touches);
    }
    (label, sizes, border)
}

/// Removes filled components smaller than `fraction` of all filled pixels.
pub(crate) fn drop_specks(m: &mut [bool], w: usize, h: usize, fraction: f64) {
    let total = m.iter().filter(|&&v| v).count() as f64;
    let (label, sizes, _) = components(m, w, h, true);
    for i in 0..w * h {
        if m[i] && (sizes[label[i] as usize] as f64) < fraction * total {
            m[i] = false;
        }
    }
}

/// Fills enclosed holes smaller than `fraction` of the raster's area.
pub fn fill_small_holes(m: &mut [bool], w: usize, h: usize, fraction: f64) {
    let (label, sizes, border) = components(m, w, h, false);
    let limit = fraction * (w * h) as f64;
    for i in 0..w * h {
        if !m[i] {
            let c = label[i] as usize;
            if !border[c] && (sizes[c] as f64) < limit {
                m[i] = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::icon::IconSet;

    fn icon(body: &str, w: f64, h: f64) -> Icon {
        let json = serde_json::json!({"prefix": "t", "width": w, "height": h,
            "icons": {"i": {"body": body}}});
        IconSet::from_value(&json, "test")
            .unwrap()
            .get("i")
            .unwrap()
    }

    #[test]
    fn a_square_fills_its_raster_and_is_cropped_to_itself() {
        let s = silhouette_of(
            &icon(
                "<path fill=\"currentColor\" d=\"M4 4h8v16H4z\"/>",
                24.0,
                24.0,
            ),
            "bar",
            100,
        )
        .unwrap();
        // 8 x 16 units: 50 x 100 px (a pixel either way from rounding).
        assert!(
            s.width.abs_diff(50) <= 1 && s.height.abs_diff(100) <= 1,
            "{} x {}",
            s.width,
            s.height
        );
        assert!(s.fill() > 0.97, "{}", s.fill());
        assert!(s.colors.is_none(), "one ink: no colours");
    }

    #[test]
    fn small_holes_are_filled_large_ones_and_open_ones_kept() {
        // An arch: a 20x20 block with a 10-wide opening from the bottom, plus a 1x1 window.
        let body = "<path fill-rule=\"evenodd\" d=\"M0 0h20v20h-5v-10h-10v10h-5z M9 2h1v1h-1z\"/>";
        let s = silhouette_of(&icon(body, 20.0, 20.0), "arch", 200).unwrap();
        let (w, h) = (s.width, s.height);
        assert!(s.at(w / 2 - 5, 25), "the small window is filled");
        assert!(!s.at(w / 2, h - 5), "the opening under the arch stays");
    }

    #[test]
    fn colours_are_kept_when_the_icon_has_them() {
        let body = "<path fill=\"#ff0000\" d=\"M0 0h10v10H0z\"/><path fill=\"#0000ff\" d=\"M10 0h10v10H10z\"/>";
        let s = silhouette_of(&icon(body, 20.0, 10.0), "flag", 100).unwrap();
        let c = s.colors.as_ref().expect("coloured");
        assert_eq!(c[s.width * 5 + 10], [255, 0, 0]);
        assert_eq!(c[s.width * 5 + 90], [0, 0, 255]);
    }

    #[test]
    fn flips_mirror_the_drawing() {
        let body = "<path d=\"M0 0h4v20H0z\"/><path d=\"M0 16h20v4H0z\"/>"; // an L
        let mut i = icon(body, 20.0, 20.0);
        let a = silhouette_of(&i, "L", 100).unwrap();
        i.data.h_flip = true;
        let b = silhouette_of(&i, "J", 100).unwrap();
        assert!(a.at(2, 10) && !a.at(a.width - 3, 10));
        assert!(b.at(b.width - 3, 10) && !b.at(2, 10));
    }
}
