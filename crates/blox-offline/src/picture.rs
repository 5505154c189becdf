//! Pictures as silhouettes (`bloxnet design --image PICTURE`): a PNG or JPEG becomes
//! the same [`Silhouette`] an icon does, so the fit, the colours and the run folder
//! are the ones of the offline designer.
//!
//! What is done, in order:
//!
//! 1. **Read and decode** (bounded: [`blox_core::json::read_bytes`], at most
//!    [`MAX_SIDE_PX`] a side), then scaled to at most [`WORK_PX`] on the longer side.
//! 2. **Background from the border.** Transparent when half the border is;
//!    otherwise a plain colour: a plane fitted per channel to the border's pixels
//!    (robustly, the subject may touch a border), so a gentle gradient or light
//!    fall-off on a floor is still "plain". A pixel is foreground when it is far
//!    from that plane (more than [`FOREGROUND_DISTANCE`], or 4 times the border's
//!    own noise).
//! 3. **Line sketches** (thin strokes that enclose an area, not filled): the
//!    strokes are closed (gaps of a few pixels) and the inside filled.
//! 4. **Cleaning as for icons** ([`crate::raster`]): cuts closed, specks dropped
//!    (the largest parts kept), small holes filled; colours kept per pixel when the
//!    subject has colours of its own.
//!
//! Each way it can fail is a [`PictureError`] that says what was seen and what to
//! try.

use crate::icon::Attribution;
use crate::images::silhouette_image;
use crate::library::{Resolved, Target};
use crate::raster::{
    Silhouette, clean, close, components, crop, fill_colours, fill_small_holes, has_own_colours,
    morph,
};
use blox_design::Reference;
use image::{DynamicImage, ImageFormat, Rgb, RgbImage, RgbaImage, imageops::FilterType};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::io::Cursor;
use std::path::Path;

/// Longest side of the raster the picture is understood at (px).
pub const WORK_PX: u32 = 800;
/// Largest picture decoded (px a side): beyond it the file is refused before the
/// pixels are allocated.
pub const MAX_SIDE_PX: u32 = 12_000;
/// Smallest picture (px a side) that can show a shape.
pub const MIN_SIDE_PX: u32 = 16;
/// Least RGB distance from the background of a foreground pixel.
pub const FOREGROUND_DISTANCE: f64 = 40.0;
/// Height of the picture of what was understood (`input-understood.png`, `silhouettes show --image`).
pub const UNDERSTOOD_HEIGHT_PX: u32 = 240;
/// Prefix of a picture's [`Attribution::source`].
pub const SOURCE_PREFIX: &str = "picture ";

/// Why a picture cannot be a silhouette. Every message names the file, says what
/// was seen and what to try.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// Refused before it was read (missing, a folder or a device, too large).
    #[error("{0}")]
    Read(#[from] blox_core::InputError),
    /// Not a picture format at all.
    #[error(
        "{file}: not a picture: the file does not start like a PNG or a JPEG; try a .png or .jpg file"
    )]
    NotAPicture { file: String },
    /// A picture in a format other than PNG and JPEG.
    #[error("{file}: a {format} picture; only PNG and JPEG are read: try saving it as PNG")]
    Unsupported { file: String, format: String },
    /// A PNG or JPEG that cannot be decoded (damaged, cut short, too large).
    #[error(
        "{file}: the {format} cannot be decoded ({source}); the file may be damaged or cut short: \
try exporting it again as PNG"
    )]
    Decode {
        file: String,
        format: &'static str,
        #[source]
        source: image::ImageError,
    },
    /// Too few pixels to show a shape.
    #[error(
        "{file}: the picture is {width} x {height} px; it needs at least {MIN_SIDE_PX} px a side: \
try a larger picture"
    )]
    TooSmall {
        file: String,
        width: u32,
        height: u32,
    },
    /// The border is neither transparent nor one plain colour.
    #[error(
        "{file}: no plain background: only {inliers_pct:.0}% of the picture's border is close to one \
colour (near {colour}); the background is told from the border, so try the subject on a plain \
background, or a PNG with a transparent background"
    )]
    BusyBorder {
        file: String,
        inliers_pct: f64,
        colour: String,
    },
    /// Nothing differs from the background.
    #[error(
        "{file}: the picture is all background: nothing in it differs from the {background} of its \
border (less than {pct:.1}% of it does); try a picture in which the subject stands out from its \
background"
    )]
    AllBackground {
        file: String,
        background: String,
        pct: f64,
    },
    /// Everything differs from the background's colour.
    #[error(
        "{file}: the picture is all subject: {pct:.0}% of it differs from the {background} of its \
border, so there is no background to tell the outline from; try cropping it with some plain background \
around the subject"
    )]
    AllForeground {
        file: String,
        background: String,
        pct: f64,
    },
    /// The subject touches all four borders: its outline is cut off.
    #[error(
        "{file}: the subject touches all four borders of the picture ({pct:.0}% of it), so its outline \
is cut off and cannot be told; try a picture with some plain background on every side of the \
subject"
    )]
    TouchesEveryBorder { file: String, pct: f64 },
}

