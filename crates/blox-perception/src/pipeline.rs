//! The classical pipeline: RGB-D frame in, detected blocks out.
//!
//! 1. Every pixel with depth is deprojected to the world; its height over the tray
//!    floor decides foreground (inside the tray outline, above `min_height_mm`).
//! 2. Foreground pixels form regions (4-connected, broken at depth jumps).
//! 3. In each region, top faces are taken highest first: the highest well supported
//!    height layer seeds a RANSAC plane (tilt-limited), its inliers split into
//!    connected pieces, and pieces split again at colour edges and seams between
//!    touching blocks. Each accepted block claims every region point inside its
//!    footprint (its sides), so the next layer down starts clean.
//! 4. Each piece is measured on its plane: minimum-area rectangle (yaw, x/y size),
//!    minimum enclosing circle, the paper's 80 % rule, curvature (a lying cylinder's
//!    top is curved), height over the tray (z size), centre = mean of the top points.
//! 5. With a block set, each detection is matched to a type pose; a region that is
//!    k touching copies of one type (same colour and height, no seam) is cut into k.
//!
//! Masks from a learned segmenter enter at step 3 ([`perceive_with_masks`]).

use crate::camera::CameraModel;
use crate::error::PerceptionError;
use crate::frame::RgbdFrame;
use crate::geometry::{
    OrientedRect, PlaneFit, convex_hull, fit_circle, fit_parabola, min_area_rect,
    min_enclosing_circle,
};
use crate::matching::{Measured, TypePose, best_pose, count_warnings, type_poses};
use crate::report::{Detection, PerceptionParams, PerceptionReport, Rejection, TopFace};
use crate::tray::{Tray, TrayRegion};
use blox_core::rng::SplitMix64;
use blox_core::{Axis, BlockSet, Dimensions, Problem, Shape};
use glam::{DMat3, DVec2, DVec3};
use std::collections::VecDeque;
use std::time::Instant;

/// Most top-face layers looked at in one region (a region rarely holds more than a
/// few blocks; the cap only bounds pathological input).
const MAX_LAYERS: usize = 64;

/// Detects the blocks in `frame` with the classical segmenter.
///
/// Errors only for inconsistent input (image and camera sizes, bad numbers); a
/// frame without blocks or without any depth gives an empty report with a warning.
pub fn perceive(
    frame: &RgbdFrame,
    camera: &CameraModel,
    tray: &Tray,
    blockset: Option<&BlockSet>,
    params: &PerceptionParams,
) -> Result<PerceptionReport, PerceptionError> {
    let t0 = Instant::now();
    let mut ctx = Ctx::new(frame, camera, tray, blockset, params)?;
    let comps = ctx.components();
    for comp in comps {
        ctx.process_region(comp);
    }
    Ok(ctx.finish("classical", t0))
}

/// Detects blocks inside externally made masks (e.g. a learned segmenter's): each
/// mask (one `bool` a pixel, row-major) is treated as one region of step 3.
pub fn perceive_with_masks(
    frame: &RgbdFrame,
    camera: &CameraModel,
    tray: &Tray,
    blockset: Option<&BlockSet>,
    params: &PerceptionParams,
    masks: &[Vec<bool>],
    segmenter: &str,
) -> Result<PerceptionReport, PerceptionError> {
    let t0 = Instant::now();
    let mut ctx = Ctx::new(frame, camera, tray, blockset, params)?;
    for (i, m) in masks.iter().enumerate() {
        if m.len() != frame.len() {
            return Err(PerceptionError::input(
                "segmenter masks",
                Problem::new(format!(
                    "mask {i} has {} pixels, the frame {}",
                    m.len(),
                    frame.len()
                )),
            ));
        }
    }
    for m in masks {
        // Pixels already claimed by an earlier mask's block stay with it.
        let region: Vec<u32> = (0..frame.len())
            .filter(|&k| m[k] && ctx.fg[k] && !ctx.taken[k])
            .map(|k| k as u32)
            .collect();
        if !region.is_empty() {
            ctx.process_region(region);
        }
    }
    Ok(ctx.finish(segmenter, t0))
}

fn check_params(p: &PerceptionParams) -> Result<(), PerceptionError> {
    let mut problems = Vec::new();
    let mut positive = |name: &str, v: f64| {
        if !(v.is_finite() && v > 0.0) {
            problems.push(Problem::new(format!("{v} is not a positive number")).field(name));
        }
    };
    positive("min_height_mm", p.min_height_mm);
    positive("min_area_mm2", p.min_area_mm2);
    positive("plane_tolerance_mm", p.plane_tolerance_mm);
    positive("max_tilt_deg", p.max_tilt_deg);
    positive("jump_mm", p.jump_mm);
    positive("match_tolerance_mm", p.match_tolerance_mm);
    positive("seam_ratio", p.seam_ratio);
    positive("chroma_step", p.chroma_step);
    if !(p.fill_ratio.is_finite() && (0.0..=1.0).contains(&p.fill_ratio)) {
        problems
            .push(Problem::new(format!("{} is outside 0..1", p.fill_ratio)).field("fill_ratio"));
    }
    if !(p.claim_margin_mm.is_finite() && p.claim_margin_mm >= 0.0) {
        problems.push(Problem::new("is not a length").field("claim_margin_mm"));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(PerceptionError::Input(blox_core::InputError::new(
            "perception parameters",
            problems,
        )))
    }
}

/// RANSAC's sample index in `0..n` (modulo bias is irrelevant for a few hundred
/// points; kept because the pinned results rest on this stream).
fn below(g: &mut SplitMix64, n: usize) -> usize {
    (g.next_u64() % n.max(1) as u64) as usize
}

/// A top plane in the tray's height frame: `h = a + b x + c y` (world x, y in mm).
#[derive(Clone, Copy, Debug)]
struct Plane([f64; 3]);

impl Plane {
    #[inline]
    fn at(&self, x: f64, y: f64) -> f64 {
        self.0[0] + self.0[1] * x + self.0[2] * y
    }
    fn tilt_deg(&self) -> f64 {
        self.0[1].hypot(self.0[2]).atan().to_degrees()
    }
}

/// A measured piece, before matching.
struct Candidate {
    pixels: Vec<u32>,
    shape: Shape,
    lying: bool,
    /// Axes of the block: `rect.axis` is its x (long side or cylinder axis).
    rect: OrientedRect,
    /// Footprint along x and y (mm).
    size: DVec2,
    height: f64,
    /// Top-face centre in world x/y.
    center: DVec2,
    plane: Plane,
    area: f64,
    rect_fill: f64,
    circle_fill: f64,
    curvature: f64,
    /// Hidden sides: [+x, -x, +y, -y].
    hidden: [bool; 4],
    bbox: [u32; 4],
    centroid_px: DVec2,
}

/// A top plane seen from the camera: the plane in the world (`alpha . x = beta`)
/// and the camera centre `t`, so that a pixel's ray can be cut with it.
#[derive(Clone, Copy, Debug)]
struct RayPlane {
    alpha: DVec3,
    beta: f64,
    a_len: f64,
    t: DVec3,
    /// `alpha . t`, kept because every ray needs it.
    at: f64,
}

impl RayPlane {
    /// The plane `plane` of the height frame (`normal`, `offset`) for a camera at `t`.
    fn new(normal: DVec3, offset: f64, plane: &Plane, t: DVec3) -> RayPlane {
        let alpha = normal - DVec3::new(plane.0[1], plane.0[2], 0.0);
        RayPlane {
            alpha,
            beta: offset + plane.0[0],
            a_len: alpha.length(),
            t,
            at: alpha.dot(t),
        }
    }

    /// Where the ray of direction `d` meets the plane, and the ray's parameter.
    fn hit(&self, d: DVec3) -> (DVec3, f64) {
        let s = (self.beta - self.at) / self.alpha.dot(d);
        (self.t + d * s, s)
    }

    /// The area (mm^2) one pixel with ray `d` covers on the plane: the pixel's
    /// area at that distance, stretched by the plane's slant to the ray.
    fn pixel_area(&self, d: DVec3, fx: f64, fy: f64) -> f64 {
        let sd = (self.beta - self.at) / self.alpha.dot(d);
        sd * sd / (fx * fy) / (self.alpha.dot(d).abs() / self.a_len)
    }
}

/// What [`Ctx::piece_sums`] gathers over a piece.
struct PieceSums {
    /// The stamp the piece's pixels carry in `Ctx::mark`.
    stamp: u32,
    /// Pixel bounds `[u_min, v_min, u_max, v_max]`.
    bbox: [u32; 4],
    /// Sum of the pixels' points on the plane (world x, y).
    sum_xy: DVec2,
    /// Sum of the pixel positions.
    sum_px: DVec2,
    /// Sum of the measured heights.
    sum_h: f64,
}

