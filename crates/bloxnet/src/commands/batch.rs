//! `bloxnet batch --out DIR`: `bloxnet design` for every object of a list (the
//! shipped 200-object benchmark by default), resumable, bounded, shardable
//! (`--shard K/N` for array jobs), with a progress line and ETA on stderr.
//! The folder layout and what "finished" means are in `blox_eval::batch`.

use crate::commands::vlm_args::{VlmArgs, runtime};
use crate::error::CliError;
use crate::load;
use blox_eval::batch::{BatchPlan, ObjectRow, Tally};
use blox_eval::{BatchOptions, BatchProgress, DesignSource, ObjectList, Shard, run_batch};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(clap::Args)]
#[command(
    after_help = "Finished objects (a DONE marker in DIR/objects/<slug>/) are skipped, so \
the same command run again resumes an interrupted batch and retries the failed objects. Shards of \
one list may run at once into the same DIR (Slurm: --shard $SLURM_ARRAY_TASK_ID/N; Kubernetes \
indexed jobs: --shard $JOB_COMPLETION_INDEX/N). Then `bloxnet eval recognizability DIR`, \
`bloxnet eval constructability DIR`, `bloxnet eval report DIR`."
)]
pub struct BatchArgs {
    /// Object list: a JSON list of names or of {"name", "category", "aliases"}; default: the shipped 200-object benchmark.
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Batch folder (created; finished objects in it are kept and skipped).
    #[arg(long)]
    pub out: PathBuf,
    /// Run only shard K of N (0 <= K < N): objects K, K+N, K+2N, ... of the list.
    #[arg(long)]
    pub shard: Option<String>,
    /// Objects designed at once (default 4 with a VLM, 1 offline).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Candidate designs per object (default 10 with a VLM, 1 offline).
    #[arg(long)]
    pub candidates: Option<usize>,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Seed of every object's run (requests, retry jitter, offline fit).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Side of the images shown to the model (px).
    #[arg(long, default_value_t = 512)]
    pub image_size: u32,
    /// Use the offline designer even if a VLM is configured.
    #[arg(long)]
    pub offline: bool,
    /// Folder of imported silhouette sets for the offline designer.
    #[arg(long)]
    pub silhouettes_dir: Option<PathBuf>,
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Print the batch summary as JSON (no progress lines).
    #[arg(long)]
    pub json: bool,
}

/// The batch on stderr ([`crate::progress`]): a bar of objects with rate and ETA on a
/// terminal, one line per finished object on a pipe, nothing under `--json`.
struct BatchLine(Mutex<Option<crate::progress::Progress>>, bool);

impl BatchProgress for BatchLine {
    fn planned(&self, plan: &BatchPlan) {
        let p = crate::progress::Progress::new(Some(plan.to_do as u64), "objects", self.1);
        p.line(&format!(
            "batch: {} objects, {} finished earlier (skipped), {} to do",
            plan.in_shard, plan.already_done, plan.to_do
        ));
        *self.0.lock().unwrap() = Some(p);
    }
    fn finished(&self, row: &ObjectRow, t: &Tally) {
        let what = match row.status.as_str() {
            "failed" => format!(
                "FAILED ({})",
                row.error
                    .as_deref()
                    .unwrap_or("")
                    .chars()
                    .take(80)
                    .collect::<String>()
            ),
            _ => format!(
                "{}, {} blocks",
                if row.stable == Some(true) {
                    "stable"
                } else {
                    "NOT stable"
                },
                row.blocks.unwrap_or(0)
            ),
        };
        if let Some(p) = self.0.lock().unwrap().as_ref() {
            p.item(&format!(
                "[{}/{}] {}: {what} ({:.1} s), {} failed",
                t.finished, t.to_do, row.name, row.seconds, t.failed
            ));
        }
    }
}

pub fn run(args: &BatchArgs) -> Result<i32, CliError> {
    let list = match &args.objects {
        Some(p) => ObjectList::from_file(p).map_err(|e| CliError::Usage(e.to_string()))?,
        None => ObjectList::builtin(),
    };
    let shard = args
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(CliError::usage)?;
    let blockset = load::blockset(args.blockset.as_deref())?;
    let source = if args.offline || !args.vlm.is_configured() {
        DesignSource::Offline {
            library: Arc::new(crate::commands::silhouettes::library(
                args.silhouettes_dir.as_deref(),
            )?),
            reason: if args.offline {
                "--offline".into()
            } else {
                "no VLM is configured".into()
            },
        }
    } else {
        DesignSource::Vlm {
            config: args.vlm.config(args.seed)?,
            model: args.vlm.model.clone(),
            cache_dir: args.vlm.cache_folder(&args.out),
        }
    };
    if !args.json {
        match &source {
            DesignSource::Offline { reason, .. } => eprintln!("designer: offline ({reason})"),
            DesignSource::Vlm { config, model, .. } => {
                eprintln!("designer: vlm ({model} at {})", config.public_endpoint())
            }
        }
    }
    let opts = BatchOptions {
        source,
        blockset,
        candidates: args.candidates,
        seed: args.seed,
        image_size: args.image_size,
        jobs: args.jobs,
        shard,
    };
    let progress = Arc::new(BatchLine(Mutex::new(None), args.json));
    let summary = runtime()?
        .block_on(run_batch(&args.out, &list, &opts, progress))
        .map_err(|e| CliError::Usage(e.to_string()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary).unwrap());
    } else {
        println!(
            "{} objects{}: {} designed now, {} finished earlier, {} failed; {} stable; {} HTTP requests, {:.1} s -> {}",
            summary.objects,
            shard.map_or(String::new(), |s| format!(" (shard {s})")),
            summary.done,
            summary.skipped,
            summary.failed,
            summary.stable,
            summary.http_requests,
            summary.wall_seconds,
            args.out.join(Shard::summary_name(shard)).display()
        );
        if let Some(t) = summary.throughput.as_ref().filter(|t| t.done > 0) {
            println!("throughput: {}", t.line());
        }
        for r in summary.rows.iter().filter(|r| r.status == "failed") {
            println!("  failed: {}: {}", r.name, r.error.as_deref().unwrap_or(""));
        }
        if summary.failed > 0 {
            println!("run the same command again to retry the failed objects");
        }
    }
    Ok(if summary.failed > 0 { 1 } else { 0 })
}
