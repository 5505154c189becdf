//! The UR driver: runs a plan on a real controller (or the loopback one).
//!
//! Safety model: a **dry run is the default**. It generates and checks every
//! program and, if it can reach the controller, only reads: dashboard queries and
//! one RTDE data package (where the robot is, its modes). Nothing is sent to the
//! secondary interface and no dashboard command changes anything. **Execute**
//! (an explicit choice) first refuses unless the robot is RUNNING, its safety
//! mode NORMAL and (e-Series) in remote control; then it follows the robot through
//! RTDE at `frequency_hz` while each program segment runs, acknowledges captures,
//! and ends the run on the first sign of trouble: a protective or any other safety
//! stop, a program that reports a failure (no contact in a guarded descent), a
//! program that stops early or does not start, a lost connection (no RTDE data
//! for `data_timeout`), a segment taking longer than `program_timeout`, or a
//! capture hook that says stop (the new frame disagrees with the plan), an RTDE
//! stream that stalls (the connection open, no data). On every abnormal end it
//! sends the dashboard `stop` (best effort) so a paused program cannot be resumed
//! by accident, and it never clears a stop, never issues `play` and never sends a
//! program twice. The report says what happened, the last step, the steps
//! complete and the blocks placed ([`crate::state::Progress`]), which programs
//! were sent, and the last robot state; [`resume_run`] continues a run from its
//! state report with a new program for the rest.

use crate::dashboard::{self, Dashboard};
use crate::rtde::{self, Incoming, RobotState, RtdeClient, RtdeError, Value};
use crate::state::{Placed, Progress, StateReport, plan_hash, resumed_plan};
use blox_robot::plan::Plan;
use blox_robot::script_check::validate_script;
use blox_robot::urscript::{self, STATUS_CAPTURE, STATUS_DONE, STATUS_RUNNING};
use serde::Serialize;
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

/// Where the controller's three interfaces are.
#[derive(Clone, Debug, PartialEq)]
pub struct Endpoints {
    pub secondary: String,
    pub rtde: String,
    pub dashboard: String,
}

