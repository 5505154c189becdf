//! An iso render under a white strip with a colour bar: the picture of any value
//! per block (blox-equilibrium's weak-spot map is one). The caller says what the
//! colours mean ([`ColorBar`]); this module only lays out and draws.

use crate::camera::{OrthoOptions, View};
use crate::draw::{Canvas, text_width};
use crate::error::RenderError;
use crate::frame::Frame;
use crate::render::render_ortho;
use crate::scene::Scene;

/// Ink of the tick marks and labels.
const INK: [u8; 3] = [20, 20, 20];

/// What the bar shows: a continuous scale from 0 to `top`, labelled ticks on it,
/// then labelled swatches for the values off the scale.
pub struct ColorBar<'a> {
    /// The scale's end; the bar runs from 0 to this.
    pub top: f64,
    /// The colour of a value on the scale (linear RGB 0-1).
    pub color: &'a dyn Fn(f64) -> [f32; 3],
    /// Where the ticks go and their labels.
    pub ticks: &'a [(f64, &'a str)],
    /// Colours with a meaning of their own, drawn after the bar.
    pub swatches: &'a [([f32; 3], &'a str)],
}

/// `scene` as an iso view of `size` x `size` pixels whose top strip holds `bar`.
/// The render fills the image below the strip, so the bar never hides a block.
pub fn render_iso_with_color_bar(
    scene: &Scene,
    bar: &ColorBar,
    size: u32,
) -> Result<Frame, RenderError> {
    let strip = (size / 8).clamp(12, size / 2);
    let mut opts = OrthoOptions::new(View::Iso, size);
    opts.height = size - strip;
    let render = render_ortho(scene, &opts)?;
    let mut frame = Frame::filled(size, size, [255, 255, 255]);
    let off = (strip * size) as usize;
    frame.rgb[3 * off..].copy_from_slice(&render.rgb);
    frame.depth_mm[off..].copy_from_slice(&render.depth_mm);
    frame.ids[off..].copy_from_slice(&render.ids);
    draw_bar(&mut Canvas::of_frame(&mut frame), bar);
    Ok(frame)
}

fn to8(c: [f32; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// The bar in the top strip: 0 .. top left to right with its ticks labelled
/// underneath, then the swatches.
fn draw_bar(c: &mut Canvas, bar: &ColorBar) {
    let w = c.width().min(c.height()) as i64;
    // Font pixels: 7 rows of them take about a third of the strip (an eighth of
    // the picture).
    let px = (w / 160).max(1);
    let (bar_w, bar_h) = (w / 3, (w / 32).max(4));
    let pad = 3 * px;
    let (x0, y0) = (pad, pad);
    // Room past the bar's end for its last label, then the swatches.
    let last = bar.ticks.last().map_or(0, |t| text_width(t.1, px as u32)) as i64;
    let gap = last / 2 + 4 * px;
    let top = if bar.top > 0.0 { bar.top } else { 1.0 };
    for i in 0..bar_w {
        let v = top * i as f64 / (bar_w - 1).max(1) as f64;
        c.fill_rect(x0 + i, y0, 1, bar_h, to8((bar.color)(v)));
    }
    let ly = y0 + bar_h + px;
    for &(t, s) in bar.ticks {
        let x = x0 + (t.clamp(0.0, top) / top * (bar_w - 1) as f64) as i64;
        c.fill_rect(x, y0 + bar_h - px, px, 2 * px, INK);
        let tw = text_width(s, px as u32) as i64;
        let tx = (x - tw / 2).clamp(x0, (x0 + bar_w + gap - tw).max(x0));
        c.text(tx, ly, s, px as u32, INK);
    }
    let mut x = x0 + bar_w + gap;
    let sw = bar_h;
    for &(color, s) in bar.swatches {
        c.fill_rect(x, y0, sw, bar_h, to8(color));
        let tw = text_width(s, px as u32) as i64;
        c.text(x + (sw - tw) / 2, ly, s, px as u32, INK);
        x += sw.max(tw) + 6 * px;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Primitive, Scene};
    use glam::{DQuat, DVec3};

    #[test]
    fn the_bar_sits_above_the_render_with_its_colours_and_labels() {
        let mut scene = Scene::default();
        scene.primitives.push(Primitive::cuboid(
            DVec3::splat(50.0),
            DQuat::IDENTITY,
            DVec3::new(0.0, 0.0, 25.0),
            [0.2, 0.7, 0.3],
            1,
        ));
        let red = |_: f64| [1.0, 0.0, 0.0];
        let bar = ColorBar {
            top: 1.0,
            color: &red,
            ticks: &[(0.0, "0"), (1.0, "1+")],
            swatches: &[([0.5, 0.5, 0.5], "?")],
        };
        let f = render_iso_with_color_bar(&scene, &bar, 320).unwrap();
        assert_eq!((f.width, f.height), (320, 320));
        assert!(f.count_id(1) > 100);
        // No block pixel in the strip.
        let strip = 40;
        assert!(f.ids[..(strip * 320) as usize].iter().all(|&i| i == 0));
        let px = 320 / 160;
        assert_eq!(f.rgb_at(3 * px, 3 * px + 1), Some([255, 0, 0]));
        // Label ink under the bar's start.
        let ly = 3 * px + 10 + px;
        let ink =
            (ly..ly + 7 * px).any(|y| (0..20).any(|x| f.rgb_at(x, y).is_some_and(|c| c == INK)));
        assert!(ink);
    }
}
