//! A whole Phase I run: candidates in parallel, each written to its folder as soon as
//! it is finished, then selection, then `best/` and the reports.
//!
//! Run folder (`--out DIR`):
//! ```text
//! DIR/report.json, report.md     the run (rewritten after every candidate: status "running")
//! DIR/blockset.json              the block set used
//! DIR/candidates/K/              K = 0, 1, ...: design.json (form b, z from the drop, types,
//!                                "stable", "robustness": the verdict in short),
//!                                iso.png x.png y.png (front) after.png,
//!                                feedback-R-{x,y,after}.png, look-L-{before,after}-{iso,front}.png
//!                                (look-and-revise round L; its feedback look-L-feedback-R-*.png),
//!                                transcript.md (+ images/), result.json
//! DIR/knockout/transcript.md     the comparisons
//! DIR/best/design.json, iso.png  the selected design
//! ```
//! CPU work (drop, stability, rendering) runs on tokio's blocking pool behind a FIFO
//! gate ([`crate::views::cpu`]), so the async threads only wait on the network and
//! the candidate that finished its calls first is simulated first. A candidate's
//! folder gets design.json, iso.png, transcript.md and result.json when it finishes;
//! x.png, y.png and after.png (not needed by the model) render while the knockout
//! waits on the network, and result.json is then rewritten with them.

