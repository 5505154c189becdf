//! blox-twin: the digital twin of the workcell. Plans executed in a physics world with the tilt-plate reset,
//! perception of synthetic frames, and the paper's trial metrics (Table II: % of
//! blocks adjusted during reset, % correct blocks placed, % of assemblies
//! completed; Table III: % correct placed, % correct in the end state, % full
//! completion, with and without perturbation redesign).
//!
//! - [`world`]: the rapier world (tray, tilt plate, bracket, blocks, a kinematic
//!   tool with a suction joint).
//! - [`vision`]: renders the tray from the capture pose and runs perception.
//! - [`trial`]: one trial (reset, interventions, plan, execute, judge).
//! - [`evaluate`]: the pipeline redesign -> drop -> match -> trials that
//!   `bloxnet assemble --sim` and `bloxnet eval constructability` share.
//!
//! Trials are independent (trial k: the intact design dumped by the reset with
//! seed stream k) and run in parallel; the same seed gives the same report.

pub mod evaluate;
pub mod trial;
pub mod vision;
pub mod world;

pub use evaluate::{
    Evaluation, PrepareError, Prepared, RedesignNote, evaluate_design, prepare_design,
};

use blox_core::{Assignment, BlockSet, Design};
use blox_perception::PerceptionParams;
use blox_perception::synth::NoiseModel;
use blox_robot::workcell::Workcell;
use blox_sim::PhysicsParams;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Knobs of the twin; defaults are the ones the reported numbers use.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TwinParams {
    /// Where the cup lands relative to the planned grasp: sigma across the tool
    /// axis (mm) and about it (deg).
    pub grasp_sigma_mm: f64,
    pub grasp_yaw_sigma_deg: f64,
    /// Where the tool puts a block down relative to the planned pose.
    pub place_sigma_mm: f64,
    pub place_yaw_sigma_deg: f64,
    /// The camera's noise and the perception pipeline's parameters.
    pub noise: NoiseModel,
    pub perception: PerceptionParams,
    /// Table III mode: blocks start apart in the tray in their final stable pose
    /// (no reset, no re-orientation).
    pub singulated: bool,
    /// The held block "feels" contact above this force (N). Lower than the real
    /// cell's threshold: the twin's suction joint is rigid where the real cup is
    /// compliant and would press the structure down.
    pub contact_force_n: f64,
    pub carry_speed_m_s: f64,
    pub descent_speed_m_s: f64,
    /// Physics steps (240 Hz) to settle after a release, and at the end.
    pub settle_steps: u32,
    pub final_settle_steps: u32,
    /// Rounds of "perceive, put back what is wrong" after a reset.
    pub max_rounds: u32,
    /// A detection matches a block within this (mm, horizontally).
    pub match_tolerance_mm: f64,
    /// The reset: tipping time (jittered by +-20% per trial) and hold (s).
    pub tilt_time_s: f64,
    pub tilt_hold_s: f64,
    /// The structure dumped by a reset stands as the previous trial built it: each
    /// block off its design pose by this sigma (mm, deg), so resets differ.
    pub built_sigma_mm: f64,
    pub built_sigma_deg: f64,
    /// A held block pulled this far (mm) from where the cup holds it loses the
    /// vacuum and drops.
    pub breakaway_mm: f64,
    /// How far (mm) the cup's rim may lie below the centre of the contact and still
    /// seal (the bellows' travel).
    pub seal_compliance_mm: f64,
    /// Check every plan before running it (reachability, singularities, clearance
    /// of the tool and the arm). Off only to see what the checks prevent.
    pub check_plans: bool,
    /// Skip the solver for steps in which nothing can happen (the robot in free air
    /// over blocks at rest; `world::TwinWorld::advance`). Off only to compare.
    pub skip_idle_steps: bool,
}

impl TwinParams {
    pub const DEFAULT_PLACE_SIGMA_MM: f64 = 1.5;
    pub const DEFAULT_YAW_SIGMA_DEG: f64 = 1.5;
}

