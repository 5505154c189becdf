//! The assembly planner: from a design and the blocks seen on the tray to a plan.
//!
//! 1. **Assignment.** Each design block gets a detected block of its type, each used
//!    once, minimising travel plus a penalty per bracket step (Hungarian method).
//! 2. **Re-orientation.** A block lying on the wrong axis goes through bracket
//!    cycles (pick by the top face with the rotation axis along the tool's x, put it
//!    into the V groove, regrasp the face that now points up the other slope, put it
//!    back in a free spot of the tray); then one capture, after which the remaining
//!    steps are provisional (an executor re-perceives and re-plans them).
//! 3. **Assembly.** In design order: pick at the top-face centroid (guarded descent,
//!    vacuum on, lift), carry at a transit height above everything, turn to the
//!    design yaw (the smallest turn the block's symmetry allows), approach above the
//!    target, descend until the force threshold, release, retreat.
//!
//! Every waypoint is solved with the IK solution nearest the previous one; an
//! unreachable waypoint is an error naming its step. Collision and path checks are
//! [`crate::check`]'s job, run on the finished plan.

use crate::assign::min_cost_assignment;
use crate::collision::{
    BracketGeometry, ShapeKind, Solid, SolidRole, block_solid, signed_distance,
};
use crate::footprint::Outline;
use crate::kinematics::{Joints, Ur, to_deg};
use crate::math::{MM_PER_M, Pose, tool_down, wrap_period};
use crate::orient::{BracketLimits, BracketStep, plan_reorientation, up_of};
use crate::plan::{Op, PLAN_FORMAT, Plan, PlanBlock, Step, StepKind};
use crate::scene::{Scene, axis_index, frame_from_axes, type_extents};
use crate::workcell::Workcell;
use blox_core::{Assignment, Axis, BlockSet, Design, Dimensions, Shape};
use glam::{DMat3, DVec3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Knobs of the planner.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOptions {
    /// Where the robot starts (default: the workcell's home).
    pub start_joints: Option<Joints>,
    /// Append the reset: an end-state capture and the press on the tilt plate.
    pub reset: bool,
    /// Travel cost (m) charged per bracket step when assigning blocks.
    pub reorient_penalty_m: f64,
    /// The build order as design indices (each once); `None`: the design's order.
    pub order: Option<Vec<usize>>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            start_joints: None,
            reset: false,
            reorient_penalty_m: 0.5,
            order: None,
        }
    }
}

/// A build order that puts lower blocks first: design indices by the top of each
/// block, ties in design order. A support's top is at most the bottom of the block
/// it carries, so supports still come first and the finished structure is the same;
/// what changes is that the gripper (its body well above the cup tip) is never
/// lowered beside a taller block built earlier. The order's prefixes are other
/// structures than the design's: the caller checks that they stand.
pub fn low_first_order(design: &Design) -> Vec<usize> {
    let top = |i: usize| {
        let b = &design.blocks[i];
        b.z() + b.dimensions.height() / 2.0
    };
    let mut order: Vec<usize> = (0..design.blocks.len()).collect();
    order.sort_by(|&a, &b| top(a).total_cmp(&top(b)).then(a.cmp(&b)));
    order
}

/// [`low_first_order`] if it differs from the design's order and every one of its
/// prefixes stands (the hybrid verdict with `physics`), else `None`.
pub fn standing_low_first_order(
    design: &Design,
    physics: &blox_sim::PhysicsParams,
) -> Option<Vec<usize>> {
    let order = low_first_order(design);
    if order.iter().enumerate().all(|(k, &i)| k == i) {
        return None;
    }
    let blocks: Vec<blox_core::Block> = order.iter().map(|&i| design.blocks[i].clone()).collect();
    blox_equilibrium::check_stability(&blocks, physics)
        .stable
        .then_some(order)
}

/// Why no plan could be made; names the step or the block.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}: {message}", place(*step, what))]
pub struct PlanError {
    pub step: Option<usize>,
    pub what: String,
    pub message: String,
    /// The scene lacks blocks the design needs (perception missed them, or they
    /// are not on the tray).
    pub missing_blocks: bool,
}

/// Where a plan went wrong: `step N (what)`, or just what when no step is concerned.
fn place(step: Option<usize>, what: &str) -> String {
    match step {
        Some(n) => format!("step {n} ({what})"),
        None => what.to_owned(),
    }
}

fn err(what: impl Into<String>, message: impl Into<String>) -> PlanError {
    PlanError {
        step: None,
        what: what.into(),
        message: message.into(),
        missing_blocks: false,
    }
}

/// A physical block as the planner tracks it.
#[derive(Clone, Debug)]
pub(crate) struct Phys {
    pub type_name: String,
    pub shape: Shape,
    pub ext: DVec3,
    pub rot: DMat3,
    pub center: DVec3,
}

impl Phys {
    /// Half of the vertical extent (m).
    pub fn half_vertical(&self) -> f64 {
        half_extent_along(self.shape, self.ext, &self.rot, DVec3::Z)
    }
    pub fn top_z(&self) -> f64 {
        self.center.z + self.half_vertical()
    }
}

/// Half the extent of a block along a world direction `n`.
pub fn half_extent_along(shape: Shape, ext: DVec3, rot: &DMat3, n: DVec3) -> f64 {
    match shape {
        Shape::Cuboid => {
            (ext.x * n.dot(rot.x_axis).abs()
                + ext.y * n.dot(rot.y_axis).abs()
                + ext.z * n.dot(rot.z_axis).abs())
                / 2.0
        }
        Shape::Cylinder => {
            let k = n.dot(rot.z_axis);
            ext.z / 2.0 * k.abs() + ext.x / 2.0 * (1.0 - k * k).max(0.0).sqrt()
        }
    }
}

/// The type axes of `ext` along the design block's x, y, z: extents must match the
/// block's dimensions; among the matches, `prefer_up` up if possible.
pub fn target_axes(
    shape: Shape,
    ext: DVec3,
    dims: &Dimensions,
    prefer_up: Axis,
) -> Option<[Axis; 3]> {
    if shape == Shape::Cylinder {
        return Some([Axis::X, Axis::Y, Axis::Z]);
    }
    let Dimensions::Cuboid { x, y, z } = *dims else {
        return None;
    };
    let want = [x, y, z].map(|v| v / MM_PER_M);
    let tol = blox_core::inventory::MATCH_TOLERANCE_MM / MM_PER_M;
    let axes = [Axis::X, Axis::Y, Axis::Z];
    let fits: Vec<[Axis; 3]> = blox_core::AXIS_PERMUTATIONS
        .iter()
        .filter(|p| (0..3).all(|k| (ext[p[k]] - want[k]).abs() <= tol))
        .map(|p| [axes[p[0]], axes[p[1]], axes[p[2]]])
        .collect();
    fits.iter()
        .find(|a| a[2] == prefer_up)
        .or(fits.first())
        .copied()
}

