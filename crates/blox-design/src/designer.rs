//! Designers: whatever turns (target, block set) into candidate designs.
//!
//! [`Designer`] is the seam for other designers (the offline one is in the
//! `blox-offline` crate); [`VlmDesigner`] is the paper's: four prompted stages in one
//! conversation (describe, plan, order, positions), repairs of unusable answers with
//! the exact problems (at most `max_repairs` per stage), then simulation feedback
//! in fresh conversations (at most `max_feedback_rounds`), re-checking the design
//! after every correction, the last one included. A round fires for a design that
//! falls and for one that stands but is not robust (blox-equilibrium's verdict: a
//! thin static margin, or falling when its blocks land 1 mm off); a revision that
//! falls never replaces a design that stands.
//!
//! Look and revise ([`Designer::revise`], beyond the paper): the run shows a
//! candidate's renders to the judge without the target; when the target is not the
//! first guess (or the rating is below 4) the designer is asked, back in its design
//! conversation, for a revision that reads more clearly. The revision is checked
//! like any design, feedback rounds included; the run keeps whichever of the two the
//! judge prefers.

use crate::ask::{Asker, CallStats};
use crate::config::DesignConfig;
use crate::parse::parse_design;
use crate::progress::Progress;
use crate::prompts::{
    self, FeedbackContext, FeedbackFacts, FragileFacts, JitterFall, LookFacts, ReferenceAt,
    WeakBlock,
};
use crate::report::{FeedbackRecord, StageRecord};
use crate::views::{
    Checked, Standing, check_and_render, judge_robustness, render_poses, render_view,
};
use blox_core::{Design, InputError};
use blox_equilibrium::feedback::FEEDBACK_LINES;
use blox_equilibrium::{
    EquilibriumOptions, FEEDBACK_MARGIN, LimitMode, MarginScope, Robustness, check_equilibrium,
    margin_feedback_with,
};
use blox_render::{RenderError, Style, View};
use blox_sim::BlockPose;
use blox_vlm::{Message, Transcript, Vlm, VlmError};
use futures::future::BoxFuture;
use std::sync::Arc;

/// What a designer is asked for: candidate `index` of the run `config`.
#[derive(Clone)]
pub struct CandidateJob {
    pub index: usize,
    pub config: Arc<DesignConfig>,
    pub progress: Arc<dyn Progress>,
}

/// What a designer gives back for one candidate.
#[derive(Default)]
pub struct Draft {
    /// The final design (types assigned), or `None` when the candidate failed.
    pub design: Option<Design>,
    /// Why there is no design.
    pub failure: Option<String>,
    /// The failure is a model call that failed after its retries (the model could
    /// not be reached, or refused the request): the run could not run, rather than
    /// the model answering badly.
    pub model_unreachable: bool,
    /// The check of `design` if the designer made one (else the run makes it).
    pub checked: Option<Checked>,
    pub stages: Vec<StageRecord>,
    pub feedback: Vec<FeedbackRecord>,
    pub transcript: Transcript,
    /// Extra files for the candidate's folder (name, PNG bytes): feedback images.
    pub images: Vec<(String, Vec<u8>)>,
    pub stats: CallStats,
    /// The designer's own record of this candidate (e.g. the offline designer's
    /// silhouette, IoU and time), written into result.json and report.json.
    pub report: Option<serde_json::Value>,
    /// The design conversation so far (describe to positions, and any revision),
    /// which a look-and-revise round continues. Empty for designers without one.
    pub conversation: Vec<Message>,
}

/// A look-and-revise request for one candidate: how a viewer read its current
/// design, with the pictures they saw.
pub struct LookRequest {
    /// 1, 2, ... (at most the run's `look_rounds`).
    pub round: usize,
    /// The candidate's design conversation ([`Draft::conversation`]).
    pub conversation: Vec<Message>,
    pub facts: LookFacts,
    /// The pictures the viewer saw: iso, then front (PNG).
    pub views: Vec<Vec<u8>>,
}
/// Makes candidate designs. Implementations must not panic on bad model output:
/// a candidate that cannot be made is a [`Draft`] with a `failure`.
pub trait Designer: Send + Sync {
    /// Short name for reports ("vlm").
    fn kind(&self) -> &'static str;
    fn draft<'a>(&'a self, job: &'a CandidateJob) -> BoxFuture<'a, Draft>;
    /// A revision of the candidate for recognisability (look and revise), checked
    /// for stability as a draft is (its `design` is `None`, with a `failure`, when
    /// no usable revision came). `None`: this designer does not revise.
    fn revise<'a>(
        &'a self,
        _job: &'a CandidateJob,
        _request: LookRequest,
    ) -> BoxFuture<'a, Option<Draft>> {
        Box::pin(async { None })
    }
}

