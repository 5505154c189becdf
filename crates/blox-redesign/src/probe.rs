//! Stability probes of sampled positions: which blocks a probe must simulate, the
//! verdict (the paper's 500-step check, with early exits), and a memo so that a
//! configuration is never simulated twice.
//!
//! A probe of block `i` at a sampled position simulates block `i` together with the
//! blocks of its own prefix (0..=i) that it is connected to through contacts (its
//! connected component, contacts within [`CONTACT_MM`]): blocks of the prefix that
//! touch nothing connected to block `i` cannot be disturbed by it and are left out, and
//! a block that touches nothing stands on the flat ground without simulation.

use crate::params::ProbeMode;
use blox_core::Block;
use blox_equilibrium::Band;
use blox_sim::query::{aabb_gap_mm, surface_distance};
use blox_sim::{BlockPose, BlockWorld, PhysicsParams, stands};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// Blocks closer than this (mm) are taken as in contact when building a component.
pub const CONTACT_MM: f64 = 0.5;

/// Exact identity of a simulated configuration: block index, position and yaw bits.
type Key = Vec<u64>;

/// Counts of how probe verdicts were obtained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ProbeStats {
    /// Configurations simulated.
    pub simulated: u64,
    /// Verdicts taken from the memo (the same configuration seen before).
    pub memo_hits: u64,
    /// Verdicts without simulation (a lone block on the ground).
    pub lone_blocks: u64,
    /// Simulated steps, over all configurations.
    pub steps: u64,
}

/// Adjacency among the fixed blocks `0..i` of a prefix (computed once per visit).
pub struct Contacts {
    adj: Vec<Vec<usize>>,
}

impl Contacts {
    pub fn of(blocks: &[Block]) -> Contacts {
        let n = blocks.len();
        let mut adj = vec![Vec::new(); n];
        for a in 0..n {
            for b in a + 1..n {
                if touching(&blocks[a], &blocks[b]) {
                    adj[a].push(b);
                    adj[b].push(a);
                }
            }
        }
        Contacts { adj }
    }
}

fn touching(a: &Block, b: &Block) -> bool {
    aabb_gap_mm(a, b) <= CONTACT_MM && surface_distance(a, b) <= CONTACT_MM
}

/// The blocks of `fixed` (the prefix before the probed block) connected to `probe`
/// through contacts, in drop order, with `probe` (design index `index`) last: the
/// configuration a probe simulates.
pub fn component(fixed: &[Block], contacts: &Contacts, probe: &Block, index: usize) -> Probe {
    let n = fixed.len();
    let mut inside = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&j| touching(&fixed[j], probe)).collect();
    for &j in &stack {
        inside[j] = true;
    }
    while let Some(j) = stack.pop() {
        for &k in &contacts.adj[j] {
            if !inside[k] {
                inside[k] = true;
                stack.push(k);
            }
        }
    }
    let mut indices: Vec<usize> = (0..n).filter(|&j| inside[j]).collect();
    let mut blocks: Vec<Block> = indices.iter().map(|&j| fixed[j].clone()).collect();
    blocks.push(probe.clone());
    indices.push(index);
    Probe { blocks, indices }
}

fn key_of(blocks: &[Block], indices: &[usize]) -> Key {
    let mut k = Vec::with_capacity(blocks.len() * 5);
    for (b, &i) in blocks.iter().zip(indices) {
        k.push(i as u64);
        k.push(b.position.x.to_bits());
        k.push(b.position.y.to_bits());
        k.push(b.z().to_bits());
        k.push(b.yaw.to_bits());
    }
    k
}

/// Memoised probe verdicts for one redesign run.
pub struct Prober {
    pub physics: PhysicsParams,
    pub mode: ProbeMode,
    memo: HashMap<Key, bool>,
    pub stats: ProbeStats,
}

/// One probe: the configuration to simulate and the design indices of its blocks.
pub struct Probe {
    pub blocks: Vec<Block>,
    pub indices: Vec<usize>,
}

impl Prober {
    pub fn new(physics: &PhysicsParams, mode: ProbeMode) -> Prober {
        Prober {
            physics: physics.clone(),
            mode,
            memo: HashMap::new(),
            stats: ProbeStats::default(),
        }
    }

