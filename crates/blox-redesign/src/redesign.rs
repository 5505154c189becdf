//! The perturbation redesign (paper, Phase II): blocks are visited in drop order; a
//! block is moved when (1) it is closer than the collision threshold to a block it
//! overlaps along gravity, (2) it is in collision with a block, or (3) it is unstable
//! at some sampled point nearby. Its new position is the mean of the sampled positions
//! that are stable and free of collision. Passes repeat until a pass changes nothing
//! or every block has had its maximum of visits.
//!
//! What this implementation adds to the paper's description, each for a reason:
//! - Probing never moves the block: samples are evaluated on copies, and the design
//!   changes only when a move is applied (the official release left every probed
//!   block at its last probe, drifting ~2.8 mm per pass).
//! - A sample is the block dropped at the sampled (x, y) onto the blocks before it.
//!   It must land at the block's own height (else it lost its support, or it sits on
//!   a neighbour it would hit), be out of collision, and be at least the collision
//!   threshold away from every block beside it; only then is its stability simulated
//!   (its own prefix, connected component only: see [`crate::probe`]).
//! - A move is applied only if every later block, re-dropped at its x, y, keeps its
//!   height, nothing collides, and every prefix of the whole design that stood before
//!   the redesign still stands ([`blox_sim::stands`], the paper's verdict). So the
//!   redesign never makes a stable design unstable.
//! - A block is re-evaluated only when something that can affect it (its prefix, or
//!   a later block within reach of its samples) changed; the result would otherwise
//!   be the same, so a design that needs no change costs one pass and comes back
//!   bit for bit.

use crate::params::ProbeMode;
use crate::params::{ParamError, RedesignParams, validate_blocks};
use crate::probe::{Contacts, MarginMemo, Probe, ProbeStats, Prober, component, verdict};
use blox_core::{Block, Design};
use blox_equilibrium::check_stability;
use blox_equilibrium::{Robustness, check_robust};
use blox_sim::query::{COLLISION_TOLERANCE_MM, aabb_gap_mm, overlap_vertically, surface_distance};
use blox_sim::{Decider, PhysicsParams, drop_blocks, land};
use rayon::prelude::*;
use serde::Serialize;

/// The three criteria of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// (1) Closer than the collision threshold to a block it overlaps along gravity.
    TooClose,
    /// (2) Already in collision with another block.
    InCollision,
    /// (3) Unstable (or unsupported) at some sampled point nearby.
    UnstableNearby,
    /// (4, beyond the paper) Its own static margin where it stands is below
    /// [`RedesignParams::min_margin`]: it stands, but a small push or a slightly
    /// different simulator tips or slides it.
    LowMargin,
}

/// Another block involved in a criterion.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Neighbour {
    pub index: usize,
    pub name: String,
    /// Signed surface distance (mm; negative: penetration depth).
    pub distance_mm: f64,
}

/// How the samples of one visit came out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SampleCounts {
    pub total: u32,
    /// In collision with a block, or landing higher (on a neighbour it would hit).
    pub collision: u32,
    /// Out of collision but closer than the threshold to a block beside it.
    pub too_close: u32,
    /// Landing lower than the block (its support lost): counted as unstable.
    pub unsupported: u32,
    /// Simulated and fell.
    pub unstable: u32,
    /// Stood (simulated, or inferred along a ray): these are averaged.
    pub stable: u32,
    /// Of the stable ones, how many were inferred without simulation (see
    /// [`RedesignParams::ray_inference`]).
    pub inferred: u32,
    /// No sample clear of the threshold stood, so the samples merely out of collision
    /// were simulated and their stable ones averaged (a block wedged between two
    /// close neighbours moves away from the closer one, and the next visits widen
    /// the gaps further).
    pub relaxed: bool,
    /// Of the stable ones, how many the optional minimum equilibrium margin left out
    /// of the mean ([`RedesignParams::min_margin`]; 0 when it is off).
    pub below_min_margin: u32,
}

/// What a visit did.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// No criterion fired.
    Clear,
    /// Moved to the mean of the stable, collision-free samples.
    Moved {
        from_mm: [f64; 2],
        to_mm: [f64; 2],
        distance_mm: f64,
    },
    /// A criterion fired but no sample was stable and free of collision.
    NoGoodSample,
    /// The mean of the good samples is (almost) where the block is.
    TooSmall { distance_mm: f64 },
    /// The move was tried and undone.
    Rejected { to_mm: [f64; 2], reason: String },
}

/// One visit of one block.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VisitRecord {
    pub pass: u32,
    /// 1-based count of this block's visits.
    pub visit: u32,
    /// Which criteria fired.
    pub fired: Vec<Criterion>,
    /// The block's own static margin where it stood at this visit (when
    /// [`RedesignParams::min_margin`] is on; `None` also when it is not in
    /// equilibrium there).
    pub margin: Option<f64>,
    pub too_close: Vec<Neighbour>,
    pub in_collision: Vec<Neighbour>,
    pub samples: SampleCounts,
    pub outcome: Outcome,
}

