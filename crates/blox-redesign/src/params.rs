//! Parameters of the redesign and of the robustness trials, with the paper's defaults,
//! and their validation (a bad value is reported, never a panic).

use blox_equilibrium::RobustOptions;
use serde::{Deserialize, Serialize};

/// Default collision threshold (mm): a side-by-side gap below this is widened. Chosen
/// from measurements (docs/redesign.md, 2 mm / 2 deg noise): two pillars with a gap of
/// 3 / 5 / 6 / 8 mm were built completely in 84.5 / 92 / 96.5 / 98% of 200 trials; on
/// the tight set, thresholds 3 / 4 / 5 / 6 / 8 mm gave 91.4 / 94.0 / 94.5 / 95.3 /
/// 95.7% completion after redesign with mean moves of 8.5 / 8.5 / 8.7 / 9.0 / 10.1 mm:
/// 6 mm is the knee.
pub const DEFAULT_THRESHOLD_MM: f64 = 6.0;

/// How a sampled position's stability is decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeMode {
    /// [`blox_sim::stands`]: the paper's 500-step verdict, early exit when a block has
    /// clearly fallen. Exact, slower on positions that stand.
    Stands,
    /// As `Stands`, and also stops early once every block has come to rest (well
    /// inside the thresholds and still for 40 steps, after at least 60). Same verdict
    /// as `Stands` on every prefix of the 92 fixture designs (tests/settle.rs), and the
    /// redesign gave the same moves with exact probes on the designs compared. Moves are
    /// checked with this verdict too; the final design is then checked in full
    /// ([`blox_sim::check_prefixes`]) and, should a prefix that stood no longer stand,
    /// the redesign is redone with `Stands` (`RedesignReport::exact_rerun`).
    Settle,
    /// The hybrid verdict (blox_equilibrium::clear_static_verdict): static
    /// equilibrium where it is clear (balanced under a tilt of atan 0.1, or clearly
    /// unbalanced), `Settle` in the band between. The final check is the hybrid's
    /// too; a regression there redoes the redesign with `Stands`, as for `Settle`.
    Hybrid,
}

/// Parameters of the perturbation redesign. Every field has a default (the paper's
/// where it gives one), so `{}` is a valid JSON form.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RedesignParams {
    /// Points per circle (paper: 8), evenly spaced in angle starting along +x.
    pub samples_per_circle: u32,
    /// Concentric circles (paper: 10), radii evenly spaced from `min_radius_mm` to
    /// `max_radius_mm` (paper: 1 and 15 mm).
    pub circles: u32,
    pub min_radius_mm: f64,
    pub max_radius_mm: f64,
    /// A block is visited (evaluated) at most this often (paper: 10).
    pub max_visits: u32,
    /// Collision threshold (mm): criterion 1 fires when a block's surface distance to
    /// another block it overlaps along gravity is below this, and a sample this close
    /// to a block beside it is not free of collision.
    pub threshold_mm: f64,
    /// A sample must land at the block's own height within this (mm): one that lands
    /// lower has lost its support (counted as unstable), one that lands higher sits on
    /// a neighbour it would hit (counted as a collision). Later blocks must keep their
    /// heights within this when a move is applied.
    pub level_tolerance_mm: f64,
    /// Moves shorter than this (mm) are not applied: far below what a robot can place,
    /// and the mean of a symmetric set of samples is the current position up to
    /// rounding and physics jitter (without it a block can shuttle between two points
    /// 0.2 mm apart on every visit).
    pub min_move_mm: f64,
    /// Applied positions are rounded to this step (mm); 0 keeps them unrounded.
    pub round_mm: f64,
    pub probe: ProbeMode,
    /// Walk each ray of samples (one angle, all radii) from the outside in and take the
    /// samples inside the first stable one as stable without simulating them. Exact
    /// whenever the set of stable positions is star-shaped around the block (the usual
    /// case: a block is stable while its centre of mass stays over its support);
    /// cuts the simulations of a visit from 80 to about 10-30. Off: every
    /// collision-free sample is simulated.
    pub ray_inference: bool,
    /// Beyond the paper, off by default: weight the mean of the stable,
    /// collision-free samples by each sample's static-equilibrium margin (the load
    /// factor of `blox_equilibrium::block_margin`, the block dropped at the sample
    /// in its own prefix), so the move leans towards positions farther from
    /// tipping or sliding. Costs one margin (9 small programs) per good sample.
    pub margin_weighted_mean: bool,
    /// Beyond the paper, 0.2 by default (0 turns it off: the paper's three criteria):
    /// a block whose own static margin where it stands, in its prefix, is below this
    /// load factor is flagged (criterion 4, [`crate::Criterion::LowMargin`]), and the
    /// good samples below it are left out of the mean. When no good sample reaches
    /// it, a block flagged only for its margin stays, and one flagged for another
    /// criterion too moves to the mean of all good samples (the paper's rule), so it
    /// never blocks a fix. Why 0.2: a block with less stands exactly and still falls
    /// in PyBullet or on a table (the kettle of ../shared/fixtures/vlm-designs:
    /// side bars at 0.178 creep in PyBullet, at 0.2 they stand; docs/redesign.md).
    pub min_margin: f64,
    /// The robustness verdict the design is checked with before and after
    /// ([`blox_equilibrium::check_robust`]: margin and seeded jittered copies); the
    /// report names the blocks the redesign could not make robust. `None`: no check.
    pub robust_check: Option<RobustOptions>,
}