    /// Verdicts for many probes: lone blocks stand, known configurations come from the
    /// memo, the rest are simulated in parallel (each distinct configuration once).
    pub fn verdicts(&mut self, probes: &[Probe]) -> Vec<bool> {
        let keys: Vec<Key> = probes
            .iter()
            .map(|p| key_of(&p.blocks, &p.indices))
            .collect();
        let mut todo: Vec<usize> = Vec::new();
        let mut queued: HashMap<&Key, ()> = HashMap::new();
        for (i, p) in probes.iter().enumerate() {
            if p.blocks.len() == 1 || self.memo.contains_key(&keys[i]) {
                continue;
            }
            if queued.insert(&keys[i], ()).is_none() {
                todo.push(i);
            }
        }
        let steps = AtomicU64::new(0);
        let (physics, mode) = (&self.physics, self.mode);
        let fresh: Vec<(usize, bool)> = todo
            .par_iter()
            .map(|&i| {
                let (ok, n) = verdict(&probes[i].blocks, physics, mode);
                steps.fetch_add(n as u64 * probes[i].blocks.len() as u64, Ordering::Relaxed);
                (i, ok)
            })
            .collect();
        self.stats.simulated += fresh.len() as u64;
        self.stats.steps += steps.into_inner();
        for (i, ok) in fresh {
            self.memo.insert(keys[i].clone(), ok);
        }
        let mut simulated_now = vec![false; probes.len()];
        for &i in &todo {
            simulated_now[i] = true;
        }
        let mut out = Vec::with_capacity(probes.len());
        for (i, p) in probes.iter().enumerate() {
            if p.blocks.len() == 1 {
                self.stats.lone_blocks += 1;
                out.push(true);
            } else {
                if !simulated_now[i] {
                    self.stats.memo_hits += 1;
                }
                out.push(self.memo[&keys[i]]);
            }
        }
        out
    }
}

/// A block that has moved this many times a threshold has fallen (as in blox-sim).
const FALLEN_FACTOR: f64 = 3.0;
/// How often (steps) the early exits look at the world.
pub const CHECK_EVERY: u32 = 10;
/// No verdict of "at rest" before this many steps.
pub const REST_MIN_STEPS: u32 = 60;
/// At rest when no block moved more than this (mm, rad) in each of the last
/// [`REST_WINDOWS`] check intervals of [`CHECK_EVERY`] steps. Resting stacks jitter by
/// 2e-5 to 3e-4 mm per 10 steps in rapier's f32; a block that slides or tips fast
/// enough to pass 10 mm within the 500 steps moves far more.
pub const REST_STILL_MM: f64 = 2e-3;
pub const REST_STILL_RAD: f64 = 2e-5;
pub const REST_WINDOWS: u32 = 4;
/// `Settle` verdicts also need every block within this fraction of the thresholds.
const SETTLE_MARGIN: f64 = 0.2;

/// The stability verdict of one configuration (every block of it checked), and the
/// steps it took.
pub fn verdict(blocks: &[Block], physics: &PhysicsParams, mode: ProbeMode) -> (bool, u32) {
    match mode {
        ProbeMode::Stands => (stands(blocks, physics), physics.steps),
        ProbeMode::Settle => settle_verdict(blocks, physics),
        // Only the optimiser-free tests: a full program per unstable sample costs
        // more than its early-exit simulation.
        ProbeMode::Hybrid => {
            let band = Band::CALIBRATED;
            match blox_equilibrium::optimiser_free_verdict(
                blocks,
                physics,
                band.tilt,
                band.residual,
            ) {
                Some(stable) => (stable, 0),
                None => settle_verdict(blocks, physics),
            }
        }
    }
}

/// Whether any block moved more than the rest limits between two snapshots.
pub fn moving(a: &[BlockPose], b: &[BlockPose]) -> bool {
    a.iter()
        .zip(b)
        .any(|(p, q)| p.distance_mm(q) > REST_STILL_MM || p.angle_to(q) > REST_STILL_RAD)
}

/// Runs `world` for at most `max_steps`, stopping once it is at rest (see
/// [`REST_STILL_MM`]); returns the steps run.
pub fn run_until_rest(world: &mut BlockWorld, max_steps: u32) -> u32 {
    let mut prev = world.poses();
    let (mut still, mut done) = (0, 0);
    while done < max_steps {
        let n = CHECK_EVERY.min(max_steps - done);
        world.run(n);
        done += n;
        let now = world.poses();
        still = if moving(&now, &prev) { 0 } else { still + 1 };
        if still >= REST_WINDOWS && done >= REST_MIN_STEPS {
            break;
        }
        prev = now;
    }
    done
}

/// [`blox_sim::stands`] plus an exit once the configuration is at rest well inside
/// the thresholds.
pub fn settle_verdict(blocks: &[Block], physics: &PhysicsParams) -> (bool, u32) {
    let mut world = BlockWorld::new(physics);
    for b in blocks {
        world.add_block(b);
    }
    let start: Vec<BlockPose> = blocks.iter().map(BlockPose::of).collect();
    let (dmax, rmax) = (physics.max_displacement_mm, physics.max_rotation_rad);
    let mut prev = world.poses();
    let (mut still, mut done) = (0, 0);
    while done < physics.steps {
        let n = CHECK_EVERY.min(physics.steps - done);
        world.run(n);
        done += n;
        let now = world.poses();
        let worst = start
            .iter()
            .zip(&now)
            .map(|(s, p)| (s.distance_mm(p) / dmax).max(s.angle_to(p) / rmax))
            .fold(0.0, f64::max);
        if done >= physics.steps {
            return (worst <= 1.0, done);
        }
        if worst > FALLEN_FACTOR {
            return (false, done);
        }
        still = if moving(&now, &prev) || worst > SETTLE_MARGIN {
            0
        } else {
            still + 1
        };
        if still >= REST_WINDOWS && done >= REST_MIN_STEPS {
            return (true, done);
        }
        prev = now;
    }
    // Zero steps: nothing moved.
    (true, 0)
}
