//! What a run records: per stage, per feedback round, per candidate, and the run's
//! totals; written as `report.json` (serde) and `report.md` (for people).

use crate::ask::CallStats;
use crate::config::Temperatures;
use crate::judge::Rating;
use crate::prompts::{JitterFall, WeakBlock};
use crate::select::Selection;
use blox_equilibrium::RobustnessSummary;
use serde::Serialize;
use std::fmt::Write as _;

/// One stage of one candidate.
#[derive(Clone, Debug, Serialize)]
pub struct StageRecord {
    pub stage: String,
    pub temperature: f64,
    /// Requests made for this stage (1 + repairs).
    pub calls: u32,
    pub repairs: u32,
    pub ok: bool,
    /// The problems sent back, one list per unusable answer.
    pub problems: Vec<Vec<String>>,
    pub error: Option<String>,
}

impl StageRecord {
    pub fn new(stage: &str, temperature: f64) -> StageRecord {
        StageRecord {
            stage: stage.to_owned(),
            temperature,
            calls: 0,
            repairs: 0,
            ok: false,
            problems: Vec::new(),
            error: None,
        }
    }
}

/// One feedback round: a correction of an unstable design, or a revision of one
/// that stands but is not robust.
#[derive(Clone, Debug, Serialize)]
pub struct FeedbackRecord {
    pub round: usize,
    /// Why the round was asked for: "unstable" or "not robust".
    pub reason: String,
    /// The block whose addition made the structure unstable (not robust: the block
    /// added at the first step that is not robust).
    pub added_block: String,
    /// Unstable: the block that moved most (shown in red), how far and how much it
    /// turned.
    pub moved_block: Option<String>,
    pub moved_index: Option<usize>,
    pub displacement_mm: Option<[f64; 3]>,
    pub rotation_deg: Option<f64>,
    /// Not robust: the weakest block (shown in red) when its margin is too thin,
    /// and the first step that fell with the blocks 1 mm off, if any did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weak: Option<WeakBlock>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jitter: Option<JitterFall>,
    /// Image files in the candidate folder.
    pub images: Vec<String>,
    /// "corrected", or why the previous design was kept.
    pub outcome: String,
    pub repairs: u32,
    /// The verdicts of the re-check of the corrected design.
    pub stable_after: Option<bool>,
    pub robust_after: Option<bool>,
    /// What the static-equilibrium analysis added to the feedback (may be empty).
    pub static_notes: Vec<String>,
    /// The look-and-revise round whose revision this round corrected (`None`: the
    /// first design).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub look_round: Option<usize>,
}

impl FeedbackRecord {
    /// A round not yet asked: no images, no outcome.
    pub fn new(round: usize, reason: &str, added_block: &str) -> FeedbackRecord {
        FeedbackRecord {
            round,
            reason: reason.to_owned(),
            added_block: added_block.to_owned(),
            moved_block: None,
            moved_index: None,
            displacement_mm: None,
            rotation_deg: None,
            weak: None,
            jitter: None,
            images: Vec::new(),
            outcome: String::new(),
            repairs: 0,
            stable_after: None,
            robust_after: None,
            static_notes: Vec::new(),
            look_round: None,
        }
    }
}

/// One look-and-revise round of a candidate.
#[derive(Clone, Debug, Serialize)]
pub struct LookRecord {
    pub round: usize,
    /// Why the round was asked for ([`Rating::miss`]).
    pub why: String,
    /// The blind guesses and the rating of the design before the round.
    pub guesses_before: Vec<String>,
    pub target_rank_before: Option<usize>,
    pub rating_before: Option<u8>,
    /// The revision's standing ("unstable", "stable", "robust"); `None` when no
    /// usable revision came.
    pub standing_after: Option<String>,
    pub guesses_after: Vec<String>,
    pub target_rank_after: Option<usize>,
    pub rating_after: Option<u8>,
    /// The comparison of the two in both orders.
    pub votes_before: u32,
    pub votes_after: u32,
    pub decided_by: Option<String>,
    /// Whether the revision replaced the design.
    pub revision_kept: bool,
    /// What happened, in words.
    pub outcome: String,
    /// Requests of this round (revision, its repairs and feedback, rating,
    /// comparison).
    pub calls: u32,
    /// Pictures in the candidate folder: before and after, iso and front.
    pub images: Vec<String>,
}

