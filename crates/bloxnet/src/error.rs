//! Command failures and the exit codes they map to.
//!
//! Exit codes: 0 success; 1 the command ran and found the design wanting (for
//! example `check` on an unstable design); 2 bad input or usage (the message names
//! file, block and field); 3 it could not run (a model that cannot be reached, a
//! port in use).

use blox_core::InputError;
use serde_json::json;
use std::fmt;

pub enum CliError {
    /// Something the user gave us is wrong.
    Input(InputError),
    /// A usage mistake not tied to a file (e.g. an unknown block name in `--highlight`).
    Usage(String),
    /// The command could not run: something outside the input failed.
    Run(String),
}

impl CliError {
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) | CliError::Usage(_) => 2,
            CliError::Run(_) => 3,
        }
    }
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            CliError::Input(e) => {
                json!({"error": e.to_string(), "source": e.source, "problems": e.problems})
            }
            CliError::Usage(m) | CliError::Run(m) => json!({"error": m}),
        }
    }
    /// A library's error about the user's input or options, shown as it reads.
    pub fn usage(e: impl fmt::Display) -> CliError {
        CliError::Usage(e.to_string())
    }
    /// An output file could not be written: the command could not run (exit 3), the
    /// input was fine.
    pub fn write(path: &std::path::Path, e: impl fmt::Display) -> CliError {
        CliError::Run(format!("cannot write {}: {e}", path.display()))
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(e) => write!(f, "{e}"),
            CliError::Usage(m) | CliError::Run(m) => write!(f, "{m}"),
        }
    }
}

impl From<InputError> for CliError {
    fn from(e: InputError) -> Self {
        CliError::Input(e)
    }
}
