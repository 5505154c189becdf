//! Physical properties the equilibrium analysis must have, on small hand-built
//! designs whose answers are known in closed form: a centred block stands with a
//! large margin, a cantilever past its support's edge cannot stand, the tipping
//! margin shrinks towards the edge exactly as (distance to the edge) / (height of
//! the centre of mass), cylinders on plates, counterweights, and a solver failure is
//! reported as such, never as "unstable".

use blox_core::Design;
use blox_equilibrium::{
    EquilibriumOptions, LimitMode, MarginScope, SolveStatus, Verdict, block_margin,
    block_margin_reaches, check_equilibrium, margin_feedback,
};
use blox_sim::{PhysicsParams, drop_design};

fn design(blocks: &str) -> Design {
    let mut d = Design::from_json_str(&format!("[{blocks}]"), "test").expect("design parses");
    drop_design(&mut d);
    d
}

fn cuboid(name: &str, dims: [f64; 3], x: f64, y: f64, yaw: f64) -> String {
    format!(
        r#"{{"name": "{name}", "shape": "cuboid", "dimensions": {{"x": {}, "y": {}, "z": {}}},
            "position": {{"x": {x}, "y": {y}}}, "yaw": {yaw}}}"#,
        dims[0], dims[1], dims[2]
    )
}

fn cylinder(name: &str, r: f64, h: f64, x: f64, y: f64) -> String {
    format!(
        r#"{{"name": "{name}", "shape": "cylinder", "dimensions": {{"radius": {r}, "height": {h}}},
            "position": {{"x": {x}, "y": {y}}}, "yaw": 0}}"#
    )
}

const PLATE: [f64; 3] = [90.0, 70.0, 20.0];

fn margins(d: &Design) -> blox_equilibrium::EquilibriumReport {
    let opts = EquilibriumOptions::with_margins(MarginScope::AllPrefixes);
    check_equilibrium(&d.blocks, &PhysicsParams::default(), &opts).expect("analysis runs")
}

