//! Robot faults on the loopback controller (issue 19, item 3): for each fault the
//! driver's outcome, the dashboard `stop`, the programs the controller received
//! (each once, whole: never a second or partial copy), and the state report (steps
//! complete, the last block placed, the block on the cup, the robot's state); and a
//! run stopped in the middle that resumes from its state report to a complete
//! build, every block placed exactly once.
//!
//! The letter U's plan (tests/common): steps 11/12 pick and place block 0
//! ("bottom"), 13/14 block 1 ("right"), 15/16 block 2 ("left"), 17 home; a fault
//! "at step N" strikes as step N begins.

mod common;

use blox_robot::kinematics::from_deg;
use blox_robot::plan::{Op, Plan};
use blox_robot::script_check::validate_script;
use blox_robot::urscript;
use blox_ur::dashboard::Dashboard;
use blox_ur::driver::{Mode, NoHooks, Outcome, RunReport, resume_run, run_plan};
use blox_ur::loopback::{Fault, Loopback, LoopbackConfig};
use blox_ur::rtde;
use blox_ur::state::{ResumeError, StateReport, resumed_plan};
use common::{config, fast, plan};
use std::time::Duration;

/// The step numbers a program announces, in order.
fn announced(script: &str) -> Vec<usize> {
    let tag = format!("write_output_integer_register({}, ", urscript::REG_STEP);
    script
        .lines()
        .filter_map(|l| l.trim().strip_prefix(&tag)?.strip_suffix(')')?.parse().ok())
        .filter(|n| *n >= 1)
        .collect()
}

/// The controller received each of these programs exactly once, whole and
/// well-formed, and nothing else.
fn assert_received(lb: &Loopback, want: &[String]) {
    let got = lb.scripts();
    assert_eq!(got.len(), want.len(), "programs received: {got:#?}");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.trim_end(), w.trim_end(), "a program arrived changed");
        validate_script(g).unwrap();
    }
}

/// The programs of `plan`'s first `k` segments as the driver generates them.
fn segments(plan: &Plan, k: usize) -> Vec<String> {
    plan.segments()
        .iter()
        .take(k)
        .enumerate()
        .map(|(i, seg)| urscript::program_for(plan, seg, &format!("segment {}", i + 1)))
        .collect()
}

fn placed_blocks(r: &RunReport) -> Vec<usize> {
    r.placed.iter().map(|p| p.block).collect()
}

fn stopped(lb: &Loopback) -> bool {
    lb.dashboard_commands().contains(&"stop".to_string()) && !lb.running()
}

/// Clears a protective stop as a person at the pendant does.
fn unlock(lb: &Loopback) {
    let mut d = Dashboard::connect(lb.dashboard, Duration::from_secs(1)).unwrap();
    assert_eq!(
        d.command("unlock protective stop").unwrap(),
        "Protective stop releasing"
    );
}

#[test]
fn a_protective_stop_mid_build_resumes_from_its_state_report_to_a_complete_build() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::ProtectiveStopAtStep(13)))).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    println!("{}", r.describe());
    assert_eq!(r.outcome, Outcome::ProtectiveStop);
    assert!(stopped(&lb));
    // Steps 1-12 done: block 0 is in the structure, nothing is on the cup.
    assert_eq!((r.completed_step, r.last_step), (12, Some(13)));
    assert_eq!(placed_blocks(&r), vec![0]);
    assert_eq!(r.placed[0].design_name.as_deref(), Some("bottom"));
    assert_eq!(
        (r.holding, r.resume_step, r.unseen_ms),
        (None, Some(13), None)
    );
    assert_received(&lb, &segments(&plan, 2));
    assert!(r.describe().contains("a resume continues at step 13"));

    // The state report, through its JSON.
    let state = StateReport::from_run(&r, None);
    let state = StateReport::from_json_str(&state.to_json_pretty(), "state.json").unwrap();
    assert_eq!(state.outcome, "protective_stop");
    assert_eq!(state.last_placed.as_ref().map(|p| p.block), Some(0));
    let robot = state.robot.as_ref().unwrap();
    assert_eq!(robot.safety_mode, rtde::SAFETY_PROTECTIVE_STOP);
    assert_eq!(robot.step, 13);
    assert!(state.certain && !state.complete);

    // A resume while the stop is not cleared is refused by the pre-flight.
    let again = resume_run(&config(&lb), &plan, &state, Mode::Execute, &mut NoHooks);
    assert!(
        matches!(&again.outcome, Outcome::Refused { reason } if reason.contains("PROTECTIVE_STOP")),
        "{:?}",
        again.outcome
    );
    assert_eq!(lb.scripts().len(), 2, "nothing was sent");

    // Cleared at the pendant, the resume runs steps 13-17 as one new program.
    unlock(&lb);
    let before = lb.steps_seen().len();
    let r2 = resume_run(&config(&lb), &plan, &state, Mode::Execute, &mut NoHooks);
    println!("{}", r2.describe());
    assert_eq!(r2.outcome, Outcome::Completed, "{}", r2.describe());
    assert_eq!(r2.first_step, 13);
    assert_eq!(r2.programs.len(), 1);
    assert_eq!(
        (r2.programs[0].first_step, r2.programs[0].last_step),
        (13, 17)
    );
    let scripts = lb.scripts();
    assert_eq!(scripts.len(), 3);
    assert_eq!(announced(&scripts[2]), (13..=17).collect::<Vec<_>>());
    assert_eq!(lb.steps_seen()[before..], [13, 14, 15, 16, 17]);
    // Every block of the design placed exactly once over the two runs.
    let done = StateReport::from_run(&r2, Some(&state));
    let mut all: Vec<usize> = done.placed.iter().map(|p| p.block).collect();
    assert_eq!(all, vec![0, 1, 2], "in the order placed");
    all.sort();
    let design: Vec<usize> = plan
        .blocks
        .iter()
        .filter(|b| b.design_index.is_some())
        .map(|b| b.index)
        .collect();
    assert_eq!(all, design);
    assert!(done.complete && done.resume_step.is_none() && done.runs == 2);
    assert_eq!(
        resumed_plan(&plan, &done, &lb.joints(), false),
        Err(ResumeError::NothingLeft)
    );
}