/// Where a block ended up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BlockStatus {
    /// Never needed a change.
    Unchanged,
    /// Moved, and its last visit found nothing to fix.
    Moved,
    /// Its last visit still found a criterion it could not fix.
    Flagged,
    /// Moved on its last allowed visit: not re-checked.
    VisitCap,
}

/// The redesign of one block.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockRedesign {
    pub index: usize,
    pub name: String,
    pub visits: u32,
    pub records: Vec<VisitRecord>,
    /// Centre before and after (mm), and the move (after minus before).
    pub original_mm: [f64; 3],
    pub final_mm: [f64; 3],
    pub move_mm: [f64; 3],
    /// Horizontal length of the move (mm).
    pub move_distance_mm: f64,
    pub status: BlockStatus,
    /// Criteria of the last visit (empty when it ended clear).
    pub still_fired: Vec<Criterion>,
}

/// Per-prefix stability, short form.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StabilitySummary {
    pub stable: bool,
    pub first_unstable: Option<usize>,
    pub prefix_stable: Vec<bool>,
    pub max_disp_mm: Vec<f64>,
    /// Which check decided each prefix (the hybrid verdict: static equilibrium
    /// where clear, the simulation in the band; a statically decided prefix was
    /// not simulated and shows 0 mm).
    pub method: Vec<Decider>,
}

impl StabilitySummary {
    fn of(blocks: &[Block], physics: &PhysicsParams) -> StabilitySummary {
        let r = check_stability(blocks, physics);
        StabilitySummary {
            stable: r.stable,
            first_unstable: r.first_unstable,
            prefix_stable: r.prefixes.iter().map(|p| p.stable).collect(),
            max_disp_mm: r.prefixes.iter().map(|p| p.max_disp_mm).collect(),
            method: r.prefixes.iter().map(|p| p.method).collect(),
        }
    }
}

/// Everything a redesign did and measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RedesignReport {
    pub name: Option<String>,
    pub params: RedesignParams,
    pub physics: PhysicsParams,
    /// The redesign draws no random numbers: same input, same output.
    pub seed: Option<u64>,
    pub blocks: Vec<BlockRedesign>,
    pub passes: u32,
    pub visits: u32,
    pub moves_applied: u32,
    pub moves_rejected: u32,
    pub blocks_moved: usize,
    /// Mean horizontal move over all blocks, over the moved blocks, and the largest (mm).
    pub mean_move_mm: f64,
    pub mean_move_of_moved_mm: f64,
    pub max_move_mm: f64,
    pub before: StabilitySummary,
    pub after: StabilitySummary,
    pub probes: ProbeStats,
    /// The result failed the full check after moves checked with the early-exit
    /// verdict, and was redone with the paper's verdict for every move.
    pub exact_rerun: bool,
    /// The robustness verdict before and after ([`RedesignParams::robust_check`]),
    /// and the blocks the redesign could not make robust (empty when robust).
    pub robustness_before: Option<Robustness>,
    pub robustness_after: Option<Robustness>,
    pub not_robust: Vec<NotRobust>,
}

/// A block the redesign could not make robust, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NotRobust {
    pub index: usize,
    pub name: String,
    /// The first prefix (1-based size) where it is the problem.
    pub prefix: usize,
    /// The prefix's least margin (`None`: not in equilibrium as designed), when this
    /// block has it.
    pub margin: Option<f64>,
    /// Jittered copies of that prefix that fell.
    pub jittered_fell: u32,
    pub reason: String,
}

/// The blocks behind the fragile prefixes of a robustness verdict: the weakest block
/// of a prefix whose margin is short, the block added at a prefix whose jittered
/// copies fell; each block once, at its first prefix.
pub fn fragile_blocks(blocks: &[Block], r: &Robustness) -> Vec<NotRobust> {
    let o = &r.options;
    let mut out: Vec<NotRobust> = Vec::new();
    let mut add = |i: usize, prefix: usize, margin, fell, reason: String| {
        if i < blocks.len() && !out.iter().any(|x| x.index == i) {
            out.push(NotRobust {
                index: i,
                name: blocks[i].name.clone(),
                prefix,
                margin,
                jittered_fell: fell,
                reason,
            });
        }
    };
    for p in r.prefixes.iter().filter(|p| !p.robust) {
        let fell = o.copies.saturating_sub(p.jitter_stood);
        let short = p.margin.is_none_or(|m| m < o.min_margin - 1e-9);
        if short {
            let i = p.weakest_block.unwrap_or(p.n - 1);
            let why = match p.margin {
                Some(m) => format!(
                    "static margin {m:.3} below {} in the first {} blocks",
                    o.min_margin, p.n
                ),
                None => format!("not in equilibrium in the first {} blocks", p.n),
            };
            add(i, p.n, p.margin, fell, why);
        }
        if fell > 0 {
            add(
                p.n - 1,
                p.n,
                p.margin,
                fell,
                format!(
                    "the first {} blocks fell in {fell} of {} copies placed {} mm / {} deg off",
                    p.n, o.copies, o.jitter_mm, o.jitter_deg
                ),
            );
        }
    }
    out
}

