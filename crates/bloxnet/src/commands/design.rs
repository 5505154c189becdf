//! `bloxnet design "giraffe"`: Phase I — candidates from a VLM, checked in simulation,
//! rated and compared, the best written to `--out DIR/best/design.json`.
//!
//! The VLM is any OpenAI-compatible server: `OPENAI_API_KEY` for api.openai.com, or
//! `--vlm-url` / `OPENAI_BASE_URL` for a local one (no key needed). Answers are cached
//! by content (see `blox_vlm::cache`) so the same command run again costs nothing.
//!
//! With no VLM configured, or with `--offline`, the offline designer (`blox-offline`)
//! makes the candidates instead: the word's silhouette (a shipped or imported icon, or
//! block-font letters) fitted with blocks, rated by front-view IoU. One line on stderr
//! says which designer runs; the run folder is the same.
//!
//! With `--image PICTURE` the picture is the source: offline its silhouette (see
//! `blox_offline::picture`) is fitted instead of a word's; with a VLM it is the
//! reference every stage and the rating see. The word, if any, names the design.

use crate::commands::vlm_args::{Client, VlmArgs, runtime};
use crate::error::CliError;
use crate::load;
use blox_design::{
    CacheInfo, DesignConfig, Progress, RunFolder, RunSetup, VlmDesigner, VlmJudge, run_design,
    summary_json,
};
use blox_offline::{
    FitOptions, OfflineDesigner, OfflineJudge, Picture, copy_best_pictures, front_view_iou,
    read_picture,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(clap::Args)]
pub struct DesignArgs {
    /// What to build: a word or short phrase, e.g. "giraffe". With --image it is
    /// optional: it names the design and tells the VLM what the picture shows
    /// (default: the picture's file name).
    #[arg(required_unless_present = "image")]
    pub target: Option<String>,
    /// Design from a picture (PNG or JPEG). Offline, the picture becomes the
    /// silhouette the blocks are fitted to: the background is told from the border
    /// (one plain colour, a gentle gradient allowed, or transparent), specks and
    /// small holes are cleaned, a line sketch (dark strokes on white) is closed and
    /// filled, and the blocks take the picture's colours. With a VLM, every design
    /// stage and the rating see it as the reference ("make it look like this").
    /// The run folder keeps a copy (input.png/.jpg), what was understood
    /// (input-understood.png) and its SHA-256 (design.json, report.md); see
    /// `bloxnet silhouettes show --image`.
    #[arg(long, value_name = "PICTURE")]
    pub image: Option<PathBuf>,
    /// Candidate designs made in parallel (default 10 with a VLM, 1 offline).
    #[arg(long)]
    pub candidates: Option<usize>,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Run folder to write (created; an earlier run's folder is replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of every request and of the retry jitter; recorded in report.json.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Side of the images shown to the model (px).
    #[arg(long, default_value_t = 512)]
    pub image_size: u32,
    /// Look-and-revise rounds per candidate (0 to 5; 0 turns them off). A design the
    /// model's blind guesses do not name first (or rated below 4) goes back to its
    /// designer with the pictures and the guesses; the judge keeps whichever of the
    /// two it prefers in both orders. Each round costs up to 5 requests plus repairs.
    #[arg(long, default_value_t = 2)]
    pub look_rounds: usize,
    /// Print the report summary as JSON (no progress lines).
    #[arg(long)]
    pub json: bool,
    /// Use the offline designer (silhouette fitting) even if a VLM is configured.
    #[arg(long)]
    pub offline: bool,
    /// Folder of imported silhouette sets for the offline designer (see `bloxnet silhouettes`).
    #[arg(long)]
    pub silhouettes_dir: Option<PathBuf>,
    #[command(flatten)]
    pub vlm: VlmArgs,
}

/// Candidates on stderr ([`crate::progress`]): on a terminal a bar of finished
/// candidates with the latest status beside it; on a pipe one line per status
/// change; nothing under `--json`.
struct CandidateProgress(crate::progress::Progress);

impl CandidateProgress {
    fn new(n: usize, quiet: bool) -> CandidateProgress {
        CandidateProgress(crate::progress::Progress::new(
            Some(n as u64),
            "candidates",
            quiet,
        ))
    }
}

fn one_line(s: &str, max: usize) -> String {
    let s: String = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if s.chars().count() <= max {
        s
    } else {
        let mut t: String = s.chars().take(max - 1).collect();
        t.push('…');
        t
    }
}

impl Progress for CandidateProgress {
    fn candidate(&self, index: usize, status: &str) {
        let line = format!("candidate {index}: {}", one_line(status, 160));
        if status.starts_with("done") || status.starts_with("failed") {
            self.0.item(&line);
        } else {
            self.0.status(&line, true);
        }
    }
    fn note(&self, message: &str) {
        self.0.line(message);
    }
}

/// The name a picture's design gets without a word: its file name without the
/// extension ("house.png" -> "house").
pub fn picture_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().trim().to_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "picture".to_owned())
}

