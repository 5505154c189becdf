//! `bloxnet assemble --sim` end to end: the twin's trials as JSON carry the failure
//! reasons and the robot's contacts, and the same seed gives the same numbers.

mod support;

use serde_json::Value;
use support::{fixture, run, s};

/// The report without what depends on the clock.
fn without_clock(mut v: Value) -> Value {
    v["seconds"] = Value::Null;
    for t in v["per_trial"].as_array_mut().unwrap() {
        t["wall_seconds"] = Value::Null;
    }
    v
}

/// Three seeded trials of a tight design built as designed (some fail), then `extra`.
fn tight_trials(extra: &[&str]) -> support::Out {
    let d = fixture("redesign/tight_side_by_side.json");
    let mut a = vec![
        "assemble",
        s(&d),
        "--sim",
        "--singulated",
        "--no-redesign",
        "--trials",
        "3",
        "--seed",
        "4",
    ];
    a.extend_from_slice(extra);
    run(&a)
}

#[test]
fn sim_json_has_failure_reasons_and_is_reproducible() {
    let a = tight_trials(&["--json"]);
    assert_eq!(a.code, 0, "{}", a.stderr);
    let va: Value = serde_json::from_str(&a.stdout).unwrap();
    let reasons = va["failure_reasons"].as_object().expect("failure_reasons");
    let failed = va["per_trial"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["completed"] == false)
        .count() as u64;
    assert!(failed > 0, "this design falls when built as designed: {va}");
    // Every failed trial is counted under one reason, and says why.
    assert_eq!(
        reasons.values().map(|n| n.as_u64().unwrap()).sum::<u64>(),
        failed
    );
    for t in va["per_trial"].as_array().unwrap() {
        assert!(t["robot_contacts"].is_array());
        if t["completed"] == false {
            assert!(
                t["failure"].is_string() && t["failure_reason"].is_string(),
                "{t}"
            );
        }
    }
    let b = tight_trials(&["--json"]);
    let vb: Value = serde_json::from_str(&b.stdout).unwrap();
    assert_eq!(without_clock(va), without_clock(vb));
}

#[test]
fn require_fails_the_run_below_the_completion_asked_for() {
    let with = tight_trials;
    // Some of these trials fail (the test above): 99 % is not met, 0 % is.
    let o = with(&["--require", "99"]);
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(o.stderr.contains("below the requirement"), "{}", o.stderr);
    assert_eq!(with(&["--require", "0"]).code, 0);
    assert_eq!(with(&["--require", "150"]).code, 2);
}
