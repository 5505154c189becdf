//! blox-equilibrium: static-equilibrium stability of block assemblies, beyond the
//! paper.
//!
//! The paper's verdict is dynamic: simulate 500 steps, see whether anything moved.
//! That says "fell" or "stood", but not how close a block is to falling, nor which
//! contact is the weak one. Rigid-block equilibrium analysis (the masonry
//! literature: Livesley 1978; Whiting, Ochsendorf and Durand 2009; compas_rbe)
//! answers both, in milliseconds:
//!
//! - [`contact`]: the contact polygons of a dropped design (face on face: the
//!   intersection of two footprints, or a footprint on the ground).
//! - [`model`]: the convex program of a group of connected blocks: compressive
//!   contact forces at the polygon vertices, Coulomb friction as a linearised
//!   cone, force and moment balance of every block; solved with Clarabel (pure Rust).
//! - [`analysis`]: [`check_equilibrium`]: per prefix, in equilibrium or not, the
//!   residual, the solver status (a failed solve is never called "unstable"), and
//!   per block a margin: the largest horizontal load factor it can take, its weak
//!   direction and whether it would tip or slide. [`block_margin`] for one block.
//! - [`hybrid`]: [`check_stability`]: the default stability verdict of every
//!   caller: static equilibrium where it is clearly decided (a tilt test for
//!   "clearly stable", the residual for "clearly unstable"), the paper's
//!   simulation in the band between; each prefix says which decided.
//! - [`feedback`]: [`margin_feedback`]: sentences for the VLM ("block \"neck\" is
//!   close to tipping towards +x (margin 0.04)").
//! - [`robust`]: [`check_robust`]: the robustness verdict per prefix: a static
//!   margin of at least 0.2 and the dynamic check holding for seeded jittered
//!   copies (1 mm, 1 degree); [`Robustness::summary`], its short form in design
//!   files.
//! - [`weakspots`]: the weak-spot map's colours: each block's from its margin, and
//!   the scale they are read on (blox-render draws the picture).
//!
//! Pure computation over plain serde types; the formulation, the margin's
//! definition and the measured agreement with the paper's simulator are in
//! docs/equilibrium.md.
//!
//! ```
//! use blox_core::Design;
//! use blox_equilibrium::{EquilibriumOptions, MarginScope, check_equilibrium};
//! let mut d = Design::from_json_str(r#"[
//!   {"name": "base", "shape": "cuboid", "dimensions": {"x": 90, "y": 70, "z": 20},
//!    "position": {"x": 0, "y": 0}, "yaw": 0},
//!   {"name": "pillar", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 50},
//!    "position": {"x": 40, "y": 0}, "yaw": 0}
//! ]"#, "example").unwrap();
//! blox_sim::drop_design(&mut d);
//! let opts = EquilibriumOptions::with_margins(MarginScope::Final);
//! let r = check_equilibrium(&d.blocks, &blox_sim::PhysicsParams::default(), &opts).unwrap();
//! // The pillar's centre is 5 mm inside the plate's edge at x = 45, 25 mm above it:
//! // it stands, but a push of 5 / 25 = 0.2 of its weight towards +x tips it.
//! assert_eq!(r.stable, Some(true));
//! let m = r.blocks[1].final_margin.as_ref().unwrap();
//! assert_eq!(m.weak_direction.as_ref().unwrap().name, "+x");
//! assert_eq!(m.mode, blox_equilibrium::LimitMode::Tipping);
//! assert!((m.margin.unwrap() - 0.2).abs() < 1e-4);
//! ```

pub mod analysis;
pub mod contact;
pub mod feedback;
pub mod hybrid;
pub mod model;
pub mod robust;
pub mod weakspots;

pub use analysis::{
    BlockMargin, BlockSummary, ContactSummary, Direction, EquilibriumError, EquilibriumOptions,
    EquilibriumReport, LimitMode, MarginScope, PrefixEquilibrium, Unbalanced, Verdict,
    block_margin, block_margin_reaches, check_equilibrium, check_whole, optimiser_free_verdict,
};
pub use contact::{Contact, Support, contacts};
pub use feedback::{FEEDBACK_MARGIN, margin_feedback, margin_feedback_with};
pub use hybrid::{
    Band, HybridReport, Method, StabilityOptions, check_stability, check_stability_with,
    clear_static_verdict,
};
pub use model::{FrictionModel, SolveStatus};
pub use robust::{
    PrefixRobustness, RobustOptions, Robustness, RobustnessSummary, check_robust, jittered,
};
pub use weakspots::{margin_color, weak_spot_colors};
