//! Re-orientation with the 90-degree bracket: which bracket steps turn a block from
//! the axis it lies on to the axis the design wants up.
//!
//! A suction cup holds a block by its top face, so one bracket step tips it by 90
//! degrees: the block (top face `u` held) goes into the V groove with one horizontal
//! axis `r` along the groove, is released, and is regrasped on the face whose
//! normal `w` (the third axis) now points up the other slope; back upright, `w` is
//! up. Which sign of `w` ends up comes from which way round the block was picked
//! (the tool yaw), so one step reaches any axis other than +-u, and turning a block
//! upside down (u to -u) takes two. The printed blocks are symmetric, so the planner
//! asks for an axis, not a sign, and never needs more than one step unless a face
//! is too small for the cup or the block too long for the bracket; the search
//! below is general and chains steps where one is not enough.

use crate::error::BracketError;
use crate::scene::{axis_index, axis_of_index};
use blox_core::{Axis, Shape};
use glam::{DMat3, DVec3};
use serde::Serialize;
use std::collections::VecDeque;

/// Two extents closer than this (m) make their axes interchangeable.
pub const EQUAL_EXTENT_M: f64 = 0.5e-3;

/// A type axis with a sign, pointing up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct SignedAxis {
    pub axis: Axis,
    pub positive: bool,
}

impl SignedAxis {
    pub fn vector(&self) -> DVec3 {
        let mut v = DVec3::ZERO;
        v[axis_index(self.axis)] = if self.positive { 1.0 } else { -1.0 };
        v
    }
}

/// The type axis (and sign) of `rot` (type frame in the world) closest to world up.
pub fn up_of(rot: &DMat3) -> SignedAxis {
    let z = [rot.x_axis.z, rot.y_axis.z, rot.z_axis.z];
    let i = (0..3)
        .max_by(|&a, &b| z[a].abs().total_cmp(&z[b].abs()))
        .expect("three axes");
    SignedAxis {
        axis: axis_of_index(i),
        positive: z[i] > 0.0,
    }
}

/// One bracket step: the type axis along the groove, and the up axis afterwards.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BracketStep {
    /// Held (up) before the step.
    pub from: SignedAxis,
    /// Along the groove line.
    pub about: Axis,
    /// Up after the step.
    pub to: SignedAxis,
    /// Which end of `to` comes up does not matter (symmetric goal).
    pub any_sign: bool,
}

/// What limits a bracket step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BracketLimits {
    /// Smallest face side the cup seals on (m).
    pub min_face: f64,
    /// Length of each bracket face up its slope (m): the block's centre of mass must
    /// lie over the face it rests on (with `support_margin`).
    pub face_length: f64,
    pub support_margin: f64,
}

/// Why a block cannot be re-oriented: every bracket step tried from `from` up, and
/// why each was refused (`x up to y up: its y-face is too small for the cup`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("no bracket steps turn it from {} up to {} up ({})", .from.as_str(), .to.as_str(), .reasons.join("; "))]
pub struct ReorientError {
    pub from: Axis,
    pub to: Axis,
    pub reasons: Vec<String>,
}

/// Can the cup seal on the face whose normal is `n`?
fn face_ok(shape: Shape, ext: DVec3, n: Axis, min_face: f64) -> bool {
    match shape {
        // End faces are discs; the curved side of a lying cylinder is held along its
        // top line, which a cup as wide as the diameter seals on.
        Shape::Cylinder => ext.x >= min_face,
        Shape::Cuboid => {
            let sides: Vec<f64> = (0..3)
                .filter(|&i| i != axis_index(n))
                .map(|i| ext[i])
                .collect();
            sides[0].min(sides[1]) >= min_face
        }
    }
}

/// Whether one step from up axis `u` about `r` (new up `w`) is feasible, else why not.
pub fn step_feasible(
    shape: Shape,
    ext: DVec3,
    u: Axis,
    r: Axis,
    w: Axis,
    lim: &BracketLimits,
) -> Result<(), BracketError> {
    if shape == Shape::Cylinder && r == Axis::Z {
        return Err(BracketError::CylinderAboutAxis);
    }
    if !face_ok(shape, ext, u, lim.min_face) {
        return Err(BracketError::FaceTooSmall(u));
    }
    if !face_ok(shape, ext, w, lim.min_face) {
        return Err(BracketError::FaceTooSmall(w));
    }
    // It rests on face A along w: its centre must lie over the face.
    if ext[axis_index(w)] / 2.0 > lim.face_length - lim.support_margin {
        return Err(BracketError::TooLong {
            length_mm: ext[axis_index(w)] * 1e3,
            axis: w,
            face_mm: lim.face_length * 1e3,
        });
    }
    Ok(())
}

