//! Block shapes and their dimensions in millimetres, read from JSON with clear errors.

use crate::error::Problem;
use crate::json::{Fields, NumberRange};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Largest accepted block dimension (mm): anything bigger is a unit mix-up.
pub const MAX_DIMENSION_MM: f64 = 1000.0;

const DIMENSION_RANGE: NumberRange = NumberRange {
    lo: 0.0,
    lo_open: true,
    hi: MAX_DIMENSION_MM,
    unit: " mm",
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    Cuboid,
    Cylinder,
}

impl Shape {
    pub const ALLOWED: &'static str = "\"cuboid\" or \"cylinder\"";

    pub fn parse(s: &str) -> Option<Shape> {
        match s.trim().to_ascii_lowercase().as_str() {
            "cuboid" => Some(Shape::Cuboid),
            "cylinder" => Some(Shape::Cylinder),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Shape::Cuboid => "cuboid",
            Shape::Cylinder => "cylinder",
        }
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Size of a block in mm. For a cuboid in a design, `x`, `y`, `z` are its extents
/// along its own axes after yaw (z is vertical); for a cylinder the axis is vertical.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Dimensions {
    Cuboid { x: f64, y: f64, z: f64 },
    Cylinder { radius: f64, height: f64 },
}

impl Dimensions {
    pub fn shape(&self) -> Shape {
        match self {
            Dimensions::Cuboid { .. } => Shape::Cuboid,
            Dimensions::Cylinder { .. } => Shape::Cylinder,
        }
    }
    /// Vertical extent (mm) of the block as given.
    pub fn height(&self) -> f64 {
        match *self {
            Dimensions::Cuboid { z, .. } => z,
            Dimensions::Cylinder { height, .. } => height,
        }
    }
    /// Half of the horizontal extents (mm) along the block's own x and y.
    pub fn half_footprint(&self) -> (f64, f64) {
        match *self {
            Dimensions::Cuboid { x, y, .. } => (x / 2.0, y / 2.0),
            Dimensions::Cylinder { radius, .. } => (radius, radius),
        }
    }
    pub fn volume_mm3(&self) -> f64 {
        match *self {
            Dimensions::Cuboid { x, y, z } => x * y * z,
            Dimensions::Cylinder { radius, height } => {
                std::f64::consts::PI * radius * radius * height
            }
        }
    }

    /// Reads `dimensions` of `parent` for the given shape; all problems are collected.
    pub fn read(parent: &Fields, shape: Shape, problems: &mut Vec<Problem>) -> Option<Dimensions> {
        let dims = parent.nested("dimensions", problems)?;
        let before = problems.len();
        let keys: &[&str] = match shape {
            Shape::Cuboid => &["x", "y", "z"],
            Shape::Cylinder => &["radius", "height"],
        };
        // A cylinder given x/y/z (or the reverse) is a common slip: say which keys belong.
        if keys.iter().any(|k| !dims.has(k)) {
            let wrong = match shape {
                Shape::Cuboid => dims.has("radius") || dims.has("height"),
                Shape::Cylinder => dims.has("x") || dims.has("z"),
            };
            if wrong {
                problems.push(
                    parent
                        .problem("dimensions", format!("do not fit the shape {shape}"))
                        .allowed(format!("{} has dimensions {{{}}}", shape, keys.join(", "))),
                );
                return None;
            }
        }
        let v: Vec<Option<f64>> = keys
            .iter()
            .map(|k| dims.number_in(k, true, DIMENSION_RANGE, problems))
            .collect();
        if problems.len() > before {
            return None;
        }
        Some(match shape {
            Shape::Cuboid => Dimensions::Cuboid {
                x: v[0]?,
                y: v[1]?,
                z: v[2]?,
            },
            Shape::Cylinder => Dimensions::Cylinder {
                radius: v[0]?,
                height: v[1]?,
            },
        })
    }
}

impl fmt::Display for Dimensions {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Dimensions::Cuboid { x, y, z } => {
                write!(f, "cuboid {}x{}x{} mm", fmt_mm(x), fmt_mm(y), fmt_mm(z))
            }
            Dimensions::Cylinder { radius, height } => {
                write!(
                    f,
                    "cylinder radius {} mm, height {} mm",
                    fmt_mm(radius),
                    fmt_mm(height)
                )
            }
        }
    }
}

/// A length in mm without trailing zeros: 25, 12.5, 0.25.
pub fn fmt_mm(x: f64) -> String {
    let s = format!("{:.3}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

/// The six orders of a box's three axes, the identity first and then those that
/// keep the third axis (z, up) in place before the rest: a search that takes the
/// first fit keeps a block upright when it can.
pub const AXIS_PERMUTATIONS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [1, 0, 2],
    [0, 2, 1],
    [2, 0, 1],
    [1, 2, 0],
    [2, 1, 0],
];
