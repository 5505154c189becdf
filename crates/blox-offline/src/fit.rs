//! The fit: blocks, their drop order, x and orientation, chosen so that the front
//! view of the dropped design covers the silhouette as well as possible (IoU), with
//! every prefix standing and the inventory respected.
//!
//! Every block stands at y = 0 with yaw 0, so the front view (`View::Y`) of a design
//! is the union of its blocks' x-z rectangles, and two blocks whose x-ranges overlap
//! never overlap in the picture (the later one lands on top). The IoU of a design is
//! therefore a sum over its blocks of one rectangle integral of the silhouette, taken
//! from a summed-area table in O(1): a whole design evaluates in microseconds, which
//! is what lets the search try hundreds of thousands of them.
//!
//! The search, per scale (the silhouette's size in mm is part of the search: a few
//! sizes, by the share of the inventory's front area the silhouette would take):
//! 1. greedy, bottom-up: append the (orientation, x) that raises the IoU most;
//! 2. simulated annealing over the whole ordered list (shift, re-orient, insert,
//!    remove, reorder), every proposal dropped and checked for static stability at
//!    every prefix ([`statics`](crate::statics)), so only standing designs are ever
//!    scored;
//! 3. the best design of all scales is checked ([`blox_equilibrium::check_stability`]); a
//!    block whose addition the physics rejects is removed and the rest re-checked.
//!
//! Scales run in parallel (rayon); each chain has its own seeded generator, so a fit
//! is deterministic.

use crate::raster::Silhouette;
use crate::statics::{self, Loads, Placed, Screen};
use blox_core::rng::{ChaCha8Rng, seeded};
use blox_core::{Block, BlockSet, Dimensions, Position, Shape};
use blox_equilibrium::{RobustOptions, Robustness, check_robust};
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// One way to place a block type: its extents as placed (x across the front view,
/// y into the picture, z up) and its mass.
#[derive(Clone, Debug, PartialEq)]
pub struct Kind {
    pub type_index: usize,
    pub type_name: String,
    pub dims: Dimensions,
    /// Width in the front view (mm).
    pub w: f64,
    /// Height (mm).
    pub h: f64,
    /// Depth along y (mm).
    pub depth: f64,
    /// kg (the set's density, else 1000 kg/m^3).
    pub mass: f64,
}

/// Every orientation of every type with blocks available: cuboids in each distinct
/// permutation of their extents, cylinders upright.
pub fn kinds(set: &BlockSet) -> Vec<Kind> {
    let mut out: Vec<Kind> = Vec::new();
    for (ti, t) in set.types.iter().enumerate() {
        if t.number_available == 0 {
            continue;
        }
        let density = t.density.unwrap_or(1000.0);
        let mass = t.dimensions.volume_mm3() * 1e-9 * density;
        match t.dimensions {
            Dimensions::Cylinder { radius, height } => out.push(Kind {
                type_index: ti,
                type_name: t.name.clone(),
                dims: t.dimensions,
                w: 2.0 * radius,
                h: height,
                depth: 2.0 * radius,
                mass,
            }),
            Dimensions::Cuboid { x, y, z } => {
                let e = [x, y, z];
                for p in blox_core::AXIS_PERMUTATIONS {
                    let (a, b, c) = (e[p[0]], e[p[1]], e[p[2]]);
                    let dup = out.iter().any(|k| {
                        k.type_index == ti
                            && (k.w - a).abs() < 1e-9
                            && (k.depth - b).abs() < 1e-9
                            && (k.h - c).abs() < 1e-9
                    });
                    if !dup {
                        out.push(Kind {
                            type_index: ti,
                            type_name: t.name.clone(),
                            dims: Dimensions::Cuboid { x: a, y: b, z: c },
                            w: a,
                            h: c,
                            depth: b,
                            mass,
                        });
                    }
                }
            }
        }
    }
    out
}

/// One block of a fitted design: which orientation, and its centre x (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Piece {
    pub kind: u16,
    pub x: f64,
}

/// A short word for a block as placed: "post", "bar", "cube", "plate", "drum"...
fn role(k: &Kind) -> &'static str {
    match k.dims.shape() {
        Shape::Cylinder if k.h < k.w / 3.0 => "disc",
        Shape::Cylinder => "cylinder",
        Shape::Cuboid if (k.w - k.h).abs() < 1e-6 => "cube",
        Shape::Cuboid if k.h > k.w => "post",
        Shape::Cuboid if k.h < 22.0 => "slab",
        Shape::Cuboid => "bar",
    }
}

/// Colour of block `i` (dropped) of a design.
pub type Colouring<'a> = &'a dyn Fn(usize, &Block) -> [f64; 4];

/// The blocks of `pieces` in drop order (y = 0, yaw 0, z from the drop), grey, or
/// coloured by `colour(i, &block)`.
pub fn blocks_of(
    pieces: &[Piece],
    kinds: &[Kind],
    set: &BlockSet,
    colour: Option<Colouring>,
) -> Vec<Block> {
    let mut blocks: Vec<Block> = pieces
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let k = &kinds[p.kind as usize];
            let dims = k.dims;
            Block {
                name: format!("{}-{}", role(k), i + 1),
                shape: dims.shape(),
                dimensions: dims,
                color: blox_core::design::DEFAULT_COLOR,
                position: Position {
                    x: p.x,
                    y: 0.0,
                    z: None,
                },
                yaw: 0.0,
                block_type: Some(set.types[k.type_index].name.clone()),
                extra: serde_json::Map::new(),
            }
        })
        .collect();
    blox_sim::drop_blocks(&mut blocks);
    if let Some(f) = colour {
        for (i, b) in blocks.iter_mut().enumerate() {
            b.color = f(i, b);
        }
    }
    blocks
}

