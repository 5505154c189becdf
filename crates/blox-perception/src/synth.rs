//! Synthetic RGB-D frames with ground truth, for tests, trials and the digital twin.
//!
//! A block set's blocks lie in random stable poses in a tray (a floor slab with four
//! walls, as render primitives) under a top-down pinhole camera; the Core renderer
//! draws colour, exact z-depth and instance ids; a seeded noise model then degrades
//! them like a stereo camera would:
//!
//! - depth noise: Gaussian with sigma = `depth_sigma_at_1m_mm * (z / 1 m)^2`
//!   (stereo error grows with distance squared), then quantised to the PNG's unit;
//! - dropouts: depth 0 with probability `edge_dropout` at pixels next to a depth step
//!   of more than `edge_step_mm` (stereo fails at occlusion edges), plus
//!   `random_dropout` everywhere;
//! - colour: Gaussian noise of `color_sigma` (0-255 units) per channel.
//!
//! Stable poses: a cuboid rests on one of its faces (any of its three axes up, yaw
//! uniform); a cylinder stands on a cap or lies on its side (lying only when its
//! height is at least its radius: a thin disc on its rim rolls away). Footprints are
//! placed by rejection sampling; with `touch_probability` a block is put against an
//! already placed one (sharing a face, or within `touch_gap_mm`).

use crate::camera::CameraModel;
use crate::frame::RgbdFrame;
use crate::tray::Tray;
use blox_core::rng::{ChaCha8Rng, seeded};
use blox_core::{Axis, BlockSet, Dimensions, Shape};
use blox_render::{Ground, Primitive, Scene, Shading, render_pinhole_shaded};
use glam::{DQuat, DVec2, DVec3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

/// The noise model (all seeded by the frame's seed).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NoiseModel {
    /// Depth noise sigma at 1 m (mm); it grows with distance squared.
    pub depth_sigma_at_1m_mm: f64,
    /// Probability that a pixel next to a depth step loses its depth.
    pub edge_dropout: f64,
    /// Depth steps larger than this (mm) between neighbours count as edges.
    pub edge_step_mm: f64,
    /// Probability that any pixel loses its depth.
    pub random_dropout: f64,
    /// Colour noise sigma per channel (0-255).
    pub color_sigma: f64,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel {
            depth_sigma_at_1m_mm: 1.5,
            edge_dropout: 0.5,
            edge_step_mm: 8.0,
            random_dropout: 0.002,
            color_sigma: 3.0,
        }
    }
}

impl NoiseModel {
    /// No noise at all (exact renders).
    pub fn none() -> Self {
        NoiseModel {
            depth_sigma_at_1m_mm: 0.0,
            edge_dropout: 0.0,
            edge_step_mm: 8.0,
            random_dropout: 0.0,
            color_sigma: 0.0,
        }
    }
}

/// What to generate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SynthParams {
    pub seed: u64,
    /// How many blocks to put in the tray (at most the set's total; fewer if the
    /// sampler cannot fit them).
    pub blocks: usize,
    /// Chance that a block is placed touching an earlier one.
    pub touch_probability: f64,
    /// Largest gap (mm) between blocks placed "touching" (0 = sharing a face).
    pub touch_gap_mm: f64,
    /// Smallest gap (mm) between blocks that are not touching.
    pub clearance_mm: f64,
    /// Inner size of the tray (mm).
    pub tray_mm: [f64; 2],
    pub wall_height_mm: f64,
    pub wall_thickness_mm: f64,
    /// Camera height above the tray floor (mm), before jitter.
    pub camera_height_mm: f64,
    /// Random camera offset (mm), tilt (deg) and turn about the vertical (deg), each
    /// up to this much.
    pub camera_jitter: [f64; 3],
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    /// Depth PNG units per mm.
    pub depth_units_per_mm: f64,
    /// Draw a dark line where two blocks meet (the visible seam between real blocks).
    pub seams: bool,
    pub noise: NoiseModel,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            seed: 0,
            blocks: 21,
            touch_probability: 0.35,
            touch_gap_mm: 0.5,
            clearance_mm: 3.0,
            tray_mm: [440.0, 330.0],
            wall_height_mm: 40.0,
            wall_thickness_mm: 8.0,
            camera_height_mm: 800.0,
            camera_jitter: [15.0, 1.0, 4.0],
            width: 1280,
            height: 720,
            fx: 900.0,
            fy: 900.0,
            depth_units_per_mm: 1.0,
            seams: true,
            noise: NoiseModel::default(),
        }
    }
}

