//! Look and revise (issue 15) through the real HTTP client against a scripted
//! loopback model: a viewer who does not recognise a candidate's renders sends the
//! design back for a revision; the revision is checked, judged against the design
//! in both orders, and kept only when preferred; a rerun is answered from the cache.

mod support;

use blox_core::{BlockSet, Design};
use blox_design::prompts::Stage;
use blox_design::{DesignConfig, RunFolder, RunReport, run_design};
use blox_vlm::testkit::{Recorded, Reply, ScriptServer};
use blox_vlm::{CachedVlm, HttpVlm, Vlm, VlmConfig};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use support::*;

const SEED: u64 = 11;

/// What the scripted viewer has seen: every rated iso image per candidate, in order.
#[derive(Default)]
struct Seen {
    rated: HashMap<u64, Vec<String>>,
    revisions: HashMap<u64, usize>,
}

/// The first design of each candidate, and its revisions in order.
const FIRST: [&str; 3] = ["giraffe_b", "giraffe_c", "giraffe_d"];
const REVISIONS: [&[&str]; 3] = [&["giraffe_a"], &["giraffe_a"], &["giraffe_b", "giraffe_c"]];

/// Candidate 0: the first design is read as a table (the giraffe only guess 3,
/// rated 2); its revision is read as a giraffe first and preferred in both orders.
/// Candidate 1: the same miss, but the viewer prefers the first design: kept, and
/// no second round. Candidate 2: never recognised and every revision preferred:
/// exactly the two rounds the budget allows.
fn script(seen: Arc<Mutex<Seen>>) -> impl Fn(&Recorded) -> Reply + Send + Sync + 'static {
    move |r: &Recorded| {
        let k = r.seed().unwrap_or(0) % 1000;
        let mut s = seen.lock().unwrap();
        match stage_of(r).0 {
            // Every design a candidate meets is its own (a comparison is known by
            // its two images).
            Stage::Positions => Reply::chat(design_answer(FIRST[k as usize])),
            Stage::Revise => {
                let n = s.revisions.entry(k).or_insert(0);
                *n += 1;
                Reply::chat(design_answer(REVISIONS[k as usize][*n - 1]))
            }
            Stage::Feedback => Reply::chat(design_answer("giraffe_a")),
            Stage::RateDescribe => {
                let img = r.last_images().first().cloned().unwrap_or_default();
                let list = s.rated.entry(k).or_default();
                list.push(img);
                let recognised = list.len() > 1 && k != 2;
                Reply::chat(if recognised {
                    "{\"description\": \"A tall yellow animal with a long neck.\", \"guesses\": [\"giraffe\", \"llama\"]}"
                } else {
                    "{\"description\": \"A flat top on four legs.\", \"guesses\": [\"table\", \"bench\", \"giraffe\"]}"
                })
            }
            Stage::RateScore => {
                let recognised = s.rated.get(&k).is_some_and(|l| l.len() > 1) && k != 2;
                Reply::chat(if recognised {
                    "{\"rating\": 5, \"reason\": \"neck and legs\"}"
                } else {
                    "{\"rating\": 2, \"reason\": \"it reads as furniture\"}"
                })
            }
            Stage::Compare => {
                // Comparisons carry the knockout's seed: the images tell whose they
                // are, and which was rated later (the newer design).
                let imgs = r.last_images();
                let Some((owner, list)) = s
                    .rated
                    .iter()
                    .find(|(_, l)| !imgs.is_empty() && imgs.iter().all(|i| l.contains(i)))
                else {
                    return Reply::chat("{\"better\": \"A\"}");
                };
                let at = |i: usize| {
                    imgs.get(i)
                        .and_then(|u| list.iter().rposition(|x| x == u))
                        .unwrap_or(0)
                };
                let newer_is_a = at(0) > at(1);
                let prefer_newer = *owner != 1;
                let a = newer_is_a == prefer_newer;
                Reply::chat(format!(
                    "{{\"better\": \"{}\", \"reason\": \"the neck\"}}",
                    if a { "A" } else { "B" }
                ))
            }
            _ => Reply::chat("A giraffe: four legs, a body, a long neck and a small head."),
        }
    }
}

