//! One simulated robot trial, as the paper runs them on the real cell:
//!
//! 1. **Reset.** The design stands on the tilt plate as built; the plate tips about
//!    its hinge and the blocks slide into the tray and settle where physics puts
//!    them (in [`TwinParams::singulated`] mode, for Table III, the blocks instead
//!    start apart in the tray in their final stable pose).
//! 2. **Interventions.** A block outside the tray, not lying flat, or on another
//!    block, and then any block perception cannot isolate in the rendered frame, is
//!    put back by "a person" in a free spot in the same stable pose; each counts
//!    as a reset intervention (once per block). Up to `max_rounds` rounds.
//! 3. **Plan and execute.** The planner plans from the detections; the plan must
//!    pass the checks. Execution steps the physics along every move, empty or not,
//!    on the executed path (the planned one plus the trial's seeded grasp and place
//!    errors): the robot's parts are kinematic colliders, so the cup, the gripper
//!    body, the camera housing and the wrist push what they meet, and the held
//!    block (fixed to the tool by a joint) swings, scrapes and knocks like the real
//!    one. Picks descend until the cup meets a face (the vacuum seals only if the
//!    cup sits on a face), places until the held block feels contact. Every touch
//!    of a robot part on a block is recorded. At the capture after
//!    re-orientation the tray is perceived again and the rest is re-planned; a
//!    failed regrasp in the bracket is an intervention (the block is put in the
//!    tray in its final stable pose).
//! 4. **Judging.** A block is correct within 10 mm and 0.1 rad of its design pose
//!    (up to its symmetry): right after its placement (settled), and at the end.
//!    A trial that did not complete says why ([`FailureReason`]).

use super::vision::Vision;
use super::world::TwinWorld;
use super::{BlockOutcome, FailureReason, Intervention, RobotContact, TrialReport, TwinParams};
use blox_core::rng::{ChaCha8Rng, seeded_stream};
use blox_core::{Assignment, Axis, BlockSet, Design, Shape};
use blox_perception::Detection;
use blox_robot::check::{PlanFailure, plan_checked};
use blox_robot::footprint::Outline;
use blox_robot::kinematics::{Joints, Ur, from_deg};
use blox_robot::math::{MM_PER_M, Pose, rot_z};
use blox_robot::orient::up_of;
use blox_robot::plan::{Op, Plan, StepKind};
use blox_robot::planner::{
    PlanOptions, design_targets, half_extent_along, plan_assembly, spot_in_tray,
};
use blox_robot::scene::{Scene, axis_index, default_axes, frame_from_axes, type_extents};
use blox_robot::workcell::Workcell;
use blox_sim::PhysicsParams;
use glam::{DMat3, DQuat, DVec3};
use rand::Rng;
use rand_distr::StandardNormal;

/// Distance (mm) and rotation (rad) of a block's pose from a target pose of the same
/// block, up to the block's symmetries (a box's half turns about its axes and swaps
/// of equal extents; a cylinder's turn about its axis).
pub fn pose_error(shape: Shape, ext: DVec3, actual: &Pose, target: &Pose) -> (f64, f64) {
    let d = (actual.pos - target.pos).length() * MM_PER_M;
    if shape == Shape::Cylinder {
        let c = actual.rot.z_axis.dot(target.rot.z_axis).abs().min(1.0);
        return (d, c.acos());
    }
    let mut best = f64::INFINITY;
    for p in blox_core::AXIS_PERMUTATIONS {
        if (0..3).any(|k| (ext[p[k]] - ext[k]).abs() > blox_robot::orient::EQUAL_EXTENT_M) {
            continue;
        }
        for signs in [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
            [-1.0, -1.0, -1.0],
            [1.0, 1.0, -1.0],
            [1.0, -1.0, 1.0],
            [-1.0, 1.0, 1.0],
        ] {
            // A symmetry maps type axis k to +-axis p[k].
            let cols: Vec<DVec3> = (0..3).map(|k| target.rot.col(p[k]) * signs[k]).collect();
            let s = DMat3::from_cols(cols[0], cols[1], cols[2]);
            if s.determinant() < 0.0 {
                continue;
            }
            best = best.min(blox_robot::math::rotation_angle(
                &(actual.rot.transpose() * s),
            ));
        }
    }
    (d, best)
}

struct Trial<'a> {
    design: &'a Design,
    assignments: &'a [Assignment],
    set: &'a BlockSet,
    w: &'a Workcell,
    params: &'a TwinParams,
    world: TwinWorld,
    vision: Vision,
    rng: ChaCha8Rng,
    ur: Ur,
    q: Joints,
    targets: Vec<Pose>,
    /// Which physical block was placed as each design block.
    placed_as: Vec<Option<usize>>,
    report: TrialReport,
    frames: u64,
    seed: u64,
    /// The block last let go in the bracket.
    in_bracket: Option<usize>,
    /// What the robot did, activity by activity ("placing \"head\""), for the
    /// world's contact records.
    activities: Vec<String>,
    /// Why the run stopped early, if it did.
    stop: Option<(FailureReason, String)>,
}

/// Why executing a plan stopped.
type Stop = (FailureReason, String);

