//! `bloxnet assemble --robot --capture-cmd` end to end: the real binary against the
//! loopback controller on 127.0.0.1 (free ports), its camera a replay of recorded
//! frames (`scripts/replay-capture.sh`). The frames are synthetic: the digital
//! twin's wrist camera renders given blocks in the workcell's tray (blox-render,
//! degraded by `blox_perception::synth`'s noise model; `synth::generate` itself
//! only places random blocks in a tray of its own). The scene is the letter U's
//! example (`fixtures/workcell/scene_example.json`): two of its beams must stand up
//! in the bracket, so the plan has a capture after re-orientation.

mod support;

use blox_core::BlockSet;
use blox_perception::PerceptionParams;
use blox_perception::synth::NoiseModel;
use blox_robot::math::Pose;
use blox_robot::plan::{Op, Plan, StepKind};
use blox_robot::scene::{Scene, type_extents};
use blox_robot::workcell::Workcell;
use blox_sim::PhysicsParams;
use blox_twin::vision::Vision;
use blox_twin::world::TwinWorld;
use blox_ur::loopback::{Loopback, LoopbackConfig};
use serde_json::Value;
use std::path::{Path, PathBuf};
use support::{Out, bin, fixture, loopback_ports, read_json, repo_root, s, tmp_dir};

/// Distinct colours, so touching blocks never look like one.
const COLORS: [[f64; 3]; 5] = [
    [0.85, 0.2, 0.18],
    [0.2, 0.62, 0.25],
    [0.18, 0.35, 0.8],
    [0.95, 0.8, 0.15],
    [0.6, 0.3, 0.7],
];

/// Records one capture: the wrist camera's view of `blocks` (type, pose) in the
/// tray, as rgb.png, depth.png (mm) and camera.json in `dir`.
fn record(dir: &Path, blocks: &[(String, Pose)], seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    let w = Workcell::default();
    let set = BlockSet::printed();
    let mut world = TwinWorld::new(&w, &PhysicsParams::for_blockset(&set));
    for (i, (name, pose)) in blocks.iter().enumerate() {
        let t = set.get(name).unwrap();
        world.add_block(
            name,
            t.shape,
            type_extents(t),
            pose,
            1000.0,
            0.5,
            COLORS[i % 5],
        );
    }
    let vision = Vision::new(&w, NoiseModel::default(), PerceptionParams::default());
    let f = vision.frame(&world, &w, &mut blox_twin::trial::trial_rng(seed, 0));
    use blox_perception::io::{write_depth_png, write_json, write_rgb_png};
    write_rgb_png(&dir.join("rgb.png"), f.width, f.height, &f.rgb).unwrap();
    write_depth_png(&dir.join("depth.png"), f.width, f.height, &f.depth_mm, 1.0).unwrap();
    let cam = vision.camera.to_file(Some(1.0), Some(vision.tray.clone()));
    write_json(&dir.join("camera.json"), &cam).unwrap();
}

/// Where the plan expects each of its blocks at the capture of `step` (its start,
/// moved by the releases before), as (type, pose, plan block index).
fn expected(plan: &Plan, step: usize) -> Vec<(String, Pose, usize)> {
    let mut at: Vec<Pose> = plan.blocks.iter().map(|b| b.start.to_pose()).collect();
    for st in plan.steps.iter().filter(|st| st.n <= step) {
        for op in &st.ops {
            if let Op::Release { block, rest } = op {
                at[*block] = rest.to_pose();
            }
        }
    }
    plan.blocks
        .iter()
        .zip(at)
        .map(|(b, p)| (b.type_name.clone(), p, b.index))
        .collect()
}

/// `bloxnet assemble` of the letter U on the loopback controller, its camera
/// replaying `rec`; run from the repository root like a user would.
fn assemble(lb: &Loopback, rec: &Path, out: &Path, extra: &[&str]) -> Out {
    let ports = loopback_ports(lb);
    let cmd = format!("bash scripts/replay-capture.sh {}", s(rec));
    let design = fixture("handmade/letter_u.json");
    let mut args = vec![
        "assemble",
        s(&design),
        "--robot",
        "127.0.0.1",
        "--ports",
        &ports,
        "--capture-cmd",
        &cmd,
        "--out",
        s(out),
        "--json",
    ];
    args.extend_from_slice(extra);
    let o = bin()
        .args(&args)
        .current_dir(repo_root())
        .output()
        .expect("run bloxnet");
    let out = Out {
        code: o.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    };
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
    out
}

