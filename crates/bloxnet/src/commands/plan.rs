//! `bloxnet plan`: the robot plan for building a design from the blocks seen on the
//! tray (assignment, re-orientation with the bracket, pick and place), checked for
//! reachability and collisions, written as JSON with numbered human-readable steps.

use crate::error::CliError;
use crate::load;
use blox_core::{Assignment, BlockSet, Design};
use blox_robot::check::{PlanFailure, plan_checked};
use blox_robot::planner::standing_low_first_order;
use blox_robot::{CheckReport, Joints, Plan, PlanOptions, Scene, StepKind, Workcell};
use blox_sim::PhysicsParams;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct PlanArgs {
    /// Design JSON: the official VLM list, or {"name", "blocks": [...]}.
    pub design: PathBuf,
    /// Detected blocks: {"blocks": [...]} or a `bloxnet perceive --json` report.
    #[arg(long)]
    pub scene: PathBuf,
    /// Where to write the plan JSON.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Workcell JSON; default: the built-in one (fixtures/workcell/default.json).
    #[arg(long)]
    pub workcell: Option<PathBuf>,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Append the reset: an end-state capture and the press on the tilt plate.
    #[arg(long)]
    pub reset: bool,
    /// Print one JSON object instead of the numbered steps.
    #[arg(long)]
    pub json: bool,
}

/// The workcell at `path`, or the built-in default.
pub fn workcell(path: Option<&Path>) -> Result<Workcell, CliError> {
    Ok(match path {
        Some(p) => Workcell::from_file(p)?,
        None => Workcell::default(),
    })
}

/// A design loaded and matched once, with its fallback build order simulated
/// once, planned against any scene and start (`plan`, and each capture of
/// `assemble --robot --capture-cmd`).
pub struct Planner {
    design: Design,
    assignments: Vec<Assignment>,
    set: BlockSet,
    w: Workcell,
    fallback: Option<Vec<usize>>,
}

impl Planner {
    pub fn new(path: &Path, set: &BlockSet, w: &Workcell) -> Result<Planner, CliError> {
        let mut loaded = load::design(path, set)?;
        if loaded.design.name.is_none() {
            loaded.design.name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
        let fallback = standing_low_first_order(&loaded.design, &PhysicsParams::for_blockset(set));
        Ok(Planner {
            design: loaded.design,
            assignments: loaded.assignments,
            set: set.clone(),
            w: w.clone(),
            fallback,
        })
    }

    pub fn set(&self) -> &BlockSet {
        &self.set
    }

    /// A checked plan with the robot starting at `start` (default: home), and the
    /// reset appended when asked; a refusal is the reason, for exit code 1.
    pub fn plan(
        &self,
        scene: &Scene,
        start: Option<Joints>,
        reset: bool,
    ) -> Result<(Plan, CheckReport), PlanFailure> {
        let opts = PlanOptions {
            start_joints: start,
            reset,
            ..PlanOptions::default()
        };
        plan_checked(
            &self.design,
            &self.assignments,
            &self.set,
            scene,
            &self.w,
            &opts,
            self.fallback.as_deref(),
        )
    }
}

/// Plans and checks a design file against a scene file; a refusal is the reason,
/// for exit code 1.
pub fn make_plan(
    design: &Path,
    scene: &Path,
    set: &BlockSet,
    w: &Workcell,
    reset: bool,
) -> Result<Result<(Plan, CheckReport), PlanFailure>, CliError> {
    let planner = Planner::new(design, set, w)?;
    let scene = Scene::from_file(scene, set)?;
    Ok(planner.plan(&scene, None, reset))
}

pub fn run(args: &PlanArgs) -> Result<i32, CliError> {
    let set = load::blockset(args.blockset.as_deref())?;
    let w = workcell(args.workcell.as_deref())?;
    let (plan, report) = match make_plan(&args.design, &args.scene, &set, &w, args.reset)? {
        Ok(x) => x,
        Err(reason) => {
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(
                        &json!({"ok": false, "refused": reason.to_string()})
                    )
                    .unwrap()
                );
            } else {
                println!("{}: REFUSED: {reason}", args.design.display());
            }
            return Ok(1);
        }
    };
    std::fs::write(&args.output, plan.to_json_pretty())
        .map_err(|e| CliError::write(&args.output, e))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "ok": true,
                "plan": args.output,
                "steps": plan.steps.len(),
                "places": plan.count(StepKind::Place),
                "bracket_cycles": plan.count(StepKind::BracketPlace),
                "captures": plan.count(StepKind::Perceive),
                "segments": plan.segments().len(),
                "check": report,
                "text": plan.steps.iter().map(|s| json!({"n": s.n, "kind": s.kind, "text": s.text, "provisional": s.provisional})).collect::<Vec<_>>(),
                "notes": plan.notes,
            }))
            .unwrap()
        );
    } else {
        println!(
            "{}: {} steps ({} placements, {} re-orientations), checked: min clearance {:.1} mm, {} samples; wrote {}",
            args.design.display(),
            plan.steps.len(),
            plan.count(StepKind::Place),
            plan.count(StepKind::BracketPlace),
            report.min_clearance_mm,
            report.samples,
            args.output.display()
        );
        print!("{}", plan.describe());
        for n in &plan.notes {
            println!("note: {n}");
        }
    }
    Ok(0)
}
