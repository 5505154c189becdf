//! Makes the fixture run folder the viewer is tested on (fixtures/run/), with Phase
//! I's own machinery: `blox_design::run_design` checks, renders, rates and selects
//! 10 candidates exactly as `bloxnet design` does. Only the model is replaced: a
//! scripted designer hands out hand-made fixture designs (two of them unstable) and
//! a scripted judge gives fixed ratings, so no VLM and no network are needed.
//!
//! ```text
//! cargo run -p blox-view --example fixture_run -- fixtures/run
//! bloxnet redesign fixtures/run/best/design.json -o fixtures/run/redesign/redesigned.json \
//!     --report fixtures/run/redesign --robustness-trials 20 --seed 1
//! ```
//! (`scripts/make-fixture-run.sh` runs both.)

use blox_core::{BlockSet, Design, assign_types};
use blox_design::judge::Comparison;
use blox_design::parse::Choice;
use blox_design::{
    CacheInfo, CandidateJob, DesignConfig, Designer, Draft, Judge, Rating, RunFolder, RunSetup,
    Silent, run_design,
};
use blox_vlm::Transcript;
use futures::future::BoxFuture;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// (fixture file, rating, guesses) per candidate, in candidate order.
const CANDIDATES: &[(&str, u8, &[&str])] = &[
    ("redesign/tight_table.json", 5, &["table", "desk", "stool"]),
    ("handmade/table.json", 4, &["table", "bench", "bed"]),
    ("handmade/sofa.json", 2, &["sofa", "couch", "chair"]),
    ("handmade/shelf.json", 3, &["shelf", "bookcase", "table"]),
    ("handmade/bridge.json", 3, &["bridge", "gate", "table"]),
    ("handmade/letter_t.json", 2, &["letter T", "sign", "post"]),
    ("handmade/cross_beams.json", 3, &["cross", "table", "crate"]),
    (
        "handmade/cylinder_off_beam.json",
        1,
        &["seesaw", "bench", "crane"],
    ),
    ("handmade/cube_mostly_off.json", 1, &["step", "box", "cube"]),
    (
        "handmade/tower_cubes.json",
        2,
        &["tower", "pillar", "column"],
    ),
];

struct FixtureDesigner {
    fixtures: PathBuf,
}

impl Designer for FixtureDesigner {
    fn kind(&self) -> &'static str {
        "fixture"
    }
    fn draft<'a>(&'a self, job: &'a CandidateJob) -> BoxFuture<'a, Draft> {
        Box::pin(async move {
            let (file, _, _) = CANDIDATES[job.index];
            let mut design = Design::from_file(&self.fixtures.join(file)).expect("fixture design");
            assign_types(&mut design, &job.config.blockset).expect("fixture fits the printed set");
            Draft {
                design: Some(design),
                ..Draft::default()
            }
        })
    }
}

struct FixtureJudge;

impl Judge for FixtureJudge {
    fn rate<'a>(
        &'a self,
        index: usize,
        _tag: &'a str,
        _views: &'a [&'a [u8]],
        _transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Rating> {
        Box::pin(async move {
            let (_, score, guesses) = CANDIDATES[index];
            Rating {
                score: Some(score),
                description: Some("a fixture design (scripted judge)".into()),
                guesses: guesses.iter().map(|g| g.to_string()).collect(),
                target_in_guesses: guesses.contains(&"table"),
                reason: Some(format!("scripted rating {score}")),
                ..Rating::default()
            }
        })
    }
    fn compare<'a>(
        &'a self,
        _label: &'a str,
        _first: &'a [u8],
        _second: &'a [u8],
        _transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Comparison> {
        Box::pin(async move {
            Comparison {
                choice: Some(Choice::A),
                ..Comparison::default()
            }
        })
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.first().map_or("fixtures/run", String::as_str));
    let size: u32 = args.get(1).map_or(256, |s| s.parse().expect("image size"));
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures");
    let mut cfg = DesignConfig::new("table", BlockSet::printed());
    cfg.candidates = CANDIDATES.len();
    cfg.model = "scripted".into();
    cfg.image_size = size;
    let cfg = Arc::new(cfg);
    let setup = RunSetup {
        config: cfg,
        designer: Arc::new(FixtureDesigner { fixtures }),
        judge: Arc::new(FixtureJudge),
        progress: Arc::new(Silent),
        endpoint: "none (scripted fixture run)".into(),
        cache: CacheInfo {
            enabled: false,
            dir: None,
        },
        http: None,
    };
    let folder = RunFolder::prepare(&out).expect("run folder");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let report = rt
        .block_on(run_design(setup, folder))
        .expect("the fixture run");
    let best = report.best.as_ref().expect("a best design");
    println!(
        "wrote {}: {} candidates, best {} ({} blocks, stable {})",
        out.display(),
        report.candidates.len(),
        best.candidate,
        best.blocks,
        best.stable
    );
}
