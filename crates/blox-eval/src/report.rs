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
use crate::draw::{Canvas, fit_text, text_width};
use crate::objects::ObjectList;
use crate::recognizability::{self, RecognizabilityReport};
use crate::{EvalError, read_json, write_atomic};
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
        top1_plot(r)
            .save_png(&dir.join("plots/top1_vs_n.png"))
            .map_err(EvalError::Io)?;
        files.push("plots/top1_vs_n.png".into());
    }
    if let Some(c) = &constr {
        completion_plot(c)
            .save_png(&dir.join("plots/completion.png"))
            .map_err(EvalError::Io)?;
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
        failed.len(),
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

    let _ = writeln!(s, "## Table I: recognizability\n");
    match recog {
        None => {
            let _ = writeln!(
                s,
                "Not run yet: `bloxnet eval recognizability {} --n 5,10,15,20`.\n",
                dir.display()
            );
        }
        Some(r) => {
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
        Some(c) => {
            if c.table_ii {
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
            if c.table_iii {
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
    }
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
    let _ = writeln!(s, "## Files\n");
    for f in files {
        let _ = writeln!(s, "- `{f}`");
    }
    let _ = writeln!(
        s,
        "- `eval/*.json`: every query and every trial condition in full"
    );
    let _ = writeln!(s, "- `objects/<slug>/`: each object's run folder");
    s
}

const INK: [u8; 3] = [30, 30, 30];
const GREY: [u8; 3] = [140, 140, 140];
const LIGHT: [u8; 3] = [225, 225, 225];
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
    let mut c = Canvas::new(w, h, [255; 3]);
    let finished = st.iter().filter(|s| matches!(s, State::Done(_))).count();
    c.text(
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
        match &st[i] {
            State::Done(m) => {
                let p: PathBuf = object_dir(dir, &o.slug()).join(&m.iso);
                match image::open(&p) {
                    Ok(img) => {
                        let t = img
                            .resize(TILE, TILE, image::imageops::FilterType::Triangle)
                            .to_rgb8();
                        let (ox, oy) = ((TILE - t.width()) / 2, (TILE - t.height()) / 2);
                        image::imageops::overlay(&mut c.img, &t, (x + ox) as i64, (y + oy) as i64);
                    }
                    Err(_) => c.fill_rect(x as i64, y as i64, TILE as i64, TILE as i64, LIGHT),
                }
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
    c.save_png(&dir.join("contact_sheet.png"))
        .map_err(EvalError::Io)
}

/// Axes of a 0-100 % plot: grid, tick labels, titles. Returns the mapping of a
/// percentage to y.
fn percent_axes(
    c: &mut Canvas,
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    title: &str,
    y_label: &str,
) -> impl Fn(f64) -> f64 + use<> {
    let y_of = move |p: f64| bottom - (bottom - top) * p / 100.0;
    for k in 0..=5 {
        let p = 20.0 * k as f64;
        let y = y_of(p);
        c.line((left, y), (right, y), 1, LIGHT);
        let t = format!("{p:.0}%");
        c.text(
            left as i64 - 8 - text_width(&t, 1) as i64,
            y as i64 - 3,
            &t,
            1,
            INK,
        );
    }
    c.line((left, top), (left, bottom), 2, INK);
    c.line((left, bottom), (right, bottom), 2, INK);
    c.text_centered(c.width() as i64 / 2, 12, title, 2, INK);
    c.text_up(
        14,
        ((top + bottom) / 2.0) as i64 + text_width(y_label, 1) as i64 / 2,
        y_label,
        1,
        INK,
    );
    y_of
}

/// Top-1 accuracy against N, with chance.
fn top1_plot(r: &RecognizabilityReport) -> Canvas {
    let (w, h) = (720u32, 460u32);
    let mut c = Canvas::new(w, h, [255; 3]);
    let (left, right, top, bottom) = (80.0, w as f64 - 30.0, 50.0, h as f64 - 60.0);
    let y_of = percent_axes(
        &mut c,
        left,
        right,
        top,
        bottom,
        "TOP-1 ACCURACY AGAINST N",
        "TOP-1 ACCURACY",
    );
    let ns: Vec<f64> = r.ns.iter().map(|&n| n as f64).collect();
    let (lo, hi) = (ns[0], ns[ns.len() - 1]);
    let x_of = |n: f64| {
        if hi > lo {
            left + 40.0 + (right - left - 80.0) * (n - lo) / (hi - lo)
        } else {
            (left + right) / 2.0
        }
    };
    for &n in &ns {
        let x = x_of(n);
        c.line((x, bottom), (x, bottom + 5.0), 2, INK);
        c.text_centered(x as i64, bottom as i64 + 10, &format!("{n:.0}"), 2, INK);
    }
    c.text_centered(
        ((left + right) / 2.0) as i64,
        bottom as i64 + 34,
        "N (LABELS SHOWN)",
        1,
        INK,
    );
    let chance: Vec<(f64, f64)> = ns.iter().map(|&n| (x_of(n), y_of(100.0 / n))).collect();
    let judge: Vec<(f64, f64)> = r
        .metrics
        .iter()
        .map(|m| (x_of(m.n as f64), y_of(m.top1_pct)))
        .collect();
    for win in chance.windows(2) {
        c.dashed(win[0], win[1], 2, GREY, Some(6.0));
    }
    for p in &chance {
        c.disc(p.0, p.1, 3.0, GREY);
    }
    for win in judge.windows(2) {
        c.line(win[0], win[1], 3, BLUE);
    }
    for (p, m) in judge.iter().zip(&r.metrics) {
        c.disc(p.0, p.1, 5.0, BLUE);
        let t = format!("{:.0}%", m.top1_pct);
        c.text(p.0 as i64 + 8, p.1 as i64 - 16, &t, 1, BLUE);
    }
    // Legend, top right.
    let lx = right as i64 - 210;
    c.fill_rect(lx, top as i64 + 6, 18, 4, BLUE);
    c.text(
        lx + 26,
        top as i64 + 5,
        &fit_text(&format!("JUDGE {}", r.model), 1, 180),
        1,
        INK,
    );
    c.dashed(
        (lx as f64, top + 22.0),
        (lx as f64 + 18.0, top + 22.0),
        2,
        GREY,
        Some(4.0),
    );
    c.text(lx + 26, top as i64 + 19, "CHANCE (100/N)", 1, INK);
    c
}

/// Designs plotted one by one up to this many; beyond, the distribution.
const PER_DESIGN_BARS: usize = 40;

/// % assemblies completed: singulated as designed, singulated after redesign
/// (Table III), and the reset after redesign (Table II). Per design with the means
/// for a few designs; for many, the share of designs in each 10 % band of
/// completion (a 200-object batch would otherwise be a plot 11,000 px wide).
fn completion_plot(r: &ConstructabilityReport) -> Canvas {
    type Pick = fn(&crate::constructability::DesignRow) -> Option<&ConditionResult>;
    let all: [(&str, [u8; 3], Pick); 3] = [
        ("SINGULATED, AS DESIGNED", RED, |d| {
            d.table_iii_as_designed.as_ref()
        }),
        ("SINGULATED, REDESIGNED", GREEN, |d| {
            d.table_iii_redesigned.as_ref()
        }),
        ("RESET, REDESIGNED (TABLE II)", ORANGE, |d| {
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
            (format!("{name}: MEAN {m:.0}%"), *color)
        })
        .collect();
    let mut groups: Vec<(String, Vec<Option<f64>>, bool)> = Vec::new();
    let (title, y_label) = if r.designs.len() <= PER_DESIGN_BARS {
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
        groups.push(("MEAN".into(), means, true));
        ("ASSEMBLIES COMPLETED", "% OF TRIALS COMPLETED")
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
        ("DESIGNS BY % OF TRIALS COMPLETED", "% OF DESIGNS")
    };
    grouped_bars(title, y_label, &legend, &groups)
}

/// Grouped bars on a 0-100 % axis; `groups`: label, one value per series, whether
/// the label is highlighted.
fn grouped_bars(
    title: &str,
    y_label: &str,
    legend: &[(String, [u8; 3])],
    groups: &[(String, Vec<Option<f64>>, bool)],
) -> Canvas {
    let bar = 14.0;
    let group_w = bar * legend.len().max(1) as f64 + 14.0;
    let (left, top, bottom_margin) = (80.0, 90.0, 130.0);
    let w = (left + group_w * groups.len() as f64 + 30.0).max(720.0) as u32;
    let h = 480u32;
    let bottom = h as f64 - bottom_margin;
    let right = w as f64 - 20.0;
    let mut c = Canvas::new(w, h, [255; 3]);
    let y_of = percent_axes(&mut c, left, right, top, bottom, title, y_label);
    // Legend: one entry per line, under the title.
    for (k, (name, color)) in legend.iter().enumerate() {
        let y = 34 + 14 * k as i64;
        c.fill_rect(left as i64 + 10, y, 12, 10, *color);
        c.text(left as i64 + 28, y + 2, name, 1, INK);
    }
    for (g, (label, values, highlight)) in groups.iter().enumerate() {
        let gx = left + 8.0 + g as f64 * group_w;
        for (k, (v, (_, color))) in values.iter().zip(legend).enumerate() {
            if let Some(v) = v {
                let x = gx + k as f64 * bar;
                let y = y_of(*v);
                c.fill_rect(
                    x as i64,
                    y as i64,
                    bar as i64 - 2,
                    (bottom - y).ceil() as i64,
                    *color,
                );
            }
        }
        let label = fit_text(label, 1, bottom_margin as u32 - 16);
        let cx = gx + (bar * legend.len() as f64) / 2.0 - 3.0;
        c.text_up(
            cx as i64,
            bottom as i64 + 8 + text_width(&label, 1) as i64,
            &label,
            1,
            if *highlight { BLUE } else { INK },
        );
    }
    c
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
        }
    }

    #[test]
    fn completion_plots_stay_readable_for_any_number_of_designs() {
        // A few designs: one group each, and the mean.
        let few = completion_plot(&report(6));
        assert!(few.width() <= 800, "{}", few.width());
        // Many: eleven bands whatever the count (a bar per design would be 11,000 px).
        for n in [41, 200, 1000] {
            let c = completion_plot(&report(n));
            assert_eq!(
                c.width(),
                completion_plot(&report(41)).width(),
                "{n} designs"
            );
            assert!(c.width() <= 800);
        }
    }
}
