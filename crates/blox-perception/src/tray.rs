//! The tray the blocks lie in: its floor (a height, or a plane) and its outline, the
//! inner edge of its walls in world x/y. Heights in the pipeline are measured from
//! this floor; points outside the outline (walls, table) are ignored.

use blox_core::{InputError, Problem};
use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// A tilted floor: its upward normal and one point on it (world, mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayPlane {
    pub normal: [f64; 3],
    pub point_mm: [f64; 3],
}

/// The tray as written in JSON (see docs/perception.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tray {
    /// Height of a horizontal floor (mm); used when `plane` is absent.
    #[serde(default)]
    pub floor_z_mm: f64,
    /// A tilted floor instead of `floor_z_mm`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane: Option<TrayPlane>,
    /// Inner edge of the walls: a simple polygon in world x/y (mm), at least three
    /// corners, either winding. Empty: everything the camera sees is tray.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outline_mm: Vec<[f64; 2]>,
    /// Points closer than this to the outline are ignored (the walls' inner faces).
    #[serde(default = "default_margin")]
    pub margin_mm: f64,
}

fn default_margin() -> f64 {
    3.0
}

impl Default for Tray {
    /// A floor at z = 0 with no outline.
    fn default() -> Tray {
        Tray {
            floor_z_mm: 0.0,
            plane: None,
            outline_mm: Vec::new(),
            margin_mm: default_margin(),
        }
    }
}

/// What a tray file may hold, for errors.
const TRAY_ALLOWED: &str = "{\"floor_z_mm\": 0, \"outline_mm\": [[x, y], ...]} or {\"plane\": {\"normal\": [..], \"point_mm\": [..]}, ...}";

impl Tray {
    /// Reads and validates a tray file (bounded like every input file).
    pub fn from_file(path: &std::path::Path) -> Result<Tray, InputError> {
        let text = blox_core::json::read_text(path)?;
        Tray::from_json_str(&text, &path.display().to_string())
    }

    /// Parses and validates tray JSON; `source` names it in errors.
    pub fn from_json_str(text: &str, source: &str) -> Result<Tray, InputError> {
        let tray: Tray = serde_json::from_str(text).map_err(|e| {
            InputError::single(
                source,
                Problem::new(format!("not a tray file: {e}")).allowed(TRAY_ALLOWED),
            )
        })?;
        tray.validate().map_err(|p| InputError::new(source, p))?;
        Ok(tray)
    }

    /// An axis-aligned rectangular tray centred at `(cx, cy)` with inner size `w x h`.
    pub fn rectangle(cx: f64, cy: f64, w: f64, h: f64, floor_z_mm: f64) -> Tray {
        let (a, b) = (w / 2.0, h / 2.0);
        Tray {
            floor_z_mm,
            plane: None,
            outline_mm: vec![
                [cx - a, cy - b],
                [cx + a, cy - b],
                [cx + a, cy + b],
                [cx - a, cy + b],
            ],
            margin_mm: default_margin(),
        }
    }

    /// Every problem with the numbers (fields named as in the JSON).
    pub fn validate(&self) -> Result<(), Vec<Problem>> {
        let mut problems = Vec::new();
        if !self.floor_z_mm.is_finite() {
            problems.push(Problem::new("is not a finite number").field("floor_z_mm"));
        }
        if !(self.margin_mm.is_finite() && self.margin_mm >= 0.0) {
            problems.push(
                Problem::new(format!(
                    "{} is not a length",
                    blox_core::json::show_number(self.margin_mm)
                ))
                .field("margin_mm")
                .allowed("0 or more mm"),
            );
        }
        if let Some(p) = &self.plane {
            let n = DVec3::from_array(p.normal);
            if !n.is_finite() || n.length() < 1e-9 {
                problems.push(Problem::new("is not a usable normal").field("plane.normal"));
            } else if n.normalize().z.abs() < 0.5 {
                problems.push(
                    Problem::new("tilts more than 60 degrees from vertical")
                        .field("plane.normal")
                        .allowed("a floor seen from above, e.g. [0, 0, 1]"),
                );
            }
            if p.point_mm.iter().any(|x| !x.is_finite()) {
                problems.push(Problem::new("has a non-finite component").field("plane.point_mm"));
            }
        }
        if !self.outline_mm.is_empty() {
            if self.outline_mm.len() < 3 {
                problems.push(
                    Problem::new(format!("has {} corners", self.outline_mm.len()))
                        .field("outline_mm")
                        .allowed("at least 3 [x, y] corners, or none"),
                );
            } else if self.outline_mm.iter().flatten().any(|x| !x.is_finite()) {
                problems.push(Problem::new("has a non-finite coordinate").field("outline_mm"));
            } else if polygon_area(&self.outline_mm).abs() < 1.0 {
                problems.push(Problem::new("encloses no area").field("outline_mm"));
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems)
        }
    }