/// Every block's name and (x, y) in mm: which design a file holds.
fn footprint_of(file: &str, out: &std::path::Path) -> Vec<(String, i64, i64)> {
    let d = Design::from_file(&out.join(file)).unwrap();
    d.blocks
        .iter()
        .map(|b| {
            let p = &b.position;
            (b.name.clone(), p.x.round() as i64, p.y.round() as i64)
        })
        .collect()
}

fn fixture_footprint(name: &str) -> Vec<(String, i64, i64)> {
    let v: serde_json::Value = serde_json::from_str(&fixture(name)).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|b| {
            let at = |k: &str| b["position"][k].as_f64().unwrap().round() as i64;
            (b["name"].as_str().unwrap().to_owned(), at("x"), at("y"))
        })
        .collect()
}

async fn run(url: &str, out: &std::path::Path, cache: &std::path::Path) -> (RunReport, u64) {
    let mut c = VlmConfig::new(url);
    c.request_timeout = Duration::from_secs(5);
    c.max_concurrent = 4;
    c.seed = SEED;
    let http = HttpVlm::new(c).unwrap();
    let stats = http.stats();
    let vlm: Arc<dyn Vlm> = Arc::new(CachedVlm::new(http, cache));
    let mut cfg = DesignConfig::new("giraffe", BlockSet::printed());
    cfg.candidates = 3;
    cfg.seed = SEED;
    cfg.image_size = 96;
    assert_eq!(cfg.look_rounds, 2, "look and revise is on by default");
    let setup = vlm_setup(vlm, cfg, url.to_owned(), Some(cache), Some(stats.clone()));
    let report = run_design(setup, RunFolder::prepare(out).unwrap())
        .await
        .unwrap();
    (report, stats.requests())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unrecognised_design_is_revised_and_the_preferred_one_kept() {
    let seen = Arc::new(Mutex::new(Seen::default()));
    let server = ScriptServer::start(script(seen.clone()));
    let root = temp_dir("look");
    let (out, cache) = (root.join("run"), root.join("cache"));
    let (report, requests) = run(&server.url(), &out, &cache).await;
    assert_eq!(report.status, "done");
    let reqs = server.requests();
    let of = |k: u64, st: Stage| -> Vec<&Recorded> {
        reqs.iter()
            .filter(|r| r.seed() == Some(SEED * 1000 + k) && stage_of(r).0 == st)
            .collect()
    };

    // The revision request: in the design conversation, with both pictures of the
    // design the viewer saw (iso and front), their description, guesses and rating.
    let revise = of(0, Stage::Revise);
    assert_eq!(revise.len(), 1, "one round: the revision was recognised");
    let text = revise[0].last_text();
    for needle in [
        "We showed it to a viewer who was not told what it is meant to be.",
        "They described it as: \"A flat top on four legs.\"",
        "Their guesses, the most likely first: \"table\", \"bench\", \"giraffe\".",
        "A giraffe was only their guess number 3.",
        "they rated the resemblance 2 of 5: \"it reads as furniture\"",
        "so that a viewer recognises a giraffe at first sight",
    ] {
        assert!(text.contains(needle), "{needle:?} not in {text}");
    }
    let first_rating = &of(0, Stage::RateDescribe)[0];
    assert_eq!(
        revise[0].last_images(),
        first_rating.last_images(),
        "the revision request shows the two views the viewer rated"
    );
    assert_eq!(revise[0].last_images().len(), 2, "iso and front");
    assert!(
        revise[0].message_count() > 8,
        "the design conversation continues (system, 4 stages and answers, the request)"
    );

    // Candidate 0: the revision was checked, judged in both orders and kept.
    let c0 = &report.candidates[0];
    assert_eq!(c0.look_rounds, 1);
    let l = &c0.look[0];
    assert_eq!(l.guesses_before, ["table", "bench", "giraffe"]);
    assert_eq!((l.target_rank_before, l.rating_before), (Some(3), Some(2)));
    assert_eq!(l.target_rank_after, Some(1));
    assert_eq!((l.votes_before, l.votes_after), (0, 2));
    assert!(l.revision_kept, "{}", l.outcome);
    assert!(l.standing_after.is_some());
    assert!(c0.stages.iter().any(|s| s.stage == "look-1" && s.ok));
    assert_eq!(c0.rating.as_ref().unwrap().score, Some(5), "the revision's");
    let rated0 = seen.lock().unwrap().rated[&0].clone();
    let compares: Vec<&Recorded> = reqs
        .iter()
        .filter(|r| stage_of(r).0 == Stage::Compare)
        .filter(|r| r.last_images().iter().all(|i| rated0.contains(i)))
        .collect();
    assert_eq!(compares.len(), 2, "both orders");
    assert_eq!(
        compares[0].last_images(),
        compares[1]
            .last_images()
            .into_iter()
            .rev()
            .collect::<Vec<_>>()
    );
    assert_eq!(
        footprint_of("candidates/0/design.json", &out),
        fixture_footprint("giraffe_a"),
        "the design on disk is the revision"
    );
    for f in [
        "look-1-before-iso.png",
        "look-1-before-front.png",
        "look-1-after-iso.png",
        "look-1-after-front.png",
        "y.png",
    ] {
        assert!(out.join("candidates/0").join(f).exists(), "{f}");
    }

    // Candidate 1: the viewer prefers the first design: kept, and no second round.
    let c1 = &report.candidates[1];
    assert_eq!(c1.look_rounds, 1);
    assert!(!c1.look[0].revision_kept);
    assert_eq!((c1.look[0].votes_before, c1.look[0].votes_after), (2, 0));
    assert!(c1.look[0].outcome.starts_with("previous design kept"));
    assert_eq!(
        c1.rating.as_ref().unwrap().score,
        Some(2),
        "the first design's"
    );
    assert_eq!(
        footprint_of("candidates/1/design.json", &out),
        fixture_footprint("giraffe_c"),
        "the first design, kept"
    );

    // Candidate 2: never recognised: two rounds, the budget, then it stops.
    let c2 = &report.candidates[2];
    assert_eq!(c2.look_rounds, 2);
    assert_eq!(of(2, Stage::Revise).len(), 2);
    assert!(c2.look.iter().all(|l| l.revision_kept));
    assert!(
        c2.look.iter().all(|l| l.calls >= 5),
        "revise, rate 2, compare 2"
    );
    assert_eq!(report.totals.look_rounds, 4);
    assert_eq!(report.totals.look_revisions_kept, 3);
    // Every request is counted: the candidates' calls and the knockout's.
    let counted: u32 = report.candidates.iter().map(|c| c.stats.calls).sum::<u32>()
        + report.selection.as_ref().map_or(0, |s| s.stats.calls);
    assert_eq!(counted as usize, reqs.len());
    assert_eq!(requests as usize, reqs.len());

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["max_look_rounds"], 2);
    assert_eq!(json["candidates"][2]["look_rounds"], 2);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Look and revise"), "{md}");
    assert!(
        md.contains("- candidate 0, round 1 (the first guess was \"table\", the target only guess 3; rated 2 of 5): guesses before: table, bench, giraffe; after: giraffe, llama; revision kept"),
        "{md}"
    );
    let transcript = std::fs::read_to_string(out.join("candidates/0/transcript.md")).unwrap();
    assert!(
        transcript.contains("look-1"),
        "the round is in the transcript"
    );

    // The same run again: nothing goes over the network.
    let before = server.count();
    let (again, requests) = run(&server.url(), &out, &cache).await;
    assert_eq!(requests, 0);
    assert_eq!(server.count(), before);
    assert_eq!(again.totals.calls, again.totals.cache_hits);
    assert_eq!(again.totals.look_rounds, 4);
    assert_eq!(
        again.best.as_ref().unwrap().candidate,
        report.best.as_ref().unwrap().candidate
    );
}