/// The world pose of each design block: its type frame's rotation and its centre.
pub fn design_targets(
    design: &Design,
    assignments: &[Assignment],
    w: &Workcell,
) -> Vec<(DMat3, DVec3)> {
    let frame = w.design_frame();
    let yaw0 = w.build_area.yaw_deg.to_radians();
    design
        .blocks
        .iter()
        .zip(assignments)
        .map(|(b, a)| {
            let rot = frame_from_axes(a.axes, b.yaw_rad() + yaw0);
            let c = frame.transform_point(DVec3::new(b.position.x, b.position.y, b.z()) / MM_PER_M);
            (rot, c)
        })
        .collect()
}

/// The builder: current joints and TCP, block poses, the steps so far.
struct Builder<'a> {
    w: &'a Workcell,
    ur: Ur,
    q: Joints,
    tcp: Pose,
    blocks: Vec<Phys>,
    /// Held block and its pose in the TCP frame.
    held: Option<(usize, Pose)>,
    steps: Vec<Step>,
    provisional: bool,
}

impl<'a> Builder<'a> {
    fn mm(&self, v: f64) -> f64 {
        v / MM_PER_M
    }

    fn begin(&mut self, kind: StepKind, block: Option<usize>, text: String) {
        let n = self.steps.len() + 1;
        self.steps.push(Step {
            n,
            kind,
            block,
            text,
            provisional: self.provisional,
            ops: Vec::new(),
        });
    }

    fn push(&mut self, op: Op) {
        self.steps
            .last_mut()
            .expect("a step has begun")
            .ops
            .push(op);
    }

    fn fail(&self, label: &str, message: impl Into<String>) -> PlanError {
        let s = self.steps.last().expect("a step has begun");
        PlanError {
            step: Some(s.n),
            what: format!("{}, waypoint \"{label}\"", s.kind.as_str()),
            message: message.into(),
            missing_blocks: false,
        }
    }

    fn solve(&self, label: &str, tcp: &Pose) -> Result<Joints, PlanError> {
        let flange = self.w.flange_for_tcp(tcp);
        self.ur
            .ik_nearest(&flange, &self.q)
            .map_err(|e| self.fail(label, e.to_string()))
    }

    fn movej(&mut self, label: &str, tcp: Pose) -> Result<(), PlanError> {
        let q = self.solve(label, &tcp)?;
        self.push(Op::MoveJ {
            label: label.into(),
            joints_deg: to_deg(&q),
            tcp: tcp.to_spec(),
        });
        self.q = q;
        self.tcp = tcp;
        Ok(())
    }

    fn movej_joints(&mut self, label: &str, q: Joints) {
        let tcp = self.w.tcp_of(&q);
        self.push(Op::MoveJ {
            label: label.into(),
            joints_deg: to_deg(&q),
            tcp: tcp.to_spec(),
        });
        self.q = q;
        self.tcp = tcp;
    }

    fn movel(&mut self, label: &str, tcp: Pose) -> Result<(), PlanError> {
        let q = self.solve(label, &tcp)?;
        self.push(Op::MoveL {
            label: label.into(),
            tcp: tcp.to_spec(),
            joints_deg: to_deg(&q),
        });
        self.q = q;
        self.tcp = tcp;
        Ok(())
    }

    fn guarded(
        &mut self,
        label: &str,
        contact: Pose,
        touches: Option<usize>,
    ) -> Result<(), PlanError> {
        let q = self.solve(label, &contact)?;
        let d = contact.pos - self.tcp.pos;
        let travel = d.length();
        let dir = if travel > 1e-9 {
            d / travel
        } else {
            -self.tcp.z_axis()
        };
        self.push(Op::Guarded {
            label: label.into(),
            direction: dir.to_array().map(|v| (v * 1e9).round() / 1e9),
            contact: contact.to_spec(),
            max_travel_mm: crate::math::round_um(
                travel * MM_PER_M + self.w.motion.descent_overshoot_mm,
            ),
            joints_deg: to_deg(&q),
            touches,
        });
        self.q = q;
        self.tcp = contact;
        Ok(())
    }

    fn grip(&mut self, b: usize) {
        let bp = Pose::new(self.blocks[b].rot, self.blocks[b].center);
        self.held = Some((b, self.tcp.inverse() * bp));
        self.push(Op::Grip { block: b });
    }

    /// Lets go of the held block at the current TCP; it rests at `rest` (or where
    /// the TCP holds it, if `None`).
    fn release(&mut self, rest: Option<Pose>) {
        let (b, off) = self.held.take().expect("a block is held");
        let at = rest.unwrap_or(self.tcp * off);
        self.blocks[b].rot = crate::math::orthonormalize(&at.rot);
        self.blocks[b].center = at.pos;
        self.push(Op::Release {
            block: b,
            rest: at.to_spec(),
        });
    }

    /// The held block's pose if the TCP were at `tcp`.
    fn held_at(&self, tcp: &Pose) -> Option<(usize, Pose)> {
        self.held.map(|(b, off)| (b, *tcp * off))
    }

    /// Highest point (m) of everything except block `except`.
    fn safe_top(&self, except: Option<usize>) -> f64 {
        let w = self.w;
        let mut top = (w.tray.floor_z_mm + w.tray.wall_height_mm)
            .max(w.tilt_plate.top_z_mm)
            .max(
                w.bracket.corner_mm[2]
                    + w.bracket.face_length_mm * std::f64::consts::FRAC_1_SQRT_2
                    + w.bracket.thickness_mm,
            )
            / MM_PER_M;
        for (i, b) in self.blocks.iter().enumerate() {
            if Some(i) != except {
                top = top.max(b.top_z());
            }
        }
        top
    }

    /// TCP height for carrying: the held block's bottom (or the cup) clears every
    /// other thing by the transit clearance.
    fn transit_z(&self, depth: f64) -> f64 {
        let except = self.held.map(|h| h.0);
        self.safe_top(except) + depth + self.mm(self.w.motion.transit_clearance_mm)
    }

    fn at_z(p: &Pose, z: f64) -> Pose {
        Pose::new(p.rot, DVec3::new(p.pos.x, p.pos.y, z))
    }

