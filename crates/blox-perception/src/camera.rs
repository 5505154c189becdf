//! The camera model of an RGB-D frame: pinhole intrinsics plus the camera-to-world
//! pose, read from JSON with clear errors, and the deprojection the pipeline uses.
//!
//! Convention (OpenCV): camera x right, y down, z forward (the optical axis); pixel
//! centres at integer coordinates; depth is z-depth in millimetres. The pose maps
//! camera to world: `p_world = R * p_cam + position_mm`, world Z up, millimetres.
//!
//! The pose is given as `position_mm` plus a unit quaternion `{w, x, y, z}`, or as a
//! 4x4 camera-to-world `matrix` (rows; translation in mm in the last column).

use crate::error::PerceptionError;
use crate::tray::Tray;
use blox_core::json::show_number;
use blox_core::{InputError, Problem};
use blox_render::PinholeCamera;
use glam::{DMat3, DQuat, DVec2, DVec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Largest focal length accepted (pixels): a million is a telescope, not a camera
/// over a tray, and beyond it the projection loses precision.
const MAX_FOCAL_PX: f64 = 1.0e6;

/// Largest accepted image side (pixels): anything bigger is a mistake.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Largest accepted image (pixels): the pipeline keeps about 30 bytes a pixel.
pub const MAX_PIXELS: u64 = 1 << 26;

/// A rotation as a quaternion, written with named parts so the order is never in doubt.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<DQuat> for Quaternion {
    fn from(q: DQuat) -> Self {
        Quaternion {
            w: q.w,
            x: q.x,
            y: q.y,
            z: q.z,
        }
    }
}

impl From<Quaternion> for DQuat {
    fn from(q: Quaternion) -> Self {
        DQuat::from_xyzw(q.x, q.y, q.z, q.w)
    }
}

/// Camera-to-world pose as written: `position_mm` + `quaternion`, or `matrix`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_mm: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<Quaternion>,
    /// 4x4 camera-to-world, row by row; translation (mm) in the last column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<[[f64; 4]; 4]>,
}

/// The camera file: intrinsics, pose, and optionally the depth encoding and the tray.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
    pub pose: PoseSpec,
    /// Units of the 16-bit depth PNG per millimetre (1 = mm, 10 = 0.1 mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_units_per_mm: Option<f64>,
    /// The tray in the same world frame, so one file describes the whole rig.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tray: Option<Tray>,
    /// Free-form note (e.g. which robot pose the frame was taken from).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A validated pinhole camera with its camera-to-world pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
    /// Camera-to-world rotation (unit).
    pub rotation: DQuat,
    /// Camera centre in the world (mm).
    pub position_mm: DVec3,
}

impl CameraModel {
    /// Reads and validates a camera file; also returns the tray and depth scale it holds.
    pub fn from_file(path: &Path) -> Result<(CameraModel, CameraFile), PerceptionError> {
        let source = path.display().to_string();
        let text = blox_core::json::read_text(path)?;
        CameraModel::from_json_str(&text, &source)
    }

    /// Parses and validates camera JSON; `source` names it in errors.
    pub fn from_json_str(
        text: &str,
        source: &str,
    ) -> Result<(CameraModel, CameraFile), PerceptionError> {
        let file: CameraFile = serde_json::from_str(text).map_err(|e| {
            PerceptionError::input(
                source,
                Problem::new(format!("not a camera file: {e}")).allowed(CAMERA_ALLOWED),
            )
        })?;
        let cam = CameraModel::from_spec(&file).map_err(|p| InputError::new(source, p))?;
        if let Some(tray) = &file.tray {
            tray.validate()
                .map_err(|p| InputError::new(format!("{source} (tray)"), p))?;
        }
        if let Some(s) = file.depth_units_per_mm
            && !(s.is_finite() && s > 0.0)
        {
            return Err(PerceptionError::input(
                source,
                Problem::new(format!("{} is not a positive number", show_number(s)))
                    .field("depth_units_per_mm")
                    .allowed("e.g. 1 (depth PNG in mm) or 10 (in 0.1 mm)"),
            ));
        }
        Ok((cam, file))
    }

