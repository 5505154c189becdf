//! 100 random designs and scenes: every plan passes the reachability and collision
//! checks or is refused with a reason that names the step (or the block).

use blox_core::rng::{ChaCha8Rng, seeded};
use blox_core::{Axis, Block, BlockSet, Design, Dimensions, Position, Shape, match_inventory};
use blox_robot::check::check_plan;
use blox_robot::planner::{PlanOptions, plan_assembly};
use blox_robot::scene::{Scene, SceneBlock, default_axes, frame_from_axes, type_extents};
use blox_robot::workcell::Workcell;
use rand::Rng;
use serde_json::Map;

/// A random design of 3..=8 blocks from the printed set, dropped.
fn random_design(rng: &mut ChaCha8Rng, set: &BlockSet) -> Design {
    let mut left: Vec<u32> = set.types.iter().map(|t| t.number_available).collect();
    let n = rng.random_range(3..=8);
    let mut blocks = Vec::new();
    for i in 0..n {
        let k = loop {
            let k = rng.random_range(0..set.types.len());
            if left[k] > 0 {
                break k;
            }
        };
        left[k] -= 1;
        let t = &set.types[k];
        let dims = match t.dimensions {
            Dimensions::Cuboid { x, y, z } => {
                let mut d = [x, y, z];
                // Any axis up, any order.
                for j in (1..3).rev() {
                    let s = rng.random_range(0..=j);
                    d.swap(j, s);
                }
                Dimensions::Cuboid {
                    x: d[0],
                    y: d[1],
                    z: d[2],
                }
            }
            c => c,
        };
        blocks.push(Block {
            name: format!("b{i}"),
            shape: t.shape,
            dimensions: dims,
            color: [0.5; 4],
            position: Position {
                x: rng.random_range(-90.0..90.0),
                y: rng.random_range(-90.0..90.0),
                z: None,
            },
            yaw: rng.random_range(-90.0..90.0),
            block_type: None,
            extra: Map::new(),
        });
    }
    let mut d = Design {
        name: Some("random".into()),
        blocks,
        metadata: Map::new(),
    };
    blox_sim::drop_design(&mut d);
    d
}

/// All blocks of the set scattered in the tray in random resting poses, apart.
fn random_scene(rng: &mut ChaCha8Rng, set: &BlockSet, w: &Workcell, used: &[String]) -> Scene {
    let (lo, hi) = w.tray_bounds(w.tray.margin_mm / 1e3);
    let mut placed: Vec<([f64; 2], [f64; 2])> = Vec::new();
    let mut blocks = Vec::new();
    let mut id = 1;
    // The biggest first, so they find room.
    let mut used: Vec<String> = used.to_vec();
    used.sort_by(|a, b| {
        let ea = type_extents(set.get(a).unwrap());
        let eb = type_extents(set.get(b).unwrap());
        (eb.x * eb.y * eb.z).total_cmp(&(ea.x * ea.y * ea.z))
    });
    for name in &used {
        let t = set.get(name).unwrap();
        for _attempt in 0..500 {
            let up = match t.shape {
                // Discs do not stand on their edge; the 40 mm cylinder may lie.
                Shape::Cylinder => {
                    let e = type_extents(t);
                    if e.z >= e.x && rng.random_bool(0.3) {
                        Axis::X
                    } else {
                        Axis::Z
                    }
                }
                Shape::Cuboid => [Axis::X, Axis::Y, Axis::Z][rng.random_range(0..3)],
            };
            let axes = default_axes(t, up);
            let yaw = rng.random_range(-90.0f64..90.0);
            let rot = frame_from_axes(axes, yaw.to_radians());
            let e = type_extents(t);
            let half = |n: glam::DVec3| -> f64 {
                if t.shape == Shape::Cylinder {
                    let k = n.dot(rot.z_axis);
                    e.z / 2.0 * k.abs() + e.x / 2.0 * (1.0 - k * k).max(0.0).sqrt()
                } else {
                    (e.x * n.dot(rot.x_axis).abs()
                        + e.y * n.dot(rot.y_axis).abs()
                        + e.z * n.dot(rot.z_axis).abs())
                        / 2.0
                }
            };
            let h = [half(glam::DVec3::X), half(glam::DVec3::Y)];
            if hi[0] - lo[0] < 2.0 * h[0] || hi[1] - lo[1] < 2.0 * h[1] {
                continue;
            }
            let x = rng.random_range(lo[0] + h[0]..hi[0] - h[0]);
            let y = rng.random_range(lo[1] + h[1]..hi[1] - h[1]);
            let clear = placed.iter().all(|(c, oh)| {
                (x - c[0]).abs() - h[0] - oh[0] >= 0.02 || (y - c[1]).abs() - h[1] - oh[1] >= 0.02
            });
            if !clear {
                continue;
            }
            placed.push(([x, y], h));
            let z = w.tray_floor_z() + half(glam::DVec3::Z);
            blocks.push(SceneBlock {
                id,
                type_name: name.clone(),
                position_mm: [x * 1e3, y * 1e3, z * 1e3],
                yaw_deg: yaw,
                up_axis: up,
                axes,
            });
            id += 1;
            break;
        }
    }
    Scene {
        blocks,
        notes: Vec::new(),
    }
}

