//! Tables II and III: can the robot build the designs? Each finished design of a
//! batch goes through the digital twin (`blox_twin::prepare_design` and `run_trials`), exactly as
//! `bloxnet assemble DESIGN --sim --trials T --seed S [--singulated] [--no-redesign]`
//! runs it (same loading, same redesign, same seed for every design), so any row can
//! be reproduced by that command:
//!
//! | table | condition | columns |
//! |---|---|---|
//! | II | tilt-plate reset, after perturbation redesign | % blocks adjusted during reset, % correct blocks placed, % assemblies completed |
//! | III | blocks singulated, as designed | % placed correct, % correct in the end state, % full completion |
//! | III | blocks singulated, after redesign | the same |
//!
//! Means are over designs (each design weighs the same, as the paper's rows do).
//! Designs run in parallel (rayon), the largest first, each taken by the next free
//! thread, and so do the trials of each design; the numbers depend on the seed
//! only. A redesign that moved nothing has its Table III trials from the "as
//! designed" ones (the same design and seeds: the same trials). The report says how
//! many trials this run made and how fast ([`crate::Throughput`]).
//!
//! Resumable: each design's row is written (atomically) to
//! `eval/constructability/<slug>.json` as soon as it is done, with the settings and
//! the batch's `DONE` marker it was computed from. A rerun with the same settings
//! takes the rows it finds instead of running them again (a killed run loses only
//! the designs in flight), so its [`RESULTS`] equal an uninterrupted run's except for
//! the timings (`seconds`, `wall_seconds`).

use crate::batch::{DoneMarker, object_dir, read_done};
use crate::objects::ObjectList;
use crate::{EvalError, read_json, remove_stale_partials, write_atomic};
use blox_core::{BlockSet, Design};
use blox_robot::Workcell;
pub use blox_twin::RedesignNote;
use blox_twin::{Prepared, SimReport, TwinParams, prepare_design, run_trials};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Where the results go, under the batch folder.
pub const RESULTS: &str = "eval/constructability.json";
/// Where each design's row is kept until the results are written (and after, for
/// the next rerun): `ROWS/<slug>.json`.
pub const ROWS: &str = "eval/constructability";
/// Format tag of a design's row file.
const ROW_FORMAT: &str = "bloxnet-constructability-row/1";

/// Settings of a constructability run.
#[derive(Clone)]
pub struct ConstructabilityOptions {
    pub trials: u32,
    pub seed: u64,
    pub table_ii: bool,
    pub table_iii: bool,
    /// Only these objects (indices into the list), else every finished design.
    pub only: Option<Vec<usize>>,
    /// At most this many designs (the first ones in list order).
    pub limit: Option<usize>,
    pub workcell: Workcell,
    /// `singulated` is set per condition; the rest (noise) applies to all.
    pub twin: TwinParams,
    /// Block set for every design; `None`: each run's own `blockset.json`.
    pub blockset: Option<BlockSet>,
}

impl ConstructabilityOptions {
    pub fn new(trials: u32, seed: u64) -> ConstructabilityOptions {
        ConstructabilityOptions {
            trials,
            seed,
            table_ii: true,
            table_iii: true,
            only: None,
            limit: None,
            workcell: Workcell::default(),
            twin: TwinParams::default(),
            blockset: None,
        }
    }
}

/// A design's row as kept in [`ROWS`]: valid for a rerun only if `key` is the same.
#[derive(Serialize, Deserialize)]
struct RowFile {
    format: String,
    key: serde_json::Value,
    row: DesignRow,
}

/// What a design's row depends on: the settings and the batch's `DONE` marker of the
/// design (redesigning the object in the batch writes a new marker, so the row is
/// computed again).
fn row_key(opts: &ConstructabilityOptions, marker: &DoneMarker) -> serde_json::Value {
    serde_json::json!({
        "trials": opts.trials,
        "seed": opts.seed,
        "table_ii": opts.table_ii,
        "table_iii": opts.table_iii,
        "workcell": opts.workcell,
        "twin": opts.twin,
        // BlockSet has no serde form; its Debug text names every type and size.
        "blockset": opts.blockset.as_ref().map(|b| format!("{b:?}")),
        "done": marker,
    })
}

/// The row of an earlier run with the same key, if one is there and readable.
fn earlier_row(path: &Path, key: &serde_json::Value) -> Option<DesignRow> {
    let f: RowFile = read_json(path).ok()?;
    (f.format == ROW_FORMAT && f.key == *key).then_some(f.row)
}

