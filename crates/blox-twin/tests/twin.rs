//! The digital twin: trials are reproducible from the seed, a singulated design is
//! built, a tilt-plate reset is followed by re-orientation and assembly; the
//! acceptance runs (Table II / III designs, 10 trials each) are `#[ignore]`d.

use blox_core::{BlockSet, Design, match_inventory};
use blox_robot::workcell::Workcell;
use blox_twin::{SimReport, TwinParams, run_trials};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(path: &Path, redesign: bool, singulated: bool, trials: u32, seed: u64) -> SimReport {
    let set = BlockSet::printed();
    let mut d = Design::from_file(path).unwrap();
    if redesign {
        let physics = blox_sim::PhysicsParams::for_blockset(&set);
        d = blox_redesign::redesign(&d, &blox_redesign::RedesignParams::default(), &physics)
            .unwrap()
            .design;
    }
    let a = match_inventory(&d, &set).unwrap();
    blox_sim::drop_design(&mut d);
    let params = TwinParams {
        singulated,
        ..TwinParams::default()
    };
    run_trials(&d, &a, &set, &Workcell::default(), &params, trials, seed)
}

fn without_clock(mut r: SimReport) -> SimReport {
    for t in &mut r.per_trial {
        t.wall_seconds = 0.0;
    }
    r
}

#[test]
fn the_same_seed_gives_the_same_report() {
    let u = root().join("fixtures/handmade/letter_u.json");
    let a = without_clock(run(&u, false, true, 3, 11));
    let b = without_clock(run(&u, false, true, 3, 11));
    assert_eq!(a, b);
    assert_eq!(a.completion_pct, 100.0, "{:#?}", a.per_trial);
    // Another seed gives other errors.
    let c = without_clock(run(&u, false, true, 3, 12));
    let errs = |r: &SimReport| {
        r.per_trial
            .iter()
            .flat_map(|t| t.blocks.iter().map(|b| b.placed_error_mm))
            .collect::<Vec<_>>()
    };
    assert_ne!(errs(&a), errs(&c));
}

#[test]
fn a_reset_is_followed_by_re_orientation_and_assembly() {
    let u = root().join("fixtures/handmade/letter_u.json");
    let r = run(&u, false, false, 1, 0);
    let t = &r.per_trial[0];
    println!("{t:#?}");
    // The U's two uprights land lying down: they go through the bracket, the tray
    // is perceived again, and all three blocks end where the design wants them.
    assert!(t.reorientations >= 1);
    assert!(t.perception_frames >= 2 && t.plans >= 2);
    assert!(t.completed, "{t:#?}");
    for b in &t.blocks {
        assert!(b.placed && b.end_error_mm < 10.0 && b.end_error_rad < 0.1);
    }
}

fn print_row(name: &str, r: &SimReport) {
    println!(
        "{name:<34} {:>3} blocks  adjusted {:>5.1}%  placed {:>5.1}%  end {:>5.1}%  completed {:>5.1}%  robot touched the structure in {} trials  {:?}",
        r.blocks,
        r.reset_adjusted_pct,
        r.placed_correct_pct,
        r.end_state_pct,
        r.completion_pct,
        r.trials_with_structure_contact,
        r.failure_reasons
    );
}

/// Table II: six designs of 3 to 10 blocks, 10 trials each with the reset.
#[test]
#[ignore = "acceptance run: cargo test --release -p blox-twin --test twin -- --ignored --nocapture"]
fn table_ii() {
    let designs = [
        "fixtures/workcell/designs/filament_roll.json",
        "fixtures/handmade/giraffe.json",
        "fixtures/handmade/lighthouse.json",
        "fixtures/handmade/letter_u.json",
        "fixtures/handmade/shelf.json",
        "fixtures/handmade/table.json",
    ];
    let mut worst: f64 = 100.0;
    let (mut reset, mut singulated) = (0.0, 0.0);
    for d in designs {
        let r = run(&root().join(d), true, false, 10, 0);
        print_row(d, &r);
        worst = worst.min(r.completion_pct);
        // The gap to the easiest condition: as designed, blocks singulated.
        let s = run(&root().join(d), false, true, 10, 0);
        print_row(&format!("{d} (--no-redesign --singulated)"), &s);
        reset += r.completion_pct / designs.len() as f64;
        singulated += s.completion_pct / designs.len() as f64;
    }
    println!(
        "mean completion: {reset:.1}% redesigned with the reset, {singulated:.1}% as designed and singulated (gap {:.1} points)",
        singulated - reset
    );
    assert!(
        worst >= 90.0,
        "a redesigned design completed in only {worst}% of trials"
    );
}

/// Table III: tight designs, singulated start, with and without redesign.
#[test]
#[ignore = "acceptance run: cargo test --release -p blox-twin --test twin -- --ignored --nocapture"]
fn table_iii() {
    let designs = [
        "fixtures/redesign/tight_sofa.json",
        "fixtures/redesign/tight_table.json",
        "fixtures/redesign/tight_arch.json",
        "fixtures/redesign/tight_pillars_row.json",
        "fixtures/redesign/tight_side_by_side.json",
    ];
    let (mut with, mut without) = (0.0, 0.0);
    for d in designs {
        let a = run(&root().join(d), false, true, 10, 0);
        let b = run(&root().join(d), true, true, 10, 0);
        print_row(&format!("{d} (no redesign)"), &a);
        print_row(&format!("{d} (redesigned)"), &b);
        without += a.completion_pct / designs.len() as f64;
        with += b.completion_pct / designs.len() as f64;
    }
    println!("mean completion: {without:.1}% without redesign, {with:.1}% with");
    assert!(with >= 90.0 && with - without >= 30.0);
}
