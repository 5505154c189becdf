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

pub use blox_core::objects::{ColorRegion, parse_hex, validate};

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
}
