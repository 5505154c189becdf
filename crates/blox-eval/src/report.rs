//! The evaluation report of a batch folder, from whatever has been run so far:
//!
//! ```text
//! DIR/report.md, report.json     the batch state, Table I, Tables II/III, failures
//! DIR/contact_sheet.png          every design's iso render with its label (and ranks)
//! DIR/plots/top1_vs_n.png        Top-1 accuracy against N, with chance (100/N)
//! DIR/plots/completion.png       % assemblies completed per design, with and without redesign
//! ```
//!
//! Inputs are the batch's `DONE` / `failure.json` records and, when present,
//! `eval/recognizability.json` and `eval/constructability.json`. Rewritten by every
//! `bloxnet eval` command, so it always shows the latest results together.

use crate::batch::{DoneMarker, FailureRecord, object_dir, read_done, read_failure};
use crate::constructability::{self, ConditionResult, ConstructabilityReport};
use crate::objects::ObjectList;
use crate::plot::{
    GREY, INK, Key, LIGHT, LegendEntry, PictureBackend, TEXT, TickedAxis, blank, draw_head, err,
    head_height, rgb,
};
use crate::recognizability::{self, RecognizabilityReport};
use crate::{EvalError, read_json, write_atomic};
use blox_render::draw::{Canvas, fit_text, text_width};
use image::RgbImage;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::Serialize;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What [`write_report`] wrote (paths relative to the batch folder).
#[derive(Clone, Debug, Serialize)]
pub struct ReportFiles {
    pub files: Vec<String>,
    pub report: Value,
}

enum State {
    Done(DoneMarker),
    Failed(FailureRecord),
    NotRun,
}

fn states(dir: &Path, list: &ObjectList) -> Vec<State> {
    list.objects()
        .iter()
        .map(|o| match read_done(dir, &o.slug()) {
            Some(m) => State::Done(m),
            None => match read_failure(dir, &o.slug()) {
                Some(f) => State::Failed(f),
                None => State::NotRun,
            },
        })
        .collect()
}

fn pct(x: f64) -> String {
    format!("{x:.1}%")
}

/// Writes report.md, report.json, the contact sheet and the plots into `dir`.
pub fn write_report(dir: &Path, list: &ObjectList) -> Result<ReportFiles, EvalError> {
    // Leftovers of a report killed mid-write.
    for d in [dir.to_path_buf(), dir.join("plots")] {
        crate::remove_stale_partials(&d)?;
    }
    let st = states(dir, list);
    let recog: Option<RecognizabilityReport> = {
        let p = dir.join(recognizability::RESULTS);
        p.exists().then(|| read_json(&p)).transpose()?
    };
    let constr: Option<ConstructabilityReport> = {
        let p = dir.join(constructability::RESULTS);
        p.exists().then(|| read_json(&p)).transpose()?
    };
    let mut files = vec!["report.md".to_owned(), "report.json".to_owned()];

    let done: Vec<&DoneMarker> = st
        .iter()
        .filter_map(|s| match s {
            State::Done(m) => Some(m),
            _ => None,
        })
        .collect();
    let failed: Vec<&FailureRecord> = st
        .iter()
        .filter_map(|s| match s {
            State::Failed(f) => Some(f),
            _ => None,
        })
        .collect();
    let not_run = st.iter().filter(|s| matches!(s, State::NotRun)).count();
    let stable = done.iter().filter(|m| m.stable).count();
    let mut designers: Vec<String> = done
        .iter()
        .map(|m| format!("{} (model {}, seed {})", m.designer, m.model, m.seed))
        .collect();
    designers.sort();
    designers.dedup();

    if !done.is_empty() || !failed.is_empty() {
        contact_sheet(dir, list, &st, recog.as_ref())?;
        files.push("contact_sheet.png".into());
    }
    if let Some(r) = &recog {
        let img = top1_plot(r).map_err(EvalError::Io)?;
        save_png(&img, &dir.join("plots/top1_vs_n.png"))?;
        files.push("plots/top1_vs_n.png".into());
    }
    if let Some(c) = &constr {
        let img = completion_plot(c).map_err(EvalError::Io)?;
        save_png(&img, &dir.join("plots/completion.png"))?;
        files.push("plots/completion.png".into());
    }

    // report.json: the state and the tables (per-query and per-trial details stay
    // in eval/*.json).
    let report = json!({
        "format": "bloxnet-eval-report/1",
        "objects": list.len(),
        "categories": list.categories().iter().map(|(c, n)| json!({"category": c, "objects": n})).collect::<Vec<_>>(),
        "batch": {
            "finished": done.len(),
            "stable": stable,
            "failed": failed.iter().map(|f| json!({"name": f.name, "error": f.error})).collect::<Vec<_>>(),
            "not_run": not_run,
            "designers": designers,
        },
        "recognizability": recog.as_ref().map(|r| json!({
            "results": recognizability::RESULTS,
            "model": r.model, "endpoint": r.endpoint, "seed": r.seed, "ns": r.ns,
            "designs": r.designs, "errors": r.errors,
            "calls": r.calls, "cache_hits": r.cache_hits, "http_requests": r.http_requests,
            "table_i": r.metrics,
            "by_category": r.by_category,
        })),
        "constructability": constr.as_ref().map(|c| json!({
            "results": constructability::RESULTS,
            "trials": c.trials, "seed": c.seed,
            "mean_table_ii": c.mean_table_ii,
            "mean_table_iii_as_designed": c.mean_table_iii_as_designed,
            "mean_table_iii_redesigned": c.mean_table_iii_redesigned,
            "errors": c.errors,
            "designs": c.designs.iter().map(|d| json!({
                "name": d.name, "blocks": d.blocks,
                "table_ii": d.table_ii.as_ref().map(columns_ii),
                "table_iii_as_designed": d.table_iii_as_designed.as_ref().map(columns_iii),
                "table_iii_redesigned": d.table_iii_redesigned.as_ref().map(columns_iii),
                "blocks_moved_by_redesign": d.redesign.as_ref().map(|r| r.blocks_moved),
                "error": d.error,
            })).collect::<Vec<_>>(),
        })),
        "files": files,
    });
    write_atomic(
        &dir.join("report.json"),
        serde_json::to_string_pretty(&report)
            .expect("report serialises")
            .as_bytes(),
    )?;
    let md = markdown(
        dir,
        list,
        &done,
        &failed,
        not_run,
        &designers,
        recog.as_ref(),
        constr.as_ref(),
        &files,
    );
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(ReportFiles { files, report })
}

