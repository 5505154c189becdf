//! The workcell: where everything is around the UR5e, read from JSON (mm and deg)
//! and handed to the rest of the crate in SI (m, rad).
//!
//! Frames: *world* is the table frame (z up, table top at `table_z_mm`); the robot's
//! base sits at `robot.base_pose` in it (identity by default, so world = base). The
//! *build area* maps design coordinates to the world: design (0, 0, 0) is
//! `build_area.origin_mm` (on the tilt plate's top), the design's x axis is turned
//! by `build_area.yaw_deg`. The *tool* is a suction cup on the flange: tool z is the
//! flange z, the TCP is `tool.tcp_offset_mm` from the flange along it. The
//! *bracket* frame has its origin on the V-groove's inner corner line, x along the
//! groove, z up; its two faces rise at 45 degrees on either side. See docs/robot.md.

use crate::kinematics::{DhParams, JointLimits, Joints, Ur};
use crate::math::{MM_PER_M, Pose, PoseSpec, rot_z};
use blox_core::error::json_syntax_problem;
use blox_core::json::show_number;
use blox_core::{InputError, Problem};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Largest length in a workcell file (mm): the cell is a few metres across, so a
/// longer tool or offset is a unit mistake.
const MAX_LENGTH_MM: f64 = 10_000.0;

/// The default workcell shipped with the project (fixtures/workcell/default.json).
pub const DEFAULT_WORKCELL_JSON: &str = include_str!("../../../fixtures/workcell/default.json");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workcell {
    pub name: String,
    pub robot: RobotSpec,
    pub tool: ToolSpec,
    pub suction: SuctionSpec,
    /// Height of the table top in the world (mm).
    pub table_z_mm: f64,
    pub build_area: BuildArea,
    pub tilt_plate: TiltPlate,
    pub tray: TraySpec,
    pub bracket: BracketSpec,
    pub camera: CameraMount,
    pub motion: MotionSpec,
    /// Contact is declared when the TCP force exceeds this (N).
    pub force_threshold_n: f64,
    pub safety: SafetySpec,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Only "UR5e" has built-in DH parameters.
    pub model: String,
    /// The robot base in the world.
    #[serde(default)]
    pub base_pose: PoseSpec,
    /// Lower and upper limit per joint (deg).
    pub joint_limits_deg: [[f64; 2]; 6],
    /// Start and end configuration of every program (deg); also the IK seed.
    pub home_joints_deg: [f64; 6],
}

/// Suction gripper geometry: a body cylinder on the flange and a cup cylinder that
/// ends at the TCP, both around the tool z axis; the wrist links as capsules.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolSpec {
    /// TCP in the flange frame (mm); the cup points along +z of the flange.
    pub tcp_offset_mm: [f64; 3],
    pub body_radius_mm: f64,
    pub body_length_mm: f64,
    pub cup_radius_mm: f64,
    pub cup_length_mm: f64,
    /// Radius of the capsules around the wrist links (joint 5 to the flange).
    pub wrist_radius_mm: f64,
    /// Tool mass (kg) for `set_payload`.
    pub payload_kg: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuctionSpec {
    /// Standard digital output that switches the vacuum on.
    pub vacuum_output: u8,
    /// Optional output pulsed on release to blow the part off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blow_off_output: Option<u8>,
    /// Seconds to wait after switching the vacuum on, and after releasing.
    pub grip_wait_s: f64,
    pub release_wait_s: f64,
    /// The smallest face side (mm) the cup can seal on.
    pub min_face_mm: f64,
}

/// Where designs are built: design (0, 0, 0) maps to `origin_mm` (on the plate top).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildArea {
    pub origin_mm: [f64; 3],
    #[serde(default)]
    pub yaw_deg: f64,
    /// Usable size around the origin (x, y in the design frame, mm).
    pub size_mm: [f64; 2],
}

/// The tilt plate the structure is built on; rotating it about its hinge dumps the
/// blocks into the tray (the reset).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TiltPlate {
    /// Centre of the plate's top face (x, y) and its size (mm).
    pub center_mm: [f64; 2],
    pub size_mm: [f64; 2],
    pub thickness_mm: f64,
    /// Height of the plate's top face (mm).
    pub top_z_mm: f64,
    /// A point on the hinge line and its direction; a positive rotation of
    /// `tilt_deg` about it (right-hand rule) tips the plate toward the tray.
    pub hinge_point_mm: [f64; 3],
    pub hinge_axis: [f64; 3],
    pub tilt_deg: f64,
    /// Where the robot presses (the end of the plate's lever) and how far down.
    pub press_point_mm: [f64; 3],
    pub press_depth_mm: f64,
}