impl Default for RedesignParams {
    fn default() -> Self {
        RedesignParams {
            samples_per_circle: 8,
            circles: 10,
            min_radius_mm: 1.0,
            max_radius_mm: 15.0,
            max_visits: 10,
            threshold_mm: DEFAULT_THRESHOLD_MM,
            level_tolerance_mm: 0.5,
            min_move_mm: 0.5,
            round_mm: 0.001,
            probe: ProbeMode::Hybrid,
            ray_inference: true,
            margin_weighted_mean: false,
            min_margin: 0.2,
            robust_check: Some(RobustOptions::default()),
        }
    }
}

impl RedesignParams {
    /// The radii of the sample circles (mm), smallest first.
    pub fn radii(&self) -> Vec<f64> {
        let n = self.circles as usize;
        match n {
            0 => Vec::new(),
            1 => vec![self.max_radius_mm],
            _ => (0..n)
                .map(|k| {
                    self.min_radius_mm
                        + (self.max_radius_mm - self.min_radius_mm) * k as f64 / (n - 1) as f64
                })
                .collect(),
        }
    }

    /// Every problem with the values, or `Ok`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut p = Vec::new();
        if self.samples_per_circle == 0 || self.samples_per_circle > 360 {
            p.push(format!(
                "samples_per_circle must be 1..=360, got {}",
                self.samples_per_circle
            ));
        }
        if self.circles == 0 || self.circles > 100 {
            p.push(format!("circles must be 1..=100, got {}", self.circles));
        }
        positive(&mut p, "min_radius_mm", self.min_radius_mm, false);
        positive(&mut p, "max_radius_mm", self.max_radius_mm, false);
        if self.min_radius_mm.is_finite()
            && self.max_radius_mm.is_finite()
            && self.min_radius_mm > self.max_radius_mm
        {
            p.push(format!(
                "min_radius_mm ({}) must not exceed max_radius_mm ({})",
                self.min_radius_mm, self.max_radius_mm
            ));
        }
        if self.max_radius_mm.is_finite() && self.max_radius_mm > 200.0 {
            p.push(format!(
                "max_radius_mm must be at most 200 mm, got {}",
                self.max_radius_mm
            ));
        }
        if self.max_visits == 0 || self.max_visits > 1000 {
            p.push(format!(
                "max_visits must be 1..=1000, got {}",
                self.max_visits
            ));
        }
        positive(&mut p, "threshold_mm", self.threshold_mm, true);
        if self.threshold_mm.is_finite() && self.threshold_mm > 100.0 {
            p.push(format!(
                "threshold_mm must be at most 100 mm, got {}",
                self.threshold_mm
            ));
        }
        positive(&mut p, "level_tolerance_mm", self.level_tolerance_mm, false);
        positive(&mut p, "min_move_mm", self.min_move_mm, true);
        positive(&mut p, "round_mm", self.round_mm, true);
        positive(&mut p, "min_margin", self.min_margin, true);
        if self.min_margin.is_finite() && self.min_margin > 1.0 {
            p.push(format!(
                "min_margin must be at most 1 (a push of the block's whole weight), got {}",
                self.min_margin
            ));
        }
        if let Some(r) = &self.robust_check {
            positive(&mut p, "robust_check.min_margin", r.min_margin, true);
            positive(&mut p, "robust_check.jitter_mm", r.jitter_mm, true);
            positive(&mut p, "robust_check.jitter_deg", r.jitter_deg, true);
            if !(1..=100).contains(&r.copies) {
                p.push(format!(
                    "robust_check.copies must be 1..=100, got {}",
                    r.copies
                ));
            }
        }
        ParamError::check(p)
    }

    /// The paper's redesign: its three criteria, no margin and no robustness check.
    pub fn paper() -> RedesignParams {
        RedesignParams {
            min_margin: 0.0,
            robust_check: None,
            ..RedesignParams::default()
        }
    }
}

/// Parameters of the simulated construction trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobustnessParams {
    pub trials: u32,
    /// Standard deviation (mm) of the Gaussian noise added to each of a block's planned
    /// x and y when it is put down.
    pub noise_mm: f64,
    /// Standard deviation (deg) of the Gaussian noise added to its yaw.
    pub yaw_noise_deg: f64,
    /// Trial k draws from a ChaCha8 stream seeded with `seed`, stream number k: the
    /// result does not depend on threads or scheduling.
    pub seed: u64,
    /// Steps simulated (at the physics step, 240 Hz) after each block is put down
    /// before its placement is judged: 240 = 1 s, ample for a block to settle or for a
    /// misplaced one to slide or tip past the tolerance.
    pub settle_steps: u32,
    /// Extra steps after the last block before the end state is judged; with the last
    /// block's settle steps they make the paper's 500-step check of the whole structure.
    pub final_steps: u32,
    /// A block is put down this far (mm) above the highest point under its footprint:
    /// never exactly touching (parry's degenerate contact kicks a block), and a fall
    /// of well under a millimetre.
    pub clearance_mm: f64,
    /// Blocks tilted less than this (deg) are treated as upright when working out where
    /// the next block lands (exact footprint); tilted ones by their bounding box.
    pub upright_tilt_deg: f64,
    /// Stop a settle phase early once every block is at rest (moved under 2 um per 10
    /// steps for 40 steps, after at least 60): same judgement, a fraction of the cost.
    pub rest_exit: bool,
}

