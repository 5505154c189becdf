//! `bloxnet check`: drop a design and check every prefix for stability, with the
//! hybrid verdict (default: static equilibrium where it is clear, the paper's
//! simulation in the band between; blox_equilibrium::check_stability), the
//! dynamic simulation of every prefix, the static-equilibrium analysis of
//! blox-equilibrium (margins, weak directions), or dynamic and equilibrium both; optionally the robustness
//! verdict (a margin of at least 0.2 and jittered copies standing) and a weak-spot map.

use crate::error::CliError;
use crate::load;
use blox_equilibrium::{
    EquilibriumOptions, EquilibriumReport, LimitMode, MarginScope, RobustOptions, Robustness,
    StabilityOptions, Verdict, check_equilibrium, check_robust, check_stability_with,
    margin_feedback, weak_spot_colors,
};
use blox_render::{
    ColorBar, Frame, RenderError, Style, render_iso_with_color_bar, scene_from_blocks,
};
use blox_sim::{Decider, PhysicsParams, StabilityReport};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// Which stability verdict `check` computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Static equilibrium where it clearly decides (in balance under a tilt of
    /// atan 0.1, or clearly out of balance), the paper's simulation for the
    /// prefixes in between; each prefix says which decided.
    Hybrid,
    /// The paper's verdict: 500 simulated steps per prefix (rapier3d).
    Dynamic,
    /// Static equilibrium of rigid blocks (contact forces, friction; Clarabel): per
    /// prefix in equilibrium or not, and per block a margin and its weak direction.
    Equilibrium,
    /// Both; the exit code follows the dynamic verdict.
    Both,
}

/// Exit code of `check --method equilibrium` when no prefix is unstable but the
/// solver failed on some: no verdict (never reported as unstable).
pub const EXIT_UNDECIDED: i32 = 3;

/// Width and height (px) of the weak-spot map.
const WEAK_SPOTS_PX: u32 = 640;

/// The weak-spot map: `blocks` (dropped) in iso, each coloured by its margin in
/// `report`, under the margin scale. blox-equilibrium says the colours and the
/// scale, blox-render draws.
fn weak_spot_frame(
    blocks: &[blox_core::Block],
    report: &EquilibriumReport,
    size: u32,
) -> Result<Frame, RenderError> {
    use blox_equilibrium::weakspots::{OFF_SCALE, SCALE_TICKS, SCALE_TOP, scale_color};
    let scene = scene_from_blocks(blocks, &Style::Colors(weak_spot_colors(report)));
    let bar = ColorBar {
        top: SCALE_TOP,
        color: &scale_color,
        ticks: &SCALE_TICKS,
        swatches: &OFF_SCALE,
    };
    render_iso_with_color_bar(&scene, &bar, size)
}

