//! `bloxnet design --image PICTURE [WORD]` and `bloxnet silhouettes show --image`:
//! the binary on pictures drawn here. Offline the picture is the silhouette; with a
//! VLM (a loopback script) it is the reference of the stages; bad pictures exit 2
//! with what was seen and what to try, and write nothing.

mod support;

use blox_design::prompts::Stage;
use blox_vlm::testkit::{Recorded, Reply, ScriptServer};
use std::path::{Path, PathBuf};
use support::{bin, expect_exit, read_json, tmp_dir};

/// A red box under a blue roof on white, as PNG, in `dir/name`.
fn house(dir: &Path, name: &str) -> PathBuf {
    let img = image::RgbImage::from_fn(160, 160, |x, y| {
        image::Rgb(if (40..120).contains(&x) && (85..146).contains(&y) {
            [205, 40, 35]
        } else if (32..128).contains(&x) && (55..85).contains(&y) {
            [35, 70, 175]
        } else {
            [255, 255, 255]
        })
    });
    let p = dir.join(name);
    img.save(&p).unwrap();
    p
}

#[test]
fn a_picture_is_designed_offline_and_recorded_in_the_run_folder() {
    let d = tmp_dir("design-image");
    let pic = house(&d, "my house.png");
    let out = d.join("run");
    let o = expect_exit(
        bin()
            .args(["design", "--image"])
            .arg(&pic)
            .arg("--out")
            .arg(&out),
        0,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("picture my house.png"), "{err}");
    // Named after the file; the copy, what was understood, the hash.
    let design = read_json(&out.join("best/design.json"));
    assert_eq!(design["name"], "my house");
    assert_eq!(design["colors"], "from the picture");
    assert!(
        design["front_view_iou"].as_f64().unwrap() >= 0.7,
        "{design}"
    );
    let sha = design["reference_picture"]["sha256"].as_str().unwrap();
    assert_eq!(sha.len(), 64);
    assert_eq!(
        std::fs::read(out.join("input.png")).unwrap(),
        std::fs::read(&pic).unwrap()
    );
    assert!(out.join("input-understood.png").is_file());
    assert!(out.join("best/silhouette.png").is_file());
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains(sha) && md.contains("front-view IoU"), "{md}");
    // The word names it.
    let out2 = d.join("run2");
    expect_exit(
        bin()
            .args(["design", "cottage", "--image"])
            .arg(&pic)
            .arg("--out")
            .arg(&out2),
        0,
    );
    assert_eq!(read_json(&out2.join("best/design.json"))["name"], "cottage");
}

#[test]
fn bad_pictures_exit_2_saying_what_was_seen() {
    let d = tmp_dir("design-image-bad");
    let blank = d.join("blank.png");
    image::RgbImage::from_pixel(64, 64, image::Rgb([30, 160, 60]))
        .save(&blank)
        .unwrap();
    let text = d.join("notes.png");
    std::fs::write(&text, "not a picture").unwrap();
    let big = d.join("big.png");
    image::RgbImage::from_fn(64, 64, |x, y| {
        image::Rgb(if (x + y) % 2 == 0 {
            [0, 0, 0]
        } else {
            [250, 250, 250]
        })
    })
    .save(&big)
    .unwrap();
    for (pic, says) in [
        (&blank, "all background"),
        (&text, "not a picture"),
        (&big, "no plain background"),
    ] {
        let out = d.join("out");
        let o = expect_exit(
            bin()
                .args(["design", "--image"])
                .arg(pic)
                .arg("--out")
                .arg(&out),
            2,
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says) && err.contains("try"), "{pic:?}: {err}");
        assert!(!out.exists(), "nothing written for {pic:?}");
    }
    let o = expect_exit(
        bin()
            .args(["silhouettes", "show", "--image"])
            .arg(d.join("missing.jpg"))
            .args(["-o"])
            .arg(d.join("x.png")),
        2,
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.jpg"));
}

#[test]
fn silhouettes_show_shows_what_was_understood() {
    let d = tmp_dir("show-image");
    let pic = house(&d, "house.png");
    let png = d.join("understood.png");
    let o = expect_exit(
        bin()
            .args(["silhouettes", "show", "--image"])
            .arg(&pic)
            .arg("-o")
            .arg(&png)
            .arg("--json"),
        0,
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["understood"]["kind"], "filled shape");
    assert_eq!(v["understood"]["colours"], true);
    assert_eq!(v["understood"]["mask_px"], serde_json::json!([96, 91]));
    let img = image::open(&png).unwrap();
    assert_eq!(img.height(), 240);
    let help = expect_exit(bin().args(["design", "--help"]), 0);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("--image <PICTURE>") && help.contains("line sketch"),
        "{help}"
    );
}

#[test]
fn with_a_vlm_the_picture_is_the_reference() {
    let s = ScriptServer::start(|r: &Recorded| match Stage::of_prompt(&r.last_text()) {
        Some(Stage::Positions) | Some(Stage::Repair) | Some(Stage::Feedback) => {
            let p = concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../blox-design/tests/fixtures/giraffe_a.json"
            );
            Reply::chat(format!(
                "```json\n{}\n```",
                std::fs::read_to_string(p).unwrap()
            ))
        }
        Some(Stage::RateDescribe) => {
            Reply::chat("{\"description\": \"d\", \"guesses\": [\"house\"]}")
        }
        Some(Stage::RateScore) => Reply::chat("{\"rating\": 4}"),
        Some(Stage::Compare) => Reply::chat("{\"better\": \"A\"}"),
        _ => Reply::chat("Walls and a roof."),
    });
    let d = tmp_dir("design-image-vlm");
    let pic = house(&d, "house.png");
    let out = d.join("run");
    expect_exit(
        bin()
            .args(["design", "house", "--image"])
            .arg(&pic)
            .args([
                "--candidates",
                "1",
                "--look-rounds",
                "0",
                "--vlm-url",
                &s.url(),
                "--out",
            ])
            .arg(&out),
        0,
    );
    let reqs = s.requests();
    let describe = reqs
        .iter()
        .find(|r| Stage::of_prompt(&r.last_text()) == Some(Stage::Describe))
        .unwrap();
    assert_eq!(
        describe.last_images().len(),
        1,
        "the picture comes with describe"
    );
    assert!(describe.last_text().contains("house"));
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["designer"], "vlm");
    assert_eq!(report["reference"]["file"], "house.png");
    assert!(out.join("input.png").is_file());
}
