//! A content-addressed answer cache in front of any [`Vlm`].
//!
//! The key is the SHA-256 of `{"format", "endpoint", "request"}` where `request` is
//! the exact wire body: model, temperature, max_tokens, seed and every message with
//! its image bytes (as base64 data URLs). The API key is not part of it and nothing
//! of it is stored. Change anything (a prompt word, one pixel, the model) and the key
//! changes; so a cached answer is only ever replayed for the very same request.
//!
//! Layout: `DIR/ab/abcdef...json`, one file per answer, written to a temporary file
//! and renamed (so a crash never leaves half an entry). Only successful answers are
//! stored. A file that cannot be read as an entry is a miss and is overwritten.

use crate::error::VlmError;
use crate::types::{ChatRequest, ChatResponse};
use crate::{Vlm, VlmFuture};
use serde_json::json;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Version of the key scheme and entry format.
pub const CACHE_FORMAT: u32 = 1;

/// The cache key of `request` sent to `endpoint`: 64 lowercase hex digits.
pub fn cache_key(endpoint: &str, request: &ChatRequest) -> String {
    let v = json!({"format": CACHE_FORMAT, "endpoint": endpoint, "request": request.to_wire()});
    let bytes = serde_json::to_vec(&v).expect("request serialises");
    hex(&Sha256::digest(&bytes))
}

pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hits, misses and write problems of one cache.
#[derive(Debug, Default)]
pub struct CacheStats {
    pub hits: AtomicU64,
    pub misses: AtomicU64,
    pub write_errors: AtomicU64,
}

impl CacheStats {
    pub fn hits(&self) -> u64 {
        self.hits.load(Ordering::Relaxed)
    }
    pub fn misses(&self) -> u64 {
        self.misses.load(Ordering::Relaxed)
    }
    pub fn write_errors(&self) -> u64 {
        self.write_errors.load(Ordering::Relaxed)
    }
}

/// `inner` with answers kept in `dir`; `dir = None` passes every call through.
pub struct CachedVlm<V> {
    inner: V,
    dir: Option<PathBuf>,
    stats: Arc<CacheStats>,
}

impl<V: Vlm> CachedVlm<V> {
    /// A cache in `dir` (created on first write).
    pub fn new(inner: V, dir: impl Into<PathBuf>) -> CachedVlm<V> {
        CachedVlm {
            inner,
            dir: Some(dir.into()),
            stats: Arc::default(),
        }
    }
    /// No cache: every call goes to `inner` (`--no-cache`).
    pub fn disabled(inner: V) -> CachedVlm<V> {
        CachedVlm {
            inner,
            dir: None,
            stats: Arc::default(),
        }
    }
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }
    pub fn stats(&self) -> Arc<CacheStats> {
        self.stats.clone()
    }
    pub fn inner(&self) -> &V {
        &self.inner
    }

    fn path(dir: &Path, key: &str) -> PathBuf {
        dir.join(&key[..2]).join(format!("{key}.json"))
    }

    /// The stored answer for `key`, if there is a readable one.
    pub fn lookup(&self, key: &str) -> Option<ChatResponse> {
        let dir = self.dir.as_ref()?;
        let text = std::fs::read_to_string(Self::path(dir, key)).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        if v.get("key").and_then(|k| k.as_str()) != Some(key) {
            return None;
        }
        let mut r: ChatResponse = serde_json::from_value(v.get("response")?.clone()).ok()?;
        r.cached = true;
        r.attempts = 0;
        Some(r)
    }

    fn store(&self, key: &str, request: &ChatRequest, r: &ChatResponse) -> Result<(), VlmError> {
        let Some(dir) = &self.dir else { return Ok(()) };
        let path = Self::path(dir, key);
        let parent = path.parent().expect("entry has a parent");
        std::fs::create_dir_all(parent)
            .map_err(|e| VlmError::Cache(format!("cannot create {}: {e}", parent.display())))?;
        let entry = json!({
            "format": CACHE_FORMAT,
            "key": key,
            "endpoint": self.inner.endpoint(),
            "model": request.model,
            "temperature": request.temperature,
            "response": {
                "text": r.text,
                "usage": r.usage,
                "model": r.model,
                "finish_reason": r.finish_reason,
            },
        });
        let text = serde_json::to_string_pretty(&entry).expect("entry serialises");
        blox_core::atomic::write_atomic(&path, text.as_bytes())
            .map_err(|e| VlmError::Cache(format!("cannot write {}: {e}", path.display())))
    }

    async fn call(&self, request: &ChatRequest) -> Result<ChatResponse, VlmError> {
        if self.dir.is_none() {
            return self.inner.chat(request).await;
        }
        let key = cache_key(&self.inner.endpoint(), request);
        if let Some(r) = self.lookup(&key) {
            self.stats.hits.fetch_add(1, Ordering::Relaxed);
            return Ok(r);
        }
        self.stats.misses.fetch_add(1, Ordering::Relaxed);
        let r = self.inner.chat(request).await?;
        if self.store(&key, request, &r).is_err() {
            // The answer is still good; the cache just could not keep it.
            self.stats.write_errors.fetch_add(1, Ordering::Relaxed);
        }
        Ok(r)
    }
}

impl<V: Vlm> Vlm for CachedVlm<V> {
    fn chat<'a>(&'a self, request: &'a ChatRequest) -> VlmFuture<'a> {
        Box::pin(self.call(request))
    }
    fn endpoint(&self) -> String {
        self.inner.endpoint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Message;

    #[test]
    fn key_covers_every_part_of_the_request() {
        let base = ChatRequest::new("m", vec![Message::user_with_images("hi", &[&[1, 2]])]);
        let k = cache_key("e", &base);
        assert_eq!(k.len(), 64);
        assert_eq!(k, cache_key("e", &base.clone()));
        let variants = [
            cache_key("e2", &base),
            cache_key("e", &base.clone().temperature(0.5)),
            cache_key("e", &base.clone().max_tokens(10)),
            cache_key("e", &base.clone().seed(Some(1))),
            cache_key("e", &ChatRequest::new("m2", base.messages.clone())),
            cache_key(
                "e",
                &ChatRequest::new("m", vec![Message::user_with_images("hi", &[&[1, 3]])]),
            ),
            cache_key(
                "e",
                &ChatRequest::new("m", vec![Message::user_with_images("hi!", &[&[1, 2]])]),
            ),
        ];
        for v in variants {
            assert_ne!(v, k);
        }
    }
}
