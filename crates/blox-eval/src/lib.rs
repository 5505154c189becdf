//! blox-eval: reproducing the paper's evaluation on your own model and block set.
//!
//! The paper's headline results are Table I (recognizability: a VLM judge picks the
//! true label of each design's picture among N, over 200 objects) and Tables II/III
//! (constructability: robot builds with the reset, and the ablation with and without
//! perturbation redesign). This crate runs them over a batch of designs:
//!
//! - [`objects`]: the object list (`data/objects.json`, 200 objects in 12
//!   categories with aliases), slugs and `--shard K/N`.
//! - [`batch`]: the Phase I run for every object into `DIR/objects/<slug>/`,
//!   resumable (an atomic `DONE` marker per finished object), bounded, sharded,
//!   failures recorded and never stopping the batch.
//! - [`recognizability`]: per design and N, N-1 seeded distractors, the judge's
//!   ranking of all N labels through any [`blox_vlm::Vlm`] (HTTP + cache), robust
//!   parsing ([`ranking`]) and Table I's metrics ([`metrics`]).
//! - [`constructability`]: digital-twin trials (blox-robot) of each design with the
//!   tilt-plate reset after redesign (Table II) and singulated with and without
//!   redesign (Table III).
//! - [`report`]: `report.md`, `report.json`, a contact sheet of every design with
//!   its label, and plots (Top-1 against N; completion with and without redesign),
//!   drawn with plotters through [`plot`]'s backend and blox-render's bitmap font
//!   (no system fonts).
//!
//! Libraries compute; the CLI (`bloxnet batch`, `bloxnet eval ...`) reads flags,
//! builds the clients and prints.

pub mod batch;
pub mod constructability;
pub mod metrics;
pub mod objects;
pub mod plot;
pub mod ranking;
pub mod recognizability;
pub mod report;

pub use batch::{BatchOptions, BatchProgress, BatchSummary, DesignSource, run_batch};
pub use constructability::{ConstructabilityOptions, ConstructabilityReport, run_constructability};
pub use metrics::{NMetrics, summarize};
pub use objects::{Object, ObjectList, Shard};
pub use ranking::{Ranking, parse_ranking};
pub use recognizability::{RecognizabilityOptions, RecognizabilityReport, run_recognizability};
pub use report::{ReportFiles, write_report};

use std::path::{Path, PathBuf};

/// How fast a run went: the work it did itself (not what an earlier run left on
/// disk) over its wall time, with the threads it had, so runs on different
/// machines or with `--jobs` can be compared.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Throughput {
    /// Items done by this run ("objects", "trials").
    pub done: usize,
    pub unit: String,
    pub per_minute: f64,
    /// Wall seconds per item, and per item and thread (the cost on one core).
    pub seconds_each: f64,
    pub thread_seconds_each: f64,
    pub threads: usize,
}

impl Throughput {
    pub fn new(done: usize, unit: &str, wall_seconds: f64, threads: usize) -> Throughput {
        let each = if done > 0 {
            wall_seconds / done as f64
        } else {
            0.0
        };
        Throughput {
            done,
            unit: unit.into(),
            per_minute: if wall_seconds > 0.0 {
                60.0 * done as f64 / wall_seconds
            } else {
                0.0
            },
            seconds_each: each,
            thread_seconds_each: each * threads as f64,
            threads,
        }
    }

    /// "480 trials, 226/min, 0.27 s each on 2 threads (0.53 s per thread)".
    pub fn line(&self) -> String {
        format!(
            "{} {}, {:.0}/min, {:.2} s each on {} thread{} ({:.2} s per thread)",
            self.done,
            self.unit,
            self.per_minute,
            self.seconds_each,
            self.threads,
            if self.threads == 1 { "" } else { "s" },
            self.thread_seconds_each
        )
    }
}