fn no_room() -> Stop {
    (
        FailureReason::NoRoomInTray,
        "no free spot in the tray for an intervention".into(),
    )
}

/// The executed TCP: the planned one shifted across the tool axis and turned about it.
fn with_error(p: &Pose, err: (DVec3, f64)) -> Pose {
    Pose::new(p.rot * rot_z(err.1), p.pos + p.rot * err.0)
}

/// What the robot does in `step`, for a person: `placing "head"`.
fn activity(plan: &Plan, step: &blox_robot::plan::Step) -> String {
    let name = step
        .block
        .map(|b| {
            let pb = &plan.blocks[b];
            match &pb.design_name {
                Some(n) => format!("\"{n}\""),
                None => format!("block #{b}"),
            }
        })
        .unwrap_or_default();
    match step.kind {
        StepKind::Pick => format!("picking {name}"),
        StepKind::Place => format!("placing {name}"),
        StepKind::BracketPlace => format!("putting {name} in the bracket"),
        StepKind::BracketRegrasp => format!("regrasping {name} in the bracket"),
        StepKind::TrayPlace => format!("putting {name} back in the tray"),
        StepKind::Perceive => "moving to the capture pose".into(),
        StepKind::Home => "moving home".into(),
        StepKind::Reset => "resetting".into(),
    }
}

/// How executing a plan ended.
enum Ran {
    Done,
    /// Stopped at a capture (step index): re-perceive and re-plan.
    Capture,
}

impl<'a> Trial<'a> {
    fn half_vertical(&self, i: usize, rot: &DMat3) -> f64 {
        let b = &self.world.blocks[i];
        half_extent_along(b.shape, b.ext, rot, DVec3::Z)
    }

    fn intervene(&mut self, i: usize, reason: String, when: &str) {
        if !self.report.interventions.iter().any(|x| x.block == i) {
            self.report.reset_adjusted += 1;
        }
        self.report.interventions.push(Intervention {
            block: i,
            name: self.design.blocks[i].name.clone(),
            reason,
            when: when.into(),
        });
    }

    /// The stable pose nearest `rot` (the most vertical axis made vertical), or the
    /// one with `up` vertical.
    fn rest_rotation(&self, i: usize, rot: &DMat3, up: Option<Axis>) -> DMat3 {
        let b = &self.world.blocks[i];
        let mut a = up.unwrap_or_else(|| up_of(rot).axis);
        // A disc does not stay on its rim.
        if b.shape == Shape::Cylinder && a != Axis::Z && b.ext.z < b.ext.x / 2.0 {
            a = Axis::Z;
        }
        let v = rot.col(axis_index(a));
        let target = if v.z >= 0.0 { DVec3::Z } else { -DVec3::Z };
        let q = DQuat::from_rotation_arc(v.normalize(), target);
        blox_robot::math::orthonormalize(&(DMat3::from_quat(q) * *rot))
    }

    /// A free spot (x, y) in the tray for block `i` at `rot`, nearest `near`.
    fn free_spot(&self, i: usize, rot: &DMat3, near: DVec3) -> Option<[f64; 2]> {
        let b = &self.world.blocks[i];
        let others: Vec<Outline> = (0..self.world.blocks.len())
            .filter(|&j| j != i)
            .map(|j| {
                let p = self.world.pose(j);
                let o = &self.world.blocks[j];
                Outline::of(o.shape, o.ext, &p.rot, p.pos)
            })
            .collect();
        let probe = Outline::of(b.shape, b.ext, rot, DVec3::ZERO);
        spot_in_tray(self.w, &probe, &others, near, &[0.03, 0.015, 0.005, 0.002])
    }

    /// A person puts block `i` down flat in a free spot of the tray.
    fn put_back(&mut self, i: usize, up: Option<Axis>) -> bool {
        let p = self.world.pose(i);
        let rot = self.rest_rotation(i, &p.rot, up);
        // Near where it is if that is in the tray, else somewhere random.
        let near = if self.w.in_tray(p.pos, 0.0) {
            p.pos
        } else {
            let (lo, hi) = self.w.tray_bounds(0.03);
            DVec3::new(
                self.rng.random_range(lo[0]..hi[0]),
                self.rng.random_range(lo[1]..hi[1]),
                0.0,
            )
        };
        // Out of the way while looking for room.
        self.world.teleport(
            i,
            &Pose::new(rot, DVec3::new(0.0, 1.5, 1.0 + i as f64 * 0.2)),
        );
        let Some(s) = self.free_spot(i, &rot, near) else {
            return false;
        };
        let z = self.w.tray_floor_z() + self.half_vertical(i, &rot) + 1e-5;
        self.world
            .teleport(i, &Pose::new(rot, DVec3::new(s[0], s[1], z)));
        true
    }

