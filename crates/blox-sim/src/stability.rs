//! Per-prefix stability: after each block is added, is the whole structure still
//! standing? Every block of every prefix is checked (the official release checked
//! only the newest one and missed blocks that were knocked over).
//!
//! Each prefix is simulated in a fresh world, as the paper does; prefixes are
//! independent, so they run in parallel.

use crate::world::{BlockPose, BlockWorld, PhysicsParams};
use blox_core::Block;
use rayon::prelude::*;
use serde::Serialize;

/// How one block moved during a prefix's simulation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockMotion {
    pub index: usize,
    pub name: String,
    /// Displacement of the centre (mm), after minus before.
    pub displacement_mm: [f64; 3],
    /// Length of the displacement (mm).
    pub distance_mm: f64,
    /// Geodesic rotation angle (rad).
    pub rotation_rad: f64,
    /// Where it ended (mm) and its final yaw (deg) and tilt from upright (deg).
    pub final_position_mm: [f64; 3],
    pub final_yaw_deg: f64,
    pub final_tilt_deg: f64,
    /// The whole final pose (rotation included), e.g. to draw what happened.
    #[serde(skip)]
    pub final_pose: BlockPose,
}

/// Which check decided a prefix's verdict.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Decider {
    /// The paper's simulation: 500 steps, the motions measured.
    #[default]
    Dynamic,
    /// Static equilibrium, clearly in or out of balance (blox-equilibrium's hybrid
    /// verdict): nothing simulated, so the motions are zero.
    Equilibrium,
}

/// Verdict on one prefix (the first `n` blocks).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PrefixReport {
    pub n: usize,
    pub stable: bool,
    /// What decided `stable`.
    pub method: Decider,
    /// Largest displacement (mm) and rotation (rad) of any block of the prefix.
    pub max_disp_mm: f64,
    pub max_rot_rad: f64,
    /// The block that moved most relative to the thresholds: name, index, and its
    /// displacement vector (mm) and rotation (rad).
    pub worst_block: String,
    pub worst_block_index: usize,
    pub displacement_mm: [f64; 3],
    pub rotation_rad: f64,
    /// Every block's motion in this prefix (not in the short JSON form).
    #[serde(skip)]
    pub motions: Vec<BlockMotion>,
}

impl PrefixReport {
    /// The motion of the worst block.
    pub fn worst(&self) -> &BlockMotion {
        &self.motions[self.worst_block_index]
    }
}

/// Stability of every prefix of a dropped design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StabilityReport {
    pub stable: bool,
    /// Index of the block whose addition first made the structure unstable.
    pub first_unstable: Option<usize>,
    pub prefixes: Vec<PrefixReport>,
}

impl StabilityReport {
    pub fn first_unstable_prefix(&self) -> Option<&PrefixReport> {
        self.first_unstable.map(|i| &self.prefixes[i])
    }
}

/// Simulates the given blocks (already dropped: `position.z` set) for `params.steps`
/// and measures how every block moved.
pub fn simulate_blocks(blocks: &[Block], params: &PhysicsParams) -> Vec<BlockMotion> {
    let mut world = world_of(blocks, params);
    world.run(params.steps);
    let start: Vec<BlockPose> = blocks.iter().map(BlockPose::of).collect();
    motions_from(blocks, &start, &world)
}

/// How a block moved from `start` to `end`.
pub fn motion(index: usize, b: &Block, start: &BlockPose, end: &BlockPose) -> BlockMotion {
    let d = [
        end.position_mm[0] - start.position_mm[0],
        end.position_mm[1] - start.position_mm[1],
        end.position_mm[2] - start.position_mm[2],
    ];
    let up = end.rotation * glam::DVec3::Z;
    BlockMotion {
        index,
        name: b.name.clone(),
        displacement_mm: d,
        distance_mm: start.distance_mm(end),
        rotation_rad: start.angle_to(end),
        final_position_mm: end.position_mm,
        final_yaw_deg: end.yaw_deg(),
        final_tilt_deg: up.z.clamp(-1.0, 1.0).acos().to_degrees(),
        final_pose: *end,
    }
}

