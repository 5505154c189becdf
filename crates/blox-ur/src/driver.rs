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
//! capture hook that says stop (the new frame disagrees with the plan). On
//! every abnormal end it sends the dashboard `stop` (best effort) so a paused
//! program cannot be resumed by accident, and it never clears a stop or resumes by
//! itself. The report says what happened, the last step, and the last robot state.

use crate::dashboard::{self, Dashboard};
use crate::rtde::{self, Incoming, RobotState, RtdeClient, RtdeError, Value};
use blox_robot::plan::{Plan, Step};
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

/// What happened, for a person and for `--json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    pub mode: Mode,
    #[serde(flatten)]
    pub outcome: Outcome,
    pub steps_total: usize,
    /// Last step number the robot announced.
    pub last_step: Option<usize>,
    pub last_step_text: Option<String>,
    pub controller_version: Option<[u32; 4]>,
    pub last_state: Option<RobotState>,
    pub programs_sent: usize,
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
        self.report.outcome = outcome;
        if let Some(d) = &self.dash {
            self.report.dashboard = d.log.clone();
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

    fn step_text(&mut self, plan: &Plan, n: i32) {
        if n >= 1 {
            let n = n as usize;
            self.report.last_step = Some(n);
            self.report.last_step_text =
                plan.steps.iter().find(|s| s.n == n).map(|s| s.text.clone());
        }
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

/// Runs (or, in a dry run, prepares and probes) `plan` on the controller.
pub fn run_plan(
    cfg: &DriverConfig,
    plan: &Plan,
    mode: Mode,
    hooks: &mut dyn RunHooks,
) -> RunReport {
    let mut run = Run {
        cfg,
        report: RunReport {
            mode,
            outcome: Outcome::DryRun,
            steps_total: plan.steps.len(),
            last_step: None,
            last_step_text: None,
            controller_version: None,
            last_state: None,
            programs_sent: 0,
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
    };
    // Every program is generated and checked first.
    let segments: Vec<&[Step]> = plan.segments();
    for (k, seg) in segments.iter().enumerate() {
        let text = urscript::program_for(plan, seg, &format!("segment {}", k + 1));
        match validate_script(&text) {
            Ok(sum) => run.report.program_lines.push(sum.lines),
            Err(e) => {
                let outcome = Outcome::Refused {
                    reason: format!(
                        "the generated program of segment {} is malformed: {e}",
                        k + 1
                    ),
                };
                return run.finish(outcome);
            }
        }
    }
    if mode == Mode::DryRun {
        probe(&mut run, plan);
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
    let mut current = plan.clone();
    let mut seg_index = 0usize;
    loop {
        let segs = current.segments();
        let Some(seg) = segs.get(seg_index) else {
            break;
        };
        let (first, last) = (seg[0].n as i32, seg[seg.len() - 1].n as i32);
        let text = urscript::program_for(&current, seg, &format!("segment {}", seg_index + 1));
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
        let t_seg = Instant::now();
        let mut started = false;
        let mut acked: BTreeSet<i32> = BTreeSet::new();
        let mut replan: Option<Plan> = None;
        loop {
            let inc = match client.receive() {
                Ok(i) => i,
                Err(RtdeError::Timeout) => {
                    run.report.last_state = Some(state.clone());
                    return run.finish(Outcome::ConnectionLost {
                        reason: format!("no RTDE data for {} ms", cfg.data_timeout.as_millis()),
                    });
                }
                Err(e) => {
                    run.report.last_state = Some(state.clone());
                    return run.finish(Outcome::ConnectionLost {
                        reason: e.to_string(),
                    });
                }
            };
            let values = match inc {
                Incoming::Text(m) => {
                    run.report
                        .controller_messages
                        .push(format!("[{}] {}", m.source, m.message));
                    continue;
                }
                Incoming::Data(v) => v,
            };
            run.report.data_packages += 1;
            let recipe = client.output.clone().expect("set up");
            state.update(&recipe, &values);
            run.report.last_state = Some(state.clone());
            if state.safety_mode == rtde::SAFETY_PROTECTIVE_STOP {
                run.step_text(&current, state.step);
                return run.finish(Outcome::ProtectiveStop);
            }
            if state.safety_mode != rtde::SAFETY_NORMAL && state.safety_mode != rtde::SAFETY_REDUCED
            {
                run.step_text(&current, state.step);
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
                    let why = client
                        .messages
                        .last()
                        .map(|m| m.message.clone())
                        .or_else(|| run.report.controller_messages.last().cloned())
                        .unwrap_or_else(|| "the controller did not start it (no message)".into());
                    return run.finish(Outcome::ProgramNotStarted { reason: why });
                } else {
                    continue;
                }
            }
            run.step_text(&current, state.step);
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
                return run.finish(Outcome::ProgramFailed {
                    reason: format!(
                        "the program stopped before its end (at step {})",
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
                current = p;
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
