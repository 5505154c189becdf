//! blox-offline: the designer that needs no model. A word becomes a silhouette (an
//! open-licensed icon, or letters of a built-in block font), and the silhouette
//! becomes a block assembly whose front view covers it as well as the inventory
//! allows, stable at every step of construction.
//!
//! - [`library`]: lookup of a word (benchmark objects and aliases, icon names,
//!   imported Iconify sets, `letter U`, `word HI`), with close matches on a miss.
//! - [`icon`], [`raster`]: Iconify JSON sets and their rasterisation (resvg) to a
//!   cleaned occupancy mask, colours kept where the icon has them.
//! - [`picture`]: a PNG or JPEG (`design --image`) understood as the same kind of
//!   silhouette: background from the border, sketches closed and filled, colours.
//! - [`font`]: the block font (5-row glyphs of 25 mm cells).
//! - [`fit`], [`statics`]: the search (greedy, then simulated annealing, over block
//!   orientation, x and drop order, at several scales, with a static-stability screen
//!   and a final physics check of every prefix).
//! - [`design`], [`images`], [`colors`]: the resulting `blox_core::Design`, its
//!   colours (the icon's, the object's regions, the category's) and its pictures.
//! - [`designer`]: [`OfflineDesigner`] and [`OfflineJudge`] for `blox_design`'s run,
//!   so the run folder is the one the VLM designer writes.
//!
//! ```no_run
//! use blox_offline::{FitOptions, Library, design_candidate};
//! let lib = Library::builtin();
//! let resolved = lib.resolve("giraffe").unwrap();
//! let set = blox_core::BlockSet::printed();
//! let d = design_candidate(&resolved, &set, "giraffe", 0, &FitOptions::default()).unwrap();
//! println!("IoU {:.2} with {} blocks", d.fit.iou, d.design.blocks.len());
//! ```

pub mod bench;
pub mod colors;
pub mod design;
pub mod designer;
pub mod error;
pub mod fit;
pub mod font;
pub mod icon;
pub mod images;
pub mod library;
pub mod picture;
pub mod raster;
pub mod statics;

pub use designer::{
    OfflineDesign, OfflineDesigner, OfflineJudge, OfflineRecord, copy_best_pictures,
    design_candidate, design_silhouette, design_text, front_view_iou,
};
pub use error::OfflineError;
pub use fit::{Fit, FitOptions, fit};
pub use icon::{Attribution, Icon, IconSet};
pub use library::{Library, LookupError, Resolved, Target};
pub use picture::{Picture, PictureError, read_picture};
pub use raster::{Silhouette, silhouette_of};