impl Endpoints {
    /// The standard ports of a UR controller at `host`.
    pub fn for_host(host: &str) -> Endpoints {
        Endpoints {
            secondary: format!("{host}:{}", dashboard::SECONDARY_PORT),
            rtde: format!("{host}:{}", rtde::DEFAULT_PORT),
            dashboard: format!("{host}:{}", dashboard::DEFAULT_PORT),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct DriverConfig {
    pub endpoints: Endpoints,
    pub connect_timeout: Duration,
    /// No RTDE package for this long means the connection is lost.
    pub data_timeout: Duration,
    pub frequency_hz: f64,
    /// A sent program must show that it runs within this.
    pub start_timeout: Duration,
    /// Longest a program segment may run.
    pub program_timeout: Duration,
}

impl DriverConfig {
    pub fn new(endpoints: Endpoints) -> DriverConfig {
        DriverConfig {
            endpoints,
            connect_timeout: Duration::from_secs(2),
            data_timeout: Duration::from_millis(500),
            frequency_hz: 125.0,
            start_timeout: Duration::from_secs(5),
            program_timeout: Duration::from_secs(1800),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    DryRun,
    Execute,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// Nothing was sent.
    DryRun,
    Completed,
    /// Pre-flight said no; nothing was sent.
    Refused {
        reason: String,
    },
    ProtectiveStop,
    /// Another safety stop (emergency stop, safeguard stop, fault, ...).
    SafetyStop {
        safety_mode: String,
    },
    /// The program reported a failure or stopped before its end.
    ProgramFailed {
        reason: String,
    },
    ProgramNotStarted {
        reason: String,
    },
    ConnectionLost {
        reason: String,
    },
    /// The RTDE connection stayed open but no data package came for `silent_ms`
    /// (the limit is `limit_ms`, [`DriverConfig::data_timeout`]).
    RtdeStalled {
        silent_ms: u64,
        limit_ms: u64,
    },
    Timeout,
    /// The host ended the run at a capture ([`RunHooks::stop_reason`]), e.g. the new
    /// frame disagrees with the plan.
    Stopped {
        reason: String,
    },
}

impl Outcome {
    pub fn ok(&self) -> bool {
        matches!(self, Outcome::DryRun | Outcome::Completed)
    }
}

/// One program sent to the secondary interface.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SentProgram {
    /// 1-based, in the plan in force when it was sent.
    pub segment: usize,
    pub first_step: usize,
    pub last_step: usize,
    pub lines: usize,
}

/// What happened, for a person and for `--json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    pub mode: Mode,
    #[serde(flatten)]
    pub outcome: Outcome,
    /// [`plan_hash`] of the plan in force at the end (the given one, or the last
    /// re-plan at a capture).
    pub plan_hash: String,
    pub design_name: Option<String>,
    pub steps_total: usize,
    /// The step this run began at (1, or where a resume continued).
    pub first_step: usize,
    /// Last step number the robot announced.
    pub last_step: Option<usize>,
    pub last_step_text: Option<String>,
    /// Steps up to this one ran to their end (0: none).
    pub completed_step: usize,
    /// Blocks this run put into the structure, in order.
    pub placed: Vec<Placed>,
    /// The block on the cup when the run ended.
    pub holding: Option<usize>,
    /// Where a resume would continue (`None`: nothing left).
    pub resume_step: Option<usize>,
    /// The RTDE stream was lost or stalled: the robot ran this long (ms) after the
    /// last package before the stop, unseen, so the progress is a lower bound.
    pub unseen_ms: Option<u64>,
    pub controller_version: Option<[u32; 4]>,
    pub last_state: Option<RobotState>,
    pub programs_sent: usize,
    /// Each program sent, once, in order.
    pub programs: Vec<SentProgram>,
    /// Sizes (lines) of the programs generated.
    pub program_lines: Vec<usize>,
    pub data_packages: usize,
    pub captures_acknowledged: Vec<usize>,
    pub controller_messages: Vec<String>,
    pub dashboard: Vec<(String, String)>,
    pub notes: Vec<String>,
    pub elapsed_s: f64,
}

impl RunReport {
    /// The state report: outcome, where it stopped, the robot's last state.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let what = match &self.outcome {
            Outcome::DryRun => "DRY RUN: nothing was sent to the robot (pass --execute to run)".to_owned(),
            Outcome::Completed => "COMPLETED: every program ran to its end".to_owned(),
            Outcome::Refused { reason } => format!("REFUSED before sending anything: {reason}"),
            Outcome::ProtectiveStop => "PROTECTIVE STOP: the run ended; clear the stop at the pendant and check the cell before running again (the driver does not resume)".to_owned(),
            Outcome::SafetyStop { safety_mode } => format!("SAFETY STOP ({safety_mode}): the run ended; the driver does not resume"),
            Outcome::ProgramFailed { reason } => format!("PROGRAM FAILED: {reason}"),
            Outcome::ProgramNotStarted { reason } => format!("PROGRAM DID NOT START: {reason}"),
            Outcome::ConnectionLost { reason } => format!("CONNECTION LOST: {reason}; a stop was requested on the dashboard (the robot program may still be running if that failed)"),
            Outcome::RtdeStalled { silent_ms, limit_ms } => format!("RTDE STALLED: no data package for {silent_ms} ms (limit {limit_ms} ms) while the connection stayed open; a stop was requested on the dashboard"),
            Outcome::Timeout => "TIMEOUT: a program ran longer than allowed and was stopped".to_owned(),
            Outcome::Stopped { reason } => format!("STOPPED at a capture, before acknowledging it (a stop was sent on the dashboard; the robot waits at the capture pose): {reason}"),
        };
        s.push_str(&what);
        s.push('\n');
        s.push_str(&format!(
            "  {} programs generated ({} lines), {} sent; {} RTDE packages; {:.1} s\n",
            self.program_lines.len(),
            self.program_lines.iter().sum::<usize>(),
            self.programs_sent,
            self.data_packages,
            self.elapsed_s
        ));
        if let Some(n) = self.last_step {
            s.push_str(&format!(
                "  last step: {n} of {}: {}\n",
                self.steps_total,
                self.last_step_text.as_deref().unwrap_or("")
            ));
        }
        if self.mode == Mode::Execute && self.programs_sent > 0 {
            let placed: Vec<String> = self
                .placed
                .iter()
                .map(|p| match &p.design_name {
                    Some(n) => format!("#{} \"{n}\" (step {})", p.block, p.step),
                    None => format!("#{} (step {})", p.block, p.step),
                })
                .collect();
            s.push_str(&format!(
                "  steps complete: up to {}; placed in this run: {}\n",
                self.completed_step,
                if placed.is_empty() {
                    "none".to_string()
                } else {
                    placed.join(", ")
                }
            ));
            if let Some(ms) = self.unseen_ms {
                s.push_str(&format!("  the robot ran unseen for {ms} ms before the stop: it may have done more than this says\n"));
            }
            if let Some(b) = self.holding {
                s.push_str(&format!("  the cup held block #{b} when the run ended\n"));
            }
            if let Some(r) = self.resume_step.filter(|_| !self.outcome.ok()) {
                s.push_str(&format!("  a resume continues at step {r}\n"));
            }
        }
        if let Some(v) = self.controller_version {
            s.push_str(&format!(
                "  controller {}.{}.{}.{}\n",
                v[0], v[1], v[2], v[3]
            ));
        }
        if let Some(st) = &self.last_state {
            s.push_str(&format!("  last state: {}\n", st.describe()));
        }
        for m in &self.controller_messages {
            s.push_str(&format!("  controller: {m}\n"));
        }
        for n in &self.notes {
            s.push_str(&format!("  note: {n}\n"));
        }
        s
    }
}

/// Callbacks during a run.
pub trait RunHooks {
    /// The robot waits at a capture of `step`: take the image here. A returned plan
    /// replaces the rest of the run (re-planned from the new detections).
    fn capture(&mut self, _step: usize, _state: &RobotState) -> Option<Plan> {
        None
    }
    fn progress(&mut self, _step: usize, _state: &RobotState) {}
    /// Asked right after `capture`: a reason ends the run there, before the capture
    /// is acknowledged (the robot waits at the capture pose; the driver sends `stop`).
    fn stop_reason(&mut self) -> Option<String> {
        None
    }
}

/// Hooks that do nothing: captures are acknowledged and the plan's predicted steps
/// run as planned.
pub struct NoHooks;
impl RunHooks for NoHooks {}

struct Run<'a> {
    cfg: &'a DriverConfig,
    report: RunReport,
    dash: Option<Dashboard>,
    t0: Instant,
    progress: Progress,
    /// The plan the progress refers to (the given one, a resumed one, a re-plan).
    current: Plan,
    /// When the last RTDE package came (while following a program).
    last_data: Option<Instant>,
}