/// The silhouette placed in the x-z plane at one scale: bottom on the table,
/// centred on x = 0, with a summed-area table for rectangle integrals.
#[derive(Clone, Debug)]
pub struct Target {
    w: usize,
    h: usize,
    sat: Vec<f64>,
    pub mm_per_px: f64,
    pub width_mm: f64,
    pub height_mm: f64,
    /// Area of the silhouette (mm^2).
    pub area_mm2: f64,
    /// The outline, row by row: heights (mm) every [`PROFILE_STEP_MM`] and the
    /// silhouette's left and right ends there (mm), if it has any.
    rows: Vec<(f64, Option<(f64, f64)>)>,
}

/// Rows of the outline term (mm apart).
pub const PROFILE_STEP_MM: f64 = 5.0;

impl Target {
    pub fn new(s: &Silhouette, mm_per_px: f64) -> Target {
        let (w, h) = (s.width, s.height);
        let mut sat = vec![0.0; (w + 1) * (h + 1)];
        // sat[(v) * (w+1) + u] = filled pixels in columns < u and rows (from the
        // bottom) < v.
        for v in 0..h {
            let y = h - 1 - v;
            let mut row = 0.0;
            for u in 0..w {
                row += s.mask[y * w + u] as u8 as f64;
                sat[(v + 1) * (w + 1) + u + 1] = sat[v * (w + 1) + u + 1] + row;
            }
        }
        let px2 = mm_per_px * mm_per_px;
        let (width_mm, height_mm) = (w as f64 * mm_per_px, h as f64 * mm_per_px);
        let n = (height_mm / PROFILE_STEP_MM).floor().max(1.0) as usize;
        let rows = (0..n)
            .map(|k| {
                let z = (k as f64 + 0.5) * height_mm / n as f64;
                let y = h - 1 - ((z / mm_per_px) as usize).min(h - 1);
                let row = &s.mask[y * w..(y + 1) * w];
                let ends = row.iter().position(|&m| m).map(|a| {
                    let b = row.iter().rposition(|&m| m).expect("a filled pixel");
                    (
                        a as f64 * mm_per_px - width_mm / 2.0,
                        (b + 1) as f64 * mm_per_px - width_mm / 2.0,
                    )
                });
                (z, ends)
            })
            .collect();
        Target {
            w,
            h,
            area_mm2: sat[(w + 1) * (h + 1) - 1] * px2,
            sat,
            mm_per_px,
            width_mm,
            height_mm,
            rows,
        }
    }

    /// How far the design's outline is from the silhouette's, row by row: the mean
    /// over rows of the distance between their left ends plus between their right
    /// ends (a row only one of them has counts its whole width), over the
    /// silhouette's width. 0 when every row spans what the silhouette's does.
    fn outline_error(&self, placed: &[Placed]) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for &(z, sil) in &self.rows {
            let mut ends: Option<(f64, f64)> = None;
            for b in placed {
                if b.z0 <= z && z < b.top {
                    ends = Some(match ends {
                        Some((l, r)) => (l.min(b.l), r.max(b.r)),
                        None => (b.l, b.r),
                    });
                }
            }
            sum += match (sil, ends) {
                (Some((sl, sr)), Some((dl, dr))) => (sl - dl).abs() + (sr - dr).abs(),
                (Some((l, r)), None) | (None, Some((l, r))) => r - l,
                (None, None) => continue,
            };
            n += 1;
        }
        if n == 0 {
            0.0
        } else {
            sum / n as f64 / self.width_mm.max(1.0)
        }
    }

    /// The integral image at continuous pixel coordinates (bilinear inside a pixel,
    /// which is exact for a piecewise-constant mask).
    fn f(&self, u: f64, v: f64) -> f64 {
        let u = u.clamp(0.0, self.w as f64);
        let v = v.clamp(0.0, self.h as f64);
        let (iu, iv) = (
            (u.floor() as usize).min(self.w - 1),
            (v.floor() as usize).min(self.h - 1),
        );
        let (fu, fv) = (u - iu as f64, v - iv as f64);
        let s = |a: usize, b: usize| self.sat[b * (self.w + 1) + a];
        s(iu, iv) * (1.0 - fu) * (1.0 - fv)
            + s(iu + 1, iv) * fu * (1.0 - fv)
            + s(iu, iv + 1) * (1.0 - fu) * fv
            + s(iu + 1, iv + 1) * fu * fv
    }

    /// Silhouette area (mm^2) inside the rectangle [x0, x1] x [z0, z1] (mm).
    pub fn inter(&self, x0: f64, x1: f64, z0: f64, z1: f64) -> f64 {
        let k = 1.0 / self.mm_per_px;
        let (u0, u1) = (
            (x0 + self.width_mm / 2.0) * k,
            (x1 + self.width_mm / 2.0) * k,
        );
        let (v0, v1) = (z0 * k, z1 * k);
        let px = self.f(u1, v1) - self.f(u0, v1) - self.f(u1, v0) + self.f(u0, v0);
        px * self.mm_per_px * self.mm_per_px
    }

    /// Whether the silhouette covers the point (x, z) (mm).
    pub fn covers(&self, x: f64, z: f64, s: &Silhouette) -> bool {
        let u = ((x + self.width_mm / 2.0) / self.mm_per_px).floor();
        let v = (z / self.mm_per_px).floor();
        if u < 0.0 || v < 0.0 || u >= self.w as f64 || v >= self.h as f64 {
            return false;
        }
        s.at(u as usize, self.h - 1 - v as usize)
    }
}

