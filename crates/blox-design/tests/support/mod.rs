//! Test support: a scripted VLM behind a real loopback HTTP server.
//!
//! [`giraffe_script`] answers like a model designing a giraffe, keyed by the request's
//! stage (the `# Step:` heading of its prompts) and candidate (the request `seed` is
//! `run_seed * 1000 + k`), with the faults listed on [`GIRAFFE_FAULTS`].
#![allow(dead_code)]

use blox_design::prompts::Stage;
use blox_vlm::testkit::{Recorded, Reply};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

pub const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");

pub fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{FIXTURES}/{name}.json")).expect("fixture exists")
}

/// A design answer as a model would write it: prose, then a fenced JSON list.
pub fn design_answer(name: &str) -> String {
    format!(
        "Here is the design, bottom up.\n\n```json\n{}\n```\nEach block rests on the ones before it.",
        fixture(name)
    )
}

/// Which stage a request is for; a repair is reported as the stage it repairs.
pub fn stage_of(r: &Recorded) -> (Stage, bool) {
    let msgs = r.body["messages"].as_array().cloned().unwrap_or_default();
    let headings: Vec<Stage> = msgs
        .iter()
        .filter(|m| m["role"] == "user")
        .filter_map(|m| {
            let text = match &m["content"] {
                serde_json::Value::String(s) => s.clone(),
                serde_json::Value::Array(p) => p
                    .iter()
                    .filter_map(|x| x["text"].as_str())
                    .collect::<Vec<_>>()
                    .join("\n"),
                _ => String::new(),
            };
            Stage::of_prompt(&text)
        })
        .collect();
    let last = *headings.last().expect("a staged prompt");
    if last == Stage::Repair {
        let base = headings
            .iter()
            .rev()
            .find(|s| **s != Stage::Repair)
            .copied()
            .expect("a repaired stage");
        (base, true)
    } else {
        (last, false)
    }
}

/// The faults of [`giraffe_script`], by candidate.
pub const GIRAFFE_FAULTS: &[(usize, &str)] = &[
    (0, "none"),
    (1, "positions: malformed JSON first"),
    (2, "positions: an unknown block size (30 mm cube) first"),
    (3, "positions: five cylinders (four exist) first"),
    (4, "describe: 429 with Retry-After: 1 first"),
    (5, "plan: HTTP 500 first"),
    (
        6,
        "order: a stalled response first (the client must time out)",
    ),
    (
        7,
        "positions: an unstable design; the feedback answer fixes it",
    ),
    (8, "every answer is broken (no JSON ever)"),
    (9, "rate-score: an unreadable rating first"),
];

/// State of the scripted model.
#[derive(Default)]
pub struct ScriptState {
    /// Requests seen per (candidate, stage, repair?).
    pub seen: HashMap<(u64, Stage, bool), usize>,
    /// Which candidate an iso image belongs to (learned from the rating requests).
    pub image_owner: HashMap<String, u64>,
}

pub const STALL: Duration = Duration::from_secs(4);