impl SynthParams {
    /// Frame `index` of the acceptance set: seed `1000 + index`, all 21 printed
    /// blocks in every fifth frame, else 1 to 21 blocks cycling; defaults otherwise
    /// (seams drawn, stereo-like noise, touching neighbours).
    pub fn trial(index: u64) -> SynthParams {
        SynthParams {
            seed: 1000 + index,
            blocks: if matches!(index % 5, 0) {
                21
            } else {
                1 + (index as usize * 13) % 21
            },
            ..SynthParams::default()
        }
    }
}

/// One block as placed, in the terms a detection uses.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthBlock {
    /// Instance id in the id image (1-based).
    pub id: u32,
    pub type_name: String,
    pub shape: Shape,
    pub lying: bool,
    /// The type's own dimensions.
    pub type_dimensions: Dimensions,
    /// As placed, in the detection's convention: cuboid x along `yaw_deg`, y, z up;
    /// cylinder radius and height along its own axis.
    pub dimensions: Dimensions,
    /// Extents along the block's x and y as it lies (mm).
    pub footprint_mm: [f64; 2],
    pub height_mm: f64,
    /// Centre of the block (world, mm).
    pub position_mm: [f64; 3],
    /// Direction of the placed x axis (cuboid) or the lying cylinder's axis (deg).
    pub yaw_deg: f64,
    /// The type's axis pointing up (cylinders: z upright, x lying).
    pub up_axis: Axis,
    /// The type's axes along the placed x, y, z.
    pub axes: [Axis; 3],
    /// Type frame to world.
    pub rotation: crate::camera::Quaternion,
    pub color: [f64; 3],
    /// Ids of blocks placed against this one.
    pub touching: Vec<u32>,
}

/// Ground truth written beside a synthetic frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Truth {
    pub seed: u64,
    pub params: SynthParams,
    /// Blocks asked for but not placed (no room found).
    pub unplaced: Vec<String>,
    pub blocks: Vec<TruthBlock>,
}

/// A generated frame with its camera, tray and truth.
#[derive(Clone, Debug)]
pub struct SynthFrame {
    pub frame: RgbdFrame,
    /// Noise-free instance ids (0 = tray, table or background).
    pub ids: Vec<u32>,
    pub camera: CameraModel,
    pub tray: Tray,
    pub truth: Truth,
}

/// Colours of the printed blocks (a few, so same-colour neighbours happen).
const PALETTE: [[f64; 3]; 7] = [
    [0.85, 0.20, 0.18],
    [0.20, 0.62, 0.25],
    [0.18, 0.35, 0.80],
    [0.95, 0.80, 0.15],
    [0.95, 0.50, 0.10],
    [0.60, 0.30, 0.70],
    [0.92, 0.92, 0.90],
];

const TRAY_COLOR: [f32; 3] = [0.55, 0.58, 0.62];
const TABLE_COLOR: [f32; 3] = [0.45, 0.35, 0.25];
/// Ids of the tray's floor and walls (blocks are 1..=n).
pub const TRAY_ID: u32 = 60000;

#[derive(Clone, Copy, Debug)]
enum Footprint {
    Rect { c: DVec2, axis: DVec2, half: DVec2 },
    Disc { c: DVec2, r: f64 },
}

