//! The driver against the loopback controller on 127.0.0.1 (random free ports): the
//! real protocols end to end, and the ways a run can end.

mod common;

use blox_robot::plan::{Plan, StepKind};
use blox_robot::script_check::validate_script;
use blox_robot::workcell::Workcell;
use blox_ur::driver::{DriverConfig, Endpoints, Mode, NoHooks, Outcome, RunHooks, run_plan};
use blox_ur::loopback::{Fault, Loopback, LoopbackConfig};
use blox_ur::rtde::RobotState;
use common::{config, fast, plan};
use std::time::Duration;

struct Captures(Vec<usize>);
impl RunHooks for Captures {
    fn capture(&mut self, step: usize, state: &RobotState) -> Option<Plan> {
        assert!(state.actual_q.iter().all(|q| q.is_finite()));
        self.0.push(step);
        None
    }
}

#[test]
fn a_plan_runs_to_the_end_on_the_loopback_controller() {
    let plan = plan();
    let lb = Loopback::start(fast(None)).unwrap();
    let mut hooks = Captures(Vec::new());
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut hooks);
    println!("{}", r.describe());
    assert_eq!(r.outcome, Outcome::Completed, "{}", r.describe());
    // One program per segment, each well-formed, with the plan's moves.
    let scripts = lb.scripts();
    assert_eq!(scripts.len(), plan.segments().len());
    assert!(lb.rejected().is_empty());
    let mut movej = 0;
    for s in &scripts {
        let sum = validate_script(s).unwrap();
        assert_eq!(sum.program, "bloxnet_program");
        movej += sum.count("movej");
    }
    let planned_movej: usize = plan
        .steps
        .iter()
        .flat_map(|s| &s.ops)
        .filter(|o| matches!(o, blox_robot::plan::Op::MoveJ { .. }))
        .count();
    assert_eq!(movej, planned_movej);
    // Every step ran, in order; the capture was acknowledged.
    let seen = lb.steps_seen();
    assert_eq!(seen, (1..=plan.steps.len() as i32).collect::<Vec<_>>());
    let perceive = plan
        .steps
        .iter()
        .find(|s| s.kind == StepKind::Perceive)
        .unwrap()
        .n;
    assert_eq!(hooks.0, vec![perceive]);
    assert_eq!(r.captures_acknowledged, vec![perceive]);
    // RTDE data were parsed: the last joints are home (the last move), in radians.
    let st = r.last_state.clone().unwrap();
    let home = Workcell::default().home();
    for (q, h) in st.actual_q.iter().zip(home) {
        assert!((q - h).abs() < 1e-6, "{:?}", st.actual_q);
    }
    assert_eq!(st.safety_mode, 1);
    assert!(r.data_packages > 10);
    assert_eq!(r.controller_version, Some([5, 15, 0, 0]));
    // Pre-flight only: no stop was needed.
    let cmds = lb.dashboard_commands();
    assert!(
        cmds.contains(&"robotmode".to_string())
            && cmds.contains(&"is in remote control".to_string())
    );
    assert!(!cmds.contains(&"stop".to_string()));
}

#[test]
fn a_protective_stop_ends_the_run_with_a_state_report() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::ProtectiveStopAtStep(5)))).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    let text = r.describe();
    println!("{text}");
    assert_eq!(r.outcome, Outcome::ProtectiveStop);
    assert_eq!(r.last_step, Some(5));
    assert!(text.contains("PROTECTIVE STOP") && text.contains("last step: 5"));
    assert!(text.contains("safety PROTECTIVE_STOP"));
    assert!(
        r.controller_messages
            .iter()
            .any(|m| m.contains("protective stop"))
    );
    assert!(lb.dashboard_commands().contains(&"stop".to_string()));
    assert!(!lb.running(), "the paused program was stopped");
}

#[test]
fn a_lost_connection_ends_the_run_and_stops_the_program() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::DropRtdeAtStep(4)))).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    println!("{}", r.describe());
    assert!(
        matches!(r.outcome, Outcome::ConnectionLost { .. }),
        "{:?}",
        r.outcome
    );
    assert!(r.last_step.unwrap() >= 3);
    assert!(lb.dashboard_commands().contains(&"stop".to_string()));
    assert!(r.describe().contains("CONNECTION LOST"));
}

#[test]
fn a_refused_script_is_reported() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::RejectScripts(
        "not in remote mode (loopback)".into(),
    ))))
    .unwrap();
    let mut cfg = config(&lb);
    cfg.start_timeout = Duration::from_millis(500);
    let r = run_plan(&cfg, &plan, Mode::Execute, &mut NoHooks);
    match &r.outcome {
        Outcome::ProgramNotStarted { reason } => {
            assert!(reason.contains("not in remote mode"), "{reason}")
        }
        o => panic!("{o:?}"),
    }
}

#[test]
fn a_dry_run_only_reads() {
    let plan = plan();
    let lb = Loopback::start(fast(None)).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::DryRun, &mut NoHooks);
    println!("{}", r.describe());
    assert_eq!(r.outcome, Outcome::DryRun);
    assert!(lb.scripts().is_empty());
    assert_eq!(r.programs_sent, 0);
    assert_eq!(r.program_lines.len(), plan.segments().len());
    let cmds = lb.dashboard_commands();
    assert!(!cmds.iter().any(|c| c == "stop" || c == "play"));
    assert!(r.last_state.is_some(), "one RTDE package was read");
}

#[test]
fn execute_refuses_without_remote_control() {
    let plan = plan();
    let lb = Loopback::start(LoopbackConfig {
        remote_control: false,
        ..fast(None)
    })
    .unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    assert!(
        matches!(&r.outcome, Outcome::Refused { reason } if reason.contains("remote control")),
        "{:?}",
        r.outcome
    );
    assert!(lb.scripts().is_empty());
}

#[test]
fn no_controller_is_a_refusal_not_a_hang() {
    let plan = plan();
    // A port nobody listens on.
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    drop(l);
    let mut cfg = DriverConfig::new(Endpoints {
        secondary: addr.clone(),
        rtde: addr.clone(),
        dashboard: addr,
    });
    cfg.connect_timeout = Duration::from_millis(200);
    let r = run_plan(&cfg, &plan, Mode::Execute, &mut NoHooks);
    assert!(
        matches!(r.outcome, Outcome::Refused { .. }),
        "{:?}",
        r.outcome
    );
}
