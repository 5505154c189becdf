//! `bloxnet eval ...`: the paper's tables over a batch folder (`bloxnet batch`).
//!
//! - `recognizability DIR --n 5,10,15,20`: Table I, any VLM as the judge (cached);
//! - `constructability DIR --trials 10`: Tables II and III from the digital twin;
//! - `report DIR`: report.md / report.json, the contact sheet and the plots.
//!
//! Each command rewrites the report, so it always shows everything run so far.

use crate::commands::vlm_args::{VlmArgs, runtime};
use crate::error::CliError;
use crate::load;
use blox_eval::batch::read_list;
use blox_eval::metrics::parse_ns;
use blox_eval::{
    ConstructabilityOptions, ObjectList, RecognizabilityOptions, run_constructability,
    run_recognizability, write_report,
};
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand)]
pub enum EvalCommand {
    /// Table I: the judge sees each design's iso render and N labels (the true one and N-1 seeded distractors) and ranks them; Top-1, average and relative ranking per N.
    Recognizability(RecognizabilityArgs),
    /// Tables II and III: digital-twin builds of every finished design (tilt-plate reset after redesign; singulated with and without redesign).
    Constructability(ConstructabilityArgs),
    /// Write report.md, report.json, contact_sheet.png and plots/ from what has been run.
    Report(ReportArgs),
}

impl EvalCommand {
    pub fn json(&self) -> bool {
        match self {
            EvalCommand::Recognizability(a) => a.json,
            EvalCommand::Constructability(a) => a.json,
            EvalCommand::Report(a) => a.json,
        }
    }
}

#[derive(clap::Args)]
pub struct RecognizabilityArgs {
    /// Batch folder (from `bloxnet batch`).
    pub dir: PathBuf,
    /// Numbers of labels shown, comma-separated (the paper: 5,10,15,20).
    #[arg(long, default_value = "5,10,15,20")]
    pub n: String,
    /// Seed of the distractors and shuffles (per design and N) and of the requests.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Print Table I as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct ConstructabilityArgs {
    /// Batch folder (from `bloxnet batch`).
    pub dir: PathBuf,
    /// Digital-twin trials per design and condition.
    #[arg(long, default_value_t = 10)]
    pub trials: u32,
    /// Seed of the trials (the same for every design).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which tables: ii, iii or both.
    #[arg(long, default_value = "both", value_parser = ["ii", "iii", "both"])]
    pub tables: String,
    /// Only the first K finished designs (list order).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Block set for every design (default: each run's own blockset.json).
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Print the tables as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Batch folder (from `bloxnet batch`).
    pub dir: PathBuf,
    /// Print report.json.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: &EvalCommand) -> Result<i32, CliError> {
    match cmd {
        EvalCommand::Recognizability(a) => recognizability(a),
        EvalCommand::Constructability(a) => constructability(a),
        EvalCommand::Report(a) => report(a),
    }
}

fn usage(e: impl ToString) -> CliError {
    CliError::Usage(e.to_string())
}

/// Rewrites the report; prints where it is unless `quiet`.
fn refresh_report(dir: &Path, list: &ObjectList, quiet: bool) -> Result<(), CliError> {
    write_report(dir, list).map_err(usage)?;
    if !quiet {
        println!("report: {}", dir.join("report.md").display());
    }
    Ok(())
}

fn recognizability(a: &RecognizabilityArgs) -> Result<i32, CliError> {
    let list = read_list(&a.dir).map_err(usage)?;
    let ns = parse_ns(&a.n).map_err(CliError::usage)?;
    if !a.vlm.is_configured() {
        return Err(CliError::Usage(
            "recognizability needs a VLM as the judge: set OPENAI_API_KEY (api.openai.com), \
             or give --vlm-url / OPENAI_BASE_URL for a local OpenAI-compatible server"
                .into(),
        ));
    }
    let client = a.vlm.client(a.seed, &a.dir)?;
    let mut opts = RecognizabilityOptions::new(ns, a.seed, a.vlm.model.clone());
    opts.endpoint = client.endpoint.clone();
    opts.cache_dir = client.cache.dir.clone();
    opts.http = Some(client.stats.clone());
    if !a.json {
        eprintln!(
            "judge: {} at {}; N = {:?}, seed {}",
            opts.model, opts.endpoint, opts.ns, opts.seed
        );
    }
    let r = runtime()?
        .block_on(run_recognizability(&a.dir, &list, client.vlm, &opts))
        .map_err(usage)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.metrics).unwrap());
    } else {
        println!(
            "Table I over {} designs ({} calls, {} from the cache, {} errors):",
            r.designs, r.calls, r.cache_hits, r.errors
        );
        println!("   N  Top-1   avg rank  rel rank  (chance Top-1)");
        for m in &r.metrics {
            println!(
                "{:>4}  {:>5.1}%  {:>8.2}  {:>8.3}  ({:.1}%)",
                m.n, m.top1_pct, m.average_rank, m.relative_rank, m.chance_top1_pct
            );
        }
        println!(
            "details: {}",
            a.dir.join(blox_eval::recognizability::RESULTS).display()
        );
    }
    refresh_report(&a.dir, &list, a.json)?;
    Ok(if r.errors > 0 { 1 } else { 0 })
}