    /// How far the tool's side parts (camera housing, gripper body) would be from
    /// the blocks and fixtures with the TCP at `tcp` (m, capped at 0.2); blocks in
    /// `skip` are ignored (the one picked or held).
    fn side_clearance(&self, tcp: &Pose, skip: &[usize]) -> f64 {
        let w = self.w;
        let flange = *tcp * w.flange_to_tcp().inverse();
        let bl = w.tool.body_length_mm / MM_PER_M;
        let parts = [
            Solid::new(
                "camera",
                SolidRole::Robot,
                ShapeKind::Cuboid {
                    half: DVec3::from_array(w.camera.housing_half_mm) / MM_PER_M,
                },
                flange * w.camera.flange_to_camera.to_pose(),
            ),
            Solid::new(
                "body",
                SolidRole::Robot,
                ShapeKind::Cylinder {
                    radius: w.tool.body_radius_mm / MM_PER_M,
                    half_height: bl / 2.0,
                },
                flange * Pose::from_translation(DVec3::new(0.0, 0.0, bl / 2.0)),
            ),
        ];
        let mut obstacles = crate::collision::fixtures(w);
        for (i, b) in self.blocks.iter().enumerate() {
            if !skip.contains(&i) {
                obstacles.push(block_solid(
                    "",
                    i,
                    b.shape == Shape::Cylinder,
                    b.ext,
                    b.rot,
                    b.center,
                ));
            }
        }
        let mut best: f64 = 0.2;
        for part in &parts {
            for o in &obstacles {
                if let Some(d) = signed_distance(part, o, 0.2) {
                    best = best.min(d);
                }
            }
        }
        best
    }

    /// Among yaw offsets `k * period` (k = 0, 1, ...) of a tool-down pick at
    /// `pick` and put-down at `place`, the one with the most side clearance; the
    /// first (k = 0) unless another is clearly better.
    fn best_yaw_offset(
        &self,
        period: f64,
        pick: Option<(&Pose, usize)>,
        place: Option<(&Pose, usize)>,
    ) -> f64 {
        let n = ((2.0 * PI / period).round() as usize).clamp(1, 8);
        let mut best = (f64::NEG_INFINITY, 0.0);
        for k in 0..n {
            let off = k as f64 * period;
            let turn = Pose::new(crate::math::rot_z(off), DVec3::ZERO);
            let mut score = f64::INFINITY;
            if let Some((p, b)) = pick {
                let mut t = *p;
                t.rot = turn.rot * t.rot;
                score = score.min(self.side_clearance(&t, &[b]));
            }
            if let Some((p, b)) = place {
                let mut t = *p;
                t.rot = turn.rot * t.rot;
                score = score.min(self.side_clearance(&t, &[b]));
            }
            if score > best.0 + 0.005 {
                best = (score, off);
            }
        }
        best.1
    }

    /// Pick block `b` by its top face with the tool at `yaw`.
    fn pick(&mut self, b: usize, yaw: f64, text: String) -> Result<(), PlanError> {
        self.begin(StepKind::Pick, Some(b), text);
        let blk = &self.blocks[b];
        let top = blk.top_z();
        let c = blk.center;
        let contact = Pose::new(tool_down(yaw), DVec3::new(c.x, c.y, top));
        let approach = self.mm(self.w.motion.approach_height_mm);
        let above = self.transit_z(0.0).max(top + approach);
        self.movej("above the block", Self::at_z(&contact, above))?;
        let pre = top + self.mm(self.w.motion.precontact_mm);
        self.movel("pre-contact", Self::at_z(&contact, pre))?;
        self.guarded("descend onto the top face", contact, Some(b))?;
        self.grip(b);
        self.push(Op::Wait {
            seconds: self.w.suction.grip_wait_s,
        });
        let depth = 2.0 * self.blocks[b].half_vertical();
        let lift = self.transit_z(depth).max(top + approach);
        self.movel("lift", Self::at_z(&contact, lift))
    }

    /// Put the held block down with the tool (pointing down) at `yaw` so that the
    /// block's centre lands on `center`; a guarded descent ends the approach.
    fn put_down(
        &mut self,
        kind: StepKind,
        center: DVec3,
        yaw: f64,
        text: String,
    ) -> Result<Pose, PlanError> {
        let (b, off) = self.held.expect("a block is held");
        self.begin(kind, Some(b), text);
        let rot = tool_down(yaw);
        // Where the TCP must be for the block's centre to be at `center`.
        let tcp_pos = center - rot * off.pos;
        let contact = Pose::new(rot, tcp_pos);
        let blk = self.held_at(&contact).expect("held").1;
        let half = half_extent_along(self.blocks[b].shape, self.blocks[b].ext, &blk.rot, DVec3::Z);
        let depth = contact.pos.z - (blk.pos.z - half);
        let approach = self.mm(self.w.motion.approach_height_mm);
        let above = self.transit_z(depth).max(contact.pos.z + approach);
        self.movej("above the target", Self::at_z(&contact, above))?;
        let pre = contact.pos.z + self.mm(self.w.motion.precontact_mm);
        self.movel("pre-contact", Self::at_z(&contact, pre))?;
        self.guarded("descend until contact", contact, None)?;
        self.release(Some(blk));
        self.push(Op::Wait {
            seconds: self.w.suction.release_wait_s,
        });
        let retreat = self.transit_z(0.0).max(contact.pos.z + approach);
        self.movel("retreat", Self::at_z(&contact, retreat))?;
        Ok(blk)
    }

