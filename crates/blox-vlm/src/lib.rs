//! blox-vlm: how bloxnet talks to a vision-language model.
//!
//! - [`Vlm`]: the one async operation every model offers, `chat(request)`.
//! - [`HttpVlm`]: an OpenAI-compatible `/chat/completions` client (reqwest, rustls)
//!   with connect and whole-request timeouts, a concurrency limit shared by every
//!   caller, and retries with seeded, jittered exponential backoff that honour
//!   `Retry-After`. Errors are typed ([`VlmError`]) and never contain the API key.
//! - [`CachedVlm`]: a content-addressed on-disk cache in front of any [`Vlm`]: the
//!   key is a SHA-256 of the endpoint and the full request (model, parameters,
//!   messages with image bytes), never of the key; a repeated request costs nothing.
//! - [`Transcript`]: a record of every exchange, written as Markdown with the images
//!   as files.
//! - `http` (feature, default): [`HttpVlm`] and its dependencies (reqwest, tokio).
//!   Without it the crate is the trait, the types, the cache and transcripts, so a
//!   designer that never calls a model (blox-offline) does not link an HTTP client.
//! - `testkit` (feature): a loopback HTTP server that replays scripted answers,
//!   injects faults and records requests, for tests and benchmarks.

pub mod cache;
#[cfg(feature = "http")]
pub mod client;
pub mod error;
pub mod stats;
#[cfg(feature = "testkit")]
pub mod testkit;
pub mod transcript;
pub mod types;

pub use cache::{CacheStats, CachedVlm, cache_key};
#[cfg(feature = "http")]
pub use client::{DEFAULT_BASE_URL, HttpVlm, VlmConfig};
pub use error::{Secret, VlmError, WireError, redact};
pub use stats::ClientStats;
pub use transcript::{Transcript, TranscriptEntry};
pub use types::{ChatRequest, ChatResponse, ContentPart, Message, Role, Usage, png_data_url};

use std::future::Future;
use std::pin::Pin;

/// The future a [`Vlm`] returns.
pub type VlmFuture<'a> = Pin<Box<dyn Future<Output = Result<ChatResponse, VlmError>> + Send + 'a>>;

/// A chat model that sees images. Object-safe, so a run can hold `Arc<dyn Vlm>`.
pub trait Vlm: Send + Sync {
    /// One request, one answer. Implementations retry transient failures themselves.
    fn chat<'a>(&'a self, request: &'a ChatRequest) -> VlmFuture<'a>;
    /// Where requests go, for cache keys and reports (never holds a key).
    fn endpoint(&self) -> String;
}

impl<T: Vlm + ?Sized> Vlm for std::sync::Arc<T> {
    fn chat<'a>(&'a self, request: &'a ChatRequest) -> VlmFuture<'a> {
        (**self).chat(request)
    }
    fn endpoint(&self) -> String {
        (**self).endpoint()
    }
}