/// The final check of a candidate's design.
#[derive(Clone, Debug, Serialize)]
pub struct StabilitySummary {
    pub stable: bool,
    pub first_unstable: Option<usize>,
    pub worst_block: Option<String>,
    pub max_disp_mm: f64,
    pub max_rot_rad: f64,
    /// Largest motion relative to the limits (at most 1 when stable).
    pub badness: f64,
    pub moved_blocks: usize,
    pub blocks: usize,
}

/// Everything about one candidate.
#[derive(Clone, Debug, Serialize)]
pub struct CandidateReport {
    pub index: usize,
    /// "ok" or "failed".
    pub status: String,
    pub failure: Option<String>,
    /// It failed because the model could not be reached (after retries).
    pub model_unreachable: bool,
    pub stages: Vec<StageRecord>,
    pub repairs: u32,
    pub feedback: Vec<FeedbackRecord>,
    /// Look-and-revise rounds made (at most the run's `look_rounds`).
    pub look_rounds: usize,
    pub look: Vec<LookRecord>,
    pub stability: Option<StabilitySummary>,
    /// The robustness verdict of the final design (also in its design.json).
    pub robustness: Option<RobustnessSummary>,
    /// Why there is no verdict.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robustness_error: Option<String>,
    pub rating: Option<Rating>,
    /// Calls, cache hits and tokens of this candidate (design and rating).
    pub stats: CallStats,
    pub seconds: f64,
    /// Files in `candidates/K/`.
    pub files: Vec<String>,
    /// What the designer recorded about this candidate ([`crate::Draft::report`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub designer_report: Option<serde_json::Value>,
}

/// Where answers were cached.
#[derive(Clone, Debug, Serialize)]
pub struct CacheInfo {
    pub enabled: bool,
    pub dir: Option<String>,
}

/// Totals of a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Totals {
    /// Chat calls made by the pipeline (cache hits included).
    pub calls: u32,
    pub cache_hits: u32,
    /// HTTP requests actually sent (every retry counts), when the client is HTTP.
    pub http_requests: Option<u64>,
    pub http_retries: Option<u64>,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    /// Tokens of answers that came over the network (not from the cache).
    pub spent_prompt_tokens: u64,
    pub spent_completion_tokens: u64,
    pub failed_candidates: usize,
    pub stable_candidates: usize,
    /// Stable and robust.
    pub robust_candidates: usize,
    /// Look-and-revise rounds of every candidate, and those whose revision was kept.
    pub look_rounds: usize,
    pub look_revisions_kept: usize,
    pub wall_seconds: f64,
}

/// The best design.
#[derive(Clone, Debug, Serialize)]
pub struct BestSummary {
    pub candidate: usize,
    pub stable: bool,
    pub robustness: Option<RobustnessSummary>,
    pub rating: Option<u8>,
    pub blocks: usize,
    pub design: String,
}

/// `report.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    /// "running" while candidates finish, then "done", or "failed" (no design at all).
    pub status: String,
    pub target: String,
    pub designer: String,
    pub model: String,
    /// The VLM base URL, without credentials.
    pub endpoint: String,
    pub seed: u64,
    pub candidates_requested: usize,
    pub temperatures: Temperatures,
    pub max_repairs: usize,
    pub max_feedback_rounds: usize,
    pub max_look_rounds: usize,
    pub image_size: u32,
    /// The picture the design is to look like (`design --image`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<crate::config::Reference>,
    pub cache: CacheInfo,
    pub candidates: Vec<CandidateReport>,
    pub selection: Option<Selection>,
    pub best: Option<BestSummary>,
    /// Why candidates failed, one line each.
    pub failures: Vec<String>,
    pub totals: Totals,
}

