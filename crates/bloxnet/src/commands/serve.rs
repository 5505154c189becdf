//! `bloxnet serve`: the local web viewer of a run folder (candidates, the chosen
//! design in 3D with a build-step slider, redesign and robustness). Binds 127.0.0.1
//! unless told otherwise; the page and its JavaScript are built into the binary, so
//! it works offline (docs/viewer.md).

use crate::error::CliError;
use blox_view::{Server, ViewError};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ServeArgs {
    /// A run folder written by `bloxnet design --out DIR` (it holds report.json).
    pub run_dir: PathBuf,
    /// TCP port (0 picks a free one; the URL is printed first).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to bind. Anything but loopback exposes the run to the network.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
}

pub fn run(args: &ServeArgs) -> Result<i32, CliError> {
    let host = if args.host.contains(':') && !args.host.starts_with('[') {
        format!("[{}]", args.host)
    } else {
        args.host.clone()
    };
    let server =
        Server::bind(&args.run_dir, &format!("{host}:{}", args.port)).map_err(|e| match e {
            ViewError::NotARun { .. } | ViewError::Invalid(_) => CliError::Usage(e.to_string()),
            // The address could not be bound (in use, not ours): not the input's fault.
            other => CliError::Run(other.to_string()),
        })?;
    if !server.local_addr().ip().is_loopback() {
        eprintln!(
            "warning: serving on {}, which other machines may reach; the default is 127.0.0.1",
            server.local_addr().ip()
        );
    }
    // The URL goes to stdout first and alone, so scripts can read it.
    println!("{}", server.url());
    let _ = std::io::stdout().flush();
    eprintln!(
        "serving {} (Ctrl-C to stop)",
        server.run_folder().root().display()
    );
    server.serve();
    Ok(0)
}