/// The background the border showed.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Background {
    Transparent,
    /// A plain colour (its mean over the picture, `#rrggbb`); `noise` is the border's
    /// median distance from the fitted plane (0-441).
    Plain {
        colour: String,
        noise: f64,
    },
}

impl Background {
    fn words(&self) -> String {
        match self {
            Background::Transparent => "transparent background".into(),
            Background::Plain { colour, .. } => format!("plain background {colour}"),
        }
    }
}

/// What the picture was understood as.
#[derive(Clone, Debug, Serialize)]
pub struct Seen {
    pub background: Background,
    /// `filled shape`, or `line sketch (closed and filled)`.
    pub kind: String,
    /// Share of the picture that differs from the background, before cleaning.
    pub foreground_share: f64,
    /// Foreground parts before cleaning, and those kept.
    pub parts: usize,
    pub parts_kept: usize,
    /// The picture's colours are kept (the blocks take them).
    pub colours: bool,
    /// The silhouette, width x height px.
    pub mask_px: [usize; 2],
}

impl Seen {
    /// One line: "plain background #f4f4f4; a filled shape, 1 of 37 parts kept; its
    /// colours kept; silhouette 300 x 260 px".
    pub fn summary(&self) -> String {
        format!(
            "{}; a {}, {} of {} parts kept; {}; silhouette {} x {} px",
            self.background.words(),
            self.kind,
            self.parts_kept,
            self.parts,
            if self.colours {
                "its colours kept"
            } else {
                "one colour (no colours kept)"
            },
            self.mask_px[0],
            self.mask_px[1]
        )
    }
}

/// A picture read and understood.
#[derive(Clone, Debug)]
pub struct Picture {
    /// The file's name (no folders).
    pub file: String,
    pub bytes: Vec<u8>,
    /// SHA-256 of `bytes` (hex).
    pub sha256: String,
    /// `png` or `jpg`: the extension of the run folder's copy.
    pub extension: &'static str,
    /// Size as given (px).
    pub size_px: [u32; 2],
    pub seen: Seen,
    pub silhouette: Silhouette,
    /// The picture at working size, on white where it was transparent.
    pub preview: RgbImage,
}

/// Reads `path` and understands it as a silhouette labelled `label`.
pub fn read_picture(path: &Path, label: &str) -> Result<Picture, PictureError> {
    let bytes = blox_core::json::read_bytes(path)?;
    let file = path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    picture_from_bytes(bytes, &file, label)
}

/// [`read_picture`] of bytes already read; `file` names them in messages.
pub fn picture_from_bytes(
    bytes: Vec<u8>,
    file: &str,
    label: &str,
) -> Result<Picture, PictureError> {
    let file = file.to_owned();
    let (format, extension, name) = match image::guess_format(&bytes) {
        Ok(ImageFormat::Png) => (ImageFormat::Png, "png", "PNG"),
        Ok(ImageFormat::Jpeg) => (ImageFormat::Jpeg, "jpg", "JPEG"),
        Ok(other) => {
            return Err(PictureError::Unsupported {
                file,
                format: format!("{other:?}").to_uppercase(),
            });
        }
        Err(_) => return Err(PictureError::NotAPicture { file }),
    };
    let mut reader = image::ImageReader::with_format(Cursor::new(&bytes), format);
    // Refused before the pixels are allocated: a small file may claim a huge picture.
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE_PX);
    limits.max_image_height = Some(MAX_SIDE_PX);
    limits.max_alloc = Some(1 << 30);
    reader.limits(limits);
    let img = reader.decode().map_err(|source| PictureError::Decode {
        file: file.clone(),
        format: name,
        source,
    })?;
    let (width, height) = (img.width(), img.height());
    if width < MIN_SIDE_PX || height < MIN_SIDE_PX {
        return Err(PictureError::TooSmall {
            file,
            width,
            height,
        });
    }
    let (seen, silhouette, preview) = understand(&img, &file, label)?;
    Ok(Picture {
        sha256: hex(&Sha256::digest(&bytes)),
        file,
        bytes,
        extension,
        size_px: [width, height],
        seen,
        silhouette,
        preview,
    })
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn colour_hex(c: [f64; 3]) -> String {
    let b = |v: f64| v.round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", b(c[0]), b(c[1]), b(c[2]))
}

