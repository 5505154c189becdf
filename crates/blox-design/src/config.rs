//! What a Phase I run is asked to do: target, block set, candidates, model, seed,
//! temperatures and limits. Plain data; the CLI fills it from its flags.

use blox_core::BlockSet;
use blox_equilibrium::RobustOptions;
use blox_sim::PhysicsParams;
use serde::Serialize;

/// Sampling temperature of each kind of request.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Temperatures {
    /// describe, plan, order, positions: varied, so that candidates differ (paper: 0.5).
    pub generate: f64,
    /// Repairs of an unusable answer: a correction, not a new idea.
    pub repair: f64,
    /// Stability corrections (paper: 0).
    pub feedback: f64,
    /// Both rating turns (paper: 0).
    pub rating: f64,
    /// Knockout comparisons.
    pub compare: f64,
}

impl Default for Temperatures {
    fn default() -> Self {
        Temperatures {
            generate: 0.5,
            repair: 0.0,
            feedback: 0.0,
            rating: 0.0,
            compare: 0.0,
        }
    }
}

/// Most candidates one run may ask for.
pub const MAX_CANDIDATES: usize = 100;

/// Most look-and-revise rounds per candidate: each costs up to a revision (with its
/// repairs and feedback), a rating (2 requests) and a comparison (2 requests).
pub const MAX_LOOK_ROUNDS: usize = 5;

/// A Phase I run.
#[derive(Clone, Debug)]
pub struct DesignConfig {
    /// The word or phrase to build ("giraffe").
    pub target: String,
    pub blockset: BlockSet,
    /// Designs made in parallel (paper: 10).
    pub candidates: usize,
    pub model: String,
    /// Seeds every request (see [`DesignConfig::candidate_seed`]) and is recorded.
    pub seed: u64,
    /// Re-prompts with the exact problems when an answer is unusable, per stage.
    pub max_repairs: usize,
    /// Stability correction rounds (paper: 2).
    pub max_feedback_rounds: usize,
    /// Look-and-revise rounds per candidate (beyond the paper; 0 turns them off).
    pub look_rounds: usize,
    /// Side of the square images shown to the model (px).
    pub image_size: u32,
    pub max_tokens: u32,
    pub temperatures: Temperatures,
    pub physics: PhysicsParams,
    /// A picture the design should look like (`design --image`): every design stage
    /// and the rating see it; `None` for a word alone.
    pub reference: Option<Reference>,
}

/// A picture the design is to look like (`bloxnet design --image`): what the model
/// is shown, and what the run folder records about its source.
#[derive(Clone, Serialize)]
pub struct Reference {
    /// The file's name as given (no folders).
    pub file: String,
    /// SHA-256 of the file's bytes (hex).
    pub sha256: String,
    /// The copy in the run folder: `input.png` or `input.jpg`.
    pub copy: String,
    /// The silhouette the picture was understood as: width x height px.
    pub mask_px: [usize; 2],
    /// What was understood, in words (background, kind, colours).
    pub understood: String,
    /// The file's bytes (copied into the run folder as `copy`).
    #[serde(skip)]
    pub bytes: Vec<u8>,
    /// The picture as the model sees it (PNG).
    #[serde(skip)]
    pub png: Vec<u8>,
    /// The picture beside its silhouette (PNG): `input-understood.png`.
    #[serde(skip)]
    pub understood_png: Vec<u8>,
    /// The silhouette itself, `mask_px[0]` x `mask_px[1]`, rows from the top: what a
    /// design's front view is compared with ([`Reference::front_view_iou`]).
    #[serde(skip)]
    pub mask: Vec<bool>,
}

/// The run folder's picture of what was understood.
pub const UNDERSTOOD_PNG: &str = "input-understood.png";

// Not derived: the bytes would fill a debug print.
impl std::fmt::Debug for Reference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reference")
            .field("file", &self.file)
            .field("sha256", &self.sha256)
            .field("mask_px", &self.mask_px)
            .field("bytes", &self.bytes.len())
            .finish_non_exhaustive()
    }
}

