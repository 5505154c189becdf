//! The exit-code contract (README, "Exit codes"): 0 ok; 1 the design failed
//! (unstable, or below a `--require` threshold); 2 bad input; 3 could not run (a
//! model that cannot be reached, a port in use).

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
