//! blox-view: making bloxnet designs something a person can look at.
//!
//! People judge a block design by looking at it, not by reading its JSON. This
//! crate turns designs and run folders into things to look at:
//!
//! - [`gltf`]: a glTF 2.0 export (`.glb` or `.gltf`) with one named node per block,
//!   exact cuboid and cylinder meshes, PBR materials from the block colours, metres,
//!   Y up, and one scene per build step so viewers can step through the build.
//! - [`instructions`]: toy-brick-manual build instructions: one image per step (the
//!   new block in its colour with a red outline and a red arrow, earlier blocks
//!   faded), a printable `index.html` with the parts list first.
//! - [`run`]: reads a Phase I run folder (plus Phase II redesign outputs, when
//!   present) into the JSON the web viewer shows.
//! - [`server`]: a small std-only HTTP server that serves the viewer page (embedded
//!   from `viewer/dist`, so it works offline), the run's files (never anything
//!   outside the run folder) and the JSON API.
//!
//! Designs come in millimetres, Z up, as everywhere in bloxnet; the glTF export
//! converts to metres and Y up at its boundary. Block poses are always the resting
//! poses of [`blox_sim::drop_design`].

pub mod assets;
pub mod draw;
pub mod error;
pub mod gltf;
pub mod instructions;
pub mod parts;
pub mod run;
pub mod server;

pub use error::ViewError;
pub use gltf::{GltfOptions, to_glb, to_gltf_json};
pub use instructions::{InstructionOptions, Instructions, write_instructions};
pub use parts::type_labels;
pub use run::RunFolderView;
pub use server::{Server, ServerHandle, ServerStats};
