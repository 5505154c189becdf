//! FK(IK(p)) = p on thousands of random reachable poses, with the original joints
//! among the solutions; measured errors are printed.

use blox_core::rng::seeded;
use blox_robot::kinematics::{Joints, Ur, WRIST_SINGULAR_EPS};
use blox_robot::math::wrap_pi;
use rand::Rng;
use std::f64::consts::PI;

#[test]
fn round_trip_on_5000_random_configurations() {
    let ur = Ur::ur5e();
    let mut rng = seeded(42);
    let (mut max_dp, mut max_dr, mut max_back) = (0.0f64, 0.0f64, 0.0f64);
    let mut solutions = 0usize;
    let mut eight = 0usize;
    let n = 5000;
    for _ in 0..n {
        let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
        let pose = ur.fk(&q);
        let sols = ur.ik_all(&pose, q[5]).expect("a pose from FK is reachable");
        solutions += sols.len();
        if sols.len() == 8 {
            eight += 1;
        }
        for s in &sols {
            let (dp, dr) = ur.fk(&s.q).error_to(&pose);
            max_dp = max_dp.max(dp);
            max_dr = max_dr.max(dr);
        }
        // The original joints, up to whole turns.
        let back = sols
            .iter()
            .map(|s| {
                (0..6)
                    .map(|i| wrap_pi(s.q[i] - q[i]).abs())
                    .fold(0.0, f64::max)
            })
            .fold(f64::INFINITY, f64::min);
        if q[4].sin().abs() > WRIST_SINGULAR_EPS {
            max_back = max_back.max(back);
        }
        // And the nearest solution from the original is the original.
        let near = ur.ik_nearest(&pose, &q).unwrap();
        assert!(
            (0..6).all(|i| (near[i] - q[i]).abs() < 1e-6),
            "{q:?} -> {near:?}"
        );
    }
    println!(
        "{n} random configurations: {solutions} IK solutions ({eight} poses with 8); max FK(IK) error {max_dp:.3e} m, {max_dr:.3e} rad; original joints recovered within {max_back:.3e} rad"
    );
    assert!(max_dp < 1e-6 && max_dr < 1e-6);
    assert!(max_back < 1e-6);
}

#[test]
fn round_trip_near_singularities() {
    let ur = Ur::ur5e();
    let mut rng = seeded(7);
    for k in 0..2000 {
        let mut q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
        // Wrist (q5 near 0 or pi) and elbow (q3 near 0) singularities.
        let eps = 10f64.powi(-rng.random_range(3..10));
        match k % 3 {
            0 => q[4] = eps * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
            1 => q[4] = PI - eps,
            _ => q[2] = eps,
        }
        let pose = ur.fk(&q);
        let sols = ur.ik_all(&pose, q[5]).expect("reachable");
        for s in &sols {
            let (dp, dr) = ur.fk(&s.q).error_to(&pose);
            assert!(dp < 1e-6 && dr < 1e-6, "{q:?}: {dp} {dr}");
        }
    }
}