fn columns_ii(r: &ConditionResult) -> Value {
    json!({
        "blocks_adjusted_during_reset_pct": r.reset_adjusted_pct,
        "correct_blocks_placed_pct": r.placed_correct_pct,
        "assemblies_completed_pct": r.completion_pct,
    })
}

fn columns_iii(r: &ConditionResult) -> Value {
    json!({
        "placed_correct_pct": r.placed_correct_pct,
        "end_state_pct": r.end_state_pct,
        "completion_pct": r.completion_pct,
    })
}

/// report.md: the batch's state, Table I, Tables II and III, the objects without a
/// design and the files, one section each.
#[allow(clippy::too_many_arguments)]
fn markdown(
    dir: &Path,
    list: &ObjectList,
    done: &[&DoneMarker],
    failed: &[&FailureRecord],
    not_run: usize,
    designers: &[String],
    recog: Option<&RecognizabilityReport>,
    constr: Option<&ConstructabilityReport>,
    files: &[String],
) -> String {
    let mut s = String::new();
    batch_section(
        &mut s,
        dir,
        list,
        done,
        failed.len(),
        not_run,
        designers,
        files,
    );
    let _ = writeln!(s, "## Table I: recognizability\n");
    match recog {
        None => {
            let _ = writeln!(
                s,
                "Not run yet: `bloxnet eval recognizability {} --n 5,10,15,20`.\n",
                dir.display()
            );
        }
        Some(r) => table_i_section(&mut s, r, files),
    }
    match constr {
        None => {
            let _ = writeln!(s, "## Tables II and III: constructability\n");
            let _ = writeln!(
                s,
                "Not run yet: `bloxnet eval constructability {} --trials 10`.\n",
                dir.display()
            );
        }
        Some(c) => constructability_section(&mut s, c, files),
    }
    failed_section(&mut s, failed);
    files_section(&mut s, files);
    s
}

/// The title and the batch's state: objects and categories, designs finished,
/// failed and not run, the designers, and the contact sheet when there is one.
#[allow(clippy::too_many_arguments)]
fn batch_section(
    s: &mut String,
    dir: &Path,
    list: &ObjectList,
    done: &[&DoneMarker],
    failed: usize,
    not_run: usize,
    designers: &[String],
    files: &[String],
) {
    let _ = writeln!(s, "# bloxnet evaluation: `{}`\n", dir.display());
    let cats: Vec<String> = list
        .categories()
        .iter()
        .map(|(c, n)| format!("{c} {n}"))
        .collect();
    let _ = writeln!(
        s,
        "{} objects in {} categories ({}).\n",
        list.len(),
        cats.len(),
        cats.join(", ")
    );
    let _ = writeln!(
        s,
        "**Designs finished: {} ({} stable at every step)**; failed: {}; not run yet: {}. Designer: {}.\n",
        done.len(),
        done.iter().filter(|m| m.stable).count(),
        failed,
        not_run,
        if designers.is_empty() {
            "-".to_owned()
        } else {
            designers.join("; ")
        }
    );
    if files.iter().any(|f| f == "contact_sheet.png") {
        let _ = writeln!(s, "![contact sheet](contact_sheet.png)\n");
    }
}