/// A redesigned design (form (b) when written: z and type included) and its report.
#[derive(Clone, Debug, PartialEq)]
pub struct Redesign {
    pub design: Design,
    pub report: RedesignReport,
}

/// Reported after each visit, for progress output.
pub struct Progress<'a> {
    pub pass: u32,
    pub index: usize,
    pub name: &'a str,
    pub record: &'a VisitRecord,
}

/// Redesigns `design` (dropped first: list order = drop order, z from the drop).
pub fn redesign(
    design: &Design,
    params: &RedesignParams,
    physics: &PhysicsParams,
) -> Result<Redesign, ParamError> {
    redesign_with_progress(design, params, physics, &mut |_| {})
}

/// [`redesign`], calling `progress` after every visit.
pub fn redesign_with_progress(
    design: &Design,
    params: &RedesignParams,
    physics: &PhysicsParams,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Redesign, ParamError> {
    params.validate()?;
    validate_blocks(&design.blocks)?;
    let mut blocks = design.blocks.clone();
    drop_blocks(&mut blocks);
    let original = blocks.clone();
    let n = blocks.len();
    let before = StabilitySummary::of(&blocks, physics);
    let offsets = sample_offsets(params);
    let mut prober = Prober::new(physics, params.probe);
    let regressed = |after: &StabilitySummary| {
        before
            .prefix_stable
            .iter()
            .zip(&after.prefix_stable)
            .any(|(b, a)| *b && !*a)
    };
    // Moves are checked with the probe mode's verdict (the early exit agrees with the
    // paper's verdict on every fixture prefix); the result is then checked in full, and
    // in the unexpected case of a regression the redesign is redone with exact checks.
    let mut run = run_passes(
        &blocks,
        params,
        &offsets,
        &mut prober,
        &before.prefix_stable,
        params.probe,
        progress,
    );
    let mut after = after_of(&run, &before, physics);
    let mut exact_rerun = false;
    if regressed(&after) && params.probe != ProbeMode::Stands {
        exact_rerun = true;
        run = run_passes(
            &blocks,
            params,
            &offsets,
            &mut prober,
            &before.prefix_stable,
            ProbeMode::Stands,
            progress,
        );
        after = after_of(&run, &before, physics);
    }
    let Passes {
        blocks,
        records,
        passes,
        moves_applied,
        moves_rejected,
    } = if regressed(&after) {
        // Cannot happen with exact checks (each applied move kept every prefix that
        // stood); should it ever, the input is returned unchanged.
        after = before.clone();
        Passes {
            blocks: original.clone(),
            records: vec![Vec::new(); n],
            passes: 0,
            moves_applied: 0,
            moves_rejected: 0,
        }
    } else {
        run
    };
    let per_block: Vec<BlockRedesign> = records
        .into_iter()
        .enumerate()
        .map(|(i, recs)| block_summary(i, &original[i], &blocks[i], recs, params))
        .collect();
    let moves: Vec<f64> = per_block.iter().map(|b| b.move_distance_mm).collect();
    let moved: Vec<f64> = moves.iter().copied().filter(|&m| m > 0.0).collect();
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let verdict_of = |b: &[Block]| {
        params
            .robust_check
            .as_ref()
            .and_then(|o| check_robust(b, physics, o).ok())
    };
    let (robustness_before, robustness_after) = if params.robust_check.is_none() {
        (None, None)
    } else if blocks == original {
        let r = verdict_of(&blocks);
        (r.clone(), r)
    } else {
        rayon::join(|| verdict_of(&original), || verdict_of(&blocks))
    };
    let not_robust = robustness_after
        .as_ref()
        .map(|r| fragile_blocks(&blocks, r))
        .unwrap_or_default();
    let report = RedesignReport {
        name: design.name.clone(),
        params: params.clone(),
        physics: physics.clone(),
        seed: None,
        visits: per_block.iter().map(|b| b.visits).sum(),
        blocks: per_block,
        passes,
        moves_applied,
        moves_rejected,
        blocks_moved: moved.len(),
        mean_move_mm: mean(&moves),
        mean_move_of_moved_mm: mean(&moved),
        max_move_mm: moves.iter().copied().fold(0.0, f64::max),
        before,
        after,
        probes: prober.stats,
        exact_rerun,
        robustness_before,
        robustness_after,
        not_robust,
    };
    let out = Design {
        name: design.name.clone(),
        blocks,
        metadata: design.metadata.clone(),
    };
    Ok(Redesign {
        design: out,
        report,
    })
}

/// The state after the passes.
struct Passes {
    blocks: Vec<Block>,
    records: Vec<Vec<VisitRecord>>,
    passes: u32,
    moves_applied: u32,
    moves_rejected: u32,
}

fn after_of(run: &Passes, before: &StabilitySummary, physics: &PhysicsParams) -> StabilitySummary {
    if run.moves_applied == 0 {
        before.clone()
    } else {
        StabilitySummary::of(&run.blocks, physics)
    }
}

/// Visits blocks in drop order, pass after pass, until a pass applies no move.
#[allow(clippy::too_many_arguments)]
fn run_passes(
    start: &[Block],
    params: &RedesignParams,
    offsets: &[(f64, f64)],
    prober: &mut Prober,
    baseline: &[bool],
    move_checks: ProbeMode,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Passes {
    let n = start.len();
    let mut blocks = start.to_vec();
    let mut records: Vec<Vec<VisitRecord>> = vec![Vec::new(); n];
    let mut last_key: Vec<Option<Vec<u64>>> = vec![None; n];
    let (mut passes, mut moves_applied, mut moves_rejected) = (0u32, 0u32, 0u32);
    loop {
        passes += 1;
        let mut moved = 0;
        for i in 0..n {
            if records[i].len() as u32 >= params.max_visits {
                continue;
            }
            let key = context_key(&blocks, i, params);
            if last_key[i].as_ref() == Some(&key) {
                continue;
            }
            last_key[i] = Some(key);
            let ctx = Visit {
                params,
                offsets,
                baseline,
                move_checks,
                pass: passes,
                visit: records[i].len() as u32 + 1,
            };
            let (record, new_blocks) = visit_block(&blocks, i, &ctx, prober);
            match &record.outcome {
                Outcome::Moved { .. } => {
                    moves_applied += 1;
                    moved += 1;
                }
                Outcome::Rejected { .. } => moves_rejected += 1,
                _ => {}
            }
            if let Some(nb) = new_blocks {
                blocks = nb;
            }
            progress(Progress {
                pass: passes,
                index: i,
                name: &blocks[i].name,
                record: &record,
            });
            records[i].push(record);
        }
        if moved == 0 {
            break;
        }
    }
    Passes {
        blocks,
        records,
        passes,
        moves_applied,
        moves_rejected,
    }
}

/// What a visit needs besides the design and the prober.
struct Visit<'a> {
    params: &'a RedesignParams,
    offsets: &'a [(f64, f64)],
    baseline: &'a [bool],
    move_checks: ProbeMode,
    pass: u32,
    visit: u32,
}

fn block_summary(
    i: usize,
    before: &Block,
    after: &Block,
    records: Vec<VisitRecord>,
    params: &RedesignParams,
) -> BlockRedesign {
    let p0 = [before.position.x, before.position.y, before.z()];
    let p1 = [after.position.x, after.position.y, after.z()];
    let d = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
    let dist = d[0].hypot(d[1]);
    let last = records.last();
    let still_fired = last.map(|r| r.fired.clone()).unwrap_or_default();
    let status = match last.map(|r| &r.outcome) {
        Some(Outcome::Moved { .. }) if records.len() as u32 >= params.max_visits => {
            BlockStatus::VisitCap
        }
        Some(Outcome::Clear) | None if dist == 0.0 => BlockStatus::Unchanged,
        Some(Outcome::Clear) => BlockStatus::Moved,
        _ => BlockStatus::Flagged,
    };
    BlockRedesign {
        index: i,
        name: after.name.clone(),
        visits: records.len() as u32,
        records,
        original_mm: p0,
        final_mm: p1,
        move_mm: d,
        move_distance_mm: dist,
        status,
        still_fired,
    }
}

/// Offsets (mm) of the samples: `samples_per_circle` angles on each circle.
pub fn sample_offsets(params: &RedesignParams) -> Vec<(f64, f64)> {
    let m = params.samples_per_circle as usize;
    let mut out = Vec::with_capacity(m * params.circles as usize);
    for r in params.radii() {
        for k in 0..m {
            let a = std::f64::consts::TAU * k as f64 / m as f64;
            out.push((r * a.cos(), r * a.sin()));
        }
    }
    out
}

/// Everything a visit of block `i` depends on: the blocks of its prefix and the later
/// blocks its samples can come near, by index and exact bits.
fn context_key(blocks: &[Block], i: usize, params: &RedesignParams) -> Vec<u64> {
    let reach = params.max_radius_mm + params.threshold_mm + 1.0;
    let mut k = Vec::new();
    for (j, b) in blocks.iter().enumerate() {
        if j <= i || aabb_gap_mm(&blocks[i], b) < reach {
            k.extend([
                j as u64,
                b.position.x.to_bits(),
                b.position.y.to_bits(),
                b.z().to_bits(),
                b.yaw.to_bits(),
            ]);
        }
    }
    k
}

/// Criteria 1 and 2 for `b` standing in for block `i`, against every other block.
fn neighbours(
    blocks: &[Block],
    i: usize,
    b: &Block,
    threshold: f64,
) -> (Vec<Neighbour>, Vec<Neighbour>) {
    let (mut close, mut hit) = (Vec::new(), Vec::new());
    for (j, o) in blocks.iter().enumerate() {
        if j == i || aabb_gap_mm(b, o) >= threshold.max(0.0) {
            continue;
        }
        let d = surface_distance(b, o);
        let nb = || Neighbour {
            index: j,
            name: o.name.clone(),
            distance_mm: d,
        };
        if d < -COLLISION_TOLERANCE_MM {
            hit.push(nb());
        } else if d < threshold && overlap_vertically(b, o) {
            close.push(nb());
        }
    }
    (close, hit)
}

/// The least surface distance (mm) from block `i` moved to `at` to a block beside it
/// (overlapping along gravity) within `threshold`; `threshold` when there is none.
fn side_gap(blocks: &[Block], i: usize, b: &Block, at: [f64; 2], threshold: f64) -> f64 {
    let mut s = b.clone();
    s.position.x = at[0];
    s.position.y = at[1];
    blocks
        .iter()
        .enumerate()
        .filter(|&(j, o)| j != i && aabb_gap_mm(&s, o) < threshold && overlap_vertically(&s, o))
        .map(|(_, o)| surface_distance(&s, o))
        .fold(threshold, f64::min)
}

/// Block `i` walked in 0.25 mm steps straight away from its close neighbours (the
/// sum of the directions from each), up to the threshold: the step with the widest
/// gap before the first that lands off its level, collides or fails `ok`.
fn open_gap(
    blocks: &[Block],
    i: usize,
    close: &[Neighbour],
    params: &RedesignParams,
    ok: &dyn Fn([f64; 2]) -> bool,
) -> Option<[f64; 2]> {
    let b = &blocks[i];
    let (mut dx, mut dy) = (0.0, 0.0);
    for n in close {
        let o = &blocks[n.index];
        let (ex, ey) = (b.position.x - o.position.x, b.position.y - o.position.y);
        let l = ex.hypot(ey);
        if l > 1e-9 {
            dx += ex / l;
            dy += ey / l;
        }
    }
    let l = f64::hypot(dx, dy);
    if l < 1e-6 {
        return None;
    }
    let (dx, dy) = (dx / l, dy / l);
    let fixed = &blocks[..i];
    let mut best: Option<([f64; 2], f64)> = None;
    let steps = (params.threshold_mm / 0.25).ceil() as usize;
    for k in 1..=steps {
        let t = 0.25 * k as f64;
        let at = [b.position.x + dx * t, b.position.y + dy * t];
        let mut s = b.clone();
        s.position.x = at[0];
        s.position.y = at[1];
        let z = land(fixed, &s).z;
        s.position.z = Some(z);
        if (z - b.z()).abs() > params.level_tolerance_mm
            || clash(blocks, i, &s, 0.0) == Clash::Collision
            || !ok(at)
        {
            break;
        }
        let gap = side_gap(blocks, i, b, at, params.threshold_mm);
        if best.is_none_or(|(_, g)| gap > g) {
            best = Some((at, gap));
        }
        if gap >= params.threshold_mm {
            break;
        }
    }
    best.map(|(at, _)| at)
}

/// How a sample `b` of block `i` sits among the other blocks.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Clash {
    Free,
    /// Closer than the threshold to a block beside it.
    Close,
    Collision,
}

