//! The OpenAI-compatible HTTP client: `POST {base}/chat/completions`.
//!
//! - Configuration: `OPENAI_BASE_URL` (default [`DEFAULT_BASE_URL`]), overridden by an
//!   explicit URL (the CLI's `--vlm-url`); `OPENAI_API_KEY`, optional for local servers.
//! - Timeouts: one to connect, one for the whole request including the body, so a
//!   server that stalls after the headers still times out.
//! - Limits: a semaphore shared by every caller of one client caps requests in flight.
//! - Retries: 429, 5xx, 408/409, timeouts, broken connections and unreadable 200
//!   bodies are retried up to `max_attempts` in all. The wait is the server's
//!   `Retry-After` (seconds or an HTTP date; `retry-after-ms` too) when given, else
//!   exponential backoff `base * 2^(n-1)` capped at `backoff_max`, times a jitter
//!   factor in [0.5, 1) drawn from a seeded generator. A `Retry-After` longer than
//!   `max_retry_after` is not waited out: the call fails with `RateLimited`.
//! - Other 4xx fail at once ([`VlmError::Rejected`]).

use crate::error::{Secret, VlmError, body_excerpt, redact};
use crate::stats::ClientStats;
use crate::types::{ChatRequest, ChatResponse};
use crate::{Vlm, VlmFuture};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant, SystemTime};
use tokio::sync::Semaphore;

/// OpenAI's public endpoint, used when neither `--vlm-url` nor `OPENAI_BASE_URL` is set.
pub const DEFAULT_BASE_URL: &str = "https://api.openai.com/v1";

/// How the client reaches the model and how patient it is.
#[derive(Clone, Debug)]
pub struct VlmConfig {
    /// Base URL up to and including `/v1` (no trailing slash needed).
    pub base_url: String,
    pub api_key: Option<Secret>,
    pub connect_timeout: Duration,
    /// The whole request: connect, send, wait, read the body.
    pub request_timeout: Duration,
    /// Attempts per call in all (1 = no retry).
    pub max_attempts: u32,
    pub backoff_base: Duration,
    pub backoff_max: Duration,
    /// A `Retry-After` longer than this is not waited out.
    pub max_retry_after: Duration,
    /// Requests in flight at once, across every caller of this client.
    pub max_concurrent: usize,
    /// Seed of the backoff jitter.
    pub seed: u64,
}

impl VlmConfig {
    /// Defaults for `base_url` without a key: 10 s to connect, 180 s a request, 5
    /// attempts, backoff 1 s doubling to 30 s, Retry-After up to 120 s, 8 in flight.
    pub fn new(base_url: impl Into<String>) -> VlmConfig {
        VlmConfig {
            base_url: base_url.into(),
            api_key: None,
            connect_timeout: Duration::from_secs(10),
            request_timeout: Duration::from_secs(180),
            max_attempts: 5,
            backoff_base: Duration::from_secs(1),
            backoff_max: Duration::from_secs(30),
            max_retry_after: Duration::from_secs(120),
            max_concurrent: 10,
            seed: 0,
        }
    }

    pub fn api_key(mut self, key: Option<Secret>) -> VlmConfig {
        self.api_key = key;
        self
    }

    /// From the process environment (`OPENAI_BASE_URL`, `OPENAI_API_KEY`), with
    /// `url_override` (the CLI's `--vlm-url`) taking precedence over the variable.
    pub fn from_env(url_override: Option<&str>) -> Result<VlmConfig, VlmError> {
        VlmConfig::from_vars(url_override, |k| std::env::var(k).ok())
    }