#[test]
fn an_emergency_stop_holding_a_block_asks_for_it_to_be_put_back() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::EmergencyStopAtStep(14)))).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    println!("{}", r.describe());
    assert_eq!(
        r.outcome,
        Outcome::SafetyStop {
            safety_mode: "ROBOT_EMERGENCY_STOP".into()
        }
    );
    let st = r.last_state.clone().unwrap();
    assert_eq!(st.robot_mode, rtde::ROBOT_MODE_POWER_OFF);
    assert!(
        r.controller_messages
            .iter()
            .any(|m| m.contains("emergency stop"))
    );
    assert!(lb.dashboard_commands().contains(&"stop".to_string()));
    assert!(!lb.running(), "an emergency stop aborts the program");
    assert_received(&lb, &segments(&plan, 2));
    // Block 1 was picked at step 13 and is on the cup: a resume re-runs its pick.
    assert_eq!(r.completed_step, 13);
    assert_eq!(placed_blocks(&r), vec![0]);
    assert_eq!((r.holding, r.resume_step), (Some(1), Some(13)));
    let state = StateReport::from_run(&r, None);
    match resumed_plan(&plan, &state, &lb.joints(), true) {
        Err(ResumeError::StillHolding {
            block: 1,
            step: 13,
            at,
        }) => {
            assert!(at.contains("470.3"), "{at}")
        }
        other => panic!("{other:?}"),
    }
    // Taken off the cup (vacuum off): steps 13-17 again, block 0 left alone.
    let rest = resumed_plan(&plan, &state, &lb.joints(), false).unwrap();
    assert_eq!(rest.steps.first().map(|s| s.n), Some(13));
    assert!(
        !rest
            .steps
            .iter()
            .flat_map(|s| &s.ops)
            .any(|o| matches!(o, Op::Grip { block: 0 }))
    );
}

#[test]
fn a_stalled_rtde_stream_is_a_stall_and_its_report_is_uncertain() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::StallRtdeAtStep(13)))).unwrap();
    let cfg = config(&lb);
    let r = run_plan(&cfg, &plan, Mode::Execute, &mut NoHooks);
    let text = r.describe();
    println!("{text}");
    match r.outcome {
        Outcome::RtdeStalled {
            silent_ms,
            limit_ms,
        } => {
            assert_eq!(limit_ms, 300);
            assert!((300..2000).contains(&silent_ms), "{silent_ms}");
        }
        ref o => panic!("{o:?}"),
    }
    assert!(text.contains("RTDE STALLED: no data package for"), "{text}");
    // The program ran on unseen until the stop, which ended it.
    assert!(stopped(&lb));
    assert!(r.unseen_ms.is_some_and(|ms| ms >= 300));
    assert_received(&lb, &segments(&plan, 2));
    // What was seen: at least steps 1-11 done (the last package showed step 12).
    assert!(r.completed_step >= 11 && r.completed_step <= 12);
    let state = StateReport::from_run(&r, None);
    assert!(!state.certain);
    assert!(matches!(
        resumed_plan(&plan, &state, &lb.joints(), false),
        Err(ResumeError::Uncertain { .. })
    ));
}

