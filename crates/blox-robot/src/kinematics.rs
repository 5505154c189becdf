//! UR5e kinematics: forward kinematics from the standard DH parameters and the
//! closed-form inverse kinematics of UR arms (offset wrist, up to 8 solutions),
//! joint limits, the solution nearest the current joints, and singularity margins.
//!
//! Everything is SI (metres, radians) in the robot's base frame; the pose solved for
//! is the flange's (tool flange, frame 6). The tool's TCP offset is applied by the
//! caller ([`crate::workcell::Workcell::flange_for_tcp`]).
//!
//! The IK follows the usual derivation for UR arms (Hawkins, "Analytic inverse
//! kinematics for the Universal Robots UR-5/UR-10 arms", 2013): joint 1 from the
//! wrist centre's offset d4 from the arm plane (2 roots), joint 5 from the tool axis
//! (2 roots), joint 6 from the tool's x/y axes, then joints 2-4 as a planar 3R arm
//! (2 roots). OPW solvers do not apply: the wrist axes do not intersect.

use crate::math::{Pose, rot_x, rot_z, wrap_pi};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Standard DH parameters of a 6-axis UR arm (m, rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DhParams {
    pub d: [f64; 6],
    pub a: [f64; 6],
    pub alpha: [f64; 6],
}

impl DhParams {
    /// The UR5e's nominal parameters (Universal Robots' published DH table).
    pub const UR5E: DhParams = DhParams {
        d: [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996],
        a: [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0],
        alpha: [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0],
    };
}

/// A joint vector (rad).
pub type Joints = [f64; 6];

/// Below this |sin q5| the wrist is singular: joints 4 and 6 are aligned and only
/// their sum is determined.
pub const WRIST_SINGULAR_EPS: f64 = 1e-7;

/// One IK solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    /// Joint angles in (-pi, pi].
    pub q: Joints,
    /// Joint 6 was not determined by the pose (wrist singularity) and was taken from
    /// the hint; the solution still reaches the pose exactly.
    pub wrist_singular: bool,
}

/// Why a pose has no IK solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The wrist centre lies closer to the base axis than the shoulder offset d4:
    /// no joint-1 angle puts it in the arm plane (the shoulder singularity region).
    #[error(
        "the wrist centre is {:.1} mm from the base axis, inside the {:.1} mm shoulder offset (shoulder singularity)",
        radius_m * 1e3,
        d4_m * 1e3
    )]
    ShoulderSingularity { radius_m: f64, d4_m: f64 },
    /// The wrist is farther from (or closer to) the shoulder than the two links reach.
    #[error(
        "out of reach: the wrist is {:.1} mm from the shoulder, the arm spans {:.1}..{:.1} mm",
        distance_m * 1e3,
        min_m * 1e3,
        max_m * 1e3
    )]
    OutOfReach {
        distance_m: f64,
        min_m: f64,
        max_m: f64,
    },
    /// Solutions exist but none within the joint limits.
    #[error("all {solutions} inverse-kinematics solutions violate the joint limits")]
    JointLimits { solutions: usize },
    /// The pose has a non-finite component.
    #[error("the pose is not finite")]
    NotFinite,
}

/// Joint limits (rad), lower and upper per joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    pub lower: Joints,
    pub upper: Joints,
}

impl JointLimits {
    /// The UR5e's hardware limits: +-360 deg on every joint.
    pub const UR5E_HARDWARE: JointLimits = JointLimits {
        lower: [-TAU; 6],
        upper: [TAU; 6],
    };
    /// +-360 deg except the elbow at +-180 deg (the elbow cannot turn further without
    /// the forearm hitting the upper arm): UR's practical limit and our default.
    pub const UR5E_PRACTICAL: JointLimits = JointLimits {
        lower: [-TAU, -TAU, -PI, -TAU, -TAU, -TAU],
        upper: [TAU, TAU, PI, TAU, TAU, TAU],
    };

    /// The first joint outside its limits: (joint index, value).
    pub fn violation(&self, q: &Joints) -> Option<(usize, f64)> {
        (0..6).find_map(|i| (q[i] < self.lower[i] || q[i] > self.upper[i]).then_some((i, q[i])))
    }
    pub fn contains(&self, q: &Joints) -> bool {
        self.violation(q).is_none()
    }
}