    /// Why block `i` needs a person after the reset, if it does.
    fn misplaced(&self, i: usize) -> Option<String> {
        let p = self.world.pose(i);
        if !self.w.in_tray(p.pos, 0.0) {
            return Some(format!(
                "it fell outside the tray (to ({:.0}, {:.0}) mm)",
                p.pos.x * MM_PER_M,
                p.pos.y * MM_PER_M
            ));
        }
        // Flat: an axis vertical; a cylinder may also lie with its axis level (it
        // rolls freely about it).
        let tilt = if self.world.blocks[i].shape == Shape::Cylinder {
            let k = p.rot.z_axis.z.abs();
            k.acos().min(std::f64::consts::FRAC_PI_2 - k.acos())
        } else {
            let up = up_of(&p.rot);
            p.rot.col(axis_index(up.axis)).z.abs().min(1.0).acos()
        };
        if tilt > 5f64.to_radians() {
            return Some(format!(
                "it does not lie flat (tilted {:.0} deg, against another block or the wall)",
                tilt.to_degrees()
            ));
        }
        let bottom = p.pos.z - self.half_vertical(i, &p.rot);
        if bottom > self.w.tray_floor_z() + 0.003 {
            return Some(format!(
                "it lies on another block ({:.0} mm above the floor)",
                (bottom - self.w.tray_floor_z()) * MM_PER_M
            ));
        }
        None
    }

    /// Perceives the tray; every block in it must be matched by one detection.
    /// Returns the scene of all detections, after interventions for the rest.
    fn perceive(&mut self, when: &str) -> Option<Scene> {
        for round in 0..self.params.max_rounds {
            // Blocks a person can see are wrong, then what the camera misses.
            let mut moved = false;
            for i in 0..self.world.blocks.len() {
                if self.placed_as.contains(&Some(i)) {
                    continue;
                }
                if let Some(why) = self.misplaced(i) {
                    self.intervene(i, why, when);
                    if !self.put_back(i, None) {
                        self.stop = Some(no_room());
                        return None;
                    }
                    moved = true;
                }
            }
            if moved {
                self.world.settle(240);
            }
            let frame = self.vision.frame(&self.world, self.w, &mut self.rng);
            self.frames += 1;
            let rep = self
                .vision
                .perceive(&frame, self.set, self.seed ^ self.frames);
            self.report.perception_frames += 1;
            let dets: Vec<Detection> = rep
                .detections
                .into_iter()
                .filter(|d| d.matched_type.is_some())
                .collect();
            let mut used = vec![false; dets.len()];
            let mut unmatched = Vec::new();
            for i in 0..self.world.blocks.len() {
                if self.placed_as.contains(&Some(i)) {
                    continue;
                }
                let p = self.world.pose(i);
                let b = &self.world.blocks[i];
                let h = 2.0 * self.half_vertical(i, &p.rot) * MM_PER_M;
                let best = dets
                    .iter()
                    .enumerate()
                    .filter(|(k, d)| {
                        !used[*k]
                            && d.matched_type.as_deref() == Some(b.type_name.as_str())
                            && (d.height_mm - h).abs() < 6.0
                    })
                    .map(|(k, d)| {
                        (
                            k,
                            (d.position_mm[0] - p.pos.x * MM_PER_M)
                                .hypot(d.position_mm[1] - p.pos.y * MM_PER_M),
                        )
                    })
                    .filter(|(_, dist)| *dist < self.params.match_tolerance_mm)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                match best {
                    Some((k, _)) => used[k] = true,
                    None => unmatched.push(i),
                }
            }
            if unmatched.is_empty() || round + 1 == self.params.max_rounds {
                if !unmatched.is_empty() {
                    self.report.notes.push(format!(
                        "{} blocks still not detected after {} rounds",
                        unmatched.len(),
                        self.params.max_rounds
                    ));
                }
                return Some(Scene::from_detections(&dets, self.set));
            }
            for i in unmatched {
                self.intervene(i, "perception could not isolate it".into(), when);
                if !self.put_back(i, None) {
                    self.stop = Some(no_room());
                    return None;
                }
            }
            self.world.settle(240);
        }
        None
    }

    /// The TCP with an error: shifted across the tool axis and turned about it.
    fn err_pose(&mut self, sigma_mm: f64, sigma_deg: f64) -> (DVec3, f64) {
        let n = |r: &mut ChaCha8Rng| -> f64 { r.sample(StandardNormal) };
        let dx = n(&mut self.rng) * sigma_mm / MM_PER_M;
        let dy = n(&mut self.rng) * sigma_mm / MM_PER_M;
        let yaw = n(&mut self.rng) * sigma_deg.to_radians();
        (DVec3::new(dx, dy, 0.0), yaw)
    }

    /// Moves the robot along a path (t in 0..1) of planned TCP poses (with the
    /// joints where the path is a joint move; else the IK solution nearest the
    /// last), stepping the physics: the executed TCP is the planned one with the
    /// step's error `err`, and the arm follows it.
    fn follow(&mut self, path: &dyn Fn(f64) -> (Pose, Option<Joints>), err: (DVec3, f64)) {
        // Path length (m) and turn, sampled.
        let (mut len, mut ang) = (0.0, 0.0);
        let mut prev = path(0.0).0;
        for k in 1..=16 {
            let p = path(k as f64 / 16.0).0;
            let (d, a) = prev.error_to(&p);
            len += d;
            ang += a;
            prev = p;
        }
        let dt = self.world.dt;
        let n = ((len / (self.params.carry_speed_m_s * dt)).max(ang / (2.0 * dt)))
            .ceil()
            .max(1.0) as usize;
        for k in 1..=n {
            let (tcp, q) = path(k as f64 / n as f64);
            let q = q.unwrap_or_else(|| {
                self.ur
                    .ik_nearest(&self.w.flange_for_tcp(&tcp), &self.q)
                    .unwrap_or(self.q)
            });
            self.q = q;
            self.world
                .move_robot(self.w, &q, Some(&with_error(&tcp, err)));
            self.step_world();
        }
    }

