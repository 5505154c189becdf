//! `bloxnet assemble`: build a design with the robot, for real (`--robot HOST`,
//! a dry run unless `--execute`; the blocks from `--scene` or from a camera,
//! `--capture-cmd`, see [`crate::commands::capture`]) or in the digital twin
//! (`--sim`, trials with the tilt-plate reset and the paper's Table II/III metrics).

use crate::commands::capture::{
    Camera, CameraHooks, CaptureCommand, FRAME_FILES, MATCH_DISTANCE_MM, MATCH_HEIGHT_MM,
    shell_line,
};
use crate::commands::plan::{Planner, workcell};
use crate::error::CliError;
use crate::load;
use blox_robot::{Scene, StepKind};
use blox_ur::driver::{DriverConfig, Endpoints, Mode, NoHooks, RunReport, resume_run, run_plan};
use blox_ur::state::{StateReport, plan_hash};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The long help's robot part: the camera protocol, the run folder, exit codes.
fn robot_help() -> String {
    format!(
        "With --robot, the blocks come from --scene or from a camera (--capture-cmd).

--capture-cmd CMD is split like a shell would (spaces, '...' and \"...\" quotes, \\ escapes; no \
pipes or variables: for those use sh -c '...' capture) and run with a fresh, empty folder appended \
as its last argument. The same folder is exported as BLOXNET_CAPTURE_DIR, with \
BLOXNET_CAPTURE_INDEX (0, 1, ...), BLOXNET_CAPTURE_STEP (the plan step the robot waits at; 0 at \
the start) and, at captures during the run, BLOXNET_ROBOT_JOINTS_DEG (six numbers) and \
BLOXNET_ROBOT_TCP (x,y,z in m, rx,ry,rz in rad, base frame). Within --capture-timeout it must \
write these files there and exit 0:
- rgb.png: a colour PNG;
- depth.png: a 16-bit grayscale PNG of the camera's size, z-depth along the optical axis in mm \
times depth_units_per_mm (default 1), 0 = no data;
- camera.json: the camera file of bloxnet perceive: fx, fy, cx, cy, width, height and pose (camera \
to world, OpenCV axes, mm: {{\"position_mm\": [x, y, z], \"quaternion\": {{\"w\", \"x\", \"y\", \
\"z\"}}}} or {{\"matrix\": 4x4 rows}}); optional depth_units_per_mm and tray (default: the \
workcell's tray).

The run captures at the start (unless --scene is given) and plans from what it sees; after every \
re-orientation it captures again. If a block the plan still needs is not seen where the plan \
expects it (a detection of its type within {dist} mm, as tall within {height} mm), the run stops \
there, before anything is picked, and names the block; otherwise the rest is re-planned from the \
new frame, starting at the robot's joints. A capture that fails (non-zero exit, time-out, a \
missing or unreadable file) stops the run too. With --out DIR the run leaves inputs/, \
command.txt, plan.json, report.json, report.txt and every capture in captures/NNN/ ({files}, \
command.log with the command's output, perception.json, scene.json, plan.json of the re-plan); \
`bash scripts/replay-capture.sh DIR/captures` replays them.

An executed run also leaves state.json in --out DIR: the state report (format bloxnet-robot-state/1, see docs/robot.md): how the run ended, the steps complete, the blocks placed (the last one too), the block on the cup, the robot's last state, the step a resume continues at, and the plan's hash. After a fault, --resume DIR/state.json with the same design, --scene, workcell and block set continues with a new program for the steps left, after a safe approach from where the robot is (straight up, then to where the last complete step ended); blocks already placed are never placed again. It is refused, before anything is sent, for a report of another plan, a complete build, a report the driver is not sure of (the RTDE stream was lost: check the cell and correct the report), or a vacuum that does not match what the report says was on the cup.

Exit codes: 0 the run completed (or a dry run); 1 the plan was refused, or the run failed or was \
stopped (a capture failed or disagreed with the plan): the message says why; 2 bad input.",
        dist = MATCH_DISTANCE_MM,
        height = MATCH_HEIGHT_MM,
        files = FRAME_FILES.join(", "),
    )
}

#[derive(clap::Args)]
#[command(after_long_help = robot_help())]
pub struct AssembleArgs {
    /// Design JSON: the official VLM list, or {"name", "blocks": [...]}.
    pub design: PathBuf,
    /// Run trials in the digital twin (physics, perception of synthetic frames, reset).
    #[arg(long, conflicts_with = "robot")]
    pub sim: bool,
    /// With --sim: exit 1 when fewer than PCT % of the trials complete.
    #[arg(long, value_name = "PCT", requires = "sim")]
    pub require: Option<f64>,
    /// Host name or address of a UR controller (dry run unless --execute).
    #[arg(long)]
    pub robot: Option<String>,
    /// Really move the robot: send the programs and follow them.
    #[arg(long, requires = "robot")]
    pub execute: bool,
    /// Detected blocks for --robot: {"blocks": [...]} or a `bloxnet perceive --json` report
    /// (optional with --capture-cmd: then the first frame is used).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// A camera for --robot: a command that writes rgb.png, depth.png and camera.json
    /// into the folder given as its last argument (and as BLOXNET_CAPTURE_DIR); run at
    /// the start and after every re-orientation (see --help).
    #[arg(long, value_name = "CMD", requires = "robot")]
    pub capture_cmd: Option<String>,
    /// Seconds the capture command may take (at most 45: the robot program waits 60 s
    /// at a capture).
    #[arg(long, value_name = "S", default_value_t = 20.0)]
    pub capture_timeout: f64,
    /// Continue a run that stopped (a fault) from its state report (state.json of its
    /// --out folder): the same design, --scene, workcell and block set; only the steps
    /// left run, placed blocks are never placed again (see --help).
    #[arg(
        long,
        value_name = "REPORT",
        requires = "robot",
        conflicts_with = "capture_cmd"
    )]
    pub resume: Option<PathBuf>,
    /// Run folder for --robot (new or empty): the inputs, plan.json, every capture
    /// (captures/NNN/), report.json and (executed) state.json, the state report.
    #[arg(long, value_name = "DIR", requires = "robot")]
    pub out: Option<PathBuf>,
    /// Controller ports SECONDARY,RTDE,DASHBOARD (default 30002,30004,29999).
    #[arg(long, value_delimiter = ',')]
    pub ports: Option<Vec<u16>>,
    /// RTDE output frequency (Hz) while following the robot.
    #[arg(long, default_value_t = 125.0)]
    pub frequency: f64,
    /// Number of simulated trials.
    #[arg(long, default_value_t = 10)]
    pub trials: u32,
    /// Seed of every random choice of the trials (noise, reset, perception).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Build the design as given, without Phase II perturbation redesign.
    #[arg(long)]
    pub no_redesign: bool,
    /// Start every trial with the blocks singulated in their final stable pose (no
    /// reset, no re-orientation), as in the paper's Table III.
    #[arg(long)]
    pub singulated: bool,
    /// Standard deviation of the placement error (mm) and of the yaw error (deg).
    #[arg(long, default_value_t = blox_twin::TwinParams::DEFAULT_PLACE_SIGMA_MM)]
    pub place_sigma_mm: f64,
    #[arg(long, default_value_t = blox_twin::TwinParams::DEFAULT_YAW_SIGMA_DEG)]
    pub yaw_sigma_deg: f64,
    /// Workcell JSON; default: the built-in one.
    #[arg(long)]
    pub workcell: Option<PathBuf>,
    /// Block-set JSON (official format); default: the paper's printed blocks.
    #[arg(long)]
    pub blockset: Option<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// Removes a temporary capture folder when the run ends (no --out given).
struct RemoveOnDrop(PathBuf);
impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn endpoints(host: &str, ports: Option<&[u16]>) -> Result<Endpoints, CliError> {
    let Some(p) = ports else {
        return Ok(Endpoints::for_host(host));
    };
    if p.len() != 3 {
        return Err(CliError::Usage(format!(
            "--ports takes three ports SECONDARY,RTDE,DASHBOARD (e.g. 30002,30004,29999), got {}",
            p.len()
        )));
    }
    Ok(Endpoints {
        secondary: format!("{host}:{}", p[0]),
        rtde: format!("{host}:{}", p[1]),
        dashboard: format!("{host}:{}", p[2]),
    })
}

/// Creates the run folder (it must be new or empty, so runs never mix) and copies the
/// inputs and the command line into it.
fn prepare_out(dir: &Path, args: &AssembleArgs) -> Result<(), CliError> {
    if dir.exists() {
        let empty = std::fs::read_dir(dir)
            .map_err(|e| CliError::Usage(format!("--out {}: {e}", dir.display())))?
            .next()
            .is_none();
        if !empty {
            return Err(CliError::Usage(format!(
                "--out {} is not empty (allowed: a new or empty folder, so the files of two runs never mix)",
                dir.display()
            )));
        }
    }
    let inputs = dir.join("inputs");
    std::fs::create_dir_all(&inputs).map_err(|e| CliError::write(&inputs, e))?;
    for (file, name) in [
        (Some(&args.design), "design.json"),
        (args.scene.as_ref(), "scene.json"),
        (args.workcell.as_ref(), "workcell.json"),
        (args.blockset.as_ref(), "blockset.json"),
    ] {
        if let Some(f) = file {
            let to = inputs.join(name);
            std::fs::copy(f, &to).map_err(|e| CliError::write(&to, e))?;
        }
    }
    let argv: Vec<String> = std::env::args().collect();
    write_file(
        &dir.join("command.txt"),
        &format!("{}\n", shell_line(&argv)),
    )
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text).map_err(|e| CliError::write(path, e))
}

/// On a controller (`--robot`). `main` sends `--sim` to `assemble_sim`, which reads
/// these arguments, so this module never calls it back.
pub fn run(args: &AssembleArgs) -> Result<i32, CliError> {
    let Some(host) = &args.robot else {
        return Err(CliError::Usage(
            "say where to assemble: --sim (digital twin) or --robot HOST (a UR controller)".into(),
        ));
    };
    let no_blocks = || {
        CliError::Usage(
            "--robot needs the blocks on the tray: --scene SCENE.json (detected blocks) or \
--capture-cmd CMD (a camera)"
                .into(),
        )
    };
    if args.scene.is_none() && args.capture_cmd.is_none() {
        return Err(no_blocks());
    }
    let set = load::blockset(args.blockset.as_deref())?;
    let w = workcell(args.workcell.as_deref())?;
    let capture = args
        .capture_cmd
        .as_deref()
        .map(|c| CaptureCommand::parse(c, args.capture_timeout))
        .transpose()?;
    let mut cfg = DriverConfig::new(endpoints(host, args.ports.as_deref())?);
    cfg.frequency_hz = args.frequency;
    cfg.connect_timeout = Duration::from_secs(2);
    let planner = Planner::new(&args.design, &set, &w)?;
    let given_scene = args
        .scene
        .as_deref()
        .map(|p| Scene::from_file(p, &set))
        .transpose()?;
    let previous = args
        .resume
        .as_deref()
        .map(StateReport::from_file)
        .transpose()?;
    // Only now, with every input checked, is anything written.
    if let Some(o) = &args.out {
        prepare_out(o, args)?;
    }
    let mut _remove_temp = None;
    let mut camera = match capture {
        Some(c) => {
            let root = match &args.out {
                Some(o) => o.join("captures"),
                None => {
                    let t = std::env::temp_dir().join(format!(
                        "bloxnet-captures-{}-{}",
                        std::process::id(),
                        std::time::SystemTime::now()
                            .duration_since(std::time::UNIX_EPOCH)
                            .map_or(0, |d| d.as_nanos())
                    ));
                    _remove_temp = Some(RemoveOnDrop(t.clone()));
                    t
                }
            };
            // Absolute, so the command may change its working folder.
            let root = std::path::absolute(&root).unwrap_or(root);
            Some(Camera::new(c, root, args.out.is_some(), &w, &set))
        }
        None => None,
    };
    let mut out = Output {
        args,
        json: json!({"design": args.design, "host": host, "out": args.out}),
        head: String::new(),
        tail: String::new(),
        error: false,
    };
    let scene = match (given_scene, camera.as_mut()) {
        (Some(s), _) => s,
        (None, Some(cam)) => match cam.capture(None, None) {
            Ok(c) => c.scene,
            Err(e) => {
                out.json["ok"] = json!(false);
                out.json["error"] = json!(e);
                out.tail = format!("error: {e}\n");
                out.error = true;
                return out.finish(camera.as_ref(), 1);
            }
        },
        (None, None) => return Err(no_blocks()),
    };
    let plan = match planner.plan(&scene, None, false).map(|(p, _)| p) {
        Ok(p) => p,
        Err(reason) => {
            out.json["ok"] = json!(false);
            out.json["refused"] = json!(reason.to_string());
            out.tail = format!("{}: REFUSED: {reason}\n", args.design.display());
            return out.finish(camera.as_ref(), 1);
        }
    };
    if let Some(r) = camera.as_mut().and_then(|c| c.records.last_mut()) {
        r.plan_steps = Some(plan.steps.len());
    }
    if let (Some(prev), Some(path)) = (&previous, &args.resume) {
        check_resumable(prev, path, &plan)?;
    }
    if let Some(o) = &args.out {
        write_file(&o.join("plan.json"), &plan.to_json_pretty())?;
    }
    let mode = if args.execute {
        Mode::Execute
    } else {
        Mode::DryRun
    };
    let report = match (camera.as_mut(), &previous) {
        (_, Some(prev)) => resume_run(&cfg, &plan, prev, mode, &mut NoHooks),
        (Some(cam), None) => {
            let mut hooks = CameraHooks {
                camera: cam,
                planner: &planner,
                current: plan.clone(),
                replans: 0,
                stop: None,
            };
            run_plan(&cfg, &plan, mode, &mut hooks)
        }
        (None, None) => run_plan(&cfg, &plan, mode, &mut NoHooks),
    };
    out.head = format!(
        "{}: {} steps on {host} ({})\n",
        args.design.display(),
        plan.steps.len(),
        if args.execute { "execute" } else { "dry run" }
    );
    if camera.is_none() && plan.count(StepKind::Perceive) > 0 {
        out.head.push_str(
            "note: no camera is connected to this command (--capture-cmd): after re-orientation the predicted block poses are used\n",
        );
    }
    if camera.is_some() && !args.execute && plan.count(StepKind::Perceive) > 0 {
        out.head
            .push_str("note: the captures after re-orientation happen only with --execute\n");
    }
    out.tail = report.describe();
    let state = write_state(args, &report, previous.as_ref())?;
    let code = if report.outcome.ok() { 0 } else { 1 };
    let mut v = serde_json::to_value(&report).expect("the report serialises");
    if let Some(st) = state {
        v["state"] = serde_json::to_value(st).expect("the state report serialises");
    }
    if let (Value::Object(m), Value::Object(extra)) = (&mut v, out.json.take()) {
        m.insert("ok".into(), json!(report.outcome.ok()));
        m.insert("plan_steps".into(), json!(plan.steps.len()));
        m.extend(extra);
    }
    out.json = v;
    out.finish(camera.as_ref(), code)
}

/// A state report that cannot continue this plan is bad input (exit 2): checked
/// before anything is sent. (The robot's side, the vacuum and the approach, is
/// checked by the driver once it sees the robot.)
fn check_resumable(
    prev: &StateReport,
    path: &Path,
    plan: &blox_robot::Plan,
) -> Result<(), CliError> {
    let hash = plan_hash(plan);
    if prev.plan_hash != hash {
        return Err(CliError::Usage(format!(
            "--resume {}: the report was written for another plan (plan_hash {}, this plan {hash}): give the design, --scene, --workcell and --blockset of that run",
            path.display(),
            prev.plan_hash
        )));
    }
    if prev.complete {
        return Err(CliError::Usage(format!(
            "--resume {}: the report says the build is complete ({} block(s) placed): nothing is left to do",
            path.display(),
            prev.placed.len()
        )));
    }
    Ok(())
}

/// After an executed run with --out: state.json, the state report a later
/// --resume reads (it carries on the placed blocks of the report this run resumed).
fn write_state(
    args: &AssembleArgs,
    report: &RunReport,
    previous: Option<&StateReport>,
) -> Result<Option<StateReport>, CliError> {
    if report.mode != Mode::Execute || report.programs.is_empty() {
        return Ok(None);
    }
    let state = StateReport::from_run(report, previous);
    if let Some(o) = &args.out {
        write_file(
            &o.join("state.json"),
            &format!("{}\n", state.to_json_pretty()),
        )?;
    }
    Ok(Some(state))
}

/// What a `--robot` run prints and leaves in its folder: the summary's first lines
/// (`head`), the captures, then the rest (`tail`).
struct Output<'a> {
    args: &'a AssembleArgs,
    json: Value,
    head: String,
    tail: String,
    /// The command could not run (a failed first capture): the text goes to stderr.
    error: bool,
}

