//! Input errors that say what is wrong, where (file, block, field) and what is allowed.
//!
//! One [`InputError`] carries every problem found in one input, so a user (or a VLM
//! being asked to repair its answer) sees them all at once. `Display` prefixes each
//! problem with the file; [`InputError::to_feedback`] leaves the file out, for text
//! that is sent back to a model.

use serde::Serialize;
use std::fmt;

/// Which block a problem is about: its position in the list and its name when known.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct BlockRef {
    pub index: usize,
    pub name: Option<String>,
}

impl fmt::Display for BlockRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.name {
            Some(n) => write!(f, "block {:?} (index {})", n, self.index),
            None => write!(f, "block at index {}", self.index),
        }
    }
}

/// Longest message kept in a problem (characters); the input's own text quoted in
/// a message (a 10 000-character shape name, say) is cut, with its length said.
const MAX_MESSAGE_CHARS: usize = 600;
/// Problems listed when an input is shown as text.
const MAX_PROBLEMS_SHOWN: usize = 20;
/// Longest block name, type name or field path kept in a problem.
const MAX_NAME_CHARS: usize = 80;

/// `s` cut to `max` characters with the number of characters left out, so that a
/// message quoting input stays readable.
pub fn shorten(s: String, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s;
    }
    let head: String = s.chars().take(max).collect();
    format!("{head}... ({} more characters)", n - max)
}

/// One thing wrong with an input.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Problem {
    /// The block it concerns, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block: Option<BlockRef>,
    /// The block type (in a block set) it concerns, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block_type: Option<String>,
    /// Dotted field path, e.g. `dimensions.x`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
    /// What would be accepted instead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub allowed: Option<String>,
}

impl Problem {
    pub fn new(message: impl Into<String>) -> Self {
        Problem {
            block: None,
            block_type: None,
            field: None,
            message: shorten(message.into(), MAX_MESSAGE_CHARS),
            allowed: None,
        }
    }
    pub fn block(mut self, index: usize, name: Option<&str>) -> Self {
        self.block = Some(BlockRef {
            index,
            name: name.map(|n| shorten(n.to_owned(), MAX_NAME_CHARS)),
        });
        self
    }
    pub fn block_type(mut self, name: &str) -> Self {
        self.block_type = Some(shorten(name.to_owned(), MAX_NAME_CHARS));
        self
    }
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(shorten(field.into(), MAX_NAME_CHARS));
        self
    }
    /// The same problem with another message (shortened as in [`Problem::new`]).
    pub fn message(mut self, message: impl Into<String>) -> Self {
        self.message = shorten(message.into(), MAX_MESSAGE_CHARS);
        self
    }
    pub fn allowed(mut self, allowed: impl Into<String>) -> Self {
        self.allowed = Some(allowed.into());
        self
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut wrote = false;
        if let Some(b) = &self.block {
            write!(f, "{b}")?;
            wrote = true;
        }
        if let Some(t) = &self.block_type {
            if wrote {
                write!(f, ", ")?;
            }
            write!(f, "block type {t:?}")?;
            wrote = true;
        }
        if let Some(field) = &self.field {
            if wrote {
                write!(f, ", ")?;
            }
            write!(f, "field {field:?}")?;
            wrote = true;
        }
        if wrote {
            write!(f, ": ")?;
        }
        write!(f, "{}", self.message)?;
        if let Some(a) = &self.allowed {
            write!(f, " (allowed: {a})")?;
        }
        Ok(())
    }
}

/// Every problem found in one input (a file, a string, a VLM answer).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InputError {
    /// Where the input came from: a file path, or a label such as `VLM answer`.
    pub source: String,
    pub problems: Vec<Problem>,
}

impl InputError {
    pub fn new(source: impl Into<String>, problems: Vec<Problem>) -> Self {
        InputError {
            source: source.into(),
            problems,
        }
    }
    pub fn single(source: impl Into<String>, problem: Problem) -> Self {
        Self::new(source, vec![problem])
    }
    /// The problems as plain lines without the source, to send back to a model.
    pub fn to_feedback(&self) -> String {
        self.problems
            .iter()
            .map(|p| format!("- {p}"))
            .collect::<Vec<_>>()
            .join("\n")
    }
    /// Same error, now attributed to `source` (e.g. once the file name is known).
    pub fn with_source(mut self, source: impl Into<String>) -> Self {
        self.source = source.into();
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.problems.as_slice() {
            [] => write!(f, "{}: invalid input", self.source),
            [one] => write!(f, "{}: {}", self.source, one),
            many => {
                write!(f, "{}: {} problems:", self.source, many.len())?;
                // A list of 5000 wrong numbers needs its first lines, not all.
                for p in many.iter().take(MAX_PROBLEMS_SHOWN) {
                    write!(f, "\n  - {p}")?;
                }
                if many.len() > MAX_PROBLEMS_SHOWN {
                    write!(
                        f,
                        "\n  ... and {} more (--json lists every one)",
                        many.len() - MAX_PROBLEMS_SHOWN
                    )?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for InputError {}

/// Why a JSON value is not a number an input accepts; becomes a [`Problem`]'s message
/// once the field is known.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NumberError {
    /// A number JSON can hold but `f64` cannot (too large).
    #[error("{0} is not a finite number")]
    NotFinite(serde_json::Number),
    /// A string, even one holding digits: refused so a typo does not pass silently.
    #[error("expected a number, got the string {0:?}")]
    String(String),
    /// Any other JSON type, by name (`an object`, `null`, ...).
    #[error("expected a number, got {0}")]
    Other(&'static str),
}

/// Turns a `serde_json` syntax error into a problem with line and column.
pub fn json_syntax_problem(e: &serde_json::Error) -> Problem {
    // serde_json's message already ends in "at line L column C"; strip it and say it our way.
    let msg = e.to_string();
    let msg = match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_owned(),
        None => msg,
    };
    Problem::new(format!(
        "malformed JSON at line {}, column {}: {}",
        e.line(),
        e.column(),
        msg
    ))
}
