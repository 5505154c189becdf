//! Helpers shared by the `bloxnet` CLI integration tests (`tests/*.rs`, each one
//! `mod support;`): the binary with a hermetic environment, running it and
//! collecting its output, fresh temporary folders, the repository's fixtures and
//! data files, and reading JSON.

// Not every test file uses every helper.
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The `bloxnet` binary, hermetic: no OpenAI key or endpoint from the caller's
/// environment (so no test talks to a real model), and a silhouettes folder that
/// does not exist (so no imported set of the caller's changes what is designed).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bloxnet"));
    c.env_remove("OPENAI_API_KEY")
        .env_remove("OPENAI_BASE_URL")
        .env(
            "BLOXNET_SILHOUETTES_DIR",
            concat!(env!("CARGO_TARGET_TMPDIR"), "/no-imported-sets"),
        );
    c
}

/// What a run of the binary gave: exit code (-1 if killed by a signal), stdout and
/// stderr as text.
pub struct Out {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `bloxnet ARGS` (see [`bin`]) and asserts that it did not panic.
pub fn run(args: &[&str]) -> Out {
    let o = bin().args(args).output().expect("run bloxnet");
    let out = Out {
        code: o.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    };
    assert!(
        !out.stderr.contains("panicked"),
        "bloxnet panicked: {}",
        out.stderr
    );
    out
}

/// Runs `cmd` and asserts that it exits with `code`, showing its stderr if not.
pub fn expect_exit(cmd: &mut Command, code: i32) -> Output {
    let o = cmd.output().expect("run bloxnet");
    assert_eq!(
        o.status.code(),
        Some(code),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A fresh, empty folder under `CARGO_TARGET_TMPDIR`, named after `prefix`, unique
/// to this process and this call.
pub fn tmp_dir(prefix: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("{prefix}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository's root folder.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A file of the repository's `fixtures/` folder.
pub fn fixture(name: &str) -> PathBuf {
    repo_root().join("fixtures").join(name)
}

/// The printed block set, `data/printed_blocks.json`.
pub fn printed_blocks() -> PathBuf {
    repo_root().join("data/printed_blocks.json")
}

/// `--ports` for `assemble --robot 127.0.0.1` on a loopback controller:
/// secondary, RTDE and dashboard.
pub fn loopback_ports(lb: &blox_ur::loopback::Loopback) -> String {
    format!(
        "{},{},{}",
        lb.secondary.port(),
        lb.rtde.port(),
        lb.dashboard.port()
    )
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The JSON in file `p`; panics naming the file if it cannot be read or parsed.
pub fn read_json(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{p:?}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{p:?}: {e}"))
}
