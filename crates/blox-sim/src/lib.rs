//! Physics of bloxnet: where dropped blocks come to rest, and whether a structure
//! stands at every step of its construction.
//!
//! - [`drop`]: exact drop placement of upright, yawed blocks (no simulation).
//! - [`world`]: a rapier3d world with the paper's parameters, SI inside.
//! - [`stability`]: per-prefix stability of every block, prefixes in parallel.
//!
//! ```
//! use blox_core::Design;
//! let mut d = Design::from_json_str(r#"[
//!   {"name": "base", "shape": "cuboid", "dimensions": {"x": 90, "y": 70, "z": 20},
//!    "color": [0.8, 0.2, 0.2, 1], "position": {"x": 0, "y": 0}, "yaw": 0},
//!   {"name": "top", "shape": "cylinder", "dimensions": {"radius": 20, "height": 40},
//!    "color": [0.2, 0.2, 0.8, 1], "position": {"x": 0, "y": 0}, "yaw": 0}
//! ]"#, "example").unwrap();
//! blox_sim::drop_design(&mut d);
//! assert_eq!(d.blocks[1].position.z, Some(40.0)); // 20 mm plate + half of 40 mm
//! let report = blox_sim::check_prefixes(&d.blocks, &blox_sim::PhysicsParams::default());
//! assert!(report.stable);
//! ```

pub mod drop;
pub mod footprint;
pub mod query;
pub mod stability;
pub mod world;

pub use drop::{Landing, LoadedDesign, drop_blocks, drop_design, land, load_design};
pub use query::{in_collision, overlap_vertically, surface_distance};
pub use stability::{
    BlockMotion, Decider, PrefixReport, StabilityReport, check_prefixes, report_of,
    simulate_blocks, simulate_until_fallen, simulate_until_settled, stands, unsimulated,
};
pub use world::{BlockPose, BlockWorld, Material, PhysicsParams, SPAWN_LIFT};
