//! `bloxnet redesign`: Phase II, the perturbation-based redesign. Writes the
//! redesigned design (form (b): name, blocks with z and type) and prints a per-block
//! summary or the JSON report; `--report DIR` also writes report.json, before/after
//! iso renders side by side and, with `--robustness-trials`, robustness before/after.

use crate::error::CliError;
use crate::load;
use blox_redesign::{
    Criterion, Outcome, ProbeMode, Progress, RedesignParams, RedesignReport, RobustnessParams,
    redesign_with_progress, robustness,
};
use blox_render::{OrthoOptions, Style, View, render_ortho, scene_from_blocks, side_by_side};
use blox_sim::PhysicsParams;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct RedesignArgs {
    /// Design JSON: the official VLM list, or {"name", "blocks": [...]}.
    pub design: PathBuf,
    /// Where to write the redesigned design (JSON, form {"name", "blocks"}).
    #[arg(short, long, value_name = "OUT.json")]
    pub output: PathBuf,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Collision threshold (mm): side-by-side gaps below it are widened.
    #[arg(long, value_name = "MM")]
    pub threshold_mm: Option<f64>,
    /// Radius of the outermost sample circle (mm; paper: 15).
    #[arg(long, value_name = "MM")]
    pub radius_mm: Option<f64>,
    /// Radius of the innermost sample circle (mm; paper: 1).
    #[arg(long, value_name = "MM")]
    pub min_radius_mm: Option<f64>,
    /// Number of sample circles (paper: 10).
    #[arg(long)]
    pub circles: Option<u32>,
    /// Samples per circle (paper: 8).
    #[arg(long)]
    pub samples_per_circle: Option<u32>,
    /// Visits per block at most (paper: 10).
    #[arg(long)]
    pub max_visits: Option<u32>,
    /// Least static margin (load factor) a block must keep where it stands; a block
    /// below it is moved like an unstable one (criterion 4). Default 0.2; 0 turns it
    /// off, with --paper.
    #[arg(long, value_name = "M")]
    pub min_margin: Option<f64>,
    /// The paper's redesign: its three criteria only, no margin criterion and no
    /// robustness check at the end.
    #[arg(long, conflicts_with_all = ["min_margin", "require_robust"])]
    pub paper: bool,
    /// Exit 1 unless the result is robust (every prefix: margin >= 0.2 and standing
    /// in 4 seeded copies with every block 1 mm / 1 deg off); the blocks it could not
    /// make robust are named either way.
    #[arg(long)]
    pub require_robust: bool,
    /// Simulate every sample for the full 500 steps (no rest exit, no inference along
    /// rays): slower, for checking.
    #[arg(long)]
    pub exact_probes: bool,
    /// Write report.json, before/after renders and robustness reports into DIR.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// With --report: simulated construction trials before and after (0: none).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub robustness_trials: u32,
    /// Seed of the robustness trials.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the JSON report instead of the table (and no progress lines).
    #[arg(long)]
    pub json: bool,
}

impl RedesignArgs {
    fn params(&self) -> RedesignParams {
        let mut p = if self.paper {
            RedesignParams::paper()
        } else {
            RedesignParams::default()
        };
        if let Some(v) = self.min_margin {
            p.min_margin = v;
        }
        if let Some(v) = self.threshold_mm {
            p.threshold_mm = v;
        }
        if let Some(v) = self.radius_mm {
            p.max_radius_mm = v;
        }
        if let Some(v) = self.min_radius_mm {
            p.min_radius_mm = v;
        }
        if let Some(v) = self.circles {
            p.circles = v;
        }
        if let Some(v) = self.samples_per_circle {
            p.samples_per_circle = v;
        }
        if let Some(v) = self.max_visits {
            p.max_visits = v;
        }
        if self.exact_probes {
            p.probe = ProbeMode::Stands;
            p.ray_inference = false;
        }
        p
    }
}

