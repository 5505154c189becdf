//! The whole Phase I pipeline through the real HTTP client against a loopback server
//! that replays a scripted giraffe run with faults (see `support::GIRAFFE_FAULTS`).

mod support;

use blox_core::{BlockSet, Design, match_inventory};
use blox_design::prompts::Stage;
use blox_design::{DesignConfig, RunFolder, RunReport, run_design};
use blox_sim::{PhysicsParams, check_prefixes, drop_design};
use blox_vlm::testkit::ScriptServer;
use blox_vlm::{CachedVlm, HttpVlm, Secret, Vlm, VlmConfig};
use std::sync::Arc;
use std::time::{Duration, Instant};
use support::*;

const KEY: &str = "sk-test-DO-NOT-LEAK-0123456789abcdef";
const SEED: u64 = 7;

fn client(url: &str) -> HttpVlm {
    let mut c = VlmConfig::new(url).api_key(Some(Secret::new(KEY)));
    c.request_timeout = Duration::from_millis(1500);
    c.connect_timeout = Duration::from_millis(500);
    c.backoff_base = Duration::from_millis(20);
    c.backoff_max = Duration::from_millis(200);
    c.max_attempts = 4;
    c.max_concurrent = 4;
    c.seed = SEED;
    HttpVlm::new(c).unwrap()
}