    /// One physics step, then the vacuum's breakaway.
    fn step_world(&mut self) {
        self.world.advance();
        self.breakaway();
    }

    /// Runs the world `steps` steps with the robot where it is.
    fn run_world(&mut self, steps: u32) {
        for _ in 0..steps {
            self.step_world();
        }
    }

    /// Moves the empty cup from `start` along `d` by `dist` (m) at `v` (m per step).
    fn descend(&mut self, start: &Pose, d: DVec3, dist: f64, v: f64) {
        let n = (dist / v).ceil().max(1.0) as usize;
        for k in 1..=n {
            let at = Pose::new(start.rot, start.pos + d * (dist * k as f64 / n as f64));
            self.world.move_robot(self.w, &self.q, Some(&at));
            self.step_world();
        }
    }

    /// A new activity of the robot, for the contact records.
    fn begin_activity(&mut self, what: String) {
        self.world.begin_activity();
        self.activities.push(what);
    }

    /// A held block pulled this far off the cup (it hit something) breaks the
    /// vacuum and drops, as on the real gripper.
    fn breakaway(&mut self) {
        if self.world.held().is_some()
            && self.world.held_deviation() > self.params.breakaway_mm / MM_PER_M
        {
            let b = self.world.held().expect("held");
            self.world.release();
            self.report.knocked_off += 1;
            let at = self.world.pose(b).pos * MM_PER_M;
            let tool = self.world.tool_pose().pos * MM_PER_M;
            self.report.notes.push(format!(
                "block #{b} was knocked off the cup at ({:.0}, {:.0}, {:.0}) mm (tool at ({:.0}, {:.0}, {:.0}) mm)",
                at.x, at.y, at.z, tool.x, tool.y, tool.z
            ));
        }
    }

    fn run_plan(&mut self, plan: &Plan) -> Result<Ran, Stop> {
        let w = self.w;
        let mut contact: Option<usize> = None;
        let mut planned = w.tcp_of(&self.q);
        for step in &plan.steps {
            if let Some(r) = self.run_step(plan, step, &mut planned, &mut contact)? {
                return Ok(r);
            }
        }
        Ok(Ran::Done)
    }

