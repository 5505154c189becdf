//! The offline designer behind `blox_design`'s seams: [`OfflineDesigner`] makes the
//! candidates (silhouette -> fit -> design, checked and rendered like any other) and
//! [`OfflineJudge`] rates and compares them by their front-view IoU, so a run writes
//! the same folder as with a VLM and needs no network.
//!
//! Candidate k uses the k-th silhouette of the query (its alternatives, in the order
//! of `picks.json`), with a different seed once the alternatives run out.

use crate::OfflineError;
use crate::design::Look;
use crate::fit::{Fit, FitOptions, ScaleResult, fit};
use crate::font::text_silhouette;
use crate::icon::Attribution;
use crate::images::{overlay_png, silhouette_png};
use crate::library::{Resolved, Target};
use crate::raster::{DEFAULT_LONG_SIDE_PX, Silhouette, silhouette_of};
use blox_core::{BlockSet, Design};
use blox_design::judge::Comparison;
use blox_design::parse::Choice;
use blox_design::report::StageRecord;
use blox_design::views::check_and_render;
use blox_design::{CandidateJob, Designer, Draft, Judge, Rating};
use blox_vlm::Transcript;
use futures::future::BoxFuture;
use serde::Serialize;
use std::collections::HashMap;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Below this front-view IoU a word is shortened (see [`design_text`]).
pub const WORD_IOU: f64 = 0.6;

/// What the offline designer made of one silhouette.
#[derive(Clone, Debug)]
pub struct OfflineDesign {
    /// Dropped, typed, coloured, with metadata.
    pub design: Design,
    pub fit: Fit,
    pub silhouette: Silhouette,
    /// e.g. "built the first 3 of 5 characters: the blocks run out".
    pub note: Option<String>,
}

/// One candidate as report.json records it (`candidates[k].designer_report`).
#[derive(Clone, Debug, Serialize)]
pub struct OfflineRecord {
    pub summary: String,
    pub query: String,
    pub found_as: String,
    pub silhouette: Attribution,
    pub front_view_iou: f64,
    pub blocks: usize,
    pub blocks_by_type: Vec<(String, usize)>,
    /// Width and height of the silhouette as fitted (mm).
    pub silhouette_size_mm: [f64; 2],
    pub removed_by_physics: usize,
    pub evaluations: u64,
    pub fit_seconds: f64,
    pub note: Option<String>,
    pub scales: Vec<ScaleResult>,
}

impl OfflineRecord {
    pub fn of(d: &OfflineDesign, resolved: &Resolved) -> OfflineRecord {
        let mut by_type: Vec<(String, usize)> = Vec::new();
        for b in &d.design.blocks {
            let t = b.block_type.clone().unwrap_or_default();
            match by_type.iter_mut().find(|(n, _)| *n == t) {
                Some((_, c)) => *c += 1,
                None => by_type.push((t, 1)),
            }
        }
        let a = &d.silhouette.attribution;
        OfflineRecord {
            summary: format!(
                "{} ({}, {}): front-view IoU {:.3}, {} blocks, {}, fit {:.1} s{}",
                a.source,
                a.license,
                a.author,
                d.fit.iou,
                d.design.blocks.len(),
                match &d.fit.robustness {
                    Some(r) => format!(
                        "least static margin {} ({})",
                        r.least_margin.map_or("-".into(), |m| format!("{m:.2}")),
                        if r.robust { "robust" } else { "NOT robust" }
                    ),
                    None => "robustness not judged".into(),
                },
                d.fit.seconds,
                d.note.as_ref().map_or(String::new(), |n| format!("; {n}"))
            ),
            query: resolved.query.clone(),
            found_as: resolved.how.clone(),
            silhouette: a.clone(),
            front_view_iou: crate::design::round4(d.fit.iou),
            blocks: d.design.blocks.len(),
            blocks_by_type: by_type,
            silhouette_size_mm: [
                crate::design::round4(d.fit.width_mm),
                crate::design::round4(d.fit.height_mm),
            ],
            removed_by_physics: d.fit.removed_by_physics,
            evaluations: d.fit.evaluations,
            fit_seconds: d.fit.seconds,
            note: d.note.clone(),
            scales: d.fit.scales.clone(),
        }
    }
}

/// Fits `sil` and makes the design.
pub fn design_silhouette(
    sil: &Silhouette,
    set: &BlockSet,
    name: &str,
    look: Look,
    opts: &FitOptions,
) -> Result<OfflineDesign, OfflineError> {
    let f = fit(sil, set, opts).map_err(|source| OfflineError::Fit {
        label: sil.label.clone(),
        source,
    })?;
    let design = crate::design::design_of(&f, sil, set, name, look);
    Ok(OfflineDesign {
        design,
        fit: f,
        silhouette: sil.clone(),
        note: None,
    })
}