#[derive(clap::Args)]
pub struct CheckArgs {
    /// Design JSON: the official VLM list, or {"name", "blocks": [...]}.
    pub design: PathBuf,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Stability verdict: `hybrid` (default: static equilibrium where it is clear,
    /// the simulation in the band; "method" per prefix), `dynamic` (the paper's,
    /// every prefix simulated), `equilibrium` (static equilibrium with per-block
    /// margins; exit code 3 when the solver fails and nothing is unstable), or
    /// `both` (dynamic and equilibrium; exit code from the dynamic verdict). The
    /// JSON gets an "equilibrium" section when the margins are computed.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub method: Method,
    /// Also write the weak-spot map: an iso render with each block coloured by its
    /// equilibrium margin (red 0, orange 0.1, yellow 0.2, green 0.3 and more; purple:
    /// cannot be balanced; grey: unknown), with the colour bar in the top-left corner.
    /// Computes the equilibrium analysis whatever --method says.
    #[arg(long, value_name = "OUT.png")]
    pub weak_spots: Option<PathBuf>,
    /// Also the robustness verdict, per prefix: robust when its least static margin
    /// is at least --min-margin and it stands in the dynamic check in every one of
    /// --copies copies with each block shifted by --jitter-mm (random direction) and
    /// turned by up to --jitter-deg. Exit code 1 when a prefix is not robust. The
    /// JSON gets a "robustness" section.
    #[arg(long)]
    pub robust: bool,
    #[arg(long, default_value_t = 0.2, requires = "robust")]
    pub min_margin: f64,
    #[arg(long, default_value_t = 1.0, requires = "robust")]
    pub jitter_mm: f64,
    #[arg(long, default_value_t = 1.0, requires = "robust")]
    pub jitter_deg: f64,
    #[arg(long, default_value_t = 4, requires = "robust")]
    pub copies: u32,
    /// Seed of the jittered copies.
    #[arg(long, default_value_t = 0, requires = "robust")]
    pub seed: u64,
}

impl CheckArgs {
    /// The robustness test asked for, or why the numbers are not allowed.
    fn robust_options(&self) -> Result<Option<RobustOptions>, CliError> {
        if !self.robust {
            return Ok(None);
        }
        for (name, v, hi) in [
            ("--min-margin", self.min_margin, 1.0),
            ("--jitter-mm", self.jitter_mm, 50.0),
            ("--jitter-deg", self.jitter_deg, 45.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(CliError::Usage(format!(
                    "{name} must be a number from 0 to {hi}, got {v}"
                )));
            }
        }
        if !(1..=100).contains(&self.copies) {
            return Err(CliError::Usage(format!(
                "--copies must be 1 to 100, got {}",
                self.copies
            )));
        }
        Ok(Some(RobustOptions {
            min_margin: self.min_margin,
            jitter_mm: self.jitter_mm,
            jitter_deg: self.jitter_deg,
            copies: self.copies,
            seed: self.seed,
        }))
    }
}

pub fn run(args: &CheckArgs) -> Result<i32, CliError> {
    let set = load::blockset(args.blockset.as_deref())?;
    let robust_opts = args.robust_options()?;
    let loaded = load::design(&args.design, &set)?;
    let params = PhysicsParams::for_blockset(&set);
    let dynamic = args.method != Method::Equilibrium;
    let t = Instant::now();
    let verdict = StabilityOptions {
        method: if args.method == Method::Hybrid {
            blox_equilibrium::Method::Hybrid
        } else {
            blox_equilibrium::Method::Dynamic
        },
        ..StabilityOptions::default()
    };
    let report =
        dynamic.then(|| check_stability_with(&loaded.design.blocks, &params, &verdict).report);
    let seconds = t.elapsed().as_secs_f64();
    let margins_asked = matches!(args.method, Method::Equilibrium | Method::Both);
    let eq = if margins_asked || args.weak_spots.is_some() {
        let t = Instant::now();
        let opts = EquilibriumOptions::with_margins(MarginScope::AllPrefixes);
        let r = check_equilibrium(&loaded.design.blocks, &params, &opts)
            .map_err(|e| CliError::Usage(format!("equilibrium analysis: {e}")))?;
        Some((r, t.elapsed().as_secs_f64()))
    } else {
        None
    };
    let robust = match &robust_opts {
        Some(o) => {
            let t = Instant::now();
            let r = check_robust(&loaded.design.blocks, &params, o)
                .map_err(|e| CliError::Usage(format!("robustness: {e}")))?;
            Some((r, t.elapsed().as_secs_f64()))
        }
        None => None,
    };
    if let (Some(path), Some((r, _))) = (&args.weak_spots, &eq) {
        let frame = weak_spot_frame(&loaded.design.blocks, r, WEAK_SPOTS_PX)
            .map_err(|e| CliError::Usage(format!("weak-spot map: {e}")))?;
        frame
            .save_rgb_png(path)
            .map_err(|e| CliError::write(path, e))?;
    }
    let warnings = loaded.design.warnings();
    if args.json {
        let mut v = to_json(
            &loaded,
            report.as_ref(),
            eq.as_ref().map(|e| &e.0),
            &warnings,
            &params,
            seconds,
        );
        v["method"] = json!(args.method_name());
        if let Some((r, secs)) = &eq {
            v["equilibrium"] = equilibrium_json(&loaded, r, *secs);
            if let Some(p) = &args.weak_spots {
                v["weak_spots"] = json!(p);
            }
        }
        if let Some((r, secs)) = &robust {
            v["robustness"] = serde_json::to_value(r).expect("verdict serialises");
            v["robustness"]["seconds"] = json!(secs);
        }
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
    } else {
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        if let Some(report) = &report {
            print_table(args, &loaded, report, seconds);
        }
        if let Some((r, secs)) = &eq
            && margins_asked
        {
            print_equilibrium(args, &loaded, r, *secs, report.as_ref());
        }
        if let Some((r, secs)) = &robust {
            print_robustness(args, &loaded, r, *secs);
        }
        if let Some(p) = &args.weak_spots {
            println!("wrote the weak-spot map {}", p.display());
        }
    }
    let code = match (&report, &eq) {
        (Some(r), _) => {
            if r.stable {
                0
            } else {
                1
            }
        }
        (None, Some((e, _))) => match e.stable {
            Some(true) => 0,
            Some(false) => 1,
            None => EXIT_UNDECIDED,
        },
        (None, None) => unreachable!("some method runs"),
    };
    // Robustness can only make the verdict worse.
    Ok(match &robust {
        Some((r, _)) if code == 0 && !r.robust => 1,
        _ => code,
    })
}

/// The robustness test in a few words, as `check --robust` and `redesign` print it.
pub fn robust_test(o: &RobustOptions) -> String {
    format!(
        "margin >= {}, {} copies jittered {} mm / {} deg, seed {}",
        o.min_margin, o.copies, o.jitter_mm, o.jitter_deg, o.seed
    )
}

/// The robustness verdict in a few words: robust, or from which block it is not.
pub fn robust_verdict(r: &Robustness, blocks: &[blox_core::Block]) -> String {
    match r.first_fragile {
        None => "robust at every step".to_owned(),
        Some(n) => format!(
            "NOT robust from block {} ({:?})",
            n - 1,
            blocks.get(n - 1).map_or("?", |b| b.name.as_str())
        ),
    }
}

/// The robustness table: per prefix, its least static margin and the block that has
/// it, the jittered copies that stood, and the verdict.
fn print_robustness(args: &CheckArgs, loaded: &load::Loaded, r: &Robustness, seconds: f64) {
    let d = &loaded.design;
    let o = &r.options;
    println!(
        "{}: {} blocks, robustness ({}): {}  ({:.0} ms)",
        args.design.display(),
        d.blocks.len(),
        robust_test(o),
        robust_verdict(r, &d.blocks),
        seconds * 1e3
    );
    println!(
        "{:>3}  {:<16} {:>7} {:<16} {:>8}  verdict",
        "n", "block", "margin", "weakest", "jittered"
    );
    for (b, p) in d.blocks.iter().zip(&r.prefixes) {
        let weakest = p
            .weakest_block
            .and_then(|i| d.blocks.get(i))
            .map_or(String::new(), |w| truncate(&w.name, 16));
        let v = if p.robust {
            "robust".to_owned()
        } else if !p.stable {
            "NOT robust: not in equilibrium".to_owned()
        } else {
            let mut why = Vec::new();
            if p.margin.is_none_or(|m| m < o.min_margin) {
                why.push(format!(
                    "margin {} < {}",
                    p.margin.map_or("?".into(), |m| format!("{m:.3}")),
                    o.min_margin
                ));
            }
            if p.jitter_stood < o.copies {
                why.push(format!(
                    "fell in {} of {} jittered copies",
                    o.copies - p.jitter_stood,
                    o.copies
                ));
            }
            format!("NOT robust: {}", why.join(", "))
        };
        println!(
            "{:>3}  {:<16} {:>7} {:<16} {:>5}/{:<2}  {v}",
            p.n,
            truncate(&b.name, 16),
            p.margin.map_or("-".into(), |m| format!("{m:.3}")),
            weakest,
            p.jitter_stood,
            o.copies
        );
    }
}

impl CheckArgs {
    fn method_name(&self) -> &'static str {
        match self.method {
            Method::Hybrid => "hybrid",
            Method::Dynamic => "dynamic",
            Method::Equilibrium => "equilibrium",
            Method::Both => "both",
        }
    }
}