impl Output<'_> {
    /// Adds the captures, prints (JSON or text), writes report.json / report.txt
    /// into the run folder, and gives the exit code back.
    fn finish(mut self, camera: Option<&Camera>, code: i32) -> Result<i32, CliError> {
        let records = camera.map(|c| c.records.as_slice()).unwrap_or_default();
        self.json["captures"] = json!(records.len());
        self.json["capture_log"] = json!(records);
        let mut text = self.head.clone();
        if camera.is_some() {
            let kept = match &self.args.out {
                Some(o) => format!("frames in {}", o.join("captures").display()),
                None => "frames not kept: pass --out DIR to keep them".into(),
            };
            text.push_str(&format!(
                "camera: `{}`, {} capture(s) ({kept})\n",
                self.args.capture_cmd.as_deref().unwrap_or(""),
                records.len()
            ));
            for r in records {
                let at = r
                    .step
                    .map_or("at the start".to_string(), |n| format!("at step {n}"));
                let what = match (&r.error, &r.check) {
                    (Some(_), _) => "failed".to_string(),
                    (None, Some(c)) if c.len() > 80 => {
                        format!("{} block(s) seen; disagrees with the plan", r.detections)
                    }
                    (None, Some(c)) => format!("{} block(s) seen; {c}", r.detections),
                    (None, None) => format!("{} block(s) seen", r.detections),
                };
                let plan = r
                    .plan_steps
                    .map_or(String::new(), |n| format!("; plan of {n} steps"));
                text.push_str(&format!("  capture {} {at}: {what}{plan}\n", r.index));
            }
        }
        text.push_str(&self.tail);
        let json_text = serde_json::to_string_pretty(&self.json).expect("serialises");
        if let Some(o) = &self.args.out {
            write_file(&o.join("report.json"), &format!("{json_text}\n"))?;
            write_file(&o.join("report.txt"), &text)?;
        }
        if self.args.json {
            println!("{json_text}");
            if self.error {
                // As main does for errors: the reason on stderr too.
                eprint!("{}", self.tail);
            }
        } else if self.error {
            eprint!("{text}");
        } else {
            print!("{text}");
        }
        Ok(code)
    }
}