impl Reference {
    /// What design.json records: the file, its hash, the mask's size and, for a
    /// dropped design, its front view's IoU with the mask.
    pub fn metadata(&self, design: &blox_core::Design) -> serde_json::Value {
        let mut v =
            serde_json::json!({"file": self.file, "sha256": self.sha256, "mask_px": self.mask_px});
        if let Some(iou) = self.front_view_iou(design) {
            v["front_view_iou"] = serde_json::json!((iou * 1000.0).round() / 1000.0);
        }
        v
    }

    /// How well a dropped design's front view (viewer at -y) covers the silhouette:
    /// intersection over union, with the design scaled so that its height is the
    /// silhouette's and centred on it (a model's design has no scale of its own
    /// against the picture). `None` without a mask or a dropped design (no `z`).
    pub fn front_view_iou(&self, design: &blox_core::Design) -> Option<f64> {
        let [w, h] = self.mask_px;
        if w == 0 || h == 0 || self.mask.len() != w * h {
            return None;
        }
        // Each block's front-view rectangle [x0, x1, z0, z1] (mm).
        let rects: Vec<[f64; 4]> = design
            .blocks
            .iter()
            .map(|b| {
                let z = b.position.z?;
                let (hx, hy) = b.dimensions.half_footprint();
                let (s, c) = b.yaw_rad().sin_cos();
                let half = match b.dimensions {
                    blox_core::Dimensions::Cylinder { .. } => hx,
                    _ => c.abs() * hx + s.abs() * hy,
                };
                let hz = b.dimensions.height() / 2.0;
                Some([b.position.x - half, b.position.x + half, z - hz, z + hz])
            })
            .collect::<Option<_>>()?;
        let lo = |i: usize| rects.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min);
        let hi = |i: usize| rects.iter().map(|r| r[i]).fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1, z0, z1) = (lo(0), hi(1), lo(2), hi(3));
        let filled = |u: usize, v: usize| self.mask[v * w + u];
        let cols = (0..w).filter(|&u| (0..h).any(|v| filled(u, v)));
        let rows = (0..h).filter(|&v| (0..w).any(|u| filled(u, v)));
        let (u0, u1) = (cols.clone().min()?, cols.max()?);
        let (v0, v1) = (rows.clone().min()?, rows.max()?);
        let mm_per_px = (z1 - z0) / (v1 + 1 - v0) as f64;
        if !(mm_per_px.is_finite() && mm_per_px > 0.0) {
            return None;
        }
        // Pixel (u, v) is at x = xc + (u + 0.5 - uc) * s, z = z0 + (v1 + 1 - v - 0.5) * s.
        let (xc, uc) = ((x0 + x1) / 2.0, (u0 + u1 + 1) as f64 / 2.0);
        let to_px = |x: f64| uc + (x - xc) / mm_per_px;
        // Visit every pixel the silhouette or the design covers.
        let ua = (to_px(x0).floor() as i64).min(u0 as i64);
        let ub = (to_px(x1).ceil() as i64).max(u1 as i64 + 1);
        let (mut inter, mut union) = (0u64, 0u64);
        for v in v0..=v1 {
            let z = z0 + ((v1 + 1 - v) as f64 - 0.5) * mm_per_px;
            for u in ua..ub {
                let x = xc + (u as f64 + 0.5 - uc) * mm_per_px;
                let d = rects
                    .iter()
                    .any(|r| r[0] <= x && x < r[1] && r[2] <= z && z < r[3]);
                let m = (0..w as i64).contains(&u) && filled(u as usize, v);
                inter += (d && m) as u64;
                union += (d || m) as u64;
            }
        }
        (union > 0).then(|| inter as f64 / union as f64)
    }
}

impl DesignConfig {
    /// The paper's defaults (10 candidates, gpt-4o, 2 repairs, 2 feedback rounds),
    /// and 2 look-and-revise rounds.
    pub fn new(target: impl Into<String>, blockset: BlockSet) -> DesignConfig {
        DesignConfig {
            target: target.into(),
            blockset,
            candidates: 10,
            model: "gpt-4o".into(),
            seed: 0,
            max_repairs: 2,
            max_feedback_rounds: 2,
            look_rounds: 2,
            image_size: 512,
            max_tokens: 4096,
            temperatures: Temperatures::default(),
            physics: PhysicsParams::default(),
            reference: None,
        }
    }