impl Default for RobustnessParams {
    fn default() -> Self {
        RobustnessParams {
            trials: 100,
            noise_mm: 2.0,
            yaw_noise_deg: 2.0,
            seed: 0,
            settle_steps: 240,
            final_steps: 260,
            clearance_mm: 0.25,
            upright_tilt_deg: 2.0,
            rest_exit: true,
        }
    }
}

impl RobustnessParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut p = Vec::new();
        if self.trials == 0 || self.trials > 1_000_000 {
            p.push(format!("trials must be 1..=1000000, got {}", self.trials));
        }
        positive(&mut p, "noise_mm", self.noise_mm, true);
        if self.noise_mm > 100.0 {
            p.push(format!(
                "noise_mm must be at most 100, got {}",
                self.noise_mm
            ));
        }
        positive(&mut p, "yaw_noise_deg", self.yaw_noise_deg, true);
        if self.yaw_noise_deg > 180.0 {
            p.push(format!(
                "yaw_noise_deg must be at most 180, got {}",
                self.yaw_noise_deg
            ));
        }
        if self.settle_steps == 0 || self.settle_steps > 100_000 {
            p.push(format!(
                "settle_steps must be 1..=100000, got {}",
                self.settle_steps
            ));
        }
        if self.final_steps > 100_000 {
            p.push(format!(
                "final_steps must be at most 100000, got {}",
                self.final_steps
            ));
        }
        positive(&mut p, "clearance_mm", self.clearance_mm, false);
        if self.clearance_mm > 50.0 {
            p.push(format!(
                "clearance_mm must be at most 50, got {}",
                self.clearance_mm
            ));
        }
        positive(&mut p, "upright_tilt_deg", self.upright_tilt_deg, false);
        ParamError::check(p)
    }
}

fn positive(p: &mut Vec<String>, name: &str, v: f64, zero_ok: bool) {
    let ok = v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0));
    if !ok {
        let want = if zero_ok { ">= 0" } else { "> 0" };
        p.push(format!("{name} must be a finite number {want}, got {v}"));
    }
}

/// Bad parameters or an input the computation cannot use; every problem is listed.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[error("{}", .problems.join("; "))]
pub struct ParamError {
    pub problems: Vec<String>,
}

impl ParamError {
    pub fn new(problem: impl Into<String>) -> ParamError {
        ParamError {
            problems: vec![problem.into()],
        }
    }
    fn check(problems: Vec<String>) -> Result<(), ParamError> {
        if problems.is_empty() {
            Ok(())
        } else {
            Err(ParamError { problems })
        }
    }
}

/// Checks that a design's numbers can be simulated (finite positions, yaws and
/// dimensions). Designs read by blox-core always pass; hand-built ones may not.
pub fn validate_blocks(blocks: &[blox_core::Block]) -> Result<(), ParamError> {
    let p = blox_core::design::number_problems(blocks);
    ParamError::check(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_radii() {
        let r = RedesignParams::default().radii();
        assert_eq!(r.len(), 10);
        assert_eq!(r[0], 1.0);
        assert_eq!(r[9], 15.0);
        assert!((r[1] - (1.0 + 14.0 / 9.0)).abs() < 1e-12);
    }

    #[test]
    fn defaults_are_valid_and_bad_values_are_all_listed() {
        assert!(RedesignParams::default().validate().is_ok());
        assert!(RobustnessParams::default().validate().is_ok());
        let bad = RedesignParams {
            circles: 0,
            threshold_mm: f64::NAN,
            min_radius_mm: 20.0,
            ..Default::default()
        };
        let e = bad.validate().unwrap_err();
        assert_eq!(e.problems.len(), 3, "{e}");
        let bad = RobustnessParams {
            trials: 0,
            noise_mm: -1.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().problems.len(), 2);
    }

    #[test]
    fn json_form_fills_defaults_and_rejects_unknown_fields() {
        let p: RedesignParams = serde_json::from_str(r#"{"threshold_mm": 4}"#).unwrap();
        assert_eq!(p.threshold_mm, 4.0);
        assert_eq!(p.circles, 10);
        assert!(serde_json::from_str::<RedesignParams>(r#"{"radius": 4}"#).is_err());
        let r: RobustnessParams = serde_json::from_str(r#"{"seed": 7}"#).unwrap();
        assert_eq!((r.seed, r.trials), (7, 100));
    }
}
