//! The default stability verdict of every caller: static equilibrium where it is
//! clearly decided, the paper's dynamic simulation only in the band where the two
//! can disagree.
//!
//! The static verdict is 100-1000x cheaper than 500 simulated steps and agrees with
//! PyBullet on 98% of the clear prefixes; every disagreement is a structure that
//! can stand but barely (a centre of mass at an edge: it rocks under the small
//! impacts of the simulation and falls). So a prefix is decided statically when
//!
//! - it is in equilibrium and stays so with the ground tilted by atan(`band.tilt`)
//!   in each of 8 directions (`EquilibriumOptions::tilt_check`): clearly stable;
//! - it cannot be balanced, with a residual of at least `band.residual` (the
//!   unbalanced moment as a fraction of the block's weight times its size:
//!   roughly how far, in sizes, its centre of mass lies past its support):
//!   clearly unstable;
//!
//! and simulated otherwise (knife edges, near-misses, solver failures). The band's
//! edges are calibrated on the labelled fixtures (docs/equilibrium.md, "The hybrid
//! verdict"; `tests/hybrid.rs` recomputes them). Each prefix's `method` says which
//! check decided it.

use crate::analysis::{
    EquilibriumOptions, EquilibriumReport, PrefixEquilibrium, Verdict, check_equilibrium,
    check_whole,
};
use blox_core::Block;
use blox_sim::{
    Decider, PhysicsParams, PrefixReport, StabilityReport, check_prefixes, report_of,
    simulate_blocks, simulate_until_settled, stability::judge, unsimulated,
};
use rayon::prelude::*;
use serde::Serialize;

/// Where the static verdict decides: outside the band.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Band {
    /// Clearly stable: in equilibrium with the ground tilted by atan(tilt) in every
    /// direction.
    pub tilt: f64,
    /// Clearly unstable: not in equilibrium, with a residual of at least this.
    pub residual: f64,
}

impl Band {
    /// Calibrated on fixtures/stability and fixtures/handmade (565 clear prefixes;
    /// docs/equilibrium.md, `tests/hybrid.rs`): of the prefixes the equilibrium
    /// check calls stable and PyBullet unstable, the one holding the largest tilt
    /// holds 0.07 (random_1_014 4, a counterweight that only acts once the
    /// cylinder tips); 0.1 is 1.4 times that, and sends 10 of the 333 clear stable
    /// prefixes to the simulation. No clear prefix that cannot be balanced stood in
    /// PyBullet, and the smallest residual of one is 0.0128; below 0.01 (a centre
    /// of mass within about 1% of the block's size past its support, where the
    /// drop's 0.01 mm landing overlap and contact compliance can still hold it) the
    /// simulation decides.
    pub const CALIBRATED: Band = Band {
        tilt: 0.1,
        residual: 0.01,
    };
}

impl Default for Band {
    fn default() -> Self {
        Band::CALIBRATED
    }
}

/// Which verdict to compute.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Static equilibrium outside the band, the simulation inside it.
    #[default]
    Hybrid,
    /// The paper's simulation for every prefix.
    Dynamic,
}

/// Options of [`check_stability_with`].
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StabilityOptions {
    pub method: Method,
    pub band: Band,
    /// Simulate the first unstable prefix even when the static check decides it,
    /// so that its motions say what fell (Phase I's feedback and its "after
    /// simulation" views). Should the simulation hold it, its verdict is the
    /// simulation's and the next unstable prefix is simulated in turn.
    pub simulate_first_unstable: bool,
}

/// The verdict and, when it was computed, the static analysis behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct HybridReport {
    pub report: StabilityReport,
    /// The verdict-only analysis with the tilt test (`None` with
    /// [`Method::Dynamic`], or when the analysis could not run: then every prefix
    /// was simulated).
    pub equilibrium: Option<EquilibriumReport>,
}

