//! The robustness verdict, beside the exact one: a prefix is *robust* when its
//! least static margin (see [`crate::analysis`]) is at least `min_margin` and it
//! also stands in the dynamic check (blox-sim) when every block is put a little off
//! (each block shifted by `jitter_mm` in a seeded random direction and turned by up
//! to `jitter_deg`, then the whole design dropped again), in every one of `copies`
//! seeded copies. A design that is only exactly stable falls in another simulator
//! or on a real table; one that is robust does not.

use crate::analysis::{
    Direction, EquilibriumError, EquilibriumOptions, LimitMode, MarginScope, check_equilibrium,
};
use crate::hybrid::check_stability;
use blox_core::Block;
use blox_core::rng::SplitMix64;
use blox_sim::{PhysicsParams, drop_blocks};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Thresholds of the verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobustOptions {
    /// Least static margin (load factor) every prefix must keep.
    pub min_margin: f64,
    /// Shift of every block (mm) in each jittered copy, and the largest turn (deg).
    pub jitter_mm: f64,
    pub jitter_deg: f64,
    /// Jittered copies simulated.
    pub copies: u32,
    /// Seed of the copies' shifts and turns.
    pub seed: u64,
}

impl Default for RobustOptions {
    fn default() -> RobustOptions {
        RobustOptions {
            min_margin: 0.2,
            jitter_mm: 1.0,
            jitter_deg: 1.0,
            copies: 4,
            seed: 0,
        }
    }
}

/// One prefix's robustness.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PrefixRobustness {
    pub n: usize,
    /// The exact verdict: in equilibrium as designed.
    pub stable: bool,
    /// Least static margin of the prefix and the block that has it (`None`: the
    /// prefix is not in equilibrium, or the solver failed).
    pub margin: Option<f64>,
    pub weakest_block: Option<usize>,
    /// Which way a push tips (or slides) the weakest block, and which of the two.
    pub weak_direction: Option<Direction>,
    pub weak_mode: Option<LimitMode>,
    /// Jittered copies in which this prefix stood in the dynamic check.
    pub jitter_stood: u32,
    pub robust: bool,
}

/// The verdict on every prefix of a design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Robustness {
    pub robust: bool,
    /// The first prefix (1-based size) that is not robust.
    pub first_fragile: Option<usize>,
    /// Least margin over every prefix, and where.
    pub least_margin: Option<f64>,
    pub least_margin_prefix: Option<usize>,
    pub least_margin_block: Option<usize>,
    pub prefixes: Vec<PrefixRobustness>,
    pub options: RobustOptions,
}

/// The verdict in short, as a design file records it (`metadata.robustness` of
/// design.json, for every designer): robust or not, the least static margin and
/// where, the first fragile prefix, and the test (margin threshold, jitter, copies,
/// seed). Block indices are 0-based, prefixes 1-based sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustnessSummary {
    pub robust: bool,
    /// Rounded to 4 decimals.
    pub least_static_margin: Option<f64>,
    pub least_margin_prefix: Option<usize>,
    pub least_margin_block: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub least_margin_block_name: Option<String>,
    pub first_fragile_prefix: Option<usize>,
    /// The block added at the first fragile prefix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_fragile_block_name: Option<String>,
    pub test: RobustOptions,
}

impl Robustness {
    /// The short form; `blocks` (the design judged) name the blocks.
    pub fn summary(&self, blocks: &[Block]) -> RobustnessSummary {
        let name = |i: Option<usize>| i.and_then(|i| blocks.get(i)).map(|b| b.name.clone());
        RobustnessSummary {
            robust: self.robust,
            least_static_margin: self.least_margin.map(|m| (m * 1e4).round() / 1e4),
            least_margin_prefix: self.least_margin_prefix,
            least_margin_block: self.least_margin_block,
            least_margin_block_name: name(self.least_margin_block),
            first_fragile_prefix: self.first_fragile,
            first_fragile_block_name: name(self.first_fragile.and_then(|n| n.checked_sub(1))),
            test: self.options.clone(),
        }
    }
}

/// A copy of `blocks` with every block shifted by `mm` in a random direction and
/// turned by up to `deg`, dropped again (seeded by `seed`).
pub fn jittered(blocks: &[Block], mm: f64, deg: f64, seed: u64) -> Vec<Block> {
    let mut g = SplitMix64::new(seed ^ 0x9E37_79B9_7F4A_7C15);
    let mut next = || g.next_u64() as f64 / u64::MAX as f64;
    let mut out = blocks.to_vec();
    for b in &mut out {
        let a = next() * std::f64::consts::TAU;
        b.position.x += mm * a.cos();
        b.position.y += mm * a.sin();
        b.position.z = None;
        b.yaw += deg * (2.0 * next() - 1.0);
    }
    drop_blocks(&mut out);
    out
}

