//! `bloxnet perceive`: blocks (and a block set) from a top-down RGB-D frame; and
//! `bloxnet synth`: synthetic frames with ground truth for trials and tests.

use crate::error::CliError;
use crate::load;
use blox_core::{BlockSet, Dimensions};
use blox_perception::eval::{score_frame, summarize};
use blox_perception::synth::{NoiseModel, SynthParams, generate, write_frame};
use blox_perception::{
    CameraModel, PerceptionError, PerceptionParams, PerceptionReport, RgbdFrame, Tray, perceive,
    to_blockset,
};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct PerceiveArgs {
    /// Colour image (PNG).
    #[arg(long, value_name = "C.png")]
    pub rgb: PathBuf,
    /// Depth image: 16-bit grayscale PNG, z-depth in mm times the depth scale (0 = no data).
    #[arg(long, value_name = "D.png")]
    pub depth: PathBuf,
    /// Camera JSON: fx, fy, cx, cy, width, height and the camera-to-world pose
    /// (position_mm + quaternion {w,x,y,z}, or a 4x4 matrix); may hold the tray.
    #[arg(long, value_name = "CAM.json")]
    pub camera: PathBuf,
    /// Tray JSON (floor_z_mm or plane, outline_mm); default: the camera file's
    /// "tray", else a floor at z = 0 with no outline.
    #[arg(long, value_name = "TRAY.json")]
    pub tray: Option<PathBuf>,
    /// Block set to match detections to (official format).
    #[arg(long, value_name = "F")]
    pub blockset: Option<PathBuf>,
    /// Depth PNG units per mm; default: the camera file's depth_units_per_mm, else 1.
    #[arg(long, value_name = "S")]
    pub depth_scale: Option<f64>,
    /// Print the block set seen (types with counts, official format) instead of the
    /// detections.
    #[arg(long)]
    pub as_blockset: bool,
    /// Round the sizes of types inferred without a block set to this (mm).
    #[arg(long, value_name = "MM", default_value_t = 1.0)]
    pub round_mm: f64,
    /// Write the frame with masks, boxes and labels drawn on it.
    #[arg(long, value_name = "OUT.png")]
    pub debug_image: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn input(e: PerceptionError) -> CliError {
    match e {
        PerceptionError::Input(i) => CliError::Input(i),
        PerceptionError::Write { path, reason } => {
            CliError::Usage(format!("cannot write {path}: {reason}"))
        }
    }
}

/// The frame, camera and tray of the three files `bloxnet perceive` reads (also
/// `assemble --capture-cmd`'s captures): the tray from `tray` (a tray file), else the
/// camera file's `tray`, else `default_tray`; the depth scale from `depth_scale`,
/// else the camera file's `depth_units_per_mm`, else 1.
pub fn read_frame_files(
    rgb: &Path,
    depth: &Path,
    camera: &Path,
    tray: Option<&Path>,
    default_tray: Tray,
    depth_scale: Option<f64>,
) -> Result<(RgbdFrame, CameraModel, Tray), CliError> {
    let (camera, cam_file) = CameraModel::from_file(camera).map_err(input)?;
    let tray = match tray {
        Some(p) => Tray::from_file(p)?,
        None => cam_file.tray.clone().unwrap_or(default_tray),
    };
    let scale = depth_scale.or(cam_file.depth_units_per_mm).unwrap_or(1.0);
    if !(scale.is_finite() && scale > 0.0) {
        return Err(CliError::Usage(format!(
            "--depth-scale must be a positive number (units per mm), got {scale}"
        )));
    }
    let frame = blox_perception::io::read_frame(rgb, depth, scale).map_err(input)?;
    Ok((frame, camera, tray))
}

pub fn run(args: &PerceiveArgs) -> Result<i32, CliError> {
    let (frame, camera, tray) = read_frame_files(
        &args.rgb,
        &args.depth,
        &args.camera,
        args.tray.as_deref(),
        Tray::default(),
        args.depth_scale,
    )?;
    if !(args.round_mm.is_finite() && args.round_mm >= 0.0) {
        return Err(CliError::Usage(format!(
            "--round-mm must be 0 or more, got {}",
            args.round_mm
        )));
    }
    let set = match &args.blockset {
        Some(p) => Some(load::blockset(Some(p))?),
        None => None,
    };
    let report = perceive(
        &frame,
        &camera,
        &tray,
        set.as_ref(),
        &PerceptionParams::default(),
    )
    .map_err(input)?;
    if let Some(out) = &args.debug_image {
        let img = blox_perception::debug::debug_image(&frame, &camera, &report);
        blox_perception::io::write_rgb_png(out, frame.width, frame.height, &img).map_err(input)?;
    }
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if args.as_blockset {
        let seen = to_blockset(&report.detections, set.as_ref(), args.round_mm);
        if seen.types.is_empty() {
            eprintln!("warning: no blocks seen: the block set is empty");
        }
        print_out(&serde_json::to_string_pretty(&seen.to_value()).unwrap());
        return Ok(0);
    }
    if args.json {
        print_out(
            &serde_json::to_string_pretty(&json!({
                "rgb": args.rgb,
                "depth": args.depth,
                "camera": args.camera,
                "blockset": args.blockset,
                "debug_image": args.debug_image,
                "segmenter": report.segmenter,
                "width": report.width,
                "height": report.height,
                "detections": report.detections,
                "rejected": report.rejected,
                "warnings": report.warnings,
                "elapsed_ms": report.elapsed_ms,
            }))
            .unwrap(),
        );
    } else {
        print_table(args, &report);
    }
    Ok(0)
}

/// Prints to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn print_out(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{text}");
}