fn clash(blocks: &[Block], i: usize, b: &Block, threshold: f64) -> Clash {
    let mut out = Clash::Free;
    for (j, o) in blocks.iter().enumerate() {
        if j == i || aabb_gap_mm(b, o) >= threshold.max(0.0) {
            continue;
        }
        let d = surface_distance(b, o);
        if d < -COLLISION_TOLERANCE_MM {
            return Clash::Collision;
        }
        if d < threshold && overlap_vertically(b, o) {
            out = Clash::Close;
        }
    }
    out
}

/// A sampled position of the visited block.
struct Sample {
    ray: usize,
    ring: usize,
    block: Block,
}

/// Stability of each sample. With `infer`, every ray is walked from its outermost
/// sample inwards and the walk stops at the first stable sample: the samples inside it
/// on the same ray are taken as stable without simulation (`inferred`). Rays are
/// walked together, one sample per ray per batch, so each batch runs in parallel.
fn ray_verdicts(
    prober: &mut Prober,
    fixed: &[Block],
    contacts: &Contacts,
    i: usize,
    samples: &[Sample],
    infer: bool,
) -> (Vec<bool>, u32) {
    let probe_of = |s: &Sample| component(fixed, contacts, &s.block, i);
    if !infer {
        let probes: Vec<Probe> = samples.iter().map(probe_of).collect();
        return (prober.verdicts(&probes), 0);
    }
    let rays = samples.iter().map(|s| s.ray + 1).max().unwrap_or(0);
    let mut by_ray: Vec<Vec<usize>> = vec![Vec::new(); rays];
    for (k, s) in samples.iter().enumerate() {
        by_ray[s.ray].push(k);
    }
    for r in &mut by_ray {
        r.sort_by(|&a, &b| samples[b].ring.cmp(&samples[a].ring));
    }
    let mut verdict: Vec<Option<bool>> = vec![None; samples.len()];
    let mut cursor = vec![0usize; rays];
    let mut inferred = 0;
    loop {
        let batch: Vec<(usize, usize)> = (0..rays)
            .filter(|&r| cursor[r] < by_ray[r].len())
            .map(|r| (r, by_ray[r][cursor[r]]))
            .collect();
        if batch.is_empty() {
            break;
        }
        let probes: Vec<Probe> = batch.iter().map(|&(_, k)| probe_of(&samples[k])).collect();
        let v = prober.verdicts(&probes);
        for (&(r, k), ok) in batch.iter().zip(v) {
            verdict[k] = Some(ok);
            if ok {
                for &inner in &by_ray[r][cursor[r] + 1..] {
                    verdict[inner] = Some(true);
                    inferred += 1;
                }
                cursor[r] = by_ray[r].len();
            } else {
                cursor[r] += 1;
            }
        }
    }
    (
        verdict.into_iter().map(|v| v.unwrap_or(false)).collect(),
        inferred,
    )
}