impl Run<'_> {
    fn finish(mut self, outcome: Outcome) -> RunReport {
        let abnormal = !matches!(
            outcome,
            Outcome::Completed | Outcome::DryRun | Outcome::Refused { .. }
        );
        if abnormal {
            self.stop_robot();
        }
        if matches!(
            outcome,
            Outcome::RtdeStalled { .. } | Outcome::ConnectionLost { .. }
        ) {
            // Blind from the last package until the stop went out.
            self.report.unseen_ms = self.last_data.map(|t| t.elapsed().as_millis() as u64);
        }
        self.report.outcome = outcome;
        if let Some(d) = &self.dash {
            self.report.dashboard = d.log.clone();
        }
        if self.report.mode == Mode::Execute {
            let p = &self.progress;
            self.report.completed_step = p.completed;
            self.report.placed = p.placed.clone();
            self.report.holding = p.holding;
            self.report.resume_step = p.resume_step(&self.current);
        }
        self.report.elapsed_s = self.t0.elapsed().as_secs_f64();
        self.report
    }

    /// Best effort `stop` on the dashboard (reconnecting if needed).
    fn stop_robot(&mut self) {
        if self.dash.is_none() {
            self.dash =
                Dashboard::connect(&self.cfg.endpoints.dashboard, self.cfg.connect_timeout).ok();
        }
        match self.dash.as_mut().map(|d| d.stop()) {
            Some(Ok(r)) => self.report.notes.push(format!("dashboard stop: {r}")),
            Some(Err(e)) => self
                .report
                .notes
                .push(format!("dashboard stop failed: {e}")),
            None => self
                .report
                .notes
                .push("the dashboard server could not be reached to stop the program".into()),
        }
    }

    fn step_text(&mut self, n: i32) {
        if n >= 1 {
            let n = n as usize;
            self.report.last_step = Some(n);
            self.report.last_step_text = self
                .current
                .steps
                .iter()
                .find(|s| s.n == n)
                .map(|s| s.text.clone());
        }
    }

    /// Generates and checks every program of the plan in force; the error is why
    /// one is malformed.
    fn programs(&mut self) -> Result<(), String> {
        self.report.program_lines.clear();
        for (k, seg) in self.current.segments().iter().enumerate() {
            let text = urscript::program_for(&self.current, seg, &format!("segment {}", k + 1));
            let sum = validate_script(&text).map_err(|e| {
                format!(
                    "the generated program of segment {} is malformed: {e}",
                    k + 1
                )
            })?;
            self.report.program_lines.push(sum.lines);
        }
        Ok(())
    }

    /// Replaces the plan in force by the plan for the rest of a resumed run.
    fn resume(&mut self, plan: &Plan, state: &StateReport, st: &RobotState) -> Result<(), String> {
        let vacuum = (st.digital_outputs >> plan.workcell.suction.vacuum_output) & 1 == 1;
        let p = resumed_plan(plan, state, &st.actual_q, vacuum).map_err(|e| e.to_string())?;
        let (a, b) = (
            p.steps.first().map_or(0, |s| s.n),
            p.steps.last().map_or(0, |s| s.n),
        );
        self.report.notes.push(format!(
            "resumed at step {a} (steps {a} to {b}; {} block(s) placed before)",
            state.placed.len()
        ));
        self.progress = Progress::new(&p, a);
        self.current = p;
        self.programs()
    }
}