/// The paper's designer: a VLM prompted in stages, with repairs and feedback.
pub struct VlmDesigner {
    vlm: Arc<dyn Vlm>,
}

impl VlmDesigner {
    pub fn new(vlm: Arc<dyn Vlm>) -> VlmDesigner {
        VlmDesigner { vlm }
    }
}

impl VlmDesigner {
    fn run<'a>(&self, job: &'a CandidateJob, look_round: Option<usize>) -> CandidateRun<'a> {
        let cfg = &job.config;
        CandidateRun {
            job,
            asker: Asker::new(
                self.vlm.clone(),
                &cfg.model,
                cfg.max_tokens,
                Some(cfg.candidate_seed(job.index)),
            ),
            draft: Draft::default(),
            look_round,
        }
    }
}

impl Designer for VlmDesigner {
    fn kind(&self) -> &'static str {
        "vlm"
    }
    fn draft<'a>(&'a self, job: &'a CandidateJob) -> BoxFuture<'a, Draft> {
        Box::pin(async move {
            let mut run = self.run(job, None);
            let result = run.go().await;
            run.finish(result)
        })
    }
    fn revise<'a>(
        &'a self,
        job: &'a CandidateJob,
        request: LookRequest,
    ) -> BoxFuture<'a, Option<Draft>> {
        Box::pin(async move {
            let mut run = self.run(job, Some(request.round));
            let result = run.revise(request).await;
            Some(run.finish(result))
        })
    }
}

struct CandidateRun<'a> {
    job: &'a CandidateJob,
    asker: Asker,
    draft: Draft,
    /// The look-and-revise round this run revises for, `None` for the draft.
    look_round: Option<usize>,
}

/// How a JSON stage ended.
enum JsonOutcome {
    Design(Design),
    /// Still unusable after the repairs: the last problems.
    Unusable(String),
}