/// The robustness verdict on every prefix of a dropped design.
pub fn check_robust(
    blocks: &[Block],
    physics: &PhysicsParams,
    opts: &RobustOptions,
) -> Result<Robustness, EquilibriumError> {
    let eq = check_equilibrium(
        blocks,
        physics,
        &EquilibriumOptions::with_margins(MarginScope::AllPrefixes),
    )?;
    let copies: Vec<Vec<bool>> = (0..opts.copies)
        .into_par_iter()
        .map(|c| {
            let j = jittered(
                blocks,
                opts.jitter_mm,
                opts.jitter_deg,
                opts.seed.wrapping_add(c as u64),
            );
            check_stability(&j, physics)
                .prefixes
                .iter()
                .map(|p| p.stable)
                .collect()
        })
        .collect();
    let prefixes: Vec<PrefixRobustness> = eq
        .prefixes
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let stable = p.feasible == Some(true);
            let margin = if stable { p.min_margin } else { None };
            let jitter_stood = copies.iter().filter(|c| c[k]).count() as u32;
            let weakest = p.weakest_block.and_then(|b| {
                p.margins
                    .as_ref()
                    .and_then(|ms| ms.iter().find(|m| m.index == b))
            });
            PrefixRobustness {
                n: p.n,
                stable,
                margin,
                weakest_block: p.weakest_block,
                weak_direction: weakest.and_then(|m| m.weak_direction.clone()),
                weak_mode: weakest.map(|m| m.mode),
                jitter_stood,
                robust: stable
                    && margin.is_some_and(|m| m >= opts.min_margin - 1e-9)
                    && jitter_stood == opts.copies,
            }
        })
        .collect();
    let least = prefixes
        .iter()
        .filter_map(|p| p.margin.map(|m| (m, p.n, p.weakest_block)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let first_fragile = prefixes.iter().find(|p| !p.robust).map(|p| p.n);
    Ok(Robustness {
        robust: first_fragile.is_none(),
        first_fragile,
        least_margin: least.map(|l| l.0),
        least_margin_prefix: least.map(|l| l.1),
        least_margin_block: least.and_then(|l| l.2),
        prefixes,
        options: opts.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use blox_core::Design;

    fn dropped(json: &str) -> Vec<Block> {
        let mut d = Design::from_json_str(json, "test").unwrap();
        blox_sim::drop_design(&mut d);
        d.blocks
    }

    #[test]
    fn a_centred_stack_is_robust_a_knife_edge_is_not() {
        let stack = dropped(
            r#"[{"name": "base", "shape": "cuboid", "dimensions": {"x": 90, "y": 70, "z": 20},
                 "position": {"x": 0, "y": 0}, "yaw": 0},
                {"name": "post", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 50},
                 "position": {"x": 0, "y": 0}, "yaw": 0}]"#,
        );
        let r = check_robust(&stack, &PhysicsParams::default(), &RobustOptions::default()).unwrap();
        assert!(r.robust, "{r:#?}");
        assert_eq!(r.prefixes.len(), 2);
        // The post's own margin is capped by friction (0.25).
        assert!(r.least_margin.unwrap() >= 0.2);
        // The post 2 mm inside the plate's edge: it stands, with a margin of 2 / 25.
        let edge = dropped(
            r#"[{"name": "base", "shape": "cuboid", "dimensions": {"x": 90, "y": 70, "z": 20},
                 "position": {"x": 0, "y": 0}, "yaw": 0},
                {"name": "post", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 50},
                 "position": {"x": 43, "y": 0}, "yaw": 0}]"#,
        );
        let r = check_robust(&edge, &PhysicsParams::default(), &RobustOptions::default()).unwrap();
        assert!(!r.robust);
        assert_eq!(r.first_fragile, Some(2));
        assert!(r.prefixes[1].stable && r.prefixes[1].margin.unwrap() < 0.1);
        assert_eq!(r.least_margin_block, Some(1));
        // The post tips over the plate's edge at +x.
        assert_eq!(r.prefixes[1].weak_mode, Some(LimitMode::Tipping));
        assert_eq!(r.prefixes[1].weak_direction.as_ref().unwrap().name, "+x");
        let s = r.summary(&edge);
        assert_eq!(s.first_fragile_block_name.as_deref(), Some("post"));
        assert_eq!(s.least_margin_block_name.as_deref(), Some("post"));
        assert_eq!(
            s.least_static_margin,
            r.least_margin.map(|m| (m * 1e4).round() / 1e4)
        );
    }

    /// The summary has the shape design.json has always had (old files still read).
    #[test]
    fn the_summary_round_trips_and_reads_files_without_names() {
        let old = serde_json::json!({
            "robust": true, "least_static_margin": 0.25, "least_margin_prefix": 5,
            "least_margin_block": 4, "first_fragile_prefix": null,
            "test": RobustOptions::default(),
        });
        let s: RobustnessSummary = serde_json::from_value(old.clone()).unwrap();
        assert_eq!(s.least_margin_block_name, None);
        assert_eq!(serde_json::to_value(&s).unwrap(), old);
    }

    #[test]
    fn jittered_copies_are_seeded_and_shift_every_block_by_the_amount() {
        let b = dropped(
            r#"[{"name": "a", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25},
                 "position": {"x": 0, "y": 0}, "yaw": 0},
                {"name": "b", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25},
                 "position": {"x": 100, "y": 0}, "yaw": 0}]"#,
        );
        let j1 = jittered(&b, 1.0, 1.0, 7);
        assert_eq!(j1, jittered(&b, 1.0, 1.0, 7));
        assert_ne!(j1, jittered(&b, 1.0, 1.0, 8));
        for (a, j) in b.iter().zip(&j1) {
            let d = (j.position.x - a.position.x).hypot(j.position.y - a.position.y);
            assert!((d - 1.0).abs() < 1e-9, "{d}");
            assert!((j.yaw - a.yaw).abs() <= 1.0);
        }
    }
}