/// Scripted answers for a giraffe run; `favourite` wins every comparison it is in
/// (in both orders); all other comparisons are answered "A" (a position-biased judge).
pub fn giraffe_script(
    favourite: u64,
) -> (
    impl Fn(&Recorded) -> Reply + Send + Sync + 'static,
    Arc<Mutex<ScriptState>>,
) {
    let state = Arc::new(Mutex::new(ScriptState::default()));
    let st = state.clone();
    let script = move |r: &Recorded| -> Reply {
        let k = r.seed().expect("every request has a seed") % 1000;
        let (stage, repair) = stage_of(r);
        let mut s = st.lock().unwrap();
        let n = {
            let e = s.seen.entry((k, stage, repair)).or_insert(0);
            *e += 1;
            *e
        };
        if k == 8 {
            return Reply::chat("Sorry, I would rather describe it in words: a tall animal.");
        }
        match (stage, repair) {
            (Stage::Describe, _) if k == 4 && n == 1 => Reply::rate_limited("1"),
            (Stage::Describe, _) => Reply::chat(
                "A giraffe: four long legs under a short body, a very long neck rising from the front, a small head on top, a short tail.",
            ),
            (Stage::Plan, _) if k == 5 && n == 1 => Reply::error(500, "internal error"),
            (Stage::Plan, _) => Reply::chat(
                "Legs: four 25x25x50 cuboids standing. Body: the 90x70x20 plate. Neck: a 25x25x50 cuboid and cubes. Head: a cube. Colours: yellow and brown.",
            ),
            (Stage::Order, _) if k == 6 && n == 1 => Reply::chat("late").delayed(STALL),
            (Stage::Order, _) => Reply::chat(
                "1-4 legs on the table; 5 body on the legs; 6 neck on the body; 7 upper neck on the neck; 8 head; 9 tail on the body.",
            ),
            (Stage::Positions, false) => match k {
                1 => Reply::chat(
                    "```json\n[{\"name\": \"front left leg\" \"shape\": \"cuboid\", \"dimensions\": {\"x\": 25}]\n```",
                ),
                2 => Reply::chat(design_answer("unknown_size")),
                3 => Reply::chat(design_answer("overuse")),
                7 => Reply::chat(design_answer("giraffe_unstable")),
                4 => Reply::chat(design_answer("giraffe_c")),
                6 => Reply::chat(design_answer("giraffe_d")),
                9 => Reply::chat(design_answer("giraffe_b")),
                _ => Reply::chat(design_answer("giraffe_a")),
            },
            (Stage::Positions, true) => match k {
                1 | 3 => Reply::chat(design_answer("giraffe_b")),
                _ => Reply::chat(design_answer("giraffe_a")),
            },
            (Stage::Feedback, _) | (Stage::Revise, _) => Reply::chat(design_answer("giraffe_a")),
            (Stage::RateDescribe, _) => {
                if let Some(img) = r.last_images().first() {
                    s.image_owner.insert(img.clone(), k);
                }
                Reply::chat(
                    "{\"description\": \"Yellow blocks on four legs with a tall column at one end.\", \"guesses\": [\"giraffe\", \"llama\", \"table\", \"horse\", \"crane\", \"dog\", \"chair\", \"deer\", \"camel\", \"robot\"]}",
                )
            }
            (Stage::RateScore, _) => {
                if k == 9 && !repair {
                    return Reply::chat("It is quite nice, I like the colours.");
                }
                let score = match k {
                    0 | 5 => 4,
                    3 => 3,
                    9 => 2,
                    _ => 5,
                };
                Reply::chat(format!(
                    "```json\n{{\"rating\": {score}, \"reason\": \"legs, body, neck\"}}\n```"
                ))
            }
            (Stage::Compare, _) => {
                let imgs = r.last_images();
                let owner = |i: usize| imgs.get(i).and_then(|u| s.image_owner.get(u)).copied();
                let (a, b) = (owner(0), owner(1));
                let better = if a == Some(favourite) {
                    "A"
                } else if b == Some(favourite) {
                    "B"
                } else {
                    "A"
                };
                Reply::chat(format!(
                    "{{\"better\": \"{better}\", \"reason\": \"the neck\"}}"
                ))
            }
            (Stage::Repair, _) => unreachable!("repairs are attributed to their stage"),
        }
    };
    (script, state)
}

/// Every file under `dir` (recursively).
pub fn files_under(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// A fresh empty folder under the target dir's tmp.
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("blox-design-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The run setup every pipeline test uses: the VLM designer and judge on `vlm`,
/// silent progress, the cache as given.
pub fn vlm_setup(
    vlm: Arc<dyn blox_vlm::Vlm>,
    cfg: blox_design::DesignConfig,
    endpoint: String,
    cache_dir: Option<&std::path::Path>,
    http: Option<Arc<blox_vlm::ClientStats>>,
) -> blox_design::RunSetup {
    let cfg = Arc::new(cfg);
    blox_design::RunSetup {
        designer: Arc::new(blox_design::VlmDesigner::new(vlm.clone())),
        judge: Arc::new(blox_design::VlmJudge::new(vlm, cfg.clone())),
        config: cfg,
        progress: Arc::new(blox_design::Silent),
        endpoint,
        cache: blox_design::CacheInfo {
            enabled: cache_dir.is_some(),
            dir: cache_dir.map(|d| d.display().to_string()),
        },
        http,
    }
}
