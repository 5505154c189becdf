//! The plan: what the robot does, step by step, as plain data (JSON, mm and deg).
//!
//! A plan lists the physical blocks (every block on the tray, used or not, since
//! unused ones are obstacles), then numbered [`Step`]s, each a short human sentence
//! and the [`Op`]s that carry it out: joint moves, straight moves, force-guarded
//! descents, vacuum on/off, and image captures. Poses are TCP poses in the world.
//! Steps after a capture are provisional: they use the poses the planner predicts,
//! and an executor with a camera re-plans them from the new detections.

use crate::kinematics::{Joints, from_deg};
use crate::math::{MM_PER_M, Pose, PoseSpec};
use crate::workcell::Workcell;
use blox_core::Shape;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const PLAN_FORMAT: &str = "bloxnet-plan/1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub format: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_name: Option<String>,
    /// The workcell the plan was made for (speeds, TCP, outputs come from here).
    pub workcell: Workcell,
    /// Joints the plan starts from (deg).
    pub start_joints_deg: [f64; 6],
    pub blocks: Vec<PlanBlock>,
    pub steps: Vec<Step>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// A physical block: where it starts, and (if used) the design block it becomes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanBlock {
    pub index: usize,
    /// Perception's label of the block.
    pub scene_id: u32,
    #[serde(rename = "type")]
    pub type_name: String,
    pub shape: Shape,
    /// Extents along the type's own x, y, z (mm; a cylinder's axis is z).
    pub extents_mm: [f64; 3],
    /// The type frame's pose at the start (centre, mm; rotation, rpy deg).
    pub start: PoseSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_index: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_name: Option<String>,
    /// Where it ends up in the structure (world).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<PoseSpec>,
    /// Bracket steps it needs before assembly.
    pub reorient_steps: usize,
}

impl PlanBlock {
    pub fn extents(&self) -> DVec3 {
        DVec3::from_array(self.extents_mm) / MM_PER_M
    }
    pub fn is_cylinder(&self) -> bool {
        self.shape == Shape::Cylinder
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    Home,
    Pick,
    Place,
    BracketPlace,
    BracketRegrasp,
    TrayPlace,
    Perceive,
    Reset,
}

impl StepKind {
    pub fn as_str(self) -> &'static str {
        match self {
            StepKind::Home => "home",
            StepKind::Pick => "pick",
            StepKind::Place => "place",
            StepKind::BracketPlace => "bracket place",
            StepKind::BracketRegrasp => "bracket regrasp",
            StepKind::TrayPlace => "tray place",
            StepKind::Perceive => "perceive",
            StepKind::Reset => "reset",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// 1-based step number.
    pub n: usize,
    pub kind: StepKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub block: Option<usize>,
    /// What the step does, for a person.
    pub text: String,
    /// After a capture: re-planned from the new detections when executed.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub provisional: bool,
    pub ops: Vec<Op>,
}

/// One robot operation. Poses are TCP poses in the world; joints are the
/// configuration the planner chose (nearest IK solution along the way).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Op {
    /// Joint-interpolated move.
    MoveJ {
        label: String,
        joints_deg: [f64; 6],
        tcp: PoseSpec,
    },
    /// Straight-line TCP move.
    MoveL {
        label: String,
        tcp: PoseSpec,
        joints_deg: [f64; 6],
    },
    /// Move along `direction` (world, unit) from the current pose until the TCP
    /// force exceeds the threshold; `contact` is where contact is expected and the
    /// move gives up `max_travel_mm` from the start.
    Guarded {
        label: String,
        direction: [f64; 3],
        contact: PoseSpec,
        max_travel_mm: f64,
        joints_deg: [f64; 6],
        /// The block the cup is expected to touch (a pick), if any.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        touches: Option<usize>,
    },
    /// Vacuum on: the block under the cup is held from here on.
    Grip {
        block: usize,
    },
    /// Vacuum off: the block is let go and expected to rest at `rest`.
    Release {
        block: usize,
        rest: PoseSpec,
    },
    /// Take a top-down image at the current pose.
    Capture {
        label: String,
    },
    /// Tip the tilt plate (the reset): the blocks on it slide into the tray.
    TiltPlate,
    Wait {
        seconds: f64,
    },
}

impl Op {
    pub fn label(&self) -> String {
        match self {
            Op::MoveJ { label, .. }
            | Op::MoveL { label, .. }
            | Op::Guarded { label, .. }
            | Op::Capture { label } => label.clone(),
            Op::Grip { block } => format!("vacuum on (block #{block})"),
            Op::Release { block, .. } => format!("vacuum off (block #{block})"),
            Op::TiltPlate => "tilt plate".into(),
            Op::Wait { seconds } => format!("wait {seconds} s"),
        }
    }
    /// The TCP pose (world) this op ends at, for moves.
    pub fn tcp(&self) -> Option<Pose> {
        match self {
            Op::MoveJ { tcp, .. } | Op::MoveL { tcp, .. } => Some(tcp.to_pose()),
            Op::Guarded { contact, .. } => Some(contact.to_pose()),
            _ => None,
        }
    }
    pub fn joints(&self) -> Option<Joints> {
        match self {
            Op::MoveJ { joints_deg, .. }
            | Op::MoveL { joints_deg, .. }
            | Op::Guarded { joints_deg, .. } => Some(from_deg(joints_deg)),
            _ => None,
        }
    }
}

impl Plan {
    pub fn from_file(path: &Path) -> Result<Plan, blox_core::InputError> {
        let source = path.display().to_string();
        let text = blox_core::json::read_text(path)?;
        Plan::from_json_str(&text, &source)
    }

    pub fn from_json_str(text: &str, source: &str) -> Result<Plan, blox_core::InputError> {
        let plan: Plan = serde_json::from_str(text).map_err(|e| {
            blox_core::InputError::single(source, blox_core::error::json_syntax_problem(&e))
        })?;
        if plan.format != PLAN_FORMAT {
            return Err(blox_core::InputError::single(
                source,
                blox_core::Problem::new(format!("unknown plan format {:?}", plan.format))
                    .field("format")
                    .allowed(format!("{PLAN_FORMAT:?}")),
            ));
        }
        let problems = plan.workcell.validate();
        if !problems.is_empty() {
            return Err(blox_core::InputError::new(
                format!("{source} (workcell)"),
                problems,
            ));
        }
        Ok(plan)
    }

    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(self).expect("plan serialises")
    }

    /// Numbered, human-readable steps.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        for step in &self.steps {
            let mark = if step.provisional {
                " (provisional)"
            } else {
                ""
            };
            s.push_str(&format!("{:>3}. {}{mark}\n", step.n, step.text));
        }
        s
    }

    /// Number of steps of each kind.
    pub fn count(&self, kind: StepKind) -> usize {
        self.steps.iter().filter(|s| s.kind == kind).count()
    }

    /// The plan split at captures: each part runs as one robot program.
    pub fn segments(&self) -> Vec<&[Step]> {
        let mut out = Vec::new();
        let mut start = 0;
        for (i, s) in self.steps.iter().enumerate() {
            if s.kind == StepKind::Perceive {
                out.push(&self.steps[start..=i]);
                start = i + 1;
            }
        }
        if start < self.steps.len() {
            out.push(&self.steps[start..]);
        }
        out
    }
}
