//! One module per subcommand; each parses its own arguments and returns an exit code.

use crate::error::CliError;

pub mod assemble;
pub mod assemble_sim;
pub mod batch;
pub mod blockset;
pub mod capture;
pub mod check;
pub mod design;
pub mod eval;
pub mod export;
pub mod instructions;
pub mod perceive;
pub mod plan;
pub mod redesign;
pub mod render;
pub mod robustness;
pub mod serve;
pub mod silhouettes;
pub mod urscript;
pub mod vlm_args;

/// `--require PCT`: exit 1 (the design failed) when the share of complete trials is
/// below the requirement, with a line on stderr that says by how much; 0 otherwise.
pub fn required_completion(require: Option<f64>, completion_pct: f64) -> Result<i32, CliError> {
    let Some(want) = require else {
        return Ok(0);
    };
    if !(want.is_finite() && (0.0..=100.0).contains(&want)) {
        return Err(CliError::Usage(format!(
            "--require must be a percentage from 0 to 100, got {want}"
        )));
    }
    if completion_pct + 1e-9 < want {
        eprintln!("below the requirement: {completion_pct:.1}% complete, --require {want}%");
        Ok(1)
    } else {
        Ok(0)
    }
}