    /// The `seed` sent with every request of candidate `k`: `seed * 1000 + k` (kept
    /// below 2^53). Equal prompts of different candidates are thus distinct requests,
    /// with their own samples and cache entries.
    pub fn candidate_seed(&self, k: usize) -> u64 {
        self.seed.wrapping_mul(1000).wrapping_add(k as u64) & ((1u64 << 53) - 1)
    }

    /// The `seed` of knockout comparisons: `seed * 1000 + 999`.
    pub fn compare_seed(&self) -> u64 {
        self.candidate_seed(999)
    }

    /// The robustness test of every candidate (blox-equilibrium's defaults: margin
    /// 0.2, 4 copies jittered 1 mm / 1 degree), seeded by the run's seed so that
    /// every candidate faces the same jitters and a re-run the same verdicts.
    pub fn robust_options(&self) -> RobustOptions {
        RobustOptions {
            seed: self.seed,
            ..RobustOptions::default()
        }
    }

    /// Problems with the settings, one line each (empty when fine).
    pub fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        if self.target.trim().is_empty() {
            p.push("the target is empty: give a word or phrase such as \"giraffe\"".into());
        }
        if self.target.chars().count() > 200 {
            p.push("the target is longer than 200 characters".into());
        }
        if self.candidates == 0 || self.candidates > MAX_CANDIDATES {
            p.push(format!(
                "--candidates {} is out of range (allowed: 1 to {MAX_CANDIDATES})",
                self.candidates
            ));
        }
        if self.look_rounds > MAX_LOOK_ROUNDS {
            p.push(format!(
                "--look-rounds {} is out of range (allowed: 0 to {MAX_LOOK_ROUNDS})",
                self.look_rounds
            ));
        }
        if self.model.trim().is_empty() {
            p.push("the model name is empty".into());
        }
        if !(64..=2048).contains(&self.image_size) {
            p.push(format!(
                "image size {} px is out of range (allowed: 64 to 2048)",
                self.image_size
            ));
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blox_core::Design;

    fn reference(w: usize, h: usize, filled: impl Fn(usize, usize) -> bool) -> Reference {
        Reference {
            file: "t.png".into(),
            sha256: String::new(),
            copy: "input.png".into(),
            mask_px: [w, h],
            understood: String::new(),
            bytes: Vec::new(),
            png: Vec::new(),
            understood_png: Vec::new(),
            mask: (0..w * h).map(|i| filled(i % w, i / w)).collect(),
        }
    }

    fn column(width: f64, yaw: f64) -> Design {
        Design::from_json_str(
            &format!(
                r#"[{{"name": "c", "shape": "cuboid", "dimensions": {{"x": {width}, "y": 25, "z": 50}},
                    "position": {{"x": 40, "y": 0, "z": 25}}, "yaw": {yaw}}}]"#
            ),
            "t",
        )
        .unwrap()
    }

    /// The design is scaled to the mask's height and centred on it, wherever the
    /// mask lies in the picture and wherever the design stands.
    #[test]
    fn front_view_iou_scales_to_the_silhouette() {
        // A 10 x 20 px upright rectangle with empty margins around it.
        let r = reference(30, 40, |u, v| {
            (10..20).contains(&u) && (12..32).contains(&v)
        });
        let same = r.front_view_iou(&column(25.0, 0.0)).unwrap();
        assert!((same - 1.0).abs() < 0.01, "{same}");
        // Half as wide: half the silhouette.
        let thin = r.front_view_iou(&column(12.5, 0.0)).unwrap();
        assert!((thin - 0.5).abs() < 0.06, "{thin}");
        // Turned 90 degrees the 12.5 x 25 block shows its 25 mm side again.
        let turned = r.front_view_iou(&column(12.5, 90.0)).unwrap();
        assert!((turned - 1.0).abs() < 0.01, "{turned}");
        // No z (not dropped), or no mask: nothing to say.
        let mut flat = column(25.0, 0.0);
        flat.blocks[0].position.z = None;
        assert_eq!(r.front_view_iou(&flat), None);
        assert_eq!(
            reference(4, 4, |_, _| false).front_view_iou(&column(25.0, 0.0)),
            None
        );
    }
}
