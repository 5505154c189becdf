//! The twin's camera: renders the tray as the wrist camera, as mounted, sees it from
//! the capture pose (blox-render's ray caster: colour, z-depth), degrades it like a stereo
//! camera (the perception crate's [`NoiseModel`] parameters), and runs the Phase
//! III-a pipeline ([`blox_perception::perceive`]) on it.
//!
//! The noise is applied here rather than by `blox_perception::synth`, whose
//! generator places its own random blocks; the model is the same: depth sigma
//! growing with distance squared, dropouts at depth edges and at random, colour
//! noise.

use crate::world::TwinWorld;
use blox_core::rng::ChaCha8Rng;
use blox_core::{BlockSet, Shape};
use blox_perception::synth::{NoiseModel, add_noise};
use blox_perception::{CameraModel, PerceptionParams, PerceptionReport, RgbdFrame, Tray, perceive};
use blox_render::{Ground, Primitive, Scene, Shading, render_pinhole_shaded};
use blox_robot::math::MM_PER_M;
use blox_robot::workcell::Workcell;
use glam::{DQuat, DVec3};

/// Instance ids of fixtures in the render (blocks are 1..).
const FIXTURE_ID: u32 = 60000;

pub struct Vision {
    pub camera: CameraModel,
    pub tray: Tray,
    pub noise: NoiseModel,
    pub params: PerceptionParams,
}

impl Vision {
    /// The wrist camera as mounted, at the capture pose: its optical frame is the
    /// flange's at the capture TCP times the workcell's `flange_to_camera` (tilt
    /// and offset included), so the twin sees the perspective the real cell's
    /// camera sees; the principal point is the image centre.
    pub fn new(w: &Workcell, noise: NoiseModel, params: PerceptionParams) -> Vision {
        let cam = w.capture_camera();
        let c = &w.camera;
        let camera = CameraModel {
            fx: c.fx_px,
            fy: c.fy_px,
            cx: (c.width_px as f64 - 1.0) / 2.0,
            cy: (c.height_px as f64 - 1.0) / 2.0,
            width: c.width_px,
            height: c.height_px,
            rotation: DQuat::from_mat3(&cam.rot).normalize(),
            position_mm: cam.pos * MM_PER_M,
        };
        let tray = w.perception_tray();
        Vision {
            camera,
            tray,
            noise,
            params,
        }
    }

    /// What the camera sees of the world now.
    pub fn frame(&self, world: &TwinWorld, w: &Workcell, rng: &mut ChaCha8Rng) -> RgbdFrame {
        let mut prims = Vec::new();
        for (i, b) in world.blocks.iter().enumerate() {
            let p = world.pose(i);
            let rot = DQuat::from_mat3(&p.rot).normalize();
            let pos = p.pos * MM_PER_M;
            let e = b.ext * MM_PER_M;
            let col = b.color.map(|c| c as f32);
            prims.push(match b.shape {
                Shape::Cuboid => Primitive::cuboid(e, rot, pos, col, i as u32 + 1),
                Shape::Cylinder => Primitive::cylinder(e.x / 2.0, e.z, rot, pos, col, i as u32 + 1),
            });
        }
        let t = &w.tray;
        let (cx, cy) = (t.center_mm[0], t.center_mm[1]);
        let (iw, ih) = (t.inner_size_mm[0], t.inner_size_mm[1]);
        let (wt, wh) = (t.wall_thickness_mm, t.wall_height_mm);
        let floor = t.floor_z_mm;
        let base = w.table_z_mm;
        let tray_col = [0.55f32, 0.58, 0.62];
        prims.push(Primitive::cuboid(
            DVec3::new(iw + 2.0 * wt, ih + 2.0 * wt, (floor - base).max(1.0)),
            DQuat::IDENTITY,
            DVec3::new(cx, cy, (floor + base) / 2.0),
            tray_col,
            FIXTURE_ID,
        ));
        for (c, s) in [
            ([cx + (iw + wt) / 2.0, cy], [wt, ih + 2.0 * wt]),
            ([cx - (iw + wt) / 2.0, cy], [wt, ih + 2.0 * wt]),
            ([cx, cy + (ih + wt) / 2.0], [iw, wt]),
            ([cx, cy - (ih + wt) / 2.0], [iw, wt]),
        ] {
            prims.push(Primitive::cuboid(
                DVec3::new(s[0], s[1], floor + wh - base),
                DQuat::IDENTITY,
                DVec3::new(c[0], c[1], (floor + wh + base) / 2.0),
                tray_col.map(|v| v * 0.9),
                FIXTURE_ID + 1,
            ));
        }
        let p = &w.tilt_plate;
        prims.push(Primitive::cuboid(
            DVec3::new(p.size_mm[0], p.size_mm[1], p.thickness_mm),
            DQuat::IDENTITY,
            DVec3::new(
                p.center_mm[0],
                p.center_mm[1],
                p.top_z_mm - p.thickness_mm / 2.0,
            ),
            [0.3, 0.3, 0.32],
            FIXTURE_ID + 2,
        ));
        let scene = Scene::new(
            prims,
            Some(Ground {
                z: base,
                grid_mm: 0.0,
                color: [0.45, 0.35, 0.25],
            }),
        );
        let shading = Shading {
            outlines: true,
            ..Shading::default()
        };
        let r = render_pinhole_shaded(&scene, &self.camera.to_pinhole(), &shading, [40, 40, 40])
            .expect("the capture camera is valid");
        let (depth, rgb) = add_noise(&r, &self.noise, None, rng);
        RgbdFrame::new(r.width, r.height, rgb, depth).expect("a rendered frame is consistent")
    }

    /// Perception's detections on a frame.
    pub fn perceive(&self, frame: &RgbdFrame, set: &BlockSet, seed: u64) -> PerceptionReport {
        let params = PerceptionParams {
            seed,
            ..self.params.clone()
        };
        perceive(frame, &self.camera, &self.tray, Some(set), &params).unwrap_or_else(|e| {
            PerceptionReport {
                segmenter: "classical".into(),
                width: frame.width,
                height: frame.height,
                detections: Vec::new(),
                rejected: Vec::new(),
                warnings: vec![format!("perception failed: {e}")],
                elapsed_ms: 0.0,
                labels: Vec::new(),
            }
        })
    }
}