#[test]
fn hundred_random_plans_pass_or_are_refused_with_a_named_reason() {
    let set = BlockSet::printed();
    let w = Workcell::default();
    let mut rng = seeded(2024);
    let (mut ok, mut refused_plan, mut refused_check) = (0, 0, 0);
    let mut reasons: Vec<String> = Vec::new();
    let mut bracket_cycles = 0;
    let mut rescued = 0;
    let t0 = std::time::Instant::now();
    for k in 0..100 {
        let d = random_design(&mut rng, &set);
        let a = match_inventory(&d, &set).unwrap();
        let used: Vec<String> = a.iter().map(|x| x.type_name.clone()).collect();
        let scene = random_scene(&mut rng, &set, &w, &used);
        match plan_assembly(&d, &a, &set, &scene, &w, &PlanOptions::default()) {
            Err(e) => {
                refused_plan += 1;
                let s = e.to_string();
                assert!(!e.message.is_empty() && !e.what.is_empty(), "{s}");
                reasons.push(format!("plan {k}: {s}"));
            }
            Ok(plan) => {
                bracket_cycles += plan.count(blox_robot::plan::StepKind::BracketPlace);
                match check_plan(&plan) {
                    Ok(r) => {
                        ok += 1;
                        assert!(r.min_clearance_mm >= w.safety.min_clearance_mm);
                    }
                    Err(e) => {
                        refused_check += 1;
                        let s = e.to_string();
                        assert!(s.starts_with("step ") && !e.waypoint.is_empty(), "{s}");
                        reasons.push(format!("plan {k}: {s}"));
                        // The same design built lowest block first, if that stands.
                        let physics = blox_sim::PhysicsParams::for_blockset(&set);
                        let order = blox_robot::planner::standing_low_first_order(&d, &physics);
                        if let Ok((_, r)) = blox_robot::check::plan_checked(
                            &d,
                            &a,
                            &set,
                            &scene,
                            &w,
                            &PlanOptions::default(),
                            order.as_deref(),
                        ) {
                            assert!(r.min_clearance_mm >= w.safety.min_clearance_mm);
                            rescued += 1;
                        }
                    }
                }
            }
        }
    }
    println!(
        "100 random plans: {ok} pass, {refused_plan} refused by the planner, {refused_check} by the checks ({rescued} of those pass built lowest block first); {bracket_cycles} bracket cycles; {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    for r in &reasons {
        println!("  {r}");
    }
    assert_eq!(ok + refused_plan + refused_check, 100);
    assert!(ok >= 50, "only {ok} of 100 random plans pass");
}
