//! A real camera for `bloxnet assemble --robot --capture-cmd CMD`: runs the user's
//! capture command (a RealSense script, a ROS 2 bridge, a replay of recorded
//! frames) with a time-out, reads the frame it wrote with `bloxnet perceive`'s
//! reader, perceives the tray, and, at the capture after re-orientation, checks the
//! frame against the plan before the rest is re-planned from it
//! ([`CameraHooks`], the driver's [`RunHooks`]).
//!
//! The command is split like a shell would (spaces; '...' and "..." quotes; `\`
//! escapes; nothing else: no pipes, variables or globs) and gets a fresh, empty
//! folder as its last argument, also exported as `BLOXNET_CAPTURE_DIR`. It must
//! write `rgb.png`, `depth.png` and `camera.json` there and exit 0 in time.

use crate::commands::perceive::read_frame_files;
use crate::commands::plan::Planner;
use crate::error::CliError;
use blox_core::BlockSet;
use blox_perception::{PerceptionParams, PerceptionReport, Tray, perceive};
use blox_robot::math::{MM_PER_M, Pose};
use blox_robot::plan::{Op, Plan, PlanBlock, StepKind};
use blox_robot::scene::type_extents;
use blox_robot::{Scene, Workcell};
use blox_ur::driver::RunHooks;
use blox_ur::rtde::RobotState;
use serde::Serialize;
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The files a capture command must write.
pub const FRAME_FILES: [&str; 3] = ["rgb.png", "depth.png", "camera.json"];
/// A detection stands for a block the plan expects within this horizontal distance.
pub const MATCH_DISTANCE_MM: f64 = 15.0;
/// ... and with its height (the vertical extent: which axis is up) within this.
pub const MATCH_HEIGHT_MM: f64 = 3.0;
/// Re-plans after which a plan that still needs the bracket is refused (as the twin).
const MAX_REPLANS: usize = 3;
/// The robot program waits at most 60 s for a capture's acknowledgement.
pub const MAX_TIMEOUT_S: f64 = 45.0;

/// The user's capture command, checked.
#[derive(Clone, Debug)]
pub struct CaptureCommand {
    pub argv: Vec<String>,
    pub timeout: Duration,
}

impl CaptureCommand {
    /// Splits `cmd` (see the module doc); a bad string or time-out is a usage error.
    pub fn parse(cmd: &str, timeout_s: f64) -> Result<CaptureCommand, CliError> {
        let argv = split_command(cmd).map_err(|e| {
            CliError::Usage(format!(
                "--capture-cmd {cmd:?}: {e} (allowed: a program and its arguments separated by spaces, \
with '...' or \"...\" quotes and \\ escapes; for pipes or variables use sh -c '...' capture)"
            ))
        })?;
        if !(timeout_s.is_finite() && timeout_s > 0.0 && timeout_s <= MAX_TIMEOUT_S) {
            return Err(CliError::Usage(format!(
                "--capture-timeout must be more than 0 and at most {MAX_TIMEOUT_S} s (the robot program \
waits 60 s for a capture), got {timeout_s}"
            )));
        }
        Ok(CaptureCommand {
            argv,
            timeout: Duration::from_secs_f64(timeout_s),
        })
    }
}