pub fn run(args: &DesignArgs) -> Result<i32, CliError> {
    let set = load::blockset(args.blockset.as_deref())?;
    let name = match (&args.target, &args.image) {
        (Some(t), _) => t.trim().to_owned(),
        (None, Some(p)) => picture_name(p),
        (None, None) => return Err(CliError::Usage("give a word to design, or --image".into())),
    };
    // A bad picture is bad input (exit 2): its message says what was seen.
    let picture = match &args.image {
        Some(p) => Some(read_picture(p, &name).map_err(CliError::usage)?),
        None => None,
    };
    let mut config = DesignConfig::new(name, set);
    config.reference = picture.as_ref().map(|p| p.reference(args.image_size));
    // The offline designer: asked for, or no VLM configured (any other VLM setting
    // mistake is still an error).
    let offline = if args.offline {
        Some("--offline")
    } else if !args.vlm.is_configured() {
        Some("no VLM is configured")
    } else {
        None
    };
    if let Some(reason) = offline {
        return run_offline(args, config, reason, picture.as_ref());
    }
    config.candidates = args.candidates.unwrap_or(10);
    config.model = args.vlm.model.clone();
    config.seed = args.seed;
    config.image_size = args.image_size;
    config.look_rounds = args.look_rounds;
    let problems = config.problems();
    if !problems.is_empty() {
        return Err(CliError::Usage(problems.join("; ")));
    }
    let client = args.vlm.client(args.seed, &args.out)?;
    let folder = RunFolder::prepare(&args.out).map_err(run_error)?;
    let Client {
        vlm,
        cache,
        stats: http_stats,
        endpoint,
    } = client;
    let config = Arc::new(config);
    if !args.json {
        eprintln!("designer: vlm ({} at {endpoint})", config.model);
        if let Some(p) = &picture {
            eprintln!("reference picture: {}: {}", p.file, p.seen.summary());
        }
    }
    let progress = Arc::new(CandidateProgress::new(config.candidates, args.json));
    let setup = RunSetup {
        designer: Arc::new(VlmDesigner::new(vlm.clone())),
        judge: Arc::new(VlmJudge::new(vlm, config.clone())),
        config,
        progress,
        endpoint,
        cache,
        http: Some(http_stats),
    };
    let rt = runtime()?;
    let report = rt.block_on(run_design(setup, folder)).map_err(run_error)?;
    let out = args.out.display();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary_json(&report)).unwrap()
        );
    } else {
        let t = &report.totals;
        match &report.best {
            Some(b) => println!(
                "{}: best is candidate {} ({} blocks, {}, rating {}) -> {out}/best/design.json",
                report.target,
                b.candidate,
                b.blocks,
                standing(b),
                b.rating.map_or("-".into(), |r| r.to_string()),
            ),
            None => println!("{}: no candidate produced a design", report.target),
        }
        println!(
            "{} candidates: {} with a design ({} stable), {} failed; {} look-and-revise rounds ({} revisions kept); {} calls ({} from the cache), {} HTTP requests, {} tokens spent, {:.1} s; report: {out}/report.md",
            report.candidates_requested,
            report.candidates_requested - t.failed_candidates,
            t.stable_candidates,
            t.failed_candidates,
            t.look_rounds,
            t.look_revisions_kept,
            t.calls,
            t.cache_hits,
            t.http_requests.unwrap_or(0),
            t.spent_prompt_tokens + t.spent_completion_tokens,
            t.wall_seconds,
        );
    }
    match &report.best {
        None => {
            eprintln!("error: every candidate failed:");
            for f in &report.failures {
                eprintln!("  - {f}");
            }
            Ok(failed_run_code(&report))
        }
        Some(b) if !b.stable => {
            eprintln!(
                "warning: no candidate is stable; the best design is not (see {out}/report.md)"
            );
            Ok(1)
        }
        Some(_) => Ok(0),
    }
}