impl Footprint {
    fn center(&self) -> DVec2 {
        match *self {
            Footprint::Rect { c, .. } | Footprint::Disc { c, .. } => c,
        }
    }
    fn moved(self, c: DVec2) -> Footprint {
        match self {
            Footprint::Rect { axis, half, .. } => Footprint::Rect { c, axis, half },
            Footprint::Disc { r, .. } => Footprint::Disc { c, r },
        }
    }
    /// Extreme points, for the tray check.
    fn extreme(&self, dir: DVec2) -> f64 {
        match *self {
            Footprint::Rect { c, axis, half } => {
                c.dot(dir) + half.x * axis.dot(dir).abs() + half.y * axis.perp().dot(dir).abs()
            }
            Footprint::Disc { c, r } => c.dot(dir) + r,
        }
    }
}

/// A lower bound of the distance between two footprints (negative: overlap).
fn gap(a: &Footprint, b: &Footprint) -> f64 {
    match (*a, *b) {
        (Footprint::Disc { c: c1, r: r1 }, Footprint::Disc { c: c2, r: r2 }) => {
            (c1 - c2).length() - r1 - r2
        }
        (Footprint::Rect { c, axis, half }, Footprint::Disc { c: d, r })
        | (Footprint::Disc { c: d, r }, Footprint::Rect { c, axis, half }) => {
            let q = d - c;
            let l = DVec2::new(q.dot(axis), q.dot(axis.perp()));
            let out = (l.abs() - half).max(DVec2::ZERO);
            let inside = (l.abs() - half).max_element().min(0.0);
            out.length() + inside - r
        }
        (
            Footprint::Rect {
                c: c1,
                axis: a1,
                half: h1,
            },
            Footprint::Rect {
                c: c2,
                axis: a2,
                half: h2,
            },
        ) => {
            let ext = |c: DVec2, a: DVec2, h: DVec2, n: DVec2| {
                let m = c.dot(n);
                let e = h.x * a.dot(n).abs() + h.y * a.perp().dot(n).abs();
                (m - e, m + e)
            };
            [a1, a1.perp(), a2, a2.perp()]
                .into_iter()
                .map(|n| {
                    let (lo1, hi1) = ext(c1, a1, h1, n);
                    let (lo2, hi2) = ext(c2, a2, h2, n);
                    (lo2 - hi1).max(lo1 - hi2)
                })
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }
}

/// A block's pose before it gets a position.
#[derive(Clone, Debug)]
struct Posed {
    type_index: usize,
    lying: bool,
    up: Axis,
    axes: [Axis; 3],
    /// Extents along the placed x and y, and the height.
    size: DVec3,
    /// Type frame to the placed frame (before yaw).
    base: DQuat,
    yaw: f64,
}

fn random_pose(set: &BlockSet, k: usize, rng: &mut ChaCha8Rng) -> Posed {
    let t = &set.types[k];
    let yaw = rng.random_range(0.0..std::f64::consts::TAU);
    match t.dimensions {
        Dimensions::Cuboid { x, y, z } => {
            let up = [Axis::X, Axis::Y, Axis::Z][rng.random_range(0..3)];
            let half_turn = std::f64::consts::FRAC_PI_2;
            let (size, base, axes) = match up {
                Axis::Z => (
                    DVec3::new(x, y, z),
                    DQuat::IDENTITY,
                    [Axis::X, Axis::Y, Axis::Z],
                ),
                // Type y up: a quarter turn about x (type z now points along -y).
                Axis::Y => (
                    DVec3::new(x, z, y),
                    DQuat::from_rotation_x(half_turn),
                    [Axis::X, Axis::Z, Axis::Y],
                ),
                // Type x up: a quarter turn about y (type z now points along -x).
                Axis::X => (
                    DVec3::new(z, y, x),
                    DQuat::from_rotation_y(-half_turn),
                    [Axis::Z, Axis::Y, Axis::X],
                ),
            };
            Posed {
                type_index: k,
                lying: false,
                up,
                axes,
                size,
                base,
                yaw,
            }
        }
        Dimensions::Cylinder { radius, height } => {
            let lying = height >= radius && rng.random_bool(0.4);
            if lying {
                Posed {
                    type_index: k,
                    lying,
                    up: Axis::X,
                    axes: [Axis::Z, Axis::Y, Axis::X],
                    size: DVec3::new(height, 2.0 * radius, 2.0 * radius),
                    // The axis (type z) along the placed x.
                    base: DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
                    yaw,
                }
            } else {
                Posed {
                    type_index: k,
                    lying,
                    up: Axis::Z,
                    axes: [Axis::X, Axis::Y, Axis::Z],
                    size: DVec3::new(2.0 * radius, 2.0 * radius, height),
                    base: DQuat::IDENTITY,
                    yaw,
                }
            }
        }
    }
}

fn footprint(set: &BlockSet, p: &Posed, c: DVec2) -> Footprint {
    let round = set.types[p.type_index].shape == Shape::Cylinder && !p.lying;
    if round {
        Footprint::Disc {
            c,
            r: p.size.x / 2.0,
        }
    } else {
        Footprint::Rect {
            c,
            axis: DVec2::from_angle(p.yaw),
            half: p.size.truncate() / 2.0,
        }
    }
}

/// Generates one frame. Never fails for a valid block set and sane parameters; an
/// empty set gives an empty tray.
pub fn generate(
    set: &BlockSet,
    params: &SynthParams,
) -> Result<SynthFrame, crate::PerceptionError> {
    let mut rng = seeded(params.seed);
    let tray = Tray::rectangle(0.0, 0.0, params.tray_mm[0], params.tray_mm[1], 0.0);

    // Which blocks: a random subset of all physical blocks.
    let mut pool: Vec<usize> = set
        .types
        .iter()
        .enumerate()
        .flat_map(|(k, t)| std::iter::repeat_n(k, t.number_available as usize))
        .collect();
    for i in (1..pool.len()).rev() {
        pool.swap(i, rng.random_range(0..=i));
    }
    pool.truncate(params.blocks);
    let mut posed: Vec<Posed> = pool
        .iter()
        .map(|&k| random_pose(set, k, &mut rng))
        .collect();
    // Big footprints first: they are the hard ones to fit.
    posed.sort_by(|a, b| (b.size.x * b.size.y).total_cmp(&(a.size.x * a.size.y)));

    let half_tray = DVec2::new(params.tray_mm[0], params.tray_mm[1]) / 2.0 - 6.0;
    let in_tray = |f: &Footprint| {
        [DVec2::X, -DVec2::X, DVec2::Y, -DVec2::Y]
            .iter()
            .all(|&d| f.extreme(d) <= half_tray.dot(d.abs()))
    };
    let mut placed: Vec<(Posed, Footprint, [f64; 3])> = Vec::new();
    let mut touching: Vec<(usize, usize)> = Vec::new();
    let mut unplaced = Vec::new();
    for mut p in posed {
        let color = PALETTE[rng.random_range(0..PALETTE.len())];
        let mut spot: Option<(Footprint, Option<usize>)> = None;
        if !placed.is_empty() && rng.random_bool(params.touch_probability.clamp(0.0, 1.0)) {
            for _ in 0..40 {
                let a = rng.random_range(0..placed.len());
                let g = rng.random_range(0.0..=params.touch_gap_mm.max(0.0));
                let Some(f) = touching_spot(set, &mut p, &placed[a].1, g, &mut rng) else {
                    continue;
                };
                let ok = in_tray(&f)
                    && placed.iter().enumerate().all(|(j, q)| {
                        let d = gap(&f, &q.1);
                        if j == a {
                            d >= -1e-6
                        } else {
                            d >= params.clearance_mm
                        }
                    });
                if ok {
                    spot = Some((f, Some(a)));
                    break;
                }
            }
        }
        if spot.is_none() {
            for _ in 0..400 {
                p.yaw = rng.random_range(0.0..std::f64::consts::TAU);
                let c = DVec2::new(
                    rng.random_range(-half_tray.x..half_tray.x),
                    rng.random_range(-half_tray.y..half_tray.y),
                );
                let f = footprint(set, &p, c);
                if in_tray(&f) && placed.iter().all(|q| gap(&f, &q.1) >= params.clearance_mm) {
                    spot = Some((f, None));
                    break;
                }
            }
        }
        match spot {
            Some((f, anchor)) => {
                if let Some(a) = anchor {
                    touching.push((a, placed.len()));
                }
                placed.push((p, f, color));
            }
            None => unplaced.push(set.types[p.type_index].name.clone()),
        }
    }

    // Camera: above the tray centre, jittered.
    let [jt, jtilt, jyaw] = params.camera_jitter;
    let off = DVec2::new(rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)) * jt;
    let tilt =
        DVec2::new(rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)) * jtilt.to_radians();
    let turn = rng.random_range(-1.0..=1.0) * jyaw.to_radians();
    let base = CameraModel::top_down(
        DVec3::new(off.x, off.y, 0.0),
        params.camera_height_mm,
        params.fx,
        params.fy,
        params.width,
        params.height,
    );
    let extra = DQuat::from_rotation_z(turn)
        * DQuat::from_rotation_x(tilt.x)
        * DQuat::from_rotation_y(tilt.y);
    let camera = CameraModel {
        rotation: (extra * base.rotation).normalize(),
        ..base
    };

    // Scene: blocks (ids 1..), tray floor and walls, table below.
    let mut prims = Vec::new();
    let mut truth_blocks = Vec::new();
    for (i, (p, f, color)) in placed.iter().enumerate() {
        let id = i as u32 + 1;
        let t = &set.types[p.type_index];
        let c = f.center();
        let pos = DVec3::new(c.x, c.y, p.size.z / 2.0);
        let rot = (DQuat::from_rotation_z(p.yaw) * p.base).normalize();
        let col = color.map(|x| x as f32);
        prims.push(match t.dimensions {
            Dimensions::Cuboid { x, y, z } => {
                Primitive::cuboid(DVec3::new(x, y, z), rot, pos, col, id)
            }
            Dimensions::Cylinder { radius, height } => {
                Primitive::cylinder(radius, height, rot, pos, col, id)
            }
        });
        let dims = match t.dimensions {
            Dimensions::Cuboid { .. } => Dimensions::Cuboid {
                x: p.size.x,
                y: p.size.y,
                z: p.size.z,
            },
            Dimensions::Cylinder { radius, height } => Dimensions::Cylinder { radius, height },
        };
        let mut yaw = p.yaw.to_degrees();
        if t.shape == Shape::Cylinder && !p.lying {
            yaw = 0.0;
        }
        let touch: Vec<u32> = touching
            .iter()
            .filter_map(|&(a, b)| {
                if a == i {
                    Some(b as u32 + 1)
                } else if b == i {
                    Some(a as u32 + 1)
                } else {
                    None
                }
            })
            .collect();
        truth_blocks.push(TruthBlock {
            id,
            type_name: t.name.clone(),
            shape: t.shape,
            lying: p.lying,
            type_dimensions: t.dimensions,
            dimensions: dims,
            footprint_mm: [p.size.x, p.size.y],
            height_mm: p.size.z,
            position_mm: pos.to_array(),
            yaw_deg: yaw,
            up_axis: p.up,
            axes: p.axes,
            rotation: rot.into(),
            color: *color,
            touching: touch,
        });
    }
    let (tw, th) = (params.tray_mm[0], params.tray_mm[1]);
    let (wt, wh) = (params.wall_thickness_mm, params.wall_height_mm);
    let floor_t = 6.0;
    prims.push(Primitive::cuboid(
        DVec3::new(tw + 2.0 * wt, th + 2.0 * wt, floor_t),
        DQuat::IDENTITY,
        DVec3::new(0.0, 0.0, -floor_t / 2.0),
        TRAY_COLOR,
        TRAY_ID,
    ));
    for (c, s) in [
        (
            DVec2::new((tw + wt) / 2.0, 0.0),
            DVec2::new(wt, th + 2.0 * wt),
        ),
        (
            DVec2::new(-(tw + wt) / 2.0, 0.0),
            DVec2::new(wt, th + 2.0 * wt),
        ),
        (DVec2::new(0.0, (th + wt) / 2.0), DVec2::new(tw, wt)),
        (DVec2::new(0.0, -(th + wt) / 2.0), DVec2::new(tw, wt)),
    ] {
        prims.push(Primitive::cuboid(
            DVec3::new(s.x, s.y, wh),
            DQuat::IDENTITY,
            DVec3::new(c.x, c.y, wh / 2.0),
            [
                TRAY_COLOR[0] * 0.9,
                TRAY_COLOR[1] * 0.9,
                TRAY_COLOR[2] * 0.9,
            ],
            TRAY_ID + 1,
        ));
    }
    let scene = Scene::new(
        prims,
        Some(Ground {
            z: -floor_t,
            grid_mm: 0.0,
            color: TABLE_COLOR,
        }),
    );
    let shading = Shading {
        outlines: params.seams,
        ..Shading::default()
    };
    let render = render_pinhole_shaded(&scene, &camera.to_pinhole(), &shading, [40, 40, 40])
        .map_err(|e| {
            crate::PerceptionError::input(
                "synthetic frame parameters",
                blox_core::Problem::new(format!("cannot render: {e}")),
            )
        })?;
    let ids: Vec<u32> = render
        .ids
        .iter()
        .map(|&i| if i >= TRAY_ID { 0 } else { i })
        .collect();
    // Depth as a 16-bit PNG in these units can hold it (1 mm when unset).
    let units = if params.depth_units_per_mm > 0.0 {
        params.depth_units_per_mm
    } else {
        1.0
    };
    let (depth, rgb) = add_noise(&render, &params.noise, Some(units), &mut rng);
    let frame = RgbdFrame::new(render.width, render.height, rgb, depth)?;
    Ok(SynthFrame {
        frame,
        ids,
        camera,
        tray,
        truth: Truth {
            seed: params.seed,
            params: params.clone(),
            unplaced,
            blocks: truth_blocks,
        },
    })
}

