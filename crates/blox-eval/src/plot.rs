//! The report's plots (`plots/*.png`), drawn with plotters: axes with ticks, tick
//! labels and descriptions, a grid, and a legend above the chart.
//!
//! Plotters draws text with a TrueType font, and the machines have none to count
//! on, so the plots draw on [`PictureBackend`]: a plotters backend over an
//! `image::RgbImage` whose text is blox-render's bitmap font. Font sizes asked of
//! it map to whole font pixels ([`font_scale`]).

use blox_render::draw::{Canvas, GLYPH_H, fit_text, text_width};
use image::{Rgb, RgbImage};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind, FontTransform,
};

/// Font size of tick labels, axis descriptions and the legend (one font pixel a
/// glyph pixel).
pub const TEXT: u32 = 10;
/// Font size of titles (two font pixels a glyph pixel).
pub const TITLE: u32 = 20;

pub const INK: [u8; 3] = [30, 30, 30];
pub const GREY: [u8; 3] = [140, 140, 140];
pub const LIGHT: [u8; 3] = [225, 225, 225];

/// A colour for plotters.
pub fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Glyph pixel size of a plotters font size: a tenth of it, at least 1.
pub fn font_scale(size: f64) -> u32 {
    if size.is_finite() {
        (size / 10.0).round().clamp(1.0, 8.0) as u32
    } else {
        1
    }
}

/// The backend never fails: drawing outside the picture draws nothing.
#[derive(Debug)]
pub struct NoError;

impl std::fmt::Display for NoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("no error")
    }
}

impl std::error::Error for NoError {}

/// A plotters backend drawing into an RGB image with blox-render's bitmap font.
pub struct PictureBackend<'a> {
    img: &'a mut RgbImage,
}

impl<'a> PictureBackend<'a> {
    pub fn new(img: &'a mut RgbImage) -> PictureBackend<'a> {
        PictureBackend { img }
    }
}

impl DrawingBackend for PictureBackend<'_> {
    type ErrorType = NoError;