/// Table I (the judge's Top-1 accuracy and rankings against N, with chance), the
/// failed judge calls, the call counts, Top-1 by category when there is more than
/// one, and the plot.
fn table_i_section(s: &mut String, r: &RecognizabilityReport, files: &[String]) {
    let _ = writeln!(
        s,
        "Judge `{}` at `{}`, temperature 0, seed {}, {} repair(s) of an unreadable answer; {} designs, each shown with N labels (the true one and N-1 distractors from the list, shuffled). Average ranking is the mean rank of the true label (1 = best); relative ranking = average ranking / N. Chance: Top-1 100/N %, average ranking (N+1)/2.\n",
        r.model, r.endpoint, r.seed, r.repairs, r.designs
    );
    let _ = writeln!(
        s,
        "| N | designs | Top-1 accuracy | average ranking | relative ranking | chance Top-1 | chance ranking | unparseable (rank N) |"
    );
    let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|");
    for m in &r.metrics {
        let _ = writeln!(
            s,
            "| {} | {} | **{}** | {:.2} | {:.3} | {} | {:.1} | {} |",
            m.n,
            m.designs,
            pct(m.top1_pct),
            m.average_rank,
            m.relative_rank,
            pct(m.chance_top1_pct),
            m.chance_average_rank,
            m.unparseable
        );
    }
    if r.errors > 0 {
        let _ = writeln!(
            s,
            "\n**{} judge calls failed** and are not counted (see `{}`; run the command again to retry them).",
            r.errors,
            recognizability::RESULTS
        );
    }
    let _ = writeln!(
        s,
        "\n{} calls, {} from the cache, {} HTTP requests.\n",
        r.calls,
        r.cache_hits,
        r.http_requests.map_or("-".into(), |x| x.to_string())
    );
    if r.by_category.len() > 1 {
        let _ = writeln!(s, "### Top-1 accuracy by category\n");
        let heads: Vec<String> = r.ns.iter().map(|n| format!("N={n}")).collect();
        let _ = writeln!(s, "| category | designs | {} |", heads.join(" | "));
        let _ = writeln!(s, "|---|---:|{}", "---:|".repeat(r.ns.len()));
        for c in &r.by_category {
            let cells: Vec<String> = c.metrics.iter().map(|m| pct(m.top1_pct)).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} |",
                c.category,
                c.designs,
                cells.join(" | ")
            );
        }
        let _ = writeln!(s);
    }
    if files.iter().any(|f| f == "plots/top1_vs_n.png") {
        let _ = writeln!(s, "![Top-1 against N](plots/top1_vs_n.png)\n");
    }
}

/// Tables II and III and what explains them: why trials failed, the designs not
/// (fully) evaluated, and the completion plot.
fn constructability_section(s: &mut String, c: &ConstructabilityReport, files: &[String]) {
    if c.table_ii {
        table_ii_section(s, c);
    }
    if c.table_iii {
        table_iii_section(s, c);
    }
    failure_reasons_section(s, c);
    let errs: Vec<String> = c
        .designs
        .iter()
        .filter_map(|d| d.error.as_ref().map(|e| format!("- {}: {e}", d.name)))
        .collect();
    if !errs.is_empty() {
        let _ = writeln!(s, "Designs not (fully) evaluated:\n\n{}\n", errs.join("\n"));
    }
    if files.iter().any(|f| f == "plots/completion.png") {
        let _ = writeln!(s, "![completion](plots/completion.png)\n");
    }
}

/// Table II: the twin's tilt-plate assembly, one row a design and the mean.
fn table_ii_section(s: &mut String, c: &ConstructabilityReport) {
    let _ = writeln!(
        s,
        "## Table II: robot assembly in the digital twin\n\nTilt-plate reset, designs after perturbation redesign; {} trials per design, seed {} (`bloxnet assemble DESIGN --sim --trials {} --seed {}`). Means over designs.\n",
        c.trials, c.seed, c.trials, c.seed
    );
    let _ = writeln!(
        s,
        "| design | blocks | blocks adjusted during reset | correct blocks placed | assemblies completed |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    for d in &c.designs {
        if let Some(r) = &d.table_ii {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                d.name,
                d.blocks,
                pct(r.reset_adjusted_pct),
                pct(r.placed_correct_pct),
                pct(r.completion_pct)
            );
        }
    }
    if let Some(m) = &c.mean_table_ii {
        let _ = writeln!(
            s,
            "| **mean ({} designs)** | | {} | {} | **{}** |",
            m.designs,
            pct(m.reset_adjusted_pct),
            pct(m.placed_correct_pct),
            pct(m.completion_pct)
        );
    }
    let _ = writeln!(s);
}

