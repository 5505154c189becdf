//! `bloxnet robustness`: simulated construction trials under placement noise, giving
//! the paper's constructability metrics (placed correct, end state, full completion).

use crate::error::CliError;
use crate::load;
use blox_redesign::{RobustnessParams, RobustnessReport, robustness};
use blox_sim::PhysicsParams;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct RobustnessArgs {
    /// Design JSON: the official VLM list, or {"name", "blocks": [...]}.
    pub design: PathBuf,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Number of simulated constructions.
    #[arg(long, default_value_t = 100)]
    pub trials: u32,
    /// Standard deviation (mm) of the Gaussian noise on each block's x and y.
    #[arg(long, default_value_t = 2.0)]
    pub noise_mm: f64,
    /// Standard deviation (deg) of the Gaussian noise on each block's yaw.
    #[arg(long, default_value_t = 2.0)]
    pub yaw_noise_deg: f64,
    /// Seed of the noise (trial k uses stream k of ChaCha8 seeded with it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object (with every trial) instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Exit 1 when fewer than PCT % of the trials complete (the design failed).
    #[arg(long, value_name = "PCT")]
    pub require: Option<f64>,
}

impl RobustnessArgs {
    pub fn params(&self) -> RobustnessParams {
        RobustnessParams {
            trials: self.trials,
            noise_mm: self.noise_mm,
            yaw_noise_deg: self.yaw_noise_deg,
            seed: self.seed,
            ..Default::default()
        }
    }
}

pub fn run(args: &RobustnessArgs) -> Result<i32, CliError> {
    let set = load::blockset(args.blockset.as_deref())?;
    let loaded = load::design(&args.design, &set)?;
    // --require is checked before the work, not after it.
    super::required_completion(args.require, 100.0)?;
    let physics = PhysicsParams::for_blockset(&set);
    let t = Instant::now();
    let bar = crate::progress::Progress::new(None, "", args.json);
    bar.status(&format!("{} trials", args.trials), false);
    let report = robustness(&loaded.design, &args.params(), &physics)
        .map_err(|e| CliError::Usage(format!("bad robustness parameters: {e}")))?;
    bar.finish();
    let seconds = t.elapsed().as_secs_f64();
    if args.json {
        let mut v = serde_json::to_value(&report).expect("report serialises");
        v["seconds"] = seconds.into();
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
    } else {
        print_summary(&args.design.display().to_string(), &report, seconds);
    }
    super::required_completion(args.require, report.completion_pct)
}

/// The human summary of a robustness report.
pub fn print_summary(what: &str, r: &RobustnessReport, seconds: f64) {
    println!(
        "{what}: {} trials, noise {} mm / {} deg, seed {}  ({:.1} s)",
        r.params.trials, r.params.noise_mm, r.params.yaw_noise_deg, r.seed, seconds
    );
    println!(
        "  placed correct {:.1}%   correct in end state {:.1}%   full completion {:.1}%",
        r.placed_correct_pct, r.end_state_pct, r.completion_pct
    );
    println!("{:>3}  {:<16} {:>8} {:>8}", "n", "block", "placed%", "end%");
    for b in &r.per_block {
        println!(
            "{:>3}  {:<16} {:>8.1} {:>8.1}",
            b.index,
            super::redesign::truncate(&b.name, 16),
            b.placed_correct_pct,
            b.end_state_pct
        );
    }
}
