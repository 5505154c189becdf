//! Where a run on the robot got to, and how to continue it.
//!
//! [`Progress`] follows a run from its RTDE packages: which steps are complete
//! (a step is complete once a later step is announced or its program reports done),
//! which blocks were placed in the structure (a place step completed, or its
//! release seen on the vacuum output), and which block the cup held when the run
//! ended. [`StateReport`] is that, written to disk as JSON (format
//! [`STATE_FORMAT`], see docs/robot.md), with a hash of the plan so a report is
//! never resumed against another plan. [`resumed_plan`] turns the plan and a report
//! into a new plan for the rest: the steps not done, after a safe approach from
//! where the robot is (straight up, then a joint move to where the last complete
//! step ended), checked like any plan.

use crate::driver::RunReport;
use crate::rtde::RobotState;
use blox_core::{InputError, Problem};
use blox_robot::check::{CheckError, check_plan};
use blox_robot::kinematics::{Joints, from_deg, joint_distance, to_deg};
use blox_robot::plan::{Op, Plan, Step, StepKind};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

pub const STATE_FORMAT: &str = "bloxnet-robot-state/1";

/// Joints closer than this (largest joint) to where a step ended count as there.
const AT_WAYPOINT_RAD: f64 = 0.2_f64 * std::f64::consts::PI / 180.0;

/// A block put into the structure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placed {
    /// The plan's block index.
    pub block: usize,
    pub design_index: Option<usize>,
    pub design_name: Option<String>,
    /// The place step.
    pub step: usize,
}

/// Follows the steps of one plan from the robot's state.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    /// Steps up to this one are complete (0: none).
    pub completed: usize,
    pub placed: Vec<Placed>,
    /// The block between its grip and its release.
    pub holding: Option<usize>,
    /// The step running now and the vacuum output's states seen in it.
    current: Option<usize>,
    vacuum_seen: Vec<bool>,
    /// The release of `current` was seen (its block rests where the plan puts it).
    released_in_current: bool,
    vacuum_output: u8,
}

impl Progress {
    /// Before step `first` of `plan` (steps before it done, as a resume starts).
    pub fn new(plan: &Plan, first: usize) -> Progress {
        let mut p = Progress {
            completed: first.saturating_sub(1),
            vacuum_output: plan.workcell.suction.vacuum_output,
            ..Progress::default()
        };
        // What the cup holds after the steps already done.
        for s in plan.steps.iter().filter(|s| s.n < first) {
            for op in &s.ops {
                match op {
                    Op::Grip { block } => p.holding = Some(*block),
                    Op::Release { .. } => p.holding = None,
                    _ => {}
                }
            }
        }
        p
    }

    /// Takes one robot state while a program of `plan` runs.
    pub fn update(&mut self, plan: &Plan, st: &RobotState) {
        if st.step < 1 {
            return;
        }
        let n = st.step as usize;
        if self.current.is_some_and(|c| n > c) || self.current.is_none() && n > self.completed {
            self.complete_through(plan, n - 1);
            self.current = Some(n);
            self.vacuum_seen.clear();
            self.released_in_current = false;
        }
        if self.current != Some(n) {
            return;
        }
        let on = (st.digital_outputs >> self.vacuum_output) & 1 == 1;
        if self.vacuum_seen.last() != Some(&on) {
            self.vacuum_seen.push(on);
        }
        let Some(step) = plan.steps.iter().find(|s| s.n == n) else {
            return;
        };
        let went = |a: bool| self.vacuum_seen.windows(2).any(|w| w[0] == a && w[1] != a);
        let (gripped, released) = (went(false), went(true));
        for op in &step.ops {
            match op {
                Op::Grip { block } if gripped && !released => self.holding = Some(*block),
                Op::Release { block, .. } if released && !self.released_in_current => {
                    self.released_in_current = true;
                    self.holding = None;
                    self.place(step, *block, plan);
                }
                _ => {}
            }
        }
    }