    /// Unit upward normal `n` and offset `c` of the floor: height above it is `n·p - c`.
    pub fn height_frame(&self) -> (DVec3, f64) {
        match &self.plane {
            Some(p) => {
                let mut n = DVec3::from_array(p.normal).normalize();
                if n.z < 0.0 {
                    n = -n;
                }
                (n, n.dot(DVec3::from_array(p.point_mm)))
            }
            None => (DVec3::Z, self.floor_z_mm),
        }
    }

    /// Height (mm) of a world point above the floor.
    pub fn height_of(&self, p: DVec3) -> f64 {
        let (n, c) = self.height_frame();
        n.dot(p) - c
    }

    /// A fast inside test for the pipeline.
    pub(crate) fn region(&self) -> TrayRegion {
        TrayRegion::new(&self.outline_mm, self.margin_mm)
    }
}

/// Signed area of a polygon (counter-clockwise positive).
pub(crate) fn polygon_area(pts: &[[f64; 2]]) -> f64 {
    let n = pts.len();
    (0..n)
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// The outline prepared for millions of inside tests: bounds plus edges.
#[derive(Clone, Debug)]
pub(crate) struct TrayRegion {
    edges: Vec<(DVec2, DVec2)>,
    lo: DVec2,
    hi: DVec2,
    margin: f64,
}

impl TrayRegion {
    fn new(outline: &[[f64; 2]], margin: f64) -> TrayRegion {
        let pts: Vec<DVec2> = outline.iter().map(|p| DVec2::from_array(*p)).collect();
        let n = pts.len();
        let edges = (0..n).map(|i| (pts[i], pts[(i + 1) % n])).collect();
        let lo = pts
            .iter()
            .fold(DVec2::splat(f64::INFINITY), |a, p| a.min(*p));
        let hi = pts
            .iter()
            .fold(DVec2::splat(f64::NEG_INFINITY), |a, p| a.max(*p));
        TrayRegion {
            edges,
            lo: lo + margin,
            hi: hi - margin,
            margin,
        }
    }

    /// Inside the outline and at least `margin` from it (always true without one).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        if self.edges.len() < 3 {
            return true;
        }
        if x < self.lo.x || y < self.lo.y || x > self.hi.x || y > self.hi.y {
            return false;
        }
        let p = DVec2::new(x, y);
        let mut inside = false;
        for &(a, b) in &self.edges {
            if (a.y > y) != (b.y > y) && x < a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y) {
                inside = !inside;
            }
        }
        inside
            && (self.margin <= 0.0
                || self
                    .edges
                    .iter()
                    .all(|&(a, b)| segment_distance(p, a, b) >= self.margin))
    }
}

fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared().max(1e-300)).clamp(0.0, 1.0);
    (a + ab * t - p).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_respects_outline_and_margin() {
        let t = Tray::rectangle(0.0, 0.0, 100.0, 50.0, 0.0);
        let r = t.region();
        assert!(r.contains(0.0, 0.0));
        assert!(r.contains(46.0, 0.0));
        assert!(!r.contains(48.0, 0.0), "within the 3 mm margin");
        assert!(!r.contains(60.0, 0.0));
        assert!(Tray::default().region().contains(1e6, -1e6));
    }

    #[test]
    fn plane_heights() {
        let t = Tray {
            plane: Some(TrayPlane {
                normal: [0.0, 0.0, -2.0],
                point_mm: [0.0, 0.0, 5.0],
            }),
            ..Tray::default()
        };
        assert!((t.height_of(DVec3::new(3.0, 4.0, 30.0)) - 25.0).abs() < 1e-12);
        let bad = Tray {
            outline_mm: vec![[0.0, 0.0], [1.0, 1.0]],
            ..Tray::default()
        };
        assert!(bad.validate().is_err());
    }
}