    fn get_size(&self) -> (u32, u32) {
        self.img.dimensions()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<NoError>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<NoError>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<NoError>> {
        let (r, g, b) = c.rgb;
        Canvas::of_image(self.img).blend(x as i64, y as i64, [r, g, b], c.alpha);
        Ok(())
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<NoError>> {
        let s = font_scale(style.size());
        Ok((text_width(text, s), GLYPH_H * s))
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        (x, y): BackendCoord,
    ) -> Result<(), DrawingErrorKind<NoError>> {
        let color = style.color();
        if color.alpha <= 0.0 {
            return Ok(());
        }
        let s = font_scale(style.size());
        let (w, h) = (text_width(text, s) as i64, (GLYPH_H * s) as i64);
        // The anchor is a point of the unturned text box, as plotters' own backends
        // place it.
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Center => -w / 2,
            HPos::Right => -w,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let (r, g, b) = color.rgb;
        let mut c = Canvas::of_image(self.img);
        let (x, y) = (x as i64, y as i64);
        match style.transform() {
            // Turned a quarter counter-clockwise (the y axis's description): a text
            // box point (u, v) lands at (v, -u) from the anchor.
            FontTransform::Rotate270 => c.text_up(x + dy, y - dx, text, s, [r, g, b]),
            // The plots turn no text any other way.
            _ => c.text(x + dx, y + dy, text, s, [r, g, b]),
        }
        Ok(())
    }
}

pub type Area<'a> = DrawingArea<PictureBackend<'a>, Shift>;

/// A linear axis from `lo` to `hi` whose ticks are exactly `ticks` (the N values,
/// the bar groups); plotters' own linear axes pick round numbers.
pub struct TickedAxis {
    pub lo: f64,
    pub hi: f64,
    pub ticks: Vec<f64>,
}

impl Ranged for TickedAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, (a, b): (i32, i32)) -> i32 {
        let t = if self.hi > self.lo {
            (v - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        };
        // `as` saturates, so a wild value lands off the plot, not in a panic.
        (a as f64 + t * (b - a) as f64).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, _: H) -> Vec<f64> {
        self.ticks.clone()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for TickedAxis {
    fn format(v: &f64) -> String {
        format!("{v}")
    }
}

/// A plotters error as text.
pub fn err(e: impl std::fmt::Display) -> String {
    format!("cannot draw the plot: {e}")
}

/// The look of a series in the legend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Key {
    Line,
    Dashed,
    Bar,
}

/// One legend line: the series' key, colour and name.
pub struct LegendEntry {
    pub name: String,
    pub color: [u8; 3],
    pub key: Key,
}

/// Height of the head area: title and legend rows.
pub fn head_height(entries: usize) -> u32 {
    36 + LEGEND_ROW * entries as u32 + 8
}

const LEGEND_ROW: u32 = 14;

/// The title centred at the top of `area`, then one legend row a series under it,
/// from `left` (in `area`'s pixels).
pub fn draw_head(
    area: &Area,
    title: &str,
    left: i32,
    entries: &[LegendEntry],
) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let title = fit_text(title, font_scale(TITLE as f64), w.saturating_sub(20));
    let style = ("sans-serif", TITLE)
        .into_font()
        .color(&rgb(INK))
        .pos(Pos::new(HPos::Center, VPos::Top));
    area.draw(&Text::new(title, (w as i32 / 2, 10), style))
        .map_err(err)?;
    let text_max = w.saturating_sub(left as u32 + 50);
    for (k, e) in entries.iter().enumerate() {
        let y = 40 + (LEGEND_ROW * k as u32) as i32;
        let x = left;
        let color = rgb(e.color);
        match e.key {
            Key::Line => area.draw(&PathElement::new(
                vec![(x, y), (x + 24, y)],
                color.stroke_width(3),
            )),
            Key::Dashed => area
                .draw(&PathElement::new(
                    vec![(x, y), (x + 9, y)],
                    color.stroke_width(2),
                ))
                .and_then(|_| {
                    area.draw(&PathElement::new(
                        vec![(x + 15, y), (x + 24, y)],
                        color.stroke_width(2),
                    ))
                }),
            Key::Bar => area.draw(&Rectangle::new(
                [(x + 6, y - 5), (x + 18, y + 5)],
                color.filled(),
            )),
        }
        .map_err(err)?;
        let style = ("sans-serif", TEXT)
            .into_font()
            .color(&rgb(INK))
            .pos(Pos::new(HPos::Left, VPos::Center));
        let name = fit_text(&e.name, 1, text_max);
        area.draw(&Text::new(name, (x + 32, y), style))
            .map_err(err)?;
    }
    Ok(())
}

/// A white picture of `w` x `h`.
pub fn blank(w: u32, h: u32) -> RgbImage {
    RgbImage::from_pixel(w, h, Rgb([255; 3]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_placed_by_its_anchor_and_turns_for_the_y_axis() {
        let mut img = blank(100, 100);
        {
            let root = PictureBackend::new(&mut img).into_drawing_area();
            let right = ("sans-serif", TEXT)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Right, VPos::Top));
            root.draw(&Text::new("HH", (50, 10), right)).unwrap();
            let up = ("sans-serif", TEXT)
                .into_font()
                .color(&BLACK)
                .transform(FontTransform::Rotate270)
                .pos(Pos::new(HPos::Center, VPos::Top));
            root.draw(&Text::new("HH", (5, 60), up)).unwrap();
            assert_eq!(
                root.estimate_text_size("HH", &("sans-serif", 20).into_font().into())
                    .unwrap(),
                (22, 14)
            );
        }
        let ink = |x: u32, y: u32| img.get_pixel(x, y).0 != [255; 3];
        // "HH" is 11 px wide: right-aligned at x = 50 it covers 39..=49.
        assert!(ink(39, 10) && ink(49, 16));
        assert!(!ink(50, 10) && !ink(38, 10));
        // Turned: 7 px wide from x = 5, 11 px tall centred on y = 60.
        assert!(ink(5, 64) && ink(11, 54));
        assert!(!ink(4, 60) && !ink(12, 60) && !ink(8, 65) && !ink(8, 53));
    }
}
