//! The learned-segmenter path (feature `onnx`), with a one-operator model the test
//! writes itself (`masks = image - 0.5`) and ONNX Runtime loaded at run time.
//!
//! Run with the runtime from the PyPI wheel:
//! `pip download --no-deps onnxruntime -d /tmp/ort && unzip -o /tmp/ort/*.whl 'onnxruntime/capi/*' -d /tmp/ort`
//! then `ORT_DYLIB_PATH=$(ls /tmp/ort/onnxruntime/capi/libonnxruntime.so.*) cargo test -p blox-perception --features onnx --test onnx -- --ignored`.
//! The tests are `#[ignore]`d so that a run without the runtime (CI builds them with
//! the feature) reports them as ignored rather than passed; run with `--ignored`
//! and no runtime, they fail and say what is missing.
#![cfg(feature = "onnx")]

use blox_core::BlockSet;
use blox_perception::eval::score_frame;
use blox_perception::onnx::{OnnxSegmenter, threshold_model};
use blox_perception::synth::{SynthParams, generate};
use blox_perception::{PerceptionParams, perceive};

fn require_runtime() {
    let ok = std::env::var_os("ORT_DYLIB_PATH").is_some_and(|p| std::path::Path::new(&p).exists());
    assert!(
        ok,
        "ORT_DYLIB_PATH is not set to libonnxruntime.so (see this file's header)"
    );
}

#[test]
#[ignore = "needs libonnxruntime: set ORT_DYLIB_PATH and pass --ignored"]
fn a_tiny_model_segments_a_frame_like_the_classical_pipeline() {
    require_runtime();
    let set = BlockSet::printed();
    let f = generate(
        &set,
        &SynthParams {
            seed: 21,
            blocks: 8,
            touch_probability: 0.0,
            ..SynthParams::default()
        },
    )
    .unwrap();
    let model = std::env::temp_dir().join("blox-threshold.onnx");
    std::fs::write(&model, threshold_model(0.5)).unwrap();
    let mut seg = OnnxSegmenter::new(&model, None).expect("model loads");
    let masks = seg.masks(&f.frame).unwrap();
    assert_eq!(masks.len(), 3, "one mask per colour channel");
    assert!(masks.iter().all(|m| m.len() == f.frame.len()));
    let r = seg
        .perceive(
            &f.frame,
            &f.camera,
            &f.tray,
            Some(&set),
            &PerceptionParams::default(),
        )
        .unwrap();
    assert_eq!(r.segmenter, "onnx");
    let s = score_frame(&f.truth.blocks, &r.detections);
    let classical = perceive(
        &f.frame,
        &f.camera,
        &f.tray,
        Some(&set),
        &PerceptionParams::default(),
    )
    .unwrap();
    let c = score_frame(&f.truth.blocks, &classical.detections);
    // Channels above 0.5 cover every block colour of the palette but dark blue, whose
    // blue channel does: all blocks are found, with the same accuracy.
    assert!(s.missed.is_empty() && s.spurious.is_empty(), "{s:?}");
    assert_eq!(s.matched.len(), c.matched.len());
    for e in &s.matched {
        assert!(
            e.position_mm < 3.0 && e.dimension_mm < 2.0 && e.type_ok,
            "{e:?}"
        );
    }
}

#[test]
#[ignore = "needs libonnxruntime: set ORT_DYLIB_PATH and pass --ignored"]
fn bad_models_and_libraries_are_errors() {
    require_runtime();
    let e = OnnxSegmenter::from_bytes(b"not a model", None)
        .err()
        .expect("garbage is refused");
    assert!(e.to_string().contains("model"), "{e}");
    let e = OnnxSegmenter::new(std::path::Path::new("/nonexistent.onnx"), None)
        .err()
        .unwrap();
    assert!(e.to_string().contains("nonexistent.onnx"), "{e}");
}
