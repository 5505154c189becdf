//! `bloxnet check --robust`: the robustness verdict beside the exact one (issue 20).
//! A design that stands exactly can still fail it, by a thin margin or by falling
//! when its blocks land 1 mm off; the exit code says so.

mod support;

use serde_json::Value;
use support::{fixture, run, s};

fn robustness(name: &str, extra: &[&str]) -> (i32, Value) {
    let f = fixture(name);
    let mut args = vec!["check", s(&f), "--robust", "--json"];
    args.extend_from_slice(extra);
    let o = run(&args);
    let v: Value = serde_json::from_str(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", o.stderr));
    (o.code, v["robustness"].clone())
}

#[test]
fn a_robust_design_passes_at_every_prefix() {
    let (code, r) = robustness("handmade/giraffe.json", &[]);
    assert_eq!(code, 0);
    assert_eq!(r["robust"], true);
    assert!(r["first_fragile"].is_null());
    let p = r["prefixes"].as_array().unwrap();
    assert_eq!(p.len(), 6);
    for q in p {
        assert!(q["margin"].as_f64().unwrap() >= 0.2, "{q}");
        assert_eq!(q["jitter_stood"], 4, "{q}");
    }
    assert_eq!(r["options"]["seed"], 0);
}

#[test]
fn a_thin_margin_fails_the_verdict_though_the_design_stands() {
    let f = fixture("handmade/overhang_small.json");
    assert_eq!(run(&["check", s(&f)]).code, 0, "stands exactly");
    let (code, r) = robustness("handmade/overhang_small.json", &[]);
    assert_eq!(code, 1);
    assert_eq!(r["robust"], false);
    assert_eq!(r["first_fragile"], 2);
    let arm = &r["prefixes"][1];
    let m = arm["margin"].as_f64().unwrap();
    assert!(m > 0.0 && m < 0.2, "{arm}");
    assert_eq!(arm["jitter_stood"], 4, "only the margin fails: {arm}");
    // The threshold is the user's: below the margin it passes.
    let (code, r) = robustness("handmade/overhang_small.json", &["--min-margin", "0.1"]);
    assert_eq!((code, r["robust"].as_bool()), (0, Some(true)), "{r}");
}

#[test]
fn blocks_that_land_on_a_neighbour_when_jittered_fail_the_verdict() {
    // Three blocks side by side with no gap under a lid: 1 mm off, one lands on
    // its neighbour's edge.
    let (code, r) = robustness("handmade/side_by_side_gap0.json", &[]);
    assert_eq!(code, 1);
    let p = &r["prefixes"][1];
    assert!(p["margin"].as_f64().unwrap() >= 0.2, "{p}");
    assert!(p["jitter_stood"].as_u64().unwrap() < 4, "{p}");
    // Same seed, same copies.
    let (_, again) = robustness("handmade/side_by_side_gap0.json", &[]);
    assert_eq!(r["prefixes"], again["prefixes"]);
}

#[test]
fn bad_robustness_numbers_are_usage_errors() {
    let f = fixture("handmade/giraffe.json");
    for (flag, v) in [
        ("--copies", "0"),
        ("--jitter-mm", "-1"),
        ("--min-margin", "2"),
    ] {
        let arg = format!("{flag}={v}");
        let o = run(&["check", s(&f), "--robust", &arg]);
        assert_eq!(o.code, 2, "{flag} {v}");
        assert!(o.stderr.contains(flag), "{}", o.stderr);
    }
    let o = run(&["check", s(&f), "--copies", "3"]);
    assert_eq!(o.code, 2, "--copies needs --robust: {}", o.stderr);
}

#[test]
fn redesign_names_what_it_could_not_make_robust_and_require_robust_fails_on_it() {
    let dir = support::tmp_dir("redesign-robust");
    let out = dir.join("crown.json");
    let f = fixture("vlm/crown.json");
    let o = run(&["redesign", s(&f), "-o", s(&out)]);
    assert_eq!(o.code, 0, "stands: {}", o.stderr);
    assert!(
        o.stdout
            .contains("could not make block 4 (\"back-left point\") robust: static margin"),
        "{}",
        o.stdout
    );
    let o = run(&[
        "redesign",
        s(&f),
        "-o",
        s(&out),
        "--require-robust",
        "--json",
    ]);
    assert_eq!(o.code, 1);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["not_robust"][0]["name"], "back-left point");
    assert_eq!(v["robustness_after"]["robust"], false);
    // The kettle comes out robust, so the flag passes.
    let k = fixture("vlm/kettle.json");
    let o = run(&[
        "redesign",
        s(&k),
        "-o",
        s(&dir.join("k.json")),
        "--require-robust",
    ]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    assert!(
        o.stdout.contains("after: robust at every step"),
        "{}",
        o.stdout
    );
}