/// Settings of the search.
#[derive(Clone, Debug, Serialize)]
pub struct FitOptions {
    /// Shares of the inventory's front area the silhouette may take, one scale each.
    pub area_shares: Vec<f64>,
    /// Chains per scale (different seeds).
    pub restarts: usize,
    /// Annealing proposals per chain.
    pub iterations: usize,
    /// x grid of the search (mm).
    pub step_mm: f64,
    /// Static-stability screen: the load of every block must fall this far inside
    /// its support (mm), and every prefix must keep a tipping margin of `tip_margin`
    /// (see [`Screen`]; 0.2 is the "static margin of at least 0.2").
    pub margin_mm: f64,
    pub tip_margin: f64,
    /// ... and the whole load front to back (see [`Screen::tip_whole_y`]).
    pub tip_whole_y: f64,
    /// Thin profiles: only orientations at most this deep (mm, along y, toward the
    /// viewer), so that the isometric picture reads like the silhouette; `None`:
    /// every orientation.
    pub max_depth_mm: Option<f64>,
    /// Only orientations at least this deep (mm): `Some(25.0)` leaves the upright
    /// plate (20 mm) out.
    pub min_depth_mm: Option<f64>,
    /// Blocks thinner than this (mm, along y) carry nothing: an upright 20 mm
    /// plate under a tower topples front to back in the paper's simulator, though
    /// it stands in ours with margin.
    pub min_bearing_depth_mm: f64,
    /// Cylinders stand on the table only and carry nothing: in the paper's
    /// simulator a cylinder on a narrower block, and a beam on a cylinder, slide
    /// off where ours (and a real table) hold them.
    pub cylinders_on_the_table: bool,
    /// Blocks side by side keep at least this gap (mm): the redesign's clearance,
    /// so the robot's placement error never lands a block on its neighbour. Not
    /// even touching is allowed: a touching pair put down 0.5 mm off (the paper's
    /// simulator with jitter, or a robot) lands one block on the other's edge.
    pub min_gap_mm: f64,
    /// The robot: while a block is put down, the gripper (radius `tool_radius_mm`
    /// around the block's centre, clearance included) reaches down to
    /// `tool_reach_mm` above the block's top; no earlier block may stand there.
    /// `None`: no such rule. Defaults: the default workcell's 35 mm gripper body
    /// (the wrist above it 40 mm) plus 2 mm, 60 mm of cup less 2 mm.
    pub tool: Option<ToolClearance>,
    /// Score = IoU - block_cost * blocks: ties go to fewer blocks.
    pub block_cost: f64,
    /// A silhouette whose mirror image overlaps it by at least `symmetric_iou` is
    /// left-right symmetric, and its design should be too: the score loses
    /// `symmetry_weight` times the share of block area without a mirror partner.
    pub symmetric_iou: f64,
    pub symmetry_weight: f64,
    /// The outline matters to a person more than the area does (a bell tapers, a
    /// diamond has a point): the score loses `outline_weight` times the outline
    /// error (see `Target::outline_error`).
    pub outline_weight: f64,
    /// Tallest silhouette tried (mm).
    pub max_height_mm: f64,
    /// Widest silhouette tried (mm).
    pub max_width_mm: f64,
    /// Only orientations whose front width and height are multiples of this (mm):
    /// the block font's 25 mm strokes are built from cubes, posts and bars, never
    /// from a plate that would fill a letter's counters.
    pub grid_mm: Option<f64>,
    pub seed: u64,
}

impl Default for FitOptions {
    fn default() -> FitOptions {
        FitOptions {
            // Large: the more blocks a design has, the more of the silhouette's
            // parts (wheels, legs, a beak) it can show; the small scales that
            // v1 also tried won on IoU with one plate standing for a bus.
            area_shares: vec![0.38, 0.48, 0.60],
            restarts: 2,
            iterations: 120_000,
            step_mm: 2.5,
            margin_mm: 3.0,
            tip_margin: 0.22,
            tip_whole_y: 0.15,
            max_depth_mm: Some(40.0),
            // The upright plate is out: it became the same "slab on stacked bars"
            // in many designs (nothing may rest on it), and the judges said so.
            min_depth_mm: Some(25.0),
            min_bearing_depth_mm: 25.0,
            cylinders_on_the_table: true,
            min_gap_mm: 6.0,
            tool: Some(ToolClearance::default()),
            block_cost: 0.0005,
            symmetric_iou: 0.88,
            symmetry_weight: 0.15,
            outline_weight: 0.6,
            max_height_mm: 320.0,
            max_width_mm: 450.0,
            grid_mm: None,
            seed: 0,
        }
    }
}

/// The part of the robot that reaches down beside a block being put down.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ToolClearance {
    pub tool_radius_mm: f64,
    pub tool_reach_mm: f64,
}

impl Default for ToolClearance {
    fn default() -> ToolClearance {
        ToolClearance {
            tool_radius_mm: 42.0,
            tool_reach_mm: 58.0,
        }
    }
}

/// How one scale did.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleResult {
    pub mm_per_px: f64,
    pub width_mm: f64,
    pub height_mm: f64,
    pub iou: f64,
    pub blocks: usize,
}

/// A fitted design.
#[derive(Clone, Debug, Serialize)]
pub struct Fit {
    pub pieces: Vec<Piece>,
    #[serde(skip)]
    pub kinds: Vec<Kind>,
    pub mm_per_px: f64,
    pub width_mm: f64,
    pub height_mm: f64,
    /// Front-view IoU with the silhouette at the chosen scale.
    pub iou: f64,
    pub scales: Vec<ScaleResult>,
    /// Blocks the physics check removed after the search.
    pub removed_by_physics: usize,
    /// The robustness verdict of the design (blox-equilibrium: a static margin of
    /// at least 0.2 and jittered copies standing, at every prefix).
    pub robustness: Option<Robustness>,
    /// Designs scored by the search.
    pub evaluations: u64,
    pub seconds: f64,
}

