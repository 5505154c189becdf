//! Pictures for the run folder: the silhouette alone, and the silhouette overlaid
//! with the design's front view (silhouette only, blocks only, both: three colours).

use crate::fit::Target;
use crate::raster::Silhouette;
use blox_core::Block;
use image::{Rgb, RgbImage};
use std::io::Cursor;

/// Silhouette only (light blue).
pub const SILHOUETTE_ONLY: [u8; 3] = [150, 195, 240];
/// Blocks only, outside the silhouette (orange-red).
pub const BLOCKS_ONLY: [u8; 3] = [235, 95, 60];
/// Blocks over the silhouette (dark green).
pub const OVERLAP: [u8; 3] = [40, 140, 70];
const BACKGROUND: [u8; 3] = [255, 255, 255];
const GROUND: [u8; 3] = [120, 120, 120];

fn png(img: &RgbImage) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .expect("PNG encoding into memory");
    out.into_inner()
}

/// The silhouette's pixels in black on white, as PNG.
pub fn silhouette_png(s: &Silhouette) -> Vec<u8> {
    png(&silhouette_image(s))
}

/// The silhouette's pixels (its colours, else near-black) on white.
pub fn silhouette_image(s: &Silhouette) -> RgbImage {
    let mut img = RgbImage::from_pixel(s.width as u32, s.height as u32, Rgb(BACKGROUND));
    for y in 0..s.height {
        for x in 0..s.width {
            if s.at(x, y) {
                let c = s
                    .colors
                    .as_ref()
                    .map_or([20, 20, 20], |c| c[y * s.width + x]);
                img.put_pixel(x as u32, y as u32, Rgb(c));
            }
        }
    }
    img
}

/// The front-view rectangle of a dropped block `[x0, x1, z0, z1]` (mm; yaw 0).
pub fn front_rect(b: &Block) -> [f64; 4] {
    let (hx, _) = b.dimensions.half_footprint();
    let hz = b.dimensions.height() / 2.0;
    [b.position.x - hx, b.position.x + hx, b.z() - hz, b.z() + hz]
}

/// Silhouette (at `mm_per_px`, centred on x = 0, on the table) and the blocks' front
/// view, `size` px on the longer side, as PNG.
pub fn overlay_png(s: &Silhouette, mm_per_px: f64, blocks: &[Block], size: u32) -> Vec<u8> {
    let t = Target::new(s, mm_per_px);
    let rects: Vec<[f64; 4]> = blocks.iter().map(front_rect).collect();
    let mut x0 = -t.width_mm / 2.0;
    let mut x1 = t.width_mm / 2.0;
    let mut z1 = t.height_mm;
    for r in &rects {
        x0 = x0.min(r[0]);
        x1 = x1.max(r[1]);
        z1 = z1.max(r[3]);
    }
    let pad = 0.06 * (x1 - x0).max(z1);
    let (x0, x1, z0, z1) = (x0 - pad, x1 + pad, -pad, z1 + pad);
    let k = size as f64 / (x1 - x0).max(z1 - z0);
    let w = ((x1 - x0) * k).ceil().max(1.0) as u32;
    let h = ((z1 - z0) * k).ceil().max(1.0) as u32;
    let mut img = RgbImage::from_pixel(w, h, Rgb(BACKGROUND));
    for py in 0..h {
        let z = z1 - (py as f64 + 0.5) / k;
        for px in 0..w {
            let x = x0 + (px as f64 + 0.5) / k;
            let sil = z >= 0.0 && t.covers(x, z, s);
            let blk = rects
                .iter()
                .any(|r| x >= r[0] && x < r[1] && z >= r[2] && z < r[3]);
            let c = match (sil, blk) {
                (true, true) => OVERLAP,
                (true, false) => SILHOUETTE_ONLY,
                (false, true) => BLOCKS_ONLY,
                (false, false) if z < 0.0 => GROUND,
                _ => BACKGROUND,
            };
            img.put_pixel(px, py, Rgb(c));
        }
    }
    png(&img)
}
