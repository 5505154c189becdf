//! The acceptance measurement of Phase II (docs/redesign.md): for every design of
//! fixtures/redesign (or the files given), its stability, the robustness before and
//! after redesign (100 trials, seed 1, 2 mm / 2 deg noise), the redesign's moves and
//! time. `cargo run --release -p blox-redesign --example acceptance [-- FILES...]`
//! Options: `--trials N`, `--threshold-mm T`, `--seed K`, `--no-redesign`.

#[path = "../tests/common/acceptance.rs"]
mod acceptance;

use blox_core::{BlockSet, Design, match_inventory};
use blox_redesign::RedesignParams;
use blox_sim::PhysicsParams;
use std::path::PathBuf;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut take = |flag: &str| -> Option<String> {
        let i = args.iter().position(|a| a == flag)?;
        let v = args.get(i + 1).cloned();
        args.drain(i..(i + 2).min(args.len()));
        v
    };
    let trials: u32 = take("--trials").map_or(100, |v| v.parse().expect("--trials N"));
    let seed: u64 = take("--seed").map_or(1, |v| v.parse().expect("--seed K"));
    let threshold: Option<f64> =
        take("--threshold-mm").map(|v| v.parse().expect("--threshold-mm T"));
    let no_redesign = if let Some(i) = args.iter().position(|a| a == "--no-redesign") {
        args.remove(i);
        true
    } else {
        false
    };
    let mut files: Vec<PathBuf> = args.iter().map(PathBuf::from).collect();
    if files.is_empty() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/redesign");
        files = std::fs::read_dir(&dir)
            .expect("fixtures/redesign")
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect();
        files.sort();
    }
    let set = BlockSet::printed();
    let physics = PhysicsParams::default();
    let mut rp = RedesignParams::default();
    if let Some(t) = threshold {
        rp.threshold_mm = t;
    }
    let tp = acceptance::trials(trials, seed);
    println!(
        "threshold {} mm, {} trials, seed {}, noise {} mm / {} deg",
        rp.threshold_mm, trials, seed, tp.noise_mm, tp.yaw_noise_deg
    );
    println!(
        "{:<28} {:>3} {:>6} | {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6} | {:>5} {:>6} {:>6} {:>6} {:>6}",
        "design",
        "n",
        "stable",
        "placB",
        "endB",
        "compB",
        "placA",
        "endA",
        "compA",
        "moved",
        "meanmv",
        "maxmv",
        "after",
        "sec"
    );
    let mut rows = Vec::new();
    for f in &files {
        if let Ok(d) = Design::from_file(f)
            && let Err(p) = match_inventory(&d, &set)
        {
            println!("{}: does not fit the printed set: {p:?}", f.display());
        }
        let row = acceptance::measure(f, &rp, &tp, &physics, !no_redesign);
        let b = &row.before;
        // The design and its robustness as designed, then (redesigned) the rest.
        print!(
            "{:<28} {:>3} {:>6} | {:>6.1} {:>6.1} {:>6.1}",
            row.name,
            row.blocks,
            row.stable,
            b.placed_correct_pct,
            b.end_state_pct,
            b.completion_pct,
        );
        match &row.after {
            None => println!(),
            Some((a, r, secs)) => {
                println!(
                    " | {:>6.1} {:>6.1} {:>6.1} | {:>5} {:>6.2} {:>6.2} {:>6} {:>6.2}",
                    a.placed_correct_pct,
                    a.end_state_pct,
                    a.completion_pct,
                    r.blocks_moved,
                    r.mean_move_of_moved_mm,
                    r.max_move_mm,
                    r.after.stable,
                    secs
                );
                if std::env::var("VERBOSE").is_ok() {
                    for b in &r.blocks {
                        let crit: Vec<String> = b
                            .records
                            .iter()
                            .map(|v| format!("{}:{:?}/{:?}", v.visit, v.fired, v.outcome))
                            .collect();
                        println!(
                            "    {:<12} visits {} move {:.2} {:?} {}",
                            b.name,
                            b.visits,
                            b.move_distance_mm,
                            b.status,
                            crit.join(" | ")
                        );
                    }
                    println!("    probes {:?}", r.probes);
                }
            }
        }
        rows.push(row);
    }
    if let Some((before, after, moves)) = acceptance::tight_means(&rows) {
        let count = rows.iter().filter(|r| r.name.starts_with("tight_")).count();
        println!(
            "tight set: mean completion before {before:.1}%, after {after:.1}% over {count} designs; mean of per-design mean moves {moves:.2} mm"
        );
    }
}