fn rtde_connect(cfg: &DriverConfig) -> Result<(RtdeClient, [u32; 4]), RtdeError> {
    let mut c = RtdeClient::connect(&cfg.endpoints.rtde, cfg.connect_timeout)?;
    if !c.negotiate(rtde::PROTOCOL_VERSION)? {
        return Err(RtdeError::Refused(format!(
            "protocol version {}",
            rtde::PROTOCOL_VERSION
        )));
    }
    let v = c.controller_version()?;
    let names: Vec<&str> = rtde::FOLLOW_OUTPUTS.iter().map(|(n, _)| *n).collect();
    c.setup_outputs(&names, cfg.frequency_hz)?;
    Ok((c, v))
}

/// The next data package (text messages on the way are kept in the report).
fn next_state(
    client: &mut RtdeClient,
    state: &mut RobotState,
    report: &mut RunReport,
) -> Result<(), RtdeError> {
    loop {
        match client.receive()? {
            Incoming::Text(m) => report
                .controller_messages
                .push(format!("[{}] {}", m.source, m.message)),
            Incoming::Data(v) => {
                let recipe = client.output.clone().expect("set up");
                state.update(&recipe, &v);
                report.data_packages += 1;
                return Ok(());
            }
        }
    }
}

/// Runs (or, in a dry run, prepares and probes) `plan` on the controller.
pub fn run_plan(
    cfg: &DriverConfig,
    plan: &Plan,
    mode: Mode,
    hooks: &mut dyn RunHooks,
) -> RunReport {
    drive(cfg, plan, None, mode, hooks)
}

/// Continues a run of `plan` from its state report: a new program for the steps
/// left (from the report's resume step, after a safe approach from where the robot
/// is; see [`resumed_plan`]); placed blocks are never placed again. Refused,
/// before anything is sent, when the report is for another plan, nothing is left,
/// the vacuum does not match what the report says the cup held, or the resumed
/// plan fails its checks. A dry run probes the robot and builds the programs.
pub fn resume_run(
    cfg: &DriverConfig,
    plan: &Plan,
    state: &StateReport,
    mode: Mode,
    hooks: &mut dyn RunHooks,
) -> RunReport {
    drive(cfg, plan, Some(state), mode, hooks)
}

