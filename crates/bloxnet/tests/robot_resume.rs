//! `bloxnet assemble --robot ... --resume REPORT` end to end: the real binary
//! against the loopback controller on 127.0.0.1 (free ports). A protective stop
//! strikes as step 13 begins (the pick of the U's second block); the run leaves
//! state.json; a person clears the stop; the resume builds the rest, and the two
//! reports together place every block exactly once. Then the ways --resume is
//! refused before anything is sent (exit 2).

mod support;

use blox_ur::dashboard::Dashboard;
use blox_ur::loopback::{Fault, Loopback, LoopbackConfig};
use serde_json::Value;
use std::path::Path;
use std::time::Duration;
use support::{Out, fixture, loopback_ports, read_json, run, s, tmp_dir};

/// `bloxnet assemble` of the letter U on `lb` with the example scene.
fn assemble(lb: &Loopback, extra: &[&str]) -> Out {
    let ports = loopback_ports(lb);
    let (design, scene) = (
        fixture("handmade/letter_u.json"),
        fixture("workcell/scene_example.json"),
    );
    let mut args = vec![
        "assemble",
        s(&design),
        "--robot",
        "127.0.0.1",
        "--ports",
        &ports,
        "--scene",
        s(&scene),
        "--frequency",
        "250",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

fn blocks(state: &Value) -> Vec<u64> {
    state["placed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["block"].as_u64().unwrap())
        .collect()
}

fn stopped_run(dir: &Path) -> Loopback {
    let lb = Loopback::start(LoopbackConfig {
        fault: Some(Fault::ProtectiveStopAtStep(13)),
        speedup: 50.0,
        ..LoopbackConfig::default()
    })
    .unwrap();
    let o = assemble(&lb, &["--execute", "--out", s(dir)]);
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    assert!(o.stdout.contains("PROTECTIVE STOP"), "{}", o.stdout);
    lb
}

#[test]
fn a_run_stopped_mid_build_resumes_from_its_state_report() {
    let work = tmp_dir("resume");
    let first = work.join("first");
    let lb = stopped_run(&first);
    let state = read_json(&first.join("state.json"));
    assert_eq!(state["format"], "bloxnet-robot-state/1");
    assert_eq!(state["outcome"], "protective_stop");
    assert_eq!(state["completed_step"], 12);
    assert_eq!(state["resume_step"], 13);
    assert_eq!(state["last_placed"]["design_name"], "bottom");
    assert_eq!(state["robot"]["safety_mode"], 3);
    assert_eq!(blocks(&state), vec![0]);
    assert_eq!(lb.scripts().len(), 2);

    // A person clears the stop at the pendant; the resume runs the rest.
    let mut d = Dashboard::connect(lb.dashboard, Duration::from_secs(1)).unwrap();
    d.command("unlock protective stop").unwrap();
    let second = work.join("second");
    let report = first.join("state.json");
    let o = assemble(
        &lb,
        &["--execute", "--resume", s(&report), "--out", s(&second)],
    );
    assert_eq!(o.code, 0, "{}{}", o.stdout, o.stderr);
    assert!(o.stdout.contains("COMPLETED"), "{}", o.stdout);
    let done = read_json(&second.join("state.json"));
    assert_eq!(done["complete"], true);
    assert_eq!(done["runs"], 2);
    assert_eq!(blocks(&done), vec![0, 1, 2], "each block once, in order");
    // One new program, steps 13 to 17 only.
    let scripts = lb.scripts();
    assert_eq!(scripts.len(), 3);
    assert!(
        scripts[2].contains("steps 13 to 17 of 17"),
        "{}",
        &scripts[2][..300]
    );
    assert!(!scripts[2].contains("write_output_integer_register(24, 12)"));
    let report_json = read_json(&second.join("report.json"));
    assert_eq!(report_json["first_step"], 13);

    // Resuming a complete build is refused.
    let o = assemble(
        &lb,
        &["--execute", "--resume", s(&second.join("state.json"))],
    );
    assert_eq!(o.code, 2, "{}{}", o.stdout, o.stderr);
    assert!(o.stderr.contains("complete"), "{}", o.stderr);
    assert_eq!(lb.scripts().len(), 3);
}

#[test]
fn resume_arguments_that_cannot_continue_are_bad_input() {
    let work = tmp_dir("resume-bad");
    let lb = Loopback::start(LoopbackConfig {
        speedup: 50.0,
        ..LoopbackConfig::default()
    })
    .unwrap();
    // No such file.
    let missing = work.join("missing.json");
    let o = assemble(&lb, &["--resume", s(&missing)]);
    assert_eq!(o.code, 2);
    assert!(o.stderr.contains("missing.json"), "{}", o.stderr);
    // A malformed report names the file and the field.
    let bad = work.join("bad.json");
    std::fs::write(&bad, r#"{"format": "bloxnet-robot-state/1"}"#).unwrap();
    let o = assemble(&lb, &["--resume", s(&bad)]);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr.contains("bad.json") && o.stderr.contains("plan_hash"),
        "{}",
        o.stderr
    );
    // A report of another plan: another design's run.
    let first = work.join("first");
    let _stopped = stopped_run(&first);
    let text = std::fs::read_to_string(first.join("state.json")).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    let other = work.join("other.json");
    let hash = v["plan_hash"].as_str().unwrap();
    std::fs::write(&other, text.replace(hash, &"0".repeat(64))).unwrap();
    let o = assemble(&lb, &["--execute", "--resume", s(&other)]);
    assert_eq!(o.code, 2);
    assert!(o.stderr.contains("another plan"), "{}", o.stderr);
    // With a camera: not supported.
    let o = assemble(&lb, &["--resume", s(&other), "--capture-cmd", "true"]);
    assert_eq!(o.code, 2);
    assert!(
        lb.scripts().is_empty(),
        "nothing was sent to this controller"
    );
}
