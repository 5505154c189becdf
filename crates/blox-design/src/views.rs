//! Images and physics of one design, as the pipeline needs them: PNG bytes of a
//! view (fitted to the structure, so large designs are never cropped), the state
//! after simulation drawn with each block's final pose (tilt included), the
//! stability check of every prefix with a single "badness" number, and the
//! robustness verdict (blox-equilibrium: static margin and jittered copies).

use blox_core::{Block, Design};
use blox_equilibrium::{
    RobustOptions, Robustness, StabilityOptions, check_robust, check_stability_with,
};
use blox_render::{
    Frame, Ground, HIGHLIGHT_RED, HIGHLIGHT_WHITE, OrthoOptions, Primitive, RenderError, Scene,
    Style, View, render_ortho, scene_from_blocks,
};
use blox_sim::{
    BlockPose, Decider, PhysicsParams, StabilityReport, drop_design, simulate_blocks,
    stability::judge,
};
use glam::DVec3;
use serde::Serialize;
use std::io::Cursor;

/// One CPU job at a time, first come first served. Each job (a stability check, a
/// render) already uses every core through rayon; running them one after another
/// instead of interleaved lets the candidate that got there first continue to its
/// next network call while the others compute (interleaved, all ten checks of a run
/// finished together, at the time of the last).
static CPU_GATE: tokio::sync::Semaphore = tokio::sync::Semaphore::const_new(1);

/// Runs CPU work `f` on tokio's blocking pool, behind the FIFO gate.
pub async fn cpu<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let _permit = CPU_GATE.acquire().await.expect("the gate never closes");
    match tokio::task::spawn_blocking(f).await {
        Ok(v) => v,
        Err(e) => std::panic::resume_unwind(e.into_panic()),
    }
}

/// PNG bytes of a frame.
pub fn png_bytes(frame: &Frame) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    image::DynamicImage::ImageRgb8(frame.rgb_image())
        .write_to(&mut out, image::ImageFormat::Png)
        .expect("PNG encoding into memory");
    out.into_inner()
}

/// `view` of `blocks` (already dropped) in `style`, `size` px square, as PNG.
pub fn render_view(
    blocks: &[Block],
    style: &Style,
    view: View,
    size: u32,
) -> Result<Vec<u8>, RenderError> {
    let scene = scene_from_blocks(blocks, style);
    render_ortho(&scene, &OrthoOptions::new(view, size)).map(|f| png_bytes(&f))
}

/// Iso view of the blocks where they ended after simulation. With `highlight`, that
/// block is red and the rest white; else design colours.
pub fn render_after(
    blocks: &[Block],
    highlight: Option<usize>,
    params: &PhysicsParams,
    size: u32,
) -> Result<Vec<u8>, RenderError> {
    let poses: Vec<BlockPose> = simulate_blocks(blocks, params)
        .iter()
        .map(|m| m.final_pose)
        .collect();
    render_poses(blocks, &poses, highlight, size)
}

/// Iso view of `blocks` at the given poses (any rotation, tilt included).
pub fn render_poses(
    blocks: &[Block],
    poses: &[BlockPose],
    highlight: Option<usize>,
    size: u32,
) -> Result<Vec<u8>, RenderError> {
    let prims: Vec<Primitive> = blocks
        .iter()
        .zip(poses)
        .enumerate()
        .map(|(i, (b, pose))| {
            let color = match highlight {
                Some(h) if h == i => HIGHLIGHT_RED,
                Some(_) => HIGHLIGHT_WHITE,
                None => [b.color[0] as f32, b.color[1] as f32, b.color[2] as f32],
            };
            let mut p = Primitive::from_block(b, color, i as u32 + 1);
            p.rotation = pose.rotation;
            p.translation = DVec3::from_array(pose.position_mm);
            p
        })
        .collect();
    let scene = Scene::new(prims, Some(Ground::default()));
    render_ortho(&scene, &OrthoOptions::new(View::Iso, size)).map(|f| png_bytes(&f))
}

/// A design dropped into place and checked at every prefix.
#[derive(Clone, Debug)]
pub struct Checked {
    /// The design with every `position.z` set by the drop.
    pub design: Design,
    pub report: StabilityReport,
    /// Worst motion of any block in any prefix, relative to the limits:
    /// `max(displacement / max_displacement, rotation / max_rotation)`. At most 1 when
    /// stable; lower is more robust (this is the "stability margin" of the selection).
    pub badness: f64,
    /// Blocks of the whole design that moved past a limit in its own simulation.
    pub moved_blocks: usize,
    /// The iso view of the dropped design, when it was rendered with the check
    /// ([`check_and_render`]).
    pub iso_png: Option<Result<Vec<u8>, String>>,
    /// The robustness verdict once judged ([`judge_robustness`]); `Err` when it
    /// cannot be had (the analysis refused the input).
    pub robustness: Option<Result<Robustness, String>>,
}