/// Why there is no fit.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error(
        "no block of the set can be used (none available, or none with the block font's 25 mm sizes)"
    )]
    NoBlocks,
    #[error("no stable arrangement of the blocks overlaps the silhouette")]
    Nothing,
}

/// The inventory's front area if every block showed its largest face (mm^2).
fn capacity(set: &BlockSet, kinds: &[Kind]) -> f64 {
    set.types
        .iter()
        .enumerate()
        .map(|(ti, t)| {
            let face = kinds
                .iter()
                .filter(|k| k.type_index == ti)
                .map(|k| k.w * k.h)
                .fold(0.0, f64::max);
            face * t.number_available as f64
        })
        .sum()
}

/// The scales (mm per pixel) to try for `s` with this block set.
pub fn scales(s: &Silhouette, set: &BlockSet, kinds: &[Kind], opts: &FitOptions) -> Vec<f64> {
    if let Some(f) = s.fixed_mm_per_px {
        return vec![f];
    }
    let cap = capacity(set, kinds);
    let px = s.area_px().max(1) as f64;
    let mut out: Vec<f64> = Vec::new();
    for share in &opts.area_shares {
        let mut k = (share * cap / px).sqrt();
        k = k
            .min(opts.max_height_mm / s.height as f64)
            .min(opts.max_width_mm / s.width as f64);
        if !out.iter().any(|o| (o - k).abs() < 1e-6 * k) {
            out.push(k);
        }
    }
    out
}

/// Reusable buffers of one evaluation.
#[derive(Default, Clone)]
struct Scratch {
    placed: Vec<Placed>,
    sup: Vec<u16>,
    loads: Loads,
}

/// A chain's problem: silhouette at one scale, kinds, counts.
struct Problem<'a> {
    target: &'a Target,
    /// The silhouette is left-right symmetric (see [`FitOptions::symmetric_iou`]).
    symmetric: bool,
    kinds: &'a [Kind],
    counts: &'a [u32],
    opts: &'a FitOptions,
    x_lo: f64,
    x_hi: f64,
}