/// The shortest chain of bracket steps from `current` up to an up axis `goal`
/// (any sign unless `signed`). Empty when the block already lies right.
pub fn plan_reorientation(
    shape: Shape,
    ext: DVec3,
    current: SignedAxis,
    goal: Axis,
    signed: Option<bool>,
    lim: &BracketLimits,
) -> Result<Vec<BracketStep>, ReorientError> {
    // Axes of equal extent are interchangeable on a symmetric cuboid (a cube needs
    // no step whichever face is up).
    let same = |a: Axis, b: Axis| {
        a == b
            || (shape == Shape::Cuboid
                && signed.is_none()
                && (ext[axis_index(a)] - ext[axis_index(b)]).abs() < EQUAL_EXTENT_M)
    };
    let done = |s: &SignedAxis| same(s.axis, goal) && signed.is_none_or(|p| p == s.positive);
    if done(&current) {
        return Ok(Vec::new());
    }
    // Breadth-first over the 6 signed up axes.
    let mut prev: Vec<(SignedAxis, BracketStep)> = Vec::new();
    let mut seen = vec![current];
    let mut queue = VecDeque::from([current]);
    let mut reasons: Vec<String> = Vec::new();
    while let Some(s) = queue.pop_front() {
        for w in [Axis::X, Axis::Y, Axis::Z] {
            if w == s.axis {
                continue;
            }
            let r = [Axis::X, Axis::Y, Axis::Z]
                .into_iter()
                .find(|a| *a != w && *a != s.axis)
                .expect("a third axis");
            if let Err(why) = step_feasible(shape, ext, s.axis, r, w, lim) {
                reasons.push(format!(
                    "{} up to {} up: {why}",
                    s.axis.as_str(),
                    w.as_str()
                ));
                continue;
            }
            for positive in [true, false] {
                let t = SignedAxis { axis: w, positive };
                if seen.contains(&t) {
                    continue;
                }
                seen.push(t);
                prev.push((
                    t,
                    BracketStep {
                        from: s,
                        about: r,
                        to: t,
                        any_sign: signed.is_none(),
                    },
                ));
                if done(&t) {
                    let mut chain = vec![prev.last().expect("just pushed").1];
                    while chain[0].from != current {
                        let f = chain[0].from;
                        let step = prev.iter().find(|(t, _)| *t == f).expect("reached").1;
                        chain.insert(0, step);
                    }
                    return Ok(chain);
                }
                queue.push_back(t);
            }
        }
    }
    reasons.dedup();
    Err(ReorientError {
        from: current.axis,
        to: goal,
        reasons,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> BracketLimits {
        BracketLimits {
            min_face: 0.016,
            face_length: 0.06,
            support_margin: 0.005,
        }
    }
    fn up(a: Axis, p: bool) -> SignedAxis {
        SignedAxis {
            axis: a,
            positive: p,
        }
    }

    #[test]
    fn one_step_for_any_other_axis_of_a_symmetric_block() {
        let ext = DVec3::new(0.1, 0.025, 0.025);
        let c = plan_reorientation(Shape::Cuboid, ext, up(Axis::Z, true), Axis::X, None, &lim())
            .unwrap();
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].about, Axis::Y);
        assert_eq!(c[0].to.axis, Axis::X);
        let none = plan_reorientation(
            Shape::Cuboid,
            ext,
            up(Axis::Z, false),
            Axis::Z,
            None,
            &lim(),
        )
        .unwrap();
        assert!(none.is_empty());
    }

    #[test]
    fn a_flip_takes_two_steps() {
        let ext = DVec3::new(0.09, 0.07, 0.02);
        let c = plan_reorientation(
            Shape::Cuboid,
            ext,
            up(Axis::Z, false),
            Axis::Z,
            Some(true),
            &lim(),
        )
        .unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[1].to, up(Axis::Z, true));
        assert_eq!(c[0].to, c[1].from);
    }

    #[test]
    fn a_small_face_forces_a_detour_or_a_refusal() {
        // A 90 x 70 x 20 plate: with a 22 mm cup its 20 mm-wide faces cannot be held.
        let mut l = lim();
        l.min_face = 0.022;
        let ext = DVec3::new(0.09, 0.07, 0.02);
        let e = plan_reorientation(Shape::Cuboid, ext, up(Axis::Z, true), Axis::X, None, &l)
            .unwrap_err();
        assert!(e.to_string().contains("too small for the cup"), "{e}");
        // A long bar that may not rest on its long side in the bracket still goes
        // via the other axis when that is allowed: x up from z up needs w = x, too
        // long for 40 mm faces; a chain cannot help either (x is always the last w).
        l.min_face = 0.016;
        l.face_length = 0.04;
        let bar = DVec3::new(0.1, 0.025, 0.025);
        let e = plan_reorientation(Shape::Cuboid, bar, up(Axis::Z, true), Axis::X, None, &l)
            .unwrap_err();
        assert!(e.to_string().contains("too long"), "{e}");
    }

    #[test]
    fn equal_extents_need_no_step() {
        let cube = DVec3::splat(0.025);
        let c = plan_reorientation(
            Shape::Cuboid,
            cube,
            up(Axis::X, true),
            Axis::Z,
            None,
            &lim(),
        )
        .unwrap();
        assert!(c.is_empty());
        let post = DVec3::new(0.025, 0.025, 0.05);
        let c = plan_reorientation(
            Shape::Cuboid,
            post,
            up(Axis::Y, true),
            Axis::X,
            None,
            &lim(),
        )
        .unwrap();
        assert!(c.is_empty());
        let c = plan_reorientation(
            Shape::Cuboid,
            post,
            up(Axis::Y, true),
            Axis::Z,
            None,
            &lim(),
        )
        .unwrap();
        assert_eq!(c.len(), 1);
    }

    #[test]
    fn lying_cylinders_stand_up_in_one_step() {
        let ext = DVec3::new(0.04, 0.04, 0.04);
        let c = plan_reorientation(
            Shape::Cylinder,
            ext,
            up(Axis::X, true),
            Axis::Z,
            None,
            &lim(),
        )
        .unwrap();
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].about, Axis::Y);
    }

    #[test]
    fn up_axis_of_a_frame() {
        let m = crate::scene::frame_from_axes([Axis::Y, Axis::Z, Axis::X], 0.4);
        assert_eq!(up_of(&m), up(Axis::X, true));
    }
}