/// Why an evaluation step could not run (as opposed to one design failing in it).
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Something the user gave is wrong (exit code 2 in the CLI).
    #[error("{0}")]
    Input(String),
    /// A file that is refused before it is parsed (not a regular file, too large,
    /// not UTF-8); the message names it.
    #[error("{0}")]
    Refused(#[from] blox_core::InputError),
    /// A picture could not be drawn or written (the drawing code reports it as text).
    #[error("{0}")]
    Io(String),
    /// A file or folder could not be read, written or created.
    #[error("cannot {action} {}: {source}", path.display())]
    File {
        /// `read`, `write` or `create`.
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A JSON file of ours that does not hold what it should.
    #[error("{} is not readable: {source}", path.display())]
    Unreadable {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// An object list (its file, or the built-in one) that is not JSON.
    #[error("{list}: not JSON: {source}")]
    ListNotJson {
        list: String,
        #[source]
        source: serde_json::Error,
    },
    /// Entry `entry` (from 0) of an object list has colours the designer cannot use.
    #[error("{list}: entry {entry} ({name:?}): {source}")]
    ObjectColors {
        list: String,
        entry: usize,
        name: String,
        #[source]
        source: blox_core::objects::ObjectsError,
    },
    /// The object list (named by `list`: its file, or the built-in one) is refused.
    #[error("{list}: {source}")]
    ObjectList {
        list: String,
        #[source]
        source: ObjectListError,
    },
    /// `--shard` that is not `K/N` with `0 <= K < N`.
    #[error(
        "--shard {0:?} is not K/N with 0 <= K < N (shards are numbered from 0, e.g. 0/4 .. 3/4)"
    )]
    BadShard(String),
    /// An entry of `--n` that is not a whole number.
    #[error("--n: {0:?} is not a whole number (e.g. --n 5,10,15,20)")]
    NotALabelCount(String),
    /// An entry of `--n` below 2.
    #[error("--n: {0} labels leave nothing to choose from (at least 2)")]
    TooFewLabels(usize),
    /// `--n` with no number in it.
    #[error("--n needs at least one number of labels, e.g. --n 5,10,15,20")]
    NoLabelCounts,
}

impl EvalError {
    /// A failed file operation on `path`, the I/O error kept as the source.
    pub(crate) fn file(action: &'static str, path: &Path, source: std::io::Error) -> EvalError {
        EvalError::File {
            action,
            path: path.to_owned(),
            source,
        }
    }
}

/// Why a list of objects cannot be used: entries are named by their index (from 0).
#[derive(Debug, thiserror::Error)]
pub enum ObjectListError {
    #[error("the object list is empty")]
    Empty,
    /// Two entries with the same name (after normalising case and punctuation).
    #[error(
        "entries {first} and {second} name the same object ({first_name:?} and {second_name:?})"
    )]
    SameName {
        first: usize,
        second: usize,
        first_name: String,
        second_name: String,
    },
    /// Two names that make the same folder name.
    #[error(
        "entries {first} and {second} ({first_name:?}, {second_name:?}) would share the folder {folder:?}"
    )]
    SameFolder {
        first: usize,
        second: usize,
        first_name: String,
        second_name: String,
        folder: String,
    },
    /// An alias that is the name of another entry.
    #[error("entry {entry} ({name:?}) has the alias {alias:?}, which is the name of entry {other}")]
    AliasIsName {
        entry: usize,
        name: String,
        alias: String,
        other: usize,
    },
}

/// Why a judge's ranking answer cannot be read; the text goes back to the judge.
#[derive(Debug, thiserror::Error)]
pub enum RankingError {
    #[error("the answer is empty")]
    Empty,
    /// No JSON list in the answer (the reader's problem says what it found).
    #[error("{}", .0.message)]
    NoList(Box<blox_core::Problem>),
    /// A list none of whose items is a shown label; holds how many labels there are.
    #[error("the JSON list names none of the {0} labels")]
    NoLabel(usize),
}

/// Writes a file whole ([`blox_core::atomic::write_atomic`]: a temporary name in
/// the same folder, then a rename), so a reader (or a resumed batch) never sees half
/// a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), EvalError> {
    blox_core::atomic::write_atomic(path, bytes).map_err(|e| EvalError::file("write", path, e))
}

/// Clears what writers killed mid-write left in `dir` (see
/// [`blox_core::atomic::remove_stale_partials`]), so a rerun leaves no half files.
pub(crate) fn remove_stale_partials(dir: &Path) -> Result<(), EvalError> {
    blox_core::atomic::remove_stale_partials(dir)
        .map(|_| ())
        .map_err(|e| EvalError::file("clear", dir, e))
}

/// Reads a JSON file of ours into `T`.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, EvalError> {
    let text = blox_core::json::read_text(path)?;
    serde_json::from_str(&text).map_err(|source| EvalError::Unreadable {
        path: path.to_owned(),
        source,
    })
}