/// The tray the blocks lie in: an axis-aligned box open at the top.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraySpec {
    pub center_mm: [f64; 2],
    /// Inner size (x, y), between the walls (mm).
    pub inner_size_mm: [f64; 2],
    pub floor_z_mm: f64,
    /// Wall height above the floor, and thickness (mm).
    pub wall_height_mm: f64,
    pub wall_thickness_mm: f64,
    /// Blocks put back into the tray keep this far from the walls (mm).
    pub margin_mm: f64,
}

/// The 90-degree angle bracket mounted corner down: a V groove for re-orientation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BracketSpec {
    /// The inner corner line's centre (mm).
    pub corner_mm: [f64; 3],
    /// Direction of the groove line (deg about world z).
    pub yaw_deg: f64,
    /// Width of each face up the slope, length of the groove, plate thickness (mm).
    pub face_length_mm: f64,
    pub groove_length_mm: f64,
    pub thickness_mm: f64,
    /// A block is brought this far off the faces before the guarded descent (mm).
    pub release_gap_mm: f64,
}

/// The wrist camera: its pose on the flange and the capture pose above the tray.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    /// Camera optical frame (z along the view) in the flange frame.
    pub flange_to_camera: PoseSpec,
    /// TCP position of the capture pose (tool pointing down) and its yaw.
    pub capture_tcp_mm: [f64; 3],
    #[serde(default)]
    pub capture_yaw_deg: f64,
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    /// Collision box of the camera housing (half extents in the camera frame, mm).
    pub housing_half_mm: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    pub joint_speed_deg_s: f64,
    pub joint_accel_deg_s2: f64,
    pub linear_speed_mm_s: f64,
    pub linear_accel_mm_s2: f64,
    /// Transit moves keep the held block (or the cup) this far above everything (mm).
    pub transit_clearance_mm: f64,
    /// Vertical approach and retreat above a pick or place (mm).
    pub approach_height_mm: f64,
    /// The guarded descent starts this far before the expected contact (mm).
    pub precontact_mm: f64,
    pub descent_speed_mm_s: f64,
    /// How far past the expected contact the descent may go before it gives up (mm).
    pub descent_overshoot_mm: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySpec {
    /// Robot and tool parts keep at least this from every obstacle (mm).
    pub min_clearance_mm: f64,
    /// A held block may touch (penetrate by at most this, mm) what it is placed on
    /// or against.
    pub contact_tolerance_mm: f64,
    /// Path sampling for the checks: at most this far (mm) and this turn (deg)
    /// between samples of a straight move; joint moves by this many deg.
    pub path_step_mm: f64,
    pub path_step_deg: f64,
    /// Between two samples of a straight move no joint may jump more than this (deg):
    /// a bigger jump means a configuration flip or a singularity on the way.
    pub max_joint_jump_deg: f64,
    /// Singularity margins every waypoint must keep.
    pub min_wrist_sin: f64,
    pub min_elbow_sin: f64,
    pub min_shoulder_mm: f64,
}

impl Default for Workcell {
    fn default() -> Self {
        Workcell::from_json_str(DEFAULT_WORKCELL_JSON, "built-in default workcell")
            .expect("the shipped workcell is valid")
    }
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a) / MM_PER_M
}

impl Workcell {
    pub fn from_file(path: &Path) -> Result<Workcell, InputError> {
        let source = path.display().to_string();
        let text = blox_core::json::read_text(path)?;
        Workcell::from_json_str(&text, &source)
    }

