//! `bloxnet assemble --sim`: robot trials in the digital twin (reset by the tilt
//! plate, perception of synthetic frames, planning, execution with grasp and place
//! errors), reported as the paper's Table II / III columns.

use crate::commands::assemble::AssembleArgs;
use crate::commands::plan::workcell;
use crate::error::CliError;
use crate::load;
use blox_core::InputError;
use blox_twin::{PrepareError, SimReport, TwinParams, evaluate_design};
use serde_json::json;
use std::time::Instant;

pub fn run(args: &AssembleArgs) -> Result<i32, CliError> {
    let set = load::blockset(args.blockset.as_deref())?;
    let w = workcell(args.workcell.as_deref())?;
    if args.trials == 0 {
        return Err(CliError::Usage("--trials must be at least 1".into()));
    }
    for (name, v) in [
        ("--place-sigma-mm", args.place_sigma_mm),
        ("--yaw-sigma-deg", args.yaw_sigma_deg),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CliError::Usage(format!(
                "{name} must be a number >= 0, got {v}"
            )));
        }
    }
    let loaded = load::design(&args.design, &set)?;
    // --require is checked before the work, not after it.
    super::required_completion(args.require, 100.0)?;
    let mut design = loaded.design;
    if design.name.is_none() {
        design.name = args
            .design
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
    }
    let t = Instant::now();
    let params = TwinParams {
        singulated: args.singulated,
        place_sigma_mm: args.place_sigma_mm,
        place_yaw_sigma_deg: args.yaw_sigma_deg,
        ..TwinParams::default()
    };
    let eval = evaluate_design(
        &design,
        &set,
        &w,
        &params,
        !args.no_redesign,
        args.trials,
        args.seed,
    )
    .map_err(|e| match e {
        PrepareError::Redesign(e) => {
            CliError::Usage(format!("the redesign refused the design: {e}"))
        }
        PrepareError::Inventory(e) => CliError::Input(InputError::new(
            format!("{} (against the block set)", args.design.display()),
            e.problems,
        )),
    })?;
    let report = eval.report;
    let seconds = t.elapsed().as_secs_f64();
    if args.json {
        let mut v = serde_json::to_value(&report).expect("report serialises");
        v["redesign"] = match &eval.prepared.redesign {
            Some(note) => serde_json::to_value(note).expect("note serialises"),
            None => json!(false),
        };
        v["seconds"] = seconds.into();
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
    } else {
        print_summary(
            &args.design.display().to_string(),
            &report,
            !args.no_redesign,
            seconds,
        );
    }
    super::required_completion(args.require, report.completion_pct)
}

fn print_summary(what: &str, r: &SimReport, redesigned: bool, seconds: f64) {
    println!(
        "{what}: {} blocks, {} trials in the digital twin ({}, {}), seed {}  ({seconds:.1} s)",
        r.blocks,
        r.trials,
        if redesigned {
            "redesigned"
        } else {
            "no redesign"
        },
        if r.params.singulated {
            "blocks singulated"
        } else {
            "tilt-plate reset"
        },
        r.seed
    );
    println!(
        "  blocks adjusted during reset {:.1}%   correct blocks placed {:.1}%   correct in end state {:.1}%   assemblies completed {:.1}%",
        r.reset_adjusted_pct, r.placed_correct_pct, r.end_state_pct, r.completion_pct
    );
    if !r.failure_reasons.is_empty() {
        let why: Vec<String> = r
            .failure_reasons
            .iter()
            .map(|(k, n)| format!("{} {n}", k.as_str()))
            .collect();
        println!("  trials that failed, by reason: {}", why.join(", "));
    }
    if r.trials_with_structure_contact > 0 {
        println!(
            "  the robot touched the structure in {} of {} trials",
            r.trials_with_structure_contact, r.trials
        );
    }
    println!(
        "{:>5} {:>9} {:>9} {:>8} {:>6}  result",
        "trial", "adjusted", "reorient", "placed", "end"
    );
    for t in &r.per_trial {
        println!(
            "{:>5} {:>9} {:>9} {:>5}/{:<2} {:>3}/{:<2}  {}{}",
            t.trial,
            t.reset_adjusted,
            t.reorientations,
            t.placed_correct,
            r.blocks,
            t.end_correct,
            r.blocks,
            if t.completed {
                "complete"
            } else {
                "incomplete"
            },
            t.failure
                .as_ref()
                .map(|f| format!(": {f}"))
                .unwrap_or_default()
        );
    }
}