    /// Validates the written form; every problem is collected.
    pub fn from_spec(f: &CameraFile) -> Result<CameraModel, Vec<Problem>> {
        let mut problems = Vec::new();
        for (name, v) in [("fx", f.fx), ("fy", f.fy)] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_FOCAL_PX) {
                problems.push(
                    Problem::new(format!(
                        "{} is not a positive focal length (pixels)",
                        show_number(v)
                    ))
                    .field(name)
                    .allowed(format!("a positive number up to {MAX_FOCAL_PX}, e.g. 900")),
                );
            }
        }
        for (name, v) in [("cx", f.cx), ("cy", f.cy)] {
            if !v.is_finite() {
                problems.push(Problem::new(format!("{v} is not a finite number")).field(name));
            }
        }
        for (name, v) in [("width", f.width), ("height", f.height)] {
            if v == 0 || v > MAX_IMAGE_SIDE {
                problems.push(
                    Problem::new(format!("{v} pixels is not a usable image side"))
                        .field(name)
                        .allowed(format!("1 to {MAX_IMAGE_SIDE}")),
                );
            }
        }
        if f.width as u64 * f.height as u64 > MAX_PIXELS {
            problems.push(
                Problem::new(format!("{}x{} is too large", f.width, f.height))
                    .field("width")
                    .allowed(format!("at most {MAX_PIXELS} pixels")),
            );
        }
        let pose = read_pose(&f.pose, &mut problems);
        if !problems.is_empty() {
            return Err(problems);
        }
        let (rotation, position_mm) = pose.expect("pose read without problems");
        Ok(CameraModel {
            fx: f.fx,
            fy: f.fy,
            cx: f.cx,
            cy: f.cy,
            width: f.width,
            height: f.height,
            rotation,
            position_mm,
        })
    }

    /// The written form (position + quaternion), with optional extras.
    pub fn to_file(&self, depth_units_per_mm: Option<f64>, tray: Option<Tray>) -> CameraFile {
        CameraFile {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
            pose: PoseSpec {
                position_mm: Some(self.position_mm.to_array()),
                quaternion: Some(self.rotation.into()),
                matrix: None,
            },
            depth_units_per_mm,
            tray,
            note: None,
        }
    }

    /// The same camera for the renderer.
    pub fn to_pinhole(&self) -> PinholeCamera {
        PinholeCamera {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
            rotation: self.rotation,
            translation: self.position_mm,
        }
    }

    /// The renderer's camera as a perception camera (rotation normalised).
    pub fn from_pinhole(c: &PinholeCamera) -> CameraModel {
        CameraModel {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
            rotation: c.rotation.normalize(),
            position_mm: c.translation,
        }
    }

    /// Camera-to-world rotation matrix (columns: camera x, y, z in the world).
    pub fn rotation_matrix(&self) -> DMat3 {
        DMat3::from_quat(self.rotation)
    }

    /// World direction through pixel `(u, v)`, scaled so that its camera-z part is 1:
    /// the point at z-depth `d` is `position_mm + d * pixel_dir(u, v)`.
    pub fn pixel_dir(&self, u: f64, v: f64) -> DVec3 {
        self.rotation_matrix() * DVec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// World point seen at pixel `(u, v)` with z-depth `depth_mm`.
    pub fn deproject(&self, u: f64, v: f64, depth_mm: f64) -> DVec3 {
        self.position_mm + self.pixel_dir(u, v) * depth_mm
    }

    /// Pixel coordinates of a world point, `None` behind the camera.
    pub fn project(&self, p: DVec3) -> Option<DVec2> {
        let c = self.rotation_matrix().transpose() * (p - self.position_mm);
        (c.z > 1e-9)
            .then(|| DVec2::new(self.fx * c.x / c.z + self.cx, self.fy * c.y / c.z + self.cy))
    }

    /// A camera straight above `target` at `height_mm`, looking down with image x
    /// along world +x (image down = world -y): the usual wrist-camera home pose.
    pub fn top_down(
        target: DVec3,
        height_mm: f64,
        fx: f64,
        fy: f64,
        width: u32,
        height: u32,
    ) -> Self {
        CameraModel::from_pinhole(&PinholeCamera::look_at(
            target + DVec3::Z * height_mm,
            target,
            DVec3::Y,
            fx,
            fy,
            (width as f64 - 1.0) / 2.0,
            (height as f64 - 1.0) / 2.0,
            width,
            height,
        ))
    }
}