fn drive(
    cfg: &DriverConfig,
    plan: &Plan,
    resume: Option<&StateReport>,
    mode: Mode,
    hooks: &mut dyn RunHooks,
) -> RunReport {
    let first_step = resume.and_then(|s| s.resume_step).unwrap_or(1);
    let mut run = Run {
        cfg,
        report: RunReport {
            mode,
            outcome: Outcome::DryRun,
            plan_hash: plan_hash(plan),
            design_name: plan.design_name.clone(),
            steps_total: plan.steps.len(),
            first_step,
            last_step: None,
            last_step_text: None,
            completed_step: 0,
            placed: Vec::new(),
            holding: None,
            resume_step: None,
            unseen_ms: None,
            controller_version: None,
            last_state: None,
            programs_sent: 0,
            programs: Vec::new(),
            program_lines: Vec::new(),
            data_packages: 0,
            captures_acknowledged: Vec::new(),
            controller_messages: Vec::new(),
            dashboard: Vec::new(),
            notes: Vec::new(),
            elapsed_s: 0.0,
        },
        dash: None,
        t0: Instant::now(),
        progress: Progress::new(plan, first_step),
        current: plan.clone(),
        last_data: None,
    };
    // Every program is generated and checked first.
    if let Err(reason) = run.programs() {
        return run.finish(Outcome::Refused { reason });
    }
    if mode == Mode::DryRun {
        probe(&mut run, plan);
        if let Some(state) = resume {
            let Some(st) = run.report.last_state.clone() else {
                run.report.notes.push(
                    "the resumed plan starts where the robot is: not built (the robot was not probed)"
                        .into(),
                );
                return run.finish(Outcome::DryRun);
            };
            if let Err(reason) = run.resume(plan, state, &st) {
                return run.finish(Outcome::Refused { reason });
            }
        }
        return run.finish(Outcome::DryRun);
    }
    // Pre-flight on the dashboard.
    let mut dash = match Dashboard::connect(&cfg.endpoints.dashboard, cfg.connect_timeout) {
        Ok(d) => d,
        Err(e) => {
            return run.finish(Outcome::Refused {
                reason: format!(
                    "cannot reach the dashboard server at {}: {e}",
                    cfg.endpoints.dashboard
                ),
            });
        }
    };
    let pre = (|| -> std::io::Result<Option<String>> {
        let m = dash.robot_mode()?;
        if m != "RUNNING" {
            return Ok(Some(format!(
                "the robot mode is {m}, not RUNNING: power on and release the brakes at the pendant"
            )));
        }
        let s = dash.safety_status()?;
        if s != "NORMAL" {
            return Ok(Some(format!("the safety status is {s}, not NORMAL")));
        }
        if !dash.in_remote_control()? {
            return Ok(Some(
                "the robot is not in remote control: switch to remote control at the pendant"
                    .into(),
            ));
        }
        Ok(None)
    })();
    run.dash = Some(dash);
    match pre {
        Err(e) => {
            return run.finish(Outcome::Refused {
                reason: format!("dashboard: {e}"),
            });
        }
        Ok(Some(r)) => return run.finish(Outcome::Refused { reason: r }),
        Ok(None) => {}
    }
    let (mut client, version) = match rtde_connect(cfg) {
        Ok(x) => x,
        Err(e) => {
            return run.finish(Outcome::Refused {
                reason: e.to_string(),
            });
        }
    };
    run.report.controller_version = Some(version);
    let setup = (|| -> Result<(), RtdeError> {
        client.setup_inputs(&["input_int_register_24"])?;
        client.start()?;
        client.send_inputs(&[Value::Int32(0)])?;
        client.set_timeout(cfg.data_timeout)?;
        Ok(())
    })();
    if let Err(e) = setup {
        return run.finish(Outcome::Refused {
            reason: e.to_string(),
        });
    }
    let mut state = RobotState::default();
    if let Some(rs) = resume {
        // Where the robot is decides the approach: read it before building the rest.
        if let Err(e) = next_state(&mut client, &mut state, &mut run.report) {
            return run.finish(Outcome::Refused {
                reason: format!("reading the robot's state over RTDE: {e}"),
            });
        }
        run.report.last_state = Some(state.clone());
        if let Err(reason) = run.resume(plan, rs, &state) {
            return run.finish(Outcome::Refused { reason });
        }
    }
    let mut seg_index = 0usize;
    run.last_data = Some(Instant::now());
    loop {
        let current = run.current.clone();
        let segs = current.segments();
        let Some(seg) = segs.get(seg_index) else {
            break;
        };
        let (first, last) = (seg[0].n as i32, seg[seg.len() - 1].n as i32);
        let text = urscript::program_for(&current, seg, &format!("segment {}", seg_index + 1));
        // Each program is sent once: a failed send ends the run, it is never retried.
        run.report.programs.push(SentProgram {
            segment: seg_index + 1,
            first_step: first as usize,
            last_step: last as usize,
            lines: text.lines().count(),
        });
        if let Err(e) = dashboard::send_script(&cfg.endpoints.secondary, &text, cfg.connect_timeout)
        {
            return run.finish(Outcome::ConnectionLost {
                reason: format!(
                    "sending the program to the secondary interface at {}: {e}",
                    cfg.endpoints.secondary
                ),
            });
        }
        run.report.programs_sent += 1;
        // Until the new program writes its own step, the register shows the last one's.
        let mut stale = Some(state.step).filter(|s| *s != first);
        let t_seg = Instant::now();
        let mut started = false;
        let mut acked: BTreeSet<i32> = BTreeSet::new();
        let mut replan: Option<Plan> = None;
        loop {
            match next_state(&mut client, &mut state, &mut run.report) {
                Ok(()) => run.last_data = Some(Instant::now()),
                Err(RtdeError::Timeout) => {
                    run.report.last_state = Some(state.clone());
                    let silent = run.last_data.map_or(0, |t| t.elapsed().as_millis() as u64);
                    return run.finish(Outcome::RtdeStalled {
                        silent_ms: silent,
                        limit_ms: cfg.data_timeout.as_millis() as u64,
                    });
                }
                Err(e) => {
                    run.report.last_state = Some(state.clone());
                    return run.finish(Outcome::ConnectionLost {
                        reason: e.to_string(),
                    });
                }
            }
            run.report.last_state = Some(state.clone());
            // Progress first: the package that shows a stop also shows the step it hit.
            if stale.is_some_and(|s| s != state.step) {
                stale = None;
            }
            if started && stale.is_none() {
                run.progress.update(&current, &state);
            }
            if state.safety_mode == rtde::SAFETY_PROTECTIVE_STOP {
                run.step_text(state.step);
                return run.finish(Outcome::ProtectiveStop);
            }
            if state.safety_mode != rtde::SAFETY_NORMAL && state.safety_mode != rtde::SAFETY_REDUCED
            {
                run.step_text(state.step);
                return run.finish(Outcome::SafetyStop {
                    safety_mode: rtde::safety_mode_name(state.safety_mode).into(),
                });
            }
            if !started {
                let in_seg = state.step >= first && state.step <= last;
                if state.runtime_state == rtde::RUNTIME_PLAYING
                    && (state.status == STATUS_RUNNING || in_seg)
                {
                    started = true;
                } else if t_seg.elapsed() > cfg.start_timeout {
                    let mut why = client
                        .messages
                        .last()
                        .map(|m| m.message.clone())
                        .or_else(|| run.report.controller_messages.last().cloned())
                        .unwrap_or_else(|| "the controller did not start it (no message)".into());
                    // Read-only: what the controller says its program is doing.
                    if let Some(ps) = run.dash.as_mut().and_then(|d| d.program_state().ok()) {
                        why.push_str(&format!(" (program state: {ps})"));
                    }
                    return run.finish(Outcome::ProgramNotStarted { reason: why });
                } else {
                    continue;
                }
            }
            run.step_text(state.step);
            if state.step >= 1 {
                hooks.progress(state.step as usize, &state);
            }
            if state.status == STATUS_CAPTURE && !acked.contains(&state.step) {
                if let Some(p) = hooks.capture(state.step as usize, &state) {
                    replan = Some(p);
                }
                if let Some(reason) = hooks.stop_reason() {
                    return run.finish(Outcome::Stopped { reason });
                }
                if let Err(e) = client.send_inputs(&[Value::Int32(state.step)]) {
                    return run.finish(Outcome::ConnectionLost {
                        reason: e.to_string(),
                    });
                }
                acked.insert(state.step);
                run.report.captures_acknowledged.push(state.step as usize);
            }
            if state.status == STATUS_DONE {
                run.progress.complete_through(&current, last as usize);
                break;
            }
            if state.status < 0 {
                let why = match state.status {
                    urscript::STATUS_NO_CONTACT => {
                        format!("no contact in the guarded descent of step {}", state.step)
                    }
                    urscript::STATUS_CAPTURE_TIMEOUT => format!(
                        "the capture of step {} was not acknowledged in time",
                        state.step
                    ),
                    s => format!("status {s} at step {}", state.step),
                };
                return run.finish(Outcome::ProgramFailed { reason: why });
            }
            if state.runtime_state == rtde::RUNTIME_STOPPED {
                let said = run
                    .report
                    .controller_messages
                    .last()
                    .map_or(String::new(), |m| format!("; the controller said: {m}"));
                return run.finish(Outcome::ProgramFailed {
                    reason: format!(
                        "the program stopped before its end (at step {}){said}",
                        state.step
                    ),
                });
            }
            if t_seg.elapsed() > cfg.program_timeout {
                return run.finish(Outcome::Timeout);
            }
        }
        match replan {
            Some(p) => {
                run.report.notes.push(format!(
                    "re-planned after the capture of segment {}: {} steps",
                    seg_index + 1,
                    p.steps.len()
                ));
                // A re-plan numbers its steps from 1: its progress starts afresh,
                // the blocks placed so far stay in the report.
                let placed = std::mem::take(&mut run.progress.placed);
                run.progress = Progress::new(&p, 1);
                run.progress.placed = placed;
                run.report.plan_hash = plan_hash(&p);
                run.current = p;
                seg_index = 0;
            }
            None => seg_index += 1,
        }
    }
    let _ = client.pause();
    run.finish(Outcome::Completed)
}

