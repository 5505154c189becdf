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
    /// What design.json records: the file, its hash, the mask's size.
    pub fn metadata(&self) -> serde_json::Value {
        serde_json::json!({"file": self.file, "sha256": self.sha256, "mask_px": self.mask_px})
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