impl Default for TwinParams {
    fn default() -> Self {
        TwinParams {
            grasp_sigma_mm: 1.0,
            grasp_yaw_sigma_deg: 1.0,
            place_sigma_mm: TwinParams::DEFAULT_PLACE_SIGMA_MM,
            place_yaw_sigma_deg: TwinParams::DEFAULT_YAW_SIGMA_DEG,
            noise: NoiseModel::default(),
            perception: PerceptionParams::default(),
            singulated: false,
            contact_force_n: 1.0,
            carry_speed_m_s: 0.4,
            descent_speed_m_s: 0.05,
            settle_steps: 240,
            final_settle_steps: 480,
            max_rounds: 3,
            match_tolerance_mm: 15.0,
            tilt_time_s: 1.0,
            tilt_hold_s: 2.0,
            built_sigma_mm: 1.0,
            built_sigma_deg: 1.0,
            breakaway_mm: 8.0,
            seal_compliance_mm: 4.0,
            check_plans: true,
            skip_idle_steps: true,
        }
    }
}

/// A block a person moved.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Intervention {
    /// Design index of the physical block (blocks are spawned in design order).
    pub block: usize,
    pub name: String,
    pub reason: String,
    /// "reset" or "re-orientation".
    pub when: String,
}

/// Why a trial did not complete, as counted in [`SimReport::failure_reasons`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// A robot part pushed a block of the structure (or the one it was placing
    /// next to) out of place.
    ToolHitStructure,
    /// Blocks placed correctly ended out of place, the robot never touching them.
    StructureFell,
    /// A block was put down out of place (beyond 10 mm / 0.1 rad).
    BlockMisplaced,
    /// A block was never put down (knocked off the cup on the way, say).
    BlockNotPlaced,
    /// Perception did not find a block the design needs (after the reset or a
    /// re-orientation).
    BlockNotFound,
    /// No plan passed the checks.
    PlanRefused,
    /// A placement's guarded descent met nothing (the structure had moved).
    NoContactOnPlace,
    /// A pick's descent met nothing where the block was expected.
    PickMissed,
    /// The bracket could not bring a block to its pose.
    ReorientationFailed,
    /// No free spot in the tray for a block a person puts back.
    NoRoomInTray,
}

impl FailureReason {
    pub fn as_str(self) -> &'static str {
        match self {
            FailureReason::ToolHitStructure => "tool_hit_structure",
            FailureReason::StructureFell => "structure_fell",
            FailureReason::BlockMisplaced => "block_misplaced",
            FailureReason::BlockNotPlaced => "block_not_placed",
            FailureReason::BlockNotFound => "block_not_found",
            FailureReason::PlanRefused => "plan_refused",
            FailureReason::NoContactOnPlace => "no_contact_on_place",
            FailureReason::PickMissed => "pick_missed",
            FailureReason::ReorientationFailed => "reorientation_failed",
            FailureReason::NoRoomInTray => "no_room_in_tray",
        }
    }
}

/// A robot part touched a block (one record per part, block and activity).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobotContact {
    /// As the planner's checks name it: "the suction cup", "the gripper body",
    /// "the camera housing", "wrist 1".. "wrist 3", "the forearm".
    pub part: String,
    /// Design index and name of the block touched.
    pub block: usize,
    pub name: String,
    /// The block was part of the structure when touched.
    pub in_structure: bool,
    /// What the robot was doing: "placing \"head\"", "picking \"neck\"" ...
    pub during: String,
    /// Largest contact force (N) and how long the contact lasted (s).
    pub max_force_n: f64,
    pub seconds: f64,
    /// How far (mm) the block moved from where it was when first touched, until
    /// the robot's activity ended.
    pub pushed_mm: f64,
}

/// One design block in one trial.
#[derive(Clone, Debug, PartialEq, Serialize, Default)]
pub struct BlockOutcome {
    pub index: usize,
    pub name: String,
    /// A block was put down for it.
    pub placed: bool,
    pub placed_correct: bool,
    pub placed_error_mm: f64,
    pub placed_error_rad: f64,
    pub end_correct: bool,
    pub end_error_mm: f64,
    pub end_error_rad: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Default)]
