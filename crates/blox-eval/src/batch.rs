//! `bloxnet batch`: the Phase I run for every object of a list (or of one shard of
//! it), each into its own normal run folder, resumable and bounded.
//!
//! ```text
//! DIR/objects.json                 the object list (written once; a batch folder holds one list)
//! DIR/objects/<slug>/              the run folder of `bloxnet design NAME --out ...`
//! DIR/objects/<slug>/DONE          written last, atomically: the object is finished
//! DIR/objects/<slug>/failure.json  why it is not (no design, no silhouette, an error)
//! DIR/batch.json                   this invocation's summary (batch-shard-K-of-N.json with --shard)
//! ```
//!
//! *Finished* means a best design was written (stable or not): only then is `DONE`
//! written, by a temporary file and a rename, so a crash or a kill at any moment
//! leaves either no `DONE` (the object is redone from scratch; its folder is cleared
//! first) or a complete one (the object is skipped). Failures are recorded and the
//! batch goes on; they are retried by the next invocation, because most of them
//! (network errors, an unreachable model) are transient.
//!
//! The designer is chosen as `bloxnet design` chooses it (the CLI decides and passes
//! a [`DesignSource`]): the VLM designer with a configured model, else the offline
//! one. With a VLM every object gets its own HTTP client (so each report.json counts
//! its own requests) behind one shared gate of `max_concurrent` requests in flight,
//! and the content-addressed cache, so a re-run and `bloxnet design` with the same
//! seed share answers.

use crate::objects::{Object, ObjectList, Shard};
use crate::{EvalError, write_atomic};
use blox_core::BlockSet;
use blox_design::{
    CacheInfo, DesignConfig, RunFolder, RunSetup, Silent, VlmDesigner, VlmJudge, run_design,
};
use blox_offline::{
    FitOptions, Library, OfflineDesigner, OfflineJudge, copy_best_pictures, front_view_iou,
};
use blox_vlm::{CachedVlm, ChatRequest, HttpVlm, Vlm, VlmConfig, VlmFuture};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;

/// The marker of a finished object.
pub const DONE: &str = "DONE";
/// The record of a failed object.
pub const FAILURE: &str = "failure.json";
/// Format tag of `DONE`.
pub const DONE_FORMAT: &str = "bloxnet-batch-object/1";

/// Who designs.
#[derive(Clone)]
pub enum DesignSource {
    /// An OpenAI-compatible VLM (`VlmConfig::max_concurrent` is the batch-wide limit).
    Vlm {
        config: VlmConfig,
        model: String,
        /// `None`: no cache (`--no-cache`).
        cache_dir: Option<PathBuf>,
    },
    /// The offline designer; `reason` says why ("no VLM is configured", "--offline").
    Offline {
        library: Arc<Library>,
        reason: String,
    },
}

impl DesignSource {
    pub fn kind(&self) -> &'static str {
        match self {
            DesignSource::Vlm { .. } => "vlm",
            DesignSource::Offline { .. } => "offline",
        }
    }
}

/// What a batch is asked to do.
#[derive(Clone)]
pub struct BatchOptions {
    pub source: DesignSource,
    pub blockset: BlockSet,
    /// Candidates per object (default: 10 with a VLM, 1 offline, as `bloxnet design`).
    pub candidates: Option<usize>,
    pub seed: u64,
    pub image_size: u32,
    /// Objects designed at once (default: 4 with a VLM, 1 offline: the fit already
    /// uses every core).
    pub jobs: Option<usize>,
    pub shard: Option<Shard>,
}

impl BatchOptions {
    pub fn candidates(&self) -> usize {
        self.candidates.unwrap_or(match self.source {
            DesignSource::Vlm { .. } => 10,
            DesignSource::Offline { .. } => 1,
        })
    }
    pub fn jobs(&self) -> usize {
        self.jobs
            .unwrap_or(match self.source {
                DesignSource::Vlm { .. } => 4,
                DesignSource::Offline { .. } => 1,
            })
            .max(1)
    }
    /// The design settings of one object (what `bloxnet design` would use).
    pub fn design_config(&self, target: &str) -> DesignConfig {
        let mut c = DesignConfig::new(target, self.blockset.clone());
        c.candidates = self.candidates();
        c.seed = self.seed;
        c.image_size = self.image_size;
        c.model = match &self.source {
            DesignSource::Vlm { model, .. } => model.clone(),
            DesignSource::Offline { .. } => "none".into(),
        };
        c
    }
    /// Setting problems (checked before anything is written).
    pub fn problems(&self) -> Vec<String> {
        let mut p = self.design_config("probe").problems();
        if let DesignSource::Vlm { config, .. } = &self.source
            && let Err(e) = config.validate()
        {
            p.push(e.to_string());
        }
        if self.jobs == Some(0) || self.jobs.is_some_and(|j| j > 256) {
            p.push(format!(
                "--jobs {} is out of range (allowed: 1 to 256)",
                self.jobs.unwrap_or(0)
            ));
        }
        p
    }
}