pub fn run(args: &RedesignArgs) -> Result<i32, CliError> {
    let set = load::blockset(args.blockset.as_deref())?;
    let loaded = load::design(&args.design, &set)?;
    let params = args.params();
    params
        .validate()
        .map_err(|e| CliError::Usage(format!("bad redesign parameters: {e}")))?;
    let physics = PhysicsParams::for_blockset(&set);
    // Fail before the work, not after it, if the output cannot be written there.
    if let Some(parent) = args.output.parent()
        && !parent.as_os_str().is_empty()
        && !parent.is_dir()
    {
        return Err(CliError::write(&args.output, "no such directory"));
    }
    let quiet = args.json;
    let t = Instant::now();
    let bar = crate::progress::Progress::new(None, "block visits", quiet);
    let mut progress = |p: Progress<'_>| {
        bar.status(
            &format!(
                "pass {} block {} {:?}: visit {}, {}",
                p.pass,
                p.index,
                p.name,
                p.record.visit,
                describe(&p.record.fired, &p.record.outcome)
            ),
            true,
        );
    };
    let result = redesign_with_progress(&loaded.design, &params, &physics, &mut progress)
        .map_err(|e| CliError::Usage(format!("cannot redesign: {e}")))?;
    bar.finish();
    let seconds = t.elapsed().as_secs_f64();
    std::fs::write(&args.output, result.design.to_json_pretty() + "\n")
        .map_err(|e| CliError::write(&args.output, e))?;
    let robustness_json = match &args.report {
        Some(dir) => Some(write_report_dir(
            dir,
            args,
            &loaded.design,
            &result.design,
            &result.report,
            &physics,
            quiet,
        )?),
        None => None,
    };
    if args.json {
        let mut v = serde_json::to_value(&result.report).expect("report serialises");
        v["output"] = json!(args.output);
        v["seconds"] = seconds.into();
        if let Some(r) = robustness_json {
            v["robustness"] = r;
        }
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
    } else {
        print_table(args, &result.report, &result.design.blocks, seconds);
    }
    let robust = result
        .report
        .robustness_after
        .as_ref()
        .is_some_and(|r| r.robust);
    Ok(
        if !result.report.after.stable || (args.require_robust && !robust) {
            1
        } else {
            0
        },
    )
}

/// Writes report.json, before_after_iso.png and (with trials) the robustness reports.
fn write_report_dir(
    dir: &Path,
    args: &RedesignArgs,
    before: &blox_core::Design,
    after: &blox_core::Design,
    report: &RedesignReport,
    physics: &PhysicsParams,
    quiet: bool,
) -> Result<serde_json::Value, CliError> {
    std::fs::create_dir_all(dir).map_err(|e| CliError::write(dir, e))?;
    let render = |d: &blox_core::Design| {
        let scene = scene_from_blocks(&d.blocks, &Style::Design);
        render_ortho(&scene, &OrthoOptions::new(View::Iso, 640))
            .map_err(|e| CliError::Usage(format!("cannot render: {e}")))
    };
    let (fb, fa) = (render(before)?, render(after)?);
    let png = dir.join("before_after_iso.png");
    side_by_side(&[&fb, &fa], 8)
        .save_rgb_png(&png)
        .map_err(|e| CliError::write(&png, e))?;
    let design_path = dir.join("redesigned.json");
    std::fs::write(&design_path, after.to_json_pretty() + "\n")
        .map_err(|e| CliError::write(&design_path, e))?;
    let mut rob = serde_json::Value::Null;
    if args.robustness_trials > 0 {
        let p = RobustnessParams {
            trials: args.robustness_trials,
            seed: args.seed,
            ..Default::default()
        };
        if !quiet {
            eprintln!(
                "robustness: {} trials before and after (seed {})",
                p.trials, p.seed
            );
        }
        let rb = robustness(before, &p, physics)
            .map_err(|e| CliError::Usage(format!("bad robustness parameters: {e}")))?;
        let ra = robustness(after, &p, physics)
            .map_err(|e| CliError::Usage(format!("bad robustness parameters: {e}")))?;
        for (name, r) in [
            ("robustness_before.json", &rb),
            ("robustness_after.json", &ra),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, serde_json::to_string_pretty(r).unwrap() + "\n")
                .map_err(|e| CliError::write(&path, e))?;
        }
        if !quiet {
            for (what, r) in [("before", &rb), ("after", &ra)] {
                eprintln!(
                    "robustness {what}: placed correct {:.1}%, end state {:.1}%, full completion {:.1}%",
                    r.placed_correct_pct, r.end_state_pct, r.completion_pct
                );
            }
        }
        let short = |r: &blox_redesign::RobustnessReport| {
            json!({"placed_correct_pct": r.placed_correct_pct, "end_state_pct": r.end_state_pct,
                   "completion_pct": r.completion_pct, "trials": r.params.trials, "seed": r.seed})
        };
        rob = json!({"before": short(&rb), "after": short(&ra)});
    }
    let mut v = serde_json::to_value(report).expect("report serialises");
    v["robustness"] = rob.clone();
    v["design"] = json!(args.design);
    let path = dir.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap() + "\n")
        .map_err(|e| CliError::write(&path, e))?;
    Ok(rob)
}