/// Table III: each design without / with perturbation redesign, and the means.
fn table_iii_section(s: &mut String, c: &ConstructabilityReport) {
    let _ = writeln!(
        s,
        "## Table III: with and without perturbation redesign\n\nBlocks singulated in their final stable pose; {} trials per design, seed {} (`... --singulated [--no-redesign]`). Each cell: without / with redesign.\n",
        c.trials, c.seed
    );
    let _ = writeln!(
        s,
        "| design | blocks | blocks moved by redesign | placed correct | end state | full completion |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    let pair = |a: Option<&ConditionResult>,
                b: Option<&ConditionResult>,
                f: fn(&ConditionResult) -> f64| {
        format!(
            "{} / {}",
            a.map_or("-".into(), |r| pct(f(r))),
            b.map_or("-".into(), |r| pct(f(r)))
        )
    };
    for d in &c.designs {
        let (a, b) = (
            d.table_iii_as_designed.as_ref(),
            d.table_iii_redesigned.as_ref(),
        );
        if a.is_none() && b.is_none() {
            continue;
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            d.name,
            d.blocks,
            d.redesign
                .as_ref()
                .map_or("-".into(), |r| r.blocks_moved.to_string()),
            pair(a, b, |r| r.placed_correct_pct),
            pair(a, b, |r| r.end_state_pct),
            pair(a, b, |r| r.completion_pct)
        );
    }
    let (a, b) = (
        c.mean_table_iii_as_designed.as_ref(),
        c.mean_table_iii_redesigned.as_ref(),
    );
    let mp = |f: fn(&crate::constructability::Means) -> f64| {
        format!(
            "{} / {}",
            a.map_or("-".into(), |m| pct(f(m))),
            b.map_or("-".into(), |m| pct(f(m)))
        )
    };
    let _ = writeln!(
        s,
        "| **mean ({} designs)** | | | {} | {} | **{}** |\n",
        a.or(b).map_or(0, |m| m.designs),
        mp(|m| m.placed_correct_pct),
        mp(|m| m.end_state_pct),
        mp(|m| m.completion_pct)
    );
}

/// Why trials failed, by condition (a table only when some condition has means).
fn failure_reasons_section(s: &mut String, c: &ConstructabilityReport) {
    let reasons: Vec<String> = [
        ("Table II", c.mean_table_ii.as_ref()),
        (
            "Table III as designed",
            c.mean_table_iii_as_designed.as_ref(),
        ),
        ("Table III redesigned", c.mean_table_iii_redesigned.as_ref()),
    ]
    .into_iter()
    .filter_map(|(name, m)| {
        let m = m?;
        let why: Vec<String> = m
            .failure_reasons
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        Some(format!(
            "| {name} | {} | {} |",
            if why.is_empty() {
                "-".into()
            } else {
                why.join(", ")
            },
            m.trials_with_structure_contact
        ))
    })
    .collect();
    if !reasons.is_empty() {
        let _ = writeln!(
            s,
            "Why trials failed (the twin's robot collides: a part that pushes the structure is `tool_hit_structure`):\n\n| condition | failed trials by reason | trials in which the robot touched the structure |\n|---|---|---:|\n{}\n",
            reasons.join("\n")
        );
    }
}

/// The objects that got no design, each with its error on one line.
fn failed_section(s: &mut String, failed: &[&FailureRecord]) {
    if !failed.is_empty() {
        let _ = writeln!(s, "## Objects without a design\n");
        for f in failed {
            let _ = writeln!(
                s,
                "- {}: {}",
                f.name,
                f.error.split_whitespace().collect::<Vec<_>>().join(" ")
            );
        }
        let _ = writeln!(s);
    }
}

/// The files of the report and where the details are.
fn files_section(s: &mut String, files: &[String]) {
    let _ = writeln!(s, "## Files\n");
    for f in files {
        let _ = writeln!(s, "- `{f}`");
    }
    let _ = writeln!(
        s,
        "- `eval/*.json`: every query and every trial condition in full"
    );
    let _ = writeln!(s, "- `objects/<slug>/`: each object's run folder");
}

const BLUE: [u8; 3] = [40, 90, 200];
const RED: [u8; 3] = [200, 60, 50];
const GREEN: [u8; 3] = [40, 150, 70];
const ORANGE: [u8; 3] = [230, 140, 30];

/// Every design's iso render with its label, in list order; failed objects as grey
/// tiles. With recognizability results, the true label's rank at each N.
fn contact_sheet(
    dir: &Path,
    list: &ObjectList,
    st: &[State],
    recog: Option<&RecognizabilityReport>,
) -> Result<(), EvalError> {
    const TILE: u32 = 160;
    const CAPTION: u32 = 44;
    const PAD: u32 = 8;
    let shown: Vec<usize> = (0..st.len())
        .filter(|&i| !matches!(st[i], State::NotRun))
        .collect();
    let cols = (shown.len() as u32).clamp(1, 10);
    let rows = (shown.len() as u32).div_ceil(cols);
    let top = 36;
    let w = cols * (TILE + PAD) + PAD;
    let h = top + rows * (TILE + CAPTION + PAD) + PAD;
    let mut sheet = blank(w, h);
    let finished = st.iter().filter(|s| matches!(s, State::Done(_))).count();
    Canvas::of_image(&mut sheet).text(
        PAD as i64,
        10,
        &fit_text(
            &format!(
                "{} designs of {} objects ({})",
                finished,
                list.len(),
                dir.file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default()
            ),
            2,
            w - 2 * PAD,
        ),
        2,
        INK,
    );
    for (k, &i) in shown.iter().enumerate() {
        let (cx, cy) = (k as u32 % cols, k as u32 / cols);
        let x = PAD + cx * (TILE + PAD);
        let y = top + cy * (TILE + CAPTION + PAD);
        let o = &list.objects()[i];
        let mut second = String::new();
        // Tiles are pasted into the image; everything else is drawn on it.
        if let State::Done(m) = &st[i] {
            let p: PathBuf = object_dir(dir, &o.slug()).join(&m.iso);
            if let Ok(img) = image::open(&p) {
                let t = img
                    .resize(TILE, TILE, image::imageops::FilterType::Triangle)
                    .to_rgb8();
                let (ox, oy) = ((TILE - t.width()) / 2, (TILE - t.height()) / 2);
                image::imageops::overlay(&mut sheet, &t, (x + ox) as i64, (y + oy) as i64);
            } else {
                Canvas::of_image(&mut sheet).fill_rect(
                    x as i64,
                    y as i64,
                    TILE as i64,
                    TILE as i64,
                    LIGHT,
                );
            }
        }
        let mut c = Canvas::of_image(&mut sheet);
        match &st[i] {
            State::Done(m) => {
                c.stroke_rect(x as i64, y as i64, TILE as i64, TILE as i64, 1, LIGHT);
                second = format!(
                    "{} blocks{}",
                    m.blocks,
                    if m.stable { "" } else { ", UNSTABLE" }
                );
            }
            State::Failed(_) => {
                c.fill_rect(x as i64, y as i64, TILE as i64, TILE as i64, LIGHT);
                c.text_centered(
                    (x + TILE / 2) as i64,
                    (y + TILE / 2 - 7) as i64,
                    "NO DESIGN",
                    2,
                    RED,
                );
                second = "failed".into();
            }
            State::NotRun => {}
        }
        let scale = if text_width(&o.name, 2) <= TILE { 2 } else { 1 };
        c.text(
            x as i64,
            (y + TILE + 5) as i64,
            &fit_text(&o.name, scale, TILE),
            scale,
            INK,
        );
        if let Some(r) = recog {
            let ranks: Vec<String> = r
                .queries
                .iter()
                .filter(|q| q.query.slug == o.slug())
                .map(|q| match q.rank {
                    Some(x) if x.fract() == 0.0 => format!("{x:.0}"),
                    Some(x) => format!("{x:.1}"),
                    None => "-".into(),
                })
                .collect();
            if !ranks.is_empty() {
                second = format!("{second}; rank {}", ranks.join(","));
            }
        }
        c.text(
            x as i64,
            (y + TILE + 23) as i64,
            &fit_text(&second, 1, TILE),
            1,
            GREY,
        );
    }
    save_png(&sheet, &dir.join("contact_sheet.png"))
}

fn save_png(img: &RgbImage, path: &Path) -> Result<(), EvalError> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| EvalError::Io(format!("cannot encode {}: {e}", path.display())))?;
    write_atomic(path, &bytes)
}

