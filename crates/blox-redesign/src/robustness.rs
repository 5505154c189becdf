//! Simulated construction under placement noise: the paper's constructability metrics
//! (% of blocks correct when placed, % correct in the end state, % of trials fully
//! completed) measured by Monte-Carlo trials in the physics world.
//!
//! A trial builds the design block by block in one world. Each block's planned x and
//! y get Gaussian noise (sigma `noise_mm`), its yaw Gaussian noise (`yaw_noise_deg`);
//! it is put down on what is actually built so far: just above the highest point of
//! any current block under its footprint (exact footprints of blocks still upright,
//! bounding boxes of tilted ones), `clearance_mm` up so it never starts exactly
//! touching, then the world runs `settle_steps` and the block is judged against its
//! PLANNED pose (planned x, y, dropped z, yaw): correct if within the stability
//! thresholds (10 mm, 0.1 rad). After the last block and `final_steps` more, every
//! block is judged again (end state); a trial is complete when all are correct.
//!
//! Trial k draws its noise from ChaCha8 seeded with `seed`, stream k, so the report
//! depends on the seed only, never on threads.

use crate::params::{ParamError, RobustnessParams, validate_blocks};
use crate::probe::run_until_rest;
use blox_core::rng::{ChaCha8Rng, seeded_stream};
use blox_core::{Block, Design, Dimensions};
use blox_sim::drop::LANDING_OVERLAP_MM;
use blox_sim::footprint::{Footprint, overlap_depth};
use blox_sim::{BlockPose, BlockWorld, PhysicsParams, drop_blocks};
use glam::{DQuat, DVec3};
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::Serialize;

/// One block of one trial.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlacementRecord {
    /// Noise added to x, y (mm) and yaw (deg).
    pub noise: [f64; 3],
    /// Centre height (mm) it was put down at.
    pub put_down_z_mm: f64,
    /// Right after placement (settled): correct, and its distance (mm) and rotation
    /// (rad) from the planned pose.
    pub placed_correct: bool,
    pub placed_error_mm: f64,
    pub placed_error_rad: f64,
    /// At the end of the trial.
    pub end_correct: bool,
    pub end_error_mm: f64,
    pub end_error_rad: f64,
}

/// One trial.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialRecord {
    pub trial: u32,
    pub completed: bool,
    pub placed_correct: usize,
    pub end_correct: usize,
    /// The first block that was not correct when placed.
    pub first_misplaced: Option<usize>,
    pub blocks: Vec<PlacementRecord>,
}

/// Per block, over the trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockRobustness {
    pub index: usize,
    pub name: String,
    pub placed_correct_pct: f64,
    pub end_state_pct: f64,
}

/// The constructability of a design under placement noise.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobustnessReport {
    pub name: Option<String>,
    pub seed: u64,
    pub params: RobustnessParams,
    pub physics: PhysicsParams,
    pub blocks: usize,
    /// % of all placements (trials x blocks) correct right after placement.
    pub placed_correct_pct: f64,
    /// % of blocks correct at the end of their trial.
    pub end_state_pct: f64,
    /// % of trials with every block correct at the end.
    pub completion_pct: f64,
    pub per_block: Vec<BlockRobustness>,
    pub trials: Vec<TrialRecord>,
}

/// Runs the trials (in parallel; deterministic for a seed).
pub fn robustness(
    design: &Design,
    params: &RobustnessParams,
    physics: &PhysicsParams,
) -> Result<RobustnessReport, ParamError> {
    params.validate()?;
    validate_blocks(&design.blocks)?;
    if design.blocks.is_empty() {
        return Err(ParamError::new("the design has no blocks"));
    }
    let mut plan = design.blocks.clone();
    drop_blocks(&mut plan);
    let trials: Vec<TrialRecord> = (0..params.trials)
        .into_par_iter()
        .map(|k| trial(&plan, params, physics, k))
        .collect();
    let n = plan.len();
    let t = trials.len() as f64;
    let pct = |count: usize, of: f64| 100.0 * count as f64 / of;
    let per_block = plan
        .iter()
        .enumerate()
        .map(|(i, b)| BlockRobustness {
            index: i,
            name: b.name.clone(),
            placed_correct_pct: pct(
                trials.iter().filter(|r| r.blocks[i].placed_correct).count(),
                t,
            ),
            end_state_pct: pct(trials.iter().filter(|r| r.blocks[i].end_correct).count(), t),
        })
        .collect();
    Ok(RobustnessReport {
        name: design.name.clone(),
        seed: params.seed,
        params: params.clone(),
        physics: physics.clone(),
        blocks: n,
        placed_correct_pct: pct(trials.iter().map(|r| r.placed_correct).sum(), t * n as f64),
        end_state_pct: pct(trials.iter().map(|r| r.end_correct).sum(), t * n as f64),
        completion_pct: pct(trials.iter().filter(|r| r.completed).count(), t),
        per_block,
        trials,
    })
}

/// The noise stream of trial `k`.
pub fn trial_rng(seed: u64, k: u32) -> ChaCha8Rng {
    seeded_stream(seed, k as u64)
}

