//! The scene: blocks detected lying on the tray, as the planner takes them.
//!
//! A [`SceneBlock`] mirrors the fields of the perception crate's `Detection` that
//! planning needs (type, centre, yaw, which type axis is up, which type axes lie
//! along the detection's x/y/z). A scene file is either `{"blocks": [...]}` with
//! `type` per block, or a perception report `{"detections": [...]}` with
//! `matched_type` (detections without a type are skipped and reported).
//! Units: mm and degrees, world frame (z up).

use crate::math::MM_PER_M;
use blox_core::design::MAX_YAW_DEG;
use blox_core::json::{number_of, show_number, type_name};

/// Farthest a detected block may be from the robot's base (mm, per coordinate): the
/// cell is a few metres across, so anything beyond ten is a unit mistake.
const MAX_SCENE_MM: f64 = 10_000.0;
use blox_core::{Axis, BlockSet, BlockType, Dimensions, InputError, Problem, Shape};
use glam::{DMat3, DVec3};
use serde::Serialize;
use serde_json::{Value, json};
use std::path::Path;

/// One block lying on the tray.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneBlock {
    /// Label from perception (unique within the scene).
    pub id: u32,
    #[serde(rename = "type")]
    pub type_name: String,
    /// Centre (world, mm).
    pub position_mm: [f64; 3],
    /// Direction of the detection's x axis (the longer horizontal side; a lying
    /// cylinder's axis), deg counter-clockwise from world +x.
    pub yaw_deg: f64,
    /// The type's axis pointing up.
    pub up_axis: Axis,
    /// The type's axes along the detection's x, y and z (z = `up_axis`).
    pub axes: [Axis; 3],
}

/// Blocks on the tray.
#[derive(Clone, Debug, PartialEq, Default, Serialize)]
pub struct Scene {
    pub blocks: Vec<SceneBlock>,
    /// Remarks made while reading (detections skipped, axes completed).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

pub fn parse_axis(s: &str) -> Option<Axis> {
    match s.trim().to_ascii_lowercase().as_str() {
        "x" => Some(Axis::X),
        "y" => Some(Axis::Y),
        "z" => Some(Axis::Z),
        _ => None,
    }
}

pub fn axis_index(a: Axis) -> usize {
    match a {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::Z => 2,
    }
}

pub fn axis_of_index(i: usize) -> Axis {
    [Axis::X, Axis::Y, Axis::Z][i]
}

/// Extents (m) of a type along its own x, y, z (a cylinder's axis is z).
pub fn type_extents(t: &BlockType) -> DVec3 {
    match t.dimensions {
        Dimensions::Cuboid { x, y, z } => DVec3::new(x, y, z) / MM_PER_M,
        Dimensions::Cylinder { radius, height } => {
            DVec3::new(2.0 * radius, 2.0 * radius, height) / MM_PER_M
        }
    }
}

/// The type axes along a resting block's x, y, z when only the up axis is known: the
/// longer remaining axis along x (as perception reports it).
pub fn default_axes(t: &BlockType, up: Axis) -> [Axis; 3] {
    if t.shape == Shape::Cylinder {
        // Upright: the type frame as is. Lying: the cylinder axis (z) along x.
        return if up == Axis::Z {
            [Axis::X, Axis::Y, Axis::Z]
        } else {
            let other = if up == Axis::X { Axis::Y } else { Axis::X };
            [Axis::Z, other, up]
        };
    }
    let e = type_extents(t);
    let mut rest: Vec<Axis> = [Axis::X, Axis::Y, Axis::Z]
        .into_iter()
        .filter(|a| *a != up)
        .collect();
    rest.sort_by(|a, b| e[axis_index(*b)].total_cmp(&e[axis_index(*a)]));
    [rest[0], rest[1], up]
}

/// The rotation taking a block type's frame to the world when the type axes
/// `axes` lie along (cos yaw, sin yaw, 0), (-sin yaw, cos yaw, 0) and up. If that
/// assignment is a mirror image, the second direction is reversed (blocks are
/// symmetric, so the occupied space is the same).
pub fn frame_from_axes(axes: [Axis; 3], yaw: f64) -> DMat3 {
    let (s, c) = yaw.sin_cos();
    let dirs = [DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z];
    let mut cols = [DVec3::ZERO; 3];
    for k in 0..3 {
        cols[axis_index(axes[k])] = dirs[k];
    }
    let mut m = DMat3::from_cols(cols[0], cols[1], cols[2]);
    if m.determinant() < 0.0 {
        cols[axis_index(axes[1])] = -dirs[1];
        m = DMat3::from_cols(cols[0], cols[1], cols[2]);
    }
    m
}

impl SceneBlock {
    /// The block's type frame in the world.
    pub fn rotation(&self) -> DMat3 {
        frame_from_axes(self.axes, self.yaw_deg.to_radians())
    }
    pub fn center(&self) -> DVec3 {
        DVec3::from_array(self.position_mm) / MM_PER_M
    }
}

impl Scene {
    pub fn from_file(path: &Path, set: &BlockSet) -> Result<Scene, InputError> {
        blox_core::json::from_file(path, |v| Scene::from_value(v, set))
    }

