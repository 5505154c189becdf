//! What colour each block takes. In order: the block type's own colour when the
//! block set fixes one; the icon's colour under the block when the icon has colours;
//! the object's colour regions (`"colors"` in `data/objects.json`: penguin black
//! with orange feet, a bus red with black wheels); else two colours of its category.
//!
//! A region is a colour and, optionally, the part of the silhouette it covers, as
//! fractions of its height (`z`, 0 at the bottom) and width (`x`, 0 at the left):
//!
//! ```json
//! "colors": [
//!   {"color": "#f28c1e", "z": [0.0, 0.08]},
//!   {"color": "#1c1c1c"}
//! ]
//! ```
//!
//! A block takes the first region that holds the centre of its front face; a
//! region without `z` and `x` holds everything, so the last one is the default.

use crate::OfflineError;
use serde::{Deserialize, Serialize};

/// One coloured part of an object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorRegion {
    /// `#RRGGBB`.
    pub color: String,
    /// Bottom and top of the region, as fractions of the silhouette's height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<[f64; 2]>,
    /// Left and right, as fractions of its width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<[f64; 2]>,
}

impl ColorRegion {
    /// Whether the point (fractions of width and height) lies in the region.
    fn holds(&self, fx: f64, fz: f64) -> bool {
        let inside = |r: Option<[f64; 2]>, v: f64| r.is_none_or(|[a, b]| v >= a && v <= b);
        inside(self.x, fx) && inside(self.z, fz)
    }
}

/// `#RRGGBB` (or `RRGGBB`) as RGBA in 0-1.
pub fn parse_hex(s: &str) -> Result<[f64; 4], OfflineError> {
    let h = s.trim().trim_start_matches('#');
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(OfflineError::BadColour(s.to_owned()));
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).expect("checked hex") as f64 / 255.0;
    Ok([byte(0), byte(2), byte(4), 1.0])
}

/// Every problem with a list of regions, each naming the entry and field.
pub fn validate(regions: &[ColorRegion]) -> Vec<String> {
    let mut out = Vec::new();
    for (i, r) in regions.iter().enumerate() {
        if let Err(e) = parse_hex(&r.color) {
            out.push(format!("colors[{i}].color: {e}"));
        }
        for (field, range) in [("z", r.z), ("x", r.x)] {
            if let Some([a, b]) = range
                && !(a.is_finite()
                    && b.is_finite()
                    && (0.0..=1.0).contains(&a)
                    && a <= b
                    && b <= 1.0)
            {
                out.push(format!(
                    "colors[{i}].{field}: [{a}, {b}] is not a range of fractions (allowed: [lo, hi] with 0 <= lo <= hi <= 1)"
                ));
            }
        }
    }
    out
}

/// The colour of the first region holding (fx, fz), if any (regions validated).
pub fn region_colour(regions: &[ColorRegion], fx: f64, fz: f64) -> Option<[f64; 4]> {
    regions
        .iter()
        .find(|r| r.holds(fx, fz))
        .and_then(|r| parse_hex(&r.color).ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn penguin() -> Vec<ColorRegion> {
        serde_json::from_str(
            r##"[{"color": "#f28c1e", "z": [0.0, 0.08]}, {"color": "#ffffff", "z": [0.2, 0.7], "x": [0.3, 0.7]}, {"color": "#1c1c1c"}]"##,
        )
        .unwrap()
    }

    #[test]
    fn the_first_region_holding_the_point_wins() {
        let p = penguin();
        assert!(validate(&p).is_empty());
        let orange = region_colour(&p, 0.5, 0.04).unwrap();
        assert!((orange[0] - 242.0 / 255.0).abs() < 1e-12);
        assert_eq!(region_colour(&p, 0.5, 0.5).unwrap(), [1.0, 1.0, 1.0, 1.0]);
        let black = region_colour(&p, 0.1, 0.5).unwrap();
        assert!(black[0] < 0.2);
        assert_eq!(region_colour(&[], 0.5, 0.5), None);
    }

    #[test]
    fn bad_regions_are_named() {
        let bad: Vec<ColorRegion> =
            serde_json::from_str(r##"[{"color": "red"}, {"color": "#000000", "z": [0.5, 0.2]}]"##)
                .unwrap();
        let p = validate(&bad);
        assert_eq!(p.len(), 2, "{p:?}");
        assert!(p[0].starts_with("colors[0].color") && p[0].contains("#RRGGBB"));
        assert!(p[1].starts_with("colors[1].z"));
        // Unknown fields are refused when read.
        assert!(
            serde_json::from_str::<ColorRegion>(r##"{"color": "#000000", "y": [0, 1]}"##).is_err()
        );
    }
}