/// A footprint for `p` against `anchor` with gap `g`, if the shapes allow one.
fn touching_spot(
    set: &BlockSet,
    p: &mut Posed,
    anchor: &Footprint,
    g: f64,
    rng: &mut ChaCha8Rng,
) -> Option<Footprint> {
    let round = set.types[p.type_index].shape == Shape::Cylinder && !p.lying;
    match *anchor {
        Footprint::Rect { c, axis, half } => {
            // One of the anchor's four sides; its outward normal n and direction t.
            let side = rng.random_range(0..4);
            let (n, t, hn, ht) = match side {
                0 => (axis, axis.perp(), half.x, half.y),
                1 => (-axis, axis.perp(), half.x, half.y),
                2 => (axis.perp(), axis, half.y, half.x),
                _ => (-axis.perp(), axis, half.y, half.x),
            };
            if round {
                let r = p.size.x / 2.0;
                let s = rng.random_range(-ht..=ht) * 0.8;
                return Some(Footprint::Disc {
                    c: c + n * (hn + r + g) + t * s,
                    r,
                });
            }
            // Aligned with the anchor, or turned a quarter.
            let quarter = rng.random_bool(0.5);
            let a_angle = axis.to_angle();
            p.yaw = a_angle
                + if quarter {
                    std::f64::consts::FRAC_PI_2
                } else {
                    0.0
                };
            let my = DVec2::from_angle(p.yaw);
            let half_p = p.size.truncate() / 2.0;
            let en = half_p.x * my.dot(n).abs() + half_p.y * my.perp().dot(n).abs();
            let et = half_p.x * my.dot(t).abs() + half_p.y * my.perp().dot(t).abs();
            // Keep at least 40 % of the shorter side in contact.
            let contact = 0.4 * (2.0 * ht).min(2.0 * et);
            let reach = (ht + et - contact).max(0.0);
            let s = rng.random_range(-reach..=reach);
            Some(Footprint::Rect {
                c: c + n * (hn + en + g) + t * s,
                axis: my,
                half: half_p,
            })
        }
        Footprint::Disc { c, r } => {
            let phi = rng.random_range(0.0..std::f64::consts::TAU);
            let n = DVec2::from_angle(phi);
            if round {
                let r2 = p.size.x / 2.0;
                return Some(Footprint::Disc {
                    c: c + n * (r + r2 + g),
                    r: r2,
                });
            }
            // A rectangle side tangent to the disc, facing it.
            let quarter = rng.random_bool(0.5);
            p.yaw = phi
                + if quarter {
                    std::f64::consts::FRAC_PI_2
                } else {
                    0.0
                };
            let my = DVec2::from_angle(p.yaw);
            let half_p = p.size.truncate() / 2.0;
            let en = half_p.x * my.dot(n).abs() + half_p.y * my.perp().dot(n).abs();
            let f = footprint(set, p, c + n * (r + en + g));
            Some(f.moved(c + n * (r + en + g)))
        }
    }
}