    fn run_step(
        &mut self,
        plan: &Plan,
        step: &blox_robot::plan::Step,
        planned: &mut Pose,
        contact: &mut Option<usize>,
    ) -> Result<Option<Ran>, Stop> {
        let w = self.w;
        let err;
        self.begin_activity(activity(plan, step));
        {
            err = match step.kind {
                StepKind::Pick | StepKind::BracketRegrasp => {
                    self.err_pose(self.params.grasp_sigma_mm, self.params.grasp_yaw_sigma_deg)
                }
                StepKind::Place | StepKind::TrayPlace | StepKind::BracketPlace => {
                    self.err_pose(self.params.place_sigma_mm, self.params.place_yaw_sigma_deg)
                }
                _ => (DVec3::ZERO, 0.0),
            };
            let put_down = matches!(
                step.kind,
                StepKind::Place | StepKind::TrayPlace | StepKind::BracketPlace
            );
            for op in &step.ops {
                // A block lost on the way (knocked off the cup): nothing to put down;
                // the robot goes on with the next step (the vacuum sensor tells).
                if put_down && matches!(op, Op::Guarded { .. }) && self.world.held().is_none() {
                    self.report
                        .notes
                        .push(format!("step {}: nothing held to put down", step.n));
                    break;
                }
                match op {
                    Op::MoveJ { joints_deg, .. } => {
                        let (a, b) = (self.q, from_deg(joints_deg));
                        let (w2, off) = (self.w, self.w.flange_to_tcp());
                        let ur = self.ur;
                        let base = w2.world_to_base();
                        let path = move |t: f64| {
                            let q: Joints = std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t);
                            (base * ur.fk(&q) * off, Some(q))
                        };
                        self.follow(&path, err);
                        self.q = b;
                        *planned = path(1.0).0;
                    }
                    Op::MoveL {
                        tcp, joints_deg, ..
                    } => {
                        let (a, b) = (*planned, tcp.to_pose());
                        self.follow(&|t| (a.lerp(&b, t), None), err);
                        self.q = from_deg(joints_deg);
                        *planned = b;
                    }
                    Op::Guarded {
                        direction,
                        max_travel_mm,
                        joints_deg,
                        contact: c,
                        ..
                    } => {
                        let d = DVec3::from_array(*direction);
                        let start = with_error(planned, err);
                        let max = max_travel_mm / MM_PER_M;
                        let v = self.params.descent_speed_m_s * self.world.dt;
                        if let Some(h) = self.world.held() {
                            // Down at the descent speed until the held block feels it.
                            let mut s = 0.0;
                            let mut felt = false;
                            while s < max {
                                s += v;
                                let at = Pose::new(start.rot, start.pos + d * s);
                                self.world.move_robot(self.w, &self.q, Some(&at));
                                self.step_world();
                                if self.world.held().is_none()
                                    || self.world.contact_force(h) > self.params.contact_force_n
                                {
                                    felt = true;
                                    break;
                                }
                            }
                            if !felt {
                                return Err((
                                    FailureReason::NoContactOnPlace,
                                    format!(
                                        "step {}: no contact within {:.0} mm (the program would stop here)",
                                        step.n,
                                        max * MM_PER_M
                                    ),
                                ));
                            }
                            *planned = Pose::new(planned.rot, planned.pos + d * s);
                        } else {
                            // The cup meets the first face along the way (the robot
                            // passes through that block: the cup seals on it, it is
                            // not pushed).
                            *contact = None;
                            match self.world.ray_to_block(start.pos, d, max, None) {
                                Some((b, s, _)) => {
                                    self.world.approach(b);
                                    self.descend(&start, d, s, v);
                                    *planned = Pose::new(planned.rot, planned.pos + d * s);
                                    if self.seals(b, &Pose::new(start.rot, start.pos + d * s)) {
                                        *contact = Some(b);
                                    } else {
                                        self.world.let_go_of(b);
                                    }
                                }
                                // In the bracket that is a failed regrasp (handled at the grip);
                                // elsewhere the program stops, as the real one would.
                                None if step.kind == StepKind::BracketRegrasp => {
                                    self.descend(&start, d, max, v);
                                    *planned = Pose::new(planned.rot, planned.pos + d * max);
                                }
                                None => {
                                    let expected = step.block.map(|b| {
                                        let pb = &plan.blocks[b];
                                        let want = blox_robot::planner::final_poses_until(plan, step.n)[b].pos;
                                        let near = self.physical_near(&Pose::from_translation(want), &pb.type_name);
                                        let now = near.map(|i| self.world.pose(i).pos).unwrap_or(want);
                                        format!(
                                            " (block #{b} expected at ({:.0}, {:.0}, {:.0}) mm; the nearest of its type is at ({:.0}, {:.0}, {:.0}) mm)",
                                            want.x * MM_PER_M, want.y * MM_PER_M, want.z * MM_PER_M, now.x * MM_PER_M, now.y * MM_PER_M, now.z * MM_PER_M
                                        )
                                    });
                                    return Err((
                                        FailureReason::PickMissed,
                                        format!(
                                            "step {}: the cup met nothing within {:.0} mm{}",
                                            step.n,
                                            max * MM_PER_M,
                                            expected.unwrap_or_default()
                                        ),
                                    ));
                                }
                            }
                        }
                        let _ = c;
                        self.q = from_deg(joints_deg);
                    }
                    Op::Grip { .. } => match contact.take() {
                        Some(b) => self.world.grip(b),
                        None => {
                            self.report.grasp_failures += 1;
                            if step.kind == StepKind::BracketRegrasp
                                && let Some(pb) = step.block
                                && let Some(di) = plan.blocks[pb].design_index
                            {
                                // A person puts the block in the tray in its final stable pose,
                                // and the robot looks again before going on.
                                let corner = Pose::from_translation(w.bracket_frame().pos);
                                let phys = self
                                    .in_bracket
                                    .take()
                                    .or_else(|| {
                                        self.physical_near(&corner, &plan.blocks[pb].type_name)
                                    })
                                    .unwrap_or(di);
                                self.report.regrasp_failures += 1;
                                self.intervene(
                                    phys,
                                    "the robot failed to regrasp it in the bracket".into(),
                                    "re-orientation",
                                );
                                let up = self.assignments[di].up_axis;
                                self.world.release();
                                if !self.put_back(phys, Some(up)) {
                                    return Err(no_room());
                                }
                                self.world.settle(240);
                                // Empty-handed, the robot backs out the way it came
                                // (to the step's first waypoint, above the bracket)
                                // before looking again: a plan that started at the
                                // bracket would begin beside its face.
                                if let Some(q) = step.ops.iter().find_map(|op| match op {
                                    Op::MoveJ { joints_deg, .. } | Op::MoveL { joints_deg, .. } => {
                                        Some(*joints_deg)
                                    }
                                    _ => None,
                                }) {
                                    let (a, b) = (self.q, from_deg(&q));
                                    let (ur, base, off) =
                                        (self.ur, w.world_to_base(), w.flange_to_tcp());
                                    let path = move |t: f64| {
                                        let q: Joints =
                                            std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t);
                                        (base * ur.fk(&q) * off, Some(q))
                                    };
                                    self.follow(&path, (DVec3::ZERO, 0.0));
                                    self.q = b;
                                }
                                return Ok(Some(Ran::Capture));
                            }
                        }
                    },
                    Op::Release { .. } => {
                        let held = self.world.held();
                        self.world.release();
                        self.world.settle(self.params.settle_steps);
                        if step.kind == StepKind::BracketPlace {
                            self.report.reorientations += 1;
                            self.in_bracket = held;
                        }
                        if step.kind == StepKind::Place
                            && let (Some(h), Some(pb)) = (held, step.block)
                            && let Some(di) = plan.blocks[pb].design_index
                        {
                            self.placed_as[di] = Some(h);
                            self.world.mark_built(h);
                            let b = &self.world.blocks[h];
                            let (e_mm, e_rad) =
                                pose_error(b.shape, b.ext, &self.world.pose(h), &self.targets[di]);
                            let o = &mut self.report.blocks[di];
                            o.placed = true;
                            o.placed_error_mm = e_mm;
                            o.placed_error_rad = e_rad;
                            o.placed_correct = e_mm <= 10.0 && e_rad <= 0.1;
                        }
                    }
                    Op::Wait { seconds } => {
                        self.run_world((seconds / self.world.dt).round() as u32);
                    }
                    Op::Capture { .. } => {
                        if step.kind == StepKind::Perceive {
                            return Ok(Some(Ran::Capture));
                        }
                    }
                    Op::TiltPlate => {}
                }
            }
        }
        Ok(None)
    }

    /// The physical block of `type_name` nearest `pose` (for bookkeeping).
    fn physical_near(&self, pose: &Pose, type_name: &str) -> Option<usize> {
        (0..self.world.blocks.len())
            .filter(|&i| self.world.blocks[i].type_name == type_name)
            .min_by(|&a, &b| {
                let da = (self.world.pose(a).pos - pose.pos).length();
                let db = (self.world.pose(b).pos - pose.pos).length();
                da.total_cmp(&db)
            })
    }

    /// Whether the cup at `tcp` (on the surface of block `b`) seals: the surface
    /// under it faces the cup within 20 deg and the cup sits on one face: on a flat
    /// face with its rim inside the face's edges, on a lying cylinder's side near
    /// enough to the crest that the rim is within the bellows' travel of the centre.
    fn seals(&self, b: usize, tcp: &Pose) -> bool {
        let blk = &self.world.blocks[b];
        let pose = self.world.pose(b);
        let p = pose.inverse().transform_point(tcp.pos);
        let h = blk.ext / 2.0;
        let rim = self.w.tool.cup_radius_mm / MM_PER_M * 0.8;
        let up = -tcp.z_axis();
        let cos20 = 20f64.to_radians().cos();
        let face = |n_local: DVec3| (pose.rot * n_local).dot(up) >= cos20;
        match blk.shape {
            Shape::Cuboid => {
                // The face the point is on: the axis where it is closest to the surface.
                let k = (0..3)
                    .min_by(|&a, &c| (h[a] - p[a].abs()).total_cmp(&(h[c] - p[c].abs())))
                    .expect("three axes");
                let mut n = DVec3::ZERO;
                n[k] = p[k].signum();
                face(n) && (0..3).filter(|&j| j != k).all(|j| p[j].abs() <= h[j] - rim)
            }
            Shape::Cylinder => {
                let r = h.x;
                let radial = DVec3::new(p.x, p.y, 0.0);
                if h.z - p.z.abs() < r - radial.length() {
                    // An end face.
                    face(DVec3::new(0.0, 0.0, p.z.signum())) && radial.length() <= r - rim
                } else {
                    let n = radial.normalize_or_zero();
                    let off = (pose.rot * n).dot(up).clamp(-1.0, 1.0).acos().sin() * r;
                    let c = self.params.seal_compliance_mm / MM_PER_M;
                    let reach = (r * r - (r - c).powi(2)).max(0.0).sqrt();
                    face(n) && off + rim <= reach && p.z.abs() <= h.z - rim
                }
            }
        }
    }

    fn judge_end(&mut self) {
        self.world.settle(self.params.final_settle_steps);
        for i in 0..self.targets.len() {
            let o = &mut self.report.blocks[i];
            match self.placed_as[i] {
                Some(h) => {
                    let b = &self.world.blocks[h];
                    let (e_mm, e_rad) =
                        pose_error(b.shape, b.ext, &self.world.pose(h), &self.targets[i]);
                    o.end_error_mm = e_mm;
                    o.end_error_rad = e_rad;
                    o.end_correct = e_mm <= 10.0 && e_rad <= 0.1;
                }
                None => o.end_correct = false,
            }
        }
        self.report.placed_correct = self
            .report
            .blocks
            .iter()
            .filter(|b| b.placed_correct)
            .count();
        self.report.end_correct = self.report.blocks.iter().filter(|b| b.end_correct).count();
        self.report.completed = self.report.end_correct == self.targets.len();
    }
}