fn round_to(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        let inv = 1.0 / step;
        (v * inv).round() / inv
    } else {
        v
    }
}

fn visit_block(
    blocks: &[Block],
    i: usize,
    ctx: &Visit<'_>,
    prober: &mut Prober,
) -> (VisitRecord, Option<Vec<Block>>) {
    let Visit {
        params,
        offsets,
        baseline,
        move_checks,
        pass,
        visit,
    } = *ctx;
    let b = &blocks[i];
    let (too_close, in_collision) = neighbours(blocks, i, b, params.threshold_mm);
    let fixed = &blocks[..i];
    let contacts = Contacts::of(fixed);
    let tol = params.level_tolerance_mm;
    let mut counts = SampleCounts {
        total: offsets.len() as u32,
        ..Default::default()
    };
    let m = params.samples_per_circle as usize;
    let margins = prober.margins.clone();
    let margin = own_margin(blocks, i, params, &prober.physics, &margins);
    // Samples with their ray (angle index) and ring (radius index).
    let (mut clear, mut close): (Vec<Sample>, Vec<Sample>) = (Vec::new(), Vec::new());
    for (idx, &(dx, dy)) in offsets.iter().enumerate() {
        let mut s = b.clone();
        s.position.x = b.position.x + dx;
        s.position.y = b.position.y + dy;
        let z = land(fixed, &s).z;
        s.position.z = Some(z);
        let sample = Sample {
            ray: idx % m,
            ring: idx / m,
            block: s,
        };
        if z > b.z() + tol {
            counts.collision += 1;
        } else if z < b.z() - tol {
            counts.unsupported += 1;
        } else {
            match clash(blocks, i, &sample.block, params.threshold_mm) {
                Clash::Collision => counts.collision += 1,
                Clash::Close => {
                    counts.too_close += 1;
                    close.push(sample);
                }
                Clash::Free => clear.push(sample),
            }
        }
    }
    let physics = prober.physics.clone();
    let mut probe = |samples: &[Sample], counts: &mut SampleCounts| -> Vec<[f64; 2]> {
        let (verdicts, inferred) =
            ray_verdicts(prober, fixed, &contacts, i, samples, params.ray_inference);
        counts.inferred += inferred;
        let good: Vec<[f64; 2]> = samples
            .iter()
            .zip(&verdicts)
            .filter(|(_, ok)| **ok)
            .map(|(s, _)| [s.block.position.x, s.block.position.y])
            .collect();
        counts.stable += good.len() as u32;
        counts.unstable += (verdicts.len() - good.len()) as u32;
        good
    };
    let mut good = probe(&clear, &mut counts);
    let low_margin = params.min_margin > 0.0 && margin.is_none_or(|m| m < params.min_margin);
    let flagged = !too_close.is_empty()
        || !in_collision.is_empty()
        || counts.unstable + counts.unsupported > 0
        || low_margin;
    if flagged && good.is_empty() && !close.is_empty() {
        good = probe(&close, &mut counts);
        counts.relaxed = true;
    }
    let mut fired = Vec::new();
    if !too_close.is_empty() {
        fired.push(Criterion::TooClose);
    }
    if !in_collision.is_empty() {
        fired.push(Criterion::InCollision);
    }
    if counts.unstable + counts.unsupported > 0 {
        fired.push(Criterion::UnstableNearby);
    }
    if low_margin {
        fired.push(Criterion::LowMargin);
    }
    let record = |outcome, samples: SampleCounts| VisitRecord {
        pass,
        visit,
        fired: fired.clone(),
        margin,
        too_close: too_close.clone(),
        in_collision: in_collision.clone(),
        samples,
        outcome,
    };
    if fired.is_empty() {
        return (record(Outcome::Clear, counts), None);
    }
    if good.is_empty() {
        return (record(Outcome::NoGoodSample, counts), None);
    }
    // The paper's plain mean, unless the (optional) margin preference weights or
    // filters the good samples.
    // The margin filter only where the margin is the problem: elsewhere the paper's
    // mean (a firm block flagged as unstable nearby keeps its symmetric mean and
    // does not drift towards the firmest side visit after visit), unless that mean
    // would lower the block's margin below the threshold (or below what it has):
    // then the mean of the samples that keep it. When no clear sample keeps it, the
    // samples merely out of collision are tried too: a gap widened a little beats a
    // block moved to the edge of its support (the lobes of an apple on a base too
    // small for them).
    let filter = if low_margin { params.min_margin } else { 0.0 };
    let floor = params.min_margin.min(margin.unwrap_or(0.0));
    let margin_at = |t: [f64; 2]| {
        let mut moved = blocks[..=i].to_vec();
        moved[i].position.x = t[0];
        moved[i].position.y = t[1];
        moved[i].position.z = Some(land(fixed, &moved[i]).z);
        own_margin(&moved, i, params, &physics, &margins).unwrap_or(0.0)
    };
    let choose = |good: &[[f64; 2]], counts: &mut SampleCounts| -> Option<[f64; 2]> {
        let (mut w, reached) = sample_weights(
            fixed,
            b,
            good,
            params.margin_weighted_mean,
            filter,
            &physics,
            &margins,
            counts,
        );
        if counts.relaxed || (floor > 0.0 && fired.contains(&Criterion::TooClose)) {
            // Where the gap cannot open at once (every sample too close, or the
            // margin in the way), the wider gap counts for more, so it opens
            // visit by visit as far as the margin allows.
            for (wk, p) in w.iter_mut().zip(good) {
                *wk *= side_gap(blocks, i, b, *p, params.threshold_mm).max(0.05);
            }
        }
        if low_margin && !reached {
            // The mean of positions no firmer than this one fixes nothing.
            return None;
        }
        let t = weighted_mean(good, &w, params.round_mm);
        if params.min_margin > 0.0 && !low_margin && margin_at(t) < floor - 1e-6 {
            let (w, reached) = sample_weights(
                fixed,
                b,
                good,
                params.margin_weighted_mean,
                floor,
                &physics,
                &margins,
                counts,
            );
            return reached.then(|| weighted_mean(good, &w, params.round_mm));
        }
        Some(t)
    };
    let target = match choose(&good, &mut counts) {
        Some(t) => t,
        None if !counts.relaxed && !close.is_empty() => {
            let more = probe(&close, &mut counts);
            counts.relaxed = true;
            good.extend(more);
            match choose(&good, &mut counts) {
                Some(t) => t,
                None => return (record(Outcome::NoGoodSample, counts), None),
            }
        }
        None => return (record(Outcome::NoGoodSample, counts), None),
    };
    // The mean of a ring of samples cannot open a gap finer than its smallest ring;
    // where the margin leaves only a sliver, walk straight away from the close
    // neighbours instead, as far as the margin allows.
    let target = if params.min_margin > 0.0
        && !too_close.is_empty()
        && side_gap(blocks, i, b, target, params.threshold_mm) < params.threshold_mm
    {
        let ok = |t: [f64; 2]| margin_at(t) >= floor - 1e-6;
        match open_gap(blocks, i, &too_close, params, &ok) {
            Some(t)
                if side_gap(blocks, i, b, t, params.threshold_mm)
                    > side_gap(blocks, i, b, target, params.threshold_mm) + 0.1 =>
            {
                t
            }
            _ => target,
        }
    } else {
        target
    };
    let [mx, my] = target;
    let from = [b.position.x, b.position.y];
    let dist = (mx - from[0]).hypot(my - from[1]);
    if dist < params.min_move_mm || (mx == from[0] && my == from[1]) {
        return (
            record(Outcome::TooSmall { distance_mm: dist }, counts),
            None,
        );
    }
    let to = [mx, my];
    match try_move(
        blocks,
        i,
        to,
        margin,
        params,
        &prober.physics,
        &margins,
        baseline,
        move_checks,
    ) {
        Ok(nb) => (
            record(
                Outcome::Moved {
                    from_mm: from,
                    to_mm: to,
                    distance_mm: dist,
                },
                counts,
            ),
            Some(nb),
        ),
        Err(reason) => (
            record(Outcome::Rejected { to_mm: to, reason }, counts),
            None,
        ),
    }
}

