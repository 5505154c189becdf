//! The README's benchmark figures are the recorded measurements', not numbers
//! written from memory: each figure below is read from its file in
//! docs/measurements (written by the command it names) and must appear in the
//! README and in the doc that explains it, as printed here.

mod support;

use serde_json::Value;

fn read(path: &str) -> String {
    let p = support::repo_root().join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn pct(v: &Value) -> String {
    format!("{:.1} %", v.as_f64().expect("a number"))
}

#[test]
fn offline_v2_constructability_and_oracle_figures_match_their_measurement() {
    let m: Value =
        serde_json::from_str(&read("docs/measurements/offline-v2-constructability.json")).unwrap();
    let c = &m["constructability"];
    let figures = [
        pct(&c["mean_table_ii"]["completion_pct"]),
        pct(&c["mean_table_iii_as_designed"]["completion_pct"]),
        pct(&c["mean_table_iii_redesigned"]["completion_pct"]),
    ];
    let readme = read("README.md");
    let evaluation = read("docs/evaluation.md");
    for f in &figures {
        assert!(readme.contains(f), "README lacks {f}");
        assert!(
            evaluation.contains(&format!("**{f}**")),
            "docs/evaluation.md lacks **{f}**"
        );
    }
    assert!(readme.contains(&format!("{} designed", c["designs"])));
    // The whole evaluation's wall time (issue 18: at most 15 minutes).
    let minutes = c["wall_seconds"].as_f64().expect("wall_seconds") / 60.0;
    assert!(minutes <= 15.0, "the evaluation took {minutes:.1} min");
    let took = format!("{minutes:.1} min");
    assert!(readme.contains(&took), "README lacks {took}");
    assert!(
        evaluation.contains(&took),
        "docs/evaluation.md lacks {took}"
    );
    // The PyBullet range quoted in the README: the least and the most of the
    // jittered settings.
    let o = m["oracle"].as_object().unwrap();
    let share = |k: &str| {
        let s = &o[k];
        100.0 * s["stand"].as_f64().unwrap() / s["designs"].as_f64().unwrap()
    };
    let j = [
        share("jitter 0.5 mm, seed 0"),
        share("jitter 0.5 mm, seed 1"),
    ];
    let range = format!(
        "{:.1}-{:.1} %",
        j.iter().copied().fold(f64::MAX, f64::min),
        j.iter().copied().fold(0.0, f64::max)
    );
    assert!(readme.contains(&range), "README lacks {range}");
}

/// Phase I look and revise, measured through the relay (docs/phase1.md): the
/// README's counts and Top-1 figures are the recorded measurement's.
#[test]
fn look_and_revise_figures_match_their_measurement() {
    let m: Value = serde_json::from_str(&read("docs/measurements/look-and-revise.json")).unwrap();
    let (mut with, mut without, mut of) = (0, 0, 0);
    for set in m["sets"].as_object().unwrap().values() {
        let h = &set["final_first_guess_hits"];
        with += h["with"].as_u64().unwrap();
        without += h["without"].as_u64().unwrap();
        of += h["of"].as_u64().unwrap();
    }
    let readme = read("README.md").replace("\n  ", " ");
    let counts = format!("the target for {with} of {of} with it, {without} of {of} without");
    assert!(readme.contains(&counts), "README lacks {counts:?}");
    let j = &m["blind_judges"];
    let top1 = format!(
        "Top-1 at N=20: {} with, {} without",
        pct0(&j["with_look_and_revise"]["n20_top1_pct"]),
        pct(&j["without"]["n20_top1_pct"])
    );
    assert!(readme.contains(&top1), "README lacks {top1:?}");
    let doc = read("docs/phase1.md");
    assert!(doc.contains(&format!("{} %", j["without"]["n20_top1_pct"])));
}

/// A whole percentage as the README writes it ("100 %").
fn pct0(v: &Value) -> String {
    format!("{:.0} %", v.as_f64().expect("a number"))
}