impl CandidateRun<'_> {
    fn cfg(&self) -> &DesignConfig {
        &self.job.config
    }
    /// Prefix of the labels of this run's requests: "" for the draft, "look-R " for
    /// the revision of look-and-revise round R.
    fn tag(&self) -> String {
        self.look_round
            .map_or(String::new(), |r| format!("look-{r} "))
    }

    /// The draft with the transcript, the call counts and the outcome.
    fn finish(self, result: Result<(Design, Checked, Vec<Message>), String>) -> Draft {
        let mut draft = self.draft;
        draft.transcript = self.asker.transcript;
        draft.stats = self.asker.stats;
        match result {
            Ok((design, checked, conversation)) => {
                draft.design = Some(design);
                draft.checked = Some(checked);
                draft.conversation = conversation;
            }
            Err(reason) => draft.failure = Some(reason),
        }
        draft
    }
    fn status(&self, s: &str) {
        self.job.progress.candidate(self.job.index, s);
    }

    /// A free-text stage: asked once; an empty answer is asked again (a repair).
    async fn text_stage(
        &mut self,
        stage: &str,
        conv: &mut Vec<Message>,
        prompt: Message,
    ) -> Result<String, String> {
        self.status(stage);
        let t = self.cfg().temperatures.generate;
        let mut rec = StageRecord::new(stage, t);
        conv.push(prompt);
        let mut answer = String::new();
        for attempt in 0..=self.cfg().max_repairs {
            let label = if attempt == 0 {
                stage.to_owned()
            } else {
                format!("{stage} (repair {attempt})")
            };
            rec.calls += 1;
            match self.asker.ask(&label, "design", conv, t).await {
                Ok(a) if !a.text.trim().is_empty() => {
                    answer = a.text;
                    break;
                }
                Ok(a) => {
                    rec.problems.push(vec!["the answer was empty".into()]);
                    if attempt < self.cfg().max_repairs {
                        rec.repairs += 1;
                        // A different request (an identical one would be answered
                        // from the cache with the same empty text).
                        conv.push(Message::assistant(a.text));
                        conv.push(Message::user(prompts::empty_answer()));
                    }
                }
                Err(e) => {
                    rec.error = Some(e.to_string());
                    self.draft.stages.push(rec);
                    self.draft.model_unreachable = true;
                    return Err(format!("{stage}: {}", call_failure(&e)));
                }
            }
        }
        if answer.is_empty() {
            rec.error = Some("every answer was empty".into());
            self.draft.stages.push(rec);
            return Err(format!("{stage}: every answer was empty"));
        }
        rec.ok = true;
        self.draft.stages.push(rec);
        conv.push(Message::assistant(answer.clone()));
        Ok(answer)
    }

    /// A design-producing stage: the last message of `conv` is the question. Unusable
    /// answers are sent back with their exact problems, at most `max_repairs` times.
    async fn json_stage(
        &mut self,
        stage: &str,
        conversation: &str,
        conv: &mut Vec<Message>,
        temperature: f64,
    ) -> Result<(JsonOutcome, StageRecord), String> {
        let mut rec = StageRecord::new(stage, temperature);
        let mut t = temperature;
        for attempt in 0..=self.cfg().max_repairs {
            let label = if attempt == 0 {
                stage.to_owned()
            } else {
                format!("{stage} (repair {attempt})")
            };
            if attempt > 0 {
                self.status(&label);
            }
            rec.calls += 1;
            let answer = match self.asker.ask(&label, conversation, conv, t).await {
                Ok(a) => a.text,
                Err(e) => {
                    rec.error = Some(e.to_string());
                    self.draft.stages.push(rec);
                    self.draft.model_unreachable = true;
                    return Err(format!("{stage}: {}", call_failure(&e)));
                }
            };
            match parse_design(&answer, &self.cfg().blockset) {
                Ok((design, _)) => {
                    rec.ok = true;
                    conv.push(Message::assistant(answer));
                    return Ok((JsonOutcome::Design(design), rec));
                }
                Err(problems) => {
                    let fb = InputError::new("answer", problems).to_feedback();
                    rec.problems.push(fb.lines().map(str::to_owned).collect());
                    conv.push(Message::assistant(answer));
                    if attempt < self.cfg().max_repairs {
                        rec.repairs += 1;
                        conv.push(Message::user(prompts::repair(&fb)));
                        t = self.cfg().temperatures.repair;
                    } else {
                        let msg = format!(
                            "{stage}: no usable design after {} repairs; last problems: {}",
                            self.cfg().max_repairs,
                            fb.replace('\n', " ")
                        );
                        rec.error = Some(msg.clone());
                        return Ok((JsonOutcome::Unusable(msg), rec));
                    }
                }
            }
        }
        unreachable!("the loop returns")
    }

    /// Drops, checks and renders `design`; a design that stands is also judged for
    /// robustness (the feedback loop needs the verdict; one that falls is not robust
    /// anyway, and is judged only if it is the final design).
    async fn check(&self, design: Design) -> Checked {
        let params = self.cfg().physics.clone();
        let size = self.cfg().image_size;
        let ropts = self.cfg().robust_options();
        crate::views::cpu(move || {
            let mut c = check_and_render(&design, &params, size);
            if c.stable() {
                judge_robustness(&mut c, &params, &ropts);
            }
            c
        })
        .await
    }

    /// The four stages, then the stability loop.
    async fn go(&mut self) -> Result<(Design, Checked, Vec<Message>), String> {
        let cfg = self.job.config.clone();
        let mut conv = vec![Message::system(prompts::system_design())];
        let of = Some((self.job.index, cfg.candidates));
        // With a reference picture it comes with the first prompt; the later stages
        // are in the same conversation, so each of their requests carries it too.
        let reference = cfg.reference.as_ref();
        let later = |p: String| match reference {
            Some(_) => Message::user(prompts::with_reference(p, ReferenceAt::Above)),
            None => Message::user(p),
        };
        let describe = prompts::describe(&cfg.target, of);
        let first = match reference {
            Some(r) => Message::user_with_images(
                prompts::with_reference(describe, ReferenceAt::Attached),
                &[&r.png],
            ),
            None => Message::user(describe),
        };
        self.text_stage("describe", &mut conv, first).await?;
        let set_json = prompts::json_lines(&cfg.blockset.to_value());
        self.text_stage("plan", &mut conv, later(prompts::plan(&set_json)))
            .await?;
        self.text_stage("order", &mut conv, later(prompts::order()))
            .await?;
        self.status("positions");
        conv.push(later(prompts::positions()));
        let (outcome, rec) = self
            .json_stage("positions", "design", &mut conv, cfg.temperatures.generate)
            .await?;
        self.draft.stages.push(rec);
        let design = match outcome {
            JsonOutcome::Design(d) => d,
            JsonOutcome::Unusable(msg) => return Err(msg),
        };
        let (design, checked) = self.settle(design, &set_json).await;
        Ok((design, checked, conv))
    }

    /// A look-and-revise round: the request goes into the design conversation with
    /// the two views; the revision is checked like a first design (repairs, then the
    /// stability loop).
    async fn revise(
        &mut self,
        request: LookRequest,
    ) -> Result<(Design, Checked, Vec<Message>), String> {
        let cfg = self.job.config.clone();
        let stage = format!("look-{}", request.round);
        self.status(&stage);
        let mut conv = request.conversation;
        let refs: Vec<&[u8]> = request.views.iter().map(Vec::as_slice).collect();
        conv.push(Message::user_with_images(
            prompts::look_revise(&request.facts),
            &refs,
        ));
        let (outcome, rec) = self
            .json_stage(&stage, "design", &mut conv, cfg.temperatures.generate)
            .await?;
        self.draft.stages.push(rec);
        let design = match outcome {
            JsonOutcome::Design(d) => d,
            JsonOutcome::Unusable(msg) => return Err(msg),
        };
        let set_json = prompts::json_lines(&cfg.blockset.to_value());
        let (design, checked) = self.settle(design, &set_json).await;
        Ok((design, checked, conv))
    }

    /// Checks `design` and runs the feedback rounds while it is not robust (at most
    /// `max_feedback_rounds`); the result carries its robustness verdict.
    async fn settle(&mut self, mut design: Design, set_json: &str) -> (Design, Checked) {
        let cfg = self.job.config.clone();
        design.name = Some(cfg.target.clone());
        self.status(&format!("{}simulating", self.tag()));
        let mut checked = self.check(design.clone()).await;
        let mut round = 0;
        // A round for a design that falls, and for one that stands but is not robust.
        while checked.standing() != Standing::Robust && round < cfg.max_feedback_rounds {
            round += 1;
            let Some(mut d) = self.correct(round, &checked, set_json).await else {
                break;
            };
            d.name = Some(cfg.target.clone());
            self.status(&format!(
                "{}simulating (after feedback {round})",
                self.tag()
            ));
            // Every correction is checked again, the last one included.
            let revised = self.check(d.clone()).await;
            let Some(rec) = self.draft.feedback.last_mut() else {
                break;
            };
            rec.stable_after = Some(revised.stable());
            rec.robust_after = Some(revised.robust());
            if revised.standing() < checked.standing() {
                // A fragile design that stands beats a revision that falls. Asking the
                // same question again would get the same answer: the loop ends.
                rec.outcome = format!(
                    "previous design kept: the revision is {} where the design was {}",
                    revised.standing().name(),
                    checked.standing().name()
                );
                break;
            }
            design = d;
            checked = revised;
        }
        if checked.robustness.is_none() {
            // The final design's verdict, for the reports and the selection.
            let params = cfg.physics.clone();
            let ropts = cfg.robust_options();
            checked = crate::views::cpu(move || {
                judge_robustness(&mut checked, &params, &ropts);
                checked
            })
            .await;
        }
        (design, checked)
    }

    /// One feedback round for a design that is not robust (unstable, or stable but
    /// fragile): `Some(design)` revised; `None` when there is nothing to say, the
    /// answer was unusable or the model could not be reached (the current design
    /// stays, the candidate goes on with it, and the record says why).
    async fn correct(&mut self, round: usize, checked: &Checked, set_json: &str) -> Option<Design> {
        let cfg = self.job.config.clone();
        let label = format!("{}feedback-{round}", self.tag());
        let context = FeedbackContext {
            target: cfg.target.clone(),
            blockset_json: set_json.to_owned(),
            design_json: prompts::json_lines(&checked.design.to_value()["blocks"]),
            static_notes: Vec::new(),
        };
        let plan = if checked.stable() {
            let r = match &checked.robustness {
                Some(Ok(r)) if !r.robust => r.clone(),
                _ => return None,
            };
            fragile_round(round, checked, &r, context, &cfg).await?
        } else {
            unstable_round(round, checked, context, &cfg).await?
        };
        self.status(&label);
        let RoundPlan {
            prompt,
            highlight,
            after,
            mut record,
        } = plan;
        record.look_round = self.look_round;
        // Side views of the whole design before simulation, the block in question in
        // red; for an unstable design also the failed prefix after simulation.
        let blocks = checked.design.blocks.clone();
        let size = cfg.image_size;
        let rendered = crate::views::cpu(
            move || -> Result<Vec<(&'static str, Vec<u8>)>, RenderError> {
                let style = Style::Highlight(highlight);
                let mut images = vec![
                    ("x", render_view(&blocks, &style, View::X, size)?),
                    ("y", render_view(&blocks, &style, View::Y, size)?),
                ];
                if let Some((n, poses)) = after {
                    images.push((
                        "after",
                        render_poses(&blocks[..n], &poses, Some(highlight), size)?,
                    ));
                }
                Ok(images)
            },
        )
        .await;
        let images = match rendered {
            Ok(i) => i,
            Err(e) => {
                record.outcome =
                    format!("cannot render the feedback images ({e}); previous design kept");
                self.draft.feedback.push(record);
                return None;
            }
        };
        for (name, png) in &images {
            let file = format!(
                "{}feedback-{round}-{name}.png",
                self.tag().replace(' ', "-")
            );
            record.images.push(file.clone());
            self.draft.images.push((file, png.clone()));
        }
        let mut refs: Vec<&[u8]> = images.iter().map(|(_, png)| png.as_slice()).collect();
        // A fresh conversation: the reference picture is attached again, last.
        let prompt = match &cfg.reference {
            Some(r) => {
                refs.push(&r.png);
                prompts::with_reference(prompt, ReferenceAt::Last)
            }
            None => prompt,
        };
        let mut conv = vec![
            Message::system(prompts::system_design()),
            Message::user_with_images(prompt, &refs),
        ];
        let conversation = label.clone();
        let r = self
            .json_stage(&label, &conversation, &mut conv, cfg.temperatures.feedback)
            .await;
        let (outcome, stage) = match r {
            Ok(x) => x,
            Err(e) => {
                record.outcome = format!("{e}; previous design kept");
                self.draft.feedback.push(record);
                // The candidate goes on with its design: not a failure of the run.
                self.draft.model_unreachable = false;
                return None;
            }
        };
        record.repairs = stage.repairs;
        self.draft.stages.push(stage);
        let out = match outcome {
            JsonOutcome::Design(d) => {
                record.outcome = "corrected".into();
                Some(d)
            }
            JsonOutcome::Unusable(msg) => {
                record.outcome = format!("unusable, previous design kept: {msg}");
                None
            }
        };
        self.draft.feedback.push(record);
        out
    }
}

