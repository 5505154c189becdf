//! The exit-code contract (README, "Exit codes"): 0 ok; 1 the design failed
//! (unstable, or below a `--require` threshold); 2 bad input; 3 could not run (a
//! model that cannot be reached, a port in use, an output that cannot be written).

mod support;

use support::{fixture, run, s, tmp_dir};

#[test]
fn robustness_require_exits_1_below_the_completion_asked_for() {
    // About 80 % of 20 noisy constructions of this bridge complete.
    let f = fixture("redesign/tight_cylinders_bridge.json");
    let base = ["robustness", s(&f), "--trials", "20", "--seed", "0"];
    let with = |extra: &[&str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        run(&a)
    };
    let o = with(&["--json"]);
    assert_eq!(o.code, 0);
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    let pct = v["completion_pct"].as_f64().unwrap();
    assert!((50.0..99.0).contains(&pct), "{pct}");
    let o = with(&["--require", "99"]);
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(o.stderr.contains("below the requirement"), "{}", o.stderr);
    assert_eq!(with(&["--require", &format!("{}", pct.floor())]).code, 0);
    let o = with(&["--require", "-5"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
}

#[test]
fn malformed_and_unstable_designs() {
    let dir = tmp_dir("exit-codes");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "[{\"name\":").unwrap();
    let o = run(&["check", s(&bad)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("bad.json"),
        "names the file: {}",
        o.stderr
    );
    let unstable = fixture("handmade/overhang_ok.json");
    assert_eq!(run(&["check", s(&unstable)]).code, 1);
    assert_eq!(
        run(&["check", s(&fixture("handmade/giraffe.json"))]).code,
        0
    );
}

#[test]
fn an_unreachable_model_exits_3() {
    // A port nothing listens on: bind one, note it, let it go.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = tmp_dir("unreachable").join("run");
    let url = format!("http://127.0.0.1:{port}");
    let o = run(&[
        "design",
        "giraffe",
        "--vlm-url",
        &url,
        "--candidates",
        "1",
        "--max-attempts",
        "1",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.code, 3, "{}", o.stderr);
    assert!(o.stderr.contains("could not be reached"), "{}", o.stderr);
    // The run folder still says what happened.
    assert!(out.join("report.json").exists());
}

#[test]
fn a_port_in_use_exits_3() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let o = run(&["serve", s(&fixture("run")), "--port", &port]);
    assert_eq!(o.code, 3, "{}", o.stderr);
    assert!(o.stderr.contains("cannot listen on"), "{}", o.stderr);
}

/// A path under a regular file: no folder can be made there, whoever runs the test
/// (root included), so writing it fails with an I/O error.
fn unwritable(name: &str) -> std::path::PathBuf {
    let dir = tmp_dir("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    file.join(name)
}

#[test]
fn plan_and_urscript_exit_codes() {
    let dir = tmp_dir("plan-codes");
    let design = fixture("handmade/letter_u.json");
    let scene = fixture("workcell/scene_example.json");
    let plan = dir.join("plan.json");
    let ok = run(&["plan", s(&design), "--scene", s(&scene), "-o", s(&plan)]);
    assert_eq!(ok.code, 0, "{}", ok.stderr);
    // A design the tray's blocks cannot build: refused, the design failed.
    let giraffe = fixture("handmade/giraffe.json");
    let o = run(&[
        "plan",
        s(&giraffe),
        "--scene",
        s(&scene),
        "-o",
        s(&dir.join("g.json")),
    ]);
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    assert!(o.stdout.contains("REFUSED"), "{}", o.stdout);
    // A scene that is not JSON: bad input, the file named.
    let bad = dir.join("scene.json");
    std::fs::write(&bad, "{\"blocks\": [").unwrap();
    let o = run(&["plan", s(&design), "--scene", s(&bad), "-o", s(&plan)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("scene.json"), "{}", o.stderr);
    // The plan cannot be written: could not run.
    let o = run(&[
        "plan",
        s(&design),
        "--scene",
        s(&scene),
        "-o",
        s(&unwritable("p.json")),
    ]);
    assert_eq!(o.code, 3, "{}", o.stderr);
    assert!(o.stderr.contains("cannot write"), "{}", o.stderr);

    let script = dir.join("build.script");
    assert_eq!(run(&["urscript", s(&plan), "-o", s(&script)]).code, 0);
    assert!(std::fs::read_to_string(&script).unwrap().contains("movel"));
    let o = run(&["urscript", s(&bad), "-o", s(&script)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    let o = run(&["urscript", s(&plan), "--segment", "99", "-o", s(&script)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    let o = run(&["urscript", s(&plan), "-o", s(&unwritable("b.script"))]);
    assert_eq!(o.code, 3, "{}", o.stderr);
}

#[test]
fn export_and_instructions_exit_codes() {
    let dir = tmp_dir("export-codes");
    let design = fixture("handmade/giraffe.json");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "[{\"name\": \"leg\", \"shape\": \"cube\"}]").unwrap();
    let glb = dir.join("g.glb");
    assert_eq!(run(&["export", s(&design), "-o", s(&glb)]).code, 0);
    assert!(std::fs::read(&glb).unwrap().starts_with(b"glTF"));
    let o = run(&["export", s(&bad), "-o", s(&glb)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("bad.json"), "{}", o.stderr);
    let o = run(&["export", s(&design), "-o", s(&dir.join("g.obj"))]);
    assert_eq!(o.code, 2, "an extension it cannot write: {}", o.stderr);
    let o = run(&["export", s(&design), "-o", s(&unwritable("g.glb"))]);
    assert_eq!(o.code, 3, "{}", o.stderr);

    let out = dir.join("steps");
    let o = run(&["instructions", s(&design), "--size", "96", "-o", s(&out)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(out.join("index.html").exists());
    let o = run(&["instructions", s(&bad), "-o", s(&out)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    let o = run(&[
        "instructions",
        s(&design),
        "--size",
        "96",
        "-o",
        s(&unwritable("steps")),
    ]);
    assert_eq!(o.code, 3, "{}", o.stderr);
}

#[test]
fn serve_and_assemble_bad_input_exits_2() {
    let dir = tmp_dir("serve-codes");
    let o = run(&["serve", s(&dir.join("no-such-run")), "--port", "0"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "not json").unwrap();
    let o = run(&["assemble", s(&bad), "--sim", "--trials", "1"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("bad.json"), "{}", o.stderr);
    // Neither --sim nor --robot: a usage mistake.
    let o = run(&["assemble", s(&fixture("handmade/giraffe.json"))]);
    assert_eq!(o.code, 2, "{}", o.stderr);
}

/// A device is not a design: refused at once with exit 2 (it used to read forever).
#[test]
fn a_device_is_refused_quickly() {
    let o = run(&["check", "/dev/zero"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("/dev/zero") && o.stderr.contains("not a regular file"),
        "{}",
        o.stderr
    );
}