/// How well a design stands, worst first: the order in which Phase I prefers
/// designs (a robust design over a merely stable one, that over one that falls).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Standing {
    /// Falls in the simulation.
    Unstable,
    /// Stands as designed, but is not robust (or robustness is unknown).
    Stable,
    /// Stands, and passes the robustness test.
    Robust,
}

impl Standing {
    pub fn of(stable: bool, robust: bool) -> Standing {
        match (stable, robust) {
            (false, _) => Standing::Unstable,
            (true, false) => Standing::Stable,
            (true, true) => Standing::Robust,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Standing::Unstable => "unstable",
            Standing::Stable => "stable",
            Standing::Robust => "robust",
        }
    }
}

impl Checked {
    pub fn stable(&self) -> bool {
        self.report.stable
    }
    /// Judged and robust.
    pub fn robust(&self) -> bool {
        matches!(&self.robustness, Some(Ok(r)) if r.robust)
    }
    pub fn standing(&self) -> Standing {
        Standing::of(self.stable(), self.robust())
    }
    /// Where every block of the first `n` ended in that prefix's simulation, so the
    /// "after simulation" views need no second simulation.
    pub fn final_poses(&self, n: usize) -> Vec<BlockPose> {
        self.report.prefixes[n - 1]
            .motions
            .iter()
            .map(|m| m.final_pose)
            .collect()
    }
}

/// Drops `design` and checks every prefix (CPU work: call it off the async threads).
///
/// The verdicts are the hybrid's (`blox_equilibrium::check_stability`), with the
/// first unstable prefix always simulated, so that its motions keep the final
/// poses the feedback and the "after simulation" views show.
pub fn check_design(design: &Design, params: &PhysicsParams) -> Checked {
    let mut d = design.clone();
    drop_design(&mut d);
    let opts = StabilityOptions {
        simulate_first_unstable: true,
        ..StabilityOptions::default()
    };
    let mut report = check_stability_with(&d.blocks, params, &opts).report;
    // The whole design's "after" poses are drawn too (run.rs): simulate it if it
    // fell and the static check decided it.
    if let Some(last) = report.prefixes.last_mut()
        && !last.stable
        && last.method == Decider::Equilibrium
    {
        *last = judge(last.n, simulate_blocks(&d.blocks, params), params);
    }
    let badness = report
        .prefixes
        .iter()
        .map(|p| {
            (p.max_disp_mm / params.max_displacement_mm)
                .max(p.max_rot_rad / params.max_rotation_rad)
        })
        .fold(0.0, f64::max);
    let moved_blocks = report
        .prefixes
        .last()
        .map(|p| {
            p.motions
                .iter()
                .filter(|m| {
                    m.distance_mm > params.max_displacement_mm
                        || m.rotation_rad > params.max_rotation_rad
                })
                .count()
        })
        .unwrap_or(0);
    Checked {
        design: d,
        report,
        badness,
        moved_blocks,
        iso_png: None,
        robustness: None,
    }
}

/// Judges the robustness of a checked design (CPU work: the static analysis of
/// every prefix and `opts.copies` jittered simulations).
pub fn judge_robustness(c: &mut Checked, params: &PhysicsParams, opts: &RobustOptions) {
    c.robustness = Some(check_robust(&c.design.blocks, params, opts).map_err(|e| e.to_string()));
}

/// [`check_design`] and the iso view of the dropped design, as one CPU job (the
/// candidate needs both before its rating call).
pub fn check_and_render(design: &Design, params: &PhysicsParams, size: u32) -> Checked {
    let mut c = check_design(design, params);
    c.iso_png = Some(
        render_view(&c.design.blocks, &Style::Design, View::Iso, size).map_err(|e| e.to_string()),
    );
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The "after" poses are where the prefix's blocks really ended: a beam tipped
    /// off its post ends low and tilted, the post stays.
    #[test]
    fn final_poses_show_what_fell() {
        let d = Design::from_json_str(
            r#"[{"name": "post", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 50}, "position": {"x": 0, "y": 0}},
                {"name": "beam", "shape": "cuboid", "dimensions": {"x": 100, "y": 25, "z": 25}, "position": {"x": 40, "y": 0}}]"#,
            "t",
        )
        .unwrap();
        let c = check_design(&d, &PhysicsParams::default());
        assert!(!c.stable());
        let after = c.final_poses(2);
        assert_eq!(after.len(), 2);
        assert!(
            after[0].distance_mm(&BlockPose::of(&c.design.blocks[0])) < 1.0,
            "the post stays"
        );
        assert!(
            after[1].position_mm[2] < 50.0,
            "the beam fell: z {}",
            after[1].position_mm[2]
        );
        assert!(
            c.report.prefixes[1].motions[1].final_tilt_deg > 20.0,
            "and lies tilted"
        );
        assert_eq!(
            after[1].position_mm,
            c.report.prefixes[1].motions[1].final_position_mm
        );
    }
}