pub struct TrialReport {
    pub trial: u32,
    /// Distinct blocks a person moved (the paper's reset interventions).
    pub reset_adjusted: usize,
    pub interventions: Vec<Intervention>,
    /// Bracket cycles executed, and regrasps in the bracket that failed.
    pub reorientations: usize,
    pub regrasp_failures: usize,
    /// Picks where the vacuum did not seal, and held blocks knocked off the cup.
    pub grasp_failures: usize,
    pub knocked_off: usize,
    pub perception_frames: usize,
    /// Plans made (1, or more after re-orientation).
    pub plans: usize,
    pub placed_correct: usize,
    pub end_correct: usize,
    pub completed: bool,
    /// Why the trial did not complete, for a person (`tool hit "neck" while placing
    /// "head"`), and as a category.
    pub failure: Option<String>,
    pub failure_reason: Option<FailureReason>,
    /// Every touch of a robot part on a block.
    pub robot_contacts: Vec<RobotContact>,
    pub notes: Vec<String>,
    pub blocks: Vec<BlockOutcome>,
    pub sim_seconds: f64,
    /// Physics steps of the trial, and how many of them were skipped (the robot in
    /// free air over blocks at rest; `world::TwinWorld::advance`).
    pub steps: u64,
    pub steps_skipped: u64,
    pub wall_seconds: f64,
}

/// Trials of one design: the paper's Table II / III numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimReport {
    pub design: Option<String>,
    pub blocks: usize,
    pub trials: u32,
    pub seed: u64,
    /// % of blocks (over all trials) a person moved during the reset.
    pub reset_adjusted_pct: f64,
    pub placed_correct_pct: f64,
    pub end_state_pct: f64,
    pub completion_pct: f64,
    /// Trials that did not complete, by reason (see [`FailureReason`]).
    pub failure_reasons: BTreeMap<FailureReason, u32>,
    /// Trials in which a robot part touched a block of the structure.
    pub trials_with_structure_contact: u32,
    pub params: TwinParams,
    pub per_trial: Vec<TrialReport>,
}

/// Runs `trials` trials of `design` (dropped; `assignments` from `match_inventory`).
pub fn run_trials(
    design: &Design,
    assignments: &[Assignment],
    set: &BlockSet,
    w: &Workcell,
    params: &TwinParams,
    trials: u32,
    seed: u64,
) -> SimReport {
    // Another build order for when the design's own makes the tool hit the
    // structure (checked to stand once, used by any trial that needs it).
    let fallback =
        blox_robot::planner::standing_low_first_order(design, &PhysicsParams::for_blockset(set));
    let per_trial: Vec<TrialReport> = (0..trials)
        .into_par_iter()
        .map(|k| {
            trial::run_trial(
                design,
                assignments,
                set,
                w,
                params,
                seed,
                k,
                fallback.as_deref(),
            )
        })
        .collect();
    let n = design.blocks.len();
    let all = (trials as usize * n).max(1) as f64;
    let pct = |x: usize, of: f64| 100.0 * x as f64 / of;
    SimReport {
        design: design.name.clone(),
        blocks: n,
        trials,
        seed,
        reset_adjusted_pct: pct(per_trial.iter().map(|t| t.reset_adjusted).sum(), all),
        placed_correct_pct: pct(per_trial.iter().map(|t| t.placed_correct).sum(), all),
        end_state_pct: pct(per_trial.iter().map(|t| t.end_correct).sum(), all),
        completion_pct: pct(
            per_trial.iter().filter(|t| t.completed).count(),
            trials.max(1) as f64,
        ),
        failure_reasons: per_trial.iter().filter_map(|t| t.failure_reason).fold(
            BTreeMap::new(),
            |mut m, r| {
                *m.entry(r).or_insert(0) += 1;
                m
            },
        ),
        trials_with_structure_contact: per_trial
            .iter()
            .filter(|t| t.robot_contacts.iter().any(|c| c.in_structure))
            .count() as u32,
        params: params.clone(),
        per_trial,
    }
}