/// The working raster: at most [`WORK_PX`] on the longer side.
fn working(img: &DynamicImage) -> RgbaImage {
    let rgba = img.to_rgba8();
    let long = rgba.width().max(rgba.height());
    if long <= WORK_PX {
        return rgba;
    }
    let k = WORK_PX as f64 / long as f64;
    let w = ((rgba.width() as f64 * k).round() as u32).max(1);
    let h = ((rgba.height() as f64 * k).round() as u32).max(1);
    image::imageops::resize(&rgba, w, h, FilterType::Triangle)
}

/// Indices of the outermost ring of a `w` x `h` raster.
fn ring(w: usize, h: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..w).chain((0..w).map(|x| (h - 1) * w + x)).collect();
    v.extend((1..h - 1).flat_map(|y| [y * w, y * w + w - 1]));
    v
}

/// A colour plane `c0 + c1 u + c2 v` per channel (u, v in 0-1 across the picture).
type Plane = [[f64; 3]; 3];

fn plane_at(p: &Plane, u: f64, v: f64) -> [f64; 3] {
    [0, 1, 2].map(|ch| p[ch][0] + p[ch][1] * u + p[ch][2] * v)
}

/// Least-squares plane through the samples `(u, v, rgb)`; `None` when they do not
/// span one (cannot happen for a ring of at least 3 x 3 px).
fn fit_plane(samples: &[(f64, f64, [f64; 3])]) -> Option<Plane> {
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [[0.0f64; 3]; 3];
    for &(u, v, c) in samples {
        let x = [1.0, u, v];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += x[i] * x[j];
            }
            for ch in 0..3 {
                b[ch][i] += x[i] * c[ch];
            }
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    if d.abs() < 1e-9 {
        return None;
    }
    // Cramer's rule, per channel.
    let mut p = [[0.0; 3]; 3];
    for ch in 0..3 {
        for k in 0..3 {
            let mut m = a;
            for (row, bv) in m.iter_mut().zip(b[ch]) {
                row[k] = bv;
            }
            p[ch][k] = det(&m) / d;
        }
    }
    Some(p)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The plain background of the border: the plane, the share of the border that
/// fits it, and the border's noise (median distance of the fitting pixels).
fn plain_background(rgb: &[[f64; 3]], w: usize, h: usize) -> (Plane, f64, f64) {
    let uv = |i: usize| {
        (
            (i % w) as f64 / (w - 1) as f64,
            (i / w) as f64 / (h - 1) as f64,
        )
    };
    let border = ring(w, h);
    // Start from the border's median colour (a subject touching a border, or a
    // shadow there, cannot pull a median far), then fit the plane to the pixels
    // near it, a few times.
    let med = [0, 1, 2].map(|ch| median(border.iter().map(|&i| rgb[i][ch]).collect()));
    let mut plane: Plane = [0, 1, 2].map(|ch| [med[ch], 0.0, 0.0]);
    let mut inlier = vec![false; border.len()];
    let mut noise = 0.0;
    for round in 0..4 {
        if round > 0 {
            let samples: Vec<(f64, f64, [f64; 3])> = border
                .iter()
                .zip(&inlier)
                .filter(|(_, keep)| **keep)
                .map(|(&i, _)| {
                    let (u, v) = uv(i);
                    (u, v, rgb[i])
                })
                .collect();
            if let Some(p) = fit_plane(&samples) {
                plane = p;
            }
        }
        let d: Vec<f64> = border
            .iter()
            .map(|&i| {
                let (u, v) = uv(i);
                dist(rgb[i], plane_at(&plane, u, v))
            })
            .collect();
        // Within 20-40 of the plane: noise widens it, a busy border cannot.
        let limit =
            |noise: f64| (3.0 * noise).clamp(FOREGROUND_DISTANCE / 2.0, FOREGROUND_DISTANCE);
        let near: Vec<f64> = d
            .iter()
            .copied()
            .filter(|&x| x < FOREGROUND_DISTANCE)
            .collect();
        noise = median(near);
        inlier = d.iter().map(|&x| x < limit(noise)).collect();
    }
    let share = inlier.iter().filter(|&&k| k).count() as f64 / border.len() as f64;
    (plane, share, noise)
}

/// Whether the mask touches each of the four borders: left, right, top, bottom.
fn touches_every_border(m: &[bool], w: usize, h: usize) -> bool {
    let row = |y: usize| (0..w).any(|x| m[y * w + x]);
    let col = |x: usize| (0..h).any(|y| m[y * w + x]);
    col(0) && col(w - 1) && row(0) && row(h - 1)
}

fn count(m: &[bool]) -> usize {
    m.iter().filter(|&&v| v).count()
}

/// Background, foreground, sketch or shape, cleaning, colours (see the module
/// documentation).
fn understand(
    img: &DynamicImage,
    file: &str,
    label: &str,
) -> Result<(Seen, Silhouette, RgbImage), PictureError> {
    let work = working(img);
    let (w, h) = (work.width() as usize, work.height() as usize);
    let px: Vec<[u8; 4]> = work.pixels().map(|p| p.0).collect();
    let rgb: Vec<[u8; 3]> = px.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let opaque: Vec<bool> = px.iter().map(|p| p[3] >= 128).collect();
    let border = ring(w, h);
    let transparent_border = border.iter().filter(|&&i| !opaque[i]).count();
    let (background, raw) = if 2 * transparent_border >= border.len() {
        (Background::Transparent, opaque.clone())
    } else {
        let f: Vec<[f64; 3]> = rgb.iter().map(|c| c.map(f64::from)).collect();
        let (plane, share, noise) = plain_background(&f, w, h);
        let colour = colour_hex(plane_at(&plane, 0.5, 0.5));
        if share < 0.6 {
            return Err(PictureError::BusyBorder {
                file: file.to_owned(),
                inliers_pct: 100.0 * share,
                colour,
            });
        }
        let limit = (4.0 * noise).max(FOREGROUND_DISTANCE);
        let raw = (0..w * h)
            .map(|i| {
                let (u, v) = (
                    (i % w) as f64 / (w - 1) as f64,
                    (i / w) as f64 / (h - 1) as f64,
                );
                opaque[i] && dist(f[i], plane_at(&plane, u, v)) > limit
            })
            .collect();
        (Background::Plain { colour, noise }, raw)
    };
    let bg_words = match &background {
        Background::Transparent => "transparency".to_owned(),
        Background::Plain { colour, .. } => format!("colour {colour}"),
    };
    let n = (w * h) as f64;
    let share = count(&raw) as f64 / n;
    let all_background = |pct: f64| PictureError::AllBackground {
        file: file.to_owned(),
        background: bg_words.clone(),
        pct,
    };
    if share < 0.002 {
        return Err(all_background(0.2));
    }
    let parts = components(&raw, w, h, true).1.len();
    // A line sketch: thin strokes (a small erosion removes them) around an area
    // much larger than the strokes. Closed (gaps of a few pixels) and filled.
    let long = w.max(h);
    let thin_r = (long / 200).max(2);
    let thin = count(&morph(&raw, w, h, thin_r, false)) * 10 < count(&raw) * 3;
    let gap_r = ((long as f64 * 0.01).round() as usize).max(2);
    let mut filled = close(&raw, w, h, gap_r);
    fill_small_holes(&mut filled, w, h, 1.0);
    let sketch = thin && count(&filled) >= 2 * count(&raw);
    let base = if sketch { &filled } else { &raw };
    let mask = clean(base, w, h);
    let area = count(&mask) as f64 / n;
    if area < 0.002 {
        return Err(all_background(0.2));
    }
    if area > 0.9 {
        return Err(PictureError::AllForeground {
            file: file.to_owned(),
            background: bg_words,
            pct: 100.0 * area,
        });
    }
    if touches_every_border(&mask, w, h) {
        return Err(PictureError::TouchesEveryBorder {
            file: file.to_owned(),
            pct: 100.0 * area,
        });
    }
    // A sketch's colour is its ink: the blocks take the design's palette instead.
    let colours = !sketch && has_own_colours(&raw, &rgb);
    let parts_kept = components(&mask, w, h, true).1.len();
    let sil = crop(Silhouette {
        width: w,
        height: h,
        colors: colours.then(|| fill_colours(w, h, &raw, &rgb, &mask)),
        mask,
        fixed_mm_per_px: None,
        attribution: Attribution {
            source: format!("{SOURCE_PREFIX}{file}"),
            set: None,
            set_name: None,
            icon: None,
            license: "the user's picture".into(),
            license_url: None,
            author: "unknown".into(),
            url: None,
        },
        label: label.to_owned(),
    })
    .ok_or_else(|| all_background(0.2))?;
    let seen = Seen {
        background,
        kind: if sketch {
            "line sketch (closed and filled)".into()
        } else {
            "filled shape".into()
        },
        foreground_share: crate::design::round4(share),
        parts,
        parts_kept,
        colours,
        mask_px: [sil.width, sil.height],
    };
    // The preview: transparent pixels on white.
    let preview = RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let p = px[y as usize * w + x as usize];
        let a = p[3] as f64 / 255.0;
        Rgb([0, 1, 2].map(|c| (p[c] as f64 * a + 255.0 * (1.0 - a)).round() as u8))
    });
    Ok((seen, sil, preview))
}