/// A piece's extent row by row and column by column: for each row (column) of
/// its bounding box, the first and last pixel's column (row), `(u32::MAX, 0)` where
/// the piece has no pixel. The ends are its outer boundary.
#[derive(Clone, Debug, PartialEq)]
struct Spans {
    bbox: [u32; 4],
    /// Per row `bbox[1]..=bbox[3]`: `(u_min, u_max)`.
    rows: Vec<(u32, u32)>,
    /// Per column `bbox[0]..=bbox[2]`: `(v_min, v_max)`.
    cols: Vec<(u32, u32)>,
}

impl Spans {
    /// The spans of the pixels `pix` (indices into an image `w` wide) with bounds `bbox`.
    fn of(pix: &[u32], w: usize, bbox: [u32; 4]) -> Spans {
        let uv = |k: u32| (k as usize % w, k as usize / w);
        let rows = (bbox[3] - bbox[1] + 1) as usize;
        let cols = (bbox[2] - bbox[0] + 1) as usize;
        let mut ext = vec![(u32::MAX, 0u32); rows];
        let mut cext = vec![(u32::MAX, 0u32); cols];
        for &k in pix {
            let (u, v) = uv(k);
            // The row's first and last column, and the column's first and last row.
            let e = &mut ext[v - bbox[1] as usize];
            e.0 = e.0.min(u as u32);
            e.1 = e.1.max(u as u32);
            let e = &mut cext[u - bbox[0] as usize];
            e.0 = e.0.min(v as u32);
            e.1 = e.1.max(v as u32);
        }
        Spans {
            bbox,
            rows: ext,
            cols: cext,
        }
    }
}

/// The outline of a top that passed [`outline_filter`].
#[derive(Clone, Copy, Debug)]
struct Outline {
    /// Minimum-area rectangle of the outline, long side first.
    rect: OrientedRect,
    /// Area over the rectangle's area.
    rect_fill: f64,
    /// Area over the minimum enclosing circle's area.
    circle_fill: f64,
}

/// The filters on a top of `area` (mm^2) outlined by `edge_pts`: refuses a plane
/// seen edge-on (infinite area), a top under the minimum area (noise, a sliver)
/// and, the paper's rule, one that fills neither its minimum-area rectangle nor
/// its minimum enclosing circle to `fill_ratio` (no block's top). The reason is
/// what the report's rejection says.
fn outline_filter(area: f64, edge_pts: &[DVec2], p: &PerceptionParams) -> Result<Outline, String> {
    if !area.is_finite() {
        return Err("its top plane is seen edge-on".into());
    }
    if area < p.min_area_mm2 {
        return Err("smaller than the minimum area".into());
    }
    let hull = convex_hull(edge_pts);
    let rect = min_area_rect(&hull).long_first();
    let (_, radius) = min_enclosing_circle(&hull);
    let rect_fill = area / rect.area().max(1e-9);
    let circle_fill = area / (std::f64::consts::PI * radius * radius).max(1e-9);
    if rect_fill.max(circle_fill) < p.fill_ratio {
        return Err(format!(
            "neither rectangular nor circular: area {:.0}% of its rectangle, {:.0}% of its circle",
            100.0 * rect_fill,
            100.0 * circle_fill
        ));
    }
    Ok(Outline {
        rect,
        rect_fill,
        circle_fill,
    })
}

/// How a top bends: the parabola fits across and along its rectangle (from
/// [`Ctx::curvatures`]), their second-order terms, and whether that makes it a
/// lying cylinder.
struct Bend {
    lying: bool,
    across: Option<[f64; 3]>,
    along: Option<[f64; 3]>,
    c_across: f64,
    c_along: f64,
}

/// The fitted top: its rectangle (axes), footprint, height, centre and shape.
#[derive(Clone, Copy, Debug)]
struct TopFit {
    rect: OrientedRect,
    size: DVec2,
    height: f64,
    center: DVec2,
    shape: Shape,
}

/// A round top's circle. When a noticeable share of the boundary is hidden (at
/// least 5 % and 8 open points), the circle is fitted to the open boundary only,
/// since the area would undercount a partly hidden disc; otherwise it is the circle
/// of the measured area around the mean point.
fn fit_round_top(
    boundary: &[(DVec2, bool)],
    hidden_share: f64,
    center: DVec2,
    area: f64,
    px_mm: f64,
    mean_h: f64,
) -> TopFit {
    let open: Vec<DVec2> = boundary.iter().filter(|b| !b.1).map(|b| b.0).collect();
    let (c, r) = if hidden_share >= 0.05 && open.len() >= 8 {
        let (c, r) = fit_circle(&open).unwrap_or((center, (area / std::f64::consts::PI).sqrt()));
        (c, r + 0.5 * px_mm)
    } else {
        (center, (area / std::f64::consts::PI).sqrt())
    };
    let rr = OrientedRect {
        center: c,
        axis: DVec2::X,
        half: DVec2::splat(r),
    };
    TopFit {
        rect: rr,
        size: DVec2::splat(2.0 * r),
        height: mean_h,
        center: c,
        shape: Shape::Cylinder,
    }
}

/// A straight-edged top's box: the outline rectangle grown to the measured area,
/// and for a lying cylinder the axis along the direction that does not bend and
/// the height from the parabola's apex.
fn fit_box_top(rect: OrientedRect, area: f64, px_mm: f64, mean_h: f64, bend: &Bend) -> TopFit {
    // Pixel centres sit inside the true edges: grow both sides equally so the
    // rectangle's area equals the measured area.
    let (l, wd) = (2.0 * rect.half.x, 2.0 * rect.half.y);
    let disc = (l + wd) * (l + wd) - 4.0 * (l * wd - area);
    let eps = ((-(l + wd) + disc.max(0.0).sqrt()) / 2.0).clamp(0.0, 2.0 * px_mm);
    let mut rr = rect;
    let mut size = DVec2::new(l + eps, wd + eps);
    let mut height = mean_h;
    if bend.lying {
        // Axis along the direction that does not bend; radius from the apex.
        let (coef, axis_is_long) = if bend.c_across <= bend.c_along {
            (bend.across, true)
        } else {
            (bend.along, false)
        };
        if !axis_is_long {
            rr = OrientedRect {
                center: rr.center,
                axis: rr.axis.perp(),
                half: DVec2::new(rr.half.y, rr.half.x),
            };
            size = DVec2::new(size.y, size.x);
        }
        if let Some([a, b, c]) = coef
            && c < 0.0
        {
            height = a - b * b / (4.0 * c);
        }
        size.y = height;
    }
    // The box centre, not the mean of the points: holes and a hidden corner
    // move the mean, not the box.
    TopFit {
        rect: rr,
        size,
        height,
        center: rr.center,
        shape: if bend.lying {
            Shape::Cylinder
        } else {
            Shape::Cuboid
        },
    }
}

/// Which sides of `rect` are hidden, `[+x, -x, +y, -y]`: each boundary point
/// counts for its nearest side, and a side is hidden when at least 30 % of its
/// points are. A standing cylinder has no sides: it is hidden all round as soon
/// as 5 % of its boundary is.
fn hidden_sides(
    rect: &OrientedRect,
    boundary: &[(DVec2, bool)],
    shape: Shape,
    lying: bool,
    hidden_share: f64,
) -> [bool; 4] {
    let mut hidden = [false; 4];
    if shape == Shape::Cuboid || lying {
        let mut tally = [(0usize, 0usize); 4];
        for &(q, hid) in boundary {
            let l = rect.local(q);
            let d = [
                rect.half.x - l.x,
                rect.half.x + l.x,
                rect.half.y - l.y,
                rect.half.y + l.y,
            ];
            let side = (0..4).min_by(|&i, &j| d[i].total_cmp(&d[j])).unwrap_or(0);
            tally[side].0 += 1;
            tally[side].1 += hid as usize;
        }
        for i in 0..4 {
            hidden[i] = tally[i].0 > 0 && tally[i].1 * 10 >= tally[i].0 * 3;
        }
    } else if hidden_share >= 0.05 {
        hidden = [true; 4];
    }
    hidden
}

