//! The offline designer over benchmark objects: front-view IoU, blocks, time, and the
//! checks of the acceptance (every prefix stable in simulation, within the inventory).
//!
//! ```text
//! cargo run --release -p blox-offline --example benchmark -- [--out DIR] [--all] [NAME ...]
//! ```
//! Without names: the acceptance sample (`blox_offline::bench::sample`); `--all`: every
//! benchmark object that has a silhouette or is a letter. `--out DIR` writes each
//! design and its overlay picture.

use blox_core::{BlockSet, match_inventory};
use blox_equilibrium::{RobustOptions, check_robust};
use blox_offline::{FitOptions, Library, design_candidate};
use blox_sim::{PhysicsParams, check_prefixes};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut out: Option<PathBuf> = None;
    if let Some(i) = args.iter().position(|a| a == "--out") {
        out = Some(PathBuf::from(args.remove(i + 1)));
        args.remove(i);
    }
    let all = args.iter().any(|a| a == "--all");
    args.retain(|a| a != "--all");
    let lib = Library::builtin();
    let names: Vec<String> = if all {
        lib.objects
            .iter()
            .filter(|o| lib.resolve(&o.name).is_ok())
            .map(|o| o.name.clone())
            .collect()
    } else if args.is_empty() {
        blox_offline::bench::sample(&lib)
    } else {
        args
    };
    let set = BlockSet::printed();
    // Experiments: FIT_TIP, FIT_GAP, FIT_DEPTH (0: any), FIT_TOOL (0: off) override
    // the defaults.
    let mut opts = FitOptions::default();
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let Some(v) = env("FIT_TIP") {
        opts.tip_margin = v;
    }
    if let Some(v) = env("FIT_GAP") {
        opts.min_gap_mm = v;
    }
    if let Some(v) = env("FIT_DEPTH") {
        opts.max_depth_mm = (v > 0.0).then_some(v);
    }
    if env("FIT_TOOL") == Some(0.0) {
        opts.tool = None;
    }
    if let Some(v) = env("FIT_OUTLINE") {
        opts.outline_weight = v;
    }
    if let Some(v) = env("FIT_MINDEPTH") {
        opts.min_depth_mm = (v > 0.0).then_some(v);
    }
    if let Some(v) = env("FIT_TIPY") {
        opts.tip_whole_y = v;
    }
    if env("FIT_CYL") == Some(0.0) {
        opts.cylinders_on_the_table = false;
    }
    if let Some(v) = env("FIT_BEARING") {
        opts.min_bearing_depth_mm = v;
    }
    if let Some(v) = env("FIT_BLOCKCOST") {
        opts.block_cost = v;
    }
    if let Ok(v) = std::env::var("FIT_SHARES") {
        opts.area_shares = v.split(',').filter_map(|x| x.parse().ok()).collect();
    }
    let params = PhysicsParams::default();
    if let Some(o) = &out {
        std::fs::create_dir_all(o).unwrap();
    }
    let mut rows = Vec::new();
    let mut removed = 0;
    let mut robust_count = 0;
    let mut margins: Vec<f64> = Vec::new();
    println!(
        "| object | silhouette | IoU | blocks | stable | inventory | least margin | robust | s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for n in &names {
        let r = match lib.resolve(n) {
            Ok(r) => r,
            Err(e) => {
                println!("| {n} | {e} | | | | | |");
                continue;
            }
        };
        let t0 = Instant::now();
        let d = match design_candidate(&r, &set, n, 0, &opts) {
            Ok(d) => d,
            Err(e) => {
                println!("| {n} | failed: {e} | | | | | |");
                continue;
            }
        };
        let secs = t0.elapsed().as_secs_f64();
        let stable = check_prefixes(&d.design.blocks, &params).stable;
        let inv = match_inventory(&d.design, &set).is_ok();
        let rob = check_robust(&d.design.blocks, &params, &RobustOptions::default()).ok();
        let least = rob.as_ref().and_then(|r| r.least_margin);
        let robust = rob.as_ref().is_some_and(|r| r.robust);
        println!(
            "| {n} | {} | {:.3} | {} | {} | {} | {} | {} | {:.1} |",
            d.silhouette.attribution.source,
            d.fit.iou,
            d.design.blocks.len(),
            if stable { "yes" } else { "NO" },
            if inv { "yes" } else { "NO" },
            least.map_or("-".into(), |m| format!("{m:.3}")),
            match &rob {
                Some(r) if r.robust => "yes".to_string(),
                Some(r) => format!("NO (prefix {})", r.first_fragile.unwrap_or(0)),
                None => "?".into(),
            },
            secs
        );
        if let Some(o) = &out {
            let slug = n.replace(' ', "_");
            std::fs::write(o.join(format!("{slug}.json")), d.design.to_json_pretty()).unwrap();
            let png = blox_offline::images::overlay_png(
                &d.silhouette,
                d.fit.mm_per_px,
                &d.design.blocks,
                320,
            );
            std::fs::write(o.join(format!("{slug}.png")), png).unwrap();
            if let Ok(iso) = blox_design::views::render_view(
                &d.design.blocks,
                &blox_render::Style::default(),
                blox_render::View::Iso,
                320,
            ) {
                std::fs::write(o.join(format!("{slug}_iso.png")), iso).unwrap();
            }
        }
        rows.push((n.clone(), d.fit.iou, secs, stable && inv));
        robust_count += robust as usize;
        if let Some(m) = least {
            margins.push(m);
        }
        removed += d.fit.removed_by_physics;
    }
    let mut ious: Vec<f64> = rows.iter().map(|r| r.1).collect();
    ious.sort_by(f64::total_cmp);
    if ious.is_empty() {
        return;
    }
    let q = |p: f64| ious[((ious.len() - 1) as f64 * p).round() as usize];
    let mut times: Vec<f64> = rows.iter().map(|r| r.2).collect();
    times.sort_by(f64::total_cmp);
    println!(
        "\n{} objects: IoU min {:.3}, p25 {:.3}, median {:.3}, p75 {:.3}, max {:.3}; all stable and within the inventory: {}; time median {:.1} s, max {:.1} s",
        rows.len(),
        q(0.0),
        q(0.25),
        q(0.5),
        q(0.75),
        q(1.0),
        rows.iter().all(|r| r.3),
        times[times.len() / 2],
        times[times.len() - 1]
    );
    println!("blocks removed by the physics check after the search: {removed}");
    margins.sort_by(f64::total_cmp);
    println!(
        "robust (least static margin >= 0.2 at every prefix and 4 jittered copies of 1 mm / 1 deg standing): {robust_count} of {}; least margin min {:.3}, median {:.3}",
        rows.len(),
        margins.first().copied().unwrap_or(f64::NAN),
        margins.get(margins.len() / 2).copied().unwrap_or(f64::NAN)
    );
    let mut worst = rows.clone();
    worst.sort_by(|a, b| a.1.total_cmp(&b.1));
    println!(
        "five worst: {}",
        worst
            .iter()
            .take(5)
            .map(|r| format!("{} {:.3}", r.0, r.1))
            .collect::<Vec<_>>()
            .join(", ")
    );
}