/// Shell-like word splitting: whitespace separates words; '...' is literal; in
/// "..." a backslash escapes `"` and `\`; outside quotes a backslash escapes any
/// character.
pub fn split_command(s: &str) -> Result<Vec<String>, String> {
    let mut words = Vec::new();
    let mut word: Option<String> = None;
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        match c {
            c if c.is_whitespace() => {
                if let Some(w) = word.take() {
                    words.push(w);
                }
            }
            '\'' => {
                let w = word.get_or_insert_with(String::new);
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(c) => w.push(c),
                        None => return Err("a ' quote is not closed".into()),
                    }
                }
            }
            '"' => {
                let w = word.get_or_insert_with(String::new);
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => match chars.next() {
                            Some(c @ ('"' | '\\')) => w.push(c),
                            Some(c) => {
                                w.push('\\');
                                w.push(c);
                            }
                            None => return Err("a \" quote is not closed".into()),
                        },
                        Some(c) => w.push(c),
                        None => return Err("a \" quote is not closed".into()),
                    }
                }
            }
            '\\' => match chars.next() {
                Some(c) => word.get_or_insert_with(String::new).push(c),
                None => return Err("it ends with a lone \\".into()),
            },
            c => word.get_or_insert_with(String::new).push(c),
        }
    }
    words.extend(word);
    if words.is_empty() {
        return Err("no command given".into());
    }
    Ok(words)
}