/// The seed stream of trial `k`.
pub fn trial_rng(seed: u64, k: u32) -> ChaCha8Rng {
    seeded_stream(seed, k as u64 + 1)
}

/// Runs trial `k` of `design` (dropped; `assignments` from `match_inventory`);
/// `fallback`: the build order to plan in when the design's fails its checks.
#[allow(clippy::too_many_arguments)]
pub fn run_trial(
    design: &Design,
    assignments: &[Assignment],
    set: &BlockSet,
    w: &Workcell,
    params: &TwinParams,
    seed: u64,
    k: u32,
    fallback: Option<&[usize]>,
) -> TrialReport {
    let t0 = std::time::Instant::now();
    let physics = PhysicsParams::for_blockset(set);
    let targets: Vec<Pose> = design_targets(design, assignments, w)
        .into_iter()
        .map(|(r, c)| Pose::new(r, c))
        .collect();
    let mut world = TwinWorld::new(w, &physics);
    world.skip_idle_steps = params.skip_idle_steps;
    let mut rng = trial_rng(seed, k);
    let floor = w.tray_floor_z();
    let plate_top = w.tilt_plate.top_z_mm / MM_PER_M;
    let mut trial_blocks = Vec::new();
    for (i, b) in design.blocks.iter().enumerate() {
        let t = set.get(&assignments[i].type_name).expect("matched type");
        let mat = physics.material_of(b);
        let color = [b.color[0], b.color[1], b.color[2]];
        // As built by the previous trial: a little off the design (so every reset
        // dumps differently), a hair lifted off its support (see blox-sim's SPAWN_LIFT).
        let mut pose = targets[i];
        if !params.singulated {
            let n = |r: &mut ChaCha8Rng| -> f64 { r.sample(StandardNormal) };
            let s = params.built_sigma_mm / MM_PER_M;
            pose.pos.x += n(&mut rng) * s;
            pose.pos.y += n(&mut rng) * s;
            pose.rot = rot_z(n(&mut rng) * params.built_sigma_deg.to_radians()) * pose.rot;
        }
        pose.pos.z = plate_top + (pose.pos.z - plate_top) * (1.0 + blox_sim::SPAWN_LIFT);
        world.add_block(
            &t.name,
            t.shape,
            type_extents(t),
            &pose,
            mat.density,
            mat.friction,
            color,
        );
        trial_blocks.push(BlockOutcome {
            index: i,
            name: b.name.clone(),
            placed: false,
            placed_correct: false,
            placed_error_mm: f64::NAN,
            placed_error_rad: f64::NAN,
            end_correct: false,
            end_error_mm: f64::NAN,
            end_error_rad: f64::NAN,
        });
    }
    let vision = Vision::new(w, params.noise.clone(), params.perception.clone());
    let mut trial = Trial {
        design,
        assignments,
        set,
        w,
        params,
        world,
        vision,
        rng: trial_rng(seed, k),
        ur: w.ur(),
        q: w.home(),
        targets,
        placed_as: vec![None; design.blocks.len()],
        report: TrialReport {
            trial: k,
            blocks: trial_blocks,
            ..TrialReport::default()
        },
        frames: 0,
        seed: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k as u64,
        in_bracket: None,
        activities: vec!["before the first step".into()],
        stop: None,
    };
    if params.singulated {
        // Apart in the tray, each in the stable pose it has in the structure.
        for (i, asg) in assignments.iter().enumerate() {
            let up = asg.up_axis;
            let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let t = set.get(&asg.type_name).expect("matched type");
            let rot = frame_from_axes(default_axes(t, up), yaw);
            trial.world.teleport(
                i,
                &Pose::new(rot, DVec3::new(0.0, 1.5, 1.0 + i as f64 * 0.2)),
            );
            let (lo, hi) = w.tray_bounds(0.03);
            let near = DVec3::new(
                rng.random_range(lo[0]..hi[0]),
                rng.random_range(lo[1]..hi[1]),
                0.0,
            );
            match trial.free_spot(i, &rot, near) {
                Some(s) => {
                    let z = floor + trial.half_vertical(i, &rot) + 1e-5;
                    trial
                        .world
                        .teleport(i, &Pose::new(rot, DVec3::new(s[0], s[1], z)));
                }
                None => {
                    trial.stop = Some((
                        FailureReason::NoRoomInTray,
                        "the blocks do not fit apart in the tray".into(),
                    ));
                    return trial.finish(t0);
                }
            }
        }
        trial.world.settle(480);
    } else {
        // The reset: tip the plate, hold, back; the blocks slide into the tray.
        trial.world.settle(120);
        let tilt = w.tilt_plate.tilt_deg.to_radians();
        let jitter = rng.random_range(0.8..1.2);
        let ramp = (params.tilt_time_s * jitter / trial.world.dt)
            .round()
            .max(1.0) as u32;
        for s in 0..=ramp {
            trial
                .world
                .set_plate_angle(w, tilt * s as f64 / ramp as f64);
            trial.world.step();
        }
        trial
            .world
            .run((params.tilt_hold_s / trial.world.dt) as u32);
        for s in (0..=ramp).rev() {
            trial
                .world
                .set_plate_angle(w, tilt * s as f64 / ramp as f64);
            trial.world.step();
        }
        trial.world.settle(960);
    }
    // Perceive, plan, execute; re-plan after each capture.
    let mut scene = match trial.perceive("reset") {
        Some(s) => s,
        None => return trial.finish(t0),
    };
    for round in 0..4 {
        let opts = PlanOptions {
            start_joints: Some(trial.q),
            ..PlanOptions::default()
        };
        let planned = if params.check_plans {
            plan_checked(design, assignments, set, &scene, w, &opts, fallback).map(|(p, _)| p)
        } else {
            plan_assembly(design, assignments, set, &scene, w, &opts).map_err(PlanFailure::NoPlan)
        };
        let plan = match planned {
            Ok(p) => p,
            Err(e) => {
                let reason = match &e {
                    PlanFailure::NoPlan(p) if p.missing_blocks => FailureReason::BlockNotFound,
                    _ => FailureReason::PlanRefused,
                };
                trial.stop = Some((reason, e.to_string()));
                break;
            }
        };
        trial.report.plans += 1;
        if round == 3 && plan.count(StepKind::BracketPlace) > 0 {
            trial.stop = Some((
                FailureReason::ReorientationFailed,
                "re-orientation did not converge".into(),
            ));
            break;
        }
        match trial.run_plan(&plan) {
            Ok(Ran::Done) => break,
            Ok(Ran::Capture) => match trial.perceive("re-orientation") {
                Some(s) => scene = s,
                None => break,
            },
            Err(e) => {
                trial.stop = Some(e);
                break;
            }
        }
    }
    trial.finish(t0)
}