fn criterion_name(c: Criterion) -> &'static str {
    match c {
        Criterion::TooClose => "too close",
        Criterion::InCollision => "in collision",
        Criterion::UnstableNearby => "unstable nearby",
        Criterion::LowMargin => "low margin",
    }
}

fn describe(fired: &[Criterion], outcome: &Outcome) -> String {
    let what: Vec<&str> = fired.iter().map(|c| criterion_name(*c)).collect();
    let o = match outcome {
        Outcome::Clear => "clear".to_owned(),
        Outcome::Moved { distance_mm, .. } => format!("moved {distance_mm:.1} mm"),
        Outcome::NoGoodSample => "no stable collision-free sample".to_owned(),
        Outcome::TooSmall { distance_mm } => format!("mean {distance_mm:.2} mm away: kept"),
        Outcome::Rejected { reason, .. } => format!("move rejected: {reason}"),
    };
    if what.is_empty() {
        o
    } else {
        format!("{} -> {o}", what.join(" + "))
    }
}

/// `blocks`: the design's blocks (the redesign keeps their order and names).
fn print_table(args: &RedesignArgs, r: &RedesignReport, blocks: &[blox_core::Block], seconds: f64) {
    println!(
        "{}: {} blocks, {} moved (mean {:.1} mm over moved blocks, max {:.1} mm), {} passes, {} visits  ({:.1} s)",
        args.design.display(),
        r.blocks.len(),
        r.blocks_moved,
        r.mean_move_of_moved_mm,
        r.max_move_mm,
        r.passes,
        r.visits,
        seconds
    );
    let verdict = |s: &blox_redesign::StabilitySummary| match s.first_unstable {
        None => "stable at every step".to_owned(),
        Some(i) => format!("UNSTABLE from block {i}"),
    };
    println!(
        "before: {}; after: {}; wrote {}",
        verdict(&r.before),
        verdict(&r.after),
        args.output.display()
    );
    println!(
        "{:>3}  {:<16} {:>6}  {:<34} {:>8}  status",
        "n", "block", "visits", "criteria (visit)", "move mm"
    );
    for b in &r.blocks {
        let mut crit: Vec<String> = Vec::new();
        for v in &b.records {
            for c in &v.fired {
                let n = match c {
                    Criterion::TooClose => 1,
                    Criterion::InCollision => 2,
                    Criterion::UnstableNearby => 3,
                    Criterion::LowMargin => 4,
                };
                crit.push(format!("{n}@{}", v.visit));
            }
        }
        let crit = if crit.is_empty() {
            "-".to_owned()
        } else {
            crit.join(" ")
        };
        let status = format!("{:?}", b.status).to_lowercase();
        println!(
            "{:>3}  {:<16} {:>6}  {:<34} {:>8.2}  {status}",
            b.index,
            truncate(&b.name, 16),
            b.visits,
            truncate(&crit, 34),
            b.move_distance_mm
        );
    }
    println!(
        "criteria: 1 too close to a block beside it, 2 in collision, 3 unstable at a nearby sample, 4 static margin below {}",
        r.params.min_margin
    );
    let robust_line = |x: &Option<blox_equilibrium::Robustness>| match x {
        None => "not checked".to_owned(),
        Some(v) => super::check::robust_verdict(v, blocks),
    };
    if let Some(o) = &r.params.robust_check {
        println!(
            "robustness ({}): before: {}; after: {}",
            super::check::robust_test(o),
            robust_line(&r.robustness_before),
            robust_line(&r.robustness_after)
        );
    }
    for b in &r.not_robust {
        println!(
            "  could not make block {} ({:?}) robust: {}",
            b.index, b.name, b.reason
        );
    }
}

pub fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_owned()
    } else {
        let mut t: String = s.chars().take(n - 1).collect();
        t.push('…');
        t
    }
}
