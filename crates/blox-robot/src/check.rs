//! Checks a plan before anything moves: every waypoint reachable within the joint
//! limits and away from singularities, straight moves free of configuration flips,
//! and the tool, the wrist and the held block clear of the table, the tray, the
//! bracket and every block (built or still in the tray), sampled along each move.
//! The first failure is an error naming the step, the waypoint and what is hit.
//!
//! Rules: robot and tool parts keep `safety.min_clearance_mm` from everything
//! (the cup may touch the block it descends onto); the held block may touch what
//! it is placed on or against (`safety.contact_tolerance_mm` of penetration). Not
//! modelled: the upper arm and shoulder (they stay high over this cell), the lever
//! of the tilt plate.

use crate::collision::{
    PART_CUP, Solid, SolidRole, block_solid, fixtures, robot_parts, signed_distance,
};
use crate::kinematics::{Joints, Ur, from_deg};
use crate::math::{MM_PER_M, Pose};
use crate::plan::{Op, Plan, StepKind};
use crate::workcell::Workcell;
use glam::DVec3;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckKind {
    Unreachable,
    JointLimit,
    Singularity,
    Collision,
    ConfigurationFlip,
    Inconsistent,
}

/// The first problem found, with where it is.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[error("step {step} ({}), waypoint \"{waypoint}\": {message}", .step_kind.as_str())]
pub struct CheckError {
    pub step: usize,
    pub step_kind: StepKind,
    pub waypoint: String,
    pub kind: CheckKind,
    pub message: String,
}

/// What the check measured on a plan that passed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckReport {
    pub steps: usize,
    pub waypoints: usize,
    pub samples: usize,
    /// Smallest distance (mm) of a robot part to an obstacle, and where.
    pub min_clearance_mm: f64,
    pub min_clearance_at: String,
    /// Largest joint change between samples of a straight move (deg).
    pub max_joint_jump_deg: f64,
    pub min_wrist_sin: f64,
    pub min_elbow_sin: f64,
    pub min_shoulder_mm: f64,
}

struct Replay<'a> {
    w: &'a Workcell,
    plan: &'a Plan,
    ur: Ur,
    fixtures: Vec<Solid>,
    q: Joints,
    poses: Vec<Pose>,
    gone: Vec<bool>,
    held: Option<(usize, Pose)>,
    /// The block just let go: the cup may still touch it during the next move.
    released: Option<usize>,
    /// Overlap (m) of pairs of blocks as perceived at the start: detections of
    /// touching blocks can overlap by a millimetre or so, and the held block may
    /// overlap that much with its old neighbour while it lifts away.
    start_overlap: Vec<Vec<f64>>,
    report: CheckReport,
}

/// Blocks of the scene may overlap this much (perception error of touching blocks)
/// before the plan is refused.
pub const SCENE_OVERLAP_TOLERANCE_MM: f64 = 3.0;

struct Where<'s> {
    step: usize,
    kind: StepKind,
    label: &'s str,
}

impl<'a> Replay<'a> {
    fn error(&self, at: &Where, kind: CheckKind, message: String) -> CheckError {
        CheckError {
            step: at.step,
            step_kind: at.kind,
            waypoint: at.label.to_owned(),
            kind,
            message,
        }
    }

    fn block_name(&self, i: usize) -> String {
        let b = &self.plan.blocks[i];
        let p = self.poses[i].pos;
        let place = if self.w.in_tray(p, -0.005) {
            "in the tray"
        } else if self.w.bracket_frame().inverse().transform_point(p).length() < 0.15 {
            "in the bracket"
        } else {
            "in the structure"
        };
        match &b.design_name {
            Some(n) => format!("block #{i} ({n:?}, {place})"),
            None => format!("block #{i} ({}, {place})", b.type_name),
        }
    }

    fn block_solid(&self, i: usize, pose: &Pose) -> Solid {
        let b = &self.plan.blocks[i];
        block_solid(
            self.block_name(i),
            i,
            b.is_cylinder(),
            b.extents(),
            pose.rot,
            pose.pos,
        )
    }