/// Summarises the motions of one prefix against the thresholds.
pub fn judge(n: usize, motions: Vec<BlockMotion>, params: &PhysicsParams) -> PrefixReport {
    let badness = |m: &BlockMotion| {
        (m.distance_mm / params.max_displacement_mm).max(m.rotation_rad / params.max_rotation_rad)
    };
    let worst = motions
        .iter()
        .max_by(|a, b| badness(a).total_cmp(&badness(b)))
        .expect("a prefix has at least one block");
    let max_disp_mm = motions.iter().map(|m| m.distance_mm).fold(0.0, f64::max);
    let max_rot_rad = motions.iter().map(|m| m.rotation_rad).fold(0.0, f64::max);
    PrefixReport {
        n,
        method: Decider::Dynamic,
        stable: max_disp_mm <= params.max_displacement_mm && max_rot_rad <= params.max_rotation_rad,
        max_disp_mm,
        max_rot_rad,
        worst_block: worst.name.clone(),
        worst_block_index: worst.index,
        displacement_mm: worst.displacement_mm,
        rotation_rad: worst.rotation_rad,
        motions,
    }
}

/// The report of a prefix whose verdict was decided without simulating it: every
/// block where it was placed (no motion), `worst` the block that decided (e.g. the
/// one that cannot be balanced).
pub fn unsimulated(n: usize, blocks: &[Block], stable: bool, worst: usize) -> PrefixReport {
    let motions: Vec<BlockMotion> = blocks[..n]
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let p = BlockPose::of(b);
            motion(i, b, &p, &p)
        })
        .collect();
    let worst = worst.min(n - 1);
    PrefixReport {
        n,
        stable,
        method: Decider::Equilibrium,
        max_disp_mm: 0.0,
        max_rot_rad: 0.0,
        worst_block: blocks[worst].name.clone(),
        worst_block_index: worst,
        displacement_mm: [0.0; 3],
        rotation_rad: 0.0,
        motions,
    }
}

/// A report from per-prefix verdicts (in order, prefix 1 first).
pub fn report_of(prefixes: Vec<PrefixReport>) -> StabilityReport {
    let first_unstable = prefixes.iter().position(|p| !p.stable);
    StabilityReport {
        stable: first_unstable.is_none(),
        first_unstable,
        prefixes,
    }
}

/// Checks every prefix of a dropped design (blocks in drop order, `position.z` set).
pub fn check_prefixes(blocks: &[Block], params: &PhysicsParams) -> StabilityReport {
    let prefixes: Vec<PrefixReport> = (1..=blocks.len())
        .into_par_iter()
        .map(|n| judge(n, simulate_blocks(&blocks[..n], params), params))
        .collect();
    report_of(prefixes)
}

/// A block that has moved this many times the threshold is taken as fallen: it does
/// not come back within the rest of the run (checked over the fixtures in the tests).
pub const FALLEN_FACTOR: f64 = 3.0;

/// How often (steps) the early exits look at the world.
pub const CHECK_EVERY: u32 = 10;

/// No verdict of "at rest" before this many steps.
pub const REST_MIN_STEPS: u32 = 60;
/// At rest when no block moved more than this (mm, rad) in each of the last
/// [`REST_WINDOWS`] check intervals of [`CHECK_EVERY`] steps. Resting stacks jitter by
/// 2e-5 to 3e-4 mm and 1e-6 to 2e-5 rad per 10 steps in rapier's f32 (a cylinder on
/// the frictionless-spin ground can keep a slow spin); a block that slides or tips
/// fast enough to pass 10 mm within the 500 steps moves far more. Even a steady drift
/// at these limits for all 50 intervals of a run stays within 0.1 mm and 0.005 rad.
pub const REST_STILL_MM: f64 = 2e-3;
pub const REST_STILL_RAD: f64 = 1e-4;
pub const REST_WINDOWS: u32 = 4;
/// A verdict of "at rest" also needs every block within this fraction of the thresholds.
pub const SETTLE_MARGIN: f64 = 0.2;

/// [`simulate_until_settled`] runs the paper's setting for this many steps (the
/// impact of blocks spawned together, where every fall of the labelled fixtures
/// that the paper's simulator sees has begun), then gives the solver
/// [`SETTLE_SOLVER_ITERATIONS`] per step.
///
/// Why: with rapier's 4 iterations a structure on a near edge can rock in a limit
/// cycle of the under-converged solver (0.1-1 mm per 10 steps for all 500 steps, on
/// towers that PyBullet's 50 iterations bring to rest), so it never reads as at rest
/// and costs the full run. With 8 iterations the same prefixes come to rest within
/// about 100 steps at the displacement they had (random_1_017 prefix 6: 0.37 mm).
/// From the start, 8 iterations would hold up one clear fall (random_1_025 prefix 8,
/// unstable in all five PyBullet settings); switching after this many steps gives
/// the verdict of the paper's setting on all 1776 prefixes of the labelled fixtures
/// and two jittered copies of each (docs/equilibrium.md, "The band's simulation").
pub const SETTLE_AFTER_STEPS: u32 = 100;
/// Solver iterations of [`simulate_until_settled`] after [`SETTLE_AFTER_STEPS`].
pub const SETTLE_SOLVER_ITERATIONS: usize = 8;