async fn run_once(url: &str, out: &std::path::Path, cache: &std::path::Path) -> (RunReport, u64) {
    let http = client(url);
    let stats = http.stats();
    let endpoint = http.endpoint();
    let vlm: Arc<dyn Vlm> = Arc::new(CachedVlm::new(http, cache));
    let mut cfg = DesignConfig::new("giraffe", BlockSet::printed());
    cfg.model = "test-model".into();
    cfg.seed = SEED;
    cfg.image_size = 192;
    // This test is about stages, faults and the cache (look and revise: its own test).
    cfg.look_rounds = 0;
    let setup = vlm_setup(vlm, cfg, endpoint, Some(cache), Some(stats.clone()));
    let folder = RunFolder::prepare(out).unwrap();
    let report = run_design(setup, folder).await.unwrap();
    (report, stats.requests())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn giraffe_run_with_faults_then_a_free_rerun() {
    let (script, _state) = giraffe_script(6);
    let server = ScriptServer::start(script);
    let root = temp_dir("giraffe");
    let (out, cache) = (root.join("run"), root.join("cache"));

    let t = Instant::now();
    let (report, requests) = run_once(&server.url(), &out, &cache).await;
    let first_secs = t.elapsed().as_secs_f64();
    let reqs = server.requests();
    assert_eq!(
        requests as usize,
        reqs.len(),
        "client and server count the same requests"
    );
    eprintln!(
        "first run: {:.2} s, {} calls, {} HTTP requests, {} retries",
        first_secs,
        report.totals.calls,
        reqs.len(),
        report.totals.http_retries.unwrap()
    );

    // A stable best design, valid against the printed block set.
    assert_eq!(report.status, "done");
    let best = report.best.as_ref().expect("a best design");
    assert!(best.stable);
    assert_eq!(
        best.candidate, 6,
        "the design the judge prefers in both orders wins"
    );
    let set = BlockSet::printed();
    let mut d = Design::from_file(&out.join("best/design.json")).unwrap();
    match_inventory(&d, &set).expect("best design fits the inventory");
    drop_design(&mut d);
    assert!(check_prefixes(&d.blocks, &PhysicsParams::default()).stable);
    assert!(out.join("best/iso.png").exists());

    let c = |k: usize| &report.candidates[k];
    let stage = |k: usize, name: &str| {
        c(k).stages
            .iter()
            .find(|s| s.stage == name)
            .unwrap_or_else(|| panic!("candidate {k} has stage {name}"))
            .clone()
    };
    // Malformed JSON, unknown size, over-use: each repaired once with the exact problems.
    for (k, needle) in [
        (1, "is not valid: malformed JSON at line"),
        (2, "cuboid 30x30x30 mm matches no available block type"),
        (3, "only 4 exist"),
    ] {
        let s = stage(k, "positions");
        assert_eq!((s.ok, s.repairs), (true, 1), "candidate {k}");
        assert!(
            s.problems[0].iter().any(|p| p.contains(needle)),
            "candidate {k}: {:?}",
            s.problems
        );
        assert_eq!(c(k).status, "ok");
    }
    // The repair prompt carried the problem text back to the model.
    let repair_2 = reqs
        .iter()
        .find(|r| {
            r.seed() == Some(SEED * 1000 + 2) && r.last_text().starts_with(&Stage::Repair.heading())
        })
        .expect("candidate 2 was asked to repair");
    assert!(
        repair_2
            .last_text()
            .contains("matches no available block type")
    );
    assert!(
        repair_2
            .last_text()
            .contains("nearest: small-25x25x25-cuboid")
    );

    // 429 with Retry-After: 1 was waited out; 500 and the stall were retried.
    let by = |k: u64, st: Stage| -> Vec<&blox_vlm::testkit::Recorded> {
        reqs.iter()
            .filter(|r| r.seed() == Some(SEED * 1000 + k) && stage_of(r).0 == st && !stage_of(r).1)
            .collect()
    };
    assert_eq!(by(4, Stage::Describe).len(), 2);
    assert_eq!(by(5, Stage::Plan).len(), 2);
    assert_eq!(by(6, Stage::Order).len(), 2);
    for k in [4, 5, 6] {
        assert_eq!(c(k).status, "ok", "candidate {k} recovered");
    }
    assert!(report.totals.http_retries.unwrap() >= 3);

    // The unstable candidate got feedback and its correction was checked again.
    let fb = &c(7).feedback;
    assert_eq!(fb.len(), 1);
    assert_eq!(fb[0].reason, "unstable");
    assert_eq!(fb[0].moved_block.as_deref(), Some("head"));
    assert_eq!(fb[0].stable_after, Some(true));
    assert!(c(7).stability.as_ref().unwrap().stable);
    let fb_req = reqs
        .iter()
        .find(|r| stage_of(r).0 == Stage::Feedback)
        .expect("a feedback request");
    let text = fb_req.last_text();
    assert!(text.contains("\"head\"") && text.contains("z "), "{text}");
    assert!(text.contains("turned by"));
    // The static analysis says which block cannot be balanced and which way it tips.
    assert!(
        text.contains("A static analysis of the contact forces adds:"),
        "{text}"
    );
    assert!(
        text.contains("block \"head\"") && text.contains("tips towards"),
        "{text}"
    );
    assert!(!fb[0].static_notes.is_empty());
    assert_eq!(
        fb_req.last_images().len(),
        3,
        "x view, y view, after simulation"
    );
    assert_eq!(
        fb_req.message_count(),
        2,
        "a fresh conversation: system + feedback"
    );
    for f in [
        "feedback-1-x.png",
        "feedback-1-y.png",
        "feedback-1-after.png",
    ] {
        assert!(out.join("candidates/7").join(f).exists(), "{f}");
    }

    // The broken candidate failed with a reason; the run went on.
    assert_eq!(c(8).status, "failed");
    let why = c(8).failure.as_ref().unwrap();
    assert!(
        why.contains("positions") && why.contains("no usable design after 2 repairs"),
        "{why}"
    );
    assert_eq!(stage(8, "positions").calls, 3);
    assert!(
        report
            .failures
            .iter()
            .any(|f| f.starts_with("candidate 8:"))
    );

    // The unreadable rating was asked for again.
    let r9 = c(9).rating.as_ref().unwrap();
    assert_eq!(r9.score, Some(2));
    assert!(r9.target_in_guesses);

    // Selection: stable, top-rated finalists; every pair judged in both orders.
    let sel = report.selection.as_ref().unwrap();
    assert_eq!(sel.top_rating, Some(5));
    assert_eq!(sel.finalists, vec![1, 2, 4, 6, 7]);
    assert!(sel.rounds[0].bye.is_some());
    for m in sel.rounds.iter().flat_map(|r| &r.matches) {
        assert!(m.a_first.is_some() && m.b_first.is_some());
        if m.a == 6 || m.b == 6 {
            assert_eq!((m.winner, m.decided_by.as_str()), (6, "both orders agree"));
        } else {
            assert!(m.decided_by.starts_with("tie-break"), "{}", m.decided_by);
        }
    }

    // Request bodies: model, temperatures per stage, images as PNG data URLs, the key
    // in the Authorization header only.
    for r in &reqs {
        assert_eq!(r.path, "/v1/chat/completions");
        assert_eq!(r.body["model"], "test-model");
        assert_eq!(
            r.header("authorization"),
            Some(format!("Bearer {KEY}").as_str())
        );
        let (st, repair) = stage_of(r);
        let want = match (st, repair) {
            (_, true) if st != Stage::RateScore && st != Stage::Compare => 0.0,
            (Stage::Describe | Stage::Plan | Stage::Order | Stage::Positions, _) => 0.5,
            _ => 0.0,
        };
        assert_eq!(r.temperature(), Some(want), "{st:?} repair={repair}");
        for url in r.last_images() {
            let (mime, bytes) = blox_vlm::types::decode_data_url(&url).expect("a data URL");
            assert_eq!(mime, "image/png");
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        }
        match st {
            Stage::RateDescribe => assert_eq!(r.last_images().len(), 2, "iso and front"),
            Stage::Compare => assert_eq!(r.last_images().len(), 2),
            _ => {}
        }
        assert!(
            !r.all_text().contains("giraffe") || st != Stage::RateDescribe,
            "the rater is not told the target before it guesses"
        );
    }

    // The run folder.
    for k in [0, 1, 2, 3, 4, 5, 6, 7, 9] {
        let dir = out.join("candidates").join(k.to_string());
        for f in [
            "design.json",
            "iso.png",
            "x.png",
            "y.png",
            "after.png",
            "transcript.md",
            "result.json",
        ] {
            assert!(dir.join(f).exists(), "candidate {k}: {f}");
        }
        let t = std::fs::read_to_string(dir.join("transcript.md")).unwrap();
        assert!(
            t.contains("![image 1](iso.png)"),
            "candidate {k}: the rating image is the saved render"
        );
        assert!(
            !t.contains("data:image"),
            "images are files, not inline data"
        );
    }
    assert!(out.join("candidates/8/transcript.md").exists());
    assert!(out.join("candidates/8/result.json").exists());
    assert!(out.join("knockout/transcript.md").exists());
    let rj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(rj["seed"], SEED);
    assert_eq!(rj["model"], "test-model");
    assert_eq!(rj["endpoint"], server.url());
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .unwrap()
            .contains("Best: candidate 6")
    );

    // No key anywhere on disk.
    for dir in [&out, &cache] {
        let files = files_under(dir);
        assert!(!files.is_empty());
        for f in files {
            let bytes = std::fs::read(&f).unwrap();
            assert!(
                !bytes.windows(KEY.len()).any(|w| w == KEY.as_bytes()),
                "{} holds the key",
                f.display()
            );
        }
    }

    // The same run again: every call from the cache, zero HTTP requests, same result.
    let before = server.count();
    let t = Instant::now();
    let (again, requests) = run_once(&server.url(), &out, &cache).await;
    eprintln!(
        "second run: {:.2} s, {} calls, {} cache hits, {} HTTP requests",
        t.elapsed().as_secs_f64(),
        again.totals.calls,
        again.totals.cache_hits,
        requests
    );
    assert_eq!(requests, 0);
    assert_eq!(server.count(), before);
    assert_eq!(again.totals.cache_hits, again.totals.calls);
    assert_eq!(again.totals.calls, report.totals.calls);
    assert_eq!(again.best.as_ref().unwrap().candidate, 6);
    // The same file, byte for byte (a parse and write-back would reorder metadata:
    // `Design::from_value` removes keys with serde_json's order-disturbing remove).
    assert_eq!(
        std::fs::read_to_string(out.join("best/design.json")).unwrap(),
        std::fs::read_to_string(out.join("candidates/6/design.json")).unwrap()
    );
    let best_json = Design::from_file(&out.join("best/design.json")).unwrap();
    assert_eq!(best_json.metadata["candidate"], 6);
    assert_eq!(best_json.metadata["robustness"]["robust"], true);
}