/// Makes `c` agree with its matched type pose. `swapped`: the match found the
/// measured long side to be the type's short one (the long side is partly
/// hidden), so the axes turn a quarter. Then each hidden side grows to the type's
/// size, the centre moving away from the hidden side, since only the visible edge
/// was measured; a side that is not hidden keeps its measurement.
fn complete_from_type(c: &mut Candidate, pose: &TypePose, swapped: bool) {
    if swapped {
        // The long side is the hidden one: turn the axes.
        c.rect = OrientedRect {
            center: c.rect.center,
            axis: c.rect.axis.perp(),
            half: DVec2::new(c.rect.half.y, c.rect.half.x),
        };
        c.size = DVec2::new(c.size.y, c.size.x);
        c.hidden = [c.hidden[2], c.hidden[3], c.hidden[1], c.hidden[0]];
    }
    // Complete hidden sides from the type's size.
    if c.shape == Shape::Cuboid || c.lying {
        let want = DVec2::new(
            pose.footprint[0],
            if c.lying { c.size.y } else { pose.footprint[1] },
        );
        let axes = [c.rect.axis, c.rect.axis2()];
        for i in 0..2 {
            let grow = want[i] - c.size[i];
            let (plus, minus) = (c.hidden[2 * i], c.hidden[2 * i + 1]);
            if grow > 0.5 && (plus || minus) {
                let shift = match (plus, minus) {
                    (true, false) => grow / 2.0,
                    (false, true) => -grow / 2.0,
                    _ => 0.0,
                };
                c.center += axes[i] * shift;
                c.size[i] = want[i];
            }
        }
        c.rect.center = c.center;
        if !c.lying {
            c.rect.half = c.size / 2.0;
        } else {
            c.rect.half.x = c.size.x / 2.0;
        }
    }
}

/// A detection's confidence in 0..1: how well the top fills its rectangle or
/// circle (from the fill ratio up to 95 %), times how well it matches a type
/// (`match_err`, mm; unmatched with a block set is doubtful, without one there is
/// nothing to match).
fn detection_confidence(
    c: &Candidate,
    match_err: Option<f64>,
    has_set: bool,
    p: &PerceptionParams,
) -> f64 {
    let fill = c.rect_fill.max(c.circle_fill).min(1.0);
    let s_fill = ((fill - p.fill_ratio) / (0.95 - p.fill_ratio)).clamp(0.0, 1.0);
    let s_match = match (match_err, has_set) {
        (Some(err), _) => 1.0 - 0.5 * err / p.match_tolerance_mm,
        (None, true) => 0.4,
        (None, false) => 1.0,
    };
    (0.3 + 0.7 * s_fill) * s_match
}

/// The detection's yaw (degrees, in (-90, 90]: a box looks the same turned
/// half a turn); a standing cylinder has none.
fn detection_yaw_deg(c: &Candidate) -> f64 {
    if c.shape == Shape::Cylinder && !c.lying {
        0.0
    } else {
        let mut a = c.rect.axis.y.atan2(c.rect.axis.x).to_degrees();
        while a > 90.0 {
            a -= 180.0;
        }
        while a <= -90.0 {
            a += 180.0;
        }
        a
    }
}

/// The detection's dimensions in the block file's terms: a lying cylinder's
/// measured height is its diameter and its footprint length its height.
fn detection_dimensions(c: &Candidate) -> Dimensions {
    match (c.shape, c.lying) {
        (Shape::Cylinder, false) => Dimensions::Cylinder {
            radius: c.size.x / 2.0,
            height: c.height,
        },
        (Shape::Cylinder, true) => Dimensions::Cylinder {
            radius: c.height / 2.0,
            height: c.size.x,
        },
        _ => Dimensions::Cuboid {
            x: c.size.x,
            y: c.size.y,
            z: c.height,
        },
    }
}

/// The footprint (long, short) in mm; a standing cylinder's is its diameter twice.
fn detection_footprint(c: &Candidate) -> [f64; 2] {
    let size = c.size;
    if c.shape == Shape::Cylinder && !c.lying {
        [size.x, size.x]
    } else {
        [size.x.max(size.y), size.x.min(size.y)]
    }
}

struct Ctx<'a> {
    frame: &'a RgbdFrame,
    cam: &'a CameraModel,
    rot: DMat3,
    normal: DVec3,
    offset: f64,
    params: &'a PerceptionParams,
    set: Option<&'a BlockSet>,
    poses: Vec<TypePose>,
    w: usize,
    h: usize,
    xn: Vec<f64>,
    yn: Vec<f64>,
    /// Height over the floor (mm); NaN where there is no depth.
    hgt: Vec<f32>,
    wx: Vec<f32>,
    wy: Vec<f32>,
    fg: Vec<bool>,
    /// Pixels already given to a block or ruled out.
    taken: Vec<bool>,
    /// Scratch membership stamps (compared with `stamp`), never cleared.
    mark: Vec<u32>,
    /// Scratch: a pixel's position in the piece being split.
    pos: Vec<u32>,
    stamp: u32,
    rng: SplitMix64,
    detections: Vec<Detection>,
    /// Top-face pixels of each detection (same order).
    top_pixels: Vec<Vec<u32>>,
    rejected: Vec<Rejection>,
    warnings: Vec<String>,
}