#[test]
fn a_lost_secondary_interface_ends_the_run_and_nothing_is_sent_again() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::DropSecondaryAtStep(13)))).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    println!("{}", r.describe());
    match &r.outcome {
        Outcome::ProgramFailed { reason } => {
            assert!(
                reason.contains("stopped before its end (at step 13)"),
                "{reason}"
            );
            assert!(reason.contains("secondary interface failed"), "{reason}");
        }
        o => panic!("{o:?}"),
    }
    assert!(lb.dashboard_commands().contains(&"stop".to_string()));
    assert_received(&lb, &segments(&plan, 2));
    assert_eq!((r.completed_step, r.resume_step), (12, Some(13)));
    assert_eq!(placed_blocks(&r), vec![0]);
    // A resume while port 30002 is down: its program never arrives, nothing runs.
    let state = StateReport::from_run(&r, None);
    let mut cfg = config(&lb);
    cfg.start_timeout = Duration::from_millis(400);
    let r2 = resume_run(&cfg, &plan, &state, Mode::Execute, &mut NoHooks);
    println!("{}", r2.describe());
    assert!(
        matches!(
            r2.outcome,
            Outcome::ProgramNotStarted { .. } | Outcome::ConnectionLost { .. }
        ),
        "{:?}",
        r2.outcome
    );
    assert_eq!(r2.programs.len(), 1, "sent once, never retried");
    assert!(r2.placed.is_empty());
    assert_eq!(lb.scripts().len(), 2);
}

#[test]
fn a_dashboard_that_refuses_play_leaves_the_program_unstarted() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::RefusePlay))).unwrap();
    let mut cfg = config(&lb);
    cfg.start_timeout = Duration::from_millis(400);
    let r = run_plan(&cfg, &plan, Mode::Execute, &mut NoHooks);
    println!("{}", r.describe());
    match &r.outcome {
        Outcome::ProgramNotStarted { reason } => {
            assert!(reason.contains("STOPPED bloxnet_program"), "{reason}")
        }
        o => panic!("{o:?}"),
    }
    let cmds = lb.dashboard_commands();
    assert!(
        !cmds.contains(&"play".to_string()),
        "the driver never plays"
    );
    assert!(cmds.contains(&"stop".to_string()));
    assert_received(&lb, &segments(&plan, 1));
    assert_eq!((r.completed_step, r.resume_step), (0, Some(1)));
    // A person trying `play` gets the controller's refusal.
    let mut d = Dashboard::connect(lb.dashboard, Duration::from_secs(1)).unwrap();
    assert_eq!(d.play().unwrap(), "Failed to execute: play");
}

#[test]
fn a_resume_from_where_the_robot_was_jogged_starts_straight_up() {
    let plan = plan();
    // Stopped at the start of step 13, then the robot came to rest 40 mm lower.
    let w = &plan.workcell;
    let end = plan
        .steps
        .iter()
        .filter(|s| s.n < 13)
        .flat_map(|s| &s.ops)
        .filter_map(|o| o.joints())
        .next_back()
        .unwrap();
    let mut low = w.tcp_of(&end);
    low.pos.z -= 0.04;
    let now = w.ur().ik_nearest(&w.flange_for_tcp(&low), &end).unwrap();
    let lb = Loopback::start(fast(Some(Fault::ProtectiveStopAtStep(13)))).unwrap();
    let first = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    let state = StateReport::from_run(&first, None);
    let rest = resumed_plan(&plan, &state, &now, false).unwrap();
    assert_eq!(rest.start_joints_deg, blox_robot::kinematics::to_deg(&now));
    let ops = &rest.steps[0].ops;
    match (&ops[0], &ops[1]) {
        (Op::MoveL { tcp, .. }, Op::MoveJ { joints_deg, .. }) => {
            let up = tcp.to_pose();
            assert!((up.pos.x - low.pos.x).abs() < 1e-6 && (up.pos.y - low.pos.y).abs() < 1e-6);
            assert!((up.pos.z - (low.pos.z + 0.04)).abs() < 1e-6);
            let (d, _) = blox_robot::kinematics::joint_distance(&from_deg(joints_deg), &end);
            assert!(d < 1e-6);
        }
        o => panic!("{o:?}"),
    }
    // Run from there on a controller whose robot stands at `now`.
    let lb2 = Loopback::start(LoopbackConfig {
        start_joints: now,
        ..fast(None)
    })
    .unwrap();
    let r = resume_run(&config(&lb2), &plan, &state, Mode::Execute, &mut NoHooks);
    assert_eq!(r.outcome, Outcome::Completed, "{}", r.describe());
    assert!(lb2.scripts()[0].contains("resume: straight up"));
    assert_eq!(placed_blocks(&r), vec![1, 2]);
}

#[test]
fn a_report_for_another_plan_or_a_malformed_one_is_refused() {
    let plan = plan();
    let lb = Loopback::start(fast(Some(Fault::ProtectiveStopAtStep(13)))).unwrap();
    let r = run_plan(&config(&lb), &plan, Mode::Execute, &mut NoHooks);
    let state = StateReport::from_run(&r, None);
    let mut other = plan.clone();
    other.start_joints_deg[0] += 1.0;
    assert!(matches!(
        resumed_plan(&other, &state, &lb.joints(), false),
        Err(ResumeError::OtherPlan { .. })
    ));
    let json = state.to_json_pretty();
    let e = StateReport::from_json_str(&json.replace("\"plan_hash\"", "\"plan_hsh\""), "s.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("s.json") && e.contains("plan_hsh"), "{e}");
    let e = StateReport::from_json_str(
        &json.replace("\"resume_step\": 13", "\"resume_step\": 99"),
        "s.json",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("resume_step"), "{e}");
}
