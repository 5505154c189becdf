//! Focused behaviours of the stages, each through the real client and a loopback
//! server: empty answers, two feedback rounds (the second correction re-checked),
//! unusable corrections, unreachable models, failed ratings.

mod support;

use blox_core::BlockSet;
use blox_design::prompts::Stage;
use blox_design::{DesignConfig, RunFolder, RunReport, run_design};
use blox_vlm::testkit::{Recorded, Reply, ScriptServer};
use blox_vlm::{HttpVlm, Vlm, VlmConfig};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use support::*;

async fn run(server: &ScriptServer, candidates: usize, name: &str) -> RunReport {
    let mut c = VlmConfig::new(server.url());
    c.request_timeout = Duration::from_secs(5);
    c.backoff_base = Duration::from_millis(5);
    c.backoff_max = Duration::from_millis(10);
    c.max_attempts = 2;
    let http = HttpVlm::new(c).unwrap();
    let stats = http.stats();
    let vlm: Arc<dyn Vlm> = Arc::new(http);
    let mut cfg = DesignConfig::new("giraffe", BlockSet::printed());
    cfg.candidates = candidates;
    cfg.image_size = 96;
    let setup = vlm_setup(vlm, cfg, server.url(), None, Some(stats));
    let out = temp_dir(name).join("run");
    run_design(setup, RunFolder::prepare(&out).unwrap())
        .await
        .unwrap()
}

fn normal(
    r: &Recorded,
    positions: &str,
    feedback: &dyn Fn(usize) -> String,
    fb_count: &AtomicUsize,
) -> Reply {
    match stage_of(r).0 {
        Stage::Positions => Reply::chat(design_answer(positions)),
        Stage::Feedback => Reply::chat(feedback(fb_count.fetch_add(1, Ordering::SeqCst))),
        Stage::RateDescribe => Reply::chat("{\"description\": \"d\", \"guesses\": [\"giraffe\"]}"),
        Stage::RateScore => Reply::chat("{\"rating\": 3}"),
        Stage::Compare => Reply::chat("{\"better\": \"A\"}"),
        _ => Reply::chat("text"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn empty_text_answers_are_asked_again_with_a_different_request() {
    let n = AtomicUsize::new(0);
    let fb = AtomicUsize::new(0);
    let s = ScriptServer::start(move |r: &Recorded| {
        if stage_of(r) == (Stage::Describe, false) && n.fetch_add(1, Ordering::SeqCst) == 0 {
            return Reply::chat("   ");
        }
        normal(r, "giraffe_a", &|_| String::new(), &fb)
    });
    let rep = run(&s, 1, "empty").await;
    let d = &rep.candidates[0].stages[0];
    assert_eq!((d.stage.as_str(), d.repairs, d.ok), ("describe", 1, true));
    let reqs = s.requests();
    let describes: Vec<_> = reqs
        .iter()
        .filter(|r| stage_of(r).0 == Stage::Describe)
        .collect();
    assert_eq!(describes.len(), 2);
    assert_ne!(describes[0].raw, describes[1].raw);
    assert_eq!(describes[1].message_count(), 4);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_second_correction_is_checked_again() {
    let fb = AtomicUsize::new(0);
    // Round 1 answers with another unstable design, round 2 with a stable one.
    let s = ScriptServer::start(move |r: &Recorded| {
        normal(
            r,
            "giraffe_unstable",
            &|i| {
                design_answer(if i == 0 {
                    "giraffe_unstable"
                } else {
                    "giraffe_b"
                })
            },
            &fb,
        )
    });
    let rep = run(&s, 1, "two-rounds").await;
    let c = &rep.candidates[0];
    let rounds: Vec<_> = c
        .feedback
        .iter()
        .map(|f| (f.round, f.stable_after))
        .collect();
    assert_eq!(rounds, vec![(1, Some(false)), (2, Some(true))]);
    assert!(c.stability.as_ref().unwrap().stable);
    assert!(rep.best.as_ref().unwrap().stable);
    // Round 2 was told about the design of round 1, in a fresh conversation.
    let fbs: Vec<_> = s
        .requests()
        .into_iter()
        .filter(|r| stage_of(r).0 == Stage::Feedback)
        .collect();
    assert_eq!(fbs.len(), 2);
    assert!(
        fbs.iter()
            .all(|r| r.message_count() == 2 && r.last_images().len() == 3)
    );
    assert!(fbs.iter().all(|r| r.temperature() == Some(0.0)));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unusable_correction_keeps_the_design_and_says_so() {
    let fb = AtomicUsize::new(0);
    let s = ScriptServer::start(move |r: &Recorded| {
        normal(
            r,
            "giraffe_unstable",
            &|_| "I would not change anything.".into(),
            &fb,
        )
    });
    let rep = run(&s, 1, "unusable").await;
    let c = &rep.candidates[0];
    assert_eq!(c.status, "ok");
    assert_eq!(
        c.feedback.len(),
        1,
        "the loop stops after an unusable correction"
    );
    assert!(
        c.feedback[0]
            .outcome
            .starts_with("unusable, previous design kept")
    );
    assert_eq!(c.feedback[0].repairs, 2);
    let st = c.stability.as_ref().unwrap();
    assert!(!st.stable);
    assert_eq!(st.worst_block.as_deref(), Some("head"));
    let best = rep.best.as_ref().unwrap();
    assert!(
        !best.stable,
        "no stable candidate: the best is the unstable one, flagged"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unreachable_model_fails_one_candidate_not_the_run() {
    let fb = AtomicUsize::new(0);
    let s = ScriptServer::start(move |r: &Recorded| {
        if r.seed() == Some(1) && stage_of(r).0 == Stage::Plan {
            return Reply::error(500, "down");
        }
        normal(r, "giraffe_a", &|_| String::new(), &fb)
    });
    let rep = run(&s, 2, "unreachable").await;
    let c1 = &rep.candidates[1];
    assert_eq!(c1.status, "failed");
    let why = c1.failure.as_ref().unwrap();
    assert!(
        why.starts_with("plan: the model could not be reached: gave up after 2 attempts"),
        "{why}"
    );
    assert_eq!(rep.best.as_ref().unwrap().candidate, 0);
    assert_eq!(rep.totals.failed_candidates, 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_rating_ranks_last_and_the_run_goes_on() {
    let fb = AtomicUsize::new(0);
    let s = ScriptServer::start(move |r: &Recorded| {
        if r.seed() == Some(0) && stage_of(r).0 == Stage::RateScore {
            return Reply::chat("no idea");
        }
        normal(r, "giraffe_a", &|_| String::new(), &fb)
    });
    let rep = run(&s, 2, "rating").await;
    let r0 = rep.candidates[0].rating.as_ref().unwrap();
    assert_eq!(r0.score, None);
    assert!(r0.error.as_ref().unwrap().contains("no rating from 1 to 5"));
    let sel = rep.selection.as_ref().unwrap();
    assert_eq!(sel.finalists, vec![1]);
    assert_eq!(rep.best.as_ref().unwrap().candidate, 1);
    assert!(sel.rounds.is_empty(), "one finalist: no knockout");
}