#[test]
fn a_block_centred_on_another_stands_with_a_large_margin() {
    let d = design(
        &[
            cuboid("plate", PLATE, 0.0, 0.0, 0.0),
            cuboid("cube", [25.0; 3], 0.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    assert_eq!(r.stable, Some(true));
    assert!(r.prefixes.iter().all(|p| p.residual.unwrap() < 1e-6));
    let m = r.blocks[1].final_margin.as_ref().unwrap();
    // Tipping needs a push of 12.5 / 12.5 = its whole weight; friction (0.5 x 0.5)
    // gives way first, equally in every direction.
    assert!((m.margin.unwrap() - 0.25).abs() < 1e-4, "{m:?}");
    assert_eq!(m.mode, LimitMode::Sliding);
    for v in &m.by_direction {
        assert!((v.unwrap() - 0.25).abs() < 1e-4, "{m:?}");
    }
    // Alone, the plate slides at 0.5 (0.5 x the ground's 1.0) under a push of its own
    // weight times 0.5; with the cube on it the ground's friction also has the cube's
    // weight to work with: 0.5 (1 + 25^3 / (90 x 70 x 20)).
    let p = &r.blocks[0];
    let alone = p.construction_margin.as_ref().unwrap();
    assert!((alone.margin.unwrap() - 0.5).abs() < 1e-4, "{alone:?}");
    assert_eq!(p.construction_prefix, Some(1));
    let loaded = p.final_margin.as_ref().unwrap().margin.unwrap();
    let expect = 0.5 * (1.0 + 25f64.powi(3) / (90.0 * 70.0 * 20.0));
    assert!((loaded - expect).abs() < 1e-4, "{loaded} vs {expect}");
    // Nothing to say to the VLM about a solid design.
    assert!(margin_feedback(&r, &d).is_empty());
}

#[test]
fn a_cantilever_whose_centre_of_mass_is_past_the_edge_cannot_stand() {
    // A 100 mm beam on a 25 mm pillar whose edge is at x = 12.5; the beam's centre at
    // x = 20 is 7.5 mm past it.
    let d = design(
        &[
            cuboid("pillar", [25.0, 25.0, 50.0], 0.0, 0.0, 0.0),
            cuboid("beam", [100.0, 25.0, 25.0], 20.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    assert_eq!(r.stable, Some(false));
    assert_eq!(r.first_unstable, Some(1));
    let p = &r.prefixes[1];
    assert_eq!(p.verdict, Verdict::Unstable);
    assert_eq!(p.feasible, Some(false));
    assert!(p.residual.unwrap() > 0.05, "{p:?}");
    assert_eq!(p.unbalanced.len(), 1);
    assert_eq!(p.unbalanced[0].name, "beam");
    assert_eq!(p.unbalanced[0].direction.as_ref().unwrap().name, "+x");
    assert_eq!(
        r.blocks[1].final_margin.as_ref().unwrap().mode,
        LimitMode::Unbalanced
    );
    // The pillar balances; its group does not: no margin there, so its construction
    // margin comes from the first step (alone on the ground: 0.5).
    let pillar = &r.blocks[0];
    assert_eq!(
        pillar.final_margin.as_ref().unwrap().mode,
        LimitMode::GroupUnbalanced
    );
    assert_eq!(pillar.construction_prefix, Some(1));
    let fb = margin_feedback(&r, &d);
    assert!(
        fb[0].contains("block \"beam\" cannot be balanced"),
        "{fb:?}"
    );
    assert!(fb[0].contains("tips towards +x"), "{fb:?}");
    assert!(fb[0].contains("block \"pillar\""), "{fb:?}");
    // The same beam with its centre 2.5 mm inside the edge stands.
    let ok = design(
        &[
            cuboid("pillar", [25.0, 25.0, 50.0], 0.0, 0.0, 0.0),
            cuboid("beam", [100.0, 25.0, 25.0], 10.0, 0.0, 0.0),
        ]
        .join(","),
    );
    assert_eq!(margins(&ok).stable, Some(true));
}

#[test]
fn the_margin_shrinks_monotonically_towards_the_support_edge() {
    // A 25 x 25 x 50 pillar on the plate (edge at x = 45), its centre of mass 25 mm
    // above the contact: tipping towards +x takes (45 - x) / 25 once the pillar
    // overhangs (x >= 32.5), and friction caps the margin at 0.25.
    let mut last = f64::INFINITY;
    for k in 0..=11 {
        let x = 4.0 * k as f64;
        let d = design(
            &[
                cuboid("plate", PLATE, 0.0, 0.0, 0.0),
                cuboid("pillar", [25.0, 25.0, 50.0], x, 0.0, 0.0),
            ]
            .join(","),
        );
        let r = margins(&d);
        let m = r.blocks[1].final_margin.clone().unwrap();
        let v = m.margin.unwrap();
        assert!(
            v <= last + 1e-6,
            "margin grew from {last} to {v} at x = {x}"
        );
        last = v;
        let expect = (45.0f64 - x).min(12.5) / 25.0;
        assert!(
            (v - expect.min(0.25)).abs() < 1e-3,
            "x = {x}: {v} vs {expect}"
        );
        if expect < 0.25 - 1e-3 {
            assert_eq!(m.mode, LimitMode::Tipping, "x = {x}");
            assert_eq!(m.weak_direction.as_ref().unwrap().name, "+x", "x = {x}");
        }
    }
    assert!(last < 0.05);
}

#[test]
fn a_cylinder_on_a_plate() {
    // Centred: stands, slides before it tips (20 / 20 = 1 > 0.25).
    let d = design(
        &[
            cuboid("plate", PLATE, 0.0, 0.0, 0.0),
            cylinder("can", 20.0, 40.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    assert_eq!(r.stable, Some(true));
    let m = r.blocks[1].final_margin.as_ref().unwrap();
    assert!((m.margin.unwrap() - 0.25).abs() < 1e-4, "{m:?}");
    // Its contact is the disc (24-gon).
    assert_eq!(r.contacts[1].vertices, 24);
    // 3 mm inside the plate's edge, centre of mass 20 mm up: tips at 3 / 20 = 0.15.
    let d = design(
        &[
            cuboid("plate", PLATE, 0.0, 0.0, 0.0),
            cylinder("can", 20.0, 40.0, 42.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    let m = r.blocks[1].final_margin.as_ref().unwrap();
    assert!((m.margin.unwrap() - 0.15).abs() < 1e-3, "{m:?}");
    assert_eq!(m.mode, LimitMode::Tipping);
    assert_eq!(m.weak_direction.as_ref().unwrap().name, "+x");
    // Centre past the edge: falls.
    let d = design(
        &[
            cuboid("plate", PLATE, 0.0, 0.0, 0.0),
            cylinder("can", 20.0, 40.0, 47.0, 0.0),
        ]
        .join(","),
    );
    assert_eq!(margins(&d).stable, Some(false));
    // A cylinder standing on a cylinder, off-centre by less than the radius.
    let d = design(
        &[
            cylinder("a", 20.0, 40.0, 0.0, 0.0),
            cylinder("b", 20.0, 40.0, 0.0, 17.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    assert_eq!(r.stable, Some(true));
    let m = r.blocks[1].final_margin.as_ref().unwrap();
    // The lens-shaped contact ends at y = 20 (the lower disc's edge): (20 - 17) / 20.
    assert!((m.margin.unwrap() - 0.15).abs() < 1e-3, "{m:?}");
    assert_eq!(m.mode, LimitMode::Tipping);
    assert_eq!(m.weak_direction.as_ref().unwrap().name, "+y");
}

#[test]
fn a_counterweight_makes_an_unstable_prefix_stable_again() {
    // The beam overhangs its pillar (unstable alone); a cube on its far end holds it.
    let d = design(
        &[
            cuboid("pillar", [25.0, 25.0, 50.0], 0.0, 0.0, 0.0),
            cuboid("beam", [100.0, 25.0, 25.0], 20.0, 0.0, 0.0),
            cuboid("weight", [25.0, 25.0, 25.0], -25.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    let v: Vec<Verdict> = r.prefixes.iter().map(|p| p.verdict).collect();
    assert_eq!(v, [Verdict::Stable, Verdict::Unstable, Verdict::Stable]);
    assert_eq!(r.stable, Some(false));
    // In the finished design the beam stands, but its construction margin is 0.
    let b = &r.blocks[1];
    assert!(b.final_margin.as_ref().unwrap().margin.unwrap() > 0.0);
    assert_eq!(b.construction_margin.as_ref().unwrap().margin, Some(0.0));
    assert_eq!(b.construction_prefix, Some(2));
}

#[test]
fn a_lintel_on_two_pillars_and_yawed_contacts() {
    let d = design(
        &[
            cuboid("left", [25.0, 25.0, 50.0], -30.0, 0.0, 0.0),
            cuboid("right", [25.0, 25.0, 50.0], 30.0, 0.0, 0.0),
            cuboid("lintel", [100.0, 25.0, 25.0], 0.0, 0.0, 0.0),
            cuboid("diamond", [25.0, 25.0, 25.0], 0.0, 0.0, 45.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    assert_eq!(r.stable, Some(true));
    assert_eq!(r.prefixes[1].groups, 2, "two pillars: two groups");
    assert_eq!(r.prefixes[2].groups, 1, "joined by the lintel");
    // The lintel rests on both pillars; the turned cube's contact is an octagon.
    let on_lintel: Vec<_> = r.contacts.iter().filter(|c| c.upper == 2).collect();
    assert_eq!(on_lintel.len(), 2);
    let diamond = r.contacts.iter().find(|c| c.upper == 3).unwrap();
    assert!(diamond.vertices >= 6, "{diamond:?}");
}

#[test]
fn block_margin_matches_the_full_analysis() {
    let d = design(
        &[
            cuboid("plate", PLATE, 0.0, 0.0, 0.0),
            cuboid("pillar", [25.0, 25.0, 50.0], 38.0, 5.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    let opts = EquilibriumOptions::default();
    let one = block_margin(&d.blocks, 1, &PhysicsParams::default(), &opts).unwrap();
    let full = r.blocks[1].final_margin.as_ref().unwrap();
    assert!((one.margin.unwrap() - full.margin.unwrap()).abs() < 1e-6);
    assert_eq!(one.weak_direction, full.weak_direction);
    assert!(block_margin(&d.blocks, 5, &PhysicsParams::default(), &opts).is_err());
}

#[test]
fn feedback_names_the_weak_block_and_its_direction() {
    let d = design(
        &[
            cuboid("body", PLATE, 0.0, 0.0, 0.0),
            cuboid("neck", [25.0, 25.0, 50.0], 43.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    let fb = margin_feedback(&r, &d);
    assert_eq!(fb.len(), 1, "{fb:?}");
    assert!(
        fb[0].starts_with("block \"neck\" is close to tipping towards +x (margin 0.08"),
        "{fb:?}"
    );
}

#[test]
fn a_solver_failure_is_reported_as_such_never_as_unstable() {
    let d = design(
        &[
            cuboid("plate", PLATE, 0.0, 0.0, 0.0),
            cuboid("cube", [25.0; 3], 0.0, 0.0, 0.0),
        ]
        .join(","),
    );
    // One interior-point iteration cannot converge; the elastic shortcut is off so
    // the solver is asked.
    let opts = EquilibriumOptions {
        max_iter: 1,
        elastic_shortcut: false,
        margins: MarginScope::Final,
        ..Default::default()
    };
    let r = check_equilibrium(&d.blocks, &PhysicsParams::default(), &opts).unwrap();
    assert_eq!(
        r.prefixes[0].verdict,
        Verdict::Stable,
        "a lone block needs no solver"
    );
    let p = &r.prefixes[1];
    assert_eq!(p.verdict, Verdict::SolverFailed);
    assert_eq!(p.feasible, None);
    assert_eq!(p.residual, None);
    assert_eq!(p.solver_status, SolveStatus::MaxIterations);
    assert_eq!(r.stable, None);
    assert_eq!(r.first_unstable, None);
    assert_eq!(r.solver_failures, 1);
    let m = r.blocks[1].final_margin.as_ref().unwrap();
    assert_eq!((m.margin, m.mode), (None, LimitMode::Unknown));
    let fb = margin_feedback(&r, &d);
    assert!(
        fb.iter().all(|l| !l.contains("cannot be balanced")),
        "{fb:?}"
    );
    assert!(fb.iter().any(|l| l.contains("solver failure")), "{fb:?}");
}

#[test]
fn bad_numbers_and_options_are_errors_not_panics() {
    let mut d = design(&cuboid("a", [25.0; 3], 0.0, 0.0, 0.0));
    d.blocks[0].position.x = f64::NAN;
    let e =
        check_equilibrium(&d.blocks, &PhysicsParams::default(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    let d = design(&cuboid("a", [25.0; 3], 0.0, 0.0, 0.0));
    let bad = EquilibriumOptions {
        directions: 0,
        tolerance: -1.0,
        ..Default::default()
    };
    let e = check_equilibrium(&d.blocks, &PhysicsParams::default(), &bad).unwrap_err();
    assert_eq!(e.problems.len(), 2, "{e}");
    // An empty design has nothing to check, and is not an error.
    let r = check_equilibrium(&[], &PhysicsParams::default(), &Default::default()).unwrap();
    assert_eq!(r.stable, Some(true));
    assert!(r.prefixes.is_empty());
}

#[test]
fn the_weak_spot_map_colours_blocks_on_its_scale() {
    let d = design(
        &[
            cuboid("body", PLATE, 0.0, 0.0, 0.0),
            cuboid("neck", [25.0, 25.0, 50.0], 43.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let r = margins(&d);
    let colors = blox_equilibrium::weak_spot_colors(&r);
    // The weak neck is red-orange, the plate green.
    assert!(colors[1][0] > colors[1][1], "{colors:?}");
    assert!(colors[0][1] > colors[0][0], "{colors:?}");
    // The scale's ticks run up to its top, in order.
    let ticks = blox_equilibrium::weakspots::SCALE_TICKS;
    assert!(ticks.windows(2).all(|w| w[0].0 < w[1].0));
    assert_eq!(
        ticks[ticks.len() - 1].0,
        blox_equilibrium::weakspots::SCALE_TOP
    );
}

/// A block hanging off the end of a lintel that rests on two pillars: the group is
/// not a determinate stack (the lintel has two supports), but the overhanging
/// block rests on one contact with nothing on it, so the hybrid's analysis (with
/// the tilt test) rejects the group by that block's own overhang, without a
/// program, and agrees with the full program.
#[test]
fn a_determinate_top_out_of_balance_decides_a_group_without_a_program() {
    let d = design(
        &[
            cuboid("left", [25.0, 25.0, 50.0], -30.0, 0.0, 0.0),
            cuboid("right", [25.0, 25.0, 50.0], 30.0, 0.0, 0.0),
            cuboid("lintel", [100.0, 25.0, 25.0], 0.0, 0.0, 0.0),
            // Centre 5 mm past the lintel's end at x = 50: 0.4 of its half size.
            cuboid("hanging", [25.0, 25.0, 25.0], 55.0, 0.0, 0.0),
        ]
        .join(","),
    );
    let physics = PhysicsParams::default();
    let hybrid = EquilibriumOptions {
        tilt_check: Some(0.1),
        ..EquilibriumOptions::default()
    };
    let fast = check_equilibrium(&d.blocks, &physics, &hybrid).unwrap();
    let full = check_equilibrium(&d.blocks, &physics, &EquilibriumOptions::default()).unwrap();
    let last = |r: &blox_equilibrium::EquilibriumReport| r.prefixes[3].clone();
    assert_eq!(last(&fast).verdict, Verdict::Unstable);
    assert_eq!(last(&full).verdict, Verdict::Unstable);
    assert_eq!(fast.programs, 0, "decided without a program");
    assert!(full.programs > 0);
    // The residual is the overhang in sizes of the block: 5 mm / 12.5 mm.
    let r = last(&fast).residual.unwrap();
    assert!((r - 0.4).abs() < 1e-6, "{r}");
    assert_eq!(last(&fast).unbalanced.len(), 1);
    assert_eq!(last(&fast).unbalanced[0].index, 3);
    // The prefix before it stands either way.
    assert_eq!(fast.prefixes[2].verdict, Verdict::Stable);
}

/// `block_margin_reaches` answers "margin >= t" exactly as `block_margin` does, for
/// every block of every fixture design and thresholds around Phase II's 0.2.
#[test]
fn block_margin_reaches_equals_the_margin_compared() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures");
    let physics = PhysicsParams::default();
    let opts = EquilibriumOptions::default();
    let mut files: Vec<std::path::PathBuf> = ["stability", "handmade"]
        .iter()
        .flat_map(|set| std::fs::read_dir(root.join(set)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != "labels.json")
        .collect();
    files.sort();
    let (mut compared, mut reached) = (0, 0);
    for path in &files {
        let mut d = Design::from_file(path).unwrap();
        drop_design(&mut d);
        for i in 0..d.blocks.len() {
            let margin = block_margin(&d.blocks, i, &physics, &opts).unwrap().margin;
            for t in [0.05, 0.1, 0.2, 0.3] {
                let fast = block_margin_reaches(&d.blocks, i, &physics, &opts, t).unwrap();
                assert_eq!(
                    fast,
                    margin.is_some_and(|m| m >= t),
                    "{} block {i} threshold {t}: margin {margin:?}",
                    path.display()
                );
                compared += 1;
                reached += fast as usize;
            }
        }
    }
    assert!(compared > 2000, "{compared}");
    // Both answers occur.
    assert!(
        reached > 200 && reached < compared - 200,
        "{reached} of {compared}"
    );
}