    /// Every step up to `n` ran to its end (a later one began, or the program is done).
    pub fn complete_through(&mut self, plan: &Plan, n: usize) {
        let done = self.completed;
        for s in plan.steps.iter().filter(|s| s.n > done && s.n <= n) {
            for op in &s.ops {
                match op {
                    Op::Grip { block } => self.holding = Some(*block),
                    Op::Release { block, .. } => {
                        self.holding = None;
                        self.place(s, *block, plan);
                    }
                    _ => {}
                }
            }
        }
        self.completed = self.completed.max(n);
        if self.current.is_some_and(|c| c <= n) {
            self.current = None;
            self.released_in_current = false;
        }
    }

    fn place(&mut self, step: &Step, block: usize, plan: &Plan) {
        if step.kind != StepKind::Place || self.placed.iter().any(|p| p.block == block) {
            return;
        }
        let b = plan.blocks.get(block);
        self.placed.push(Placed {
            block,
            design_index: b.and_then(|b| b.design_index),
            design_name: b.and_then(|b| b.design_name.clone()),
            step: step.n,
        });
    }

    /// The step a resume begins at (`None`: nothing is left). A held block is
    /// taken from the cup and put back where its grip step found it, so that step
    /// runs again; a step whose release was seen is over but for its retreat,
    /// which the resume's approach (straight up) replaces.
    pub fn resume_step(&self, plan: &Plan) -> Option<usize> {
        let last = plan.steps.last().map_or(0, |s| s.n);
        let reached = self.current.unwrap_or(0).max(self.completed);
        let next = match self.holding {
            Some(b) => plan
                .steps
                .iter()
                .filter(|s| s.n <= reached)
                .rfind(|s| {
                    s.ops
                        .iter()
                        .any(|o| matches!(o, Op::Grip { block } if *block == b))
                })
                .map_or(self.completed + 1, |s| s.n),
            None if self.released_in_current => self.current.unwrap_or(self.completed) + 1,
            None => self.completed + 1,
        };
        (next <= last).then_some(next)
    }
}

/// The state report of a run on the robot (`state.json` in the run folder).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateReport {
    /// [`STATE_FORMAT`].
    pub format: String,
    /// SHA-256 of the plan's JSON ([`plan_hash`]): a resume needs the same plan.
    pub plan_hash: String,
    pub design_name: Option<String>,
    pub steps_total: usize,
    /// How the last run ended (the driver's outcome tag, e.g. `protective_stop`).
    pub outcome: String,
    /// The outcome for a person.
    pub message: String,
    /// Every step of the plan is done.
    pub complete: bool,
    /// Steps up to this one are complete (0: none).
    pub completed_step: usize,
    /// The last step the robot announced.
    pub last_step: Option<usize>,
    /// Blocks in the structure, in the order placed (over every run of this plan).
    pub placed: Vec<Placed>,
    pub last_placed: Option<Placed>,
    /// The block on the cup when the run ended (between its grip and its release).
    pub holding: Option<usize>,
    /// Where `--resume` continues; `None` when complete.
    pub resume_step: Option<usize>,
    /// The driver saw the robot until it stopped. False after a lost or stalled
    /// RTDE stream: the robot ran on unseen (`unseen_ms`) and may have done more
    /// than the report says; a person checks the cell, corrects `placed` and
    /// `resume_step` if needed and sets this to true before resuming.
    pub certain: bool,
    /// How long the robot ran unseen before the stop (ms).
    pub unseen_ms: Option<u64>,
    /// The robot's last state from RTDE.
    pub robot: Option<RobotState>,
    /// Runs of this plan so far (1, then one more per resume).
    pub runs: usize,
}