/// One condition of one design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionResult {
    pub redesigned: bool,
    pub singulated: bool,
    pub trials: u32,
    pub seed: u64,
    pub reset_adjusted_pct: f64,
    pub placed_correct_pct: f64,
    pub end_state_pct: f64,
    pub completion_pct: f64,
    pub completed: u32,
    /// Why trials did not complete, with counts ("a plan was refused: ... (x2)").
    pub failures: Vec<String>,
    /// The same by category (`tool_hit_structure`, `structure_fell` ...).
    #[serde(default)]
    pub failure_reasons: BTreeMap<String, u32>,
    /// Trials in which a robot part touched a block of the structure.
    #[serde(default)]
    pub trials_with_structure_contact: u32,
    pub seconds: f64,
}

impl ConditionResult {
    fn of(r: &SimReport, redesigned: bool, seconds: f64) -> ConditionResult {
        let mut failures: Vec<(String, usize)> = Vec::new();
        for t in &r.per_trial {
            if let Some(f) = &t.failure {
                match failures.iter_mut().find(|(x, _)| x == f) {
                    Some((_, c)) => *c += 1,
                    None => failures.push((f.clone(), 1)),
                }
            }
        }
        ConditionResult {
            redesigned,
            singulated: r.params.singulated,
            trials: r.trials,
            seed: r.seed,
            reset_adjusted_pct: r.reset_adjusted_pct,
            placed_correct_pct: r.placed_correct_pct,
            end_state_pct: r.end_state_pct,
            completion_pct: r.completion_pct,
            completed: r.per_trial.iter().filter(|t| t.completed).count() as u32,
            failures: failures
                .into_iter()
                .map(|(f, c)| if c > 1 { format!("{f} (x{c})") } else { f })
                .collect(),
            failure_reasons: r
                .failure_reasons
                .iter()
                .map(|(k, n)| (k.as_str().to_owned(), *n))
                .collect(),
            trials_with_structure_contact: r.trials_with_structure_contact,
            seconds,
        }
    }
}

/// One design's row of Tables II and III.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignRow {
    pub name: String,
    pub slug: String,
    pub category: String,
    pub blocks: usize,
    pub redesign: Option<RedesignNote>,
    /// Table II: reset, redesigned.
    pub table_ii: Option<ConditionResult>,
    /// Table III: singulated, as designed / after redesign.
    pub table_iii_as_designed: Option<ConditionResult>,
    pub table_iii_redesigned: Option<ConditionResult>,
    /// Why the design could not be evaluated (in full or in part).
    pub error: Option<String>,
}

/// Means over designs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Means {
    pub designs: usize,
    pub reset_adjusted_pct: f64,
    pub placed_correct_pct: f64,
    pub end_state_pct: f64,
    pub completion_pct: f64,
    /// Failed trials over all designs, by reason, and trials in which the robot
    /// touched the structure.
    #[serde(default)]
    pub failure_reasons: BTreeMap<String, u32>,
    #[serde(default)]
    pub trials_with_structure_contact: u32,
}

impl Means {
    fn of<'a>(rs: impl Iterator<Item = &'a ConditionResult>) -> Option<Means> {
        let rs: Vec<&ConditionResult> = rs.collect();
        if rs.is_empty() {
            return None;
        }
        let n = rs.len() as f64;
        let mean = |f: fn(&ConditionResult) -> f64| rs.iter().map(|r| f(r)).sum::<f64>() / n;
        Some(Means {
            designs: rs.len(),
            reset_adjusted_pct: mean(|r| r.reset_adjusted_pct),
            placed_correct_pct: mean(|r| r.placed_correct_pct),
            end_state_pct: mean(|r| r.end_state_pct),
            completion_pct: mean(|r| r.completion_pct),
            failure_reasons: rs.iter().flat_map(|r| &r.failure_reasons).fold(
                BTreeMap::new(),
                |mut m, (k, n)| {
                    *m.entry(k.clone()).or_insert(0) += n;
                    m
                },
            ),
            trials_with_structure_contact: rs.iter().map(|r| r.trials_with_structure_contact).sum(),
        })
    }
}