fn png(img: &RgbImage) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)
        .expect("PNG encoding into memory");
    out.into_inner()
}

fn scaled(img: &RgbImage, long: u32, filter: FilterType) -> RgbImage {
    let k = long as f64 / img.width().max(img.height()) as f64;
    if k >= 1.0 {
        return img.clone();
    }
    let w = ((img.width() as f64 * k).round() as u32).max(1);
    let h = ((img.height() as f64 * k).round() as u32).max(1);
    image::imageops::resize(img, w, h, filter)
}

impl Picture {
    /// The query the offline designer fits: this picture's silhouette, named `name`.
    pub fn resolved(&self, name: &str) -> Resolved {
        Resolved {
            query: name.to_owned(),
            target: Target::Picture(std::sync::Arc::new(self.silhouette.clone())),
            object: None,
            how: format!("picture {}: {}", self.file, self.seen.summary()),
        }
    }

    /// The reference a run shows its model and records (`model_px`: the longer
    /// side of the picture the model sees).
    pub fn reference(&self, model_px: u32) -> Reference {
        Reference {
            file: self.file.clone(),
            sha256: self.sha256.clone(),
            copy: format!("input.{}", self.extension),
            mask_px: self.seen.mask_px,
            understood: self.seen.summary(),
            bytes: self.bytes.clone(),
            png: self.model_png(model_px),
            understood_png: self.understood_png(UNDERSTOOD_HEIGHT_PX),
            mask: self.silhouette.mask.clone(),
        }
    }