/// What one feedback round shows the model.
struct RoundPlan {
    prompt: String,
    /// The block drawn in red.
    highlight: usize,
    /// Unstable rounds: the failed prefix's size and where its blocks ended.
    after: Option<(usize, Vec<BlockPose>)>,
    record: FeedbackRecord,
}

/// The round for a design that falls: which block's addition broke it, the block
/// that moved most, the others that moved, and the static analysis's notes.
async fn unstable_round(
    round: usize,
    checked: &Checked,
    mut context: FeedbackContext,
    cfg: &DesignConfig,
) -> Option<RoundPlan> {
    let first = checked.report.first_unstable?;
    let prefix = checked.report.prefixes.get(first)?;
    let worst = prefix.worst().clone();
    let params = &cfg.physics;
    let others: Vec<(String, f64, f64)> = prefix
        .motions
        .iter()
        .filter(|m| m.index != worst.index)
        .filter(|m| {
            m.distance_mm > params.max_displacement_mm || m.rotation_rad > params.max_rotation_rad
        })
        .map(|m| (m.name.clone(), m.distance_mm, m.rotation_rad.to_degrees()))
        .collect();
    // Which blocks cannot be balanced and which are close to tipping, from the
    // static analysis (fast: no margins for every prefix, only the finished design).
    let blocks = checked.design.blocks.clone();
    let p = params.clone();
    context.static_notes = crate::views::cpu(move || static_notes(&blocks, &p, true)).await;
    let added_name = checked.design.blocks.get(first)?.name.clone();
    let facts = FeedbackFacts {
        context,
        added_index: first,
        added_name: added_name.clone(),
        moved_index: worst.index,
        moved_name: worst.name.clone(),
        displacement_mm: worst.displacement_mm,
        rotation_deg: worst.rotation_rad.to_degrees(),
        final_tilt_deg: worst.final_tilt_deg,
        final_yaw_deg: worst.final_yaw_deg,
        others,
        max_displacement_mm: params.max_displacement_mm,
        max_rotation_deg: params.max_rotation_rad.to_degrees(),
    };
    let mut record = FeedbackRecord::new(round, "unstable", &added_name);
    record.moved_block = Some(worst.name.clone());
    record.moved_index = Some(worst.index);
    record.displacement_mm = Some(worst.displacement_mm);
    record.rotation_deg = Some(facts.rotation_deg);
    record.static_notes = facts.context.static_notes.clone();
    Some(RoundPlan {
        prompt: prompts::feedback(&facts),
        highlight: worst.index,
        after: Some((first + 1, checked.final_poses(first + 1))),
        record,
    })
}

