//! The twin's robot collides: a gripper body that passes a tall block closely
//! pushes it when the plan's checks are off, and the checks (with the build-order
//! fallback) keep the trial clean when they are on.

use blox_core::{BlockSet, Design};
use blox_robot::workcell::Workcell;
use blox_twin::{FailureReason, SimReport, TwinParams, evaluate_design};

/// A tower of two 50 mm posts (100 mm tall) and a cube placed last beside it: with
/// the cup over the cube's centre, the gripper body (radius 35 mm, its bottom 60 mm
/// above the cube's top) passes `gap_mm` from the tower's face.
fn tower_and_cube(gap_mm: f64) -> Design {
    let x = 12.5 + 35.0 + gap_mm;
    let post = |name: &str| {
        format!(
            r#"{{"name": "{name}", "shape": "cuboid", "dimensions": {{"x": 25, "y": 25, "z": 50}},
               "color": [0.2, 0.4, 0.8, 1], "position": {{"x": 0, "y": 0}}, "yaw": 0}}"#
        )
    };
    let text = format!(
        r#"{{"name": "tower and cube", "blocks": [{}, {},
            {{"name": "cube", "shape": "cuboid", "dimensions": {{"x": 25, "y": 25, "z": 25}},
              "color": [0.8, 0.2, 0.2, 1], "position": {{"x": {x}, "y": 0}}, "yaw": 0}}]}}"#,
        post("lower post"),
        post("upper post")
    );
    Design::from_json_str(&text, "tower and cube").unwrap()
}

fn trials(check_plans: bool) -> SimReport {
    let params = TwinParams {
        singulated: true,
        check_plans,
        // Wider than the default 1.5 mm so that most trials come closer than the
        // planned gap.
        place_sigma_mm: 3.0,
        ..TwinParams::default()
    };
    let set = BlockSet::printed();
    evaluate_design(
        &tower_and_cube(0.5),
        &set,
        &Workcell::default(),
        &params,
        false,
        6,
        7,
    )
    .unwrap()
    .report
}

#[test]
fn without_the_checks_the_gripper_body_pushes_the_tower() {
    let r = trials(false);
    let mut hit_trials = 0;
    for t in &r.per_trial {
        println!(
            "trial {}: {} {:?}",
            t.trial,
            if t.completed {
                "complete"
            } else {
                "incomplete"
            },
            t.failure
        );
        for c in &t.robot_contacts {
            println!(
                "  {} touched {:?} (built: {}) while {}: {:.2} N, {:.3} s, pushed {:.2} mm",
                c.part, c.name, c.in_structure, c.during, c.max_force_n, c.seconds, c.pushed_mm
            );
        }
        let hits: Vec<_> = t
            .robot_contacts
            .iter()
            .filter(|c| c.part == "the gripper body" && c.in_structure)
            .collect();
        if hits.is_empty() {
            continue;
        }
        hit_trials += 1;
        for c in &hits {
            assert!(c.name.ends_with("post"), "{c:?}");
            assert_eq!(c.during, "placing \"cube\"", "{c:?}");
            assert!(c.max_force_n > 0.0 && c.seconds > 0.0, "{c:?}");
        }
        // The push is measured, and a trial that fails because of it says so.
        let pushed = hits.iter().map(|c| c.pushed_mm).fold(0.0, f64::max);
        assert!(pushed > 0.0, "{hits:?}");
        if !t.completed && pushed >= blox_twin::trial::PUSH_MM {
            assert_eq!(t.failure_reason, Some(FailureReason::ToolHitStructure));
            let why = t.failure.as_deref().unwrap();
            assert!(
                why.starts_with("gripper body hit \"") && why.contains("while placing \"cube\""),
                "{why}"
            );
        }
    }
    assert!(
        hit_trials >= 2,
        "only {hit_trials} of 6 trials touched the tower: {:#?}",
        r.per_trial
            .iter()
            .map(|t| &t.robot_contacts)
            .collect::<Vec<_>>()
    );
    assert_eq!(r.trials_with_structure_contact, hit_trials);
}

#[test]
fn with_the_checks_the_plan_is_reordered_and_nothing_is_hit() {
    let r = trials(true);
    for t in &r.per_trial {
        // The design order is refused (the body would pass 0.5 mm from the tower);
        // the lowest-first order builds the cube before the tower.
        assert!(t.plans >= 1, "{t:#?}");
        assert!(
            !t.robot_contacts.iter().any(|c| c.in_structure),
            "{:#?}",
            t.robot_contacts
        );
        assert!(t.completed, "{t:#?}");
    }
    assert_eq!(r.trials_with_structure_contact, 0);
    assert!(r.failure_reasons.is_empty());
}

#[test]
fn the_same_seed_gives_the_same_contacts_and_reasons() {
    let strip = |mut r: SimReport| {
        for t in &mut r.per_trial {
            t.wall_seconds = 0.0;
        }
        r
    };
    assert_eq!(strip(trials(false)), strip(trials(false)));
}