    /// As [`VlmConfig::from_env`], reading variables through `var`.
    ///
    /// Fails with [`VlmError::NotConfigured`] when no key is set and no URL was given
    /// (neither `url_override` nor `OPENAI_BASE_URL`): the public endpoint needs a key.
    pub fn from_vars(
        url_override: Option<&str>,
        var: impl Fn(&str) -> Option<String>,
    ) -> Result<VlmConfig, VlmError> {
        let nonempty = |v: Option<String>| v.map(|s| s.trim().to_owned()).filter(|s| !s.is_empty());
        let key = nonempty(var("OPENAI_API_KEY")).map(Secret::new);
        let url = url_override
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty())
            .or_else(|| nonempty(var("OPENAI_BASE_URL")));
        if key.is_none() && url.is_none() {
            return Err(VlmError::NotConfigured(
                "no VLM is configured: set OPENAI_API_KEY to use the OpenAI API, or point --vlm-url (or OPENAI_BASE_URL) at an OpenAI-compatible server, e.g. --vlm-url http://127.0.0.1:8000/v1".into(),
            ));
        }
        let cfg = VlmConfig::new(url.unwrap_or_else(|| DEFAULT_BASE_URL.to_owned())).api_key(key);
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks the URL and the limits.
    pub fn validate(&self) -> Result<(), VlmError> {
        let u = reqwest::Url::parse(self.base_url.trim()).map_err(|e| {
            VlmError::Config(format!(
                "the VLM URL {:?} is not a URL ({e}); expected e.g. http://127.0.0.1:8000/v1",
                redact(&self.base_url, self.api_key.as_ref())
            ))
        })?;
        if u.scheme() != "http" && u.scheme() != "https" {
            return Err(VlmError::Config(format!(
                "the VLM URL must start with http:// or https://, got {:?}",
                redact(&self.base_url, self.api_key.as_ref())
            )));
        }
        if self.max_attempts == 0 {
            return Err(VlmError::Config("max_attempts must be at least 1".into()));
        }
        if self.max_concurrent == 0 {
            return Err(VlmError::Config(
                "the concurrency limit must be at least 1".into(),
            ));
        }
        if self.request_timeout.is_zero() || self.connect_timeout.is_zero() {
            return Err(VlmError::Config("timeouts must be positive".into()));
        }
        Ok(())
    }

    /// The chat-completions URL.
    pub fn chat_url(&self) -> String {
        format!(
            "{}/chat/completions",
            self.base_url.trim().trim_end_matches('/')
        )
    }

    /// The base URL as it may be written down: no user:password, no query, no key.
    pub fn public_endpoint(&self) -> String {
        let shown = match reqwest::Url::parse(self.base_url.trim()) {
            Ok(mut u) => {
                let _ = u.set_username("");
                let _ = u.set_password(None);
                u.set_query(None);
                u.set_fragment(None);
                u.to_string().trim_end_matches('/').to_owned()
            }
            Err(_) => self.base_url.trim().to_owned(),
        };
        redact(&shown, self.api_key.as_ref())
    }
}

/// The OpenAI-compatible client. Cheap to share behind an `Arc`.
pub struct HttpVlm {
    config: VlmConfig,
    client: reqwest::Client,
    url: String,
    limit: Arc<Semaphore>,
    jitter: Mutex<u64>,
    stats: Arc<ClientStats>,
}

impl std::fmt::Debug for HttpVlm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HttpVlm")
            .field("endpoint", &self.config.public_endpoint())
            .field("api_key", &self.config.api_key)
            .finish()
    }
}

/// One attempt's outcome: the answer, or an error with the server's requested wait.
struct AttemptError {
    error: VlmError,
    retry_after: Option<Duration>,
}

impl HttpVlm {
    pub fn new(config: VlmConfig) -> Result<HttpVlm, VlmError> {
        config.validate()?;
        let client = reqwest::Client::builder()
            .connect_timeout(config.connect_timeout)
            .timeout(config.request_timeout)
            .user_agent(concat!("bloxnet/", env!("CARGO_PKG_VERSION")))
            .build()
            .map_err(|e| VlmError::Config(redact(&e.to_string(), config.api_key.as_ref())))?;
        Ok(HttpVlm {
            url: config.chat_url(),
            limit: Arc::new(Semaphore::new(config.max_concurrent)),
            jitter: Mutex::new(config.seed ^ 0x9E37_79B9_7F4A_7C15),
            stats: Arc::new(ClientStats::default()),
            client,
            config,
        })
    }

    pub fn config(&self) -> &VlmConfig {
        &self.config
    }

    pub fn stats(&self) -> Arc<ClientStats> {
        self.stats.clone()
    }

    fn key(&self) -> Option<&Secret> {
        self.config.api_key.as_ref()
    }