use crate::ask::CallStats;
use crate::config::DesignConfig;
use crate::designer::{CandidateJob, Designer, Draft, LookRequest};
use crate::judge::{Judge, Rating};
use crate::progress::Progress;
use crate::prompts::{LookFacts, json_lines};
use crate::report::{
    BestSummary, CacheInfo, CandidateReport, LookRecord, RunReport, StabilitySummary, Totals,
};
use crate::select::{Contender, judge_pair, select};
use crate::views::{Checked, Standing, check_design, render_poses, render_view};
use blox_equilibrium::{RobustnessSummary, check_robust};
use blox_render::{Style, View};
use blox_vlm::ClientStats;
use blox_vlm::Transcript;
use blox_vlm::transcript::image_digest;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Why a run could not be carried out (as opposed to candidates failing).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The output folder given cannot hold a run (not a folder; a folder of other
    /// files): the user's choice.
    #[error("{0}")]
    Folder(String),
    #[error("bad settings: {0}")]
    Config(String),
    /// Reading, writing or clearing the run folder failed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// "read", "write", "create", "clear".
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl RunError {
    /// The error of `action` on `path`, for `map_err`.
    fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> RunError {
        let path = path.to_path_buf();
        move |source| RunError::Io {
            action,
            path,
            source,
        }
    }
}

/// The output folder of a run.
#[derive(Clone, Debug)]
pub struct RunFolder {
    root: PathBuf,
}

/// Entries a run writes at the top of its folder; only these are cleared on a re-run.
const OWN_ENTRIES: &[&str] = &[
    "candidates",
    "best",
    "knockout",
    "report.json",
    "report.md",
    "blockset.json",
    // The reference picture (`design --image`) and what was understood of it.
    "input.png",
    "input.jpg",
    crate::config::UNDERSTOOD_PNG,
];

impl RunFolder {
    /// Makes `root` ready: created if missing; if it holds an earlier run
    /// (`report.json`), that run's entries are removed; any other non-empty folder is
    /// refused, so no user file is ever overwritten.
    pub fn prepare(root: &Path) -> Result<RunFolder, RunError> {
        let err = |m: String| RunError::Folder(m);
        if root.exists() {
            if !root.is_dir() {
                return Err(err(format!(
                    "{} exists and is not a folder",
                    root.display()
                )));
            }
            let mut entries = std::fs::read_dir(root)
                .map_err(RunError::io("read", root))?
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect::<Vec<_>>();
            entries.sort();
            if !entries.is_empty() {
                if !entries.iter().any(|e| e == "report.json") {
                    return Err(err(format!(
                        "{} is not empty and holds no earlier run (no report.json): give a new or empty folder",
                        root.display()
                    )));
                }
                for e in OWN_ENTRIES {
                    let p = root.join(e);
                    let r = if p.is_dir() {
                        std::fs::remove_dir_all(&p)
                    } else if p.exists() {
                        std::fs::remove_file(&p)
                    } else {
                        Ok(())
                    };
                    r.map_err(RunError::io("clear", &p))?;
                }
            }
        }
        for d in ["candidates", "best", "knockout"] {
            std::fs::create_dir_all(root.join(d)).map_err(RunError::io("create", &root.join(d)))?;
        }
        Ok(RunFolder {
            root: root.to_path_buf(),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }
    pub fn candidate_dir(&self, k: usize) -> PathBuf {
        self.root.join("candidates").join(k.to_string())
    }

    /// Writes a file whole ([`blox_core::atomic::write_atomic`]).
    pub fn write(&self, path: &Path, bytes: &[u8]) -> Result<(), RunError> {
        blox_core::atomic::write_atomic(path, bytes).map_err(RunError::io("write", path))
    }

    fn write_json(&self, path: &Path, v: &impl serde::Serialize) -> Result<(), RunError> {
        let text = serde_json::to_string_pretty(v).expect("report serialises");
        self.write(path, text.as_bytes())
    }
}

/// Everything a run needs besides the folder.
pub struct RunSetup {
    pub config: Arc<DesignConfig>,
    pub designer: Arc<dyn Designer>,
    pub judge: Arc<dyn Judge>,
    pub progress: Arc<dyn Progress>,
    /// The model's endpoint as it may be written down (no credentials).
    pub endpoint: String,
    pub cache: CacheInfo,
    /// Counters of the HTTP client, for the totals.
    pub http: Option<Arc<ClientStats>>,
}

struct Shared {
    setup: RunSetup,
    folder: RunFolder,
    done: Mutex<Vec<Option<CandidateReport>>>,
    /// Held while report.json/report.md are rewritten, so a stale report never
    /// overwrites a newer one.
    report_lock: Mutex<()>,
    started: Instant,
}

/// A finished candidate as the selection needs it.
struct Finished {
    report: CandidateReport,
    contender: Option<Contender>,
    design_json: Option<String>,
    /// The dropped blocks, for the folder's side and after-simulation views.
    blocks: Option<(Vec<blox_core::Block>, Vec<blox_sim::BlockPose>)>,
}

/// Runs Phase I into `folder`. Candidates that fail are recorded; the run fails only
/// when the folder cannot be written.
pub async fn run_design(setup: RunSetup, folder: RunFolder) -> Result<RunReport, RunError> {
    let problems = setup.config.problems();
    if !problems.is_empty() {
        return Err(RunError::Config(problems.join("; ")));
    }
    let n = setup.config.candidates;
    let shared = Arc::new(Shared {
        setup,
        folder,
        done: Mutex::new(vec![None; n]),
        report_lock: Mutex::new(()),
        started: Instant::now(),
    });
    let set = serde_json::to_string_pretty(&shared.setup.config.blockset.to_value()).expect("set");
    shared
        .folder
        .write(&shared.folder.root.join("blockset.json"), set.as_bytes())?;
    // The source picture goes into the folder as it was given: the run's input.
    if let Some(r) = &shared.setup.config.reference {
        let root = &shared.folder.root;
        shared.folder.write(&root.join(&r.copy), &r.bytes)?;
        shared
            .folder
            .write(&root.join(crate::config::UNDERSTOOD_PNG), &r.understood_png)?;
    }
    write_report(&shared, None, None, "running")?;

    let mut tasks = tokio::task::JoinSet::new();
    let mut ids = HashMap::new();
    for k in 0..n {
        let s = shared.clone();
        let h = tasks.spawn(async move { (k, candidate(s, k).await) });
        ids.insert(h.id(), k);
    }
    let mut finished: Vec<Option<Finished>> = (0..n).map(|_| None).collect();
    let mut first_error = None;
    while let Some(joined) = tasks.join_next_with_id().await {
        match joined {
            Ok((_, (k, Ok(f)))) => finished[k] = Some(f),
            Ok((_, (_, Err(e)))) => {
                first_error.get_or_insert(e);
            }
            Err(join) => {
                // A panic inside one candidate: record it, keep the others.
                let k = ids[&join.id()];
                let r = failed_report(k, format!("internal error: {join}"), Draft::default(), 0.0);
                shared.done.lock().unwrap()[k] = Some(r.clone());
                finished[k] = Some(Finished {
                    report: r,
                    contender: None,
                    design_json: None,
                    blocks: None,
                });
            }
        }
    }
    if let Some(e) = first_error {
        return Err(e);
    }
    let mut finished: Vec<Finished> = finished.into_iter().flatten().collect();
    let contenders: Vec<Contender> = finished
        .iter()
        .filter_map(|f| f.contender.clone())
        .collect();
    // The side and after-simulation views of the folders are not needed by the model:
    // they render on the blocking pool while the knockout waits on the network.
    let size = shared.setup.config.image_size;
    let mut renders = tokio::task::JoinSet::new();
    for f in &finished {
        if let Some((blocks, poses)) = f.blocks.clone() {
            let k = f.report.index;
            renders.spawn(crate::views::cpu(move || {
                let st = Style::Design;
                // y.png (the front view) was written with the rating.
                let out = [
                    ("x.png", render_view(&blocks, &st, View::X, size)),
                    ("after.png", render_poses(&blocks, &poses, None, size)),
                ];
                (k, out)
            }));
        }
    }
    let mut kt = Transcript::default();
    let setup = &shared.setup;
    let selection = select(
        contenders,
        setup.judge.as_ref(),
        &mut kt,
        setup.progress.as_ref(),
    )
    .await;
    while let Some(joined) = renders.join_next().await {
        let Ok((k, out)) = joined else { continue };
        let dir = shared.folder.candidate_dir(k);
        let f = finished
            .iter_mut()
            .find(|f| f.report.index == k)
            .expect("rendered candidate");
        for (name, r) in out {
            if let Ok(png) = r {
                shared.folder.write(&dir.join(name), &png)?;
                f.report.files.push(name.into());
            }
        }
        shared
            .folder
            .write_json(&dir.join("result.json"), &f.report)?;
        if let Some(slot) = shared.done.lock().unwrap()[k].as_mut() {
            slot.files = f.report.files.clone();
        }
    }
    let kdir = shared.folder.root.join("knockout");
    let known = HashMap::from_iter(finished.iter().filter_map(|f| {
        f.contender.as_ref().map(|c| {
            (
                image_digest(&c.iso_png),
                format!("../candidates/{}/iso.png", c.index),
            )
        })
    }));
    if !kt.entries.is_empty() {
        kt.write_markdown(&kdir, "transcript.md", "Knockout comparisons", &known)
            .map_err(RunError::io("write", &kdir))?;
    }
    let best = match &selection {
        Some(sel) => {
            let f = finished
                .iter()
                .find(|f| f.report.index == sel.best)
                .expect("best exists");
            let c = f.contender.as_ref().expect("best has a design");
            let bdir = shared.folder.root.join("best");
            shared.folder.write(
                &bdir.join("design.json"),
                f.design_json.as_ref().expect("design").as_bytes(),
            )?;
            shared.folder.write(&bdir.join("iso.png"), &c.iso_png)?;
            setup
                .progress
                .note(&format!("best: candidate {}", sel.best));
            Some(BestSummary {
                candidate: sel.best,
                stable: c.stable,
                robustness: f.report.robustness.clone(),
                rating: c.rating,
                blocks: f.report.stability.as_ref().map_or(0, |s| s.blocks),
                design: "best/design.json".into(),
            })
        }
        None => None,
    };
    let status = if best.is_some() { "done" } else { "failed" };
    write_report(&shared, selection, best, status)
}

fn totals(shared: &Shared, cands: &[CandidateReport], sel: Option<&CallStats>) -> Totals {
    let mut s = CallStats::default();
    for c in cands {
        s.add(&c.stats);
    }
    if let Some(x) = sel {
        s.add(x);
    }
    Totals {
        calls: s.calls,
        cache_hits: s.cache_hits,
        http_requests: shared.setup.http.as_ref().map(|h| h.requests()),
        http_retries: shared.setup.http.as_ref().map(|h| h.retries()),
        prompt_tokens: s.tokens.prompt_tokens,
        completion_tokens: s.tokens.completion_tokens,
        spent_prompt_tokens: s.tokens_spent.prompt_tokens,
        spent_completion_tokens: s.tokens_spent.completion_tokens,
        failed_candidates: cands.iter().filter(|c| c.status != "ok").count(),
        stable_candidates: cands
            .iter()
            .filter(|c| c.stability.as_ref().is_some_and(|s| s.stable))
            .count(),
        robust_candidates: cands
            .iter()
            .filter(|c| {
                c.stability.as_ref().is_some_and(|s| s.stable)
                    && c.robustness.as_ref().is_some_and(|r| r.robust)
            })
            .count(),
        look_rounds: cands.iter().map(|c| c.look_rounds).sum(),
        look_revisions_kept: cands
            .iter()
            .map(|c| c.look.iter().filter(|l| l.revision_kept).count())
            .sum(),
        wall_seconds: shared.started.elapsed().as_secs_f64(),
    }
}

fn write_report(
    shared: &Shared,
    selection: Option<crate::select::Selection>,
    best: Option<BestSummary>,
    status: &str,
) -> Result<RunReport, RunError> {
    let _guard = shared.report_lock.lock().unwrap();
    let cfg = &shared.setup.config;
    let cands: Vec<CandidateReport> = shared
        .done
        .lock()
        .unwrap()
        .iter()
        .flatten()
        .cloned()
        .collect();
    let failures = cands
        .iter()
        .filter_map(|c| {
            c.failure
                .as_ref()
                .map(|f| format!("candidate {}: {f}", c.index))
        })
        .collect();
    let report = RunReport {
        status: status.to_owned(),
        target: cfg.target.clone(),
        designer: shared.setup.designer.kind().to_owned(),
        model: cfg.model.clone(),
        endpoint: shared.setup.endpoint.clone(),
        seed: cfg.seed,
        candidates_requested: cfg.candidates,
        temperatures: cfg.temperatures,
        max_repairs: cfg.max_repairs,
        max_feedback_rounds: cfg.max_feedback_rounds,
        max_look_rounds: cfg.look_rounds,
        image_size: cfg.image_size,
        reference: cfg.reference.clone(),
        cache: shared.setup.cache.clone(),
        totals: totals(shared, &cands, selection.as_ref().map(|s| &s.stats)),
        candidates: cands,
        selection,
        best,
        failures,
    };
    let root = &shared.folder.root;
    shared
        .folder
        .write_json(&root.join("report.json"), &report)?;
    shared
        .folder
        .write(&root.join("report.md"), report.to_markdown().as_bytes())?;
    Ok(report)
}

fn failed_report(k: usize, reason: String, draft: Draft, seconds: f64) -> CandidateReport {
    CandidateReport {
        designer_report: draft.report,
        index: k,
        status: "failed".into(),
        model_unreachable: draft.model_unreachable,
        failure: Some(reason),
        repairs: draft.stages.iter().map(|s| s.repairs).sum(),
        stages: draft.stages,
        feedback: draft.feedback,
        look_rounds: 0,
        look: Vec::new(),
        stability: None,
        robustness: None,
        robustness_error: None,
        rating: None,
        stats: draft.stats,
        seconds,
        files: Vec::new(),
    }
}

fn summary(c: &Checked) -> StabilitySummary {
    let worst = c
        .report
        .first_unstable_prefix()
        .map(|p| p.worst_block.clone());
    StabilitySummary {
        stable: c.stable(),
        first_unstable: c.report.first_unstable,
        worst_block: worst,
        max_disp_mm: c
            .report
            .prefixes
            .iter()
            .map(|p| p.max_disp_mm)
            .fold(0.0, f64::max),
        max_rot_rad: c
            .report
            .prefixes
            .iter()
            .map(|p| p.max_rot_rad)
            .fold(0.0, f64::max),
        badness: c.badness,
        moved_blocks: c.moved_blocks,
        blocks: c.design.blocks.len(),
    }
}

/// What a candidate's folder collects while it runs: the files written, the images
/// the transcript can link to, and the transcript itself.
struct CandidateFiles {
    dir: PathBuf,
    files: Vec<String>,
    known: HashMap<String, String>,
    transcript: Transcript,
}

impl CandidateFiles {
    /// Writes a picture into the folder; the transcript links it by its bytes.
    fn save_png(&mut self, folder: &RunFolder, name: &str, png: &[u8]) -> Result<(), RunError> {
        folder.write(&self.dir.join(name), png)?;
        self.known
            .entry(image_digest(png))
            .or_insert_with(|| name.to_owned());
        self.files.push(name.to_owned());
        Ok(())
    }
}

async fn candidate(shared: Arc<Shared>, k: usize) -> Result<Finished, RunError> {
    let t0 = Instant::now();
    let setup = &shared.setup;
    let cfg = setup.config.clone();
    let progress = setup.progress.clone();
    progress.candidate(k, "starting");
    let job = CandidateJob {
        index: k,
        config: cfg.clone(),
        progress: progress.clone(),
    };
    let mut draft = setup.designer.draft(&job).await;
    let mut out = CandidateFiles {
        dir: shared.folder.candidate_dir(k),
        files: Vec::new(),
        known: HashMap::new(),
        transcript: std::mem::take(&mut draft.transcript),
    };
    for (name, png) in std::mem::take(&mut draft.images) {
        out.save_png(&shared.folder, &name, &png)?;
    }
    let Some(design) = draft.design.take() else {
        let reason = draft.failure.take().unwrap_or_else(|| "no design".into());
        progress.candidate(k, &format!("failed: {reason}"));
        let mut r = failed_report(k, reason, draft, t0.elapsed().as_secs_f64());
        write_transcript(&out.dir, &out.transcript, k, &out.known, &mut out.files)?;
        r.files = out.files;
        shared.folder.write_json(&out.dir.join("result.json"), &r)?;
        shared.done.lock().unwrap()[k] = Some(r.clone());
        write_report(&shared, None, None, "running")?;
        return Ok(Finished {
            report: r,
            contender: None,
            design_json: None,
            blocks: None,
        });
    };
    let params = cfg.physics.clone();
    let checked = match draft.checked.take() {
        Some(c) => c,
        None => {
            progress.candidate(k, "simulating");
            crate::views::cpu(move || check_design(&design, &params)).await
        }
    };
    let mut current = judge_design(&shared, k, "", checked, &mut out.transcript).await;
    // Calls of the first rating; those of the look rounds go into `draft.stats`.
    let first_rating_stats = current.rating.stats;
    let mut look = Vec::new();
    let mut conversation = std::mem::take(&mut draft.conversation);
    for round in 1..=cfg.look_rounds {
        let Some(why) = current.rating.miss(&cfg.target) else {
            break;
        };
        let Some((record, revised)) = look_round(
            &shared,
            &job,
            round,
            why,
            &current,
            &conversation,
            &mut draft,
            &mut out,
        )
        .await?
        else {
            break; // this designer does not revise, or there is nothing to show
        };
        let kept = record.revision_kept;
        look.push(record);
        match revised {
            Some((judged, conv)) if kept => {
                current = judged;
                conversation = conv;
            }
            // The same request would get the same revision: no further round.
            _ => break,
        }
    }
    let robust = current.robust();
    let contender = current.contender(k);
    let Judged {
        checked,
        robustness,
        robustness_error,
        iso,
        front,
        rating,
    } = current;
    let mut design_out = checked.design.clone();
    design_out.name = Some(cfg.target.clone());
    design_out.metadata.insert("candidate".into(), json!(k));
    if let Some(r) = &cfg.reference {
        design_out
            .metadata
            .insert("reference_picture".into(), r.metadata(&checked.design));
    }
    design_out
        .metadata
        .insert("stable".into(), json!(checked.stable()));
    if let Some(r) = &robustness {
        design_out.metadata.insert("robustness".into(), json!(r));
    }
    let design_json = design_out.to_json_pretty();
    shared
        .folder
        .write(&out.dir.join("design.json"), design_json.as_bytes())?;
    out.files.push("design.json".into());
    for (name, png) in [("iso.png", &iso), ("y.png", &front)] {
        if let Ok(png) = png {
            out.save_png(&shared.folder, name, png)?;
        }
    }
    write_transcript(&out.dir, &out.transcript, k, &out.known, &mut out.files)?;
    let mut stats = draft.stats;
    stats.add(&first_rating_stats);
    let st = summary(&checked);
    let status = format!(
        "done: {}, rating {}",
        Standing::of(st.stable, robust).name(),
        rating.score.map_or("-".into(), |s| s.to_string())
    );
    let report = CandidateReport {
        designer_report: draft.report.take(),
        index: k,
        status: "ok".into(),
        failure: None,
        model_unreachable: false,
        repairs: draft.stages.iter().map(|s| s.repairs).sum(),
        stages: draft.stages,
        feedback: draft.feedback,
        look_rounds: look.len(),
        look,
        stability: Some(st),
        robustness,
        robustness_error,
        rating: Some(rating.clone()),
        stats,
        seconds: t0.elapsed().as_secs_f64(),
        files: {
            out.files.push("result.json".into());
            out.files
        },
    };
    shared
        .folder
        .write_json(&out.dir.join("result.json"), &report)?;
    shared.done.lock().unwrap()[k] = Some(report.clone());
    write_report(&shared, None, None, "running")?;
    progress.candidate(k, &status);
    let after = checked.final_poses(checked.design.blocks.len());
    Ok(Finished {
        report,
        contender,
        design_json: Some(design_json),
        blocks: Some((checked.design.blocks, after)),
    })
}

/// One look-and-revise round of candidate `job.index` (`why`: the rating's miss):
/// the revision request, the revision's check, rating and comparison with
/// `current` in both orders. `None` when the designer does not revise or the
/// pictures are missing; else the round's record and, when a revision stood at
/// least as well as `current`, the revision judged and its conversation. The
/// revision's stages, feedback, calls, pictures and transcript go into `draft` and
/// `out`.
#[allow(clippy::too_many_arguments)]
async fn look_round(
    shared: &Shared,
    job: &CandidateJob,
    round: usize,
    why: String,
    current: &Judged,
    conversation: &[blox_vlm::Message],
    draft: &mut Draft,
    out: &mut CandidateFiles,
) -> Result<Option<(LookRecord, Option<(Judged, Vec<blox_vlm::Message>)>)>, RunError> {
    let setup = &shared.setup;
    let cfg = &setup.config;
    let k = job.index;
    let (Ok(iso), Ok(front)) = (&current.iso, &current.front) else {
        return Ok(None);
    };
    setup.progress.candidate(k, &format!("look {round}: {why}"));
    let r = &current.rating;
    let request = LookRequest {
        round,
        conversation: conversation.to_vec(),
        facts: LookFacts {
            target: cfg.target.clone(),
            design_json: json_lines(&current.checked.design.to_value()["blocks"]),
            description: r.description.clone(),
            guesses: r.guesses.clone(),
            target_rank: r.target_rank,
            score: r.score,
            reason: r.reason.clone(),
        },
        views: vec![iso.clone(), front.clone()],
    };
    let Some(mut revision) = setup.designer.revise(job, request).await else {
        return Ok(None);
    };
    let mut rec = LookRecord {
        round,
        why,
        guesses_before: r.guesses.clone(),
        target_rank_before: r.target_rank,
        rating_before: r.score,
        standing_after: None,
        guesses_after: Vec::new(),
        target_rank_after: None,
        rating_after: None,
        votes_before: 0,
        votes_after: 0,
        decided_by: None,
        revision_kept: false,
        outcome: String::new(),
        calls: revision.stats.calls,
        images: Vec::new(),
    };
    for (view, png) in [("iso", iso), ("front", front)] {
        let name = format!("look-{round}-before-{view}.png");
        out.save_png(&shared.folder, &name, png)?;
        rec.images.push(name);
    }
    for (name, png) in std::mem::take(&mut revision.images) {
        out.save_png(&shared.folder, &name, &png)?;
    }
    out.transcript
        .extend(std::mem::take(&mut revision.transcript));
    draft.stages.append(&mut revision.stages);
    draft.feedback.append(&mut revision.feedback);
    draft.stats.add(&revision.stats);
    let (Some(_), Some(checked)) = (revision.design.take(), revision.checked.take()) else {
        rec.outcome = format!(
            "no usable revision ({}); previous design kept",
            revision.failure.as_deref().unwrap_or("no design")
        );
        return Ok(Some((rec, None)));
    };
    let tag = format!("look-{round} ");
    let after = judge_design(shared, k, &tag, checked, &mut out.transcript).await;
    rec.calls += after.rating.stats.calls;
    draft.stats.add(&after.rating.stats);
    rec.standing_after = Some(after.standing().name().to_owned());
    rec.guesses_after = after.rating.guesses.clone();
    rec.target_rank_after = after.rating.target_rank;
    rec.rating_after = after.rating.score;
    for (view, png) in [("iso", &after.iso), ("front", &after.front)] {
        if let Ok(png) = png {
            let name = format!("look-{round}-after-{view}.png");
            out.save_png(&shared.folder, &name, png)?;
            rec.images.push(name);
        }
    }
    if after.standing() < current.standing() {
        // The revision must keep every block standing (and robust if it was).
        rec.outcome = format!(
            "previous design kept: the revision is {} where the design was {}",
            after.standing().name(),
            current.standing().name()
        );
        return Ok(Some((rec, None)));
    }
    let (Some(before_c), Some(after_c)) = (current.contender(0), after.contender(1)) else {
        rec.outcome = "previous design kept: the revision could not be drawn".into();
        return Ok(Some((rec, None)));
    };
    setup
        .progress
        .candidate(k, &format!("look {round}: comparing"));
    let (m, t, stats) = judge_pair(
        setup.judge.as_ref(),
        round,
        &format!("look-{round}"),
        ["before", "after"],
        &before_c,
        &after_c,
    )
    .await;
    out.transcript.extend(t);
    rec.calls += stats.calls;
    draft.stats.add(&stats);
    rec.votes_before = m.votes_a;
    rec.votes_after = m.votes_b;
    rec.decided_by = Some(m.decided_by.clone());
    rec.revision_kept = m.winner == 1;
    rec.outcome = if rec.revision_kept {
        format!(
            "revision kept (votes {}-{} for it, {})",
            m.votes_b, m.votes_a, m.decided_by
        )
    } else {
        format!(
            "previous design kept (votes {}-{} for it, {})",
            m.votes_a, m.votes_b, m.decided_by
        )
    };
    Ok(Some((rec, Some((after, revision.conversation)))))
}

/// A checked design with what the run knows of it: the robustness verdict, the two
/// views the judge sees, and the rating.
struct Judged {
    checked: Checked,
    robustness: Option<RobustnessSummary>,
    robustness_error: Option<String>,
    iso: Result<Vec<u8>, String>,
    front: Result<Vec<u8>, String>,
    rating: Rating,
}

impl Judged {
    fn robust(&self) -> bool {
        self.robustness.as_ref().is_some_and(|r| r.robust)
    }
    fn standing(&self) -> Standing {
        Standing::of(self.checked.stable(), self.robust())
    }
    /// As the selection sees it, under `index` (`None` without an iso view).
    fn contender(&self, index: usize) -> Option<Contender> {
        Some(Contender {
            index,
            rating: self.rating.score,
            stable: self.checked.stable(),
            robust: self.robust(),
            badness: self.checked.badness,
            moved_blocks: self.checked.moved_blocks,
            iso_png: Arc::new(self.iso.as_ref().ok()?.clone()),
        })
    }
}

/// The robustness verdict (the designer's, else recorded in the design, else judged
/// now), the iso and front views, and the judge's rating from both (`tag` prefixes
/// the transcript labels).
async fn judge_design(
    shared: &Shared,
    k: usize,
    tag: &str,
    mut checked: Checked,
    transcript: &mut Transcript,
) -> Judged {
    let setup = &shared.setup;
    let cfg = &setup.config;
    let progress = &setup.progress;
    let robustness = match checked.robustness.take() {
        Some(r) => r.map(|r| r.summary(&checked.design.blocks)),
        None => match recorded_robustness(&checked.design) {
            Some(s) => Ok(s),
            None => {
                progress.candidate(k, &format!("{tag}judging robustness"));
                let b = checked.design.blocks.clone();
                let (p, o) = (cfg.physics.clone(), cfg.robust_options());
                crate::views::cpu(move || {
                    check_robust(&b, &p, &o)
                        .map(|r| r.summary(&b))
                        .map_err(|e| e.to_string())
                })
                .await
            }
        },
    };
    let (robustness, robustness_error) = match robustness {
        Ok(s) => (Some(s), None),
        Err(e) => (None, Some(e)),
    };
    let size = cfg.image_size;
    let iso = match checked.iso_png.take() {
        Some(r) => r,
        None => {
            let b = checked.design.blocks.clone();
            crate::views::cpu(move || render_view(&b, &Style::Design, View::Iso, size))
                .await
                .map_err(|e| e.to_string())
        }
    };
    let b = checked.design.blocks.clone();
    let front = crate::views::cpu(move || render_view(&b, &Style::Design, View::Y, size))
        .await
        .map_err(|e| e.to_string());
    let rating = match &iso {
        Ok(png) => {
            progress.candidate(k, &format!("{tag}rating"));
            let mut views: Vec<&[u8]> = vec![png];
            if let Ok(f) = &front {
                views.push(f);
            }
            setup.judge.rate(k, tag, &views, transcript).await
        }
        Err(e) => Rating {
            error: Some(format!("cannot render the iso view: {e}")),
            ..Rating::default()
        },
    };
    Judged {
        checked,
        robustness,
        robustness_error,
        iso,
        front,
        rating,
    }
}

/// The robustness verdict a designer recorded in its design (`metadata.robustness`,
/// as the offline designer does while it fits), so that it is not judged twice.
/// Designs from a model never get here: the VLM designer judges its own.
fn recorded_robustness(d: &blox_core::Design) -> Option<RobustnessSummary> {
    serde_json::from_value(d.metadata.get("robustness")?.clone()).ok()
}

fn write_transcript(
    dir: &Path,
    t: &Transcript,
    k: usize,
    known: &HashMap<String, String>,
    files: &mut Vec<String>,
) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(RunError::io("create", dir))?;
    t.write_markdown(dir, "transcript.md", &format!("Candidate {k}"), known)
        .map_err(RunError::io("write", dir))?;
    files.push("transcript.md".into());
    Ok(())
}

/// `report.json`'s short form for `--json` summaries.
pub fn summary_json(r: &RunReport) -> Value {
    json!({
        "status": r.status,
        "target": r.target,
        "best": r.best,
        "failures": r.failures,
        "totals": r.totals,
        "seed": r.seed,
        "model": r.model,
        "endpoint": r.endpoint,
    })
}