const CAMERA_ALLOWED: &str = "{\"fx\", \"fy\", \"cx\", \"cy\", \"width\", \"height\", \"pose\": \
{\"position_mm\": [x, y, z], \"quaternion\": {\"w\", \"x\", \"y\", \"z\"}} or {\"matrix\": 4x4 rows}}";

fn read_pose(p: &PoseSpec, problems: &mut Vec<Problem>) -> Option<(DQuat, DVec3)> {
    let field = |f: &str| format!("pose.{f}");
    let position = match p.position_mm {
        Some(t) if t.iter().all(|x| x.is_finite()) => Some(DVec3::from_array(t)),
        Some(t) => {
            problems.push(
                Problem::new(format!("{t:?} has a non-finite component"))
                    .field(field("position_mm")),
            );
            return None;
        }
        None => None,
    };
    match (p.quaternion, p.matrix) {
        (Some(_), Some(_)) => {
            problems.push(
                Problem::new("gives both a quaternion and a matrix")
                    .field("pose")
                    .allowed("one of them"),
            );
            None
        }
        (None, None) => {
            problems.push(
                Problem::new("has no rotation")
                    .field("pose")
                    .allowed("\"quaternion\": {\"w\", \"x\", \"y\", \"z\"} with \"position_mm\", or a 4x4 \"matrix\""),
            );
            None
        }
        (Some(q), None) => {
            let q = DQuat::from(q);
            if !q.is_finite() || q.length() < 1e-6 {
                problems.push(
                    Problem::new(format!("{q} is not a usable rotation (non-finite or zero)"))
                        .field(field("quaternion")),
                );
                return None;
            }
            let Some(t) = position else {
                problems.push(
                    Problem::new("is missing (needed with a quaternion)")
                        .field(field("position_mm"))
                        .allowed("[x, y, z] in mm"),
                );
                return None;
            };
            Some((q.normalize(), t))
        }
        (None, Some(m)) => {
            if m.iter().flatten().any(|x| !x.is_finite()) {
                problems.push(Problem::new("has a non-finite entry").field(field("matrix")));
                return None;
            }
            if (m[3][0].abs() + m[3][1].abs() + m[3][2].abs() + (m[3][3] - 1.0).abs()) > 1e-6 {
                problems.push(
                    Problem::new(format!("last row is {:?}", m[3]))
                        .field(field("matrix"))
                        .allowed("[0, 0, 0, 1]"),
                );
                return None;
            }
            let r = DMat3::from_cols(
                DVec3::new(m[0][0], m[1][0], m[2][0]),
                DVec3::new(m[0][1], m[1][1], m[2][1]),
                DVec3::new(m[0][2], m[1][2], m[2][2]),
            );
            let off = (r.transpose() * r - DMat3::IDENTITY).to_cols_array();
            if off.iter().any(|x| x.abs() > 1e-3) || r.determinant() < 0.0 {
                problems.push(
                    Problem::new(
                        "its upper-left 3x3 block is not a rotation (orthonormal, determinant +1)",
                    )
                    .field(field("matrix")),
                );
                return None;
            }
            let t = DVec3::new(m[0][3], m[1][3], m[2][3]);
            if let Some(p) = position
                && (p - t).length() > 1e-3
            {
                problems.push(
                    Problem::new(format!("{p} differs from the matrix translation {t}"))
                        .field(field("position_mm"))
                        .allowed("leave it out, or give the same point"),
                );
                return None;
            }
            Some((DQuat::from_mat3(&r).normalize(), t))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"fx": 900, "fy": 900, "cx": 639.5, "cy": 359.5, "width": 1280, "height": 720,
        "pose": {"position_mm": [0, 0, 800], "quaternion": {"w": 0, "x": 1, "y": 0, "z": 0}}}"#;

    #[test]
    fn top_down_quaternion_deprojects_onto_the_floor() {
        let (cam, _) = CameraModel::from_json_str(GOOD, "cam").unwrap();
        let p = cam.deproject(639.5, 359.5, 800.0);
        assert!(p.length() < 1e-9, "{p}");
        // Image right = world +x, image down = world -y.
        let q = cam.deproject(639.5 + 90.0, 359.5 + 90.0, 800.0);
        assert!((q - DVec3::new(80.0, -80.0, 0.0)).length() < 1e-9, "{q}");
        let back = cam.project(q).unwrap();
        assert!((back - DVec2::new(729.5, 449.5)).length() < 1e-9);
        let td = CameraModel::top_down(DVec3::ZERO, 800.0, 900.0, 900.0, 1280, 720);
        assert!((td.deproject(729.5, 449.5, 800.0) - q).length() < 1e-9);
    }

    #[test]
    fn matrix_form_equals_quaternion_form() {
        let m = r#"{"fx": 900, "fy": 900, "cx": 639.5, "cy": 359.5, "width": 1280, "height": 720,
            "pose": {"matrix": [[1,0,0,0],[0,-1,0,0],[0,0,-1,800],[0,0,0,1]]}}"#;
        let (a, _) = CameraModel::from_json_str(GOOD, "a").unwrap();
        let (b, _) = CameraModel::from_json_str(m, "b").unwrap();
        let p = DVec3::new(12.0, -40.0, 25.0);
        assert!((a.project(p).unwrap() - b.project(p).unwrap()).length() < 1e-9);
    }

    fn err(text: &str) -> String {
        CameraModel::from_json_str(text, "cam.json")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_camera_files_say_what_is_wrong() {
        let e = err(r#"{"fy": 900, "cx": 1, "cy": 1, "width": 10, "height": 10, "pose": {}}"#);
        assert!(e.contains("cam.json") && e.contains("fx"), "{e}");
        let e = err(&GOOD.replace("\"fx\": 900", "\"fx\": 0"));
        assert!(e.contains("\"fx\"") && e.contains("positive"), "{e}");
        let e = err(&GOOD.replace("\"fx\": 900", "\"fx\": -3"));
        assert!(e.contains("\"fx\""), "{e}");
        let e = err(&GOOD.replace("\"fx\": 900", "\"fx\": NaN"));
        assert!(e.contains("cam.json"), "{e}");
        let e = err(&GOOD.replace("\"fx\": 900", "\"fx\": \"NaN\""));
        assert!(e.contains("fx") || e.contains("f64"), "{e}");
        let e = err(&GOOD.replace("\"width\": 1280", "\"width\": 0"));
        assert!(e.contains("\"width\""), "{e}");
        let e = err(&GOOD.replace("\"w\": 0, \"x\": 1", "\"w\": 0, \"x\": 0"));
        assert!(e.contains("quaternion"), "{e}");
        let e = err(&GOOD.replace("\"position_mm\": [0, 0, 800], ", ""));
        assert!(e.contains("position_mm"), "{e}");
        let e = err(
            r#"{"fx": 900, "fy": 900, "cx": 639.5, "cy": 359.5, "width": 1280, "height": 720,
            "pose": {"matrix": [[2,0,0,0],[0,-1,0,0],[0,0,-1,800],[0,0,0,1]]}}"#,
        );
        assert!(e.contains("rotation"), "{e}");
        let e = err("[1, 2]");
        assert!(e.contains("not a camera file"), "{e}");
    }
}
