//! The `bloxnet` binary end to end: `check`, `render`, `blockset validate`, and every
//! kind of bad input (clear message naming file/block/field, exit code 2, no panic).

mod support;

use serde_json::Value;
use std::path::PathBuf;
use support::{Out, fixture, printed_blocks, run, s, tmp_dir};

/// A file `name` holding `text`, in a fresh folder of its own.
fn tmp(name: &str, text: &str) -> PathBuf {
    let p = tmp_dir(&format!("cli-{name}")).join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn check_json_reports_every_prefix_and_resting_poses() {
    let f = fixture("stability/random_1_000.json");
    let o = run(&["check", s(&f), "--json"]);
    assert_eq!(o.code, 1, "unstable design exits 1: {}", o.stderr);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["stable"], false);
    assert_eq!(v["first_unstable"], 3);
    let p = v["prefixes"].as_array().unwrap();
    assert_eq!(p.len(), 4);
    for (i, q) in p.iter().enumerate() {
        assert_eq!(q["n"], i + 1);
        for k in [
            "stable",
            "max_disp_mm",
            "max_rot_rad",
            "worst_block",
            "displacement_mm",
            "rotation_rad",
        ] {
            assert!(q.get(k).is_some(), "prefix field {k}");
        }
    }
    assert_eq!(p[3]["stable"], false);
    assert!(
        p.iter().all(|q| q.get("method").is_some()),
        "which check decided"
    );
    // The simulation's motions: what fell, and how far.
    let o = run(&["check", s(&f), "--json", "--method", "dynamic"]);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    let p = v["prefixes"].as_array().unwrap();
    assert_eq!(p[3]["method"], "dynamic");
    assert!(p[3]["max_disp_mm"].as_f64().unwrap() > 20.0);
    let b = v["blocks"].as_array().unwrap();
    assert_eq!(b[0]["type"], "large-90x70x20-cuboid");
    assert_eq!(b[0]["position_mm"][2], 10.0);
    assert_eq!(b[1]["position_mm"][2], 25.0, "disc on the plate: 20 + 5");
    assert_eq!(b[0]["yaw_deg"], 90.0);
}

#[test]
fn check_table_for_a_stable_design() {
    let o = run(&["check", s(&fixture("designs/shelf_10.json"))]);
    assert_eq!(o.code, 0, "{}{}", o.stdout, o.stderr);
    assert!(o.stdout.contains("stable at every step"), "{}", o.stdout);
    assert_eq!(o.stdout.lines().count(), 12, "{}", o.stdout);
}

fn expect_input_error(args: &[&str], needles: &[&str]) -> Out {
    let o = run(args);
    assert_eq!(o.code, 2, "exit code 2 for {args:?}: {}", o.stderr);
    for n in needles {
        assert!(o.stderr.contains(n), "{n:?} not in: {}", o.stderr);
    }
    o
}

#[test]
fn malformed_json_names_line_and_column() {
    let p = tmp(
        "malformed.json",
        "[\n {\"name\": \"a\", \"shape\": \"cuboid\",,}\n]",
    );
    expect_input_error(&["check", s(&p)], &["malformed.json", "line 2", "column"]);
    // With --json the error is machine-readable too.
    let o = run(&["check", s(&p), "--json"]);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert!(v["error"].as_str().unwrap().contains("line 2"));
}