/// `argv` as one shell line (words quoted where needed), to show or paste back.
pub fn shell_line(argv: &[String]) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_./,:=@%+-".contains(c);
    argv.iter()
        .map(|a| {
            if !a.is_empty() && a.chars().all(plain) {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// One capture, for the report and `--json`.
#[derive(Clone, Debug, Serialize)]
pub struct CaptureRecord {
    pub index: usize,
    /// The plan step the robot waited at; `None`: before the run.
    pub step: Option<usize>,
    pub dir: PathBuf,
    /// The command wrote a frame and it was perceived.
    pub ok: bool,
    pub detections: usize,
    pub warnings: Vec<String>,
    /// The frame against the plan: "matches the plan", or what disagrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub check: Option<String>,
    /// Steps of the plan made from this frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan_steps: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    pub elapsed_s: f64,
}

/// What a capture gave.
pub struct Captured {
    pub dir: PathBuf,
    pub report: PerceptionReport,
    pub scene: Scene,
}

/// The camera: runs the command into `root/000`, `root/001`, ... (the layout
/// `scripts/replay-capture.sh` replays) and perceives each frame.
pub struct Camera<'a> {
    cmd: CaptureCommand,
    root: PathBuf,
    /// The frames stay after the run (`--out`), so messages may point at them.
    kept: bool,
    /// Used when camera.json has no `tray`: the workcell's.
    tray: Tray,
    set: &'a BlockSet,
    pub records: Vec<CaptureRecord>,
}

impl<'a> Camera<'a> {
    pub fn new(
        cmd: CaptureCommand,
        root: PathBuf,
        kept: bool,
        w: &Workcell,
        set: &'a BlockSet,
    ) -> Camera<'a> {
        let tray = w.perception_tray();
        Camera {
            cmd,
            root,
            kept,
            tray,
            set,
            records: Vec::new(),
        }
    }

    /// Takes and perceives a frame (at plan step `step`, robot in `state`, if known);
    /// the error says which capture failed and why. Every capture is recorded.
    pub fn capture(
        &mut self,
        step: Option<usize>,
        state: Option<&RobotState>,
    ) -> Result<Captured, String> {
        let index = self.records.len();
        let t0 = Instant::now();
        let dir = self.root.join(format!("{index:03}"));
        let result = self.capture_into(&dir, index, step, state);
        let at = match step {
            Some(n) => format!("at step {n}"),
            None => "at the start".into(),
        };
        let mut record = CaptureRecord {
            index,
            step,
            dir: dir.clone(),
            ok: result.is_ok(),
            detections: 0,
            warnings: Vec::new(),
            check: None,
            plan_steps: None,
            error: None,
            elapsed_s: 0.0,
        };
        let out = match result {
            Ok(c) => {
                record.detections = c.report.detections.len();
                record.warnings = c.report.warnings.clone();
                Ok(c)
            }
            Err(e) => {
                let e = format!("capture {index} ({at}) failed: {e}");
                record.error = Some(e.clone());
                Err(e)
            }
        };
        record.elapsed_s = t0.elapsed().as_secs_f64();
        self.records.push(record);
        out
    }

    fn capture_into(
        &self,
        dir: &Path,
        index: usize,
        step: Option<usize>,
        state: Option<&RobotState>,
    ) -> Result<Captured, String> {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let mut env = vec![
            ("BLOXNET_CAPTURE_INDEX", index.to_string()),
            ("BLOXNET_CAPTURE_STEP", step.unwrap_or(0).to_string()),
        ];
        if let Some(st) = state {
            let list = |v: &[f64]| {
                v.iter()
                    .map(|x| format!("{x:.6}"))
                    .collect::<Vec<_>>()
                    .join(",")
            };
            env.push((
                "BLOXNET_ROBOT_JOINTS_DEG",
                list(&st.actual_q.map(f64::to_degrees)),
            ));
            env.push(("BLOXNET_ROBOT_TCP", list(&st.actual_tcp_pose)));
        }
        run_with_timeout(&self.cmd, dir, &env)?;
        let missing: Vec<&str> = FRAME_FILES
            .iter()
            .copied()
            .filter(|f| !dir.join(f).is_file())
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "`{}` exited 0 but did not write {} into {} (it must write {}){}",
                shell_line(&self.cmd.argv),
                missing.join(", "),
                dir.display(),
                FRAME_FILES.join(", "),
                log_tail(dir)
            ));
        }
        let (frame, camera, tray) = read_frame_files(
            &dir.join("rgb.png"),
            &dir.join("depth.png"),
            &dir.join("camera.json"),
            None,
            self.tray.clone(),
            None,
        )
        .map_err(|e| e.to_string())?;
        let report = perceive(
            &frame,
            &camera,
            &tray,
            Some(self.set),
            &PerceptionParams::default(),
        )
        .map_err(|e| format!("perception: {e}"))?;
        let scene = Scene::from_detections(&report.detections, self.set);
        write(
            &dir.join("perception.json"),
            &serde_json::to_string_pretty(&report).expect("serialises"),
        )?;
        write(
            &dir.join("scene.json"),
            &serde_json::to_string_pretty(&scene.to_value()).expect("serialises"),
        )?;
        Ok(Captured {
            dir: dir.to_path_buf(),
            report,
            scene,
        })
    }
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Runs the command with `dir` appended and exported, its output in
/// `dir/command.log`; a non-zero exit or running past the time-out is an error.
fn run_with_timeout(
    cmd: &CaptureCommand,
    dir: &Path,
    env: &[(&str, String)],
) -> Result<(), String> {
    let shown = shell_line(&cmd.argv);
    let log_path = dir.join("command.log");
    let log = File::create(&log_path)
        .map_err(|e| format!("cannot create {}: {e}", log_path.display()))?;
    let log2 = log
        .try_clone()
        .map_err(|e| format!("cannot share {}: {e}", log_path.display()))?;
    let mut command = Command::new(&cmd.argv[0]);
    command
        .args(&cmd.argv[1..])
        .arg(dir)
        .env("BLOXNET_CAPTURE_DIR", dir)
        .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log2)
        // Its own process group, so a time-out ends whatever it started too.
        .process_group(0);
    let mut child = command
        .spawn()
        .map_err(|e| format!("cannot start `{shown}`: {e}"))?;
    let deadline = Instant::now() + cmd.timeout;
    let status: ExitStatus = loop {
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) if Instant::now() >= deadline => {
                // SAFETY: a plain kill(2) of the process group this function started.
                #[allow(unsafe_code)]
                unsafe {
                    libc::kill(-(child.id() as i32), libc::SIGKILL);
                }
                let _ = child.wait();
                return Err(format!(
                    "`{shown}` did not finish within {} s (--capture-timeout) and was killed{}",
                    cmd.timeout.as_secs_f64(),
                    log_tail(dir)
                ));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => return Err(format!("waiting for `{shown}`: {e}")),
        }
    };
    if !status.success() {
        return Err(format!("`{shown}` failed ({status}){}", log_tail(dir)));
    }
    Ok(())
}

