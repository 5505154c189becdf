//! Runs digital-twin trials of one design and prints the Table II/III numbers.
//!
//! cargo run --release -p blox-twin --example twin -- DESIGN.json [TRIALS] [SEED] [--singulated] [--no-redesign] [--json]

use blox_core::{BlockSet, Design};
use blox_robot::workcell::Workcell;
use blox_twin::{TwinParams, evaluate_design};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flags: Vec<&String> = args.iter().filter(|a| a.starts_with("--")).collect();
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let path = pos.first().expect("a design file");
    let trials: u32 = pos.get(1).map(|s| s.parse().unwrap()).unwrap_or(2);
    let seed: u64 = pos.get(2).map(|s| s.parse().unwrap()).unwrap_or(0);
    let set = BlockSet::printed();
    let d = Design::from_file(std::path::Path::new(path.as_str())).unwrap();
    let params = TwinParams {
        singulated: flags.iter().any(|f| *f == "--singulated"),
        ..TwinParams::default()
    };
    let redesign = !flags.iter().any(|f| *f == "--no-redesign");
    let t = std::time::Instant::now();
    let r = evaluate_design(
        &d,
        &set,
        &Workcell::default(),
        &params,
        redesign,
        trials,
        seed,
    )
    .unwrap()
    .report;
    if flags.iter().any(|f| *f == "--json") {
        println!("{}", serde_json::to_string_pretty(&r).unwrap());
    }
    println!(
        "{path}: {} blocks, {trials} trials: reset adjusted {:.1}%, placed correct {:.1}%, end state {:.1}%, completed {:.1}%  ({:.1} s)",
        r.blocks,
        r.reset_adjusted_pct,
        r.placed_correct_pct,
        r.end_state_pct,
        r.completion_pct,
        t.elapsed().as_secs_f64()
    );
    for tr in &r.per_trial {
        println!(
            "  trial {}: adjusted {}, reorient {}, regrasp fail {}, grasp fail {}, frames {}, plans {}, placed {}/{}, end {}/{}, {}{}  [{:.1} s sim, {:.1} s wall]",
            tr.trial,
            tr.reset_adjusted,
            tr.reorientations,
            tr.regrasp_failures,
            tr.grasp_failures,
            tr.perception_frames,
            tr.plans,
            tr.placed_correct,
            r.blocks,
            tr.end_correct,
            r.blocks,
            if tr.completed {
                "COMPLETE"
            } else {
                "incomplete"
            },
            tr.failure
                .as_ref()
                .map(|f| format!(" ({f})"))
                .unwrap_or_default(),
            tr.sim_seconds,
            tr.wall_seconds
        );
        for n in &tr.notes {
            println!("      note: {n}");
        }
        for c in &tr.robot_contacts {
            println!(
                "      contact: {} touched {:?}{} while {}: {:.1} N max, {:.2} s, pushed {:.1} mm",
                c.part,
                c.name,
                if c.in_structure { " (built)" } else { "" },
                c.during,
                c.max_force_n,
                c.seconds,
                c.pushed_mm
            );
        }
        for i in &tr.interventions {
            println!(
                "      intervention: {} {:?}: {} ({})",
                i.block, i.name, i.reason, i.when
            );
        }
        for b in &tr.blocks {
            if !b.end_correct {
                println!(
                    "      block {} {:?}: placed {} err {:.1} mm {:.3} rad; end err {:.1} mm {:.3} rad",
                    b.index,
                    b.name,
                    b.placed,
                    b.placed_error_mm,
                    b.placed_error_rad,
                    b.end_error_mm,
                    b.end_error_rad
                );
            }
        }
    }
}