    /// Every check at one configuration.
    /// Every check at one configuration; returns the margin (m): how far any robot
    /// point may move before a clearance could be violated (capped at [`LOOKAHEAD`]).
    fn config(
        &mut self,
        q: &Joints,
        at: &Where,
        touches: Option<usize>,
    ) -> Result<f64, CheckError> {
        self.report.samples += 1;
        let s = &self.w.safety;
        let m = self.ur.margins(q);
        if m.wrist < s.min_wrist_sin {
            return Err(self.error(
                at,
                CheckKind::Singularity,
                format!(
                    "too close to the wrist singularity (|sin q5| = {:.3} < {})",
                    m.wrist, s.min_wrist_sin
                ),
            ));
        }
        if m.elbow < s.min_elbow_sin {
            return Err(self.error(at, CheckKind::Singularity, format!(
                "too close to the elbow singularity (arm stretched or folded: |sin q3| = {:.3} < {})", m.elbow, s.min_elbow_sin)));
        }
        if m.shoulder_m * MM_PER_M < s.min_shoulder_mm {
            return Err(self.error(at, CheckKind::Singularity, format!(
                "too close to the shoulder singularity (wrist {:.1} mm beyond the d4 offset from the base axis < {} mm)",
                m.shoulder_m * MM_PER_M, s.min_shoulder_mm)));
        }
        self.report.min_wrist_sin = self.report.min_wrist_sin.min(m.wrist);
        self.report.min_elbow_sin = self.report.min_elbow_sin.min(m.elbow);
        self.report.min_shoulder_mm = self.report.min_shoulder_mm.min(m.shoulder_m * MM_PER_M);
        let parts = robot_parts(self.w, &self.ur, q);
        let held = self.held.map(|(b, off)| {
            let tcp = self.w.tcp_of(q);
            (b, tcp * off)
        });
        let others: Vec<Solid> = (0..self.poses.len())
            .filter(|&i| !self.gone[i] && Some(i) != held.map(|h| h.0))
            .map(|i| self.block_solid(i, &self.poses[i]))
            .collect();
        let clearance = s.min_clearance_mm / MM_PER_M;
        let mut margin = LOOKAHEAD;
        for (pi, part) in parts.iter().enumerate() {
            for obs in self.fixtures.iter().chain(others.iter()) {
                if pi == PART_CUP && matches!(obs.role, SolidRole::Block(b) if Some(b) == touches) {
                    continue;
                }
                let Some(d) = signed_distance(part, obs, clearance + LOOKAHEAD) else {
                    continue;
                };
                margin = margin.min(d - clearance);
                if d * MM_PER_M < self.report.min_clearance_mm {
                    self.report.min_clearance_mm = d * MM_PER_M;
                    self.report.min_clearance_at = format!(
                        "step {} \"{}\": {} to {}",
                        at.step, at.label, part.name, obs.name
                    );
                }
                if d < clearance {
                    let verb = if d < 0.0 {
                        "hits"
                    } else {
                        "comes too close to"
                    };
                    return Err(self.error(
                        at,
                        CheckKind::Collision,
                        format!(
                            "{} {verb} {} (distance {:.1} mm, minimum {} mm)",
                            part.name,
                            obs.name,
                            d * MM_PER_M,
                            s.min_clearance_mm
                        ),
                    ));
                }
            }
        }
        if let Some((b, pose)) = held {
            let solid = self.block_solid(b, &pose);
            let tol = s.contact_tolerance_mm / MM_PER_M;
            for obs in self.fixtures.iter().chain(others.iter()) {
                let Some(d) = signed_distance(&solid, obs, LOOKAHEAD) else {
                    continue;
                };
                let tol = match obs.role {
                    SolidRole::Block(j) => tol + self.start_overlap[b][j],
                    _ => tol,
                };
                margin = margin.min(d + tol);
                if d < -tol {
                    return Err(self.error(at, CheckKind::Collision, format!(
                        "the held block #{b} hits {} (penetration {:.1} mm, at most {} mm allowed)",
                        obs.name, -d * MM_PER_M, s.contact_tolerance_mm)));
                }
            }
        }
        Ok(margin)
    }

    fn limits(&self, q: &Joints, at: &Where) -> Result<(), CheckError> {
        if let Some((j, v)) = self.ur.limits.violation(q) {
            return Err(self.error(
                at,
                CheckKind::JointLimit,
                format!(
                    "joint {} at {:.1} deg is outside its limits [{:.0}, {:.0}] deg",
                    j + 1,
                    v.to_degrees(),
                    self.ur.limits.lower[j].to_degrees(),
                    self.ur.limits.upper[j].to_degrees()
                ),
            ));
        }
        Ok(())
    }

