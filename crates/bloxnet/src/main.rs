//! `bloxnet`: the command-line face of the project. Every subcommand prints a short
//! human summary, or one JSON object with `--json`; bad input exits with code 2 and
//! a message naming the file, block and field.

mod commands;
mod error;
mod load;
mod progress;

use clap::{Parser, Subcommand};
use error::CliError;

#[derive(Parser)]
#[command(
    name = "bloxnet",
    version,
    about = "Blox-Net in Rust: block assemblies that look like a word, stand at every step, and can be built by a robot",
    long_about = "Blox-Net in Rust: from a word and a set of blocks to a block assembly that looks like \
the thing, is stable at every step of construction, and can be built by a robot.\n\n\
Units: millimetres and degrees in every file. Designs are JSON: the official Blox-Net list \
[{name, shape, dimensions, color, position: {x, y}, yaw}, ...] (list order = drop order), or \
{\"name\": ..., \"blocks\": [...]}.\n\n\
Exit codes: 0 ok; 1 the design failed (unstable, not robust where required, below --require); \
2 bad input; 3 could not run (an output that cannot be written, the model could not be reached, a port in use)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Drop a design block by block and check every prefix for stability (rapier3d, the paper's parameters).
    Check(commands::check::CheckArgs),
    /// Render a design to PNG: iso, side views (x, y) or top; optionally one block highlighted.
    Render(commands::render::RenderArgs),
    /// Phase I: design a block assembly for a word with a VLM (candidates, simulation feedback, rating, knockout), or offline by fitting blocks to a silhouette when no VLM is configured.
    Design(commands::design::DesignArgs),
    /// Design every object of a list (default: the 200-object benchmark) into one folder: resumable, sharded (--shard K/N), failures recorded.
    Batch(commands::batch::BatchArgs),
    /// The paper's evaluation over a batch folder: recognizability (Table I), constructability (Tables II/III), the report.
    Eval {
        #[command(subcommand)]
        command: commands::eval::EvalCommand,
    },
    /// Phase II: perturbation redesign for robust robot assembly (moves blocks that are too close, colliding or unstable nearby).
    Redesign(commands::redesign::RedesignArgs),
    /// Simulated construction trials under placement noise: % placed correct, % correct in end state, % full completion.
    Robustness(commands::robustness::RobustnessArgs),
    /// Phase III-a: detect the blocks on a tray in a top-down RGB-D frame (or print the block set seen).
    Perceive(commands::perceive::PerceiveArgs),
    /// Synthetic RGB-D frames of blocks on a tray, with ground truth (for trials and tests).
    Synth(commands::perceive::SynthArgs),
    /// Phase III-b: the robot plan for a design from the detected blocks (assignment, re-orientation, pick and place), checked for reach and collisions.
    Plan(commands::plan::PlanArgs),
    /// The URScript program of a plan (whole, or one segment between captures).
    Urscript(commands::urscript::UrscriptArgs),
    /// Build a design with the robot: on a UR controller (--robot HOST, a dry run unless --execute) or in the digital twin (--sim, trials with the tilt-plate reset).
    Assemble(commands::assemble::AssembleArgs),
    /// Export a design as glTF 2.0 (.glb or .gltf): one node per block, metres, Y up, one scene per build step.
    Export(commands::export::ExportArgs),
    /// Step-by-step build instructions: one image per step and a printable index.html with the parts list.
    Instructions(commands::instructions::InstructionsArgs),
    /// The local web viewer of a run folder: candidates, the chosen design in 3D with a build-step slider, redesign, robustness.
    Serve(commands::serve::ServeArgs),
    /// Block-set files: validate and list.
    Blockset {
        #[command(subcommand)]
        command: commands::blockset::BlocksetCommand,
    },
    /// Silhouettes of the offline designer: import an Iconify JSON set, list what a name finds, show one.
    Silhouettes {
        #[command(subcommand)]
        command: commands::silhouettes::SilhouettesCommand,
    },
}

impl Command {
    fn json(&self) -> bool {
        match self {
            Command::Check(a) => a.json,
            Command::Render(a) => a.json,
            Command::Redesign(a) => a.json,
            Command::Robustness(a) => a.json,
            Command::Design(a) => a.json,
            Command::Batch(a) => a.json,
            Command::Eval { command } => command.json(),
            Command::Perceive(a) => a.json,
            Command::Synth(a) => a.json,
            Command::Plan(a) => a.json,
            Command::Urscript(a) => a.json,
            Command::Assemble(a) => a.json,
            Command::Export(a) => a.json,
            Command::Instructions(a) => a.json,
            Command::Serve(_) => false,
            Command::Silhouettes { command } => command.json(),
            Command::Blockset { command } => match command {
                commands::blockset::BlocksetCommand::Validate { json, .. } => *json,
            },
        }
    }
}

fn main() {
    // Like other Unix tools, end quietly when the reader of our output goes away
    // (`bloxnet check --json d.json | head`) instead of panicking on a broken pipe.
    #[cfg(unix)]
    #[allow(unsafe_code)]
    // SAFETY: restoring a signal's default disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let json = cli.command.json();
    let result: Result<i32, CliError> = match &cli.command {
        Command::Check(a) => commands::check::run(a),
        Command::Render(a) => commands::render::run(a),
        Command::Redesign(a) => commands::redesign::run(a),
        Command::Robustness(a) => commands::robustness::run(a),
        Command::Design(a) => commands::design::run(a),
        Command::Batch(a) => commands::batch::run(a),
        Command::Eval { command } => commands::eval::run(command),
        Command::Perceive(a) => commands::perceive::run(a),
        Command::Synth(a) => commands::perceive::run_synth(a),
        Command::Plan(a) => commands::plan::run(a),
        Command::Urscript(a) => commands::urscript::run(a),
        // --sim: trials in the digital twin; otherwise a UR controller.
        Command::Assemble(a) if a.sim => commands::assemble_sim::run(a),
        Command::Assemble(a) => commands::assemble::run(a),
        Command::Export(a) => commands::export::run(a),
        Command::Instructions(a) => commands::instructions::run(a),
        Command::Serve(a) => commands::serve::run(a),
        Command::Blockset { command } => commands::blockset::run(command),
        Command::Silhouettes { command } => commands::silhouettes::run(command),
    };
    match result {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            if json {
                println!("{}", serde_json::to_string_pretty(&e.to_json()).unwrap());
            }
            eprintln!("error: {e}");
            std::process::exit(e.exit_code());
        }
    }
}