/// Whether any block moved more than the rest limits between two snapshots.
pub fn moving(a: &[BlockPose], b: &[BlockPose]) -> bool {
    a.iter()
        .zip(b)
        .any(|(p, q)| p.distance_mm(q) > REST_STILL_MM || p.angle_to(q) > REST_STILL_RAD)
}

/// The verdict of [`check_prefixes`] for one set of blocks, without the report: stops
/// as soon as a block has clearly fallen, which makes unstable cases (most probes of
/// Phase II) several times cheaper. Stable cases cost a full run.
pub fn stands(blocks: &[Block], params: &PhysicsParams) -> bool {
    judge(blocks.len(), simulate_until_fallen(blocks, params), params).stable
}

/// [`simulate_blocks`], stopped as soon as a block has clearly fallen (moved
/// [`FALLEN_FACTOR`] times a threshold): the verdict of a full run, with the motions
/// of that moment for a prefix that fell.
pub fn simulate_until_fallen(blocks: &[Block], params: &PhysicsParams) -> Vec<BlockMotion> {
    simulate_with_exits(blocks, params, false).0
}

/// The verdict of [`stands`] for less: the simulation of the hybrid verdict's band
/// and of Phase II's probes. It stops once a block has clearly fallen (as
/// [`simulate_until_fallen`]) or once every block is at rest well inside the
/// thresholds (still for [`REST_WINDOWS`] checks, within [`SETTLE_MARGIN`] of them),
/// and after [`SETTLE_AFTER_STEPS`] it solves each step with
/// [`SETTLE_SOLVER_ITERATIONS`] so that a structure rocking only in the solver's limit
/// cycle comes to rest. Returns the motions at the stop and the steps run.
pub fn simulate_until_settled(blocks: &[Block], params: &PhysicsParams) -> (Vec<BlockMotion>, u32) {
    simulate_with_exits(blocks, params, true)
}

/// The run of [`simulate_until_fallen`] and, with `settle`, of
/// [`simulate_until_settled`]: the motions at the stop and the steps run.
fn simulate_with_exits(
    blocks: &[Block],
    params: &PhysicsParams,
    settle: bool,
) -> (Vec<BlockMotion>, u32) {
    let mut world = world_of(blocks, params);
    let start: Vec<BlockPose> = blocks.iter().map(BlockPose::of).collect();
    let (dmax, rmax) = (params.max_displacement_mm, params.max_rotation_rad);
    let mut prev = world.poses();
    let (mut still, mut done) = (0, 0);
    while done < params.steps {
        if settle && done >= SETTLE_AFTER_STEPS {
            world.set_solver_iterations(SETTLE_SOLVER_ITERATIONS.max(params.solver_iterations));
        }
        let n = CHECK_EVERY.min(params.steps - done);
        world.run(n);
        done += n;
        let now = world.poses();
        let worst = start
            .iter()
            .zip(&now)
            .map(|(s, p)| (s.distance_mm(p) / dmax).max(s.angle_to(p) / rmax))
            .fold(0.0, f64::max);
        if worst > FALLEN_FACTOR {
            break;
        }
        if settle {
            still = if moving(&now, &prev) || worst > SETTLE_MARGIN {
                0
            } else {
                still + 1
            };
            if still >= REST_WINDOWS && done >= REST_MIN_STEPS {
                break;
            }
            prev = now;
        }
    }
    (motions_from(blocks, &start, &world), done)
}

/// A world holding `blocks` at their design poses.
fn world_of(blocks: &[Block], params: &PhysicsParams) -> BlockWorld {
    let mut world = BlockWorld::new(params);
    for b in blocks {
        world.add_block(b);
    }
    world
}

/// How every block moved from `start` to where it is in `world`.
fn motions_from(blocks: &[Block], start: &[BlockPose], world: &BlockWorld) -> Vec<BlockMotion> {
    blocks
        .iter()
        .enumerate()
        .map(|(i, b)| motion(i, b, &start[i], &world.pose(i)))
        .collect()
}