    /// The picture as a model is shown it: PNG, at most `long` px on its longer side.
    pub fn model_png(&self, long: u32) -> Vec<u8> {
        png(&scaled(&self.preview, long, FilterType::Triangle))
    }

    /// What was understood: the picture (left) beside its silhouette (right, in its
    /// kept colours or dark grey), each `height` px high, as PNG.
    pub fn understood_png(&self, height: u32) -> Vec<u8> {
        let fit = |img: &RgbImage, filter| {
            let k = height as f64 / img.height() as f64;
            let w = ((img.width() as f64 * k).round() as u32).max(1);
            image::imageops::resize(img, w, height, filter)
        };
        let left = fit(&self.preview, FilterType::Triangle);
        let right = fit(&silhouette_image(&self.silhouette), FilterType::Nearest);
        let gap = 8;
        let mut out = RgbImage::from_pixel(
            left.width() + gap + right.width(),
            height,
            Rgb([200, 200, 200]),
        );
        image::imageops::replace(&mut out, &left, 0, 0);
        image::imageops::replace(&mut out, &right, (left.width() + gap) as i64, 0);
        png(&out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(img: &RgbaImage) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        img.write_to(&mut out, ImageFormat::Png).unwrap();
        out.into_inner()
    }

    fn read(img: &RgbaImage) -> Result<Picture, PictureError> {
        picture_from_bytes(encode(img), "t.png", "thing")
    }

    /// A dark rectangle [x0, x1) x [y0, y1) on a light grey ground.
    fn rect(w: u32, h: u32, r: [u32; 4]) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            if x >= r[0] && x < r[1] && y >= r[2] && y < r[3] {
                image::Rgba([30, 30, 30, 255])
            } else {
                image::Rgba([240, 240, 240, 255])
            }
        })
    }

    #[test]
    fn a_dark_box_on_grey_is_a_filled_shape_of_its_size() {
        let p = read(&rect(200, 100, [50, 150, 20, 90])).unwrap();
        assert_eq!(p.seen.mask_px, [100, 70]);
        assert_eq!(p.seen.kind, "filled shape");
        assert!(!p.seen.colours);
        assert!(p.silhouette.fill() > 0.99);
        assert!(
            matches!(&p.seen.background, Background::Plain { colour, .. } if colour == "#f0f0f0")
        );
        assert_eq!(p.sha256.len(), 64);
        assert_eq!(p.extension, "png");
    }

    #[test]
    fn a_transparent_background_is_read_from_alpha() {
        let img = RgbaImage::from_fn(64, 64, |x, y| {
            if (16..48).contains(&x) && (8..60).contains(&y) {
                image::Rgba([250, 250, 250, 255]) // white on transparent white
            } else {
                image::Rgba([255, 255, 255, 0])
            }
        });
        let p = read(&img).unwrap();
        assert_eq!(p.seen.background, Background::Transparent);
        assert_eq!(p.seen.mask_px, [32, 52]);
    }

    #[test]
    fn bad_pictures_say_what_was_seen_and_what_to_try() {
        let msg = |r: Result<Picture, PictureError>| r.unwrap_err().to_string();
        let plain = RgbaImage::from_pixel(50, 50, image::Rgba([9, 99, 199, 255]));
        let m = msg(read(&plain));
        assert!(m.contains("all background") && m.contains("#0963c7"), "{m}");
        let m = msg(read(&rect(50, 50, [1, 49, 1, 49])));
        assert!(m.contains("all subject") && m.contains("cropping"), "{m}");
        let m = msg(read(&rect(50, 50, [0, 50, 0, 50])));
        assert!(m.contains("all background"), "one colour everywhere: {m}");
        // A cross through the middle touches every border but leaves the corners.
        let cross = RgbaImage::from_fn(60, 60, |x, y| {
            if (25..35).contains(&x) || (25..35).contains(&y) {
                image::Rgba([20, 20, 20, 255])
            } else {
                image::Rgba([240, 240, 240, 255])
            }
        });
        let m = msg(read(&cross));
        assert!(m.contains("touches all four borders"), "{m}");
        let stripes = RgbaImage::from_fn(60, 60, |x, _| {
            image::Rgba(if (x / 3) % 2 == 0 {
                [0, 0, 0, 255]
            } else {
                [255, 255, 255, 255]
            })
        });
        let m = msg(read(&stripes));
        assert!(m.contains("no plain background"), "{m}");
        let m = msg(read(&rect(10, 40, [2, 8, 2, 30])));
        assert!(m.contains("10 x 40 px") && m.contains("at least 16"), "{m}");
        let m = msg(picture_from_bytes(b"hello".to_vec(), "a.txt", "x"));
        assert!(m.contains("not a picture") && m.contains("a.txt"), "{m}");
        let mut cut = encode(&rect(64, 64, [8, 40, 8, 40]));
        cut.truncate(cut.len() / 2);
        let m = msg(picture_from_bytes(cut, "cut.png", "x"));
        assert!(m.contains("cannot be decoded") && m.contains("PNG"), "{m}");
        let gif = b"GIF89a\x01\x00\x01\x00\x00\x00\x00;".to_vec();
        let m = msg(picture_from_bytes(gif, "a.gif", "x"));
        assert!(m.contains("GIF picture") && m.contains("PNG"), "{m}");
        let m = msg(picture_from_bytes(Vec::new(), "empty.png", "x"));
        assert!(m.contains("not a picture"), "{m}");
    }

    /// Damaged files never panic: random bytes, and valid PNGs and JPEGs cut short
    /// or with bytes flipped, each give a picture or an error.
    #[test]
    fn damaged_files_give_errors_not_panics() {
        use rand::Rng;
        let mut rng = blox_core::rng::seeded(19);
        let img = rect(48, 40, [8, 30, 6, 36]);
        let png = encode(&img);
        let mut jpg = Cursor::new(Vec::new());
        image::DynamicImage::ImageRgba8(img)
            .to_rgb8()
            .write_to(&mut jpg, ImageFormat::Jpeg)
            .unwrap();
        for good in [png, jpg.into_inner()] {
            for _ in 0..150 {
                let mut b = good.clone();
                match rng.random_range(0..3) {
                    0 => b.truncate(rng.random_range(0..b.len())),
                    1 => {
                        for _ in 0..rng.random_range(1..8) {
                            let i = rng.random_range(0..b.len());
                            b[i] = rng.random();
                        }
                    }
                    _ => b = (0..rng.random_range(0..64)).map(|_| rng.random()).collect(),
                }
                let _ = picture_from_bytes(b, "fuzz.png", "x");
            }
        }
    }
}