/// A clean render degraded like a stereo camera: depth noise growing with distance,
/// dropouts at depth edges and at random, colour noise, and, with `units_per_mm`,
/// depth rounded to what a 16-bit PNG in those units holds. Returns (depth mm, RGB).
/// The digital twin uses it for its own frames too.
pub fn add_noise(
    f: &blox_render::Frame,
    noise: &NoiseModel,
    units_per_mm: Option<f64>,
    rng: &mut ChaCha8Rng,
) -> (Vec<f32>, Vec<u8>) {
    let (w, h) = (f.width as usize, f.height as usize);
    let clean = &f.depth_mm;
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let quantise = |x: f64| match units_per_mm {
        Some(q) if q > 0.0 => (x * q).round() / q,
        _ => x,
    };
    let mut depth = vec![0.0f32; w * h];
    for v in 0..h {
        for u in 0..w {
            let k = v * w + u;
            let d = clean[k] as f64;
            if d.is_nan() || d <= 0.0 {
                continue;
            }
            let mut edge = false;
            'n: for dv in -1i64..=1 {
                for du in -1i64..=1 {
                    let (x, y) = (u as i64 + du, v as i64 + dv);
                    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                        continue;
                    }
                    let e = clean[y as usize * w + x as usize] as f64;
                    if e.is_nan() || e <= 0.0 || (e - d).abs() > noise.edge_step_mm {
                        edge = true;
                        break 'n;
                    }
                }
            }
            let drop_p = if edge { noise.edge_dropout } else { 0.0 };
            if rng.random_bool(drop_p.clamp(0.0, 1.0))
                || rng.random_bool(noise.random_dropout.clamp(0.0, 1.0))
            {
                continue;
            }
            let sigma = noise.depth_sigma_at_1m_mm * (d / 1000.0).powi(2);
            let noisy = d + sigma * unit.sample(rng);
            depth[k] = quantise(noisy).max(0.0) as f32;
        }
    }
    let rgb = f
        .rgb
        .iter()
        .map(|&c| {
            let n = if noise.color_sigma > 0.0 {
                noise.color_sigma * unit.sample(rng)
            } else {
                0.0
            };
            (c as f64 + n).round().clamp(0.0, 255.0) as u8
        })
        .collect();
    (depth, rgb)
}

/// Writes `rgb.png`, `depth.png`, `ids.png`, `camera.json` (with the tray and depth
/// scale) and `truth.json` into `dir` (created if missing).
pub fn write_frame(dir: &std::path::Path, s: &SynthFrame) -> Result<(), crate::PerceptionError> {
    std::fs::create_dir_all(dir).map_err(|e| crate::PerceptionError::write(dir, e))?;
    let f = &s.frame;
    crate::io::write_rgb_png(&dir.join("rgb.png"), f.width, f.height, &f.rgb)?;
    let units = s.truth.params.depth_units_per_mm;
    crate::io::write_depth_png(
        &dir.join("depth.png"),
        f.width,
        f.height,
        &f.depth_mm,
        units,
    )?;
    let ids: Vec<f32> = s.ids.iter().map(|&i| i as f32).collect();
    crate::io::write_depth_png(&dir.join("ids.png"), f.width, f.height, &ids, 1.0)?;
    let mut cam = s.camera.to_file(Some(units), Some(s.tray.clone()));
    cam.note = Some(format!("synthetic frame, seed {}", s.truth.seed));
    crate::io::write_json(&dir.join("camera.json"), &cam)?;
    crate::io::write_json(&dir.join("truth.json"), &s.truth)
}