/// The offline designer's run: same folder, same selection, no network.
fn run_offline(
    args: &DesignArgs,
    mut config: DesignConfig,
    reason: &str,
    picture: Option<&Picture>,
) -> Result<i32, CliError> {
    config.candidates = args.candidates.unwrap_or(1);
    config.model = "none".into();
    config.seed = args.seed;
    config.image_size = args.image_size;
    let problems = config.problems();
    if !problems.is_empty() {
        return Err(CliError::Usage(problems.join("; ")));
    }
    let resolved = match picture {
        Some(p) => p.resolved(&config.target),
        None => crate::commands::silhouettes::library(args.silhouettes_dir.as_deref())?
            .resolve(&config.target)
            .map_err(|e| CliError::Usage(e.message))?,
    };
    let folder = RunFolder::prepare(&args.out).map_err(run_error)?;
    let source = match &resolved.target {
        blox_offline::Target::Text(t) => format!("block font {t:?}"),
        blox_offline::Target::Picture(_) => "the picture's silhouette".to_owned(),
        blox_offline::Target::Icons(i) => format!(
            "silhouette {} ({}, {})",
            i[0].attribution.source, i[0].attribution.license, i[0].attribution.author
        ),
    };
    if !args.json {
        eprintln!(
            "designer: offline ({reason}): {source}, found as {}",
            resolved.how
        );
    }
    let designer = OfflineDesigner::new(
        resolved,
        FitOptions {
            seed: args.seed,
            ..FitOptions::default()
        },
    );
    let judge = OfflineJudge::new(designer.scores());
    let config = Arc::new(config);
    let progress = Arc::new(CandidateProgress::new(config.candidates, args.json));
    let setup = RunSetup {
        designer: Arc::new(designer),
        judge: Arc::new(judge),
        config,
        progress,
        endpoint: "none (offline designer)".into(),
        cache: CacheInfo {
            enabled: false,
            dir: None,
        },
        http: None,
    };
    let rt = runtime()?;
    let report = rt.block_on(run_design(setup, folder)).map_err(run_error)?;
    let out = args.out.display();
    // best/ gets the offline pictures too: the overlay, the front view, the silhouette.
    let mut iou = None;
    if let Some(b) = &report.best {
        copy_best_pictures(&args.out, b.candidate).map_err(|e| CliError::Run(e.to_string()))?;
        iou = front_view_iou(&report, b.candidate);
    }
    if args.json {
        let mut v = summary_json(&report);
        v["designer"] = serde_json::json!("offline");
        v["front_view_iou"] = serde_json::json!(iou);
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
    } else {
        match &report.best {
            Some(b) => println!(
                "{}: offline design, candidate {} ({} blocks, {}, front-view IoU {}) -> {out}/best/design.json, {out}/best/overlay.png",
                report.target,
                b.candidate,
                b.blocks,
                standing(b),
                iou.map_or("-".into(), |x| format!("{x:.3}")),
            ),
            None => println!("{}: no candidate produced a design", report.target),
        }
        println!(
            "{} candidates, {:.1} s; report: {out}/report.md",
            report.candidates_requested, report.totals.wall_seconds
        );
    }
    match &report.best {
        None => {
            eprintln!("error: every candidate failed:");
            for f in &report.failures {
                eprintln!("  - {f}");
            }
            Ok(failed_run_code(&report))
        }
        Some(b) if !b.stable => {
            eprintln!("warning: the design is not stable (see {out}/report.md)");
            Ok(1)
        }
        Some(_) => Ok(0),
    }
}

/// A run that could not be carried out: the folder's I/O could not run (exit 3);
/// an unusable folder or settings are the user's to fix (exit 2).
fn run_error(e: blox_design::RunError) -> CliError {
    match e {
        blox_design::RunError::Io { .. } => CliError::Run(e.to_string()),
        _ => CliError::Usage(e.to_string()),
    }
}

/// The best design's standing in a few words: robust, stable but fragile (where),
/// or not stable.
fn standing(b: &blox_design::report::BestSummary) -> String {
    match (&b.robustness, b.stable) {
        (_, false) => "NOT stable".to_owned(),
        (Some(r), true) if r.robust => format!(
            "robust, least margin {}",
            r.least_static_margin
                .map_or("-".into(), |m| format!("{m:.2}"))
        ),
        (Some(r), true) => format!(
            "stable, NOT robust from {}",
            r.first_fragile_block_name
                .as_deref()
                .map_or("a block".to_owned(), |n| format!("{n:?}"))
        ),
        (None, true) => "stable".to_owned(),
    }
}

/// The exit code of a run in which no candidate produced a design: 3 (could not run)
/// when every candidate failed because the model could not be reached, else 1.
fn failed_run_code(report: &blox_design::RunReport) -> i32 {
    let unreachable =
        !report.candidates.is_empty() && report.candidates.iter().all(|c| c.model_unreachable);
    if unreachable {
        eprintln!("the model could not be reached (check --vlm-url, the key and the network)");
        3
    } else {
        1
    }
}