/// Builds `text` in the block font. If the blocks cannot make the whole text well
/// (front-view IoU below [`WORD_IOU`]), the first characters that can are built and
/// the note says so.
pub fn design_text(
    text: &str,
    set: &BlockSet,
    name: &str,
    opts: &FitOptions,
) -> Result<OfflineDesign, OfflineError> {
    let chars: Vec<char> = text.trim().chars().collect();
    let mut best: Option<OfflineDesign> = None;
    for n in (1..=chars.len()).rev() {
        let part: String = chars[..n].iter().collect();
        if part.ends_with(' ') {
            continue;
        }
        let sil = text_silhouette(&part, name)?;
        // Strokes from stroke-sized blocks; the search is small, so more restarts.
        let o = FitOptions {
            grid_mm: Some(crate::font::CELL_MM),
            restarts: opts.restarts.max(4),
            ..opts.clone()
        };
        let look = Look {
            category: "letters",
            regions: &[],
        };
        let mut d = design_silhouette(&sil, set, name, look, &o)?;
        if n < chars.len() {
            d.note = Some(format!(
                "built the first {n} of {} characters ({part:?}): the blocks do not make more of {text:?} well",
                chars.len()
            ));
        }
        let good = d.fit.iou >= WORD_IOU;
        if best.as_ref().is_none_or(|b| d.fit.iou > b.fit.iou) {
            best = Some(d);
        }
        if good {
            break;
        }
    }
    best.ok_or(OfflineError::NoText)
}

/// Candidate `k`'s design for a resolved query.
pub fn design_candidate(
    resolved: &Resolved,
    set: &BlockSet,
    name: &str,
    k: usize,
    opts: &FitOptions,
) -> Result<OfflineDesign, OfflineError> {
    match &resolved.target {
        Target::Text(t) => {
            let o = FitOptions {
                seed: opts.seed.wrapping_add(k as u64),
                ..opts.clone()
            };
            design_text(t, set, name, &o)
        }
        Target::Picture(sil) => {
            let o = FitOptions {
                seed: opts.seed.wrapping_add(k as u64),
                ..opts.clone()
            };
            // No object: the picture's own colours, else the neutral palette.
            let look = Look {
                category: resolved.category(),
                regions: &[],
            };
            design_silhouette(sil, set, name, look, &o)
        }
        Target::Icons(icons) => {
            let icon = &icons[k % icons.len()];
            let o = FitOptions {
                seed: opts.seed.wrapping_add((k / icons.len()) as u64),
                ..opts.clone()
            };
            let sil = silhouette_of(icon, name, DEFAULT_LONG_SIDE_PX)?;
            let look = Look {
                category: resolved.category(),
                regions: resolved.object.as_ref().map_or(&[], |o| &o.colors),
            };
            design_silhouette(&sil, set, name, look, &o)
        }
    }
}

/// IoU of each candidate's design, for the judge.
#[derive(Default)]
pub struct Scores {
    by_index: Mutex<HashMap<usize, f64>>,
    by_image: Mutex<HashMap<u64, f64>>,
}

fn digest(png: &[u8]) -> u64 {
    let mut h = DefaultHasher::new();
    png.hash(&mut h);
    h.finish()
}

impl Scores {
    pub fn record(&self, index: usize, iso_png: &[u8], iou: f64) {
        self.by_index.lock().unwrap().insert(index, iou);
        self.by_image.lock().unwrap().insert(digest(iso_png), iou);
    }
    fn of_index(&self, index: usize) -> Option<f64> {
        self.by_index.lock().unwrap().get(&index).copied()
    }
    fn of_image(&self, png: &[u8]) -> Option<f64> {
        self.by_image.lock().unwrap().get(&digest(png)).copied()
    }
}

/// The offline designer for one resolved query.
pub struct OfflineDesigner {
    resolved: Resolved,
    options: FitOptions,
    scores: Arc<Scores>,
}

impl OfflineDesigner {
    pub fn new(resolved: Resolved, options: FitOptions) -> OfflineDesigner {
        OfflineDesigner {
            resolved,
            options,
            scores: Arc::default(),
        }
    }
    /// The scores its judge needs ([`OfflineJudge::new`]).
    pub fn scores(&self) -> Arc<Scores> {
        self.scores.clone()
    }
}

