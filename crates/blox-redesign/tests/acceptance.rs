//! The Phase II acceptance example as a test: the 11 tight designs of
//! fixtures/redesign, 100 noisy builds each (seed 1, 2 mm / 2 deg) before and after
//! the default redesign. Asserts the acceptance (every design stable after, the
//! tight set's mean completion at least 90 % after) and that the README prints these
//! very figures (`cargo run --release -p blox-redesign --example acceptance` prints
//! the whole table of docs/redesign.md).

mod common;

#[path = "common/acceptance.rs"]
mod acceptance;

use blox_redesign::RedesignParams;
use blox_sim::PhysicsParams;

#[test]
fn tight_designs_complete_after_redesign_as_the_readme_says() {
    let physics = PhysicsParams::default();
    let rp = RedesignParams::default();
    let tp = acceptance::trials(100, 1);
    let rows: Vec<acceptance::Row> = common::tight_files()
        .iter()
        .map(|f| acceptance::measure(&common::fixtures().join(f), &rp, &tp, &physics, true))
        .collect();
    assert_eq!(rows.len(), 11);
    for r in &rows {
        assert!(r.stable, "{} is stable as designed", r.name);
        let (after, report, _) = r.after.as_ref().unwrap();
        assert!(report.after.stable, "{} is stable after redesign", r.name);
        assert!(
            after.completion_pct > r.before.completion_pct,
            "{}: {} -> {}",
            r.name,
            r.before.completion_pct,
            after.completion_pct
        );
    }
    let (before, after, moves) = acceptance::tight_means(&rows).unwrap();
    println!("before {before:.1} %, after {after:.1} %, mean move {moves:.2} mm");
    assert!(after >= 90.0, "{after}");
    let readme = std::fs::read_to_string(common::fixtures().join("../README.md")).unwrap();
    let published = format!(
        "full completion {before:.1} % before redesign, {after:.1} % after, mean block move {moves:.1} mm"
    );
    assert!(
        readme.replace("\n  ", " ").contains(&published),
        "README lacks {published:?}"
    );
}