/// The "equilibrium" section of the JSON: the report (per prefix: verdict, feasible,
/// residual, solver status, unbalanced blocks, every block's margin and weak
/// direction; per block its final and construction margins; the contacts), the
/// feedback sentences for a VLM, and the time taken.
fn equilibrium_json(
    loaded: &load::Loaded,
    r: &EquilibriumReport,
    seconds: f64,
) -> serde_json::Value {
    let mut v = serde_json::to_value(r).expect("report serialises");
    v["feedback"] = json!(margin_feedback(r, &loaded.design));
    v["seconds"] = json!(seconds);
    v
}

/// The JSON form. Without the dynamic check (`--method equilibrium`), "stable" and
/// "first_unstable" come from the equilibrium verdict ("stable" is null when it is
/// undecided) and "prefixes" is null.
fn to_json(
    loaded: &load::Loaded,
    report: Option<&StabilityReport>,
    eq: Option<&EquilibriumReport>,
    warnings: &[String],
    params: &PhysicsParams,
    seconds: f64,
) -> serde_json::Value {
    let blocks: Vec<_> = loaded
        .design
        .blocks
        .iter()
        .zip(&loaded.assignments)
        .zip(&loaded.landings)
        .map(|((b, a), l)| {
            json!({
                "name": b.name,
                "type": a.type_name,
                "up_axis": a.up_axis,
                "position_mm": [b.position.x, b.position.y, b.z()],
                "yaw_deg": b.yaw,
                "rests_on": l.supports,
            })
        })
        .collect();
    let (stable, first_unstable) = match (report, eq) {
        (Some(r), _) => (json!(r.stable), json!(r.first_unstable)),
        (None, Some(e)) => (json!(e.stable), json!(e.first_unstable)),
        (None, None) => (json!(null), json!(null)),
    };
    json!({
        "name": loaded.design.name,
        "stable": stable,
        "first_unstable": first_unstable,
        "prefixes": report.map(|r| &r.prefixes),
        "blocks": blocks,
        "warnings": warnings,
        "params": params,
        "seconds": seconds,
    })
}