    pub fn from_json_str(text: &str, source: &str) -> Result<Workcell, InputError> {
        let w: Workcell = serde_json::from_str(text)
            .map_err(|e| InputError::single(source, json_syntax_problem(&e)))?;
        let problems = w.validate();
        if problems.is_empty() {
            Ok(w)
        } else {
            Err(InputError::new(source, problems))
        }
    }

    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(self).expect("workcell serialises")
    }

    /// Every problem with the numbers (signs, sizes, the model, the tool stack).
    pub fn validate(&self) -> Vec<Problem> {
        let mut p = Vec::new();
        let mut positive = |field: &str, v: f64| {
            // A tool ten metres long is a unit mistake, not a tool.
            if !(v.is_finite() && v > 0.0 && v <= MAX_LENGTH_MM) {
                p.push(
                    Problem::new(format!("must be a positive number, got {}", show_number(v)))
                        .field(field)
                        .allowed(format!("> 0 and at most {MAX_LENGTH_MM} mm")),
                );
            }
        };
        positive("tool.body_radius_mm", self.tool.body_radius_mm);
        positive("tool.body_length_mm", self.tool.body_length_mm);
        positive("tool.cup_radius_mm", self.tool.cup_radius_mm);
        positive("tool.cup_length_mm", self.tool.cup_length_mm);
        positive("tool.wrist_radius_mm", self.tool.wrist_radius_mm);
        positive("tray.inner_size_mm[0]", self.tray.inner_size_mm[0]);
        positive("tray.inner_size_mm[1]", self.tray.inner_size_mm[1]);
        positive("tray.wall_height_mm", self.tray.wall_height_mm);
        positive("tray.wall_thickness_mm", self.tray.wall_thickness_mm);
        positive("tilt_plate.thickness_mm", self.tilt_plate.thickness_mm);
        positive("tilt_plate.tilt_deg", self.tilt_plate.tilt_deg);
        positive("bracket.face_length_mm", self.bracket.face_length_mm);
        positive("bracket.groove_length_mm", self.bracket.groove_length_mm);
        positive("bracket.thickness_mm", self.bracket.thickness_mm);
        positive("motion.joint_speed_deg_s", self.motion.joint_speed_deg_s);
        positive("motion.joint_accel_deg_s2", self.motion.joint_accel_deg_s2);
        positive("motion.linear_speed_mm_s", self.motion.linear_speed_mm_s);
        positive("motion.linear_accel_mm_s2", self.motion.linear_accel_mm_s2);
        positive("motion.descent_speed_mm_s", self.motion.descent_speed_mm_s);
        positive("motion.precontact_mm", self.motion.precontact_mm);
        positive(
            "motion.descent_overshoot_mm",
            self.motion.descent_overshoot_mm,
        );
        positive("force_threshold_n", self.force_threshold_n);
        positive("safety.path_step_mm", self.safety.path_step_mm);
        positive("safety.path_step_deg", self.safety.path_step_deg);
        positive("safety.max_joint_jump_deg", self.safety.max_joint_jump_deg);
        positive("camera.fx_px", self.camera.fx_px);
        positive("camera.fy_px", self.camera.fy_px);
        if self.robot.model != "UR5e" {
            p.push(
                Problem::new(format!("unknown robot model {:?}", self.robot.model))
                    .field("robot.model")
                    .allowed("\"UR5e\""),
            );
        }
        for (i, [lo, hi]) in self.robot.joint_limits_deg.iter().enumerate() {
            if !(lo < hi && *lo >= -360.0 && *hi <= 360.0) {
                p.push(
                    Problem::new(format!(
                        "joint {} has limits [{}, {}] deg",
                        i + 1,
                        show_number(*lo),
                        show_number(*hi)
                    ))
                    .field(format!("robot.joint_limits_deg[{i}]"))
                    .allowed("lower < upper, within [-360, 360] (the UR5e's hardware range)"),
                );
            }
            let h = self.robot.home_joints_deg[i];
            if h < *lo || h > *hi {
                p.push(
                    Problem::new(format!(
                        "home joint {} is {} deg, outside its limits",
                        i + 1,
                        show_number(h)
                    ))
                    .field(format!("robot.home_joints_deg[{i}]")),
                );
            }
        }
        let stack = self.tool.body_length_mm + self.tool.cup_length_mm;
        let tcp = self.tool.tcp_offset_mm;
        if (tcp[2] - stack).abs() > 1.0 || tcp[0].hypot(tcp[1]) > 1.0 {
            p.push(
                Problem::new(format!(
                    "the TCP ({}, {}, {}) mm is not at the end of body + cup ({stack} mm along z)",
                    tcp[0], tcp[1], tcp[2]
                ))
                .field("tool.tcp_offset_mm")
                .allowed("[0, 0, body_length_mm + cup_length_mm]"),
            );
        }
        let a = self.tilt_plate.hinge_axis;
        if DVec3::from_array(a).length() < 1e-9 {
            p.push(Problem::new("is a zero vector").field("tilt_plate.hinge_axis"));
        }
        p
    }

    /// The arm with this workcell's joint limits.
    pub fn ur(&self) -> Ur {
        let l = self.robot.joint_limits_deg;
        Ur {
            dh: DhParams::UR5E,
            limits: JointLimits {
                lower: std::array::from_fn(|i| l[i][0].to_radians()),
                upper: std::array::from_fn(|i| l[i][1].to_radians()),
            },
        }
    }

    pub fn home(&self) -> Joints {
        self.robot.home_joints_deg.map(f64::to_radians)
    }

    /// The robot base in the world.
    pub fn world_to_base(&self) -> Pose {
        self.robot.base_pose.to_pose()
    }

    /// The TCP in the flange frame.
    pub fn flange_to_tcp(&self) -> Pose {
        Pose::from_translation(v3(self.tool.tcp_offset_mm))
    }

    /// The flange pose (base frame) that puts the TCP at `world_tcp`.
    pub fn flange_for_tcp(&self, world_tcp: &Pose) -> Pose {
        self.world_to_base().inverse() * *world_tcp * self.flange_to_tcp().inverse()
    }

    /// The TCP (world) of a joint configuration.
    pub fn tcp_of(&self, q: &Joints) -> Pose {
        self.world_to_base() * self.ur().fk(q) * self.flange_to_tcp()
    }

    /// The design frame in the world: design coordinates (m) to world.
    pub fn design_frame(&self) -> Pose {
        Pose::new(
            rot_z(self.build_area.yaw_deg.to_radians()),
            v3(self.build_area.origin_mm),
        )
    }

    /// The bracket frame in the world.
    pub fn bracket_frame(&self) -> Pose {
        Pose::new(
            rot_z(self.bracket.yaw_deg.to_radians()),
            v3(self.bracket.corner_mm),
        )
    }

    /// Inner bounds of the tray in world x/y (m), shrunk by `margin_m`: (min, max).
    pub fn tray_bounds(&self, margin_m: f64) -> ([f64; 2], [f64; 2]) {
        let c = self.tray.center_mm.map(|v| v / MM_PER_M);
        let h = self.tray.inner_size_mm.map(|v| v / MM_PER_M / 2.0);
        (
            [c[0] - h[0] + margin_m, c[1] - h[1] + margin_m],
            [c[0] + h[0] - margin_m, c[1] + h[1] - margin_m],
        )
    }

    /// Whether a world point (m) lies inside the tray's inner outline (x/y).
    pub fn in_tray(&self, p: DVec3, margin_m: f64) -> bool {
        let (lo, hi) = self.tray_bounds(margin_m);
        p.x >= lo[0] && p.x <= hi[0] && p.y >= lo[1] && p.y <= hi[1]
    }

    pub fn tray_floor_z(&self) -> f64 {
        self.tray.floor_z_mm / MM_PER_M
    }

    /// The tray as perception sees it (its inner outline and floor, mm).
    pub fn perception_tray(&self) -> blox_perception::Tray {
        let t = &self.tray;
        blox_perception::Tray::rectangle(
            t.center_mm[0],
            t.center_mm[1],
            t.inner_size_mm[0],
            t.inner_size_mm[1],
            t.floor_z_mm,
        )
    }

    /// The capture pose's TCP (world).
    pub fn capture_tcp(&self) -> Pose {
        Pose::new(
            crate::math::tool_down(self.camera.capture_yaw_deg.to_radians()),
            v3(self.camera.capture_tcp_mm),
        )
    }

    /// The camera's optical frame in the world at the capture pose.
    pub fn capture_camera(&self) -> Pose {
        let flange = self.capture_tcp() * self.flange_to_tcp().inverse();
        flange * self.camera.flange_to_camera.to_pose()
    }

    /// Joint speed (rad/s) and acceleration (rad/s^2).
    pub fn joint_motion(&self) -> (f64, f64) {
        (
            self.motion.joint_speed_deg_s.to_radians(),
            self.motion.joint_accel_deg_s2.to_radians(),
        )
    }
    /// Linear speed (m/s) and acceleration (m/s^2).
    pub fn linear_motion(&self) -> (f64, f64) {
        (
            self.motion.linear_speed_mm_s / MM_PER_M,
            self.motion.linear_accel_mm_s2 / MM_PER_M,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::tool_down;

    #[test]
    fn the_shipped_workcell_is_valid_and_round_trips() {
        let w = Workcell::default();
        assert!(w.validate().is_empty());
        let again = Workcell::from_json_str(&w.to_json_pretty(), "again").unwrap();
        assert_eq!(w, again);
    }

    #[test]
    fn home_points_the_tool_down_above_the_table() {
        let w = Workcell::default();
        let t = w.tcp_of(&w.home());
        assert!(t.z_axis().z < -0.999, "home tool axis {:?}", t.z_axis());
        assert!(t.pos.z > 0.2);
    }

    #[test]
    fn flange_for_tcp_inverts_tcp_of() {
        let w = Workcell::default();
        let tcp = Pose::new(tool_down(0.4), DVec3::new(0.4, -0.2, 0.1));
        let flange = w.flange_for_tcp(&tcp);
        let q = w.ur().ik_nearest(&flange, &w.home()).unwrap();
        let (dp, dr) = w.tcp_of(&q).error_to(&tcp);
        assert!(dp < 1e-9 && dr < 1e-9);
    }

    #[test]
    fn bad_numbers_are_named() {
        let mut w = Workcell::default();
        w.tool.cup_radius_mm = -1.0;
        w.robot.model = "UR10".into();
        let text = w.to_json_pretty();
        let e = Workcell::from_json_str(&text, "w.json").unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("tool.cup_radius_mm") && s.contains("robot.model"),
            "{s}"
        );
        let e = Workcell::from_json_str("{\"name\": 1}", "w.json").unwrap_err();
        assert!(e.to_string().contains("line 1"), "{e}");
    }
}