fn loopback() -> Loopback {
    Loopback::start(LoopbackConfig {
        speedup: 50.0,
        ..LoopbackConfig::default()
    })
    .unwrap()
}

fn json(o: &Out) -> Value {
    serde_json::from_str(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}{}", o.stdout, o.stderr))
}

/// A recording: the given captures copied in as 000/, 001/, ...
fn recording(name: &str, captures: &[&Path]) -> PathBuf {
    let rec = tmp_dir(name);
    for (k, c) in captures.iter().enumerate() {
        let d = rec.join(format!("{k:03}"));
        std::fs::create_dir_all(&d).unwrap();
        for f in ["rgb.png", "depth.png", "camera.json"] {
            std::fs::copy(c.join(f), d.join(f)).unwrap();
        }
    }
    rec
}

#[test]
fn captures_at_the_start_and_after_reorientation_and_stops_on_a_missing_block() {
    let set = BlockSet::printed();
    let work = tmp_dir("capture-frames");
    // The tray as the scene file has it.
    let scene = Scene::from_file(&fixture("workcell/scene_example.json"), &set).unwrap();
    let start: Vec<(String, Pose)> = scene
        .blocks
        .iter()
        .map(|b| (b.type_name.clone(), Pose::new(b.rotation(), b.center())))
        .collect();
    let first = work.join("start");
    record(&first, &start, 1);

    // A dry run captures once and plans from the frame; nothing is sent.
    let lb = loopback();
    let dry_out = work.join("dry");
    let o = assemble(&lb, &recording("capture-rec-dry", &[&first]), &dry_out, &[]);
    assert_eq!(o.code, 0, "{}{}", o.stdout, o.stderr);
    let v = json(&o);
    assert_eq!(v["outcome"], "dry_run");
    assert_eq!(v["captures"], 1);
    assert!(lb.scripts().is_empty(), "a dry run sends nothing");
    let plan = Plan::from_file(&dry_out.join("plan.json")).unwrap();
    let capture_step = plan
        .steps
        .iter()
        .find(|st| st.kind == StepKind::Perceive)
        .expect("the U's plan re-orients beams, then captures")
        .n;
    assert_eq!(plan.count(StepKind::BracketPlace), 2);

    // After re-orientation: every block where the plan puts it.
    let after = expected(&plan, capture_step);
    let moved = plan
        .blocks
        .iter()
        .find(|b| b.reorient_steps > 0 && b.design_name.is_some())
        .unwrap();
    let good = work.join("after");
    let poses: Vec<(String, Pose)> = after.iter().map(|(t, p, _)| (t.clone(), *p)).collect();
    record(&good, &poses, 2);
    // ... and the same with one re-oriented beam gone.
    let bad = work.join("after-missing");
    let without: Vec<(String, Pose)> = after
        .iter()
        .filter(|(_, _, i)| *i != moved.index)
        .map(|(t, p, _)| (t.clone(), *p))
        .collect();
    record(&bad, &without, 2);

    // The run: captures at the start and at the capture step, re-plans, completes.
    let lb = loopback();
    let run_out = work.join("run");
    let o = assemble(
        &lb,
        &recording("capture-rec-good", &[&first, &good]),
        &run_out,
        &["--execute"],
    );
    assert_eq!(o.code, 0, "{}{}", o.stdout, o.stderr);
    let v = json(&o);
    assert_eq!(v["outcome"], "completed", "{v:#}");
    assert_eq!(v["captures"], 2, "{v:#}");
    let log = v["capture_log"].as_array().unwrap();
    assert_eq!(log[0]["step"], Value::Null);
    assert_eq!(log[1]["step"], capture_step);
    assert_eq!(log[1]["check"], "matches the plan");
    assert_eq!(
        v["captures_acknowledged"],
        serde_json::json!([capture_step])
    );
    let replan = Plan::from_file(&run_out.join("captures/001/plan.json")).unwrap();
    assert_eq!(
        replan.count(StepKind::BracketPlace),
        0,
        "the beams stand now"
    );
    assert_eq!(replan.count(StepKind::Place), 3);
    // The first plan up to its capture, then the re-plan to its end.
    assert_eq!(lb.scripts().len(), 1 + replan.segments().len());
    let seen = lb.steps_seen();
    let expect: Vec<i32> = (1..=capture_step as i32)
        .chain(1..=replan.steps.len() as i32)
        .collect();
    assert_eq!(seen, expect);
    assert_eq!(v["last_step"], replan.steps.len());
    assert!(!lb.dashboard_commands().contains(&"stop".to_string()));
    // Inputs, outputs and every frame stay in the run folder.
    for f in [
        "inputs/design.json",
        "command.txt",
        "plan.json",
        "report.json",
        "report.txt",
    ] {
        assert!(run_out.join(f).is_file(), "{f}");
    }
    for k in ["000", "001"] {
        for f in [
            "rgb.png",
            "depth.png",
            "camera.json",
            "command.log",
            "perception.json",
            "scene.json",
        ] {
            assert!(
                run_out.join("captures").join(k).join(f).is_file(),
                "{k}/{f}"
            );
        }
    }
    let seen = read_json(&run_out.join("captures/001/perception.json"));
    assert_eq!(seen["detections"].as_array().unwrap().len(), 5);

    // A frame without a beam the plan needs: the run stops at the capture, names it.
    let lb = loopback();
    let o = assemble(
        &lb,
        &recording("capture-rec-bad", &[&first, &bad]),
        &work.join("run-missing"),
        &["--execute"],
    );
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    let v = json(&o);
    assert_eq!(v["outcome"], "stopped", "{v:#}");
    let reason = v["reason"].as_str().unwrap();
    let name = moved.design_name.as_deref().unwrap();
    assert!(
        reason.contains(&format!("block {name:?}")) && reason.contains("Seen: detection"),
        "{reason}"
    );
    assert_eq!(v["captures"], 2);
    assert_eq!(lb.scripts().len(), 1, "nothing is sent after the capture");
    assert_eq!(lb.steps_seen().last(), Some(&(capture_step as i32)));
    assert!(lb.dashboard_commands().contains(&"stop".to_string()));
}