fn print_table(args: &PerceiveArgs, r: &PerceptionReport) {
    println!(
        "{}: {} block(s) seen, {} region(s) rejected  ({:.0} ms, {} segmenter)",
        args.rgb.display(),
        r.detections.len(),
        r.rejected.len(),
        r.elapsed_ms,
        r.segmenter
    );
    if r.detections.is_empty() {
        return;
    }
    println!(
        "{:>3}  {:<9} {:<22} {:>8} {:>8} {:>7} {:>7} {:>3}  {:<26} {:>5}",
        "id", "shape", "size mm", "x mm", "y mm", "z mm", "yaw", "up", "type", "conf"
    );
    for d in &r.detections {
        let size = match d.dimensions {
            Dimensions::Cuboid { x, y, z } => format!("{x:.1} x {y:.1} x {z:.1}"),
            Dimensions::Cylinder { radius, height } => {
                format!(
                    "r {radius:.1} h {height:.1}{}",
                    if d.lying { " lying" } else { "" }
                )
            }
        };
        println!(
            "{:>3}  {:<9} {:<22} {:>8.1} {:>8.1} {:>7.1} {:>7.1} {:>3}  {:<26} {:>5.2}",
            d.id,
            d.shape.as_str(),
            size,
            d.position_mm[0],
            d.position_mm[1],
            d.position_mm[2],
            d.yaw_deg,
            d.up_axis.map_or("-", |a| a.as_str()),
            d.matched_type.as_deref().unwrap_or("-"),
            d.confidence
        );
    }
}