impl<'a> Problem<'a> {
    /// The problem at one scale: x ranges over the silhouette's width plus a
    /// quarter of the widest block on each side.
    fn new(
        target: &'a Target,
        symmetric: bool,
        kinds: &'a [Kind],
        counts: &'a [u32],
        opts: &'a FitOptions,
    ) -> Problem<'a> {
        let widest = kinds.iter().map(|k| k.w).fold(0.0, f64::max);
        let half = target.width_mm / 2.0 + widest / 4.0;
        Problem {
            target,
            symmetric,
            kinds,
            counts,
            opts,
            x_lo: -half,
            x_hi: half,
        }
    }

    fn snap(&self, x: f64) -> f64 {
        let s = self.opts.step_mm;
        ((x / s).round() * s).clamp(self.x_lo, self.x_hi)
    }

    /// Places piece `p` on top of `s.placed` (drop) and appends it.
    fn drop_one(&self, s: &mut Scratch, p: Piece) {
        let k = &self.kinds[p.kind as usize];
        let (l, r) = (p.x - k.w / 2.0, p.x + k.w / 2.0);
        let mut bottom = 0.0f64;
        let start = s.sup.len();
        for (j, q) in s.placed.iter().enumerate() {
            if r.min(q.r) - l.max(q.l) <= blox_sim::drop::LANDING_OVERLAP_MM {
                continue;
            }
            if q.top > bottom + 1e-9 {
                bottom = q.top;
                s.sup.truncate(start);
                s.sup.push(j as u16);
            } else if (q.top - bottom).abs() <= 1e-9 {
                s.sup.push(j as u16);
            }
        }
        s.placed.push(Placed {
            l,
            r,
            z0: bottom,
            top: bottom + k.h,
            depth: k.depth,
            cylinder: k.dims.shape() == blox_core::Shape::Cylinder,
            mass: k.mass,
            sup_start: start as u32,
            sup_len: (s.sup.len() - start) as u32,
        });
    }

    /// Drops `pieces`, checks every prefix (the static screen, the robot's
    /// clearance), then the gaps of the whole design, and returns (score, IoU), or
    /// `None` when a rule fails.
    fn evaluate(&self, pieces: &[Piece], s: &mut Scratch) -> Option<(f64, f64)> {
        s.placed.clear();
        s.sup.clear();
        let screen = Screen {
            margin_mm: self.opts.margin_mm,
            tip: self.opts.tip_margin,
            tip_whole_y: self.opts.tip_whole_y,
        };
        let (mut inter, mut area) = (0.0, 0.0);
        for &p in pieces {
            self.drop_one(s, p);
            if !statics::stands(&s.placed, &s.sup, screen, &mut s.loads) {
                return None;
            }
            let (b, earlier) = s.placed.split_last().expect("just placed");
            let sups = &s.sup[b.sup_start as usize..(b.sup_start + b.sup_len) as usize];
            if sups.iter().any(|&q| {
                let q = &earlier[q as usize];
                q.depth < self.opts.min_bearing_depth_mm - 1e-9
                    || (self.opts.cylinders_on_the_table && q.cylinder)
            }) || (self.opts.cylinders_on_the_table && b.cylinder && !sups.is_empty())
            {
                return None;
            }
            let b = *s.placed.last().unwrap();
            if let Some(tool) = self.opts.tool
                && !tool_clear(&s.placed, tool)
            {
                return None;
            }
            inter += self.target.inter(b.l, b.r, b.z0, b.top);
            area += (b.r - b.l) * (b.top - b.z0);
        }
        if !gaps_ok(&s.placed, self.opts.min_gap_mm) {
            return None;
        }
        let iou = inter / (self.target.area_mm2 + area - inter);
        let mut score = iou - self.opts.block_cost * pieces.len() as f64;
        if self.symmetric && area > 0.0 {
            score -= self.opts.symmetry_weight * (1.0 - mirror_share(&s.placed, area));
        }
        if self.opts.outline_weight > 0.0 {
            score -= self.opts.outline_weight * self.target.outline_error(&s.placed);
        }
        Some((score, iou))
    }

    fn used(&self, pieces: &[Piece]) -> Vec<u32> {
        let mut u = vec![0u32; self.counts.len()];
        for p in pieces {
            u[self.kinds[p.kind as usize].type_index] += 1;
        }
        u
    }

    /// Greedy bottom-up: appends the best piece while the score rises. With `rng`,
    /// each step takes one of the eight best improving pieces at random half the time
    /// (a randomised start for the restarts).
    fn greedy(
        &self,
        mut pieces: Vec<Piece>,
        s: &mut Scratch,
        evals: &mut u64,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> Vec<Piece> {
        let mut best_score = if pieces.is_empty() {
            0.0
        } else {
            self.evaluate(&pieces, s).map_or(f64::NEG_INFINITY, |v| v.0)
        };
        let step = self.opts.step_mm;
        loop {
            let used = self.used(&pieces);
            let mut best: Option<(f64, Piece)> = None;
            let mut top: Vec<(f64, Piece)> = Vec::new();
            for (ki, k) in self.kinds.iter().enumerate() {
                if used[k.type_index] >= self.counts[k.type_index] {
                    continue;
                }
                let mut x = self.snap(self.x_lo);
                while x <= self.x_hi + 1e-9 {
                    let p = Piece { kind: ki as u16, x };
                    pieces.push(p);
                    *evals += 1;
                    if let Some((sc, _)) = self.evaluate(&pieces, s) {
                        if best.is_none_or(|(b, _)| sc > b) {
                            best = Some((sc, p));
                        }
                        if rng.is_some() && sc > best_score + 1e-6 {
                            top.push((sc, p));
                        }
                    }
                    pieces.pop();
                    x += step;
                }
            }
            if let Some(r) = rng.as_deref_mut()
                && !top.is_empty()
                && r.random_bool(0.5)
            {
                top.sort_by(|a, b| b.0.total_cmp(&a.0));
                top.truncate(8);
                best = Some(top[r.random_range(0..top.len())]);
            }
            match best {
                Some((sc, p)) if sc > best_score + 1e-6 => {
                    pieces.push(p);
                    best_score = sc;
                }
                _ => return pieces,
            }
        }
    }

    /// A random change of `cur`, respecting the counts; `None` if it cannot be made.
    fn propose(&self, cur: &[Piece], rng: &mut ChaCha8Rng) -> Option<Vec<Piece>> {
        let n = cur.len();
        let mut next = cur.to_vec();
        let step = self.opts.step_mm;
        let avail = |pieces: &[Piece], skip: Option<usize>| -> Vec<u16> {
            let mut used = vec![0u32; self.counts.len()];
            for (i, p) in pieces.iter().enumerate() {
                if Some(i) != skip {
                    used[self.kinds[p.kind as usize].type_index] += 1;
                }
            }
            (0..self.kinds.len() as u16)
                .filter(|&k| {
                    let t = self.kinds[k as usize].type_index;
                    used[t] < self.counts[t]
                })
                .collect()
        };
        let roll: f64 = rng.random();
        if n == 0 || roll < 0.12 {
            // Insert a new piece anywhere in the order.
            let a = avail(cur, None);
            if a.is_empty() {
                return None;
            }
            let kind = a[rng.random_range(0..a.len())];
            let x = if n > 0 && rng.random_bool(0.5) {
                // Next to an existing piece: on it, or beside it.
                let q = cur[rng.random_range(0..n)];
                let (kq, kn) = (&self.kinds[q.kind as usize], &self.kinds[kind as usize]);
                let off = [
                    0.0,
                    (kq.w + kn.w) / 2.0,
                    -(kq.w + kn.w) / 2.0,
                    (kq.w - kn.w) / 2.0,
                    (kn.w - kq.w) / 2.0,
                ];
                q.x + off[rng.random_range(0..off.len())]
            } else {
                rng.random_range(self.x_lo..=self.x_hi)
            };
            let at = rng.random_range(0..=n);
            next.insert(
                at,
                Piece {
                    kind,
                    x: self.snap(x),
                },
            );
            return Some(next);
        }
        let i = rng.random_range(0..n);
        if roll < 0.20 {
            next.remove(i);
        } else if roll < 0.55 {
            let k: i32 = if rng.random_bool(0.7) {
                rng.random_range(1..=4)
            } else {
                rng.random_range(1..=20)
            };
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            next[i].x = self.snap(next[i].x + sign * k as f64 * step);
            if next[i].x == cur[i].x {
                return None;
            }
        } else if roll < 0.72 {
            // Re-orient or change type, keeping the centre or one edge.
            let a = avail(cur, Some(i));
            if a.is_empty() {
                return None;
            }
            let kind = a[rng.random_range(0..a.len())];
            if kind == cur[i].kind {
                return None;
            }
            let (ko, kn) = (
                &self.kinds[cur[i].kind as usize],
                &self.kinds[kind as usize],
            );
            let shift = match rng.random_range(0..3) {
                0 => 0.0,
                1 => (kn.w - ko.w) / 2.0,
                _ => (ko.w - kn.w) / 2.0,
            };
            next[i] = Piece {
                kind,
                x: self.snap(cur[i].x + shift),
            };
        } else if roll < 0.87 {
            // Move one piece elsewhere in the drop order.
            let p = next.remove(i);
            let j = rng.random_range(0..n);
            if j == i {
                return None;
            }
            next.insert(j, p);
        } else if roll < 0.95 {
            // Two pieces change places in x (and so in the picture).
            if n < 2 {
                return None;
            }
            let j = rng.random_range(0..n);
            if j == i {
                return None;
            }
            let (xi, xj) = (next[i].x, next[j].x);
            next[i].x = xj;
            next[j].x = xi;
        } else {
            next[i].x = self.snap(rng.random_range(self.x_lo..=self.x_hi));
        }
        Some(next)
    }

    /// Simulated annealing from `start`; returns the best design seen.
    fn anneal(&self, start: Vec<Piece>, seed: u64, s: &mut Scratch, evals: &mut u64) -> Vec<Piece> {
        let mut rng = seeded(seed);
        let mut cur = start;
        let mut cur_score = self.evaluate(&cur, s).map_or(f64::NEG_INFINITY, |v| v.0);
        let mut best = (cur_score, cur.clone());
        let iters = self.opts.iterations.max(1);
        let (t0, t1): (f64, f64) = (0.04, 0.0003);
        for it in 0..iters {
            let t = t0 * (t1 / t0).powf(it as f64 / iters as f64);
            let Some(cand) = self.propose(&cur, &mut rng) else {
                continue;
            };
            *evals += 1;
            let Some((sc, _)) = self.evaluate(&cand, s) else {
                continue;
            };
            if sc >= cur_score || rng.random::<f64>() < ((sc - cur_score) / t).exp() {
                cur = cand;
                cur_score = sc;
                if sc > best.0 + 1e-12 {
                    best = (sc, cur.clone());
                }
            }
        }
        best.1
    }
}