/// `bloxnet assemble --robot` with a capture command that fails before the run:
/// nothing reaches the robot (the ports lead nowhere), exit code `code`.
fn failing(cmd: &str, extra: &[&str], code: i32, needles: &[&str]) {
    let design = fixture("handmade/letter_u.json");
    let mut args = vec![
        "assemble",
        s(&design),
        "--robot",
        "127.0.0.1",
        "--ports",
        "1,2,3",
        "--capture-cmd",
        cmd,
    ];
    args.extend_from_slice(extra);
    let o = bin().args(&args).current_dir(repo_root()).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{cmd}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{n:?} not in: {stderr}");
    }
}

#[test]
fn a_capture_command_that_fails_is_a_clear_error() {
    failing(
        "bash 'never closed",
        &[],
        2,
        &["--capture-cmd", "quote is not closed"],
    );
    failing("   ", &[], 2, &["no command given"]);
    failing("true", &["--capture-timeout", "100"], 2, &["at most 45"]);
    failing(
        "bash -c 'echo camera unplugged >&2; exit 3' capture",
        &[],
        1,
        &[
            "capture 0 (at the start) failed",
            "exit status: 3",
            "camera unplugged",
        ],
    );
    failing(
        "true",
        &[],
        1,
        &["did not write rgb.png, depth.png, camera.json"],
    );
    // The time-out ends the command and what it started (its process group).
    let t = std::time::Instant::now();
    failing(
        "bash -c 'sleep 20; echo late' capture",
        &["--capture-timeout", "0.5"],
        1,
        &["did not finish within 0.5 s", "killed"],
    );
    assert!(t.elapsed().as_secs() < 10);
    failing(
        "no-such-camera-program",
        &[],
        1,
        &["cannot start `no-such-camera-program`"],
    );
    let empty = tmp_dir("capture-rec-empty");
    failing(
        &format!("bash scripts/replay-capture.sh {}", s(&empty)),
        &[],
        1,
        &["no recorded capture", "has 0 capture(s)"],
    );
    // Neither a scene nor a camera.
    let o = bin()
        .args([
            "assemble",
            s(&fixture("handmade/letter_u.json")),
            "--robot",
            "127.0.0.1",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--capture-cmd CMD"));
}