    pub fn from_json_str(text: &str, source: &str, set: &BlockSet) -> Result<Scene, InputError> {
        blox_core::json::from_str(text, source, |v| Scene::from_value(v, set))
    }

    /// Reads `{"blocks": [...]}` or a perception report `{"detections": [...]}`.
    pub fn from_value(value: &Value, set: &BlockSet) -> Result<Scene, Vec<Problem>> {
        let allowed = "{\"blocks\": [{\"id\", \"type\", \"position_mm\", \"yaw_deg\", \"up_axis\"}, ...]} or a perception report {\"detections\": [...]}";
        let (list, perception) = match value {
            Value::Object(o) => match (o.get("blocks"), o.get("detections")) {
                (Some(Value::Array(l)), _) => (l, false),
                (_, Some(Value::Array(l))) => (l, true),
                _ => {
                    return Err(vec![
                        Problem::new("no \"blocks\" or \"detections\" list").allowed(allowed),
                    ]);
                }
            },
            Value::Array(l) => (l, false),
            other => {
                return Err(vec![
                    Problem::new(format!(
                        "a scene must be an object, got {}",
                        type_name(other)
                    ))
                    .allowed(allowed),
                ]);
            }
        };
        let mut problems = Vec::new();
        let mut scene = Scene::default();
        for (i, v) in list.iter().enumerate() {
            let Value::Object(o) = v else {
                problems.push(
                    Problem::new(format!("expected an object, got {}", type_name(v)))
                        .block(i, None),
                );
                continue;
            };
            let at = |field: &str, msg: String| Problem::new(msg).block(i, None).field(field);
            let id = match o.get("id").map(number_of) {
                Some(Ok(n)) if n >= 0.0 && n.fract() == 0.0 => n as u32,
                None => i as u32 + 1,
                Some(_) => {
                    problems.push(at("id", "must be a whole number".into()));
                    continue;
                }
            };
            let type_key = if perception { "matched_type" } else { "type" };
            let type_name_s = match o.get(type_key) {
                Some(Value::String(s)) => s.clone(),
                None | Some(Value::Null) if perception => {
                    scene
                        .notes
                        .push(format!("detection {id} has no matched type: skipped"));
                    continue;
                }
                _ => {
                    problems.push(
                        at(type_key, "is missing or not a string".into())
                            .allowed("the name of a type of the block set"),
                    );
                    continue;
                }
            };
            let Some(bt) = set.get(&type_name_s) else {
                let names: Vec<&str> = set.types.iter().map(|t| t.name.as_str()).collect();
                problems.push(
                    at(type_key, format!("unknown block type {type_name_s:?}"))
                        .allowed(names.join(", ")),
                );
                continue;
            };
            let pos = match o.get("position_mm") {
                Some(Value::Array(a)) if a.len() == 3 => {
                    let v: Vec<Option<f64>> = a.iter().map(|x| number_of(x).ok()).collect();
                    match (v[0], v[1], v[2]) {
                        (Some(x), Some(y), Some(z))
                            if [x, y, z].iter().any(|c| c.abs() > MAX_SCENE_MM) =>
                        {
                            problems.push(at("position_mm", "is out of range".into()).allowed(
                                format!(
                                    "each coordinate from -{MAX_SCENE_MM} up to {MAX_SCENE_MM} mm"
                                ),
                            ));
                            continue;
                        }
                        (Some(x), Some(y), Some(z)) => [x, y, z],
                        _ => {
                            problems.push(at("position_mm", "has a non-number".into()));
                            continue;
                        }
                    }
                }
                _ => {
                    problems.push(
                        at(
                            "position_mm",
                            "is missing or not a list of 3 numbers".into(),
                        )
                        .allowed("[x, y, z] in mm (the block's centre)"),
                    );
                    continue;
                }
            };
            let yaw = match o.get("yaw_deg").map(number_of) {
                Some(Ok(y)) if y.abs() > MAX_YAW_DEG => {
                    problems.push(
                        at("yaw_deg", format!("{} is out of range", show_number(y)))
                            .allowed(format!("from -{MAX_YAW_DEG} up to {MAX_YAW_DEG} degrees")),
                    );
                    continue;
                }
                Some(Ok(y)) => y,
                None => 0.0,
                Some(Err(e)) => {
                    problems.push(at("yaw_deg", e.to_string()));
                    continue;
                }
            };
            let up = match o.get("up_axis") {
                Some(Value::String(s)) => match parse_axis(s) {
                    Some(a) => a,
                    None => {
                        problems.push(
                            at("up_axis", format!("unknown axis {s:?}"))
                                .allowed("\"x\", \"y\" or \"z\""),
                        );
                        continue;
                    }
                },
                None | Some(Value::Null) => {
                    if bt.shape == Shape::Cylinder
                        && o.get("lying").and_then(Value::as_bool).unwrap_or(false)
                    {
                        Axis::X
                    } else {
                        Axis::Z
                    }
                }
                Some(_) => {
                    problems.push(at("up_axis", "must be a string".into()));
                    continue;
                }
            };
            let axes = match o.get("axes") {
                Some(Value::Array(a)) if a.len() == 3 => {
                    let v: Vec<Option<Axis>> =
                        a.iter().map(|x| x.as_str().and_then(parse_axis)).collect();
                    match (v[0], v[1], v[2]) {
                        (Some(x), Some(y), Some(z)) if x != y && y != z && x != z && z == up => {
                            [x, y, z]
                        }
                        _ => {
                            problems.push(at(
                                "axes",
                                "must name x, y, z once each, the last equal to up_axis".into(),
                            ));
                            continue;
                        }
                    }
                }
                None | Some(Value::Null) => default_axes(bt, up),
                Some(_) => {
                    problems.push(at("axes", "must be a list of 3 axis names".into()));
                    continue;
                }
            };
            if scene.blocks.iter().any(|b| b.id == id) {
                problems.push(at("id", format!("{id} is used twice")));
                continue;
            }
            scene.blocks.push(SceneBlock {
                id,
                type_name: type_name_s,
                position_mm: pos,
                yaw_deg: yaw,
                up_axis: up,
                axes,
            });
        }
        if problems.is_empty() {
            Ok(scene)
        } else {
            Err(problems)
        }
    }