/// Weights of the good samples in the mean: all 1 (the paper), or, with the
/// margin preference of [`RedesignParams`], each sample's static-equilibrium margin
/// (the block dropped at the sample onto `fixed`, its own prefix), samples below
/// `min_margin` (here: [`RedesignParams::min_margin`] where criterion 4 fired) at 0
/// unless none reaches it. Falls back to equal weights when every
/// margin is 0 or unknown. Also whether some sample reached `min_margin`.
#[allow(clippy::too_many_arguments)]
fn sample_weights(
    fixed: &[Block],
    b: &Block,
    good: &[[f64; 2]],
    weighted: bool,
    min_margin: f64,
    physics: &PhysicsParams,
    memo: &MarginMemo,
    counts: &mut SampleCounts,
) -> (Vec<f64>, bool) {
    let equal = vec![1.0; good.len()];
    if !weighted && min_margin <= 0.0 {
        return (equal, true);
    }
    let opts = blox_equilibrium::EquilibriumOptions::default();
    let with_sample = |p: &[f64; 2]| {
        let mut s = b.clone();
        s.position.x = p[0];
        s.position.y = p[1];
        s.position.z = Some(land(fixed, &s).z);
        let mut blocks = fixed.to_vec();
        blocks.push(s);
        blocks
    };
    // Equal weights need only "margin >= min_margin" of each sample: a search that
    // stops at the first direction below it, the same answer for less.
    let (margins, holds): (Vec<f64>, Vec<bool>) = if weighted {
        let margins: Vec<f64> = good
            .par_iter()
            .map(|p| {
                let blocks = with_sample(p);
                memo.own(&blocks, || {
                    blox_equilibrium::block_margin(&blocks, fixed.len(), physics, &opts)
                        .ok()
                        .and_then(|m| m.margin)
                })
                .unwrap_or(0.0)
            })
            .collect();
        let holds = margins.iter().map(|&m| m >= min_margin).collect();
        (margins, holds)
    } else {
        let holds = good
            .par_iter()
            .map(|p| {
                let blocks = with_sample(p);
                memo.reaches(&blocks, min_margin, || {
                    blox_equilibrium::block_margin_reaches(
                        &blocks,
                        fixed.len(),
                        physics,
                        &opts,
                        min_margin,
                    )
                    .unwrap_or(false)
                })
            })
            .collect();
        (Vec::new(), holds)
    };
    let mut w: Vec<f64> = if weighted { margins } else { equal.clone() };
    let reached = min_margin <= 0.0 || holds.iter().any(|&h| h);
    if min_margin > 0.0 && reached {
        for (wk, &h) in w.iter_mut().zip(&holds) {
            if !h {
                *wk = 0.0;
                counts.below_min_margin += 1;
            }
        }
    }
    if w.iter().sum::<f64>() > 0.0 {
        (w, reached)
    } else {
        (equal, reached)
    }
}