impl Trial<'_> {
    fn finish(mut self, t0: std::time::Instant) -> TrialReport {
        self.world.release();
        self.judge_end();
        self.report.robot_contacts = self
            .world
            .touches
            .iter()
            .map(|t| RobotContact {
                part: self.world.robot[t.part].name.clone(),
                block: t.block,
                name: self.design.blocks[t.block].name.clone(),
                in_structure: t.in_structure,
                during: self.activities[t.activity.min(self.activities.len() - 1)].clone(),
                max_force_n: t.max_force_n,
                seconds: t.seconds,
                pushed_mm: t.pushed_m * MM_PER_M,
            })
            .collect();
        if !self.report.completed {
            let (reason, why) = self.why_incomplete();
            self.report.failure_reason = Some(reason);
            self.report.failure = Some(why);
        }
        self.report.sim_seconds = self.world.time;
        (self.report.steps_skipped, self.report.steps) = self.world.step_counts();
        self.report.wall_seconds = t0.elapsed().as_secs_f64();
        self.report
    }
}

/// A robot part that moved a block of the structure by this much (mm) knocked it.
pub const PUSH_MM: f64 = 1.0;

impl Trial<'_> {
    /// Why a trial that did not complete failed: a robot part that pushed the
    /// structure first (it explains what follows), then what stopped the run, then
    /// what the end state shows.
    fn why_incomplete(&self) -> (FailureReason, String) {
        let r = &self.report;
        let hit = r
            .robot_contacts
            .iter()
            .find(|c| c.in_structure && (c.pushed_mm >= PUSH_MM || !r.blocks[c.block].end_correct));
        let then = |what: String| match &self.stop {
            Some((_, s)) => format!("{what}; then {s}"),
            None => what,
        };
        if let Some(c) = hit {
            let part = c.part.trim_start_matches("the ");
            return (
                FailureReason::ToolHitStructure,
                then(format!(
                    "{part} hit \"{}\" while {} (pushed it {:.1} mm, {:.1} N)",
                    c.name, c.during, c.pushed_mm, c.max_force_n
                )),
            );
        }
        if let Some((reason, s)) = &self.stop {
            return (*reason, s.clone());
        }
        if let Some(b) = r.blocks.iter().find(|b| b.placed_correct && !b.end_correct) {
            return (
                FailureReason::StructureFell,
                format!(
                    "the structure fell: \"{}\" ended {:.0} mm / {:.2} rad off",
                    b.name, b.end_error_mm, b.end_error_rad
                ),
            );
        }
        if let Some(b) = r.blocks.iter().find(|b| b.placed && !b.placed_correct) {
            return (
                FailureReason::BlockMisplaced,
                format!(
                    "\"{}\" was put down {:.0} mm / {:.2} rad off",
                    b.name, b.placed_error_mm, b.placed_error_rad
                ),
            );
        }
        let missing = r.blocks.iter().find(|b| !b.placed);
        (
            FailureReason::BlockNotPlaced,
            match missing {
                Some(b) => format!("\"{}\" was never put down", b.name),
                None => "the end state is not the design".into(),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_error_respects_symmetry() {
        let ext = DVec3::new(0.1, 0.025, 0.025);
        let a = Pose::new(DMat3::IDENTITY, DVec3::ZERO);
        let flipped = Pose::new(rot_z(std::f64::consts::PI), DVec3::new(0.001, 0.0, 0.0));
        let (d, r) = pose_error(Shape::Cuboid, ext, &flipped, &a);
        assert!((d - 1.0).abs() < 1e-9 && r < 1e-9);
        // The two 25 mm axes are interchangeable: a quarter turn about x is the same.
        let q = Pose::new(
            blox_robot::math::rot_x(std::f64::consts::FRAC_PI_2),
            DVec3::ZERO,
        );
        assert!(pose_error(Shape::Cuboid, ext, &q, &a).1 < 1e-9);
        // A quarter turn about z is not.
        let z = Pose::new(rot_z(std::f64::consts::FRAC_PI_2), DVec3::ZERO);
        assert!(
            (pose_error(Shape::Cuboid, ext, &z, &a).1 - std::f64::consts::FRAC_PI_2).abs() < 1e-9
        );
        // A cylinder only counts its tilt.
        let cyl = DVec3::splat(0.04);
        assert!(pose_error(Shape::Cylinder, cyl, &z, &a).1 < 1e-9);
    }
}