/// `DONE`: what was finished.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoneMarker {
    pub format: String,
    pub name: String,
    pub slug: String,
    pub category: String,
    pub designer: String,
    pub model: String,
    pub seed: u64,
    pub stable: bool,
    pub blocks: usize,
    pub candidate: usize,
    pub rating: Option<u8>,
    /// Offline designs: the front-view IoU of the best.
    pub front_view_iou: Option<f64>,
    /// Relative to the object folder.
    pub design: String,
    pub iso: String,
    pub seconds: f64,
    pub calls: u32,
    pub cache_hits: u32,
    pub http_requests: Option<u64>,
}

/// `failure.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    pub name: String,
    pub slug: String,
    pub category: String,
    pub designer: String,
    pub error: String,
    /// The candidates' own reasons, when the run happened.
    #[serde(default)]
    pub reasons: Vec<String>,
    pub seconds: f64,
}

/// One object in a batch summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectRow {
    pub index: usize,
    pub name: String,
    pub slug: String,
    pub category: String,
    /// "done" (finished now), "skipped" (finished earlier) or "failed".
    pub status: String,
    pub stable: Option<bool>,
    pub blocks: Option<usize>,
    pub seconds: f64,
    pub error: Option<String>,
    pub http_requests: Option<u64>,
}

/// `batch.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatchSummary {
    pub format: String,
    pub shard: Option<Shard>,
    pub designer: String,
    pub model: String,
    pub endpoint: String,
    pub seed: u64,
    pub candidates: usize,
    pub jobs: usize,
    /// Objects of the list in this shard.
    pub objects: usize,
    pub skipped: usize,
    pub done: usize,
    pub failed: usize,
    pub stable: usize,
    pub http_requests: u64,
    pub wall_seconds: f64,
    /// Objects designed by this run per minute (`None` in files of older versions).
    #[serde(default)]
    pub throughput: Option<crate::Throughput>,
    pub rows: Vec<ObjectRow>,
}

/// What the batch is about to do.
#[derive(Clone, Debug)]
pub struct BatchPlan {
    pub in_shard: usize,
    pub already_done: usize,
    pub to_do: usize,
}

/// Count, rate and ETA after an object finished (rate over this invocation's work).
#[derive(Clone, Debug)]
pub struct Tally {
    pub finished: usize,
    pub to_do: usize,
    pub failed: usize,
    pub elapsed: Duration,
    /// Objects a second.
    pub rate: f64,
    pub eta: Option<Duration>,
}

impl Tally {
    pub fn new(finished: usize, to_do: usize, failed: usize, elapsed: Duration) -> Tally {
        let secs = elapsed.as_secs_f64();
        let rate = if secs > 0.0 {
            finished as f64 / secs
        } else {
            0.0
        };
        let left = to_do.saturating_sub(finished);
        let eta = if left == 0 {
            Some(Duration::ZERO)
        } else if rate > 0.0 {
            Some(Duration::from_secs_f64(left as f64 / rate))
        } else {
            None
        };
        Tally {
            finished,
            to_do,
            failed,
            elapsed,
            rate,
            eta,
        }
    }
}

/// Where a batch reports (the CLI draws a progress line).
pub trait BatchProgress: Send + Sync {
    fn planned(&self, _plan: &BatchPlan) {}
    fn finished(&self, _row: &ObjectRow, _tally: &Tally) {}
}

/// Reports nothing.
pub struct Quiet;
impl BatchProgress for Quiet {}

/// The object folder.
pub fn object_dir(dir: &Path, slug: &str) -> PathBuf {
    dir.join("objects").join(slug)
}

/// The `DONE` marker of an object, if it is finished (a marker that cannot be read
/// does not count: the object is redone).
pub fn read_done(dir: &Path, slug: &str) -> Option<DoneMarker> {
    let text = std::fs::read_to_string(object_dir(dir, slug).join(DONE)).ok()?;
    let m: DoneMarker = serde_json::from_str(&text).ok()?;
    (m.format == DONE_FORMAT && m.slug == slug).then_some(m)
}