/// The weighted mean of sampled positions, rounded to `round_mm`.
fn weighted_mean(good: &[[f64; 2]], weights: &[f64], round_mm: f64) -> [f64; 2] {
    let k: f64 = weights.iter().sum();
    let axis = |a: usize| {
        let v = good.iter().zip(weights).map(|(p, w)| w * p[a]).sum::<f64>() / k;
        round_to(v, round_mm)
    };
    [axis(0), axis(1)]
}

/// Block `i`'s own static margin where it stands, in its prefix; `None` when the
/// margin is off or the block is not in equilibrium there.
fn own_margin(
    blocks: &[Block],
    i: usize,
    params: &RedesignParams,
    physics: &PhysicsParams,
    memo: &MarginMemo,
) -> Option<f64> {
    if params.min_margin <= 0.0 {
        return None;
    }
    let opts = blox_equilibrium::EquilibriumOptions::default();
    memo.own(&blocks[..=i], || {
        blox_equilibrium::block_margin(&blocks[..=i], i, physics, &opts)
            .ok()
            .and_then(|m| m.margin)
    })
}

/// The design with block `i` at `to` and every later block re-dropped, if it keeps
/// every height, collides nowhere, does not lower the block's own margin below
/// [`RedesignParams::min_margin`] (or below what it had, when it had less), and every
/// prefix that stood still stands.
#[allow(clippy::too_many_arguments)]
fn try_move(
    blocks: &[Block],
    i: usize,
    to: [f64; 2],
    margin: Option<f64>,
    params: &RedesignParams,
    physics: &PhysicsParams,
    margins: &MarginMemo,
    baseline: &[bool],
    checks: ProbeMode,
) -> Result<Vec<Block>, String> {
    let tol = params.level_tolerance_mm;
    let mut nb = blocks.to_vec();
    nb[i].position.x = to[0];
    nb[i].position.y = to[1];
    for j in i..nb.len() {
        let z = land(&nb[..j], &nb[j]).z;
        if (z - blocks[j].z()).abs() > tol {
            return Err(format!(
                "block {j} ({:?}) would land at z {z:.1} mm instead of {:.1} mm",
                nb[j].name,
                blocks[j].z()
            ));
        }
        nb[j].position.z = Some(z);
    }
    let (_, hit) = neighbours(&nb, i, &nb[i], 0.0);
    if let Some(h) = hit.first() {
        return Err(format!(
            "it would collide with block {} ({:?}), {:.2} mm deep",
            h.index, h.name, -h.distance_mm
        ));
    }
    if params.min_margin > 0.0 {
        // A gap widened at the cost of the block's footing trades one risk for a
        // worse one: a block closer to tipping falls in other simulators and on a
        // table (the apple's lobes of ../shared/fixtures/vlm-designs).
        let floor = params.min_margin.min(margin.unwrap_or(0.0));
        let now = own_margin(&nb, i, params, physics, margins).unwrap_or(0.0);
        if now < floor - 1e-6 {
            return Err(format!(
                "its static margin would drop from {:.3} to {now:.3}",
                margin.unwrap_or(0.0)
            ));
        }
    }
    // find_first: the same prefix is named whatever the thread timing.
    let fail = (i + 1..=nb.len())
        .into_par_iter()
        .find_first(|&m| baseline[m - 1] && !verdict(&nb[..m], physics, checks).0);
    match fail {
        None => Ok(nb),
        Some(m) => Err(format!(
            "the structure of the first {m} blocks would no longer stand"
        )),
    }
}