fn print_table(args: &CheckArgs, loaded: &load::Loaded, report: &StabilityReport, seconds: f64) {
    let d = &loaded.design;
    let verdict = match report.first_unstable {
        None => "stable at every step".to_owned(),
        Some(i) => format!("UNSTABLE from block {i} ({:?})", d.blocks[i].name),
    };
    let simulated = report
        .prefixes
        .iter()
        .filter(|p| p.method == Decider::Dynamic)
        .count();
    println!(
        "{}: {} blocks, {verdict}  ({:.1} ms, {simulated} of {} prefixes simulated)",
        args.design.display(),
        d.blocks.len(),
        seconds * 1e3,
        report.prefixes.len()
    );
    println!(
        "{:>3}  {:<16} {:<26} {:>8} {:>8} {:>8} {:>7} {:>9} {:>8} {:<7}  verdict",
        "n", "block", "type", "x mm", "y mm", "z mm", "yaw", "moved mm", "rot rad", "by"
    );
    for ((b, a), p) in d
        .blocks
        .iter()
        .zip(&loaded.assignments)
        .zip(&report.prefixes)
    {
        let by = match p.method {
            Decider::Dynamic => "sim",
            Decider::Equilibrium => "statics",
        };
        let v = if p.stable {
            "stable".to_owned()
        } else if p.method == Decider::Equilibrium {
            format!("UNSTABLE: {:?} cannot be balanced", p.worst_block)
        } else {
            let [x, y, z] = p.displacement_mm;
            format!(
                "UNSTABLE: {:?} moved ({x:.1}, {y:.1}, {z:.1}) mm, turned {:.2} rad",
                p.worst_block, p.rotation_rad
            )
        };
        println!(
            "{:>3}  {:<16} {:<26} {:>8.1} {:>8.1} {:>8.1} {:>7.1} {:>9.2} {:>8.3} {by:<7}  {v}",
            p.n,
            truncate(&b.name, 16),
            truncate(&a.type_name, 26),
            b.position.x,
            b.position.y,
            b.z(),
            b.yaw,
            p.max_disp_mm,
            p.max_rot_rad
        );
    }
}

