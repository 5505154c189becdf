//! A reference picture (`design --image`) through the real client and a scripted
//! loopback model: the picture goes with every design stage (describe, plan, order,
//! positions: one conversation), with the feedback round (a fresh one), with the
//! rating's second turn ("how well does the render match the reference picture")
//! and with the knockout; not with the blind first rating turn. The run folder keeps
//! the source picture, what was understood, and its hash.

mod support;

use blox_core::BlockSet;
use blox_design::prompts::Stage;
use blox_design::{DesignConfig, Reference, RunFolder, run_design};
use blox_vlm::testkit::{Recorded, Reply, ScriptServer};
use blox_vlm::types::png_data_url;
use blox_vlm::{HttpVlm, Vlm, VlmConfig};
use std::collections::HashSet;
use std::sync::Arc;
use std::time::Duration;
use support::*;

/// A small PNG: a red house-like block on white.
fn picture() -> Vec<u8> {
    let img = image::RgbImage::from_fn(48, 40, |x, y| {
        image::Rgb(if (10..38).contains(&x) && (12..40).contains(&y) {
            [200, 40, 30]
        } else {
            [255, 255, 255]
        })
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// Candidate 0 first answers a design that falls (a feedback round follows);
/// both candidates rate 4, so the knockout compares them.
fn script(r: &Recorded) -> Reply {
    let k = r.seed().unwrap_or(0) % 1000;
    match stage_of(r).0 {
        Stage::Positions if k == 0 => Reply::chat(design_answer("giraffe_unstable")),
        Stage::Positions => Reply::chat(design_answer("giraffe_a")),
        Stage::Feedback => Reply::chat(design_answer("giraffe_a")),
        Stage::RateDescribe => Reply::chat("{\"description\": \"d\", \"guesses\": [\"house\"]}"),
        Stage::RateScore => Reply::chat("{\"rating\": 4, \"reason\": \"the walls\"}"),
        Stage::Compare => Reply::chat("{\"better\": \"A\"}"),
        _ => Reply::chat("A red house: walls and a roof."),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_picture_goes_to_every_stage_and_the_rating() {
    let server = ScriptServer::start(script);
    let mut c = VlmConfig::new(server.url());
    c.request_timeout = Duration::from_secs(10);
    let vlm: Arc<dyn Vlm> = Arc::new(HttpVlm::new(c).unwrap());
    let png = picture();
    let mut cfg = DesignConfig::new("house", BlockSet::printed());
    cfg.candidates = 2;
    cfg.image_size = 96;
    cfg.look_rounds = 0;
    cfg.reference = Some(Reference {
        file: "house.png".into(),
        sha256: "ab".repeat(32),
        copy: "input.png".into(),
        mask_px: [28, 28],
        understood: "plain background #ffffff; a filled shape".into(),
        bytes: png.clone(),
        png: png.clone(),
        understood_png: png.clone(),
        mask: vec![true; 28 * 28],
    });
    let out = temp_dir("reference").join("run");
    let setup = vlm_setup(vlm, cfg, server.url(), None, None);
    let report = run_design(setup, RunFolder::prepare(&out).unwrap())
        .await
        .unwrap();
    assert!(report.best.is_some(), "{:?}", report.failures);

    let url = png_data_url(&png);
    let mut seen = HashSet::new();
    for r in server.requests() {
        let (stage, _) = stage_of(&r);
        seen.insert(format!("{stage:?}"));
        let has = r.raw.contains(&url);
        match stage {
            // Blind: told neither the target nor shown the picture.
            Stage::RateDescribe => assert!(!has, "the blind turn must not see the picture"),
            _ => assert!(has, "{stage:?}: the picture is not in the request"),
        }
        match stage {
            Stage::RateScore => {
                assert!(
                    r.last_images().contains(&url),
                    "rating: attached to its question"
                );
                assert!(
                    r.last_text()
                        .contains("How well does the render match the reference picture?"),
                    "{}",
                    r.last_text()
                );
            }
            Stage::Describe => {
                assert!(r.last_images().contains(&url));
                assert!(r.last_text().contains("make the model look like this"));
            }
            Stage::Plan | Stage::Order | Stage::Positions => {
                assert!(
                    r.last_text()
                        .contains("Keep to the reference picture above")
                );
            }
            Stage::Feedback => {
                assert_eq!(
                    r.last_images().last(),
                    Some(&url),
                    "feedback: the last image"
                );
            }
            Stage::Compare => assert_eq!(r.last_images().len(), 3, "A, B and the picture"),
            _ => {}
        }
    }
    for stage in [
        "Describe",
        "Plan",
        "Order",
        "Positions",
        "Feedback",
        "RateDescribe",
        "RateScore",
        "Compare",
    ] {
        assert!(seen.contains(stage), "no {stage} request: {seen:?}");
    }

    // The run folder: the picture as given, what was understood, its hash.
    assert_eq!(std::fs::read(out.join("input.png")).unwrap(), png);
    assert!(out.join("input-understood.png").is_file());
    let design: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("best/design.json")).unwrap())
            .unwrap();
    assert_eq!(design["reference_picture"]["sha256"], "ab".repeat(32));
    assert_eq!(
        design["reference_picture"]["mask_px"],
        serde_json::json!([28, 28])
    );
    // The design's front view against the mask (a square): a number between 0 and 1.
    let iou = design["reference_picture"]["front_view_iou"]
        .as_f64()
        .unwrap();
    assert!(iou > 0.0 && iou <= 1.0, "{iou}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Reference picture `house.png`") && md.contains(&"ab".repeat(32)));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["reference"]["file"], "house.png");
}
