//! Plain data shared by every phase of bloxnet: block sets, designs, inventory
//! matching and the input errors they produce, the benchmark's object list
//! ([`objects`]), the seeded randomness every phase draws from ([`rng`]) and the
//! whole-file writes every result goes through ([`atomic`]); [`fixtures`] picks
//! designs of the repository's labelled sets for benches and examples.
//!
//! Everything here is in millimetres and degrees, exactly as people and VLMs write
//! it; the simulator converts to SI at its own boundary. Nothing here does I/O
//! beyond reading a named file and [`atomic`]'s writes, so every phase can use it.

pub mod atomic;
pub mod blockset;
pub mod design;
pub mod error;
pub mod fixtures;
pub mod inventory;
pub mod json;
pub mod objects;
pub mod rng;
pub mod shape;

pub use blockset::{BlockSet, BlockType};
pub use design::{Block, Design, Position};
pub use error::{InputError, NumberError, Problem};
pub use inventory::{Assignment, Axis, assign_types, match_inventory};
pub use shape::{AXIS_PERMUTATIONS, Dimensions, Shape};