/// The robustness verdict in words: "robust (least margin 0.25)", or "NOT robust
/// from block 1 "arm" (least margin 0.17 at "arm")".
pub fn robustness_text(r: &RobustnessSummary) -> String {
    let margin = match (r.least_static_margin, &r.least_margin_block_name) {
        (Some(m), Some(b)) => format!("least margin {m:.2} at \"{b}\""),
        (Some(m), None) => format!("least margin {m:.2}"),
        (None, _) => "no static margin".to_owned(),
    };
    if r.robust {
        format!("robust ({margin})")
    } else {
        let from = match (r.first_fragile_prefix, &r.first_fragile_block_name) {
            (Some(n), Some(b)) => format!(" from block {} \"{b}\"", n - 1),
            _ => String::new(),
        };
        format!("NOT robust{from} ({margin})")
    }
}

fn rating_text(r: &Option<Rating>) -> String {
    match r {
        Some(Rating { score: Some(s), .. }) => s.to_string(),
        Some(Rating { error: Some(_), .. }) => "failed".into(),
        _ => "-".into(),
    }
}

impl RunReport {
    /// `report.md`.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Phase I design: \"{}\"\n", self.target);
        let _ = writeln!(
            s,
            "Status **{}**. Designer `{}`, model `{}` at `{}`, seed {}, {} candidates requested.\n",
            self.status,
            self.designer,
            self.model,
            self.endpoint,
            self.seed,
            self.candidates_requested
        );
        if let Some(r) = &self.reference {
            let _ = writeln!(
                s,
                "Reference picture `{}` (sha256 `{}`), copied as `{}`: understood as a {} x {} px \
silhouette ({}); `{}` shows it.\n",
                r.file,
                r.sha256,
                r.copy,
                r.mask_px[0],
                r.mask_px[1],
                r.understood,
                crate::config::UNDERSTOOD_PNG
            );
        }
        if let Some(b) = &self.best {
            let _ = writeln!(
                s,
                "**Best: candidate {}** ({} blocks, {}, {}, rating {}): `{}`, `best/iso.png`.\n",
                b.candidate,
                b.blocks,
                if b.stable { "stable" } else { "NOT stable" },
                b.robustness
                    .as_ref()
                    .map_or("robustness not judged".into(), robustness_text),
                b.rating.map_or("-".into(), |r| r.to_string()),
                b.design
            );
        }
        let _ = writeln!(s, "## Candidates\n");
        let _ = writeln!(
            s,
            "| # | status | blocks | repairs | feedback rounds | look rounds | stable | robust | least margin | badness | rating | guessed | calls | cache hits | tokens |"
        );
        let _ = writeln!(
            s,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for c in &self.candidates {
            let st = c.stability.as_ref();
            let rb = c.robustness.as_ref();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                c.index,
                if c.status == "ok" {
                    "ok".to_owned()
                } else {
                    "failed".to_owned()
                },
                st.map_or("-".into(), |x| x.blocks.to_string()),
                c.repairs,
                c.feedback.len(),
                c.look_rounds,
                st.map_or("-", |x| if x.stable { "yes" } else { "no" }),
                rb.map_or("-", |x| if x.robust { "yes" } else { "no" }),
                rb.and_then(|x| x.least_static_margin)
                    .map_or("-".into(), |m| format!("{m:.2}")),
                st.map_or("-".into(), |x| format!("{:.2}", x.badness)),
                rating_text(&c.rating),
                c.rating
                    .as_ref()
                    .map_or("-", |r| if r.target_in_guesses { "yes" } else { "no" }),
                c.stats.calls,
                c.stats.cache_hits,
                c.stats.tokens.total(),
            );
        }
        let notes: Vec<(usize, &str)> = self
            .candidates
            .iter()
            .filter_map(|c| {
                let r = c.designer_report.as_ref()?;
                Some((c.index, r.get("summary")?.as_str()?))
            })
            .collect();
        if !notes.is_empty() {
            let _ = writeln!(s, "\n## Designer\n");
            for (k, note) in notes {
                let _ = writeln!(s, "- candidate {k}: {note}");
            }
        }
        let rounds: Vec<(usize, &FeedbackRecord)> = self
            .candidates
            .iter()
            .flat_map(|c| c.feedback.iter().map(move |f| (c.index, f)))
            .collect();
        if !rounds.is_empty() {
            let _ = writeln!(s, "\n## Feedback\n");
            for (k, f) in rounds {
                let after = match (f.outcome.as_str(), f.stable_after) {
                    ("corrected", Some(st)) => format!(
                        "; the revision is {}",
                        crate::views::Standing::of(st, f.robust_after == Some(true)).name()
                    ),
                    _ => String::new(),
                };
                let look = f
                    .look_round
                    .map_or(String::new(), |r| format!(" of look-and-revise round {r}"));
                let _ = writeln!(
                    s,
                    "- candidate {k}, round {}{look} ({}): {}{after}",
                    f.round, f.reason, f.outcome
                );
            }
        }
        let looks: Vec<(usize, &LookRecord)> = self
            .candidates
            .iter()
            .flat_map(|c| c.look.iter().map(move |l| (c.index, l)))
            .collect();
        if !looks.is_empty() {
            let _ = writeln!(s, "\n## Look and revise\n");
            let guesses = |g: &[String]| g.iter().take(3).cloned().collect::<Vec<_>>().join(", ");
            for (k, l) in looks {
                let _ = writeln!(
                    s,
                    "- candidate {k}, round {} ({}): guesses before: {}; after: {}; {}",
                    l.round,
                    l.why,
                    guesses(&l.guesses_before),
                    if l.guesses_after.is_empty() {
                        "-".to_owned()
                    } else {
                        guesses(&l.guesses_after)
                    },
                    l.outcome
                );
            }
        }
        if !self.failures.is_empty() {
            let _ = writeln!(s, "\n## Failures\n");
            for f in &self.failures {
                let _ = writeln!(s, "- {f}");
            }
        }
        if let Some(sel) = &self.selection {
            let _ = writeln!(s, "\n## Selection\n");
            let _ = writeln!(
                s,
                "{} candidates with a design; {}; top rating {}; finalists {:?}.\n",
                sel.considered.len(),
                if sel.robust_only {
                    "only robust ones kept"
                } else if sel.stable_only {
                    "none robust, only stable ones kept"
                } else {
                    "none stable, all kept"
                },
                sel.top_rating.map_or("none".into(), |r| r.to_string()),
                sel.finalists
            );
            for r in &sel.rounds {
                let _ = writeln!(
                    s,
                    "- Round {}: {:?}{}",
                    r.number,
                    r.entrants,
                    r.bye.map_or(String::new(), |b| format!(", bye for {b}"))
                );
                for m in &r.matches {
                    let _ = writeln!(
                        s,
                        "  - {} vs {}: votes {}-{} -> {} ({})",
                        m.a, m.b, m.votes_a, m.votes_b, m.winner, m.decided_by
                    );
                }
            }
        }
        let t = &self.totals;
        let _ = writeln!(s, "\n## Totals\n");
        let _ = writeln!(
            s,
            "{} calls ({} from the cache), {} HTTP requests ({} retries), {} + {} tokens ({} + {} spent), {:.1} s.",
            t.calls,
            t.cache_hits,
            t.http_requests.map_or("-".into(), |n| n.to_string()),
            t.http_retries.map_or("-".into(), |n| n.to_string()),
            t.prompt_tokens,
            t.completion_tokens,
            t.spent_prompt_tokens,
            t.spent_completion_tokens,
            t.wall_seconds
        );
        let _ = writeln!(
            s,
            "\nCache: {}.",
            match (&self.cache.enabled, &self.cache.dir) {
                (true, Some(d)) => format!("`{d}`"),
                _ => "off".into(),
            }
        );
        s
    }
}