    fn movej(&mut self, target: &Joints, tcp: &Pose, at: &Where) -> Result<(), CheckError> {
        self.limits(target, at)?;
        let (dp, dr) = self.w.tcp_of(target).error_to(tcp);
        if dp > 1e-5 || dr > 1e-5 {
            return Err(self.error(
                at,
                CheckKind::Inconsistent,
                format!(
                    "the joints do not reach the waypoint's pose ({:.3} mm, {:.4} deg off)",
                    dp * MM_PER_M,
                    dr.to_degrees()
                ),
            ));
        }
        let start = self.q;
        let target = *target;
        let dmax = (0..6)
            .map(|i| (target[i] - start[i]).abs())
            .fold(0.0, f64::max);
        let n = ((dmax / self.w.safety.path_step_deg.to_radians()).ceil() as usize).max(1);
        let touching = self.released;
        self.sweep(at, touching, n, "joint move", |_, t, _| {
            Ok(std::array::from_fn(|i| {
                start[i] + (target[i] - start[i]) * t
            }))
        })?;
        self.q = target;
        Ok(())
    }

    fn movel(
        &mut self,
        target: &Pose,
        planned: &Joints,
        at: &Where,
        touches: Option<usize>,
    ) -> Result<(), CheckError> {
        let start = self.w.tcp_of(&self.q);
        let (dist, ang) = start.error_to(target);
        let s = &self.w.safety;
        let n = ((dist * MM_PER_M / s.path_step_mm).ceil() as usize)
            .max((ang.to_degrees() / s.path_step_deg).ceil() as usize)
            .max(1);
        let jump_max = s.max_joint_jump_deg.to_radians();
        let target = *target;
        let biggest = std::cell::Cell::new(0.0f64);
        self.sweep(at, touches, n, "straight move", |r, t, prev| {
            let p = start.lerp(&target, t);
            let flange = r.w.flange_for_tcp(&p);
            let q = r.ur.ik_nearest(&flange, prev).map_err(|e| {
                r.error(at, CheckKind::Unreachable, format!("{:.0}% along the straight move: {e}", 100.0 * t))
            })?;
            let (jump, _) = crate::kinematics::joint_distance(&q, prev);
            biggest.set(biggest.get().max(jump));
            if jump > jump_max {
                return Err(r.error(at, CheckKind::ConfigurationFlip, format!(
                    "a joint jumps {:.1} deg at {:.0}% of the straight move (a configuration flip or a singularity on the way)",
                    jump.to_degrees(), 100.0 * t)));
            }
            Ok(q)
        })?;
        self.report.max_joint_jump_deg = self
            .report
            .max_joint_jump_deg
            .max(biggest.get().to_degrees());
        self.limits(&self.q, at)?;
        let (mx, _) = crate::kinematics::joint_distance(&self.q, planned);
        if mx > 1e-3 {
            return Err(self.error(at, CheckKind::ConfigurationFlip, format!(
                "following the straight line ends in another configuration than planned (a joint differs by {:.1} deg)", mx.to_degrees())));
        }
        Ok(())
    }

    /// Walks a motion `q(t)`, t in 0..1, by conservative advancement: a step is
    /// taken only if no robot point can move farther than the clearance margin found
    /// at its start (bounded by [`REACH_M`] times the joint changes), and never
    /// longer than 1/`n`. So no collision is missed between samples.
    fn sweep(
        &mut self,
        at: &Where,
        touches: Option<usize>,
        n: usize,
        what: &str,
        mut q_of: impl FnMut(&Self, f64, &Joints) -> Result<Joints, CheckError>,
    ) -> Result<(), CheckError> {
        let mut t = 0.0;
        let mut prev = self.q;
        let mut margin = self.config(&prev, at, touches)?.max(MIN_ADVANCE);
        let dt_max = 1.0 / n as f64;
        while t < 1.0 - 1e-12 {
            let mut dt = dt_max.min(1.0 - t);
            let q = loop {
                let q = q_of(self, t + dt, &prev)?;
                let moved: f64 = (0..6).map(|i| REACH_M[i] * (q[i] - prev[i]).abs()).sum();
                if moved <= margin || dt < 1e-6 {
                    break q;
                }
                dt /= 2.0;
            };
            t += dt;
            self.q = q;
            prev = q;
            margin = self
                .config(&q, at, touches)
                .map_err(|mut e| {
                    if t < 1.0 - 1e-12 {
                        e.message = format!("{} at {:.0}% of the {what}", e.message, 100.0 * t);
                    }
                    e
                })?
                .max(MIN_ADVANCE);
        }
        Ok(())
    }
}