/// The last lines of the command's output, to put in an error.
fn log_tail(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("command.log")).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.is_empty() {
        return String::new();
    }
    let tail = &lines[lines.len().saturating_sub(6)..];
    format!("; its output ends:\n  | {}", tail.join("\n  | "))
}

/// A block the plan still needs at a capture, and where it expects it in the tray.
struct Expected<'p> {
    block: &'p PlanBlock,
    pose: Pose,
}

/// The blocks the plan still needs at the capture of `step`: each at its start
/// pose, moved by every release before the capture (re-orientations put blocks back
/// in the tray); blocks already placed in the structure are not in the tray.
fn expected_at(plan: &Plan, step: usize) -> Vec<Expected<'_>> {
    let mut pose: Vec<Pose> = plan.blocks.iter().map(|b| b.start.to_pose()).collect();
    let mut placed = vec![false; plan.blocks.len()];
    for s in plan.steps.iter().take_while(|s| s.n <= step) {
        for op in &s.ops {
            if let Op::Release { block, rest } = op
                && *block < plan.blocks.len()
            {
                pose[*block] = rest.to_pose();
                placed[*block] |= s.kind == StepKind::Place;
            }
        }
    }
    plan.blocks
        .iter()
        .enumerate()
        .filter(|(k, b)| b.design_index.is_some() && !placed[*k])
        .map(|(k, b)| Expected {
            block: b,
            pose: pose[k],
        })
        .collect()
}

/// The height of a resting block: its extent along the type axis nearest the
/// vertical (`up_z`: the world z part of the type's x, y, z axes; `extents_mm`
/// along them).
fn resting_height_mm(up_z: [f64; 3], extents_mm: [f64; 3]) -> f64 {
    let k = (0..3)
        .max_by(|&a, &b| up_z[a].abs().total_cmp(&up_z[b].abs()))
        .expect("three axes");
    extents_mm[k]
}

/// Checks that every block the plan still needs at the capture of `step` is seen
/// where the plan expects it (same type, within [`MATCH_DISTANCE_MM`] horizontally,
/// as tall within [`MATCH_HEIGHT_MM`]); the error names each block that is not, and
/// what the frame shows instead.
pub fn check_frame(plan: &Plan, step: usize, scene: &Scene, set: &BlockSet) -> Result<(), String> {
    let seen_height = |s: &blox_robot::SceneBlock| {
        set.get(&s.type_name).map(|t| {
            let r = s.rotation();
            let ext = (type_extents(t) * MM_PER_M).to_array();
            resting_height_mm([r.x_axis.z, r.y_axis.z, r.z_axis.z], ext)
        })
    };
    let mut used = vec![false; scene.blocks.len()];
    let mut problems = Vec::new();
    for e in expected_at(plan, step) {
        let b = e.block;
        let r = &e.pose.rot;
        let want_h = resting_height_mm([r.x_axis.z, r.y_axis.z, r.z_axis.z], b.extents_mm);
        let want = e.pose.pos * MM_PER_M;
        // Unused detections of the type, nearest first.
        let mut cands: Vec<(usize, f64, f64)> = scene
            .blocks
            .iter()
            .enumerate()
            .filter(|(k, s)| !used[*k] && s.type_name == b.type_name)
            .filter_map(|(k, s)| {
                let d = (s.position_mm[0] - want.x).hypot(s.position_mm[1] - want.y);
                Some((k, d, seen_height(s)?))
            })
            .collect();
        cands.sort_by(|a, b| a.1.total_cmp(&b.1));
        if let Some(&(k, _, _)) = cands
            .iter()
            .find(|(_, d, h)| *d <= MATCH_DISTANCE_MM && (h - want_h).abs() <= MATCH_HEIGHT_MM)
        {
            used[k] = true;
            continue;
        }
        let what = format!(
            "block {:?} (design block {}, a {}, expected {:.0} mm tall at ({:.0}, {:.0}) mm)",
            b.design_name.as_deref().unwrap_or("?"),
            b.design_index.map_or(0, |i| i + 1),
            b.type_name,
            want_h,
            want.x,
            want.y
        );
        problems.push(match cands.first() {
            Some(&(k, d, h)) => {
                let s = &scene.blocks[k];
                format!(
                    "{what} is not there: the nearest {} seen is detection {} at ({:.0}, {:.0}) mm, {h:.0} mm tall, {d:.0} mm away",
                    b.type_name, s.id, s.position_mm[0], s.position_mm[1]
                )
            }
            None if scene.blocks.iter().any(|s| s.type_name == b.type_name) => format!(
                "{what} is missing: every {} seen stands for another block",
                b.type_name
            ),
            None => format!("{what} is missing: no {} is in the frame", b.type_name),
        });
    }
    if problems.is_empty() {
        return Ok(());
    }
    let mut seen: Vec<String> = scene
        .blocks
        .iter()
        .map(|s| {
            format!(
                "detection {} ({}) at ({:.0}, {:.0}) mm",
                s.id, s.type_name, s.position_mm[0], s.position_mm[1]
            )
        })
        .collect();
    seen.extend(scene.notes.iter().cloned());
    if seen.is_empty() {
        seen.push("no block".into());
    }
    Err(format!(
        "the frame disagrees with the plan, so nothing is picked: {}. Seen: {}. (A block counts as found \
when a detection of its type is within {MATCH_DISTANCE_MM} mm of where the plan expects it and as tall within \
{MATCH_HEIGHT_MM} mm.)",
        problems.join("; "),
        seen.join(", ")
    ))
}