/// `eval/constructability.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConstructabilityReport {
    pub format: String,
    pub trials: u32,
    pub seed: u64,
    pub table_ii: bool,
    pub table_iii: bool,
    /// The twin's parameters (noise, perception, reset) as used.
    pub twin: serde_json::Value,
    pub designs: Vec<DesignRow>,
    pub mean_table_ii: Option<Means>,
    pub mean_table_iii_as_designed: Option<Means>,
    pub mean_table_iii_redesigned: Option<Means>,
    /// Designs with an error.
    pub errors: usize,
    pub wall_seconds: f64,
    /// Trials run by this run (rows taken from an earlier run not counted).
    #[serde(default)]
    pub throughput: Option<crate::Throughput>,
}

/// Loads a design as `bloxnet assemble` does: matched to the set, typed, dropped.
fn load_design(path: &Path, set: &BlockSet, name: &str) -> Result<Design, blox_core::InputError> {
    let mut design = blox_sim::load_design(path, set)?.design;
    if design.name.is_none() {
        design.name = Some(name.to_owned());
    }
    Ok(design)
}

/// One condition's trials of a prepared design.
fn trials(
    p: &Prepared,
    set: &BlockSet,
    opts: &ConstructabilityOptions,
    singulated: bool,
    run: &AtomicUsize,
) -> ConditionResult {
    run.fetch_add(opts.trials as usize, Ordering::Relaxed);
    let t = Instant::now();
    let params = TwinParams {
        singulated,
        ..opts.twin.clone()
    };
    let r = run_trials(
        &p.design,
        &p.assignments,
        set,
        &opts.workcell,
        &params,
        opts.trials,
        opts.seed,
    );
    ConditionResult::of(&r, p.redesign.is_some(), t.elapsed().as_secs_f64())
}

fn evaluate(
    dir: &Path,
    list: &ObjectList,
    index: usize,
    marker: &DoneMarker,
    opts: &ConstructabilityOptions,
    run: &AtomicUsize,
) -> DesignRow {
    let o = &list.objects()[index];
    let mut row = DesignRow {
        name: o.name.clone(),
        slug: o.slug(),
        category: o.category.clone(),
        blocks: 0,
        redesign: None,
        table_ii: None,
        table_iii_as_designed: None,
        table_iii_redesigned: None,
        error: None,
    };
    let folder = object_dir(dir, &o.slug());
    let set = match &opts.blockset {
        Some(s) => s.clone(),
        None if folder.join("blockset.json").exists() => {
            match BlockSet::from_file(&folder.join("blockset.json")) {
                Ok(s) => s,
                Err(e) => {
                    row.error = Some(e.to_string());
                    return row;
                }
            }
        }
        None => BlockSet::printed(),
    };
    let design = match load_design(&folder.join(&marker.design), &set, &o.name) {
        Ok(d) => d,
        Err(e) => {
            row.error = Some(e.to_string());
            return row;
        }
    };
    row.blocks = design.blocks.len();
    let mut errors = Vec::new();
    // As `bloxnet assemble --sim [--no-redesign]` prepares it (blox_twin::evaluate).
    let as_designed = opts.table_iii.then(|| prepare_design(&design, &set, false));
    let redesigned = (opts.table_ii || opts.table_iii).then(|| prepare_design(&design, &set, true));
    if let Some(p) = &as_designed {
        match p {
            Ok(p) => row.table_iii_as_designed = Some(trials(p, &set, opts, true, run)),
            Err(e) => errors.push(format!("as designed: {e}")),
        }
    }
    match redesigned {
        None => {}
        Some(Err(e)) => errors.push(e.to_string()),
        Some(Ok(p)) => {
            row.redesign = p.redesign.clone();
            if opts.table_ii {
                row.table_ii = Some(trials(&p, &set, opts, false, run));
            }
            if opts.table_iii {
                // A redesign that moved nothing builds the same design with the same
                // seeds: its trials are the ones just run (the same numbers).
                let same = as_designed
                    .as_ref()
                    .and_then(|a| a.as_ref().ok())
                    .is_some_and(|a| a.design == p.design && a.assignments == p.assignments);
                row.table_iii_redesigned = match (&row.table_iii_as_designed, same) {
                    (Some(r), true) => Some(ConditionResult {
                        redesigned: true,
                        seconds: 0.0,
                        ..r.clone()
                    }),
                    _ => Some(trials(&p, &set, opts, true, run)),
                };
            }
        }
    }
    if !errors.is_empty() {
        row.error = Some(errors.join("; "));
    }
    row
}