/// Distances beyond this (m) are not computed exactly: the sweep then advances at
/// most this far per sample.
const LOOKAHEAD: f64 = 0.05;
/// Smallest advance (m) per sample, where parts touch by design (a cup on its block).
const MIN_ADVANCE: f64 = 0.001;
/// Farthest any robot point (tool and held block included) is from each joint's
/// axis (m): an upper bound on how far a point moves per radian of that joint.
const REACH_M: [f64; 6] = [1.0, 1.0, 0.6, 0.4, 0.35, 0.25];

/// Checks every waypoint and every move of `plan` (see the module docs).
pub fn check_plan(plan: &Plan) -> Result<CheckReport, CheckError> {
    let w = &plan.workcell;
    let mut r = Replay {
        w,
        plan,
        ur: w.ur(),
        fixtures: fixtures(w),
        q: from_deg(&plan.start_joints_deg),
        poses: plan.blocks.iter().map(|b| b.start.to_pose()).collect(),
        gone: vec![false; plan.blocks.len()],
        held: None,
        released: None,
        start_overlap: vec![vec![0.0; plan.blocks.len()]; plan.blocks.len()],
        report: CheckReport {
            steps: plan.steps.len(),
            waypoints: 0,
            samples: 0,
            min_clearance_mm: f64::INFINITY,
            min_clearance_at: String::new(),
            max_joint_jump_deg: 0.0,
            min_wrist_sin: f64::INFINITY,
            min_elbow_sin: f64::INFINITY,
            min_shoulder_mm: f64::INFINITY,
        },
    };
    // The blocks must start apart from each other and from the fixtures.
    let start_at = Where {
        step: 0,
        kind: StepKind::Home,
        label: "start",
    };
    let tol = w.safety.contact_tolerance_mm / MM_PER_M;
    for i in 0..r.poses.len() {
        let a = r.block_solid(i, &r.poses[i]);
        for j in 0..i {
            let b = r.block_solid(j, &r.poses[j]);
            if let Some(d) = signed_distance(&a, &b, 1e-3)
                && d < -tol
            {
                if -d * MM_PER_M > SCENE_OVERLAP_TOLERANCE_MM {
                    return Err(r.error(&start_at, CheckKind::Inconsistent, format!(
                        "the scene has {} and {} overlapping by {:.1} mm (more than the {} mm perception error allowed)",
                        a.name, b.name, -d * MM_PER_M, SCENE_OVERLAP_TOLERANCE_MM)));
                }
                r.start_overlap[i][j] = -d;
                r.start_overlap[j][i] = -d;
            }
        }
    }
    r.limits(&r.q.clone(), &start_at)?;
    for step in &plan.steps {
        for op in &step.ops {
            let label = op.label();
            let at = Where {
                step: step.n,
                kind: step.kind,
                label: &label,
            };
            match op {
                Op::MoveJ {
                    joints_deg, tcp, ..
                } => {
                    r.report.waypoints += 1;
                    r.movej(&from_deg(joints_deg), &tcp.to_pose(), &at)?;
                    r.released = None;
                }
                Op::MoveL {
                    tcp, joints_deg, ..
                } => {
                    r.report.waypoints += 1;
                    let touching = r.released.take();
                    r.movel(&tcp.to_pose(), &from_deg(joints_deg), &at, touching)?;
                }
                Op::Guarded {
                    contact,
                    joints_deg,
                    touches,
                    ..
                } => {
                    r.report.waypoints += 1;
                    r.released = None;
                    r.movel(&contact.to_pose(), &from_deg(joints_deg), &at, *touches)?;
                }
                Op::Grip { block } => {
                    let tcp = w.tcp_of(&r.q);
                    let probe = Solid::new(
                        "the TCP",
                        SolidRole::Robot,
                        crate::collision::ShapeKind::Capsule {
                            a: DVec3::ZERO,
                            b: DVec3::ZERO,
                            radius: 1e-4,
                        },
                        Pose::from_translation(tcp.pos),
                    );
                    let sol = r.block_solid(*block, &r.poses[*block]);
                    let d = signed_distance(&probe, &sol, 1.0).unwrap_or(f64::INFINITY);
                    if d.abs() > 1e-3 + 1e-4 {
                        return Err(r.error(
                            &at,
                            CheckKind::Inconsistent,
                            format!(
                                "the cup is {:.1} mm from {} when the vacuum goes on",
                                d * MM_PER_M,
                                sol.name
                            ),
                        ));
                    }
                    r.held = Some((*block, tcp.inverse() * r.poses[*block]));
                }
                Op::Release { block, rest } => {
                    let Some((b, off)) = r.held else {
                        return Err(r.error(
                            &at,
                            CheckKind::Inconsistent,
                            "vacuum off but nothing is held".into(),
                        ));
                    };
                    if b != *block {
                        return Err(r.error(
                            &at,
                            CheckKind::Inconsistent,
                            format!("releases block #{block} but holds #{b}"),
                        ));
                    }
                    let now = w.tcp_of(&r.q) * off;
                    let rest = rest.to_pose();
                    let (dp, dr) = now.error_to(&rest);
                    if dp > 0.02 || dr > 0.1 {
                        return Err(r.error(&at, CheckKind::Inconsistent, format!(
                            "block #{b} is expected to come to rest {:.1} mm / {:.1} deg from where it is let go",
                            dp * MM_PER_M, dr.to_degrees())));
                    }
                    r.poses[b] = rest;
                    r.held = None;
                    r.released = Some(b);
                }
                Op::TiltPlate => {
                    // Everything on the plate slides into the tray: no longer tracked.
                    let p = &w.tilt_plate;
                    for i in 0..r.poses.len() {
                        let c = r.poses[i].pos * MM_PER_M;
                        if (c.x - p.center_mm[0]).abs() <= p.size_mm[0] / 2.0
                            && (c.y - p.center_mm[1]).abs() <= p.size_mm[1] / 2.0
                            && c.z >= p.top_z_mm - 1.0
                        {
                            r.gone[i] = true;
                        }
                    }
                }
                Op::Capture { .. } | Op::Wait { .. } => {}
            }
        }
    }
    if r.report.min_clearance_mm.is_infinite() {
        r.report.min_clearance_mm = f64::NAN;
    }
    Ok(r.report)
}

