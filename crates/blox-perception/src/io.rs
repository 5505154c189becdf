//! File helpers at the edge of the library: colour and 16-bit depth PNGs in, PNGs
//! and JSON out. The pipeline itself never touches files.

use crate::error::PerceptionError;
use crate::frame::RgbdFrame;
use blox_core::Problem;
use image::{ImageBuffer, Luma};
use std::path::Path;

/// Decodes a picture read through the bounded reader (a regular file of at most
/// 64 MiB); the decoder's own limits bound what its pixels may take.
fn decode_image(path: &Path) -> Result<image::DynamicImage, String> {
    let bytes = blox_core::json::read_bytes(path).map_err(|e| {
        e.problems
            .first()
            .map(|p| p.message.clone())
            .unwrap_or_else(|| e.to_string())
    })?;
    image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?
        .decode()
        .map_err(|e| e.to_string())
}

/// Reads a colour PNG (any colour type is converted to RGB8): `(width, height, rgb)`.
pub fn read_rgb_png(path: &Path) -> Result<(u32, u32, Vec<u8>), PerceptionError> {
    let img = decode_image(path).map_err(|e| {
        PerceptionError::input(
            path.display().to_string(),
            Problem::new(format!("cannot read the colour image: {e}")).allowed("a PNG file"),
        )
    })?;
    let rgb = img.into_rgb8();
    Ok((rgb.width(), rgb.height(), rgb.into_raw()))
}

/// Reads a 16-bit grayscale depth PNG: value / `units_per_mm` = mm, 0 = no data.
pub fn read_depth_png(
    path: &Path,
    units_per_mm: f64,
) -> Result<(u32, u32, Vec<f32>), PerceptionError> {
    let source = path.display().to_string();
    if !(units_per_mm.is_finite() && units_per_mm > 0.0) {
        return Err(PerceptionError::input(
            &source,
            Problem::new(format!(
                "depth scale {units_per_mm} is not a positive number"
            ))
            .allowed("units per mm, e.g. 1 or 10"),
        ));
    }
    let img = decode_image(path).map_err(|e| {
        PerceptionError::input(
            &source,
            Problem::new(format!("cannot read the depth image: {e}"))
                .allowed("a 16-bit grayscale PNG in millimetres"),
        )
    })?;
    let img = match img {
        image::DynamicImage::ImageLuma16(g) => g,
        other => {
            return Err(PerceptionError::input(
                &source,
                Problem::new(format!("is {:?}, not 16-bit grayscale", other.color())).allowed(
                    "a 16-bit grayscale PNG (depth in mm times the depth scale; 0 = no data)",
                ),
            ));
        }
    };
    let (w, h) = (img.width(), img.height());
    let inv = 1.0 / units_per_mm;
    let depth = img
        .into_raw()
        .into_iter()
        .map(|v| (v as f64 * inv) as f32)
        .collect();
    Ok((w, h, depth))
}

/// Reads a colour and a depth PNG into one frame; images of different sizes are an error.
pub fn read_frame(
    rgb: &Path,
    depth: &Path,
    units_per_mm: f64,
) -> Result<RgbdFrame, PerceptionError> {
    let (w, h, c) = read_rgb_png(rgb)?;
    let (dw, dh, d) = read_depth_png(depth, units_per_mm)?;
    if (w, h) != (dw, dh) {
        return Err(PerceptionError::input(
            depth.display().to_string(),
            Problem::new(format!(
                "is {dw}x{dh} but the colour image {} is {w}x{h}",
                rgb.display()
            ))
            .allowed("colour and depth images of the same size, registered pixel to pixel"),
        ));
    }
    RgbdFrame::new(w, h, c, d)
}

/// Writes depth (mm) as a 16-bit PNG, `round(depth * units_per_mm)`, 0 = no data.
pub fn write_depth_png(
    path: &Path,
    width: u32,
    height: u32,
    depth_mm: &[f32],
    units_per_mm: f64,
) -> Result<(), PerceptionError> {
    let data: Vec<u16> = depth_mm
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (d as f64 * units_per_mm).round().clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_raw(width, height, data)
        .ok_or_else(|| PerceptionError::write(path, "depth buffer does not match the size"))?;
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| PerceptionError::write(path, e))
}

/// Writes RGB8 as a PNG.
pub fn write_rgb_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<(), PerceptionError> {
    let img = image::RgbImage::from_raw(width, height, rgb.to_vec())
        .ok_or_else(|| PerceptionError::write(path, "colour buffer does not match the size"))?;
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| PerceptionError::write(path, e))
}

/// Writes pretty JSON.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), PerceptionError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| PerceptionError::write(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| PerceptionError::write(path, e))
}
