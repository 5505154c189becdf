//! `bloxnet render`: draw a design (dropped into place) to a PNG.

use crate::error::CliError;
use crate::load;
use blox_render::{OrthoOptions, Style, View, render_ortho, scene_from_blocks};
use serde_json::json;
use std::path::PathBuf;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ViewArg {
    /// Isometric, from the +x/-y/+z side, with ground grid and axis glyph.
    Iso,
    /// Side view looking along -x: y to the right, z up.
    X,
    /// Side view looking along +y: x to the right, z up.
    Y,
    /// From above: x to the right, y up.
    Top,
}

impl From<ViewArg> for View {
    fn from(v: ViewArg) -> View {
        match v {
            ViewArg::Iso => View::Iso,
            ViewArg::X => View::X,
            ViewArg::Y => View::Y,
            ViewArg::Top => View::Top,
        }
    }
}

#[derive(clap::Args)]
pub struct RenderArgs {
    /// Design JSON (dropped into place before rendering; any z in it is ignored).
    pub design: PathBuf,
    #[arg(long, value_enum, default_value = "iso")]
    pub view: ViewArg,
    /// Paint this block (name, or index) red and every other block white.
    #[arg(long, value_name = "NAME")]
    pub highlight: Option<String>,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(16..=8192))]
    pub size: u32,
    /// Fixed scale instead of fitting the structure into the image.
    #[arg(long, value_name = "MM")]
    pub mm_per_px: Option<f64>,
    /// Output PNG.
    #[arg(short, long, value_name = "OUT.png")]
    pub output: PathBuf,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &RenderArgs) -> Result<i32, CliError> {
    let design = load::design_unchecked(&args.design)?;
    let style = match &args.highlight {
        Some(key) => Style::Highlight(load::block_index(&design, key)?),
        None => Style::Design,
    };
    if let Some(s) = args.mm_per_px
        && !(s.is_finite() && s > 0.0)
    {
        return Err(CliError::Usage(format!(
            "--mm-per-px must be a positive number, got {s}"
        )));
    }
    let scene = scene_from_blocks(&design.blocks, &style);
    let mut opts = OrthoOptions::new(args.view.into(), args.size);
    opts.mm_per_px = args.mm_per_px;
    let frame = render_ortho(&scene, &opts).map_err(|e| CliError::Usage(e.to_string()))?;
    // The error names the file already.
    frame
        .save_rgb_png(&args.output)
        .map_err(|e| CliError::Run(e.to_string()))?;
    let view = View::from(args.view).name();
    if args.json {
        println!(
            "{}",
            json!({"output": args.output, "view": view, "width": frame.width, "height": frame.height,
                   "blocks": design.blocks.len(), "highlight": args.highlight})
        );
    } else {
        println!(
            "wrote {} ({view} view, {}x{})",
            args.output.display(),
            frame.width,
            frame.height
        );
    }
    Ok(0)
}