impl<'a> Ctx<'a> {
    fn new(
        frame: &'a RgbdFrame,
        cam: &'a CameraModel,
        tray: &'a Tray,
        set: Option<&'a BlockSet>,
        params: &'a PerceptionParams,
    ) -> Result<Ctx<'a>, PerceptionError> {
        frame.check_camera(cam)?;
        CameraModel::from_spec(&cam.to_file(None, None))
            .map_err(|p| blox_core::InputError::new("camera", p))?;
        tray.validate()
            .map_err(|p| blox_core::InputError::new("tray", p))?;
        check_params(params)?;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let n = w * h;
        let (normal, offset) = tray.height_frame();
        let mut ctx = Ctx {
            frame,
            cam,
            rot: cam.rotation_matrix(),
            normal,
            offset,
            params,
            set,
            poses: set.map(type_poses).unwrap_or_default(),
            w,
            h,
            xn: (0..w).map(|u| (u as f64 - cam.cx) / cam.fx).collect(),
            yn: (0..h).map(|v| (v as f64 - cam.cy) / cam.fy).collect(),
            hgt: vec![f32::NAN; n],
            wx: vec![0.0; n],
            wy: vec![0.0; n],
            fg: vec![false; n],
            taken: vec![false; n],
            mark: vec![0; n],
            pos: vec![0; n],
            stamp: 0,
            rng: SplitMix64::new(params.seed ^ 0x5EED_B10C),
            detections: Vec::new(),
            top_pixels: Vec::new(),
            rejected: Vec::new(),
            warnings: Vec::new(),
        };
        ctx.deproject(&tray.region());
        if tray.outline_mm.is_empty() {
            ctx.warnings
                .push("no tray outline: everything above the floor counts as tray".to_owned());
        }
        Ok(ctx)
    }

    /// Step 1: world position and height of every pixel; foreground mask.
    fn deproject(&mut self, region: &TrayRegion) {
        let (r, t) = (self.rot, self.cam.position_mm);
        let (n, c) = (self.normal, self.offset);
        let min_h = self.params.min_height_mm;
        let mut valid = 0usize;
        for v in 0..self.h {
            let yn = self.yn[v];
            // The ray through (u, v) is r * (xn, yn, 1): linear in xn along a row.
            let base = r * DVec3::new(0.0, yn, 1.0);
            let step = r.x_axis;
            for u in 0..self.w {
                let k = v * self.w + u;
                let d = self.frame.depth_mm[k] as f64;
                if !(d > 0.0 && d.is_finite()) {
                    continue;
                }
                valid += 1;
                let p = t + (base + step * self.xn[u]) * d;
                let hh = n.dot(p) - c;
                self.hgt[k] = hh as f32;
                self.wx[k] = p.x as f32;
                self.wy[k] = p.y as f32;
                self.fg[k] = hh > min_h && region.contains(p.x, p.y);
            }
        }
        if valid == 0 {
            self.warnings
                .push("the depth image has no valid pixels: nothing can be detected".to_owned());
        }
    }

    /// Step 2: 4-connected foreground regions, broken where heights jump.
    fn components(&self) -> Vec<Vec<u32>> {
        let n = self.w * self.h;
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                let g = p[p[x as usize] as usize];
                p[x as usize] = g;
                x = g;
            }
            x
        }
        let jump = self.params.jump_mm as f32;
        for v in 0..self.h {
            for u in 0..self.w {
                let k = v * self.w + u;
                if !self.fg[k] {
                    continue;
                }
                let hk = self.hgt[k];
                let join = |q: usize, parent: &mut Vec<u32>| {
                    if self.fg[q] && (self.hgt[q] - hk).abs() < jump {
                        let (a, b) = (find(parent, k as u32), find(parent, q as u32));
                        if a != b {
                            parent[a.max(b) as usize] = a.min(b);
                        }
                    }
                };
                if u > 0 {
                    join(k - 1, &mut parent);
                }
                if v > 0 {
                    join(k - self.w, &mut parent);
                }
            }
        }
        let mut index = vec![u32::MAX; n];
        let mut comps: Vec<Vec<u32>> = Vec::new();
        for k in 0..n {
            if !self.fg[k] {
                continue;
            }
            let root = find(&mut parent, k as u32) as usize;
            if index[root] == u32::MAX {
                index[root] = comps.len() as u32;
                comps.push(Vec::new());
            }
            comps[index[root] as usize].push(k as u32);
        }
        comps
    }

    fn next_stamp(&mut self) -> u32 {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mark.fill(0);
            self.stamp = 1;
        }
        self.stamp
    }

    #[inline]
    fn uv(&self, k: u32) -> (usize, usize) {
        (k as usize % self.w, k as usize / self.w)
    }

    /// World ray direction (camera z = 1) through pixel `k`'s centre.
    #[inline]
    fn dir(&self, k: u32) -> DVec3 {
        let (u, v) = self.uv(k);
        self.rot * DVec3::new(self.xn[u], self.yn[v], 1.0)
    }

    /// Area of one pixel on the floor at the depth of pixel `k` (mm^2).
    fn pixel_area_at(&self, depth: f64) -> f64 {
        depth * depth / (self.cam.fx * self.cam.fy)
    }

    /// Step 3 on one region: top faces, highest first.
    fn process_region(&mut self, region: Vec<u32>) {
        let p = self.params;
        let mean_depth = region
            .iter()
            .map(|&k| self.frame.depth_mm[k as usize] as f64)
            .sum::<f64>()
            / region.len().max(1) as f64;
        let px_area = self.pixel_area_at(mean_depth);
        let min_pts = (p.min_area_mm2 / px_area).max(8.0) as usize;
        let support = (min_pts / 2).max(8);
        let tol = p.plane_tolerance_mm;
        let mut rem = region;
        for _ in 0..MAX_LAYERS {
            rem.retain(|&k| !self.taken[k as usize]);
            if rem.len() < min_pts {
                break;
            }
            let Some(h0) = self.highest_layer(&rem, tol, support) else {
                break;
            };
            let layer: Vec<u32> = rem
                .iter()
                .copied()
                .filter(|&k| (self.hgt[k as usize] as f64 - h0).abs() <= tol)
                .collect();
            let plane = self.ransac_plane(&layer, h0, tol);
            let plane = self.refine_plane(&rem, plane, tol);
            let s = self.next_stamp();
            let mut inliers = 0usize;
            for &k in &rem {
                let k = k as usize;
                let r = self.hgt[k] as f64 - plane.at(self.wx[k] as f64, self.wy[k] as f64);
                if r.abs() <= tol {
                    self.mark[k] = s;
                    inliers += 1;
                }
            }
            // Progress is guaranteed: the layer and the plane's inliers are used up.
            for &k in &layer {
                self.taken[k as usize] = true;
            }
            if inliers == 0 {
                continue;
            }
            let pieces = self.connected(&rem, s);
            for &k in &rem {
                if self.mark[k as usize] == s {
                    self.taken[k as usize] = true;
                }
            }
            for piece in pieces {
                self.handle_piece(piece, plane, min_pts, &rem);
            }
        }
    }

    /// The highest height (mm) with at least `support` points within `tol` of it.
    fn highest_layer(&self, rem: &[u32], tol: f64, support: usize) -> Option<f64> {
        let top = rem
            .iter()
            .map(|&k| self.hgt[k as usize])
            .fold(0.0f32, f32::max)
            .min(2000.0);
        let nb = top.ceil() as usize + 2;
        let mut hist = vec![0u32; nb];
        for &k in rem {
            let hh = self.hgt[k as usize];
            if hh >= 0.0 {
                hist[(hh as usize).min(nb - 1)] += 1;
            }
        }
        let mut prefix = vec![0u32; nb + 1];
        for i in 0..nb {
            prefix[i + 1] = prefix[i] + hist[i];
        }
        let r = tol.round().max(1.0) as usize;
        let win = |b: usize| {
            let lo = b.saturating_sub(r);
            let hi = (b + r + 1).min(nb);
            prefix[hi] - prefix[lo]
        };
        let first = (0..nb).rev().find(|&b| win(b) >= support as u32)?;
        // Walk down to the layer's peak (3-bin smoothing), within the window that
        // gave the support, so the plane starts at the layer's middle and a lower
        // layer just below cannot pull it down.
        let sm = |b: usize| hist[b.saturating_sub(1)] + hist[b] + hist[(b + 1).min(nb - 1)];
        let floor = first.saturating_sub(r);
        let mut b = first;
        while b > floor && sm(b - 1) >= sm(b) {
            b -= 1;
        }
        let (lo, hi) = (b.saturating_sub(1), (b + 2).min(nb));
        let (mut sum, mut cnt) = (0.0, 0.0);
        for (i, &c) in hist.iter().enumerate().take(hi).skip(lo) {
            sum += (i as f64 + 0.5) * c as f64;
            cnt += c as f64;
        }
        Some(if cnt > 0.0 { sum / cnt } else { b as f64 + 0.5 })
    }

    /// RANSAC over the layer: planes through three points, tilt-limited, scored by
    /// inliers on a subsample; a level plane at `h0` if no sample is usable.
    fn ransac_plane(&mut self, layer: &[u32], h0: f64, tol: f64) -> Plane {
        let level = Plane([h0, 0.0, 0.0]);
        if layer.len() < 3 {
            return level;
        }
        let pt = |k: u32| {
            let k = k as usize;
            DVec3::new(self.wx[k] as f64, self.wy[k] as f64, self.hgt[k] as f64)
        };
        let stride = (layer.len() / 300).max(1);
        let sample: Vec<DVec3> = layer.iter().step_by(stride).map(|&k| pt(k)).collect();
        let score = |pl: &Plane| {
            sample
                .iter()
                .filter(|q| (q.z - pl.at(q.x, q.y)).abs() <= tol)
                .count()
        };
        let max_tilt = self.params.max_tilt_deg.to_radians().tan();
        let mut best = (score(&level), level);
        for _ in 0..self.params.ransac_iterations {
            let a = pt(layer[below(&mut self.rng, layer.len())]);
            let b = pt(layer[below(&mut self.rng, layer.len())]);
            let c = pt(layer[below(&mut self.rng, layer.len())]);
            let nrm = (b - a).cross(c - a);
            // Tiny triangles give wild normals.
            if nrm.z.abs() < 4.0 {
                continue;
            }
            let (gx, gy) = (-nrm.x / nrm.z, -nrm.y / nrm.z);
            if gx.hypot(gy) > max_tilt {
                continue;
            }
            let pl = Plane([a.z - gx * a.x - gy * a.y, gx, gy]);
            let s = score(&pl);
            if s > best.0 {
                best = (s, pl);
            }
        }
        best.1
    }

    /// Least-squares refits on the inliers among `pts`; stays level if it tilts too far.
    fn refine_plane(&self, pts: &[u32], mut plane: Plane, tol: f64) -> Plane {
        for _ in 0..3 {
            let mut fit = PlaneFit::default();
            for &k in pts {
                let k = k as usize;
                let (x, y, hh) = (self.wx[k] as f64, self.wy[k] as f64, self.hgt[k] as f64);
                if (hh - plane.at(x, y)).abs() <= tol {
                    fit.add(x, y, hh);
                }
            }
            match fit.solve() {
                Some(c) if Plane(c).tilt_deg() <= self.params.max_tilt_deg => plane = Plane(c),
                _ => break,
            }
        }
        plane
    }

    /// 4-connected groups of `pts` that carry stamp `s`.
    fn connected(&mut self, pts: &[u32], s: u32) -> Vec<Vec<u32>> {
        let done = self.next_stamp();
        let mut out = Vec::new();
        let mut queue = VecDeque::new();
        for &seed in pts {
            if self.mark[seed as usize] != s {
                continue;
            }
            self.mark[seed as usize] = done;
            let mut group = vec![seed];
            queue.push_back(seed);
            while let Some(k) = queue.pop_front() {
                for q in self.neighbours4(k) {
                    if self.mark[q as usize] == s {
                        self.mark[q as usize] = done;
                        group.push(q);
                        queue.push_back(q);
                    }
                }
            }
            out.push(group);
        }
        out
    }

    #[inline]
    fn neighbours4(&self, k: u32) -> impl Iterator<Item = u32> + use<> {
        let (u, v) = self.uv(k);
        let (w, h) = (self.w as u32, self.h as u32);
        [
            (u > 0).then(|| k - 1),
            (u + 1 < w as usize).then(|| k + 1),
            (v > 0).then(|| k - w),
            (v + 1 < h as usize).then(|| k + w),
        ]
        .into_iter()
        .flatten()
    }

    /// Colour/seam split, measurement, footprint split, matching, claiming.
    fn handle_piece(&mut self, piece: Vec<u32>, plane: Plane, min_pts: usize, region: &[u32]) {
        let centroid = |ctx: &Ctx, p: &[u32]| {
            let s = p.iter().fold(DVec2::ZERO, |a, &k| {
                let (u, v) = ctx.uv(k);
                a + DVec2::new(u as f64, v as f64)
            });
            s / p.len().max(1) as f64
        };
        if piece.len() < min_pts {
            if piece.len() * 4 >= min_pts {
                self.reject(
                    centroid(self, &piece),
                    piece.len(),
                    "smaller than the minimum area",
                );
            }
            return;
        }
        for sub in self.split_by_colour(piece, min_pts) {
            let sub = self.trim(sub, plane);
            // Each block gets its own plane: least squares over its top, tilt-limited.
            let plane = self.refine_plane(&sub, plane, self.params.plane_tolerance_mm);
            let c = match self.measure(sub, plane) {
                Ok(c) => c,
                Err((p, n, why)) => {
                    self.reject(p, n, &why);
                    continue;
                }
            };
            let parts = if self.set.is_some() && self.match_of(&c).is_none() {
                self.footprint_split(c)
            } else {
                vec![c]
            };
            for c in parts {
                self.accept(c, region);
            }
        }
    }

    /// Drops pixels hanging on by at most one neighbour: noise that touched the
    /// piece from a surface just below its plane.
    fn trim(&mut self, piece: Vec<u32>, plane: Plane) -> Vec<u32> {
        let s = self.next_stamp();
        for &k in &piece {
            self.mark[k as usize] = s;
        }
        let half = self.params.plane_tolerance_mm / 2.0;
        piece
            .into_iter()
            .filter(|&k| {
                let i = k as usize;
                let r = self.hgt[i] as f64 - plane.at(self.wx[i] as f64, self.wy[i] as f64);
                r.abs() <= half
                    || self
                        .neighbours4(k)
                        .filter(|&q| self.mark[q as usize] == s)
                        .count()
                        >= 2
            })
            .collect()
    }

    fn reject(&mut self, c: DVec2, pixels: usize, reason: &str) {
        self.rejected.push(Rejection {
            centroid_px: [c.x, c.y],
            pixels,
            reason: reason.to_owned(),
        });
    }

    /// Splits a same-height piece where colour changes or a dark seam runs between
    /// touching blocks; cut pixels go to the nearest part.
    fn split_by_colour(&mut self, piece: Vec<u32>, min_pts: usize) -> Vec<Vec<u32>> {
        let s = self.next_stamp();
        for (i, &k) in piece.iter().enumerate() {
            self.mark[k as usize] = s;
            self.pos[k as usize] = i as u32;
        }
        let rgb = &self.frame.rgb;
        let inten = |k: usize| rgb[3 * k] as i32 + rgb[3 * k + 1] as i32 + rgb[3 * k + 2] as i32;
        let chroma = |k: usize| {
            let i = inten(k).max(1) as f64;
            DVec2::new(rgb[3 * k] as f64 / i, rgb[3 * k + 1] as f64 / i)
        };
        let (w, h) = (self.w as i64, self.h as i64);
        let inside = |u: i64, v: i64, mark: &[u32]| {
            u >= 0 && v >= 0 && u < w && v < h && mark[(v * w + u) as usize] == s
        };
        let seam = self.params.seam_ratio;
        let step = self.params.chroma_step;
        let mut cut = vec![false; piece.len()];
        for (i, &k) in piece.iter().enumerate() {
            let (u, v) = (k as i64 % w, k as i64 / w);
            let ik = inten(k as usize) as f64;
            for (du, dv) in [(1i64, 0i64), (0, 1), (1, 1), (1, -1)] {
                let (a, b) = ((u - 2 * du, v - 2 * dv), (u + 2 * du, v + 2 * dv));
                if inside(a.0, a.1, &self.mark) && inside(b.0, b.1, &self.mark) {
                    let ia = inten((a.1 * w + a.0) as usize) as f64;
                    let ib = inten((b.1 * w + b.0) as usize) as f64;
                    if ik < seam * ia.min(ib) {
                        cut[i] = true;
                    }
                }
                let (a, b) = ((u - du, v - dv), (u + du, v + dv));
                if inside(a.0, a.1, &self.mark) && inside(b.0, b.1, &self.mark) {
                    let (ka, kb) = ((a.1 * w + a.0) as usize, (b.1 * w + b.0) as usize);
                    // Chromaticity ignores shadows; it is noise on dark pixels.
                    if inten(ka) > 90 && inten(kb) > 90 {
                        let d = chroma(ka) - chroma(kb);
                        if d.x.abs() + d.y.abs() > step {
                            cut[i] = true;
                        }
                    }
                }
            }
        }
        if !cut.iter().any(|&c| c) {
            return vec![piece];
        }
        // Thicken the cuts by one pixel so a seam with gaps still separates.
        let thin = cut.clone();
        for (i, &k) in piece.iter().enumerate() {
            if thin[i] {
                for q in self.neighbours4(k) {
                    if self.mark[q as usize] == s {
                        cut[self.pos[q as usize] as usize] = true;
                    }
                }
            }
        }
        // Parts of uncut pixels; big ones seed a region growing over the whole piece.
        let mut label = vec![u32::MAX; piece.len()];
        let mut seeds: Vec<usize> = Vec::new();
        let mut queue = VecDeque::new();
        let mut n_parts = 0u32;
        for i0 in 0..piece.len() {
            if cut[i0] || label[i0] != u32::MAX {
                continue;
            }
            let id = n_parts;
            n_parts += 1;
            let mut members = vec![i0];
            label[i0] = id;
            queue.push_back(i0);
            while let Some(i) = queue.pop_front() {
                for q in self.neighbours4(piece[i]) {
                    if self.mark[q as usize] == s {
                        let j = self.pos[q as usize] as usize;
                        if !cut[j] && label[j] == u32::MAX {
                            label[j] = id;
                            members.push(j);
                            queue.push_back(j);
                        }
                    }
                }
            }
            if members.len() >= min_pts {
                seeds.push(i0);
            } else {
                for j in members {
                    label[j] = u32::MAX;
                }
            }
        }
        if seeds.len() < 2 {
            return vec![piece];
        }
        let big: Vec<u32> = seeds.iter().map(|&i| label[i]).collect();
        let mut grown = vec![u32::MAX; piece.len()];
        for (i, &l) in label.iter().enumerate() {
            if let Some(slot) = big.iter().position(|&b| b == l) {
                grown[i] = slot as u32;
                queue.push_back(i);
            }
        }
        while let Some(i) = queue.pop_front() {
            for q in self.neighbours4(piece[i]) {
                if self.mark[q as usize] == s {
                    let j = self.pos[q as usize] as usize;
                    if grown[j] == u32::MAX {
                        grown[j] = grown[i];
                        queue.push_back(j);
                    }
                }
            }
        }
        let mut parts = vec![Vec::new(); big.len()];
        for (i, &g) in grown.iter().enumerate() {
            if g != u32::MAX {
                parts[g as usize].push(piece[i]);
            }
        }
        parts
    }

    /// Step 4: measures a top piece on its plane. `Err((centroid, pixels, reason))`.
    ///
    /// The stages: sums over the piece ([`Ctx::piece_sums`]), its row and column
    /// spans ([`Spans::of`]), its area on the plane ([`Ctx::top_area`]), the area
    /// and shape filters ([`outline_filter`]), the curvature that tells a lying
    /// cylinder ([`Ctx::curvatures`]), the occluded boundary
    /// ([`Ctx::boundary_occlusion`]), the circle or box fit ([`fit_round_top`],
    /// [`fit_box_top`]) and the hidden sides ([`hidden_sides`]).
    fn measure(
        &mut self,
        pix: Vec<u32>,
        plane: Plane,
    ) -> Result<Candidate, (DVec2, usize, String)> {
        let p = self.params;
        let rp = RayPlane::new(self.normal, self.offset, &plane, self.cam.position_mm);
        let sums = self.piece_sums(&pix, &rp);
        let n = pix.len() as f64;
        let centroid_px = sums.sum_px / n;
        let spans = Spans::of(&pix, self.w, sums.bbox);
        let (area, edge_pts) = self.top_area(&spans, sums.stamp, &plane, &rp);
        let px_mm = (area / n).sqrt();
        let outline =
            outline_filter(area, &edge_pts, p).map_err(|why| (centroid_px, pix.len(), why))?;
        let center = sums.sum_xy / n;
        let mean_h = sums.sum_h / n;
        let rect = outline.rect;
        let (across, along) = self.curvatures(&pix, center, &rect);
        let c_across = across.map_or(0.0, |c| c[2]);
        let c_along = along.map_or(0.0, |c| c[2]);
        let round = outline.circle_fill > outline.rect_fill;
        let lying_limit = -0.4 / mean_h.max(1.0);
        let lying = !round && c_across.min(c_along) < lying_limit;
        let boundary = self.boundary_occlusion(&spans, sums.stamp, &plane, &rp);
        let hidden_share =
            boundary.iter().filter(|b| b.1).count() as f64 / boundary.len().max(1) as f64;
        let fit = if round {
            fit_round_top(&boundary, hidden_share, center, area, px_mm, mean_h)
        } else {
            let bend = Bend {
                lying,
                across,
                along,
                c_across,
                c_along,
            };
            fit_box_top(rect, area, px_mm, mean_h, &bend)
        };
        let TopFit {
            mut rect,
            size,
            height,
            center,
            shape,
        } = fit;
        let hidden = hidden_sides(&rect, &boundary, shape, lying, hidden_share);
        if lying {
            // The strip's centre line is the axis; the footprint is the whole cylinder.
            rect.half.y = height / 2.0;
        } else {
            rect.half = size / 2.0;
        }
        rect.center = center;
        Ok(Candidate {
            pixels: pix,
            shape,
            lying,
            rect,
            size,
            height,
            center,
            plane,
            area,
            rect_fill: outline.rect_fill,
            circle_fill: outline.circle_fill,
            curvature: if lying {
                c_across.min(c_along)
            } else {
                c_across
            },
            hidden,
            bbox: sums.bbox,
            centroid_px,
        })
    }

    /// Marks the piece's pixels with a fresh stamp (later stages tell piece from
    /// non-piece by it) and sums what the means need: positions on the plane,
    /// pixel positions and heights, plus the pixel bounds.
    fn piece_sums(&mut self, pix: &[u32], rp: &RayPlane) -> PieceSums {
        let mut bbox = [u32::MAX, u32::MAX, 0, 0];
        let mut sum_xy = DVec2::ZERO;
        let mut sum_px = DVec2::ZERO;
        let mut sum_h = 0.0;
        let s = self.next_stamp();
        for &k in pix {
            self.mark[k as usize] = s;
            let (u, v) = self.uv(k);
            bbox = [
                bbox[0].min(u as u32),
                bbox[1].min(v as u32),
                bbox[2].max(u as u32),
                bbox[3].max(v as u32),
            ];
            sum_xy += rp.hit(self.dir(k)).0.truncate();
            sum_px += DVec2::new(u as f64, v as f64);
            sum_h += self.hgt[k as usize] as f64;
        }
        PieceSums {
            stamp: s,
            bbox,
            sum_xy,
            sum_px,
            sum_h,
        }
    }

    /// The top's area on its plane (mm^2) and the row ends on the plane (for the
    /// outline). Inside the row spans it counts the piece, holes without depth and
    /// noise outliers near the plane, but not other surfaces; then the depth-less
    /// rim pixels of the top's colour ([`Ctx::rim_pixels`]), since depth drops out
    /// along a top's edge and the top would measure too small without them.
    fn top_area(
        &mut self,
        spans: &Spans,
        s: u32,
        plane: &Plane,
        rp: &RayPlane,
    ) -> (f64, Vec<DVec2>) {
        let (fx, fy) = (self.cam.fx, self.cam.fy);
        let no_depth = |k: usize| self.hgt[k].is_nan();
        let mut area = 0.0;
        let mut edge_pts = Vec::with_capacity(2 * spans.rows.len());
        let far = 2.0 * self.params.plane_tolerance_mm;
        for (r, &(lo, hi)) in spans.rows.iter().enumerate() {
            if lo == u32::MAX {
                continue;
            }
            let v = spans.bbox[1] as usize + r;
            for u in lo..=hi {
                let k = v * self.w + u as usize;
                let counts = self.mark[k] == s
                    || no_depth(k)
                    || (self.hgt[k] as f64 - plane.at(self.wx[k] as f64, self.wy[k] as f64)).abs()
                        <= far;
                if counts {
                    area += rp.pixel_area(self.dir(k as u32), fx, fy);
                }
            }
            for u in [lo, hi] {
                let k = (v * self.w + u as usize) as u32;
                edge_pts.push(rp.hit(self.dir(k)).0.truncate());
            }
        }
        for q in self.rim_pixels(spans, s) {
            area += rp.pixel_area(self.dir(q as u32), fx, fy);
        }
        (area, edge_pts)
    }

    /// Depth-less pixels just outside the piece's row and column ends whose colour
    /// is close to the end pixel's: the top's rim where the depth dropped out. Each
    /// is stamped so it counts once.
    fn rim_pixels(&mut self, spans: &Spans, s: u32) -> Vec<usize> {
        let bbox = spans.bbox;
        let rim = self.next_stamp();
        let rgb = &self.frame.rgb;
        let close = |a: usize, b: usize| {
            (0..3)
                .map(|i| (rgb[3 * a + i] as i32 - rgb[3 * b + i] as i32).abs())
                .sum::<i32>()
                <= 40
        };
        let (w, h) = (self.w as i64, self.h as i64);
        let mut rim_px: Vec<usize> = Vec::new();
        let mut consider = |u: i64, v: i64, du: i64, dv: i64, mark: &mut Vec<u32>| {
            let (x, y) = (u + du, v + dv);
            if x < 0 || y < 0 || x >= w || y >= h {
                return;
            }
            let (k, q) = ((v * w + u) as usize, (y * w + x) as usize);
            if mark[q] != s && mark[q] != rim && self.hgt[q].is_nan() && close(k, q) {
                mark[q] = rim;
                rim_px.push(q);
            }
        };
        for (r, &(lo, hi)) in spans.rows.iter().enumerate() {
            if lo != u32::MAX {
                let v = bbox[1] as i64 + r as i64;
                consider(lo as i64, v, -1, 0, &mut self.mark);
                consider(hi as i64, v, 1, 0, &mut self.mark);
            }
        }
        for (c, &(lo, hi)) in spans.cols.iter().enumerate() {
            if lo != u32::MAX {
                let u = bbox[0] as i64 + c as i64;
                consider(u, lo as i64, 0, -1, &mut self.mark);
                consider(u, hi as i64, 0, 1, &mut self.mark);
            }
        }
        rim_px
    }

    /// Parabola fits of height across and along the rectangle's axis, through the
    /// piece's points: a lying cylinder's top bends across its axis, a flat top
    /// does not bend at all.
    fn curvatures(
        &self,
        pix: &[u32],
        center: DVec2,
        rect: &OrientedRect,
    ) -> (Option<[f64; 3]>, Option<[f64; 3]>) {
        let curv = |axis: DVec2| {
            fit_parabola(pix.iter().map(|&k| {
                let k = k as usize;
                let q = DVec2::new(self.wx[k] as f64, self.wy[k] as f64) - center;
                (q.dot(axis), self.hgt[k] as f64)
            }))
        };
        (curv(rect.axis2()), curv(rect.axis))
    }

    /// The outer boundary (row and column ends) on the plane, each point with
    /// whether it is hidden: the first pixel with depth beyond it is a taller
    /// surface nearer the camera's nadir (an occluder). Hidden sides are later
    /// completed from the matched type instead of measured.
    fn boundary_occlusion(
        &self,
        spans: &Spans,
        s: u32,
        plane: &Plane,
        rp: &RayPlane,
    ) -> Vec<(DVec2, bool)> {
        let bbox = spans.bbox;
        let jump = self.params.jump_mm as f32 / 2.0;
        let nadir = self.cam.position_mm.truncate();
        let mut ends: Vec<(usize, usize, i64, i64)> =
            Vec::with_capacity(2 * (spans.rows.len() + spans.cols.len()));
        for (r, &(lo, hi)) in spans.rows.iter().enumerate() {
            if lo != u32::MAX {
                let v = bbox[1] as usize + r;
                ends.push((lo as usize, v, -1, 0));
                ends.push((hi as usize, v, 1, 0));
            }
        }
        for (c, &(lo, hi)) in spans.cols.iter().enumerate() {
            if lo != u32::MAX {
                let u = bbox[0] as usize + c;
                ends.push((u, lo as usize, 0, -1));
                ends.push((u, hi as usize, 0, 1));
            }
        }
        let mut boundary: Vec<(DVec2, bool)> = Vec::with_capacity(ends.len());
        for (u, v, du, dv) in ends {
            let k = v * self.w + u;
            let hk = if self.hgt[k].is_nan() {
                plane.at(self.wx[k] as f64, self.wy[k] as f64) as f32
            } else {
                self.hgt[k]
            };
            let mut hidden = false;
            for step in 1..=3i64 {
                let (x, y) = (u as i64 + du * step, v as i64 + dv * step);
                if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
                    break;
                }
                let q = y as usize * self.w + x as usize;
                if self.hgt[q].is_nan() || self.mark[q] == s {
                    continue;
                }
                // Taller, and nearer the camera's nadir than the edge: it hides the
                // top beyond the edge. A taller block on the far side hides nothing.
                if self.hgt[q] > hk + jump {
                    let pe = DVec2::new(self.wx[k] as f64, self.wy[k] as f64);
                    let pe = if self.hgt[k].is_nan() {
                        rp.hit(self.dir(k as u32)).0.truncate()
                    } else {
                        pe
                    };
                    let pq = DVec2::new(self.wx[q] as f64, self.wy[q] as f64);
                    hidden = (pq - nadir).length() < (pe - nadir).length() - 0.5;
                }
                break;
            }
            boundary.push((rp.hit(self.dir(k as u32)).0.truncate(), hidden));
        }
        boundary
    }

    fn measured(c: &Candidate) -> Measured {
        Measured {
            shape: c.shape,
            lying: c.lying,
            footprint: [c.size.x, c.size.y],
            height: c.height,
            occluded: [c.hidden[0] || c.hidden[1], c.hidden[2] || c.hidden[3]],
        }
    }

    fn match_of(&self, c: &Candidate) -> Option<(usize, f64, bool)> {
        best_pose(
            &self.poses,
            &Self::measured(c),
            self.params.match_tolerance_mm,
        )
    }

    /// A piece that is k touching copies of one type footprint (same colour and
    /// height, no seam) is cut into k equal parts along its length or width.
    fn footprint_split(&mut self, c: Candidate) -> Vec<Candidate> {
        let tol = self.params.match_tolerance_mm;
        let (l, w) = (c.size.x, c.size.y);
        let mut found: Option<(usize, usize)> = None;
        'search: for p in self
            .poses
            .iter()
            .filter(|p| p.shape == c.shape && p.lying == c.lying)
        {
            if c.shape != Shape::Cuboid || (p.height - c.height).abs() > tol {
                continue;
            }
            for k in 2..=4usize {
                for (a, b) in [
                    (p.footprint[0], p.footprint[1]),
                    (p.footprint[1], p.footprint[0]),
                ] {
                    let kf = k as f64;
                    if (l - kf * a).abs() <= tol && (w - b).abs() <= tol {
                        found = Some((0, k));
                        break 'search;
                    }
                    if (w - kf * b).abs() <= tol && (l - a).abs() <= tol {
                        found = Some((1, k));
                        break 'search;
                    }
                }
            }
        }
        let Some((axis_i, k)) = found else {
            return vec![c];
        };
        let axis = if axis_i == 0 {
            c.rect.axis
        } else {
            c.rect.axis2()
        };
        let len = if axis_i == 0 { l } else { w };
        let rp = RayPlane::new(self.normal, self.offset, &c.plane, self.cam.position_mm);
        let mut parts = vec![Vec::new(); k];
        for &q in &c.pixels {
            let (p, _) = rp.hit(self.dir(q));
            let x = (p.truncate() - c.center).dot(axis) + len / 2.0;
            let i = ((x / len * k as f64).floor().max(0.0) as usize).min(k - 1);
            parts[i].push(q);
        }
        let mut out = Vec::new();
        for part in parts {
            match self.measure(part, c.plane) {
                Ok(m) => out.push(m),
                Err((p, n, why)) => self.reject(p, n, &why),
            }
        }
        out
    }

    /// Matches, completes hidden sides, records the detection and claims its footprint.
    ///
    /// The stages: the type match ([`Ctx::match_of`]) and completion from the
    /// type ([`complete_from_type`]), the confidence ([`detection_confidence`]),
    /// the reported yaw, dimensions and footprint ([`detection_yaw_deg`],
    /// [`detection_dimensions`], [`detection_footprint`]), the pose in the world
    /// ([`Ctx::world_pose`]) and the claim of the block's sides
    /// ([`Ctx::claim_footprint`]).
    fn accept(&mut self, mut c: Candidate, region: &[u32]) {
        let m = self.match_of(&c);
        let mut matched = None;
        if let Some((pi, err, swapped)) = m {
            let pose = self.poses[pi].clone();
            complete_from_type(&mut c, &pose, swapped);
            matched = Some((pose, err));
        }
        let p = self.params;
        let confidence =
            detection_confidence(&c, matched.as_ref().map(|m| m.1), self.set.is_some(), p);
        let (position, corners) = self.world_pose(&c);
        let (up_axis, matched_type, axes, match_error_mm) = match &matched {
            Some((pose, err)) => (
                Some(pose.axes[2]),
                self.set.map(|s| s.types[pose.type_index].name.clone()),
                Some(pose.axes),
                Some(*err),
            ),
            None => (None, None, None, None),
        };
        self.detections.push(Detection {
            id: 0,
            shape: c.shape,
            lying: c.lying,
            dimensions: detection_dimensions(&c),
            footprint_mm: detection_footprint(&c),
            height_mm: c.height,
            position_mm: position.to_array(),
            yaw_deg: detection_yaw_deg(&c),
            up_axis: up_axis
                .or(match (c.shape, c.lying) {
                    (Shape::Cylinder, false) => Some(Axis::Z),
                    (Shape::Cylinder, true) => Some(Axis::X),
                    _ => None,
                })
                .filter(|_| matched.is_some()),
            matched_type,
            axes,
            match_error_mm,
            confidence,
            occluded: c.hidden.iter().any(|&h| h),
            top: TopFace {
                pixels: c.pixels.len(),
                area_mm2: c.area,
                rect_fill: c.rect_fill,
                circle_fill: c.circle_fill,
                tilt_deg: c.plane.tilt_deg(),
                curvature_per_mm: c.curvature,
                bbox_px: c.bbox,
                centroid_px: [c.centroid_px.x, c.centroid_px.y],
                corners_mm: corners,
            },
        });
        self.top_pixels.push(std::mem::take(&mut c.pixels));
        self.claim_footprint(&c, region);
    }

    /// The block's centre in the world (the top's centre on its plane, half the
    /// height down the normal) and the top face's corners, for drawing.
    fn world_pose(&self, c: &Candidate) -> (DVec3, [[f64; 3]; 4]) {
        let alpha = self.normal - DVec3::new(c.plane.0[1], c.plane.0[2], 0.0);
        let beta = self.offset + c.plane.0[0];
        let z_top = if alpha.z.abs() > 1e-9 {
            (beta - alpha.x * c.center.x - alpha.y * c.center.y) / alpha.z
        } else {
            self.offset + c.height
        };
        let lying_drop = if c.lying {
            // The plane sits a little under a curved top; the apex is what counts.
            c.height - c.plane.at(c.center.x, c.center.y)
        } else {
            0.0
        };
        let top_center = DVec3::new(c.center.x, c.center.y, z_top) + self.normal * lying_drop;
        let position = top_center - self.normal * (c.height / 2.0);
        let corners = c.rect.corners().map(|q| {
            let z = if alpha.z.abs() > 1e-9 {
                (beta - alpha.x * q.x - alpha.y * q.y) / alpha.z
            } else {
                z_top
            };
            [q.x, q.y, z]
        });
        (position, corners)
    }

    /// Claims the block's sides: the region's points inside its footprint (plus
    /// the claim margin) and not above its top are taken, so the next layer down
    /// does not see this block's sides as another top.
    fn claim_footprint(&mut self, c: &Candidate, region: &[u32]) {
        let p = self.params;
        let margin = p.claim_margin_mm;
        let top = c.height + p.plane_tolerance_mm;
        let round = c.shape == Shape::Cylinder && !c.lying;
        for &k in region {
            let k = k as usize;
            if self.taken[k] || self.hgt[k] as f64 > top {
                continue;
            }
            let q = DVec2::new(self.wx[k] as f64, self.wy[k] as f64);
            let inside = if round {
                (q - c.center).length() <= c.rect.half.x + margin
            } else {
                let l = c.rect.local(q);
                l.x.abs() <= c.rect.half.x + margin && l.y.abs() <= c.rect.half.y + margin
            };
            if inside {
                self.taken[k] = true;
            }
        }
    }

    fn finish(mut self, segmenter: &str, t0: Instant) -> PerceptionReport {
        // Reading order in the image: top row first.
        let mut labels = vec![0u32; self.w * self.h];
        let mut order: Vec<usize> = (0..self.detections.len()).collect();
        order.sort_by(|&a, &b| {
            let (pa, pb) = (
                self.detections[a].top.centroid_px,
                self.detections[b].top.centroid_px,
            );
            ((pa[1] / 20.0).floor(), pa[0])
                .partial_cmp(&((pb[1] / 20.0).floor(), pb[0]))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut dets = Vec::with_capacity(order.len());
        for (i, &j) in order.iter().enumerate() {
            let mut d = self.detections[j].clone();
            d.id = i as u32 + 1;
            for &k in &self.top_pixels[j] {
                labels[k as usize] = d.id;
            }
            dets.push(d);
        }
        self.detections = dets;
        if let Some(set) = self.set {
            let more = count_warnings(&self.detections, set);
            self.warnings.extend(more);
        }
        PerceptionReport {
            segmenter: segmenter.to_owned(),
            width: self.frame.width,
            height: self.frame.height,
            detections: self.detections,
            rejected: self.rejected,
            warnings: self.warnings,
            elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
            labels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points along the outline of an axis-aligned `l` x `w` rectangle at the origin.
    fn rect_outline(l: f64, w: f64) -> Vec<DVec2> {
        let mut pts = Vec::new();
        for i in 0..=10 {
            let t = i as f64 / 10.0;
            pts.push(DVec2::new(-l / 2.0 + t * l, -w / 2.0));
            pts.push(DVec2::new(-l / 2.0 + t * l, w / 2.0));
            pts.push(DVec2::new(-l / 2.0, -w / 2.0 + t * w));
            pts.push(DVec2::new(l / 2.0, -w / 2.0 + t * w));
        }
        pts
    }

    /// A measured 30 x 25 x 25 mm cuboid top at the origin, x along the world x.
    fn cuboid(hidden: [bool; 4]) -> Candidate {
        let rect = OrientedRect {
            center: DVec2::ZERO,
            axis: DVec2::X,
            half: DVec2::new(15.0, 12.5),
        };
        Candidate {
            pixels: Vec::new(),
            shape: Shape::Cuboid,
            lying: false,
            rect,
            size: DVec2::new(30.0, 25.0),
            height: 25.0,
            center: DVec2::ZERO,
            plane: Plane([25.0, 0.0, 0.0]),
            area: 750.0,
            rect_fill: 1.0,
            circle_fill: 0.6,
            curvature: 0.0,
            hidden,
            bbox: [0, 0, 0, 0],
            centroid_px: DVec2::ZERO,
        }
    }

    fn pose_50x25() -> TypePose {
        TypePose {
            type_index: 0,
            shape: Shape::Cuboid,
            lying: false,
            footprint: [50.0, 25.0],
            height: 25.0,
            axes: [Axis::Z, Axis::X, Axis::Y],
        }
    }

    #[test]
    fn spans_hold_each_rows_and_columns_ends() {
        // An L in a 10-pixel-wide image: row 1 columns 2..=4, rows 2-3 column 2.
        let w = 10;
        let pix = [12, 13, 14, 22, 32];
        let s = Spans::of(&pix, w, [2, 1, 4, 3]);
        assert_eq!(s.rows, vec![(2, 4), (2, 2), (2, 2)]);
        assert_eq!(s.cols, vec![(1, 3), (1, 1), (1, 1)]);
        // A row of the box the piece misses keeps the empty marker.
        let s = Spans::of(&[12, 32], w, [2, 1, 2, 3]);
        assert_eq!(s.rows[1], (u32::MAX, 0));
    }

    #[test]
    fn the_outline_filter_keeps_rectangles_and_refuses_the_rest() {
        let p = PerceptionParams::default();
        let edge = rect_outline(40.0, 20.0);
        let o = outline_filter(800.0, &edge, &p).unwrap();
        assert!((o.rect_fill - 1.0).abs() < 1e-9, "{}", o.rect_fill);
        assert!(o.circle_fill < o.rect_fill);
        assert!((o.rect.half.x - 20.0).abs() < 1e-9, "long side first");
        let why = outline_filter(f64::INFINITY, &edge, &p).unwrap_err();
        assert!(why.contains("edge-on"), "{why}");
        let why = outline_filter(p.min_area_mm2 - 1.0, &edge, &p).unwrap_err();
        assert!(why.contains("minimum area"), "{why}");
        // Half the rectangle filled (an L, a ring): neither a box top nor a disc.
        let why = outline_filter(400.0, &edge, &p).unwrap_err();
        assert!(why.starts_with("neither rectangular nor circular"), "{why}");
    }

    #[test]
    fn hidden_sides_are_the_sides_whose_boundary_is_occluded() {
        let rect = OrientedRect {
            center: DVec2::ZERO,
            axis: DVec2::X,
            half: DVec2::new(20.0, 10.0),
        };
        // The +x end occluded, the rest open.
        let boundary: Vec<(DVec2, bool)> = rect_outline(40.0, 20.0)
            .into_iter()
            .map(|q| (q, q.x > 19.9))
            .collect();
        let share = boundary.iter().filter(|b| b.1).count() as f64 / boundary.len() as f64;
        assert_eq!(
            hidden_sides(&rect, &boundary, Shape::Cuboid, false, share),
            [true, false, false, false]
        );
        let open: Vec<(DVec2, bool)> = boundary.iter().map(|b| (b.0, false)).collect();
        assert_eq!(
            hidden_sides(&rect, &open, Shape::Cuboid, false, 0.0),
            [false; 4]
        );
        // A standing cylinder has no sides: partly hidden means hidden all round.
        assert_eq!(
            hidden_sides(&rect, &boundary, Shape::Cylinder, false, 0.1),
            [true; 4]
        );
        assert_eq!(
            hidden_sides(&rect, &boundary, Shape::Cylinder, false, 0.01),
            [false; 4]
        );
    }

    #[test]
    fn completion_grows_only_a_hidden_side_and_moves_the_centre_away_from_it() {
        // +x hidden: the 30 mm measured becomes the type's 50 mm, the centre moves
        // 10 mm towards +x, and the visible -x edge stays where it was seen.
        let mut c = cuboid([true, false, false, false]);
        complete_from_type(&mut c, &pose_50x25(), false);
        assert_eq!(c.size, DVec2::new(50.0, 25.0));
        assert!((c.center - DVec2::new(10.0, 0.0)).length() < 1e-12);
        assert_eq!(c.rect.half, DVec2::new(25.0, 12.5));
        assert!((c.rect.local(DVec2::new(-15.0, 0.0)).x + 25.0).abs() < 1e-12);
        // Nothing hidden: the measurement stands, even if it disagrees.
        let mut c = cuboid([false; 4]);
        complete_from_type(&mut c, &pose_50x25(), false);
        assert_eq!(c.size, DVec2::new(30.0, 25.0));
        assert_eq!(c.center, DVec2::ZERO);
    }

    #[test]
    fn a_swapped_match_turns_the_axes_with_the_hidden_sides() {
        // Measured 30 x 25 with -y hidden; the type's long side is the hidden one.
        let mut c = cuboid([false, false, false, true]);
        complete_from_type(&mut c, &pose_50x25(), true);
        assert!((c.rect.axis - DVec2::Y).length() < 1e-12);
        assert_eq!(c.hidden, [false, true, false, false]);
        assert_eq!(c.size, DVec2::new(50.0, 30.0));
        assert!(detection_yaw_deg(&c) > 89.9 && detection_yaw_deg(&c) <= 90.0);
    }

    #[test]
    fn confidence_falls_with_the_match_error_and_without_a_match() {
        let p = PerceptionParams::default();
        let c = cuboid([false; 4]);
        let exact = detection_confidence(&c, Some(0.0), true, &p);
        let off = detection_confidence(&c, Some(p.match_tolerance_mm), true, &p);
        let none = detection_confidence(&c, None, true, &p);
        assert!((exact - 1.0).abs() < 1e-12, "{exact}");
        assert!((off - 0.5).abs() < 1e-12, "{off}");
        assert!((none - 0.4).abs() < 1e-12, "{none}");
        assert_eq!(detection_confidence(&c, None, false, &p), exact);
    }
}
