//! blox-render: an analytic ray caster for block scenes, with no system
//! dependencies.
//!
//! It draws the images of the Blox-Net loop: iso / side / top views of a design for
//! the VLM (design colours, or one block red and the rest white for feedback), and
//! pinhole RGB-D frames with instance ids for the robot's simulated camera.
//!
//! - [`Scene`] holds [`Primitive`]s (boxes and cylinders with any rotation) and an
//!   optional [`Ground`]; [`scene_from_blocks`] builds one from a design.
//! - [`render_ortho`] renders a [`View`] fitted to the structure ([`OrthoOptions`]);
//!   [`render_pinhole`] renders a [`PinholeCamera`] (OpenCV convention).
//! - A [`Frame`] holds RGB8, depth (mm, 0 = no hit) and ids (0 = background or
//!   ground) and saves them as PNGs; [`side_by_side`] joins frames.
//! - [`draw`]: the one 2D drawing module (bitmap font, text, boxes, lines, blending)
//!   on frames and RGB images; [`render_iso_with_color_bar`] puts a value scale over
//!   an iso render.
//!
//! World frame: Z up, millimetres. Bad input (empty image, NaN in a pose) gives a
//! [`RenderError`], never a panic.

mod camera;
mod colorbar;
pub mod draw;
mod error;
mod frame;
mod glyph;
mod render;
mod scene;
mod trace;

pub use camera::{OrthoCamera, OrthoOptions, PinholeCamera, View};
pub use colorbar::{ColorBar, render_iso_with_color_bar};
pub use error::{MAX_PIXELS, RenderError};
pub use frame::{Frame, Gray16Image, side_by_side};
pub use render::{
    PINHOLE_BACKGROUND, Shading, render_ortho, render_ortho_shaded, render_pinhole,
    render_pinhole_shaded,
};
pub use scene::{
    Ground, HIGHLIGHT_RED, HIGHLIGHT_WHITE, PrimShape, Primitive, Scene, Style, scene_from_blocks,
};
pub use trace::{RayHit, raycast};
