//! Whole-file writes for every result bloxnet leaves on disk: a temporary file in
//! the same folder, then a rename, so a reader, a resumed batch or a rerun after
//! `kill -9` sees either the old file or the new one, never half of one.
//!
//! The temporary name is `.NAME.PID.N.partial`. A process killed mid-write leaves
//! one behind; [`remove_stale_partials`] clears those of processes that are gone,
//! and leaves alone those of live ones (shards of one batch share a folder).
//!
//! Atomic against a killed process, not durable against a power cut: nothing is
//! fsynced (a batch writes thousands of small pictures).

use std::io;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// How the temporary files of [`write_atomic`] end.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// Writes `bytes` to `path` whole (temporary file in the same folder, then a
/// rename), creating the parent folders.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    if let Some(p) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(p)?;
    }
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(
        ".{name}.{}.{}{PARTIAL_SUFFIX}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
}

/// The process id in a temporary name of [`write_atomic`], if `name` is one.
fn partial_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?.strip_suffix(PARTIAL_SUFFIX)?;
    let mut parts = rest.rsplitn(3, '.');
    parts.next()?.parse::<u64>().ok()?;
    let pid = parts.next()?.parse().ok()?;
    parts.next()?;
    Some(pid)
}

/// Whether process `pid` may still be writing (on Linux: it exists; elsewhere we
/// cannot tell, so every other process counts as alive and nothing is removed).
fn may_be_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes the temporary files that killed writers left in `dir` (not below it);
/// returns how many. A folder that does not exist has none.
pub fn remove_stale_partials(dir: &Path) -> io::Result<usize> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(partial_pid) else {
            continue;
        };
        if !may_be_alive(pid) && entry.file_type()?.is_file() {
            match std::fs::remove_file(entry.path()) {
                Ok(()) => removed += 1,
                // Another resumer got there first.
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised() {
        assert_eq!(partial_pid(".batch.json.123.7.partial"), Some(123));
        assert_eq!(partial_pid(".DONE.9.0.partial"), Some(9));
        assert_eq!(partial_pid("batch.json"), None);
        assert_eq!(partial_pid(".x.partial"), None);
        assert_eq!(partial_pid(".a.b.c.partial"), None);
    }

    #[test]
    fn a_dead_writers_leftovers_go_and_the_file_is_whole() {
        let dir = std::env::temp_dir().join(format!("blox-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_atomic(&dir.join("sub/r.json"), b"{}").unwrap();
        assert_eq!(std::fs::read(dir.join("sub/r.json")).unwrap(), b"{}");
        // No process has pid 4194304 (above Linux's maximum) -- a dead writer.
        std::fs::write(dir.join(".r.json.4194304.0.partial"), b"{").unwrap();
        let mine = format!(".r.json.{}.99.partial", std::process::id());
        std::fs::write(dir.join(&mine), b"{").unwrap();
        let expected = if cfg!(target_os = "linux") { 1 } else { 0 };
        assert_eq!(remove_stale_partials(&dir).unwrap(), expected);
        assert!(dir.join(&mine).exists(), "a live writer's file stays");
        assert_eq!(remove_stale_partials(&dir.join("missing")).unwrap(), 0);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
