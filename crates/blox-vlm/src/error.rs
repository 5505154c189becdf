//! Typed VLM errors, and the API key kept out of every message.
//!
//! The key lives in a [`Secret`] whose `Debug` and `Display` print `[redacted]`.
//! Every error text the client builds from outside material (server bodies, reqwest
//! messages, URLs) goes through [`redact`], which removes any occurrence of the key.

use std::fmt;

/// A string that never shows itself in `Debug` or `Display`.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    pub fn new(s: impl Into<String>) -> Secret {
        Secret(s.into())
    }
    /// The secret itself, for the one place that needs it (the Authorization header).
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[redacted]")
    }
}
impl fmt::Display for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[redacted]")
    }
}

/// `text` with every occurrence of the secret replaced by `[redacted]`.
pub fn redact(text: &str, secret: Option<&Secret>) -> String {
    match secret {
        Some(s) if !s.0.is_empty() => text.replace(&s.0, "[redacted]"),
        _ => text.to_owned(),
    }
}

/// Longest server body kept in an error (characters).
pub const MAX_BODY_IN_ERROR: usize = 300;

/// Why a VLM call failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VlmError {
    /// No model is reachable with the given configuration.
    #[error("{0}")]
    NotConfigured(String),
    /// A configuration value is wrong (bad URL, zero limit).
    #[error("bad VLM configuration: {0}")]
    Config(String),
    /// The server refused the request for good (4xx other than 408/409/429).
    #[error("the VLM server answered HTTP {status}: {body}")]
    Rejected { status: u16, body: String },
    /// Rate limited (429) and out of attempts, or asked to wait longer than allowed.
    #[error("rate limited by the VLM server (HTTP 429){}: {body}", retry_after_s.map(|s| format!(", asked to wait {s:.0} s")).unwrap_or_default())]
    RateLimited {
        retry_after_s: Option<f64>,
        body: String,
    },
    /// A server error (5xx, 408, 409).
    #[error("the VLM server failed with HTTP {status}: {body}")]
    Server { status: u16, body: String },
    /// No complete answer within the whole-request timeout (or no connection within
    /// the connect timeout).
    #[error("the VLM request timed out after {after_s:.1} s")]
    Timeout { after_s: f64 },
    /// The connection could not be made or broke.
    #[error("cannot reach the VLM server: {0}")]
    Connect(String),
    /// HTTP 200 but the body is not a chat completion.
    #[error("the VLM answer is not a chat completion: {0}")]
    BadResponse(String),
    /// Transient failures on every attempt.
    #[error("gave up after {attempts} attempts; last error: {last}")]
    GaveUp { attempts: u32, last: Box<VlmError> },
    /// The cache could not be read or written.
    #[error("VLM cache: {0}")]
    Cache(String),
}

/// What an HTTP 200 body lacks to be a chat completion (OpenAI's form).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("the answer has no choices[0]")]
    NoChoice,
    #[error("choices[0] has no message")]
    NoMessage,
    #[error("choices[0].message has no content")]
    NoContent,
    /// `content` is neither a string nor a list of text parts.
    #[error("choices[0].message.content is not text")]
    ContentNotText,
}

impl VlmError {
    /// Worth another attempt (rate limits, server errors, timeouts, broken connections).
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            VlmError::RateLimited { .. }
                | VlmError::Server { .. }
                | VlmError::Timeout { .. }
                | VlmError::Connect(_)
                | VlmError::BadResponse(_)
        )
    }
    /// A short kind name for reports.
    pub fn kind(&self) -> &'static str {
        match self {
            VlmError::NotConfigured(_) => "not-configured",
            VlmError::Config(_) => "config",
            VlmError::Rejected { .. } => "rejected",
            VlmError::RateLimited { .. } => "rate-limited",
            VlmError::Server { .. } => "server",
            VlmError::Timeout { .. } => "timeout",
            VlmError::Connect(_) => "connect",
            VlmError::BadResponse(_) => "bad-response",
            VlmError::GaveUp { .. } => "gave-up",
            VlmError::Cache(_) => "cache",
        }
    }
}

/// A body cut to [`MAX_BODY_IN_ERROR`] characters on one line, key removed.
pub fn body_excerpt(body: &str, secret: Option<&Secret>) -> String {
    let one_line: String = body.split_whitespace().collect::<Vec<_>>().join(" ");
    let clean = redact(&one_line, secret);
    if clean.chars().count() <= MAX_BODY_IN_ERROR {
        clean
    } else {
        let mut s: String = clean.chars().take(MAX_BODY_IN_ERROR).collect();
        s.push('…');
        // Cutting may split a key in two: redact the cut text again by prefix.
        if let Some(k) = secret {
            let key = k.expose();
            for n in (8..key.len()).rev() {
                if s.contains(&key[..n]) {
                    s = s.replace(&key[..n], "[redacted]");
                    break;
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secret_never_prints() {
        let s = Secret::new("sk-test-123456789");
        assert_eq!(format!("{s:?} {s}"), "[redacted] [redacted]");
        assert_eq!(
            redact("key sk-test-123456789 here", Some(&s)),
            "key [redacted] here"
        );
        let long = format!("{}sk-test-123456789", "x".repeat(MAX_BODY_IN_ERROR - 5));
        assert!(!body_excerpt(&long, Some(&s)).contains("sk-test-1234"));
    }
}