    /// A jitter factor in [0.5, 1) from a seeded SplitMix64.
    fn jitter_factor(&self) -> f64 {
        let mut s = self.jitter.lock().expect("jitter lock");
        *s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        0.5 + 0.5 * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// The wait before attempt `next` (2, 3, ...), when the server named none.
    pub fn backoff(&self, next: u32) -> Duration {
        let exp = self
            .config
            .backoff_base
            .saturating_mul(1u32 << (next.saturating_sub(2)).min(20));
        exp.min(self.config.backoff_max)
            .mul_f64(self.jitter_factor())
    }

    async fn attempt(&self, body: &[u8]) -> Result<ChatResponse, AttemptError> {
        let _permit = self.limit.acquire().await.expect("semaphore never closes");
        self.stats.requests.fetch_add(1, Ordering::Relaxed);
        let started = Instant::now();
        let mut rb = self
            .client
            .post(&self.url)
            .header(reqwest::header::CONTENT_TYPE, "application/json")
            .body(body.to_vec());
        if let Some(k) = self.key() {
            rb = rb.bearer_auth(k.expose());
        }
        let whole = self.config.request_timeout + Duration::from_millis(250);
        let result = tokio::time::timeout(whole, async {
            let resp = rb.send().await?;
            let status = resp.status().as_u16();
            let retry_after = retry_after(resp.headers());
            let text = resp.text().await?;
            Ok::<_, reqwest::Error>((status, retry_after, text))
        })
        .await;
        let timeout = || AttemptError {
            error: VlmError::Timeout {
                after_s: started.elapsed().as_secs_f64(),
            },
            retry_after: None,
        };
        let (status, retry_after, text) = match result {
            Err(_) => return Err(timeout()),
            Ok(Err(e)) if e.is_timeout() => return Err(timeout()),
            Ok(Err(e)) => {
                return Err(AttemptError {
                    error: VlmError::Connect(redact(&error_chain(&e), self.key())),
                    retry_after: None,
                });
            }
            Ok(Ok(x)) => x,
        };
        let body = || body_excerpt(&text, self.key());
        let error = match status {
            200..=299 => {
                let parsed = serde_json::from_str::<serde_json::Value>(&text)
                    .map_err(|e| format!("{e}; body: {}", body()))
                    .and_then(|v| {
                        ChatResponse::from_wire(&v).map_err(|m| format!("{m}; body: {}", body()))
                    });
                return parsed.map_err(|m| AttemptError {
                    error: VlmError::BadResponse(redact(&m, self.key())),
                    retry_after: None,
                });
            }
            429 => VlmError::RateLimited {
                retry_after_s: retry_after.map(|d| d.as_secs_f64()),
                body: body(),
            },
            408 | 409 | 500..=599 => VlmError::Server {
                status,
                body: body(),
            },
            _ => VlmError::Rejected {
                status,
                body: body(),
            },
        };
        Err(AttemptError { error, retry_after })
    }

    /// One call with retries.
    pub async fn call(&self, request: &ChatRequest) -> Result<ChatResponse, VlmError> {
        let body = serde_json::to_vec(&request.to_wire())
            .map_err(|e| VlmError::Config(format!("cannot encode the request: {e}")))?;
        let mut n = 1;
        loop {
            match self.attempt(&body).await {
                Ok(mut r) => {
                    r.attempts = n;
                    return Ok(r);
                }
                Err(AttemptError { error, retry_after }) => {
                    if !error.is_transient() {
                        self.stats.failures.fetch_add(1, Ordering::Relaxed);
                        return Err(error);
                    }
                    if let Some(d) = retry_after
                        && d > self.config.max_retry_after
                    {
                        self.stats.failures.fetch_add(1, Ordering::Relaxed);
                        return Err(error);
                    }
                    if n >= self.config.max_attempts {
                        self.stats.failures.fetch_add(1, Ordering::Relaxed);
                        return Err(if n == 1 {
                            error
                        } else {
                            VlmError::GaveUp {
                                attempts: n,
                                last: Box::new(error),
                            }
                        });
                    }
                    n += 1;
                    let wait = retry_after.unwrap_or_else(|| self.backoff(n));
                    self.stats.retries.fetch_add(1, Ordering::Relaxed);
                    tokio::time::sleep(wait).await;
                }
            }
        }
    }
}

impl Vlm for HttpVlm {
    fn chat<'a>(&'a self, request: &'a ChatRequest) -> VlmFuture<'a> {
        Box::pin(self.call(request))
    }
    fn endpoint(&self) -> String {
        self.config.public_endpoint()
    }
}

/// The error and its sources on one line (reqwest's own Display is terse).
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let t = c.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        cur = c.source();
    }
    s
}