/// One simulated construction of the dropped `plan`.
pub fn trial(
    plan: &[Block],
    params: &RobustnessParams,
    physics: &PhysicsParams,
    k: u32,
) -> TrialRecord {
    let mut rng = trial_rng(params.seed, k);
    let mut world = BlockWorld::new(physics);
    let mut placed: Vec<Block> = Vec::with_capacity(plan.len());
    let mut records: Vec<PlacementRecord> = Vec::with_capacity(plan.len());
    let upright_tilt = params.upright_tilt_deg.to_radians();
    for (j, b) in plan.iter().enumerate() {
        let nx: f64 = rng.sample::<f64, _>(StandardNormal) * params.noise_mm;
        let ny: f64 = rng.sample::<f64, _>(StandardNormal) * params.noise_mm;
        let nyaw: f64 = rng.sample::<f64, _>(StandardNormal) * params.yaw_noise_deg;
        let mut put = b.clone();
        put.position.x += nx;
        put.position.y += ny;
        put.yaw += nyaw;
        let poses = world.poses();
        let base = support_height(&placed, &poses, &put, upright_tilt);
        let z = base + b.dimensions.height() / 2.0 + params.clearance_mm;
        put.position.z = Some(z);
        world.add_block_at(&put, &BlockPose::of(&put), physics.material_of(b));
        placed.push(put);
        settle(&mut world, params.settle_steps, params.rest_exit);
        let (e_mm, e_rad) = error(b, &world.pose(j));
        records.push(PlacementRecord {
            noise: [nx, ny, nyaw],
            put_down_z_mm: z,
            placed_correct: correct(e_mm, e_rad, physics),
            placed_error_mm: e_mm,
            placed_error_rad: e_rad,
            end_correct: false,
            end_error_mm: 0.0,
            end_error_rad: 0.0,
        });
    }
    settle(&mut world, params.final_steps, params.rest_exit);
    for (j, (b, r)) in plan.iter().zip(records.iter_mut()).enumerate() {
        let (e_mm, e_rad) = error(b, &world.pose(j));
        r.end_correct = correct(e_mm, e_rad, physics);
        r.end_error_mm = e_mm;
        r.end_error_rad = e_rad;
    }
    let placed_correct = records.iter().filter(|r| r.placed_correct).count();
    let end_correct = records.iter().filter(|r| r.end_correct).count();
    TrialRecord {
        trial: k,
        completed: end_correct == plan.len(),
        placed_correct,
        end_correct,
        first_misplaced: records.iter().position(|r| !r.placed_correct),
        blocks: records,
    }
}

fn settle(world: &mut BlockWorld, steps: u32, rest_exit: bool) {
    if rest_exit {
        run_until_rest(world, steps);
    } else {
        world.run(steps);
    }
}

fn correct(e_mm: f64, e_rad: f64, physics: &PhysicsParams) -> bool {
    e_mm <= physics.max_displacement_mm && e_rad <= physics.max_rotation_rad
}

/// Distance (mm) and rotation (rad) of a block's pose from its planned pose. A
/// cylinder's turn about its own axis changes nothing, so only its tilt counts.
pub fn error(plan: &Block, pose: &BlockPose) -> (f64, f64) {
    let want = BlockPose::of(plan);
    let d = want.distance_mm(pose);
    let r = match plan.dimensions {
        Dimensions::Cylinder { .. } => {
            let up = pose.rotation * DVec3::Z;
            up.z.clamp(-1.0, 1.0).acos()
        }
        Dimensions::Cuboid { .. } => want.angle_to(pose),
    };
    (d, r)
}

/// Half extents (mm) of a block's world bounding box at a rotation.
fn aabb_half(b: &Block, q: DQuat) -> DVec3 {
    match b.dimensions {
        Dimensions::Cuboid { x, y, z } => {
            let m = glam::DMat3::from_quat(q);
            let h = DVec3::new(x / 2.0, y / 2.0, z / 2.0);
            DVec3::new(
                m.row(0).abs().dot(h),
                m.row(1).abs().dot(h),
                m.row(2).abs().dot(h),
            )
        }
        Dimensions::Cylinder { radius, height } => {
            let a = q * DVec3::Z;
            let e = |c: f64| height / 2.0 * c.abs() + radius * (1.0 - c * c).max(0.0).sqrt();
            DVec3::new(e(a.x), e(a.y), e(a.z))
        }
    }
}

/// Height (mm) of the highest point of the current blocks under `new`'s footprint
/// (0: the ground). Upright blocks use their exact footprint, tilted ones their
/// bounding box; the top is the bounding box's, exact for upright blocks.
pub fn support_height(
    placed: &[Block],
    poses: &[BlockPose],
    new: &Block,
    upright_tilt_rad: f64,
) -> f64 {
    let f = Footprint::of(new);
    let mut top = 0.0f64;
    for (b, p) in placed.iter().zip(poses) {
        let h = aabb_half(b, p.rotation);
        let up = p.rotation * DVec3::Z;
        let tilt = up.z.clamp(-1.0, 1.0).acos();
        let c = [p.position_mm[0], p.position_mm[1]];
        let g = if tilt < upright_tilt_rad {
            let mut cur = b.clone();
            cur.position.x = c[0];
            cur.position.y = c[1];
            cur.yaw = p.yaw_deg();
            Footprint::of(&cur)
        } else {
            Footprint::Rect {
                c,
                half: [h.x, h.y],
                yaw: 0.0,
            }
        };
        if overlap_depth(&f, &g) > LANDING_OVERLAP_MM {
            top = top.max(p.position_mm[2] + h.z);
        }
    }
    top
}