/// The hex SHA-256 of the plan's JSON: equal plans, equal hashes.
pub fn plan_hash(plan: &Plan) -> String {
    let json = serde_json::to_string(plan).expect("a plan serialises");
    Sha256::digest(json.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl StateReport {
    /// Reads a state report; errors name the file and the field.
    pub fn from_file(path: &Path) -> Result<StateReport, InputError> {
        let source = path.display().to_string();
        let text = blox_core::json::read_text(path)?;
        StateReport::from_json_str(&text, &source)
    }

    pub fn from_json_str(text: &str, source: &str) -> Result<StateReport, InputError> {
        let r: StateReport = serde_json::from_str(text)
            .map_err(|e| InputError::single(source, blox_core::error::json_syntax_problem(&e)))?;
        let bad = |field: &str, m: String| InputError::single(source, Problem::new(m).field(field));
        if r.format != STATE_FORMAT {
            return Err(InputError::single(
                source,
                Problem::new(format!("unknown state report format {:?}", r.format))
                    .field("format")
                    .allowed(format!("{STATE_FORMAT:?}")),
            ));
        }
        if r.completed_step > r.steps_total {
            return Err(bad(
                "completed_step",
                format!(
                    "step {} is past the plan's {} steps",
                    r.completed_step, r.steps_total
                ),
            ));
        }
        if let Some(s) = r.resume_step
            && (s == 0 || s > r.steps_total)
        {
            return Err(bad(
                "resume_step",
                format!(
                    "step {s} is not a step of the plan's 1 to {}",
                    r.steps_total
                ),
            ));
        }
        if r.complete != r.resume_step.is_none() {
            return Err(bad(
                "resume_step",
                "must be null exactly when complete is true".into(),
            ));
        }
        for (i, p) in r.placed.iter().enumerate() {
            if r.placed[..i].iter().any(|q| q.block == p.block) {
                return Err(bad(
                    &format!("placed[{i}].block"),
                    format!("block #{} is listed as placed twice", p.block),
                ));
            }
        }
        Ok(r)
    }

    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(self).expect("a state report serialises")
    }

    /// The report of an executed run, continuing `previous` (the report it
    /// resumed from, whose placed blocks stay placed).
    pub fn from_run(run: &RunReport, previous: Option<&StateReport>) -> StateReport {
        let mut placed = previous.map(|p| p.placed.clone()).unwrap_or_default();
        for p in &run.placed {
            if !placed.iter().any(|q| q.block == p.block) {
                placed.push(p.clone());
            }
        }
        let outcome = serde_json::to_value(&run.outcome)
            .ok()
            .and_then(|v| v["outcome"].as_str().map(str::to_owned))
            .unwrap_or_default();
        let message = run.describe().lines().next().unwrap_or("").to_owned();
        StateReport {
            format: STATE_FORMAT.into(),
            plan_hash: run.plan_hash.clone(),
            design_name: run.design_name.clone(),
            steps_total: run.steps_total,
            outcome,
            message,
            complete: run.resume_step.is_none(),
            completed_step: run.completed_step,
            last_step: run.last_step,
            last_placed: placed.last().cloned(),
            placed,
            holding: run.holding,
            resume_step: run.resume_step,
            certain: run.unseen_ms.is_none(),
            unseen_ms: run.unseen_ms,
            robot: run.last_state.clone(),
            runs: previous.map_or(1, |p| p.runs + 1),
        }
    }
}

/// Why a plan cannot be resumed from a state report.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ResumeError {
    #[error(
        "the state report was written for another plan (plan hash {report}, this plan {plan}): give the design, scene, workcell and block set of that run"
    )]
    OtherPlan { report: String, plan: String },
    #[error("the state report says the build is complete: nothing is left to do")]
    NothingLeft,
    #[error(
        "the state report is uncertain: the robot ran unseen for {unseen_ms} ms before it was stopped, so it may have done more than the report says; check the cell, correct placed and resume_step in the report if needed, set certain to true, then resume"
    )]
    Uncertain { unseen_ms: u64 },
    #[error(
        "the robot held block #{block} when it stopped and its vacuum output is still on: take the block off the cup, put it back where step {step} picks it ({at}), switch the vacuum off at the pendant, then resume"
    )]
    StillHolding {
        block: usize,
        step: usize,
        at: String,
    },
    #[error(
        "the vacuum output is on although the state report says the cup held nothing: switch it off at the pendant and check the cup"
    )]
    VacuumOn,
    #[error("the resumed plan fails its checks (jog the robot clear at the pendant first): {0}")]
    Check(#[source] CheckError),
}

