//! From a fit to a `blox_core::Design`: the fit's blocks ([`crate::fit::blocks_of`]:
//! named, typed, dropped) with colours (see [`crate::colors`]: the type's own, the
//! icon's, the object's regions, else a palette of its category) and the metadata
//! that says where the design came from. This module reads the fit, never the other
//! way round.

use crate::colors::{ColorRegion, region_colour};
use crate::fit::{Fit, Target, blocks_of};
use crate::raster::Silhouette;
use blox_core::{Block, BlockSet, Design};
use serde_json::{Map, Value, json};

/// Two alternating colours per category (RGBA 0-1), chosen to look like the thing.
pub fn palette(category: &str) -> [[f64; 4]; 2] {
    let c = |r: f64, g: f64, b: f64| [r, g, b, 1.0];
    match category {
        "animals" => [c(0.85, 0.62, 0.25), c(0.60, 0.40, 0.20)],
        "furniture" => [c(0.62, 0.42, 0.24), c(0.78, 0.58, 0.36)],
        "architecture" => [c(0.80, 0.78, 0.72), c(0.65, 0.35, 0.28)],
        "vehicles" => [c(0.85, 0.20, 0.18), c(0.25, 0.30, 0.40)],
        "household" => [c(0.30, 0.55, 0.80), c(0.85, 0.85, 0.88)],
        "tools" => [c(0.55, 0.57, 0.60), c(0.70, 0.45, 0.20)],
        "recreation" => [c(0.95, 0.75, 0.15), c(0.20, 0.55, 0.85)],
        "nature" => [c(0.25, 0.60, 0.25), c(0.50, 0.35, 0.20)],
        "food" => [c(0.90, 0.45, 0.20), c(0.95, 0.85, 0.55)],
        "music" => [c(0.45, 0.25, 0.15), c(0.15, 0.15, 0.15)],
        "symbols" => [c(0.85, 0.15, 0.25), c(0.95, 0.80, 0.20)],
        "letters" => [c(0.20, 0.45, 0.85), c(0.95, 0.65, 0.15)],
        _ => [c(0.55, 0.60, 0.70), c(0.85, 0.55, 0.30)],
    }
}

/// The icon's colour under a block: the commonest colour (in 4-bit bins, then
/// averaged within the bin) of the silhouette pixels the block's rectangle covers.
fn icon_colour(sil: &Silhouette, t: &Target, b: &Block) -> Option<[f64; 4]> {
    let colors = sil.colors.as_ref()?;
    let (hx, _) = b.dimensions.half_footprint();
    let hz = b.dimensions.height() / 2.0;
    let (x0, x1, z0, z1) = (b.position.x - hx, b.position.x + hx, b.z() - hz, b.z() + hz);
    let k = t.mm_per_px;
    let u0 = (((x0 + t.width_mm / 2.0) / k).floor().max(0.0)) as usize;
    let u1 = (((x1 + t.width_mm / 2.0) / k).ceil() as usize).min(sil.width);
    let v0 = ((z0 / k).floor().max(0.0)) as usize;
    let v1 = ((z1 / k).ceil() as usize).min(sil.height);
    let mut bins: std::collections::HashMap<[u8; 3], (u32, [u32; 3])> = Default::default();
    for v in v0..v1 {
        let y = sil.height - 1 - v;
        for u in u0..u1 {
            let i = y * sil.width + u;
            if !sil.mask[i] {
                continue;
            }
            let c = colors[i];
            let e = bins
                .entry([c[0] >> 4, c[1] >> 4, c[2] >> 4])
                .or_insert((0, [0; 3]));
            e.0 += 1;
            for (sum, v) in e.1.iter_mut().zip(c) {
                *sum += v as u32;
            }
        }
    }
    let (n, sum) = bins.values().max_by_key(|(n, _)| *n)?;
    Some([
        sum[0] as f64 / *n as f64 / 255.0,
        sum[1] as f64 / *n as f64 / 255.0,
        sum[2] as f64 / *n as f64 / 255.0,
        1.0,
    ])
}

/// How a design is coloured where the icon has no colours: the object's regions,
/// else its category's palette.
#[derive(Clone, Copy, Debug)]
pub struct Look<'a> {
    pub category: &'a str,
    pub regions: &'a [ColorRegion],
}

impl Look<'_> {
    /// Where the colours come from, for design.json.
    fn source(&self, sil: &Silhouette) -> String {
        if sil.colors.is_some() {
            if sil
                .attribution
                .source
                .starts_with(crate::picture::SOURCE_PREFIX)
            {
                "from the picture".into()
            } else {
                "from the icon".into()
            }
        } else if !self.regions.is_empty() {
            "the object's colour regions".into()
        } else {
            format!("palette of {}", self.category)
        }
    }
}

/// The colour of the region holding the centre of `b`'s front face.
fn regions_colour(regions: &[ColorRegion], t: &Target, b: &Block) -> Option<[f64; 4]> {
    let fx = (b.position.x + t.width_mm / 2.0) / t.width_mm;
    let fz = b.z() / t.height_mm;
    region_colour(regions, fx.clamp(0.0, 1.0), fz.clamp(0.0, 1.0))
}

/// The design of a fit, named `name`, coloured, with metadata: `designer`,
/// `silhouette` (attribution), `front_view_iou`, `scale`.
pub fn design_of(fit: &Fit, sil: &Silhouette, set: &BlockSet, name: &str, look: Look) -> Design {
    let t = Target::new(sil, fit.mm_per_px);
    let pal = palette(look.category);
    let colour = |i: usize, b: &Block| {
        let fixed = b
            .block_type
            .as_deref()
            .and_then(|ty| set.get(ty))
            .and_then(|ty| ty.color);
        fixed
            .or_else(|| icon_colour(sil, &t, b))
            .or_else(|| regions_colour(look.regions, &t, b))
            .unwrap_or(pal[i % 2])
    };
    let blocks = blocks_of(&fit.pieces, &fit.kinds, set, Some(&colour));
    let mut metadata = Map::new();
    metadata.insert("designer".into(), json!("offline"));
    metadata.insert(
        "silhouette".into(),
        serde_json::to_value(&sil.attribution).expect("attribution serialises"),
    );
    metadata.insert("front_view_iou".into(), json!(round4(fit.iou)));
    metadata.insert(
        "silhouette_size_mm".into(),
        json!([round4(fit.width_mm), round4(fit.height_mm)]),
    );
    metadata.insert("colors".into(), Value::String(look.source(sil)));
    if let Some(r) = &fit.robustness {
        metadata.insert("robustness".into(), json!(r.summary(&blocks)));
    }
    Design {
        name: Some(name.to_owned()),
        blocks,
        metadata,
    }
}

pub fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}