impl HybridReport {
    /// How many prefixes each check decided: (static, dynamic).
    pub fn decided(&self) -> (usize, usize) {
        let s = self
            .report
            .prefixes
            .iter()
            .filter(|p| p.method == Decider::Equilibrium)
            .count();
        (s, self.report.prefixes.len() - s)
    }
}

/// The stability of every prefix of a dropped design with the default (hybrid)
/// verdict: what `check`, the redesign, the robustness verdict, the offline
/// designer and Phase I use.
pub fn check_stability(blocks: &[Block], physics: &PhysicsParams) -> StabilityReport {
    check_stability_with(blocks, physics, &StabilityOptions::default()).report
}

/// The static verdict of a prefix if it is clear: `Some(stable, deciding block)`.
fn clear_verdict(p: &PrefixEquilibrium, band: &Band) -> Option<(bool, usize)> {
    let n = p.n;
    match p.verdict {
        Verdict::Stable if p.tilt_holds == Some(true) => Some((true, n - 1)),
        Verdict::Unstable if p.residual.is_some_and(|r| r >= band.residual) => {
            // The block that cannot be balanced with the largest residual.
            let worst = p
                .unbalanced
                .iter()
                .max_by(|a, b| a.residual.total_cmp(&b.residual))
                .map_or(n - 1, |u| u.index);
            Some((false, worst.min(n - 1)))
        }
        _ => None,
    }
}

/// [`check_stability`] with options.
pub fn check_stability_with(
    blocks: &[Block],
    physics: &PhysicsParams,
    opts: &StabilityOptions,
) -> HybridReport {
    let dynamic = || HybridReport {
        report: check_prefixes(blocks, physics),
        equilibrium: None,
    };
    if opts.method == Method::Dynamic {
        return dynamic();
    }
    let eq_opts = EquilibriumOptions {
        tilt_check: Some(opts.band.tilt),
        ..EquilibriumOptions::default()
    };
    // Non-finite input: no static verdict, so the simulation decides everything.
    let Ok(eq) = check_equilibrium(blocks, physics, &eq_opts) else {
        return dynamic();
    };
    let simulate = |n: usize| judge(n, simulate_blocks(&blocks[..n], physics), physics);
    // Band prefixes stop once a block has clearly fallen or everything is at rest
    // (with a converged solver after the impact: the verdict of the full run, as
    // `blox_sim::stands`), unless the caller wants the motions of the end.
    let simulate_band = |n: usize| {
        if opts.simulate_first_unstable {
            simulate(n)
        } else {
            judge(n, simulate_until_settled(&blocks[..n], physics).0, physics)
        }
    };
    let mut prefixes: Vec<PrefixReport> = (1..=blocks.len())
        .into_par_iter()
        .map(|n| match clear_verdict(&eq.prefixes[n - 1], &opts.band) {
            Some((stable, worst)) => unsimulated(n, blocks, stable, worst),
            None => simulate_band(n),
        })
        .collect();
    if opts.simulate_first_unstable {
        while let Some(k) = prefixes
            .iter()
            .position(|p| !p.stable && p.method == Decider::Equilibrium)
            && prefixes[..k].iter().all(|p| p.stable)
        {
            prefixes[k] = simulate(k + 1);
        }
    }
    HybridReport {
        report: report_of(prefixes),
        equilibrium: Some(eq),
    }
}

/// The hybrid's static verdict on one configuration (all of `blocks`, dropped, e.g.
/// a sampled position of Phase II): `Some(stable)` when it is clear, `None` in the
/// band (or when the analysis cannot run): then the caller simulates.
pub fn clear_static_verdict(
    blocks: &[Block],
    physics: &PhysicsParams,
    band: &Band,
) -> Option<bool> {
    let opts = EquilibriumOptions {
        tilt_check: Some(band.tilt),
        ..EquilibriumOptions::default()
    };
    let eq = check_whole(blocks, physics, &opts).ok()?;
    clear_verdict(eq.prefixes.first()?, band).map(|(stable, _)| stable)
}