/// Whether the gripper putting down the last block of `placed` keeps clear of the
/// blocks before it: none reaches higher than `tool_reach_mm` over the new block's
/// top within `tool_radius_mm` of its centre (every block is centred on y = 0).
fn tool_clear(placed: &[Placed], tool: ToolClearance) -> bool {
    let Some((b, earlier)) = placed.split_last() else {
        return true;
    };
    let x = (b.l + b.r) / 2.0;
    let floor = b.top + tool.tool_reach_mm;
    earlier.iter().all(|q| {
        let dx = if x < q.l {
            q.l - x
        } else if x > q.r {
            x - q.r
        } else {
            0.0
        };
        q.top <= floor || dx >= tool.tool_radius_mm
    })
}

/// The share of the blocks' front area that the mirror image (about x = 0) of the
/// design also covers: 1 for a left-right symmetric design.
fn mirror_share(placed: &[Placed], area: f64) -> f64 {
    let mut both = 0.0;
    for a in placed {
        for b in placed {
            let w = a.r.min(-b.l) - a.l.max(-b.r);
            let h = a.top.min(b.top) - a.z0.max(b.z0);
            if w > 0.0 && h > 0.0 {
                both += w * h;
            }
        }
    }
    both / area
}

/// Whether every block keeps `min_gap` from each earlier block it passes on its
/// way down (it ends lower than that block's top, beside it): side by side, or a
/// post put down under the corner of a beam. Closer, a small placement error lands
/// it on the other block.
fn gaps_ok(placed: &[Placed], min_gap: f64) -> bool {
    placed.iter().enumerate().all(|(i, a)| {
        placed[..i]
            .iter()
            .all(|b| a.z0 >= b.top - 0.5 || (a.l - b.r).max(b.l - a.r) >= min_gap - 1e-9)
    })
}

/// The search result of one chain.
struct Chain {
    scale: usize,
    pieces: Vec<Piece>,
    score: f64,
    iou: f64,
    evals: u64,
}