/// How far a configuration is from each singularity (all 0 at the singularity).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SingularityMargins {
    /// |sin q5|: 0 when the wrist axes 4 and 6 align.
    pub wrist: f64,
    /// |sin q3|: 0 when the arm is fully stretched or folded (elbow singularity).
    pub elbow: f64,
    /// Distance (m) of the wrist centre from the base axis beyond d4: 0 at the
    /// shoulder singularity.
    pub shoulder_m: f64,
}

/// The arm: DH parameters and joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ur {
    pub dh: DhParams,
    pub limits: JointLimits,
}

impl Default for Ur {
    fn default() -> Self {
        Ur::ur5e()
    }
}

/// The DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha).
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Pose {
    let (s, c) = theta.sin_cos();
    Pose::new(rot_z(theta) * rot_x(alpha), DVec3::new(a * c, a * s, d))
}

impl Ur {
    pub fn ur5e() -> Ur {
        Ur {
            dh: DhParams::UR5E,
            limits: JointLimits::UR5E_PRACTICAL,
        }
    }

    fn link(&self, i: usize, q: f64) -> Pose {
        dh(q, self.dh.d[i], self.dh.a[i], self.dh.alpha[i])
    }

    /// Base-to-flange pose.
    pub fn fk(&self, q: &Joints) -> Pose {
        let mut t = Pose::IDENTITY;
        for (i, &qi) in q.iter().enumerate() {
            t = t * self.link(i, qi);
        }
        t
    }

    /// Frames 0 (base) to 6 (flange) in the base frame; frame i sits on joint i+1's axis.
    pub fn fk_frames(&self, q: &Joints) -> [Pose; 7] {
        let mut out = [Pose::IDENTITY; 7];
        for i in 0..6 {
            out[i + 1] = out[i] * self.link(i, q[i]);
        }
        out
    }

