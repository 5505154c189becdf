//! `bloxnet check --method equilibrium|both` and `--weak-spots`: the static-equilibrium
//! verdict next to the paper's dynamic one (issue 10). The default output of
//! `check` is covered by tests/cli.rs and must not change.

mod support;

use serde_json::Value;
use support::{fixture, run, s, tmp_dir};

#[test]
fn equilibrium_json_has_verdicts_margins_and_weak_directions() {
    let f = fixture("stability/random_1_000.json");
    let o = run(&["check", s(&f), "--method", "equilibrium", "--json"]);
    assert_eq!(
        o.code, 1,
        "not in equilibrium at the last step: {}",
        o.stderr
    );
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    // Every field of the dynamic form is still there.
    for k in [
        "name",
        "stable",
        "first_unstable",
        "prefixes",
        "blocks",
        "warnings",
        "params",
        "seconds",
    ] {
        assert!(v.get(k).is_some(), "field {k}");
    }
    assert_eq!(v["method"], "equilibrium");
    assert_eq!(v["stable"], false);
    assert_eq!(v["first_unstable"], 3);
    assert!(v["prefixes"].is_null(), "the dynamic check did not run");
    let e = &v["equilibrium"];
    let p = e["prefixes"].as_array().unwrap();
    assert_eq!(p.len(), 4);
    for q in p {
        for k in [
            "n",
            "verdict",
            "feasible",
            "residual",
            "solver_status",
            "unbalanced",
            "margins",
        ] {
            assert!(q.get(k).is_some(), "prefix field {k}: {q}");
        }
        for m in q["margins"].as_array().unwrap() {
            for k in [
                "index",
                "name",
                "margin",
                "weak_direction",
                "mode",
                "solver_status",
            ] {
                assert!(m.get(k).is_some(), "margin field {k}: {m}");
            }
        }
    }
    assert_eq!(p[3]["verdict"], "unstable");
    assert_eq!(p[3]["feasible"], false);
    assert_eq!(p[3]["unbalanced"][0]["name"], "b3");
    assert!(p[3]["residual"].as_f64().unwrap() > 0.01);
    assert_eq!(p[0]["verdict"], "stable");
    let m = &p[0]["margins"][0];
    assert!(m["margin"].as_f64().unwrap() > 0.0);
    assert!(m["weak_direction"]["name"].is_string());
    let fb = e["feedback"].as_array().unwrap();
    assert!(
        fb[0]
            .as_str()
            .unwrap()
            .contains("block \"b3\" cannot be balanced"),
        "{fb:?}"
    );
}

#[test]
fn both_methods_and_the_weak_spot_map() {
    let f = fixture("designs/shelf_10.json");
    let png = tmp_dir("check-equilibrium").join("shelf_weak_spots.png");
    let o = run(&[
        "check",
        s(&f),
        "--method",
        "both",
        "--weak-spots",
        s(&png),
        "--json",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["method"], "both");
    assert_eq!(v["stable"], true);
    assert_eq!(
        v["prefixes"].as_array().unwrap().len(),
        10,
        "dynamic prefixes kept"
    );
    assert_eq!(v["equilibrium"]["stable"], true);
    assert_eq!(v["equilibrium"]["prefixes"].as_array().unwrap().len(), 10);
    assert_eq!(v["equilibrium"]["blocks"].as_array().unwrap().len(), 10);
    let img = image::open(&png).expect("weak-spot PNG").to_rgb8();
    assert_eq!(img.dimensions(), (640, 640));
    // The colour bar starts with the scale's red at its top-left corner (3 font
    // pixels of 640 / 160 in).
    let red = blox_equilibrium::weakspots::scale_color(0.0).map(|v| (v * 255.0).round() as u8);
    assert_eq!(img.get_pixel(12, 13).0, red);
    // The table form: the dynamic table, then the equilibrium table.
    let o = run(&["check", s(&f), "--method", "both"]);
    assert_eq!(o.code, 0);
    let out = &o.stdout;
    assert!(out.contains("stable at every step"), "{out}");
    assert!(
        out.contains("equilibrium: in equilibrium at every step"),
        "{out}"
    );
    assert!(out.contains("agree on 10/10 prefixes"), "{out}");
}

#[test]
fn the_default_method_is_the_hybrid_one_without_an_equilibrium_section() {
    let f = fixture("designs/shelf_10.json");
    let o = run(&["check", s(&f), "--json"]);
    assert_eq!(o.code, 0);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert!(v.get("equilibrium").is_none());
    assert_eq!(v["method"], "hybrid");
    // Every prefix says which check decided it; the shelf is clearly stable.
    let prefixes = v["prefixes"].as_array().unwrap();
    assert_eq!(prefixes.len(), 10);
    assert!(
        prefixes.iter().all(|p| p["method"] == "equilibrium"),
        "{prefixes:?}"
    );
    // Asked for, the simulation decides every prefix.
    let o = run(&["check", s(&f), "--json", "--method", "dynamic"]);
    let v: Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["method"], "dynamic");
    let prefixes = v["prefixes"].as_array().unwrap();
    assert!(
        prefixes.iter().all(|p| p["method"] == "dynamic"),
        "{prefixes:?}"
    );
    let err = run(&["check", s(&f), "--method", "static"]).stderr;
    assert!(
        err.contains("equilibrium"),
        "the allowed values are listed: {err}"
    );
}