/// Fits the blocks of `set` to `sil` (see the module doc).
pub fn fit(sil: &Silhouette, set: &BlockSet, opts: &FitOptions) -> Result<Fit, FitError> {
    let t0 = Instant::now();
    let mut kinds = kinds(set);
    if let Some(d) = opts.max_depth_mm {
        kinds.retain(|k| k.depth <= d + 1e-9);
    }
    if let Some(d) = opts.min_depth_mm {
        kinds.retain(|k| k.depth >= d - 1e-9);
    }
    if let Some(g) = opts.grid_mm {
        let on = |v: f64| ((v / g).round() * g - v).abs() < 1e-6 && v >= g - 1e-6;
        kinds.retain(|k| on(k.w) && on(k.h));
    }
    if kinds.is_empty() {
        return Err(FitError::NoBlocks);
    }
    let counts: Vec<u32> = set.types.iter().map(|t| t.number_available).collect();
    let symmetric = sil.mirror_iou() >= opts.symmetric_iou;
    let scale_list = scales(sil, set, &kinds, opts);
    let targets: Vec<Target> = scale_list.iter().map(|&k| Target::new(sil, k)).collect();
    let jobs: Vec<(usize, usize)> = (0..targets.len())
        .flat_map(|s| (0..opts.restarts.max(1)).map(move |r| (s, r)))
        .collect();
    let chains: Vec<Chain> = jobs
        .par_iter()
        .map(|&(si, r)| {
            let t = &targets[si];
            let p = Problem::new(t, symmetric, &kinds, &counts, opts);
            let mut s = Scratch::default();
            let mut evals = 0;
            let seed = opts.seed
                ^ (si as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (r as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
            // The first chain of a scale starts from the plain greedy design, the
            // others from randomised ones.
            let mut rng = seeded(seed ^ 0x5151);
            let g = p.greedy(Vec::new(), &mut s, &mut evals, (r > 0).then_some(&mut rng));
            let a = p.anneal(g, seed, &mut s, &mut evals);
            let a = p.greedy(a, &mut s, &mut evals, None);
            let (score, iou) = p.evaluate(&a, &mut s).unwrap_or((f64::NEG_INFINITY, 0.0));
            Chain {
                scale: si,
                pieces: a,
                score,
                iou,
                evals,
            }
        })
        .collect();
    let evaluations = chains.iter().map(|c| c.evals).sum();
    let mut scale_results: Vec<ScaleResult> = targets
        .iter()
        .enumerate()
        .map(|(si, t)| {
            let best = chains
                .iter()
                .filter(|c| c.scale == si)
                .max_by(|a, b| a.score.total_cmp(&b.score));
            ScaleResult {
                mm_per_px: t.mm_per_px,
                width_mm: t.width_mm,
                height_mm: t.height_mm,
                iou: best.map_or(0.0, |c| c.iou),
                blocks: best.map_or(0, |c| c.pieces.len()),
            }
        })
        .collect();
    // Best first; the physics decides, falling back to the next chain if a design
    // loses too much to it.
    let mut order: Vec<&Chain> = chains.iter().filter(|c| !c.pieces.is_empty()).collect();
    order.sort_by(|a, b| b.score.total_cmp(&a.score));
    let params = blox_sim::PhysicsParams::for_blockset(set);
    let ropts = RobustOptions {
        seed: opts.seed,
        ..RobustOptions::default()
    };
    // (pieces, scale, score, blocks removed by the repair, robustness) of the best
    // chain so far.
    type Best = (Vec<Piece>, usize, f64, usize, Option<Robustness>);
    let mut best: Option<Best> = None;
    for c in order.iter().take(3) {
        let t = &targets[c.scale];
        let p = Problem::new(t, symmetric, &kinds, &counts, opts);
        let (pieces, removed, robustness) =
            physics_repair(&p, c.pieces.clone(), set, &params, &ropts);
        let mut s = Scratch::default();
        let score = p
            .evaluate(&pieces, &mut s)
            .map_or(f64::NEG_INFINITY, |v| v.0);
        if best.as_ref().is_none_or(|b| score > b.2) {
            best = Some((pieces, c.scale, score, removed, robustness));
        }
        // Nothing removed: no later chain can beat it.
        if removed == 0 {
            break;
        }
    }
    let Some((pieces, si, _, removed, robustness)) = best.filter(|b| !b.0.is_empty()) else {
        return Err(FitError::Nothing);
    };
    let t = &targets[si];
    let p = Problem::new(t, symmetric, &kinds, &counts, opts);
    let mut s = Scratch::default();
    let iou = p.evaluate(&pieces, &mut s).map_or(0.0, |v| v.1);
    scale_results[si].iou = iou;
    scale_results[si].blocks = pieces.len();
    Ok(Fit {
        pieces,
        kinds: kinds.clone(),
        mm_per_px: t.mm_per_px,
        width_mm: t.width_mm,
        height_mm: t.height_mm,
        iou,
        scales: scale_results,
        removed_by_physics: removed,
        robustness,
        evaluations,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Simulates every prefix and judges its robustness (blox-equilibrium's margins
/// and jittered copies, `ropts`); while a prefix fails, removes the block whose
/// addition broke it, and any later block that then would not stand (statically).
/// Returns the design, how many blocks went, and its robustness verdict.
fn physics_repair(
    p: &Problem,
    mut pieces: Vec<Piece>,
    set: &BlockSet,
    params: &blox_sim::PhysicsParams,
    ropts: &RobustOptions,
) -> (Vec<Piece>, usize, Option<Robustness>) {
    let n0 = pieces.len();
    let mut verdict = None;
    // Each round removes a block, so at most n0 + 1 rounds.
    for _ in 0..=n0 {
        if pieces.is_empty() {
            break;
        }
        let blocks = blocks_of(&pieces, p.kinds, set, None);
        let bad = match blox_equilibrium::check_stability(&blocks, params).first_unstable {
            Some(bad) => bad,
            None => match check_robust(&blocks, params, ropts) {
                Ok(r) if r.robust => {
                    verdict = Some(r);
                    break;
                }
                Ok(r) => r.first_fragile.expect("not robust") - 1,
                // No verdict (the solver failed): keep the simulated design.
                Err(_) => break,
            },
        };
        pieces.remove(bad);
        // Keep only the blocks that still stand statically, in order.
        let mut s = Scratch::default();
        let mut kept: Vec<Piece> = Vec::with_capacity(pieces.len());
        for q in pieces {
            kept.push(q);
            if p.evaluate(&kept, &mut s).is_none() {
                kept.pop();
            }
        }
        pieces = kept;
    }
    let removed = n0 - pieces.len();
    (pieces, removed, verdict)
}

/// Front-view IoU of rectangles `[x0, x1, z0, z1]` (mm, not overlapping) with the
/// silhouette at `mm_per_px`.
pub fn iou_of_rects(sil: &Silhouette, mm_per_px: f64, rects: &[[f64; 4]]) -> f64 {
    let t = Target::new(sil, mm_per_px);
    let (mut i, mut a) = (0.0, 0.0);
    for r in rects {
        i += t.inter(r[0], r[1], r[2], r[3]);
        a += (r[1] - r[0]) * (r[3] - r[2]);
    }
    i / (t.area_mm2 + a - i)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_sil(w: usize, h: usize) -> Silhouette {
        Silhouette {
            width: w,
            height: h,
            mask: vec![true; w * h],
            colors: None,
            fixed_mm_per_px: Some(1.0),
            attribution: crate::icon::Attribution::block_font(),
            label: "box".into(),
        }
    }

    #[test]
    fn kinds_of_the_printed_set() {
        let k = kinds(&BlockSet::printed());
        // cube 1, 25x25x50 3, beam 3, cylinder 1, plate 6, disc 1.
        assert_eq!(k.len(), 15);
        assert!(k.iter().any(|k| k.w == 25.0 && k.h == 100.0));
        assert!(
            k.iter()
                .any(|k| k.w == 20.0 && k.h == 90.0 && k.depth == 70.0)
        );
        let cube = k
            .iter()
            .find(|k| k.type_name.starts_with("small-25x25x25"))
            .unwrap();
        assert!((cube.mass - 0.015625).abs() < 1e-12);
    }

    #[test]
    fn rectangle_integrals_are_exact() {
        let s = square_sil(100, 50);
        let t = Target::new(&s, 2.0); // 200 x 100 mm, x in [-100, 100]
        assert!((t.area_mm2 - 20000.0).abs() < 1e-9);
        assert!((t.inter(-10.0, 10.0, 0.0, 25.0) - 500.0).abs() < 1e-9);
        // Partly outside: only the inside counts.
        assert!((t.inter(90.0, 130.0, 90.0, 130.0) - 100.0).abs() < 1e-9);
        // Sub-pixel edges.
        assert!((t.inter(0.3, 1.7, 0.1, 0.6) - 1.4 * 0.5).abs() < 1e-9);
    }

    fn placed(l: f64, r: f64, z0: f64, top: f64) -> Placed {
        Placed {
            l,
            r,
            z0,
            top,
            depth: 25.0,
            cylinder: false,
            mass: 1.0,
            sup_start: 0,
            sup_len: 0,
        }
    }

    #[test]
    fn side_by_side_blocks_keep_the_redesigns_clearance() {
        let a = placed(-50.0, -25.0, 0.0, 50.0);
        // Touching, 3 mm and 6 mm apart; stacked blocks do not count.
        assert!(!gaps_ok(&[a, placed(-25.0, 0.0, 0.0, 50.0)], 6.0));
        assert!(!gaps_ok(&[a, placed(-22.0, 3.0, 0.0, 50.0)], 6.0));
        assert!(gaps_ok(&[a, placed(-19.0, 6.0, 0.0, 50.0)], 6.0));
        assert!(gaps_ok(&[a, placed(-50.0, -25.0, 50.0, 100.0)], 6.0));
        // A block landing on the other one's height is not beside it.
        assert!(gaps_ok(&[a, placed(-25.0, 0.0, 49.5, 100.0)], 6.0));
        // A post put down under a beam's corner (its top at the beam's bottom)
        // passes the beam on its way down.
        let beam = placed(-100.0, 0.0, 50.0, 75.0);
        assert!(!gaps_ok(&[beam, placed(0.0, 25.0, 0.0, 50.0)], 6.0));
        assert!(gaps_ok(&[beam, placed(6.0, 31.0, 0.0, 50.0)], 6.0));
    }

    #[test]
    fn the_gripper_keeps_clear_of_taller_blocks_beside_the_one_it_puts_down() {
        let tool = ToolClearance::default();
        let tower = placed(-12.5, 12.5, 0.0, 100.0);
        // A cube put down with its centre 30 mm from the tower's face: the body (60
        // mm above the cube's 25 mm top) would reach the tower's top 15 mm lower.
        let near = placed(30.0, 55.0, 0.0, 25.0);
        assert!(!tool_clear(&[tower, near], tool));
        // 42 mm from the face: clear; or a tower no higher than 25 + 58 mm.
        assert!(tool_clear(&[tower, placed(42.0, 67.0, 0.0, 25.0)], tool));
        let low = placed(-12.5, 12.5, 0.0, 83.0);
        assert!(tool_clear(&[low, near], tool));
        // The other order (tower last) is fine: the body is above the cube.
        assert!(tool_clear(&[near, tower], tool));
    }

    #[test]
    fn a_mirrored_layout_covers_all_of_its_area() {
        let a = placed(-50.0, -25.0, 0.0, 50.0);
        let b = placed(25.0, 50.0, 0.0, 50.0);
        let area = 2.0 * 25.0 * 50.0;
        assert!((mirror_share(&[a, b], area) - 1.0).abs() < 1e-12);
        let c = placed(0.0, 25.0, 0.0, 50.0);
        assert!(mirror_share(&[a, c], area) < 1e-12);
        let centred = placed(-12.5, 12.5, 0.0, 25.0);
        assert!((mirror_share(&[centred], 625.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_wall_is_fitted_exactly() {
        // 100 x 50 mm: two beams stacked, or two plates... IoU 1 is reachable.
        let s = square_sil(100, 50);
        let f = fit(&s, &BlockSet::printed(), &FitOptions::default()).unwrap();
        assert!(
            f.iou > 0.97,
            "{} {:?} {:?}",
            f.iou,
            f.pieces,
            f.pieces
                .iter()
                .map(|p| (f.kinds[p.kind as usize].w, f.kinds[p.kind as usize].h))
                .collect::<Vec<_>>()
        );
    }
}