/// The read-only part of a dry run.
fn probe(run: &mut Run, plan: &Plan) {
    let cfg = run.cfg;
    match Dashboard::connect(&cfg.endpoints.dashboard, cfg.connect_timeout) {
        Ok(mut d) => {
            for q in [
                "robotmode",
                "safetystatus",
                "is in remote control",
                "programState",
            ] {
                if d.command(q).is_err() {
                    break;
                }
            }
            run.report.notes.push(format!("dashboard: {}", d.banner));
            run.dash = Some(d);
        }
        Err(e) => {
            run.report.notes.push(format!(
                "the controller was not probed (dashboard at {}: {e})",
                cfg.endpoints.dashboard
            ));
            return;
        }
    }
    match rtde_connect(cfg).and_then(|(mut c, v)| {
        c.start()?;
        c.set_timeout(cfg.data_timeout.max(Duration::from_millis(500)))?;
        let mut st = RobotState::default();
        loop {
            if let Incoming::Data(vals) = c.receive()? {
                st.update(c.output.as_ref().expect("set up"), &vals);
                break;
            }
        }
        let _ = c.pause();
        Ok((v, st))
    }) {
        Ok((v, st)) => {
            run.report.controller_version = Some(v);
            run.report.data_packages += 1;
            let start = blox_robot::kinematics::from_deg(&plan.start_joints_deg);
            let (d, _) = blox_robot::kinematics::joint_distance(&st.actual_q, &start);
            run.report.notes.push(format!(
                "the robot is {:.1} deg (largest joint) from the plan's start configuration; the first move is a joint move to home",
                d.to_degrees()
            ));
            run.report.last_state = Some(st);
        }
        Err(e) => run.report.notes.push(format!("RTDE probe failed: {e}")),
    }
}