    /// The scene of perception's detections (those with a matched type).
    pub fn from_detections(dets: &[blox_perception::Detection], set: &BlockSet) -> Scene {
        let mut scene = Scene::default();
        for d in dets {
            let Some(t) = d.matched_type.as_deref().and_then(|n| set.get(n)) else {
                scene
                    .notes
                    .push(format!("detection {} has no matched type: skipped", d.id));
                continue;
            };
            let up = d.up_axis.unwrap_or(if d.lying { Axis::X } else { Axis::Z });
            let axes = d
                .axes
                .filter(|a| a[2] == up)
                .unwrap_or_else(|| default_axes(t, up));
            scene.blocks.push(SceneBlock {
                id: d.id,
                type_name: t.name.clone(),
                position_mm: d.position_mm,
                yaw_deg: d.yaw_deg,
                up_axis: up,
                axes,
            });
        }
        scene
    }

    pub fn to_value(&self) -> Value {
        json!({"blocks": self.blocks, "notes": self.notes})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_map_type_axes_to_the_world() {
        // A beam lying with its 100 mm x along world y, its z up.
        let m = frame_from_axes([Axis::X, Axis::Y, Axis::Z], std::f64::consts::FRAC_PI_2);
        assert!((m * DVec3::X - DVec3::Y).length() < 1e-12);
        // Standing on end: type x up; a mirror assignment is fixed up.
        let m = frame_from_axes([Axis::Y, Axis::Z, Axis::X], 0.0);
        assert!((m * DVec3::X - DVec3::Z).length() < 1e-12);
        assert!(m.determinant() > 0.0);
        let m = frame_from_axes([Axis::Z, Axis::Y, Axis::X], 0.3);
        assert!(m.determinant() > 0.0 && (m * DVec3::X - DVec3::Z).length() < 1e-12);
    }

    #[test]
    fn reads_blocks_and_perception_reports() {
        let set = BlockSet::printed();
        let s = Scene::from_json_str(
            r#"{"blocks": [{"id": 4, "type": "large-100x25x25-cuboid", "position_mm": [400, -200, 17.5], "yaw_deg": 30, "up_axis": "y"}]}"#,
            "s",
            &set,
        )
        .unwrap();
        assert_eq!(s.blocks[0].axes, [Axis::X, Axis::Z, Axis::Y]);
        let r = Scene::from_json_str(
            r#"{"detections": [{"id": 1, "matched_type": "medium-40x40x40-cylinder", "lying": true, "position_mm": [0, 0, 25], "yaw_deg": 10, "up_axis": "x", "axes": ["z", "y", "x"]},
                               {"id": 2, "matched_type": null, "position_mm": [0, 0, 0]}]}"#,
            "r",
            &set,
        )
        .unwrap();
        assert_eq!(r.blocks.len(), 1);
        assert_eq!(r.notes.len(), 1);
        let e = Scene::from_json_str(
            r#"{"blocks": [{"type": "nope", "position_mm": [0, 0, 0]}, {"type": "small-25x25x25-cuboid"}]}"#,
            "bad.json",
            &set,
        )
        .unwrap_err();
        let t = e.to_string();
        assert!(
            t.contains("unknown block type") && t.contains("position_mm"),
            "{t}"
        );
        // A block 20 m away or turned 1e300 degrees is a mistake, refused with the range.
        let e = Scene::from_json_str(
            r#"{"blocks": [{"id": 1, "type": "small-25x25x25-cuboid", "position_mm": [20000, 0, 12.5]},
                           {"id": 2, "type": "small-25x25x25-cuboid", "position_mm": [0, 0, 12.5], "yaw_deg": 1e300}]}"#,
            "far.json",
            &set,
        )
        .unwrap_err();
        let t = e.to_string();
        assert!(t.contains("-10000 up to 10000 mm"), "{t}");
        assert!(t.contains("1.000e300 is out of range"), "{t}");
    }
}
