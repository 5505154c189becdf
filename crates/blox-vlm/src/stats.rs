//! The counters an HTTP client keeps, in their own module because run reports
//! carry them even where the client is not built (feature `http` off).

use std::sync::atomic::{AtomicU64, Ordering};

/// Counters of one client (all callers together).
#[derive(Debug, Default)]
pub struct ClientStats {
    /// HTTP requests sent (every attempt counts).
    pub requests: AtomicU64,
    /// Attempts after the first one of a call.
    pub retries: AtomicU64,
    /// Calls that failed for good.
    pub failures: AtomicU64,
}

impl ClientStats {
    pub fn requests(&self) -> u64 {
        self.requests.load(Ordering::Relaxed)
    }
    pub fn retries(&self) -> u64 {
        self.retries.load(Ordering::Relaxed)
    }
    pub fn failures(&self) -> u64 {
        self.failures.load(Ordering::Relaxed)
    }
}