    /// One bracket cycle for block `b`: pick with `step.about` along the tool x, into
    /// the V, regrasp, back to a free spot in the tray.
    fn bracket_cycle(
        &mut self,
        b: usize,
        step: &BracketStep,
        label: &str,
    ) -> Result<(), PlanError> {
        // The V is symmetric: either face can carry the block. Try the other one if
        // a waypoint is out of reach.
        let snap = (
            self.q,
            self.tcp,
            self.blocks.clone(),
            self.held,
            self.steps.len(),
        );
        let first = match self.bracket_cycle_on(b, step, label, false) {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        self.q = snap.0;
        self.tcp = snap.1;
        self.blocks = snap.2;
        self.held = snap.3;
        self.steps.truncate(snap.4);
        self.bracket_cycle_on(b, step, label, true)
            .map_err(|_| first)
    }

    fn bracket_cycle_on(
        &mut self,
        b: usize,
        step: &BracketStep,
        label: &str,
        flip: bool,
    ) -> Result<(), PlanError> {
        let w = self.w;
        let geo = BracketGeometry::new();
        let mut f = w.bracket_frame();
        if flip {
            f.rot *= crate::math::rot_z(PI);
        }
        let (na, nb, gx) = (f.rot * geo.n_a, f.rot * geo.n_b, f.rot * DVec3::X);
        let corner = f.pos;
        let blk = self.blocks[b].clone();
        let (iu, ir, iw) = (
            axis_index(step.from.axis),
            axis_index(step.about),
            axis_index(step.to.axis),
        );
        let (eu, ew) = (blk.ext[iu], blk.ext[iw]);
        let r_world = blk.rot.col(ir);
        // Tool yaw: its x along +-r; the sign decides which end of w comes up.
        let g1 = DMat3::from_cols(gx, (-na).cross(gx), -na);
        let mut yaw = r_world.y.atan2(r_world.x);
        let w_up_after = |yaw: f64| {
            let b_in_tool = tool_down(yaw).transpose() * blk.rot;
            (g1 * b_in_tool).col(iw).dot(nb) > 0.0
        };
        if step.any_sign {
            // Either end may come up: take the tool yaw that moves the arm least
            // from here to the pick and on to the bracket.
            let cost = |yaw: f64| -> f64 {
                let pick = Pose::new(
                    tool_down(yaw),
                    DVec3::new(blk.center.x, blk.center.y, blk.top_z()),
                );
                let Ok(q1) = self.ur.ik_nearest(&w.flange_for_tcp(&pick), &self.q) else {
                    return f64::INFINITY;
                };
                let b_in_tool = tool_down(yaw).transpose() * blk.rot;
                let _ = b_in_tool;
                let tcp1 = Pose::new(g1, corner + na * eu + nb * (ew / 2.0));
                let Ok(q2) = self.ur.ik_nearest(&w.flange_for_tcp(&tcp1), &q1) else {
                    return f64::INFINITY;
                };
                crate::kinematics::weighted_distance(&q1, &self.q).0
                    + crate::kinematics::weighted_distance(&q2, &q1).0
            };
            if cost(yaw + PI) < cost(yaw) {
                yaw += PI;
            }
        } else if w_up_after(yaw) != step.to.positive {
            yaw += PI;
        }
        let yaw = crate::math::wrap_pi(yaw);
        let name = blk.type_name.clone();
        self.pick(
            b,
            yaw,
            format!(
                "Pick block #{b} ({name}) from the tray at ({:.1}, {:.1}) mm by its top face ({} up), its {} axis along the tool x, for re-orientation {label}",
                blk.center.x * MM_PER_M,
                blk.center.y * MM_PER_M,
                step.from.axis.as_str(),
                step.about.as_str(),
            ),
        )?;
        // Into the V: bottom face on face A, a release gap off face B.
        let gap = self.mm(w.bracket.release_gap_mm);
        let approach = self.mm(w.motion.approach_height_mm);
        let pre = self.mm(w.motion.precontact_mm);
        self.begin(
            StepKind::BracketPlace,
            Some(b),
            format!(
                "Put block #{b} into the bracket with its {} axis along the groove, tool tilted 45 deg; descend along the slope until contact, release",
                step.about.as_str()
            ),
        );
        let c1 = corner + na * (eu / 2.0) + nb * (ew / 2.0 + gap);
        let tcp1 = Pose::new(g1, c1 + na * (eu / 2.0));
        // Come in along the slope from beyond the end of the faces: a joint move
        // that ends next to a face would swing the block into it.
        let clear = approach / 2.0 + self.mm(w.bracket.face_length_mm);
        // From above, then down the slope's line: the swing of the joint move stays
        // clear of the bracket.
        self.movej(
            "above the bracket, high",
            Pose::new(g1, tcp1.pos + na * clear + DVec3::Z * approach),
        )?;
        self.movel("above the bracket", Pose::new(g1, tcp1.pos + na * clear))?;
        self.movel("pre-contact", Pose::new(g1, tcp1.pos + na * pre))?;
        self.guarded("descend onto bracket face A", tcp1, None)?;
        // Released, it slides down face A into the corner.
        let (_, off) = self.held.expect("held");
        let r1 = (tcp1 * off).rot;
        let c2 = corner + na * (eu / 2.0) + nb * (ew / 2.0);
        self.release(Some(Pose::new(r1, c2)));
        self.push(Op::Wait {
            seconds: w.suction.release_wait_s,
        });
        self.movel("retreat", Pose::new(g1, tcp1.pos + na * clear))?;
        // Up before turning the tool the other way: the joint move between the two
        // tilts would otherwise sweep the cup over the block.
        self.movel(
            "up",
            Pose::new(g1, tcp1.pos + na * clear + DVec3::Z * approach),
        )?;
        // Regrasp on the face that points up the other slope (+n_b).
        self.begin(
            StepKind::BracketRegrasp,
            Some(b),
            format!(
                "Regrasp block #{b} in the bracket on its {}-face (tool tilted 45 deg the other way); descend until contact, vacuum on, lift out",
                step.to.axis.as_str()
            ),
        );
        let g2 = DMat3::from_cols(gx, (-nb).cross(gx), -nb);
        let tcp2 = Pose::new(g2, c2 + nb * (ew / 2.0));
        self.movej(
            "above the regrasp face, high",
            Pose::new(g2, tcp2.pos + nb * clear + DVec3::Z * approach),
        )?;
        self.movel(
            "above the regrasp face",
            Pose::new(g2, tcp2.pos + nb * clear),
        )?;
        self.movel("pre-contact", Pose::new(g2, tcp2.pos + nb * pre))?;
        self.guarded("descend onto the face", tcp2, Some(b))?;
        self.grip(b);
        self.push(Op::Wait {
            seconds: w.suction.grip_wait_s,
        });
        self.movel("lift out", Pose::new(g2, tcp2.pos + nb * clear))?;
        self.movel(
            "up",
            Pose::new(g2, tcp2.pos + nb * clear + DVec3::Z * approach),
        )?;
        // Back to the tray, upright on w, in a free spot near where it came from.
        let mut yaw3 = gx.y.atan2(gx.x);
        let (_, off) = self.held.expect("held");
        let r3 = tool_down(yaw3) * off.rot;
        let probe = Phys {
            rot: r3,
            ..blk.clone()
        };
        let spot = self.free_spot(b, &probe, blk.center).ok_or_else(|| {
            self.fail(
                "tray place",
                format!("no free spot in the tray for block #{b}"),
            )
        })?;
        let center = DVec3::new(spot[0], spot[1], w.tray_floor_z() + probe.half_vertical());
        let period = symmetry_period(blk.shape, blk.ext, step.to.axis);
        let put_tcp = Pose::new(tool_down(yaw3), center + DVec3::Z * probe.half_vertical());
        yaw3 += self.best_yaw_offset(period, None, Some((&put_tcp, b)));
        self.put_down(
            StepKind::TrayPlace,
            center,
            yaw3,
            format!(
                "Put block #{b} back in the tray at ({:.1}, {:.1}) mm, now {} up; descend until contact, release",
                center.x * MM_PER_M,
                center.y * MM_PER_M,
                step.to.axis.as_str()
            ),
        )?;
        Ok(())
    }

    /// A spot (x, y) in the tray where `probe` (its rotation) fits with room for the
    /// gripper around it, nearest `near`; `None` if the tray is full.
    fn free_spot(&self, b: usize, probe: &Phys, near: DVec3) -> Option<[f64; 2]> {
        let w = self.w;
        let others: Vec<Outline> = self
            .blocks
            .iter()
            .enumerate()
            .filter(|(i, o)| *i != b && w.in_tray(o.center, -0.05))
            .map(|(_, o)| Outline::of(o.shape, o.ext, &o.rot, o.center))
            .collect();
        let shape = Outline::of(probe.shape, probe.ext, &probe.rot, DVec3::ZERO);
        // Room for the gripper body first; a tighter fit if the tray is crowded.
        let roomy = self.mm(w.tool.body_radius_mm + w.safety.min_clearance_mm);
        spot_in_tray(w, &shape, &others, near, &[roomy, 0.015, 0.005])
    }
}

/// The point (x, y) nearest `near` on a 5 mm grid where `probe` (an outline about
/// the origin) lies inside the tray (with its margin) at least `gaps[k]` from every
/// outline of `others`, trying the gaps in order.
pub fn spot_in_tray(
    w: &Workcell,
    probe: &Outline,
    others: &[Outline],
    near: DVec3,
    gaps: &[f64],
) -> Option<[f64; 2]> {
    let h = probe.half_extents();
    let c0 = probe.centroid();
    let (lo, hi) = w.tray_bounds(w.tray.margin_mm / MM_PER_M);
    let step = 0.005;
    for &gap in gaps {
        let mut best: Option<(f64, [f64; 2])> = None;
        let mut x = lo[0] + h.x;
        while x <= hi[0] - h.x + 1e-12 {
            let mut y = lo[1] + h.y;
            while y <= hi[1] - h.y + 1e-12 {
                let d = (x - near.x).hypot(y - near.y);
                if best.is_none_or(|(bd, _)| d < bd) {
                    let moved = probe.translated(glam::DVec2::new(x, y) - c0);
                    if others.iter().all(|o| moved.gap(o) >= gap) {
                        best = Some((d, [x - c0.x, y - c0.y]));
                    }
                }
                y += step;
            }
            x += step;
        }
        if let Some((_, p)) = best {
            return Some(p);
        }
    }
    None
}

/// The turn about the vertical (rad) that maps a block with `up` vertical onto
/// itself: a half turn for a rectangle, a quarter for a square, an eighth (any,
/// sampled) for an upright cylinder.
pub fn symmetry_period(shape: Shape, ext: DVec3, up: Axis) -> f64 {
    if shape == Shape::Cylinder && up == Axis::Z {
        return PI / 4.0;
    }
    let u = axis_index(up);
    let h: Vec<f64> = (0..3).filter(|&i| i != u).map(|i| ext[i]).collect();
    if shape == Shape::Cuboid && (h[0] - h[1]).abs() < crate::orient::EQUAL_EXTENT_M {
        FRAC_PI_2
    } else {
        PI
    }
}

/// Turn (rad) about the vertical that takes `cur` to `want` up to the block's
/// symmetry about its vertical axis, the smallest such; both must have the same
/// axis up (or axes of equal extent).
pub fn yaw_turn(shape: Shape, ext: DVec3, cur: &DMat3, want: &DMat3) -> f64 {
    if shape == Shape::Cylinder {
        return 0.0;
    }
    // A horizontal type axis of the current pose and where the target has it.
    let up = axis_index(up_of(cur).axis);
    let h = (0..3).find(|&i| i != up).expect("two horizontal axes");
    let other = 3 - up - h;
    let a = cur.col(h);
    // The target's axis with that extent that is horizontal (equal extents may swap).
    let want_up = axis_index(up_of(want).axis);
    let candidates: Vec<usize> = (0..3)
        .filter(|&j| j != want_up && (ext[j] - ext[h]).abs() < crate::orient::EQUAL_EXTENT_M)
        .collect();
    let period = if (ext[h] - ext[other]).abs() < crate::orient::EQUAL_EXTENT_M {
        FRAC_PI_2
    } else {
        PI
    };
    let mut best = f64::INFINITY;
    for j in candidates {
        let t = want.col(j);
        let d = wrap_period(t.y.atan2(t.x) - a.y.atan2(a.x), period);
        if d.abs() < best.abs() {
            best = d;
        }
    }
    if best.is_finite() { best } else { 0.0 }
}

/// Plans the assembly of `design` (dropped: z set; `assignments` from
/// `match_inventory`) from the blocks in `scene`.
///
/// The stages, in order: read the tray (`tray_blocks`), check the build order
/// (`build_order`), give each design block a tray block (`assign_blocks`),
/// re-orient the blocks that lie wrong (`Builder::reorient_blocks`), pick and
/// place each block (`Builder::assemble_block`), optionally reset the workcell
/// (`Builder::reset_workcell`), and describe the blocks for the plan
/// (`plan_blocks`).
pub fn plan_assembly(
    design: &Design,
    assignments: &[Assignment],
    set: &BlockSet,
    scene: &Scene,
    w: &Workcell,
    opts: &PlanOptions,
) -> Result<Plan, PlanError> {
    let ur = w.ur();
    let lim = BracketLimits {
        min_face: w.suction.min_face_mm / MM_PER_M,
        face_length: w.bracket.face_length_mm / MM_PER_M,
        support_margin: 0.005,
    };
    let blocks = tray_blocks(scene, set)?;
    let targets = design_targets(design, assignments, w);
    let order = build_order(opts.order.as_deref(), design.blocks.len())?;
    let chosen = assign_blocks(
        design,
        assignments,
        &blocks,
        &targets,
        &lim,
        opts.reorient_penalty_m,
    )?;
    let start = opts.start_joints.unwrap_or_else(|| w.home());
    let mut bld = Builder {
        w,
        ur,
        q: start,
        tcp: w.tcp_of(&start),
        blocks,
        held: None,
        steps: Vec::new(),
        provisional: false,
    };
    bld.begin(
        StepKind::Home,
        None,
        "Move to the home configuration".into(),
    );
    bld.movej_joints("home", w.home());
    let any = bld.reorient_blocks(design, &chosen)?;
    for &i in &order {
        bld.assemble_block(design, i, chosen.block[i], targets[i])?;
    }
    bld.begin(
        StepKind::Home,
        None,
        "Return to the home configuration".into(),
    );
    bld.movej_joints("home", w.home());
    if opts.reset {
        bld.reset_workcell()?;
    }
    let blocks_out = plan_blocks(design, set, scene, &chosen, &targets, &bld.blocks);
    let mut notes = scene.notes.clone();
    if any {
        notes.push("steps after the capture are provisional: re-perceive and re-plan them".into());
    }
    Ok(Plan {
        format: PLAN_FORMAT.into(),
        design_name: design.name.clone(),
        workcell: w.clone(),
        start_joints_deg: to_deg(&start),
        blocks: blocks_out,
        steps: bld.steps,
        notes,
    })
}

/// Stage 1: the physical blocks, everything on the tray, with the shape and
/// extents of their type. A scene block of a type the set lacks is an error, since
/// the planner cannot know its size.
fn tray_blocks(scene: &Scene, set: &BlockSet) -> Result<Vec<Phys>, PlanError> {
    let mut blocks: Vec<Phys> = Vec::with_capacity(scene.blocks.len());
    for s in &scene.blocks {
        let t = set.get(&s.type_name).ok_or_else(|| {
            err(
                format!("scene block {}", s.id),
                format!("unknown type {:?}", s.type_name),
            )
        })?;
        blocks.push(Phys {
            type_name: s.type_name.clone(),
            shape: t.shape,
            ext: type_extents(t),
            rot: s.rotation(),
            center: s.center(),
        });
    }
    Ok(blocks)
}

/// Stage 2: the build order as design indices. `None` is the design's own order;
/// a given order must name each of the `n` design blocks exactly once, or some
/// block would be built twice or never.
fn build_order(order: Option<&[usize]>, n: usize) -> Result<Vec<usize>, PlanError> {
    let Some(o) = order else {
        return Ok((0..n).collect());
    };
    let mut seen = vec![false; n];
    for &i in o {
        if i >= n || std::mem::replace(&mut seen[i], true) {
            return Err(err(
                "the build order",
                format!(
                    "{o:?} is not an order of the design's {n} blocks (each index 0..{n} once)"
                ),
            ));
        }
    }
    if o.len() != n {
        return Err(err(
            "the build order",
            format!("{} indices for a design of {n} blocks", o.len()),
        ));
    }
    Ok(o.to_vec())
}

/// Which tray block builds which design block, and how it gets re-oriented.
#[derive(Clone, Debug)]
struct BlockChoice {
    /// Per design block: the index of its tray block.
    block: Vec<usize>,
    /// Per design block: the bracket steps that turn its tray block to the
    /// design's up axis (empty when it already lies right).
    chain: Vec<Vec<BracketStep>>,
}

/// Stage 3: the assignment. Per block type, each design block gets a distinct
/// tray block of that type, minimising travel plus `reorient_penalty_m` per
/// bracket step (Hungarian method), so that a block already lying right wins over
/// a slightly closer one that needs the bracket. Too few tray blocks of a type is
/// an error with `missing_blocks` set (perception may have missed them); a chosen
/// block that cannot be re-oriented at all is an error naming the design block.
fn assign_blocks(
    design: &Design,
    assignments: &[Assignment],
    blocks: &[Phys],
    targets: &[(DMat3, DVec3)],
    lim: &BracketLimits,
    reorient_penalty_m: f64,
) -> Result<BlockChoice, PlanError> {
    let n = design.blocks.len();
    let mut chosen: Vec<usize> = vec![usize::MAX; n];
    let mut chains: Vec<Vec<BracketStep>> = vec![Vec::new(); n];
    let mut types: Vec<&str> = assignments.iter().map(|a| a.type_name.as_str()).collect();
    types.sort();
    types.dedup();
    for ty in types {
        let rows: Vec<usize> = (0..n).filter(|&i| assignments[i].type_name == ty).collect();
        let cols: Vec<usize> = (0..blocks.len())
            .filter(|&j| blocks[j].type_name == ty)
            .collect();
        if cols.len() < rows.len() {
            let names: Vec<String> = rows
                .iter()
                .map(|&i| format!("{:?}", design.blocks[i].name))
                .collect();
            return Err(PlanError {
                missing_blocks: true,
                ..err(
                    format!("block type {ty:?}"),
                    format!(
                        "the design needs {} ({}) but the scene has {}",
                        rows.len(),
                        names.join(", "),
                        cols.len()
                    ),
                )
            });
        }
        let mut cost = vec![vec![0.0; cols.len()]; rows.len()];
        let mut chain_of = vec![vec![None; cols.len()]; rows.len()];
        for (ri, &i) in rows.iter().enumerate() {
            for (ci, &j) in cols.iter().enumerate() {
                let bj = &blocks[j];
                let goal = assignments[i].up_axis;
                let c = plan_reorientation(bj.shape, bj.ext, up_of(&bj.rot), goal, None, lim);
                let travel = (bj.center - targets[i].1).length();
                // A block that cannot be turned right is only chosen when there is
                // no other; it is then reported below.
                cost[ri][ci] = match &c {
                    Ok(ch) => travel + reorient_penalty_m * ch.len() as f64,
                    Err(_) => 1e6 + travel,
                };
                chain_of[ri][ci] = Some(c);
            }
        }
        let a = min_cost_assignment(&cost);
        for (ri, &ci) in a.iter().enumerate() {
            let i = rows[ri];
            chosen[i] = cols[ci];
            match chain_of[ri][ci].take().expect("computed") {
                Ok(ch) => chains[i] = ch,
                Err(e) => {
                    return Err(err(
                        format!("design block {:?} (index {i})", design.blocks[i].name),
                        format!("block #{} cannot be re-oriented: {e}", cols[ci]),
                    ));
                }
            }
        }
    }
    Ok(BlockChoice {
        block: chosen,
        chain: chains,
    })
}

/// Stage 7: the plan's description of every tray block: where it starts, which
/// design block it builds (if any), where it ends (`placed`: the block poses at
/// the end of the steps) and how many bracket steps it goes through.
fn plan_blocks(
    design: &Design,
    set: &BlockSet,
    scene: &Scene,
    chosen: &BlockChoice,
    targets: &[(DMat3, DVec3)],
    placed: &[Phys],
) -> Vec<PlanBlock> {
    scene
        .blocks
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let t = set.get(&s.type_name).expect("checked");
            let di = chosen.block.iter().position(|&c| c == j);
            PlanBlock {
                index: j,
                scene_id: s.id,
                type_name: s.type_name.clone(),
                shape: t.shape,
                extents_mm: (type_extents(t) * MM_PER_M).to_array(),
                start: Pose::new(s.rotation(), s.center()).to_spec(),
                design_index: di,
                design_name: di.map(|i| design.blocks[i].name.clone()),
                target: di.map(|i| Pose::new(placed[j].rot, targets[i].1).to_spec()),
                reorient_steps: di.map(|i| chosen.chain[i].len()).unwrap_or(0),
            }
        })
        .collect()
}