#[derive(clap::Args)]
pub struct SynthArgs {
    /// Output folder: rgb.png, depth.png, ids.png, camera.json (with the tray) and
    /// truth.json; with --frames > 1, one sub-folder frame_SEED per frame.
    #[arg(short, long, value_name = "DIR")]
    pub out: PathBuf,
    /// Block set whose blocks are put in the tray; default: the paper's printed blocks.
    #[arg(long, value_name = "F")]
    pub blockset: Option<PathBuf>,
    /// Seed of the first frame (the next frames use the following seeds).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Blocks per frame (at most the set's total); default: all of them.
    #[arg(long)]
    pub blocks: Option<usize>,
    /// How many frames to write.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=10000))]
    pub frames: u64,
    /// Chance that a block is put against an earlier one (0-1).
    #[arg(long, default_value_t = 0.35)]
    pub touch: f64,
    /// Camera height above the tray floor (mm).
    #[arg(long, default_value_t = 800.0)]
    pub camera_height_mm: f64,
    /// No dark seam where blocks meet (the hard case for splitting touching blocks).
    #[arg(long)]
    pub no_seams: bool,
    /// Exact renders: no depth noise, dropouts or colour noise.
    #[arg(long)]
    pub no_noise: bool,
    /// Also run perception on each frame and report the acceptance numbers.
    #[arg(long)]
    pub evaluate: bool,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run_synth(args: &SynthArgs) -> Result<i32, CliError> {
    let set: BlockSet = load::blockset(args.blockset.as_deref())?;
    if !(0.0..=1.0).contains(&args.touch) {
        return Err(CliError::Usage(format!(
            "--touch must be a probability 0..1, got {}",
            args.touch
        )));
    }
    if !(args.camera_height_mm.is_finite() && (200.0..=5000.0).contains(&args.camera_height_mm)) {
        return Err(CliError::Usage(format!(
            "--camera-height-mm must be 200 to 5000, got {}",
            args.camera_height_mm
        )));
    }
    let mut frames = Vec::new();
    let mut scores = Vec::new();
    for i in 0..args.frames {
        let params = SynthParams {
            seed: args.seed + i,
            blocks: args.blocks.unwrap_or(set.total_blocks() as usize),
            touch_probability: args.touch,
            camera_height_mm: args.camera_height_mm,
            seams: !args.no_seams,
            noise: if args.no_noise {
                NoiseModel::none()
            } else {
                NoiseModel::default()
            },
            ..SynthParams::default()
        };
        let f = generate(&set, &params).map_err(input)?;
        let dir = if args.frames == 1 {
            args.out.clone()
        } else {
            args.out.join(format!("frame_{}", params.seed))
        };
        write_frame(&dir, &f).map_err(input)?;
        let touching = f
            .truth
            .blocks
            .iter()
            .filter(|b| !b.touching.is_empty())
            .count();
        let mut entry = json!({
            "dir": dir,
            "seed": params.seed,
            "blocks": f.truth.blocks.len(),
            "touching": touching,
            "unplaced": f.truth.unplaced,
        });
        if args.evaluate {
            let r = perceive(
                &f.frame,
                &f.camera,
                &f.tray,
                Some(&set),
                &PerceptionParams::default(),
            )
            .map_err(input)?;
            let s = score_frame(&f.truth.blocks, &r.detections);
            entry["detected"] = json!(r.detections.len());
            entry["missed"] = json!(s.missed.len());
            entry["spurious"] = json!(s.spurious.len());
            scores.push(s);
        }
        if !args.json {
            println!(
                "{}: seed {}, {} blocks ({} touching){}",
                dir.display(),
                params.seed,
                f.truth.blocks.len(),
                touching,
                if f.truth.unplaced.is_empty() {
                    String::new()
                } else {
                    format!(", {} did not fit", f.truth.unplaced.len())
                }
            );
        }
        frames.push(entry);
    }
    let summary = args.evaluate.then(|| summarize(&scores));
    if args.json {
        print_out(
            &serde_json::to_string_pretty(
                &json!({"out": args.out, "frames": frames, "evaluation": summary}),
            )
            .unwrap(),
        );
    } else if let Some(s) = summary {
        println!(
            "evaluation over {} frames: recall {:.3}, precision {:.3}; position median {:.2} mm, p95 {:.2} mm; \
yaw median {:.2} deg; size error max {:.2} mm; shape {:.3}, up axis {:.3}, type {:.3}",
            s.frames,
            s.recall,
            s.precision,
            s.position_median_mm,
            s.position_p95_mm,
            s.yaw_median_deg,
            s.dimension_max_mm,
            s.shape_accuracy,
            s.up_axis_accuracy,
            s.type_accuracy
        );
    }
    Ok(0)
}