impl Designer for OfflineDesigner {
    fn kind(&self) -> &'static str {
        "offline"
    }

    fn draft<'a>(&'a self, job: &'a CandidateJob) -> BoxFuture<'a, Draft> {
        Box::pin(async move {
            let cfg = job.config.clone();
            let k = job.index;
            job.progress
                .candidate(k, "fitting blocks to the silhouette");
            let resolved = self.resolved.clone();
            let opts = self.options.clone();
            let t0 = Instant::now();
            let out = blox_design::views::cpu(move || {
                let d = design_candidate(&resolved, &cfg.blockset, &cfg.target, k, &opts)?;
                let checked = check_and_render(&d.design, &cfg.physics, cfg.image_size);
                let overlay = overlay_png(
                    &d.silhouette,
                    d.fit.mm_per_px,
                    &checked.design.blocks,
                    cfg.image_size,
                );
                let sil = silhouette_png(&d.silhouette);
                Ok::<_, OfflineError>((d, checked, overlay, sil))
            })
            .await;
            let mut stage = StageRecord::new("fit", 0.0);
            stage.calls = 0;
            let mut draft = Draft::default();
            match out {
                Ok((d, checked, overlay, sil)) => {
                    stage.ok = true;
                    let record = OfflineRecord::of(&d, &self.resolved);
                    if let Some(Ok(png)) = &checked.iso_png {
                        self.scores.record(k, png, d.fit.iou);
                    }
                    let mut value = serde_json::to_value(&record).expect("record serialises");
                    value["seconds"] = serde_json::json!(t0.elapsed().as_secs_f64());
                    draft.report = Some(value);
                    draft.images = vec![
                        ("overlay.png".into(), overlay),
                        ("silhouette.png".into(), sil),
                    ];
                    draft.design = Some(d.design);
                    draft.checked = Some(checked);
                }
                Err(e) => {
                    // The run's records hold plain text: the error is written as it reads.
                    stage.error = Some(e.to_string());
                    draft.failure = Some(e.to_string());
                }
            }
            draft.stages.push(stage);
            draft
        })
    }
}

/// Rates a candidate 1-5 from its front-view IoU (1 + 5 x IoU, rounded down, at most
/// 5: IoU 0.6 rates 4, 0.8 rates 5) and prefers the higher IoU in a comparison.
pub struct OfflineJudge {
    scores: Arc<Scores>,
}

impl OfflineJudge {
    pub fn new(scores: Arc<Scores>) -> OfflineJudge {
        OfflineJudge { scores }
    }
}

/// The rating of an IoU (see [`OfflineJudge`]).
pub fn rating_of(iou: f64) -> u8 {
    (1.0 + 5.0 * iou.clamp(0.0, 1.0)).floor().min(5.0) as u8
}

impl Judge for OfflineJudge {
    fn rate<'a>(
        &'a self,
        index: usize,
        _tag: &'a str,
        _views: &'a [&'a [u8]],
        _transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Rating> {
        Box::pin(async move {
            match self.scores.of_index(index) {
                Some(iou) => Rating {
                    score: Some(rating_of(iou)),
                    reason: Some(format!(
                        "front-view IoU {iou:.3} with the silhouette (offline rating: 1 + 5 x IoU, rounded down, at most 5)"
                    )),
                    ..Rating::default()
                },
                None => Rating {
                    error: Some("no IoU recorded for this candidate".into()),
                    ..Rating::default()
                },
            }
        })
    }

    fn compare<'a>(
        &'a self,
        _label: &'a str,
        first: &'a [u8],
        second: &'a [u8],
        _transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Comparison> {
        Box::pin(async move {
            match (self.scores.of_image(first), self.scores.of_image(second)) {
                (Some(a), Some(b)) => Comparison {
                    choice: Some(if a >= b { Choice::A } else { Choice::B }),
                    ..Comparison::default()
                },
                _ => Comparison {
                    error: Some("an image has no recorded IoU".into()),
                    ..Comparison::default()
                },
            }
        })
    }
}

/// The offline pictures of the chosen candidate, copied into the run folder's
/// `best/` beside the design: the overlay, the front view, the silhouette.
pub fn copy_best_pictures(
    run_folder: &std::path::Path,
    candidate: usize,
) -> Result<(), crate::OfflineError> {
    let cdir = run_folder.join("candidates").join(candidate.to_string());
    for (from, to) in [
        ("overlay.png", "overlay.png"),
        ("y.png", "front.png"),
        ("silhouette.png", "silhouette.png"),
    ] {
        if cdir.join(from).exists() {
            let dest = run_folder.join("best").join(to);
            // Read, then written whole: a copy killed halfway would leave half a picture.
            std::fs::read(cdir.join(from))
                .and_then(|bytes| blox_core::atomic::write_atomic(&dest, &bytes))
                .map_err(|source| crate::OfflineError::Io {
                    action: "write",
                    path: dest.clone(),
                    source,
                })?;
        }
    }
    Ok(())
}

/// The front-view IoU the offline designer recorded for `candidate` of a run.
pub fn front_view_iou(report: &blox_design::RunReport, candidate: usize) -> Option<f64> {
    report
        .candidates
        .iter()
        .find(|c| c.index == candidate)
        .and_then(|c| c.designer_report.as_ref())
        .and_then(|d| d["front_view_iou"].as_f64())
}