/// Why [`plan_checked`] has no plan.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanFailure {
    #[error("no plan: {0}")]
    NoPlan(#[source] crate::planner::PlanError),
    #[error("the plan fails its checks: {0}")]
    Check(#[source] CheckError),
}

/// Plans and checks the plan. When a placement fails the check (the tool too close
/// to a block already built, most often) and `fallback` is given, an order whose
/// prefixes the caller found standing
/// ([`standing_low_first_order`](crate::planner::standing_low_first_order)), the
/// plan is made again in that order and kept if it passes; otherwise the first
/// problem is the answer.
pub fn plan_checked(
    design: &blox_core::Design,
    assignments: &[blox_core::Assignment],
    set: &blox_core::BlockSet,
    scene: &crate::scene::Scene,
    w: &Workcell,
    opts: &crate::planner::PlanOptions,
    fallback: Option<&[usize]>,
) -> Result<(Plan, CheckReport), PlanFailure> {
    let attempt = |opts: &crate::planner::PlanOptions| {
        let plan = crate::planner::plan_assembly(design, assignments, set, scene, w, opts)
            .map_err(PlanFailure::NoPlan)?;
        let report = check_plan(&plan).map_err(PlanFailure::Check)?;
        Ok((plan, report))
    };
    match attempt(opts) {
        Err(PlanFailure::Check(e)) if e.step_kind == StepKind::Place => match fallback {
            Some(order) if opts.order.as_deref() != Some(order) => {
                let again = crate::planner::PlanOptions {
                    order: Some(order.to_vec()),
                    ..opts.clone()
                };
                attempt(&again).map_err(|_| PlanFailure::Check(e))
            }
            _ => Err(PlanFailure::Check(e)),
        },
        other => other,
    }
}