/// Runs Tables II/III over the finished designs of the batch in `dir` and writes
/// [`RESULTS`]. `progress(row, done, total)` is called as designs finish.
pub fn run_constructability(
    dir: &Path,
    list: &ObjectList,
    opts: &ConstructabilityOptions,
    progress: &(dyn Fn(&DesignRow, usize, usize) + Sync),
) -> Result<ConstructabilityReport, EvalError> {
    if opts.trials == 0 {
        return Err(EvalError::Input("--trials must be at least 1".into()));
    }
    if !opts.table_ii && !opts.table_iii {
        return Err(EvalError::Input(
            "nothing to run: ask for table ii, table iii or both".into(),
        ));
    }
    let started = Instant::now();
    let mut chosen: Vec<(usize, DoneMarker)> = (0..list.len())
        .filter(|&i| opts.only.as_ref().is_none_or(|o| o.contains(&i)))
        .filter_map(|i| Some((i, read_done(dir, &list.objects()[i].slug())?)))
        .collect();
    if let Some(k) = opts.limit {
        chosen.truncate(k);
    }
    if chosen.is_empty() {
        return Err(EvalError::Input(format!(
            "{} has no finished designs to build{}",
            dir.display(),
            if opts.only.is_some() {
                " among the objects asked for"
            } else {
                " (run `bloxnet batch` first)"
            }
        )));
    }
    let rows_dir = dir.join(ROWS);
    for d in [dir.to_path_buf(), dir.join("eval"), rows_dir.clone()] {
        remove_stale_partials(&d)?;
    }
    let done = AtomicUsize::new(0);
    let trials_run = AtomicUsize::new(0);
    // Largest designs first, each taken by the next free thread (the trials of a
    // design spread over the threads too): the longest come early, so no core sits
    // idle at the end waiting for one last big design.
    let total = chosen.len();
    let mut order: Vec<(usize, usize, DoneMarker)> = chosen
        .into_iter()
        .enumerate()
        .map(|(k, (i, marker))| (k, i, marker))
        .collect();
    order.sort_by_key(|(k, _, m)| (std::cmp::Reverse(m.blocks), *k));
    let mut rows: Vec<(usize, DesignRow)> = order
        .into_iter()
        .par_bridge()
        .map(|(k, i, marker)| -> Result<(usize, DesignRow), EvalError> {
            let slug = list.objects()[i].slug();
            let key = row_key(opts, &marker);
            let path = rows_dir.join(format!("{slug}.json"));
            let row = match earlier_row(&path, &key) {
                Some(row) => row,
                None => {
                    let row = evaluate(dir, list, i, &marker, opts, &trials_run);
                    let file = RowFile {
                        format: ROW_FORMAT.into(),
                        key,
                        row,
                    };
                    let text = serde_json::to_string_pretty(&file).expect("row serialises");
                    write_atomic(&path, text.as_bytes())?;
                    file.row
                }
            };
            let n = done.fetch_add(1, Ordering::SeqCst) + 1;
            progress(&row, n, total);
            Ok((k, row))
        })
        .collect::<Result<_, _>>()?;
    // Back in list order.
    rows.sort_by_key(|(k, _)| *k);
    let designs: Vec<DesignRow> = rows.into_iter().map(|(_, r)| r).collect();
    let report = ConstructabilityReport {
        format: "bloxnet-constructability/1".into(),
        trials: opts.trials,
        seed: opts.seed,
        table_ii: opts.table_ii,
        table_iii: opts.table_iii,
        twin: serde_json::to_value(&opts.twin).expect("params serialise"),
        mean_table_ii: Means::of(designs.iter().filter_map(|d| d.table_ii.as_ref())),
        mean_table_iii_as_designed: Means::of(
            designs
                .iter()
                .filter_map(|d| d.table_iii_as_designed.as_ref()),
        ),
        mean_table_iii_redesigned: Means::of(
            designs
                .iter()
                .filter_map(|d| d.table_iii_redesigned.as_ref()),
        ),
        errors: designs.iter().filter(|d| d.error.is_some()).count(),
        designs,
        wall_seconds: started.elapsed().as_secs_f64(),
        throughput: Some(crate::Throughput::new(
            trials_run.into_inner(),
            "trials",
            started.elapsed().as_secs_f64(),
            rayon::current_num_threads(),
        )),
    };
    let text = serde_json::to_string_pretty(&report).expect("report serialises");
    write_atomic(&dir.join(RESULTS), text.as_bytes())?;
    Ok(report)
}