impl Builder<'_> {
    /// Stage 4: the re-orientation. Runs the bracket cycles of every design block
    /// (in design order), then, if there were any, one capture: the blocks put back
    /// on the tray land only roughly where predicted, so every later step is
    /// marked provisional for the executor to re-perceive and re-plan. Returns
    /// whether any cycle ran.
    fn reorient_blocks(
        &mut self,
        design: &Design,
        chosen: &BlockChoice,
    ) -> Result<bool, PlanError> {
        let mut any = false;
        for (i, chain) in chosen.chain.iter().enumerate() {
            let b = chosen.block[i];
            let total = chain.len();
            for (k, step) in chain.iter().enumerate() {
                let label = format!(
                    "{}/{total} for design block {:?} ({} up to {} up)",
                    k + 1,
                    design.blocks[i].name,
                    step.from.axis.as_str(),
                    step.to.axis.as_str()
                );
                self.bracket_cycle(b, step, &label)?;
                any = true;
            }
        }
        if any {
            self.begin(
                StepKind::Perceive,
                None,
                "Move to the capture pose and take a new top-down image of the tray; the steps below use the predicted poses and are re-planned from the new detections".into(),
            );
            self.movej("capture pose", self.w.capture_tcp())?;
            self.push(Op::Capture {
                label: "after re-orientation".into(),
            });
            self.provisional = true;
        }
        Ok(any)
    }

    /// Stage 5, for one design block `i` built from tray block `b`: pick it by its
    /// top face, carry it, turn it by the smallest yaw its symmetry allows, and put
    /// it down at `target` (design rotation and centre).
    fn assemble_block(
        &mut self,
        design: &Design,
        i: usize,
        b: usize,
        target: (DMat3, DVec3),
    ) -> Result<(), PlanError> {
        let w = self.w;
        let (want_rot0, center) = target;
        let blk = self.blocks[b].clone();
        // The design's rotation, re-expressed with the block's actual up axis when
        // axes of equal extent allow it (a cube, a square post).
        let d = &design.blocks[i];
        let up_now = up_of(&blk.rot).axis;
        let want_rot = match target_axes(blk.shape, blk.ext, &d.dimensions, up_now) {
            Some(ax) => frame_from_axes(ax, d.yaw_rad() + w.build_area.yaw_deg.to_radians()),
            None => want_rot0,
        };
        let turn = yaw_turn(blk.shape, blk.ext, &blk.rot, &want_rot);
        let up = axis_index(up_now);
        let h = (0..3).find(|&k| k != up).expect("horizontal axis");
        let a = blk.rot.col(h);
        let yaw_pick = if blk.shape == Shape::Cylinder {
            0.0
        } else {
            wrap_period(a.y.atan2(a.x), PI)
        };
        // The block looks the same turned by its symmetry period: turn the tool so
        // the camera housing stays clear of tall neighbours at both ends.
        let period = symmetry_period(blk.shape, blk.ext, up_now);
        let pick_tcp = Pose::new(
            tool_down(yaw_pick),
            DVec3::new(blk.center.x, blk.center.y, blk.top_z()),
        );
        let place_tcp = Pose::new(
            tool_down(yaw_pick + turn),
            center + DVec3::Z * blk.half_vertical(),
        );
        let extra = self.best_yaw_offset(period, Some((&pick_tcp, b)), Some((&place_tcp, b)));
        let yaw_pick = crate::math::wrap_pi(yaw_pick + extra);
        self.pick(
            b,
            yaw_pick,
            format!(
                "Pick block #{b} ({}) for design block {i} {:?} from the tray at ({:.1}, {:.1}, {:.1}) mm by its top face; descend until {} N, vacuum on, lift",
                blk.type_name,
                d.name,
                blk.center.x * MM_PER_M,
                blk.center.y * MM_PER_M,
                blk.center.z * MM_PER_M,
                w.force_threshold_n
            ),
        )?;
        let yaw_place = yaw_pick + turn;
        let placed = self.put_down(
            StepKind::Place,
            center,
            yaw_place,
            format!(
                "Place block #{b} as design block {i} {:?} at design ({:.1}, {:.1}, {:.1}) mm, yaw {:.1} deg (tool turned {:.1} deg): approach {} mm above, descend until {} N, release, retreat",
                d.name,
                d.position.x,
                d.position.y,
                d.z(),
                d.yaw,
                turn.to_degrees(),
                w.motion.approach_height_mm,
                w.force_threshold_n
            ),
        )?;
        // The placed block must sit as designed (same space occupied).
        debug_assert!((placed.pos - center).length() < 1e-9);
        Ok(())
    }

    /// Stage 6 (optional): the reset. Captures the end state for the record, then
    /// presses the tilt plate's lever so the structure slides back into the tray
    /// for the next run, and returns home.
    fn reset_workcell(&mut self) -> Result<(), PlanError> {
        let w = self.w;
        self.begin(
            StepKind::Reset,
            None,
            format!(
                "Reset: take an image of the end state, then press the tilt plate's lever down {} mm so the structure slides into the tray",
                w.tilt_plate.press_depth_mm
            ),
        );
        self.movej("capture pose", w.capture_tcp())?;
        self.push(Op::Capture {
            label: "end state".into(),
        });
        let p = DVec3::from_array(w.tilt_plate.press_point_mm) / MM_PER_M;
        let press = Pose::new(tool_down(0.0), p);
        let approach = w.motion.approach_height_mm / MM_PER_M;
        self.movej(
            "above the lever",
            Pose::new(press.rot, p + DVec3::Z * approach),
        )?;
        self.guarded("onto the lever", press, None)?;
        self.movel(
            "press",
            Pose::new(
                press.rot,
                p - DVec3::Z * (w.tilt_plate.press_depth_mm / MM_PER_M),
            ),
        )?;
        self.push(Op::TiltPlate);
        self.push(Op::Wait { seconds: 1.0 });
        self.movel(
            "release the lever",
            Pose::new(press.rot, p + DVec3::Z * approach),
        )?;
        self.movej_joints("home", w.home());
        Ok(())
    }
}