/// The wait a response asks for: `retry-after-ms`, else `Retry-After` in seconds or as
/// an HTTP date (a date in the past means no wait).
pub fn retry_after(headers: &reqwest::header::HeaderMap) -> Option<Duration> {
    if let Some(ms) = headers
        .get("retry-after-ms")
        .and_then(|v| v.to_str().ok())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|x| x.is_finite() && *x >= 0.0)
    {
        return Some(Duration::from_secs_f64(ms / 1000.0));
    }
    let v = headers.get(reqwest::header::RETRY_AFTER)?.to_str().ok()?;
    parse_retry_after(v, SystemTime::now())
}

/// `Retry-After` text: delay-seconds or an HTTP date, relative to `now`.
pub fn parse_retry_after(v: &str, now: SystemTime) -> Option<Duration> {
    let v = v.trim();
    if let Ok(s) = v.parse::<f64>() {
        return (s.is_finite() && s >= 0.0).then(|| Duration::from_secs_f64(s));
    }
    let when = httpdate::parse_http_date(v).ok()?;
    Some(when.duration_since(now).unwrap_or(Duration::ZERO))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retry_after_reads_seconds_and_dates() {
        let now = SystemTime::UNIX_EPOCH + Duration::from_secs(1_000_000);
        assert_eq!(parse_retry_after("3", now), Some(Duration::from_secs(3)));
        assert_eq!(
            parse_retry_after(" 0.5 ", now),
            Some(Duration::from_millis(500))
        );
        let later = httpdate::fmt_http_date(now + Duration::from_secs(7));
        assert_eq!(parse_retry_after(&later, now), Some(Duration::from_secs(7)));
        let earlier = httpdate::fmt_http_date(now - Duration::from_secs(7));
        assert_eq!(parse_retry_after(&earlier, now), Some(Duration::ZERO));
        assert_eq!(parse_retry_after("soon", now), None);
        assert_eq!(parse_retry_after("-1", now), None);
    }

    #[test]
    fn configuration_from_variables() {
        let none = |_: &str| None;
        let e = VlmConfig::from_vars(None, none).unwrap_err();
        assert!(matches!(e, VlmError::NotConfigured(_)));
        assert!(e.to_string().contains("OPENAI_API_KEY"));
        let c =
            VlmConfig::from_vars(None, |k| (k == "OPENAI_API_KEY").then(|| "sk-x".into())).unwrap();
        assert_eq!(c.chat_url(), "https://api.openai.com/v1/chat/completions");
        let c = VlmConfig::from_vars(Some("http://127.0.0.1:9/v1/"), none).unwrap();
        assert!(c.api_key.is_none());
        assert_eq!(c.chat_url(), "http://127.0.0.1:9/v1/chat/completions");
        let c = VlmConfig::from_vars(None, |k| {
            (k == "OPENAI_BASE_URL").then(|| "http://localhost:1/v1".into())
        })
        .unwrap();
        assert_eq!(c.public_endpoint(), "http://localhost:1/v1");
        assert!(VlmConfig::from_vars(Some("ftp://x"), none).is_err());
        assert!(VlmConfig::from_vars(Some("not a url"), none).is_err());
        let c = VlmConfig::new("https://user:pw@example.com/v1?key=abc");
        assert_eq!(c.public_endpoint(), "https://example.com/v1");
    }

    #[test]
    fn backoff_doubles_with_bounded_jitter() {
        let mut c = VlmConfig::new("http://127.0.0.1:9/v1");
        c.backoff_base = Duration::from_millis(100);
        c.backoff_max = Duration::from_millis(350);
        let v = HttpVlm::new(c).unwrap();
        for (next, full) in [(2, 100), (3, 200), (4, 350), (9, 350)] {
            let d = v.backoff(next).as_secs_f64() * 1e3;
            assert!(
                d >= full as f64 * 0.5 - 1e-9 && d < full as f64,
                "{next}: {d}"
            );
        }
    }
}