/// Top-1 accuracy against N, with chance (100/N), on a 0-100 % axis.
fn top1_plot(r: &RecognizabilityReport) -> Result<RgbImage, String> {
    let (w, h) = (720u32, 460u32);
    let ns: Vec<f64> =
        r.ns.iter()
            .map(|&n| n as f64)
            .filter(|&n| n > 0.0)
            .collect();
    let judge: Vec<(f64, f64)> = r
        .metrics
        .iter()
        .map(|m| (m.n as f64, m.top1_pct))
        .filter(|p| p.0 > 0.0 && p.1.is_finite())
        .collect();
    let chance: Vec<(f64, f64)> = ns.iter().map(|&n| (n, 100.0 / n)).collect();
    let (lo, hi) = ns
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &n| {
            (a.min(n), b.max(n))
        });
    // Some room either side, so the end points are not on the axes.
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.06).max(0.5);
    let entries = [
        LegendEntry {
            name: format!("judge {}", r.model),
            color: BLUE,
            key: Key::Line,
        },
        LegendEntry {
            name: "chance (100/N)".into(),
            color: GREY,
            key: Key::Dashed,
        },
    ];
    let mut img = blank(w, h);
    {
        let root = PictureBackend::new(&mut img).into_drawing_area();
        let (head, body) = root.split_vertically(head_height(entries.len()));
        draw_head(&head, "Top-1 accuracy against N", 90, &entries)?;
        let mut chart = ChartBuilder::on(&body)
            .margin_right(30)
            .margin_bottom(10)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(
                TickedAxis {
                    lo: lo - pad,
                    hi: hi + pad,
                    ticks: ns.clone(),
                },
                0f64..100f64,
            )
            .map_err(err)?;
        percent_mesh(&mut chart, "N (labels shown)", "Top-1 accuracy", &|x| {
            format!("{x:.0}")
        })?;
        chart
            .draw_series(DashedLineSeries::new(
                chance.iter().copied(),
                6,
                5,
                rgb(GREY).stroke_width(2),
            ))
            .map_err(err)?;
        chart
            .draw_series(
                chance
                    .iter()
                    .map(|&p| Circle::new(p, 3, rgb(GREY).filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(
                LineSeries::new(judge.iter().copied(), rgb(BLUE).filled().stroke_width(3))
                    .point_size(5),
            )
            .map_err(err)?;
        // Each point's value beside it.
        let label = ("sans-serif", TEXT).into_font().color(&rgb(BLUE));
        chart
            .draw_series(judge.iter().map(|&(n, v)| {
                EmptyElement::at((n, v)) + Text::new(format!("{v:.0}%"), (8, -16), label.clone())
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(img)
}

/// The axes of a 0-100 % plot and the grid: y ticks every 20 %, light grid lines,
/// both axes described.
fn percent_mesh(
    chart: &mut ChartContext<'_, PictureBackend<'_>, Cartesian2d<TickedAxis, RangedCoordf64>>,
    x_desc: &str,
    y_desc: &str,
    x_label: &dyn Fn(&f64) -> String,
) -> Result<(), String> {
    let tick = ("sans-serif", TEXT).into_font().color(&rgb(INK));
    chart
        .configure_mesh()
        .disable_x_mesh()
        .y_labels(6)
        .y_label_formatter(&|y| format!("{y:.0}%"))
        .x_label_formatter(x_label)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(tick.clone())
        .axis_desc_style(tick)
        .bold_line_style(rgb(LIGHT))
        .light_line_style(WHITE)
        .axis_style(rgb(INK).stroke_width(2))
        .draw()
        .map_err(err)
}

/// Designs plotted one by one up to this many; beyond, the distribution.
const PER_DESIGN_BARS: usize = 40;

/// % assemblies completed: singulated as designed, singulated after redesign
/// (Table III), and the reset after redesign (Table II). Per design with the means
/// for a few designs; for many, the share of designs in each 10 % band of
/// completion (a 200-object batch would otherwise be a plot 11,000 px wide).
fn completion_plot(r: &ConstructabilityReport) -> Result<RgbImage, String> {
    type Pick = fn(&crate::constructability::DesignRow) -> Option<&ConditionResult>;
    let all: [(&str, [u8; 3], Pick); 3] = [
        ("singulated, as designed", RED, |d| {
            d.table_iii_as_designed.as_ref()
        }),
        ("singulated, redesigned", GREEN, |d| {
            d.table_iii_redesigned.as_ref()
        }),
        ("reset, redesigned (Table II)", ORANGE, |d| {
            d.table_ii.as_ref()
        }),
    ];
    let series: Vec<&(&str, [u8; 3], Pick)> = all
        .iter()
        .filter(|(_, _, f)| r.designs.iter().any(|d| f(d).is_some()))
        .collect();
    let completion = |f: Pick| -> Vec<f64> {
        r.designs
            .iter()
            .filter_map(|d| f(d).map(|x| x.completion_pct))
            .collect()
    };
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let legend: Vec<(String, [u8; 3])> = series
        .iter()
        .map(|(name, color, f)| {
            let m = mean(&completion(*f)).unwrap_or(0.0);
            (format!("{name}: mean {m:.0}%"), *color)
        })
        .collect();
    let mut groups: Vec<(String, Vec<Option<f64>>, bool)> = Vec::new();
    let (title, x_desc, y_desc) = if r.designs.len() <= PER_DESIGN_BARS {
        for d in &r.designs {
            let v = series
                .iter()
                .map(|(_, _, f)| f(d).map(|x| x.completion_pct))
                .collect();
            groups.push((d.name.clone(), v, false));
        }
        let means = series
            .iter()
            .map(|(_, _, f)| mean(&completion(*f)))
            .collect();
        groups.push(("mean".into(), means, true));
        ("Assemblies completed", "design", "% of trials completed")
    } else {
        // Bands 0-9 %, ..., 90-99 %, and 100 % on its own.
        let band = |p: f64| ((p / 10.0).floor() as usize).min(10);
        for b in 0..=10 {
            let v = series
                .iter()
                .map(|(_, _, f)| {
                    let c = completion(*f);
                    let k = c.iter().filter(|&&p| band(p) == b).count();
                    (!c.is_empty()).then(|| 100.0 * k as f64 / c.len() as f64)
                })
                .collect();
            let label = if b == 10 {
                "100%".to_owned()
            } else {
                format!("{}-{}%", b * 10, b * 10 + 9)
            };
            groups.push((label, v, b == 10));
        }
        (
            "Designs by % of trials completed",
            "% of trials completed",
            "% of designs",
        )
    };
    grouped_bars(title, x_desc, y_desc, &legend, &groups)
}

/// Grouped bars on a 0-100 % axis; `groups`: label, one value per series, whether
/// the label is highlighted. Group labels are turned to run up from the x axis.
fn grouped_bars(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    legend: &[(String, [u8; 3])],
    groups: &[(String, Vec<Option<f64>>, bool)],
) -> Result<RgbImage, String> {
    const BAR: f64 = 14.0;
    const LABELS: u32 = 130;
    let group_w = BAR * legend.len().max(1) as f64 + 14.0;
    let w = (80.0 + group_w * groups.len() as f64 + 30.0).max(720.0) as u32;
    let h = 480u32;
    let entries: Vec<LegendEntry> = legend
        .iter()
        .map(|(name, color)| LegendEntry {
            name: name.clone(),
            color: *color,
            key: Key::Bar,
        })
        .collect();
    let mut img = blank(w, h);
    let mut labels: Vec<(i32, i32, String, bool)> = Vec::new();
    {
        let root = PictureBackend::new(&mut img).into_drawing_area();
        let (head, body) = root.split_vertically(head_height(entries.len()));
        draw_head(&head, title, 90, &entries)?;
        let n = groups.len().max(1) as f64;
        let centres: Vec<f64> = (0..groups.len()).map(|g| g as f64).collect();
        let mut chart = ChartBuilder::on(&body)
            .margin_right(20)
            .x_label_area_size(LABELS)
            .y_label_area_size(80)
            .build_cartesian_2d(
                TickedAxis {
                    lo: -0.5,
                    hi: n - 0.5,
                    ticks: centres,
                },
                0f64..100f64,
            )
            .map_err(err)?;
        // The group labels are drawn turned below; plotters only places the ticks.
        percent_mesh(&mut chart, x_desc, y_desc, &|_| String::new())?;
        let mut bars = Vec::new();
        for (g, (label, values, highlight)) in groups.iter().enumerate() {
            for (k, (v, (_, color))) in values.iter().zip(legend).enumerate() {
                if let Some(v) = v.filter(|v| v.is_finite()) {
                    let x0 = g as f64 - 0.5 + (7.0 + k as f64 * BAR) / group_w;
                    let x1 = x0 + (BAR - 2.0) / group_w;
                    bars.push(Rectangle::new(
                        [(x0, 0.0), (x1, v.clamp(0.0, 100.0))],
                        rgb(*color).filled(),
                    ));
                }
            }
            let (x, y) = chart.backend_coord(&(g as f64, 0.0));
            labels.push((x, y, label.clone(), *highlight));
        }
        chart.draw_series(bars).map_err(err)?;
        root.present().map_err(err)?;
    }
    let mut c = Canvas::of_image(&mut img);
    // Below the tick (5 px), up to the axis description's row.
    let room = LABELS - 30;
    for (x, y, label, highlight) in labels {
        let label = fit_text(&label, 1, room);
        c.text_up(
            x as i64 - 3,
            y as i64 + 10 + text_width(&label, 1) as i64,
            &label,
            1,
            if highlight { BLUE } else { INK },
        );
    }
    Ok(img)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constructability::DesignRow;

    fn condition(completion_pct: f64) -> ConditionResult {
        ConditionResult {
            redesigned: true,
            singulated: true,
            trials: 10,
            seed: 0,
            reset_adjusted_pct: 0.0,
            placed_correct_pct: 100.0,
            end_state_pct: 100.0,
            completion_pct,
            completed: (completion_pct / 10.0) as u32,
            failures: vec![],
            failure_reasons: Default::default(),
            trials_with_structure_contact: 0,
            seconds: 0.0,
        }
    }

    fn report(designs: usize) -> ConstructabilityReport {
        ConstructabilityReport {
            format: "t".into(),
            trials: 10,
            seed: 0,
            table_ii: false,
            table_iii: true,
            twin: Value::Null,
            designs: (0..designs)
                .map(|i| DesignRow {
                    name: format!("thing {i}"),
                    slug: format!("thing-{i}"),
                    category: "other".into(),
                    blocks: 3,
                    redesign: None,
                    table_ii: None,
                    table_iii_as_designed: Some(condition(10.0 * (i % 11) as f64)),
                    table_iii_redesigned: Some(condition(100.0)),
                    error: None,
                })
                .collect(),
            mean_table_ii: None,
            mean_table_iii_as_designed: None,
            mean_table_iii_redesigned: None,
            errors: 0,
            wall_seconds: 0.0,
            throughput: None,
        }
    }

    #[test]
    fn completion_plots_stay_readable_for_any_number_of_designs() {
        // A few designs: one group each, and the mean.
        let few = completion_plot(&report(6)).unwrap();
        assert!(few.width() <= 800, "{}", few.width());
        // Many: eleven bands whatever the count (a bar per design would be 11,000 px).
        for n in [41, 200, 1000] {
            let c = completion_plot(&report(n)).unwrap();
            assert_eq!(
                c.width(),
                completion_plot(&report(41)).unwrap().width(),
                "{n} designs"
            );
            assert!(c.width() <= 800);
        }
    }

    fn recognizability(ns: &[usize], top1: &[f64]) -> RecognizabilityReport {
        RecognizabilityReport {
            format: "t".into(),
            ns: ns.to_vec(),
            seed: 0,
            model: "judge-model".into(),
            endpoint: String::new(),
            cache_dir: None,
            temperature: 0.0,
            repairs: 0,
            designs: 10,
            not_designed: vec![],
            metrics: ns
                .iter()
                .zip(top1)
                .map(|(&n, &t)| crate::metrics::NMetrics {
                    n,
                    designs: 10,
                    top1: (t / 10.0) as usize,
                    top1_pct: t,
                    average_rank: 1.0,
                    relative_rank: 0.0,
                    unparseable: 0,
                    chance_top1_pct: 100.0 / n as f64,
                    chance_average_rank: 1.0,
                })
                .collect(),
            by_category: vec![],
            errors: 0,
            calls: 0,
            cache_hits: 0,
            http_requests: None,
            wall_seconds: 0.0,
            queries: vec![],
        }
    }

    /// Pixels in the box that are not white.
    fn ink(img: &RgbImage, x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> usize {
        y.flat_map(|y| x.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0 != [255; 3])
            .count()
    }

    /// Keeps a plot for a look when BLOX_PLOT_DIR is set.
    fn keep(img: &RgbImage, name: &str) {
        if let Some(d) = std::env::var_os("BLOX_PLOT_DIR") {
            save_png(img, &Path::new(&d).join(name)).unwrap();
        }
    }

    #[test]
    fn the_top1_plot_has_described_axes_ticks_and_a_legend() {
        let img = top1_plot(&recognizability(&[2, 5, 10, 20], &[90.0, 70.0, 55.0, 40.0])).unwrap();
        keep(&img, "top1_vs_n.png");
        assert_eq!(img.dimensions(), (720, 460));
        let (w, h) = img.dimensions();
        // Title and legend at the top, the x axis's description at the bottom, the
        // y axis's (turned) at the left edge, tick labels beside the y axis.
        assert!(ink(&img, 200..520, 8..26) > 100, "title");
        assert!(ink(&img, 90..400, 34..62) > 100, "legend");
        assert!(ink(&img, 250..470, h - 16..h) > 30, "x description");
        assert!(ink(&img, 0..16, 150..350) > 30, "y description");
        assert!(ink(&img, 30..78, 80..h - 60) > 60, "y tick labels");
        // The judge's blue line is drawn.
        let blue = img.pixels().filter(|p| p.0 == BLUE).count();
        assert!(blue > 200, "{blue}");
        // No N, no data: still a picture with its axes, not a panic.
        let empty = top1_plot(&recognizability(&[], &[])).unwrap();
        assert_eq!(empty.dimensions(), (w, h));
    }

    #[test]
    fn the_completion_plot_has_described_axes_group_labels_and_a_legend() {
        let img = completion_plot(&report(6)).unwrap();
        keep(&img, "completion.png");
        let (w, h) = img.dimensions();
        assert_eq!((w, h), (720, 480));
        assert!(ink(&img, 90..500, 34..62) > 100, "legend");
        assert!(ink(&img, 200..520, h - 16..h) > 30, "x description");
        assert!(ink(&img, 0..16, 120..300) > 30, "y description");
        // Turned group labels under the axis.
        assert!(ink(&img, 80..400, h - 120..h - 30) > 100, "group labels");
        let many = completion_plot(&report(200)).unwrap();
        keep(&many, "completion_bands.png");
        let green = many.pixels().filter(|p| p.0 == GREEN).count();
        assert!(green > 100, "{green}");
    }

    #[test]
    fn table_iii_pairs_without_and_with_redesign_and_skips_unevaluated_designs() {
        let mut c = report(3);
        c.designs[1].table_iii_as_designed = None;
        c.designs[2].table_iii_as_designed = None;
        c.designs[2].table_iii_redesigned = None;
        c.mean_table_iii_redesigned = Some(crate::constructability::Means {
            designs: 2,
            completion_pct: 100.0,
            ..Default::default()
        });
        let mut s = String::new();
        table_iii_section(&mut s, &c);
        assert!(s.starts_with("## Table III"), "{s}");
        assert!(s.contains("| thing 0 | 3 | - | 100.0% / 100.0% |"), "{s}");
        assert!(s.contains("| thing 1 | 3 | - | - / 100.0% |"), "{s}");
        assert!(
            !s.contains("thing 2"),
            "a design with neither condition: {s}"
        );
        assert!(
            s.contains("| **mean (2 designs)** | | | - / 0.0% | - / 0.0% | **- / 100.0%** |"),
            "{s}"
        );
    }

    #[test]
    fn failure_reasons_appear_only_for_conditions_with_means() {
        let mut c = report(2);
        let mut s = String::new();
        failure_reasons_section(&mut s, &c);
        assert_eq!(s, "", "no means, no table");
        let mut m = crate::constructability::Means {
            designs: 2,
            trials_with_structure_contact: 4,
            ..Default::default()
        };
        m.failure_reasons.insert("tool_hit_structure".into(), 3);
        m.failure_reasons.insert("dropped".into(), 1);
        c.mean_table_iii_redesigned = Some(m);
        c.mean_table_ii = Some(Default::default());
        failure_reasons_section(&mut s, &c);
        assert!(s.contains("| Table II | - | 0 |"), "{s}");
        assert!(
            s.contains("| Table III redesigned | dropped 1, tool_hit_structure 3 | 4 |"),
            "{s}"
        );
        assert!(!s.contains("as designed"), "{s}");
    }

    #[test]
    fn objects_without_a_design_get_their_error_on_one_line() {
        let mut s = String::new();
        failed_section(&mut s, &[]);
        assert_eq!(s, "", "nothing failed, no section");
        let f = FailureRecord {
            name: "a thing".into(),
            slug: "a-thing".into(),
            category: "c".into(),
            designer: "d".into(),
            error: "it  broke\n   badly".into(),
            reasons: vec![],
            seconds: 1.0,
        };
        failed_section(&mut s, &[&f]);
        assert_eq!(
            s,
            "## Objects without a design\n\n- a thing: it broke badly\n\n"
        );
    }
}