/// Where block `block` is before step `n` of `plan` (its start, moved by every
/// release before `n`).
fn pose_before(plan: &Plan, block: usize, n: usize) -> Option<blox_robot::math::PoseSpec> {
    let mut at = plan.blocks.get(block).map(|b| b.start);
    for s in plan.steps.iter().filter(|s| s.n < n) {
        for op in &s.ops {
            if let Op::Release { block: b, rest } = op
                && *b == block
            {
                at = Some(*rest);
            }
        }
    }
    at
}

/// The plan for the rest of a run: the steps from the report's resume step on
/// (numbers kept), the blocks where the steps before left them (placed ones in the
/// structure), starting at the robot's joints `now` with a safe approach (straight
/// up to the height where the last complete step ended, then a joint move there),
/// checked by [`check_plan`]. `vacuum_on`: the vacuum output now.
pub fn resumed_plan(
    plan: &Plan,
    state: &StateReport,
    now: &Joints,
    vacuum_on: bool,
) -> Result<Plan, ResumeError> {
    let hash = plan_hash(plan);
    if hash != state.plan_hash {
        return Err(ResumeError::OtherPlan {
            report: state.plan_hash.clone(),
            plan: hash,
        });
    }
    let Some(first) = state.resume_step else {
        return Err(ResumeError::NothingLeft);
    };
    if !state.certain {
        return Err(ResumeError::Uncertain {
            unseen_ms: state.unseen_ms.unwrap_or(0),
        });
    }
    match state.holding {
        Some(block) if vacuum_on => {
            let at = pose_before(plan, block, first).map_or("its start".into(), |p| {
                let [x, y, z] = p.position_mm;
                format!("({x:.1}, {y:.1}, {z:.1}) mm")
            });
            return Err(ResumeError::StillHolding {
                block,
                step: first,
                at,
            });
        }
        None if vacuum_on => return Err(ResumeError::VacuumOn),
        _ => {}
    }
    let mut out = plan.clone();
    for b in 0..out.blocks.len() {
        if let Some(p) = pose_before(plan, b, first) {
            out.blocks[b].start = p;
        }
    }
    let end = plan
        .steps
        .iter()
        .filter(|s| s.n < first)
        .flat_map(|s| &s.ops)
        .filter_map(|o| o.joints())
        .next_back()
        .unwrap_or_else(|| from_deg(&plan.start_joints_deg));
    out.steps.retain(|s| s.n >= first);
    out.start_joints_deg = to_deg(now);
    let w = &plan.workcell;
    let mut approach = Vec::new();
    if joint_distance(now, &end).0 > AT_WAYPOINT_RAD {
        let (here, there) = (w.tcp_of(now), w.tcp_of(&end));
        if there.pos.z > here.pos.z + 1e-4 {
            let mut up = here;
            up.pos.z = there.pos.z;
            // Straight up keeps the tool clear of what it stopped beside; the check
            // below refuses if it is not.
            if let Ok(q) = w.ur().ik_nearest(&w.flange_for_tcp(&up), now) {
                approach.push(Op::MoveL {
                    label: "resume: straight up from where the robot stopped".into(),
                    tcp: up.to_spec(),
                    joints_deg: to_deg(&q),
                });
            }
        }
        approach.push(Op::MoveJ {
            label: format!("resume: to where step {} ended", first - 1),
            joints_deg: to_deg(&end),
            tcp: there.to_spec(),
        });
    }
    if let Some(s) = out.steps.first_mut() {
        s.ops.splice(0..0, approach);
    }
    out.notes.push(format!(
        "resumed at step {first} of {} from a state report ({} block(s) already placed)",
        state.steps_total,
        state.placed.len()
    ));
    check_plan(&out).map_err(ResumeError::Check)?;
    Ok(out)
}
