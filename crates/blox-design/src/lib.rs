//! blox-design: Phase I of Blox-Net — from a word and a block set to the best of
//! several candidate designs.
//!
//! A run ([`run_design`]) makes `candidates` designs at once. Each comes from a
//! [`Designer`]; the paper's is [`VlmDesigner`]: describe -> plan -> order ->
//! positions (the official JSON list), every unusable answer sent back with its exact
//! problems (at most 2 repairs a stage), then up to 2 rounds of simulation feedback
//! (moved block, displacement x/y/z, rotation, highlighted side views, the state after
//! simulation), re-checking after every correction; a design that stands but is not
//! robust gets such a round too (the weakest block, its margin, which way it tips).
//! A [`Judge`] ([`VlmJudge`]) rates each design 1-5 from its render
//! (describe-and-guess first, then the rubric), and the selection keeps robust
//! designs (else stable ones), then the top rating, then runs a knockout
//! judged in both orders ([`select`](select::select)). Beyond the paper, a candidate
//! whose renders a viewer does not recognise (the target not the first blind guess,
//! or a rating below 4) gets up to `look_rounds` look-and-revise rounds: the
//! pictures, the guesses and the reason go back to the designer, the revision is
//! checked like any design, and the judge keeps whichever of the two it prefers in
//! both orders. Everything is written to a run folder ([`RunFolder`]) as it finishes.
//!
//! Nothing here hard-codes an answer: without a model there is no design.

pub mod ask;
pub mod config;
pub mod designer;
pub mod judge;
pub mod parse;
pub mod progress;
pub mod prompts;
pub mod report;
pub mod run;
pub mod select;
pub mod views;

pub use config::{DesignConfig, MAX_CANDIDATES, MAX_LOOK_ROUNDS, Reference, Temperatures};
pub use designer::{CandidateJob, Designer, Draft, LookRequest, VlmDesigner};
pub use judge::{Judge, Rating, VlmJudge};
pub use progress::{Progress, Silent};
pub use report::{CacheInfo, CandidateReport, LookRecord, RunReport};
pub use run::{RunError, RunFolder, RunSetup, run_design, summary_json};