#[test]
fn wrong_types_nan_and_distance_name_block_and_field() {
    let block = |pos: &str| {
        format!(
            r#"[{{"name": "neck", "shape": "cuboid", "dimensions": {{"x": 25, "y": 25, "z": 50}}, "position": {pos}, "yaw": 0}}]"#
        )
    };
    let p = tmp("types.json", &block(r#"{"x": "ten", "y": 0}"#));
    expect_input_error(
        &["check", s(&p)],
        &["block \"neck\" (index 0)", "position.x", "string"],
    );
    let p = tmp("nan.json", &block(r#"{"x": NaN, "y": 0}"#));
    expect_input_error(&["check", s(&p)], &["nan.json", "line 1"]);
    let p = tmp("far.json", &block(r#"{"x": 10000, "y": 0}"#));
    expect_input_error(&["check", s(&p)], &["\"neck\"", "position.x", "1000"]);
}

#[test]
fn empty_design_zero_sizes_and_missing_file() {
    expect_input_error(
        &["check", s(&tmp("empty.json", "[]"))],
        &["empty.json", "no blocks"],
    );
    let p = tmp(
        "zero.json",
        r#"[{"name": "flat", "shape": "cuboid", "dimensions": {"x": 0, "y": -5, "z": 25}, "position": {"x": 0, "y": 0}}]"#,
    );
    expect_input_error(
        &["check", s(&p)],
        &["\"flat\"", "dimensions.x", "dimensions.y", "greater than 0"],
    );
    expect_input_error(
        &["check", "/no/such/design.json"],
        &["/no/such/design.json", "cannot read"],
    );
    expect_input_error(
        &["render", "/no/such/design.json", "-o", "/tmp/x.png"],
        &["cannot read"],
    );
}

#[test]
fn inventory_errors_say_type_counts_and_nearest() {
    let disc = |n: &str| {
        format!(
            r#"{{"name": "{n}", "shape": "cylinder", "dimensions": {{"radius": 40, "height": 10}}, "position": {{"x": 0, "y": 0}}}}"#
        )
    };
    let p = tmp(
        "overuse.json",
        &format!("[{}, {}, {}]", disc("a"), disc("b"), disc("c")),
    );
    expect_input_error(
        &["check", s(&p)],
        &["large-80x80x10-cylinder", "uses 3 blocks", "only 2 exist"],
    );
    let p = tmp(
        "unknown.json",
        r#"[{"name": "odd", "shape": "cuboid", "dimensions": {"x": 30, "y": 30, "z": 30}, "position": {"x": 0, "y": 0}}]"#,
    );
    expect_input_error(
        &["check", s(&p)],
        &[
            "\"odd\"",
            "matches no available block type",
            "nearest: small-25x25x25-cuboid",
        ],
    );
}

#[test]
fn duplicate_names_are_reported_by_index() {
    let cube = r#"{"name": "leg", "shape": "cuboid", "dimensions": {"x": 25, "y": 25, "z": 25}, "position": {"x": 0, "y": 0}}"#;
    let p = tmp("dups.json", &format!("[{cube}, {cube}]"));
    let o = run(&["check", s(&p), "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert!(v["warnings"][0].as_str().unwrap().contains("indices 0, 1"));
    let o = run(&["check", s(&p)]);
    assert!(
        o.stderr.contains("warning: the name \"leg\""),
        "{}",
        o.stderr
    );
}

#[test]
fn blockset_validate() {
    let o = run(&["blockset", "validate", s(&printed_blocks())]);
    assert_eq!(o.code, 0);
    assert!(o.stdout.contains("6 types, 21 blocks"), "{}", o.stdout);
    let p = tmp(
        "badset.json",
        r#"{"cube": {"shape": "sphere", "dimensions": {"x": 1}, "number_available": -1}}"#,
    );
    expect_input_error(
        &["blockset", "validate", s(&p)],
        &["block type \"cube\"", "\"shape\"", "number_available"],
    );
}

#[test]
fn render_writes_a_png_and_checks_highlight() {
    let out = tmp_dir("cli-render").join("shelf_x.png");
    let f = fixture("designs/shelf_10.json");
    let o = run(&[
        "render",
        s(&f),
        "--view",
        "x",
        "--highlight",
        "upper_shelf",
        "--size",
        "200",
        "-o",
        s(&out),
        "--json",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (200, 200));
    let red = img
        .pixels()
        .filter(|p| p[0] > 180 && p[1] < 80 && p[2] < 80)
        .count();
    assert!(red > 200, "the highlighted shelf is red ({red} px)");
    expect_input_error(
        &["render", s(&f), "--highlight", "roof", "-o", s(&out)],
        &["no block named \"roof\""],
    );
    // An output that cannot be written: the command could not run (exit 3).
    let o = run(&["render", s(&f), "-o", "/no/such/dir/out.png"]);
    assert_eq!(o.code, 3, "{}", o.stderr);
    assert!(
        o.stderr.contains("cannot write /no/such/dir/out.png"),
        "{}",
        o.stderr
    );
}

/// `bloxnet serve` binds 127.0.0.1 unless `--host` says otherwise, and prints its
/// URL first, alone on stdout.
#[test]
fn serve_binds_loopback_unless_told_otherwise() {
    use std::io::{BufRead, Read, Write};
    let mut child = support::bin()
        .args(["serve", s(&fixture("run")), "--port", "0"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut url = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut url)
        .unwrap();
    let addr = url
        .trim()
        .strip_prefix("http://127.0.0.1:")
        .and_then(|r| r.strip_suffix('/'))
        .unwrap_or_else(|| panic!("not a loopback URL: {url:?}"));
    let mut c = std::net::TcpStream::connect(format!("127.0.0.1:{addr}")).unwrap();
    write!(c, "GET /api/run HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut answer = String::new();
    c.read_to_string(&mut answer).unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
}