/// A crane (a post with an arm on top) whose first design stands with a thin margin:
/// both candidates get a "not robust" feedback round naming the arm and its margin.
/// Candidate 0's revision is robust and replaces it; candidate 1's revision falls,
/// so its fragile design stays. Candidate 1 is rated higher, but robust goes first.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fragile_design_gets_feedback_and_the_robust_revision_wins() {
    let server = ScriptServer::start(|r: &blox_vlm::testkit::Recorded| {
        let k = r.seed().unwrap_or(0) % 1000;
        match stage_of(r).0 {
            Stage::Positions => blox_vlm::testkit::Reply::chat(design_answer("crane_fragile")),
            Stage::Feedback => blox_vlm::testkit::Reply::chat(design_answer(if k == 0 {
                "crane_robust"
            } else {
                "crane_falls"
            })),
            Stage::RateDescribe => blox_vlm::testkit::Reply::chat(
                "{\"description\": \"a post with an arm\", \"guesses\": [\"crane\"]}",
            ),
            Stage::RateScore => blox_vlm::testkit::Reply::chat(format!(
                "{{\"rating\": {}}}",
                if k == 0 { 3 } else { 5 }
            )),
            Stage::Compare => blox_vlm::testkit::Reply::chat("{\"better\": \"B\"}"),
            _ => blox_vlm::testkit::Reply::chat("A post, and an arm across its top."),
        }
    });
    let http = client(&server.url());
    let vlm: Arc<dyn Vlm> = Arc::new(http);
    let mut cfg = DesignConfig::new("crane", BlockSet::printed());
    cfg.candidates = 2;
    cfg.seed = SEED;
    cfg.image_size = 96;
    cfg.look_rounds = 0;
    let setup = vlm_setup(vlm, cfg, server.url(), None, None);
    let out = temp_dir("crane").join("run");
    let report = run_design(setup, RunFolder::prepare(&out).unwrap())
        .await
        .unwrap();

    // Both candidates were told the design stands but is fragile: the arm, its
    // margin in numbers and words, which way it tips; two side views.
    let reqs = server.requests();
    for k in [0, 1] {
        let fb: Vec<_> = reqs
            .iter()
            .filter(|r| r.seed() == Some(SEED * 1000 + k) && stage_of(r).0 == Stage::Feedback)
            .collect();
        assert_eq!(fb.len(), 1, "candidate {k}: one round");
        let text = fb[0].last_text();
        assert!(text.contains("it stands, but only just"), "{text}");
        assert!(
            text.contains(
                "Block \"arm\" (number 2 in the list) is the weakest: its margin is only 0.17"
            ) && text.contains("a sideways push of 0.17 of its weight towards +x")
                && text.contains("tips it over"),
            "{text}"
        );
        assert!(text.contains("keeps its look"), "{text}");
        assert_eq!(fb[0].last_images().len(), 2, "the two side views");
        assert_eq!(fb[0].message_count(), 2, "a fresh conversation");
        let rec = &report.candidates[k as usize].feedback;
        assert_eq!(rec.len(), 1);
        assert_eq!(rec[0].reason, "not robust");
        assert_eq!(rec[0].added_block, "arm");
        let weak = rec[0].weak.as_ref().expect("the weak block is recorded");
        assert_eq!((weak.index, weak.name.as_str()), (1, "arm"));
        assert!((weak.margin - 0.172).abs() < 0.01, "{}", weak.margin);
        assert_eq!(weak.towards.as_deref(), Some("+x"));
        assert!(rec[0].jitter.is_none(), "the jittered copies all stood");
        assert_eq!(rec[0].images, ["feedback-1-x.png", "feedback-1-y.png"]);
    }

    // Candidate 0: the revision is robust and replaced the design.
    let c0 = &report.candidates[0];
    assert_eq!(c0.feedback[0].outcome, "corrected");
    assert_eq!(
        (c0.feedback[0].stable_after, c0.feedback[0].robust_after),
        (Some(true), Some(true))
    );
    assert!(c0.robustness.as_ref().unwrap().robust);
    // Candidate 1: the revision falls, so the fragile design that stands is kept.
    let c1 = &report.candidates[1];
    assert_eq!(c1.feedback[0].stable_after, Some(false));
    assert!(
        c1.feedback[0]
            .outcome
            .contains("previous design kept: the revision is unstable where the design was stable"),
        "{}",
        c1.feedback[0].outcome
    );
    assert!(c1.stability.as_ref().unwrap().stable);
    let r1 = c1.robustness.as_ref().unwrap();
    assert!(!r1.robust);
    assert_eq!(r1.first_fragile_prefix, Some(2));
    assert_eq!(r1.first_fragile_block_name.as_deref(), Some("arm"));
    assert_eq!(r1.test.seed, SEED, "the run's seed jitters the copies");

    // Robust first: candidate 0 (rated 3) over candidate 1 (rated 5), no knockout.
    let sel = report.selection.as_ref().unwrap();
    assert!(sel.robust_only);
    assert_eq!(sel.finalists, vec![0]);
    let best = report.best.as_ref().unwrap();
    assert_eq!(best.candidate, 0);
    assert!(best.robustness.as_ref().unwrap().robust);
    assert_eq!(report.totals.robust_candidates, 1);

    // The design files carry the verdict; the best is the robust revision.
    let meta = |p: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(p)).unwrap()).unwrap()
    };
    let b = meta("best/design.json");
    assert_eq!(b["robustness"]["robust"], true);
    assert_eq!(b["robustness"]["least_static_margin"], 0.25);
    assert_eq!(b["blocks"][1]["position"]["x"], 0.0, "the revision");
    let d1 = meta("candidates/1/design.json");
    assert_eq!(d1["robustness"]["robust"], false);
    assert_eq!(d1["robustness"]["first_fragile_prefix"], 2);
    assert_eq!(d1["robustness"]["least_margin_block_name"], "arm");
    assert_eq!(
        d1["blocks"][1]["position"]["x"], 8.0,
        "the fragile design, kept"
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("only robust ones kept"), "{md}");
    assert!(
        md.contains("**Best: candidate 0** (2 blocks, stable, robust (least margin 0.25"),
        "{md}"
    );
    assert!(
        md.contains("- candidate 0, round 1 (not robust): corrected; the revision is robust\n- candidate 1, round 1 (not robust): previous design kept: the revision is unstable"),
        "{md}"
    );
}