    /// Every IK solution (up to 8) of a flange pose, angles in (-pi, pi]. At a wrist
    /// singularity joint 6 is taken from `q6_hint` (and flagged). Errors name why a
    /// pose has no solution at all; joint limits are not applied here.
    pub fn ik_all(&self, target: &Pose, q6_hint: f64) -> Result<Vec<IkSolution>, IkError> {
        let (r, p) = (target.rot, target.pos);
        if !(p.is_finite() && r.is_finite()) {
            return Err(IkError::NotFinite);
        }
        let [d1, _, _, d4, _, d6] = self.dh.d;
        let (a2, a3) = (self.dh.a[1], self.dh.a[2]);
        // Wrist centre (origin of frame 5): back from the flange along the tool axis.
        let p5 = p - d6 * r.z_axis;
        let radius = p5.x.hypot(p5.y);
        if radius < d4 - 1e-12 {
            return Err(IkError::ShoulderSingularity {
                radius_m: radius,
                d4_m: d4,
            });
        }
        let phi = p5.y.atan2(p5.x);
        let alpha = (d4 / radius).clamp(-1.0, 1.0).acos();
        let mut out = Vec::with_capacity(8);
        let mut reach: Option<f64> = None;
        for q1 in [phi + FRAC_PI_2 + alpha, phi + FRAC_PI_2 - alpha] {
            let (s1, c1) = q1.sin_cos();
            // Joint-2..4 axis direction: the arm plane's normal.
            let z1 = DVec3::new(s1, -c1, 0.0);
            // The arm-plane normal seen from the tool: (n.z1, s.z1, a.z1) =
            // (s5 c6, -s5 s6, c5). atan2 of both keeps q5 exact near 0 and pi, where
            // acos((p.z1 - d4) / d6) would lose half the digits.
            let (n, s) = (r.x_axis, r.y_axis);
            let a5 = n.dot(z1).hypot(s.dot(z1)).atan2(r.z_axis.dot(z1));
            for q5 in [a5, -a5] {
                let s5 = q5.sin();
                let (q6, singular) = if s5.abs() < WRIST_SINGULAR_EPS {
                    (q6_hint, true)
                } else {
                    ((-(s.dot(z1)) / s5).atan2(n.dot(z1) / s5), false)
                };
                // Frame 1 to frame 4: strip joints 1, 5 and 6 off the target.
                let t01 = dh(q1, d1, 0.0, FRAC_PI_2);
                let t46 = self.link(4, q5) * self.link(5, q6);
                let t14 = t01.inverse() * *target * t46.inverse();
                // Origin of frame 3, in frame 1: frame 4 minus d4 along joint 4's axis.
                let p13 = t14.pos - d4 * t14.rot.y_axis;
                let l2 = p13.x * p13.x + p13.y * p13.y;
                let c3 = (l2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + 1e-10 {
                    reach = Some(l2.sqrt());
                    continue;
                }
                let a3c = c3.clamp(-1.0, 1.0).acos();
                let q234 = t14.rot.x_axis.y.atan2(t14.rot.x_axis.x);
                for q3 in [a3c, -a3c] {
                    let q2 = p13.y.atan2(p13.x) - (a3 * q3.sin()).atan2(a2 + a3 * q3.cos());
                    let q4 = q234 - q2 - q3;
                    out.push(IkSolution {
                        q: [q1, q2, q3, q4, q5, q6].map(wrap_pi),
                        wrist_singular: singular,
                    });
                }
            }
        }
        if out.is_empty() {
            return Err(IkError::OutOfReach {
                distance_m: reach.unwrap_or(f64::NAN),
                min_m: (a2.abs() - a3.abs()).abs(),
                max_m: a2.abs() + a3.abs(),
            });
        }
        Ok(out)
    }

    /// The solution nearest `current` (each joint shifted by whole turns to the
    /// representative closest to the current angle that is within the limits),
    /// measured as the largest weighted joint move ([`JOINT_WEIGHTS`]: turning the
    /// last wrist joint is cheap, flipping the shoulder is not). Ties go to the
    /// smaller total move.
    pub fn ik_nearest(&self, target: &Pose, current: &Joints) -> Result<Joints, IkError> {
        let sols = self.ik_all(target, current[5])?;
        let n = sols.len();
        let mut best: Option<(f64, f64, Joints)> = None;
        for s in sols {
            let Some(q) = self.nearest_representative(&s.q, current) else {
                continue;
            };
            let (mx, sum) = weighted_distance(&q, current);
            let better = match &best {
                None => true,
                Some((bm, bs, _)) => mx < bm - 1e-12 || ((mx - bm).abs() <= 1e-12 && sum < *bs),
            };
            if better {
                best = Some((mx, sum, q));
            }
        }
        best.map(|b| b.2)
            .ok_or(IkError::JointLimits { solutions: n })
    }

    /// For each joint, the angle equal to `q[i]` modulo 2 pi that is nearest
    /// `current[i]` within the limits; `None` if some joint has none.
    pub fn nearest_representative(&self, q: &Joints, current: &Joints) -> Option<Joints> {
        let mut out = [0.0; 6];
        for i in 0..6 {
            let (lo, hi) = (self.limits.lower[i], self.limits.upper[i]);
            let k = ((current[i] - q[i]) / TAU).round();
            let mut bestv: Option<f64> = None;
            for dk in [-1.0, 0.0, 1.0, -2.0, 2.0] {
                let v = q[i] + (k + dk) * TAU;
                if v < lo - 1e-12 || v > hi + 1e-12 {
                    continue;
                }
                if bestv.is_none_or(|b| (v - current[i]).abs() < (b - current[i]).abs()) {
                    bestv = Some(v);
                }
            }
            out[i] = bestv?;
        }
        Some(out)
    }

    /// Singularity margins of a configuration.
    pub fn margins(&self, q: &Joints) -> SingularityMargins {
        let frames = self.fk_frames(q);
        let p5 = frames[5].pos;
        SingularityMargins {
            wrist: q[4].sin().abs(),
            elbow: q[2].sin().abs(),
            shoulder_m: p5.x.hypot(p5.y) - self.dh.d[3],
        }
    }
}

/// Weights of the joint moves when choosing the nearest IK solution: a half turn
/// of wrist 3 (the suction cup is symmetric) must not lose to a shoulder flip.
pub const JOINT_WEIGHTS: [f64; 6] = [1.0, 1.0, 1.0, 0.6, 0.6, 0.3];

/// Largest and summed weighted joint differences.
pub fn weighted_distance(a: &Joints, b: &Joints) -> (f64, f64) {
    let mut mx: f64 = 0.0;
    let mut sum = 0.0;
    for i in 0..6 {
        let d = (a[i] - b[i]).abs() * JOINT_WEIGHTS[i];
        mx = mx.max(d);
        sum += d;
    }
    (mx, sum)
}

/// Largest and summed absolute joint differences (rad).
pub fn joint_distance(a: &Joints, b: &Joints) -> (f64, f64) {
    let mut mx: f64 = 0.0;
    let mut sum = 0.0;
    for i in 0..6 {
        let d = (a[i] - b[i]).abs();
        mx = mx.max(d);
        sum += d;
    }
    (mx, sum)
}

/// Joints (deg) for files.
pub fn to_deg(q: &Joints) -> [f64; 6] {
    q.map(|a| crate::math::round_udeg(a.to_degrees()))
}
pub fn from_deg(q: &[f64; 6]) -> Joints {
    q.map(f64::to_radians)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn zero_configuration_matches_the_dh_table() {
        // At q = 0 a UR arm lies stretched along -x: x = a2 + a3, y = -(d4 + d6),
        // z = d1 - d5, tool z along -y.
        let ur = Ur::ur5e();
        let t = ur.fk(&[0.0; 6]);
        let d = DhParams::UR5E;
        let want = DVec3::new(d.a[1] + d.a[2], -(d.d[3] + d.d[5]), d.d[0] - d.d[4]);
        assert!((t.pos - want).length() < 1e-12, "{:?}", t.pos);
        assert!((t.z_axis() - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn ik_recovers_random_configurations() {
        let ur = Ur::ur5e();
        let mut rng = blox_core::rng::seeded(7);
        for _ in 0..500 {
            let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let t = ur.fk(&q);
            let sols = ur.ik_all(&t, q[5]).expect("a reachable pose");
            assert!(!sols.is_empty() && sols.len() <= 8);
            for s in &sols {
                let (dp, dr) = ur.fk(&s.q).error_to(&t);
                assert!(dp < 1e-9 && dr < 1e-9, "{dp} {dr} for {:?} -> {:?}", q, s.q);
            }
            let found = sols
                .iter()
                .any(|s| (0..6).all(|i| wrap_pi(s.q[i] - q[i]).abs() < 1e-6));
            assert!(found, "original {q:?} not among {sols:?}");
        }
    }

    #[test]
    fn nearest_solution_is_the_current_configuration() {
        let ur = Ur::ur5e();
        let q = [0.3, -1.2, 1.4, -1.8, -1.57, 0.9];
        let t = ur.fk(&q);
        let n = ur.ik_nearest(&t, &q).unwrap();
        assert!(joint_distance(&n, &q).0 < 1e-9);
        // With the wrist turned by a whole turn, the nearest keeps that turn.
        let q2 = [0.3, -1.2, 1.4, -1.8, -1.57, 0.9 - TAU];
        let n2 = ur.ik_nearest(&t, &q2).unwrap();
        assert!((n2[5] - q2[5]).abs() < 1e-9);
    }

    #[test]
    fn unreachable_poses_say_why() {
        let ur = Ur::ur5e();
        let far = Pose::new(crate::math::tool_down(0.0), DVec3::new(1.2, 0.0, 0.2));
        assert!(matches!(
            ur.ik_all(&far, 0.0),
            Err(IkError::OutOfReach { .. })
        ));
        let above = Pose::new(crate::math::tool_down(0.0), DVec3::new(0.01, 0.0, 0.5));
        let e = ur.ik_all(&above, 0.0).unwrap_err();
        assert!(matches!(e, IkError::ShoulderSingularity { .. }));
        assert!(e.to_string().contains("shoulder singularity"));
    }

    #[test]
    fn wrist_singularity_uses_the_hint_and_still_reaches_the_pose() {
        let ur = Ur::ur5e();
        let q = [0.2, -1.3, 1.5, -0.4, 0.0, 0.7];
        let t = ur.fk(&q);
        let sols = ur.ik_all(&t, 0.7).unwrap();
        assert!(sols.iter().any(|s| s.wrist_singular));
        for s in &sols {
            let (dp, dr) = ur.fk(&s.q).error_to(&t);
            assert!(dp < 1e-9 && dr < 1e-9, "{dp} {dr} {s:?}");
        }
    }
}
