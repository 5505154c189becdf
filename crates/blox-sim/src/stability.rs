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
    let mut world = BlockWorld::new(params);
    for b in blocks {
        world.add_block(b);
    }
    world.run(params.steps);
    blocks
        .iter()
        .enumerate()
        .map(|(i, b)| motion(i, b, &BlockPose::of(b), &world.pose(i)))
        .collect()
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
const FALLEN_FACTOR: f64 = 3.0;

/// How often (steps) [`stands`] looks for fallen blocks.
const FALLEN_CHECK_EVERY: u32 = 10;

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
    let mut world = BlockWorld::new(params);
    for b in blocks {
        world.add_block(b);
    }
    let start: Vec<BlockPose> = blocks.iter().map(BlockPose::of).collect();
    let fallen = |world: &BlockWorld| {
        start.iter().enumerate().any(|(i, s)| {
            let p = world.pose(i);
            s.distance_mm(&p) > FALLEN_FACTOR * params.max_displacement_mm
                || s.angle_to(&p) > FALLEN_FACTOR * params.max_rotation_rad
        })
    };
    let mut done = 0;
    while done < params.steps {
        let n = FALLEN_CHECK_EVERY.min(params.steps - done);
        world.run(n);
        done += n;
        if fallen(&world) {
            break;
        }
    }
    blocks
        .iter()
        .enumerate()
        .map(|(i, b)| motion(i, b, &start[i], &world.pose(i)))
        .collect()
}