/// The equilibrium table: per prefix (newest block), the block's construction
/// margin with what limits it and which way, and the prefix's verdict; then the
/// feedback sentences.
fn print_equilibrium(
    args: &CheckArgs,
    loaded: &load::Loaded,
    r: &EquilibriumReport,
    seconds: f64,
    dynamic: Option<&StabilityReport>,
) {
    let d = &loaded.design;
    let verdict = match (r.first_unstable, r.stable) {
        (Some(i), _) => format!("NOT in equilibrium from block {i} ({:?})", d.blocks[i].name),
        (None, Some(true)) => "in equilibrium at every step".to_owned(),
        _ => format!(
            "no verdict on {} step(s): the solver failed (not a sign of instability)",
            r.solver_failures
        ),
    };
    println!(
        "{}: {} blocks, equilibrium: {verdict}  ({:.1} ms, {} programs)",
        args.design.display(),
        d.blocks.len(),
        seconds * 1e3,
        r.programs
    );
    if let Some(dy) = dynamic {
        let agree = dy
            .prefixes
            .iter()
            .zip(&r.prefixes)
            .filter(|(a, b)| b.feasible == Some(a.stable))
            .count();
        println!(
            "equilibrium and dynamic verdicts agree on {agree}/{} prefixes",
            dy.prefixes.len()
        );
    }
    println!(
        "{:>3}  {:<16} {:<26} {:>8} {:>8} {:>8} {:>7} {:>7} {:<9} {:<6}  verdict",
        "n", "block", "type", "x mm", "y mm", "z mm", "yaw", "margin", "limit", "weak"
    );
    for ((b, a), p) in d.blocks.iter().zip(&loaded.assignments).zip(&r.prefixes) {
        let m = r.blocks[p.n - 1].weakest();
        let margin = m
            .and_then(|m| m.margin)
            .map_or("?".to_owned(), |v| format!("{v:.3}"));
        let limit = m.map_or("", |m| match m.mode {
            LimitMode::Tipping => "tipping",
            LimitMode::Sliding => "sliding",
            LimitMode::Holds => "holds",
            LimitMode::Unbalanced => "unbalanced",
            LimitMode::GroupUnbalanced => "-",
            LimitMode::Unknown => "unknown",
        });
        let weak = m
            .and_then(|m| m.weak_direction.as_ref())
            .map_or("", |w| w.name.as_str());
        let v = match p.verdict {
            Verdict::Stable => "stable".to_owned(),
            Verdict::Unstable => {
                let who: Vec<String> = p
                    .unbalanced
                    .iter()
                    .map(|u| match &u.direction {
                        Some(dir) => format!("{:?} tips towards {}", u.name, dir.name),
                        None => format!("{:?} unsupported", u.name),
                    })
                    .collect();
                format!(
                    "UNSTABLE: {} (residual {:.3})",
                    who.join(", "),
                    p.residual.unwrap_or(f64::NAN)
                )
            }
            Verdict::SolverFailed => format!("no verdict: solver {:?}", p.solver_status),
        };
        println!(
            "{:>3}  {:<16} {:<26} {:>8.1} {:>8.1} {:>8.1} {:>7.1} {:>7} {:<9} {:<6}  {v}",
            p.n,
            truncate(&b.name, 16),
            truncate(&a.type_name, 26),
            b.position.x,
            b.position.y,
            b.z(),
            b.yaw,
            margin,
            limit,
            weak
        );
    }
    println!(
        "margin: the sideways push (fraction of the block's own weight) its structure can carry before it tips or slides, least over the steps of the build"
    );
    for line in margin_feedback(r, d) {
        println!("  - {line}");
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_owned()
    } else {
        let mut t: String = s.chars().take(n - 1).collect();
        t.push('…');
        t
    }
}
