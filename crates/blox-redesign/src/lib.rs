//! blox-redesign: Phase II of bloxnet. It makes a block design robust to the
//! imprecision of a real robot, and measures how robust it is.
//!
//! - [`redesign()`]: the paper's perturbation-based redesign. Each block is checked
//!   against three criteria: (1) closer than the collision threshold to a block it
//!   overlaps along gravity, (2) in collision, (3) unstable at a nearby sampled point
//!   (8 points on each of 10 circles, radii 1-15 mm); beyond the paper, on by default,
//!   (4) its own static margin below 0.2 ([`RedesignParams::min_margin`]; 0 gives the
//!   paper's three, [`RedesignParams::paper`]). A flagged block moves to the mean
//!   of its stable, collision-free samples (those with margin, when there are any).
//!   The result is checked with the robustness verdict of blox-equilibrium and the
//!   report names the blocks that are still not robust. Moves are applied only when the whole
//!   design still stands at every step; probing never moves anything. The result is a
//!   [`Redesign`]: the new [`blox_core::Design`] and a [`RedesignReport`] (per block:
//!   visits, criteria fired on each visit, move, final status; before/after stability).
//! - [`robustness()`]: seeded Monte-Carlo construction trials with Gaussian placement
//!   noise, giving the paper's three constructability metrics
//!   ([`RobustnessReport`]: `placed_correct_pct`, `end_state_pct`, `completion_pct`).
//!
//! Pure computation over plain serde types: no file I/O, no clock; the CLI
//! (`bloxnet redesign`, `bloxnet robustness`) does the rest.
//!
//! # The collision threshold
//!
//! Default [`DEFAULT_THRESHOLD_MM`] = 6 mm. The noise that matters is relative: both
//! blocks of a side-by-side pair are placed with 2 mm noise per axis, so their gap
//! varies with a standard deviation of about 2.8 mm, and a gap that closes makes the
//! later block land on top of the other. Measured with [`robustness()`] (200 trials,
//! docs/redesign.md), two pillars with a gap of 3 / 5 / 6 / 8 mm were built completely
//! in 84.5 / 92 / 96.5 / 98% of trials (98% is the floor set by yaw noise beyond
//! 0.1 rad). On the tight set, thresholds of 3 / 4 / 5 / 6 / 8 mm gave 91.4 / 94.0 /
//! 94.5 / 95.3 / 95.7% completion after redesign, for mean moves of 8.5 / 8.5 / 8.7 /
//! 9.0 / 10.1 mm: 6 mm is the knee, and its moves stay well inside the 15 mm radius.
//!
//! # Cost
//!
//! A 10-block redesign with the paper's parameters takes well under 2 s on two cores
//! (benches/redesign.rs) thanks to: probes that simulate only the sampled block's
//! connected component of its own prefix; the hybrid verdict ([`ProbeMode::Hybrid`]:
//! static tests without an optimiser where they decide, else a simulation that also
//! stops once everything is at rest, with a converged solver after the impact,
//! [`ProbeMode::Settle`]); inference along rays of samples
//! ([`RedesignParams::ray_inference`]); memos of simulated configurations and of
//! static margins; and
//! re-visiting a block only when something that can affect it changed. The default
//! (margin criterion and the robustness verdict before and after) costs 3-9x that
//! (docs/redesign.md, "Speed"), mostly the verdict.

//! ```
//! use blox_core::Design;
//! use blox_redesign::{RedesignParams, redesign};
//! let d = Design::from_json_str(r#"[
//!   {"name": "a", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25},
//!    "position": {"x": 0, "y": 0}, "yaw": 0},
//!   {"name": "b", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25},
//!    "position": {"x": 26, "y": 0}, "yaw": 0}
//! ]"#, "example").unwrap();
//! let r = redesign(&d, &RedesignParams::default(), &blox_sim::PhysicsParams::default()).unwrap();
//! // The 1 mm gap was widened past the threshold, and the pair still stands.
//! let gap = blox_sim::surface_distance(&r.design.blocks[0], &r.design.blocks[1]);
//! assert!(gap >= 6.0, "gap {gap}");
//! assert!(r.report.after.stable);
//! ```

pub mod params;
pub mod probe;
pub mod redesign;
pub mod robustness;

pub use params::{
    DEFAULT_THRESHOLD_MM, ParamError, ProbeMode, RedesignParams, RobustnessParams, validate_blocks,
};
pub use probe::ProbeStats;
pub use redesign::{
    BlockRedesign, BlockStatus, Criterion, Neighbour, NotRobust, Outcome, Progress, Redesign,
    RedesignReport, SampleCounts, StabilitySummary, VisitRecord, fragile_blocks, redesign,
    redesign_with_progress,
};
pub use robustness::{BlockRobustness, PlacementRecord, RobustnessReport, TrialRecord, robustness};