/// The round for a design that stands but is not robust (`r`): the weakest block
/// when its margin is too thin (its margin and which way it tips), the first step
/// that fell with the blocks a little off, and blocks the static analysis cannot
/// balance. `None` when the verdict names nothing to fix (e.g. the solver gave no
/// margins).
async fn fragile_round(
    round: usize,
    checked: &Checked,
    r: &Robustness,
    mut context: FeedbackContext,
    cfg: &DesignConfig,
) -> Option<RoundPlan> {
    let blocks = &checked.design.blocks;
    let name = |i: usize| blocks.get(i).map(|b| b.name.clone());
    let weak = r
        .least_margin
        .filter(|m| *m < r.options.min_margin)
        .and_then(|margin| {
            let n = r.least_margin_prefix?;
            let p = r.prefixes.get(n.checked_sub(1)?)?;
            let index = r.least_margin_block?;
            Some(WeakBlock {
                index,
                name: name(index)?,
                margin,
                towards: p.weak_direction.as_ref().map(|d| d.name.clone()),
                tips: p.weak_mode != Some(LimitMode::Sliding),
                // Least before the finished design: the step, by its last block.
                while_building: if n < blocks.len() {
                    name(n - 1).map(|b| (n - 1, b))
                } else {
                    None
                },
            })
        });
    let jitter = r
        .prefixes
        .iter()
        .find(|p| p.jitter_stood < r.options.copies)
        .and_then(|p| {
            let i = p.n.checked_sub(1)?;
            Some(JitterFall {
                n: p.n,
                block_index: i,
                block_name: name(i)?,
                fell: r.options.copies - p.jitter_stood,
                copies: r.options.copies,
            })
        });
    // Only the blocks that cannot be balanced: the weakest block is named above, with
    // its margin, so the notes' weak-block lines would repeat it.
    let b = blocks.clone();
    let p = cfg.physics.clone();
    context.static_notes = crate::views::cpu(move || static_notes(&b, &p, false)).await;
    if weak.is_none() && jitter.is_none() && context.static_notes.is_empty() {
        return None;
    }
    let first = r.first_fragile.and_then(|n| n.checked_sub(1)).unwrap_or(0);
    let highlight = weak
        .as_ref()
        .map(|w| w.index)
        .or(jitter.as_ref().map(|j| j.block_index))
        .unwrap_or(first);
    let facts = FragileFacts {
        context,
        weak,
        jitter,
        highlight_name: name(highlight)?,
        min_margin: r.options.min_margin,
        jitter_mm: r.options.jitter_mm,
        jitter_deg: r.options.jitter_deg,
    };
    let mut record = FeedbackRecord::new(round, "not robust", &name(first)?);
    record.weak = facts.weak.clone();
    record.jitter = facts.jitter.clone();
    record.static_notes = facts.context.static_notes.clone();
    Some(RoundPlan {
        prompt: prompts::fragile_feedback(&facts),
        highlight,
        after: None,
        record,
    })
}

/// A failed call in a few words (the client already retried transient errors).
fn call_failure(e: &VlmError) -> String {
    format!("the model could not be reached: {e}")
}

/// The static-equilibrium sentences for a dropped design: blocks that cannot be
/// balanced, and with `weak_lines` also blocks close to tipping in the finished
/// design. Empty when the analysis has nothing to add or could not be made (it is
/// an aid, never a verdict here).
fn static_notes(
    blocks: &[blox_core::Block],
    params: &blox_sim::PhysicsParams,
    weak_lines: bool,
) -> Vec<String> {
    let (scope, threshold, lines) = if weak_lines {
        (MarginScope::Final, FEEDBACK_MARGIN, FEEDBACK_LINES)
    } else {
        (MarginScope::None, 0.0, 0)
    };
    let design = Design {
        blocks: blocks.to_vec(),
        ..Design::default()
    };
    check_equilibrium(blocks, params, &EquilibriumOptions::with_margins(scope))
        .map(|r| margin_feedback_with(&r, &design, threshold, lines))
        .unwrap_or_default()
}