/// The failure record of an object, if any.
pub fn read_failure(dir: &Path, slug: &str) -> Option<FailureRecord> {
    let text = std::fs::read_to_string(object_dir(dir, slug).join(FAILURE)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Makes `dir` a batch folder of `list`: writes `objects.json`, or checks that the
/// one there is the same list (shards of one batch share the folder).
pub fn prepare_dir(dir: &Path, list: &ObjectList) -> Result<(), EvalError> {
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).map_err(|e| EvalError::file("create", &objects, e))?;
    let p = dir.join("objects.json");
    match std::fs::read_to_string(&p) {
        Ok(text) => {
            let there = ObjectList::parse(&text, &p.display().to_string())?;
            if there != *list {
                return Err(EvalError::Input(format!(
                    "{} holds a batch of another object list ({} objects; this one has {}): give a new folder",
                    dir.display(),
                    there.len(),
                    list.len()
                )));
            }
            Ok(())
        }
        Err(_) => write_atomic(&p, list.to_json().as_bytes()),
    }
}

/// The object list of a batch folder (`DIR/objects.json`).
pub fn read_list(dir: &Path) -> Result<ObjectList, EvalError> {
    let p = dir.join("objects.json");
    if !p.exists() {
        return Err(EvalError::Input(format!(
            "{} is not a batch folder (no objects.json): run `bloxnet batch --out {}` first",
            dir.display(),
            dir.display()
        )));
    }
    ObjectList::from_file(&p)
}

/// A batch-wide gate in front of one object's client: at most `max_concurrent`
/// requests of all objects in flight (each client alone would allow that many).
struct Gated {
    inner: HttpVlm,
    gate: Arc<Semaphore>,
}

impl Vlm for Gated {
    fn chat<'a>(&'a self, request: &'a ChatRequest) -> VlmFuture<'a> {
        Box::pin(async move {
            let _permit = self.gate.acquire().await.expect("the gate is never closed");
            self.inner.chat(request).await
        })
    }
    fn endpoint(&self) -> String {
        self.inner.endpoint()
    }
}

/// Runs the batch into `dir`. Objects are started in list order, `jobs` at a time.
/// Fails only when the folder cannot be set up; objects that fail are recorded.
pub async fn run_batch(
    dir: &Path,
    list: &ObjectList,
    opts: &BatchOptions,
    progress: Arc<dyn BatchProgress>,
) -> Result<BatchSummary, EvalError> {
    let problems = opts.problems();
    if !problems.is_empty() {
        return Err(EvalError::Input(problems.join("; ")));
    }
    // What a killed earlier run was writing (objects.json, the summary) goes; the
    // object folders it was writing are cleared when their objects are redone.
    crate::remove_stale_partials(dir)?;
    prepare_dir(dir, list)?;
    let started = Instant::now();
    let mut rows: Vec<Option<ObjectRow>> = vec![None; list.len()];
    let mut todo = Vec::new();
    let mut in_shard = 0;
    for (i, o) in list.objects().iter().enumerate() {
        if !opts.shard.is_none_or(|s| s.contains(i)) {
            continue;
        }
        in_shard += 1;
        match read_done(dir, &o.slug()) {
            Some(m) => {
                rows[i] = Some(ObjectRow {
                    index: i,
                    name: o.name.clone(),
                    slug: o.slug(),
                    category: o.category.clone(),
                    status: "skipped".into(),
                    stable: Some(m.stable),
                    blocks: Some(m.blocks),
                    seconds: 0.0,
                    error: None,
                    http_requests: None,
                })
            }
            None => todo.push(i),
        }
    }
    progress.planned(&BatchPlan {
        in_shard,
        already_done: in_shard - todo.len(),
        to_do: todo.len(),
    });
    let (endpoint, gate) = match &opts.source {
        DesignSource::Vlm { config, .. } => (
            config.public_endpoint(),
            Some(Arc::new(Semaphore::new(config.max_concurrent))),
        ),
        DesignSource::Offline { .. } => ("none (offline designer)".to_owned(), None),
    };
    let jobs = Arc::new(Semaphore::new(opts.jobs()));
    let mut tasks = tokio::task::JoinSet::new();
    let mut ids = std::collections::HashMap::new();
    for &i in &todo {
        let (o, dir, opts) = (list.objects()[i].clone(), dir.to_path_buf(), opts.clone());
        let (jobs, gate) = (jobs.clone(), gate.clone());
        let h = tasks.spawn(async move {
            let _slot = jobs.acquire_owned().await.expect("never closed");
            (i, run_object(&dir, i, &o, &opts, gate).await)
        });
        ids.insert(h.id(), i);
    }
    let (mut finished, mut failed) = (0, 0);
    while let Some(joined) = tasks.join_next_with_id().await {
        let (i, row) = match joined {
            Ok((_, (i, row))) => (i, row),
            Err(e) => {
                // A panic in one object's run: recorded like any failure.
                let i = ids[&e.id()];
                let o = &list.objects()[i];
                let message = format!("internal error: {e}");
                let _ = write_failure(dir, o, opts.source.kind(), &message, Vec::new(), 0.0);
                (i, failed_row(i, o, message, 0.0))
            }
        };
        finished += 1;
        if row.status == "failed" {
            failed += 1;
        }
        progress.finished(
            &row,
            &Tally::new(finished, todo.len(), failed, started.elapsed()),
        );
        rows[i] = Some(row);
    }
    let rows: Vec<ObjectRow> = rows.into_iter().flatten().collect();
    let count = |s: &str| rows.iter().filter(|r| r.status == s).count();
    let summary = BatchSummary {
        format: "bloxnet-batch/1".into(),
        shard: opts.shard,
        designer: opts.source.kind().into(),
        model: opts.design_config("x").model,
        endpoint,
        seed: opts.seed,
        candidates: opts.candidates(),
        jobs: opts.jobs(),
        objects: in_shard,
        skipped: count("skipped"),
        done: count("done"),
        failed: count("failed"),
        stable: rows.iter().filter(|r| r.stable == Some(true)).count(),
        http_requests: rows.iter().filter_map(|r| r.http_requests).sum(),
        wall_seconds: started.elapsed().as_secs_f64(),
        throughput: Some(crate::Throughput::new(
            count("done") + count("failed"),
            "objects",
            started.elapsed().as_secs_f64(),
            // The machine's threads (the offline fit and the renders use them all,
            // whatever `--jobs` is).
            rayon::current_num_threads(),
        )),
        rows,
    };
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write_atomic(&dir.join(Shard::summary_name(opts.shard)), text.as_bytes())?;
    Ok(summary)
}

fn failed_row(i: usize, o: &Object, error: String, seconds: f64) -> ObjectRow {
    ObjectRow {
        index: i,
        name: o.name.clone(),
        slug: o.slug(),
        category: o.category.clone(),
        status: "failed".into(),
        stable: None,
        blocks: None,
        seconds,
        error: Some(error),
        http_requests: None,
    }
}

fn write_failure(
    dir: &Path,
    o: &Object,
    designer: &str,
    error: &str,
    reasons: Vec<String>,
    seconds: f64,
) -> Result<(), EvalError> {
    let rec = FailureRecord {
        name: o.name.clone(),
        slug: o.slug(),
        category: o.category.clone(),
        designer: designer.into(),
        error: error.into(),
        reasons,
        seconds,
    };
    let d = object_dir(dir, &o.slug());
    std::fs::create_dir_all(&d).map_err(|e| EvalError::file("create", &d, e))?;
    write_atomic(
        &d.join(FAILURE),
        serde_json::to_string_pretty(&rec)
            .expect("record serialises")
            .as_bytes(),
    )
}

/// One object, start to finish: clear its folder, design, then `DONE` or `failure.json`.
async fn run_object(
    dir: &Path,
    i: usize,
    o: &Object,
    opts: &BatchOptions,
    gate: Option<Arc<Semaphore>>,
) -> ObjectRow {
    let t = Instant::now();
    let folder_path = object_dir(dir, &o.slug());
    let fail = |error: String, reasons: Vec<String>, http: Option<u64>| {
        let secs = t.elapsed().as_secs_f64();
        let error = match write_failure(dir, o, opts.source.kind(), &error, reasons, secs) {
            Ok(()) => error,
            Err(e) => format!("{error} (and the failure could not be recorded: {e})"),
        };
        let mut row = failed_row(i, o, error, secs);
        row.http_requests = http;
        row
    };
    // Whatever an interrupted attempt left is redone from scratch.
    if folder_path.exists()
        && let Err(e) = std::fs::remove_dir_all(&folder_path)
    {
        return fail(
            format!("cannot clear {}: {e}", folder_path.display()),
            vec![],
            None,
        );
    }
    let config = Arc::new(opts.design_config(&o.name));
    let (setup, http_stats) = match &opts.source {
        DesignSource::Offline { library, .. } => {
            let resolved = match library.resolve(&o.name) {
                Ok(r) => r,
                Err(e) => return fail(e.message, vec![], None),
            };
            let designer = OfflineDesigner::new(
                resolved,
                FitOptions {
                    seed: opts.seed,
                    ..FitOptions::default()
                },
            );
            let judge = OfflineJudge::new(designer.scores());
            (
                RunSetup {
                    designer: Arc::new(designer),
                    judge: Arc::new(judge),
                    config: config.clone(),
                    progress: Arc::new(Silent),
                    endpoint: "none (offline designer)".into(),
                    cache: CacheInfo {
                        enabled: false,
                        dir: None,
                    },
                    http: None,
                },
                None,
            )
        }
        DesignSource::Vlm {
            config: vc,
            cache_dir,
            ..
        } => {
            let http = match HttpVlm::new(vc.clone()) {
                Ok(h) => h,
                Err(e) => return fail(e.to_string(), vec![], None),
            };
            let stats = http.stats();
            let endpoint = http.endpoint();
            let gated = Gated {
                inner: http,
                gate: gate.expect("a VLM batch has a gate"),
            };
            let (vlm, cache): (Arc<dyn Vlm>, CacheInfo) = match cache_dir {
                None => (
                    Arc::new(CachedVlm::disabled(gated)),
                    CacheInfo {
                        enabled: false,
                        dir: None,
                    },
                ),
                Some(d) => (
                    Arc::new(CachedVlm::new(gated, d.clone())),
                    CacheInfo {
                        enabled: true,
                        dir: Some(d.display().to_string()),
                    },
                ),
            };
            (
                RunSetup {
                    designer: Arc::new(VlmDesigner::new(vlm.clone())),
                    judge: Arc::new(VlmJudge::new(vlm, config.clone())),
                    config: config.clone(),
                    progress: Arc::new(Silent),
                    endpoint,
                    cache,
                    http: Some(stats.clone()),
                },
                Some(stats),
            )
        }
    };
    let folder = match RunFolder::prepare(&folder_path) {
        Ok(f) => f,
        Err(e) => return fail(e.to_string(), vec![], None),
    };
    let report = run_design(setup, folder).await;
    let http = http_stats.map(|s| s.requests());
    let report = match report {
        Ok(r) => r,
        Err(e) => return fail(e.to_string(), vec![], http),
    };
    let Some(best) = &report.best else {
        return fail(
            "every candidate failed: no design".into(),
            report.failures.clone(),
            http,
        );
    };
    if matches!(opts.source, DesignSource::Offline { .. })
        && let Err(e) = copy_best_pictures(&folder_path, best.candidate)
    {
        return fail(e.to_string(), vec![], http);
    }
    let marker = DoneMarker {
        format: DONE_FORMAT.into(),
        name: o.name.clone(),
        slug: o.slug(),
        category: o.category.clone(),
        designer: opts.source.kind().into(),
        model: report.model.clone(),
        seed: report.seed,
        stable: best.stable,
        blocks: best.blocks,
        candidate: best.candidate,
        rating: best.rating,
        front_view_iou: front_view_iou(&report, best.candidate),
        design: "best/design.json".into(),
        iso: "best/iso.png".into(),
        seconds: t.elapsed().as_secs_f64(),
        calls: report.totals.calls,
        cache_hits: report.totals.cache_hits,
        http_requests: http,
    };
    let text = serde_json::to_string_pretty(&marker).expect("marker serialises");
    if let Err(e) = write_atomic(&folder_path.join(DONE), text.as_bytes()) {
        return fail(e.to_string(), vec![], http);
    }
    ObjectRow {
        index: i,
        name: o.name.clone(),
        slug: o.slug(),
        category: o.category.clone(),
        status: "done".into(),
        stable: Some(best.stable),
        blocks: Some(best.blocks),
        seconds: marker.seconds,
        error: None,
        http_requests: http,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eta_from_the_rate_of_this_run() {
        let t = Tally::new(5, 20, 0, Duration::from_secs(10));
        assert_eq!(t.rate, 0.5);
        assert_eq!(t.eta, Some(Duration::from_secs(30)));
        assert_eq!(
            Tally::new(20, 20, 1, Duration::from_secs(3)).eta,
            Some(Duration::ZERO)
        );
        assert_eq!(Tally::new(0, 20, 0, Duration::ZERO).eta, None);
    }
}