/// The driver's hooks with a camera: at every capture, take a frame, check it
/// against the plan, and re-plan the rest from it starting at the robot's joints;
/// any failure ends the run there (the robot waits at the capture pose).
pub struct CameraHooks<'a, 'c> {
    pub camera: &'a mut Camera<'c>,
    pub planner: &'a Planner,
    /// The plan the robot is running (replaced by every re-plan).
    pub current: Plan,
    pub replans: usize,
    pub stop: Option<String>,
}

impl RunHooks for CameraHooks<'_, '_> {
    fn capture(&mut self, step: usize, state: &RobotState) -> Option<Plan> {
        let captured = match self.camera.capture(Some(step), Some(state)) {
            Ok(c) => c,
            Err(e) => {
                self.stop = Some(e);
                return None;
            }
        };
        let record = self.camera.records.last_mut().expect("just recorded");
        if let Err(e) = check_frame(&self.current, step, &captured.scene, self.planner.set()) {
            record.check = Some(e.clone());
            let frame = if self.camera.kept {
                format!(" (frame in {})", captured.dir.display())
            } else {
                String::new()
            };
            self.stop = Some(format!(
                "capture {} at step {step}{frame}: {e}",
                record.index
            ));
            return None;
        }
        record.check = Some("matches the plan".into());
        let plan = match self
            .planner
            .plan(&captured.scene, Some(state.actual_q), false)
            .map(|(p, _)| p)
        {
            Ok(p) => p,
            Err(e) => {
                self.stop = Some(format!(
                    "re-planning from capture {} at step {step} was refused: {e}",
                    record.index
                ));
                return None;
            }
        };
        self.replans += 1;
        if self.replans >= MAX_REPLANS && plan.count(StepKind::BracketPlace) > 0 {
            self.stop = Some(format!(
                "re-orientation did not converge: after {} captures the plan still needs the bracket",
                self.replans
            ));
            return None;
        }
        record.plan_steps = Some(plan.steps.len());
        if let Err(e) = write(&captured.dir.join("plan.json"), &plan.to_json_pretty()) {
            self.stop = Some(e);
            return None;
        }
        self.current = plan.clone();
        Some(plan)
    }

    fn stop_reason(&mut self) -> Option<String> {
        self.stop.clone()
    }
}