/// The blocks' poses at the end of the plan's steps (as planned): type-frame
/// rotation and centre, for every plan block.
pub fn final_poses(plan: &Plan) -> Vec<Pose> {
    final_poses_until(plan, usize::MAX)
}

/// The blocks' poses (as planned) before step `n`.
pub fn final_poses_until(plan: &Plan, n: usize) -> Vec<Pose> {
    let mut poses: Vec<Pose> = plan.blocks.iter().map(|b| b.start.to_pose()).collect();
    for s in plan.steps.iter().take_while(|s| s.n < n) {
        for op in &s.ops {
            if let Op::Release { block, rest } = op {
                poses[*block] = rest.to_pose();
            }
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;
    use blox_core::match_inventory;

    /// Two 25x25x50 posts and a cube, standing, as a design.
    fn posts_and_cube() -> (Design, Vec<Assignment>) {
        let d = Design::from_json_str(
            r#"[
            {"name": "post A", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 50},
             "color": [0.8, 0.2, 0.2, 1], "position": {"x": 0, "y": 0}, "yaw": 0},
            {"name": "post B", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 50},
             "color": [0.8, 0.2, 0.2, 1], "position": {"x": 60, "y": 0}, "yaw": 0},
            {"name": "cube", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25},
             "color": [0.2, 0.2, 0.8, 1], "position": {"x": 30, "y": 0}, "yaw": 0}
        ]"#,
            "posts_and_cube",
        )
        .unwrap();
        let a = match_inventory(&d, &BlockSet::printed()).unwrap();
        (d, a)
    }

    /// A tray block of `type_name` lying with its type's z up, centred at `at` (m).
    fn tray_block(set: &BlockSet, type_name: &str, at: DVec3) -> Phys {
        let t = set.get(type_name).unwrap();
        Phys {
            type_name: type_name.into(),
            shape: t.shape,
            ext: type_extents(t),
            rot: DMat3::IDENTITY,
            center: at,
        }
    }

    fn limits() -> BracketLimits {
        let w = Workcell::default();
        BracketLimits {
            min_face: w.suction.min_face_mm / MM_PER_M,
            face_length: w.bracket.face_length_mm / MM_PER_M,
            support_margin: 0.005,
        }
    }

    #[test]
    fn the_build_order_must_name_each_design_block_once() {
        assert_eq!(build_order(None, 3).unwrap(), vec![0, 1, 2]);
        assert_eq!(build_order(Some(&[2, 0, 1]), 3).unwrap(), vec![2, 0, 1]);
        for bad in [&[0, 0, 1][..], &[0, 1, 3], &[0, 1], &[0, 1, 2, 0]] {
            let e = build_order(Some(bad), 3).unwrap_err();
            assert_eq!(e.what, "the build order", "{bad:?}");
            assert!(!e.missing_blocks);
        }
    }

    #[test]
    fn the_assignment_gives_each_design_block_a_distinct_block_of_its_type() {
        let set = BlockSet::printed();
        let (d, a) = posts_and_cube();
        let targets = design_targets(&d, &a, &Workcell::default());
        let post = a[0].type_name.as_str();
        let cube = a[2].type_name.as_str();
        // Tray blocks in scrambled order, the cube among the posts; a spare post.
        let far = DVec3::new(0.3, 0.3, 0.0);
        let blocks = vec![
            tray_block(&set, post, far),
            tray_block(&set, cube, far),
            tray_block(&set, post, targets[1].1),
            tray_block(&set, post, targets[0].1),
        ];
        let c = assign_blocks(&d, &a, &blocks, &targets, &limits(), 0.5).unwrap();
        let mut used = c.block.clone();
        used.sort();
        used.dedup();
        assert_eq!(used.len(), 3, "distinct blocks: {:?}", c.block);
        for (i, &b) in c.block.iter().enumerate() {
            assert_eq!(blocks[b].type_name, a[i].type_name, "design block {i}");
        }
        // Standing already and right under their targets: the nearest posts win.
        assert_eq!(c.block, vec![3, 2, 1]);
        assert!(c.chain.iter().all(|ch| ch.is_empty()));
    }

    #[test]
    fn the_assignment_refuses_a_tray_short_of_a_type() {
        let set = BlockSet::printed();
        let (d, a) = posts_and_cube();
        let targets = design_targets(&d, &a, &Workcell::default());
        let blocks = vec![
            tray_block(&set, &a[0].type_name, DVec3::ZERO),
            tray_block(&set, &a[2].type_name, DVec3::ZERO),
        ];
        let e = assign_blocks(&d, &a, &blocks, &targets, &limits(), 0.5).unwrap_err();
        assert!(e.missing_blocks, "{e}");
        assert!(e.message.contains("\"post A\", \"post B\""), "{e}");
    }

    #[test]
    fn the_assignment_prefers_a_block_that_needs_no_bracket() {
        let set = BlockSet::printed();
        let (d, a) = posts_and_cube();
        let targets = design_targets(&d, &a, &Workcell::default());
        let post = a[0].type_name.as_str();
        // A post lying on its side right at post A's target, one standing 10 cm off.
        let mut lying = tray_block(&set, post, targets[0].1);
        lying.rot = DMat3::from_rotation_y(FRAC_PI_2);
        let blocks = vec![
            lying,
            tray_block(&set, post, targets[0].1 + DVec3::X * 0.1),
            tray_block(&set, &a[2].type_name, targets[2].1),
        ];
        let d2 = Design {
            blocks: d.blocks[..1].to_vec(),
            ..d.clone()
        };
        let c = assign_blocks(&d2, &a[..1], &blocks, &targets, &limits(), 0.5).unwrap();
        assert_eq!(c.block, vec![1]);
        assert!(c.chain[0].is_empty());
        // Without the penalty the nearer, lying one wins and needs bracket steps.
        let c = assign_blocks(&d2, &a[..1], &blocks, &targets, &limits(), 0.0).unwrap();
        assert_eq!(c.block, vec![0]);
        assert!(!c.chain[0].is_empty());
    }
}
