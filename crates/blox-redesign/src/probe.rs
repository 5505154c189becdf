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
use blox_sim::stability::judge;
use blox_sim::{BlockWorld, PhysicsParams, simulate_until_settled, stands};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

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
    /// The static margins of the run (shared with the visit's closures).
    pub margins: Arc<MarginMemo>,
}

/// Static margins already computed in one redesign run, by exact configuration (as
/// the probe memo): a block's own margin in its prefix (`block_margin`), and whether
/// a block reaches a margin (`block_margin_reaches`). A block is visited again when
/// something above it changed, and its own prefix, its samples and their margins are
/// then the same; a move's target is also measured twice (chosen, then tried).
#[derive(Default)]
pub struct MarginMemo {
    own: Mutex<HashMap<Key, Option<f64>>>,
    reaches: Mutex<HashMap<(Key, u64), bool>>,
}

impl MarginMemo {
    fn key(prefix: &[Block]) -> Key {
        let indices: Vec<usize> = (0..prefix.len()).collect();
        key_of(prefix, &indices)
    }

    /// The own margin of the last block of `prefix`, from `compute` the first time.
    pub fn own(&self, prefix: &[Block], compute: impl FnOnce() -> Option<f64>) -> Option<f64> {
        let key = Self::key(prefix);
        if let Some(&m) = lock(&self.own).get(&key) {
            return m;
        }
        let m = compute();
        lock(&self.own).insert(key, m);
        m
    }

    /// Whether the last block of `prefix` reaches margin `min`, from `compute` the
    /// first time.
    pub fn reaches(&self, prefix: &[Block], min: f64, compute: impl FnOnce() -> bool) -> bool {
        let key = (Self::key(prefix), min.to_bits());
        if let Some(&r) = lock(&self.reaches).get(&key) {
            return r;
        }
        let r = compute();
        lock(&self.reaches).insert(key, r);
        r
    }
}

/// A memo's map; a panic elsewhere cannot leave it half-written (inserts are whole).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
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
            margins: Arc::default(),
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

pub use blox_sim::stability::{
    CHECK_EVERY, REST_MIN_STEPS, REST_STILL_MM, REST_STILL_RAD, REST_WINDOWS, moving,
};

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
/// the thresholds, with a converged solver after the first steps
/// ([`blox_sim::simulate_until_settled`]); and the steps it took.
pub fn settle_verdict(blocks: &[Block], physics: &PhysicsParams) -> (bool, u32) {
    let (motions, steps) = simulate_until_settled(blocks, physics);
    if motions.is_empty() {
        return (true, steps);
    }
    (judge(blocks.len(), motions, physics).stable, steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use blox_core::Design;

    fn pair(x: f64) -> Vec<Block> {
        let mut d = Design::from_json_str(
            &format!(
                r#"[{{"name": "base", "shape": "cuboid", "dimensions": {{"x": 60, "y": 40, "z": 20}},
                     "position": {{"x": 0, "y": 0}}, "yaw": 0}},
                    {{"name": "top", "shape": "cuboid", "dimensions": {{"x": 25, "y": 25, "z": 25}},
                     "position": {{"x": {x}, "y": 0}}, "yaw": 0}}]"#
            ),
            "pair",
        )
        .unwrap();
        blox_sim::drop_design(&mut d);
        d.blocks
    }

    #[test]
    fn the_margin_memo_computes_each_configuration_once() {
        let memo = MarginMemo::default();
        let calls = AtomicU64::new(0);
        let own = |blocks: &[Block], value: f64| {
            memo.own(blocks, || {
                calls.fetch_add(1, Ordering::Relaxed);
                Some(value)
            })
        };
        let (a, b) = (pair(0.0), pair(10.0));
        assert_eq!(own(&a, 0.5), Some(0.5));
        // The same configuration: the first answer, not computed again.
        assert_eq!(own(&a, 0.9), Some(0.5));
        // The top block moved: a new configuration.
        assert_eq!(own(&b, 0.3), Some(0.3));
        assert_eq!(calls.load(Ordering::Relaxed), 2);
        // Margin tests are kept per threshold.
        assert!(memo.reaches(&a, 0.2, || true));
        assert!(memo.reaches(&a, 0.2, || false));
        assert!(!memo.reaches(&a, 0.4, || false));
    }
}