fn constructability(a: &ConstructabilityArgs) -> Result<i32, CliError> {
    let list = read_list(&a.dir).map_err(usage)?;
    let mut opts = ConstructabilityOptions::new(a.trials, a.seed);
    opts.table_ii = a.tables != "iii";
    opts.table_iii = a.tables != "ii";
    opts.limit = a.limit;
    if let Some(p) = &a.blockset {
        opts.blockset = Some(load::blockset(Some(p))?);
    }
    // Created at the first design, when the count is known.
    let bar: std::sync::OnceLock<crate::progress::Progress> = std::sync::OnceLock::new();
    let progress = |row: &blox_eval::constructability::DesignRow, k: usize, total: usize| {
        let bar = bar
            .get_or_init(|| crate::progress::Progress::new(Some(total as u64), "designs", a.json));
        let pct = |c: &Option<blox_eval::constructability::ConditionResult>| {
            c.as_ref()
                .map_or("-".into(), |c| format!("{:.0}%", c.completion_pct))
        };
        bar.item(&format!(
            "[{k}/{total}] {}: completed {} (II), {} -> {} (III, without -> with redesign){}",
            row.name,
            pct(&row.table_ii),
            pct(&row.table_iii_as_designed),
            pct(&row.table_iii_redesigned),
            row.error
                .as_ref()
                .map_or(String::new(), |e| format!("; error: {e}"))
        ));
    };
    let r = run_constructability(&a.dir, &list, &opts, &progress).map_err(usage)?;
    if let Some(b) = bar.get() {
        b.finish();
    }
    if a.json {
        let v = serde_json::json!({
            "trials": r.trials, "seed": r.seed,
            "mean_table_ii": r.mean_table_ii,
            "mean_table_iii_as_designed": r.mean_table_iii_as_designed,
            "mean_table_iii_redesigned": r.mean_table_iii_redesigned,
            "designs": r.designs.len(), "errors": r.errors,
            "wall_seconds": r.wall_seconds, "throughput": r.throughput,
        });
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
    } else {
        println!(
            "{} designs, {} trials each, seed {} ({:.1} s{}):",
            r.designs.len(),
            r.trials,
            r.seed,
            r.wall_seconds,
            r.throughput
                .as_ref()
                .filter(|t| t.done > 0)
                .map_or(String::new(), |t| format!("; {}", t.line()))
        );
        if let Some(m) = &r.mean_table_ii {
            println!(
                "Table II (reset, redesigned): {:.1}% blocks adjusted during reset, {:.1}% correct blocks placed, {:.1}% assemblies completed",
                m.reset_adjusted_pct, m.placed_correct_pct, m.completion_pct
            );
        }
        for (label, m) in [
            ("as designed", &r.mean_table_iii_as_designed),
            ("redesigned ", &r.mean_table_iii_redesigned),
        ] {
            if let Some(m) = m {
                println!(
                    "Table III ({label}): {:.1}% placed correct, {:.1}% correct in the end state, {:.1}% full completion",
                    m.placed_correct_pct, m.end_state_pct, m.completion_pct
                );
            }
        }
        println!(
            "details: {}",
            a.dir.join(blox_eval::constructability::RESULTS).display()
        );
    }
    refresh_report(&a.dir, &list, a.json)?;
    Ok(if r.errors > 0 { 1 } else { 0 })
}

fn report(a: &ReportArgs) -> Result<i32, CliError> {
    let list = read_list(&a.dir).map_err(usage)?;
    let files = write_report(&a.dir, &list).map_err(usage)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&files.report).unwrap());
    } else {
        for f in &files.files {
            println!("{}", a.dir.join(f).display());
        }
    }
    Ok(0)
}
