//! Optional learned segmenter (cargo feature `onnx`): a user-supplied SAM-style
//! ONNX model run by ONNX Runtime, which is loaded at run time (`ort` with
//! `load-dynamic`), so nothing is downloaded or linked at build time.
//!
//! Model interface (an "automatic mask generator" wrapper; see docs/perception.md):
//! one float32 input `[1, 3, H, W]`, the RGB frame scaled to 0-1, and a first
//! output `[1, N, H', W']` of mask logits (a pixel is in mask i where the logit is
//! above 0). Fixed input sizes are met by resizing the frame (nearest pixel); masks
//! of another size are scaled back the same way. The masks then go through the same
//! filters, RANSAC top planes and measurements as the classical segmenter's regions
//! ([`crate::perceive_with_masks`]).
//!
//! The runtime library: `ORT_DYLIB_PATH`, else the path given, else the system's
//! `libonnxruntime.so`; the `onnxruntime` wheel on PyPI ships one
//! (`onnxruntime/capi/libonnxruntime.so.*`).

use crate::camera::CameraModel;
use crate::error::PerceptionError;
use crate::frame::RgbdFrame;
use crate::pipeline::perceive_with_masks;
use crate::report::{PerceptionParams, PerceptionReport};
use crate::tray::Tray;
use blox_core::{BlockSet, Problem};
use ort::session::Session;
use ort::value::{Tensor, ValueType};
use std::path::Path;

/// Largest model file read (2 GiB, protobuf's own limit for one ONNX file).
pub const MAX_MODEL_BYTES: u64 = 2 << 30;

/// A loaded segmentation model.
pub struct OnnxSegmenter {
    session: Session,
    // The environment must outlive the session.
    _env: ort::environment::Environment,
    input: String,
    /// Fixed input size `(W, H)`, or `None` for a dynamic one.
    fixed: Option<(usize, usize)>,
}

/// ONNX Runtime allows one environment per process: it is made once and shared.
static ENV: std::sync::Mutex<Option<ort::environment::Environment>> = std::sync::Mutex::new(None);

fn environment(lib: &Path) -> Result<ort::environment::Environment, PerceptionError> {
    let mut env = ENV.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(e) = env.as_ref() {
        return Ok(e.clone());
    }
    let built = ort::init_from(lib)
        .map_err(|e| {
            PerceptionError::input(
                "ONNX Runtime",
                Problem::new(format!("cannot load {}: {e}", lib.display())).allowed(
                    "ORT_DYLIB_PATH=/path/to/libonnxruntime.so (pip install onnxruntime; it is in onnxruntime/capi/)",
                ),
            )
        })?
        .with_name("blox-perception")
        .build()
        .map_err(|e| ort_error("cannot start ONNX Runtime", e))?;
    *env = Some(built.clone());
    Ok(built)
}

fn ort_error(what: &str, e: impl std::fmt::Display) -> PerceptionError {
    PerceptionError::input("ONNX segmenter", Problem::new(format!("{what}: {e}")))
}

impl OnnxSegmenter {
    /// Loads ONNX Runtime (`library`, else `ORT_DYLIB_PATH`, else the system's) and
    /// the model file.
    pub fn new(model: &Path, library: Option<&Path>) -> Result<Self, PerceptionError> {
        let bytes = blox_core::json::read_bytes_at_most(model, MAX_MODEL_BYTES)?;
        Self::from_bytes(&bytes, library)
    }

    /// Like [`OnnxSegmenter::new`] with the model's bytes.
    pub fn from_bytes(model: &[u8], library: Option<&Path>) -> Result<Self, PerceptionError> {
        let lib = std::env::var_os("ORT_DYLIB_PATH")
            .filter(|p| !p.is_empty())
            .map(std::path::PathBuf::from)
            .or_else(|| library.map(Path::to_path_buf))
            .unwrap_or_else(|| {
                format!(
                    "{}onnxruntime{}",
                    std::env::consts::DLL_PREFIX,
                    std::env::consts::DLL_SUFFIX
                )
                .into()
            });
        let env = environment(&lib)?;
        let session = Session::builder(&env)
            .and_then(|mut b| b.commit_from_memory(model))
            .map_err(|e| ort_error("cannot load the model", e))?;
        let Some(first) = session.inputs().first() else {
            return Err(ort_error("the model", "has no inputs"));
        };
        let input = first.name().to_owned();
        let fixed = match first.dtype() {
            ValueType::Tensor { shape, .. } if shape.len() == 4 => {
                let (h, w) = (shape[2], shape[3]);
                (h > 0 && w > 0).then_some((w as usize, h as usize))
            }
            ValueType::Tensor { shape, .. } => {
                return Err(ort_error(
                    "the model's input",
                    format!("has shape {shape:?}, not [1, 3, H, W]"),
                ));
            }
            other => {
                return Err(ort_error(
                    "the model's input",
                    format!("is {other:?}, not a tensor"),
                ));
            }
        };
        if session.outputs().is_empty() {
            return Err(ort_error("the model", "has no outputs"));
        }
        Ok(OnnxSegmenter {
            session,
            _env: env,
            input,
            fixed,
        })
    }

    /// Runs the model: one mask per output channel, at the frame's size.
    pub fn masks(&mut self, frame: &RgbdFrame) -> Result<Vec<Vec<bool>>, PerceptionError> {
        frame.check()?;
        let (fw, fh) = (frame.width as usize, frame.height as usize);
        let (w, h) = self.fixed.unwrap_or((fw, fh));
        let mut data = vec![0f32; 3 * w * h];
        for y in 0..h {
            let sy = (y * fh / h).min(fh - 1);
            for x in 0..w {
                let sx = (x * fw / w).min(fw - 1);
                let k = 3 * (sy * fw + sx);
                for c in 0..3 {
                    data[c * w * h + y * w + x] = frame.rgb[k + c] as f32 / 255.0;
                }
            }
        }
        let tensor = Tensor::from_array(([1usize, 3, h, w], data))
            .map_err(|e| ort_error("cannot make the input tensor", e))?;
        let outputs = self
            .session
            .run(ort::inputs![self.input.as_str() => tensor])
            .map_err(|e| ort_error("the model failed", e))?;
        let (shape, logits) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| ort_error("the model's first output", e))?;
        let dims: Vec<i64> = shape.iter().copied().collect();
        let (n, mh, mw) = match dims.as_slice() {
            [1, n, mh, mw] | [n, mh, mw] => (*n as usize, *mh as usize, *mw as usize),
            _ => {
                return Err(ort_error(
                    "the model's first output",
                    format!("has shape {dims:?}, not [1, N, H, W] mask logits"),
                ));
            }
        };
        if mh == 0 || mw == 0 || logits.len() != n * mh * mw {
            return Err(ort_error(
                "the model's first output",
                format!("is empty or inconsistent: {dims:?}"),
            ));
        }
        Ok((0..n)
            .map(|i| {
                let plane = &logits[i * mh * mw..(i + 1) * mh * mw];
                (0..fw * fh)
                    .map(|k| {
                        let (x, y) = (k % fw, k / fw);
                        plane[(y * mh / fh).min(mh - 1) * mw + (x * mw / fw).min(mw - 1)] > 0.0
                    })
                    .collect()
            })
            .collect())
    }

    /// The whole pipeline with this model's masks as the regions.
    pub fn perceive(
        &mut self,
        frame: &RgbdFrame,
        camera: &CameraModel,
        tray: &Tray,
        blockset: Option<&BlockSet>,
        params: &PerceptionParams,
    ) -> Result<PerceptionReport, PerceptionError> {
        let masks = self.masks(frame)?;
        perceive_with_masks(frame, camera, tray, blockset, params, &masks, "onnx")
    }
}

/// A one-operator model in the segmenter's interface, written as protobuf bytes by
/// hand: `masks = image - threshold`, so mask c holds the pixels whose colour channel
/// c is above `threshold` (0-1). For tests and for checking an installation.
pub fn threshold_model(threshold: f32) -> Vec<u8> {
    fn varint(mut v: u64, out: &mut Vec<u8>) {
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                out.push(b);
                return;
            }
            out.push(b | 0x80);
        }
    }
    fn field_varint(f: u32, v: u64, out: &mut Vec<u8>) {
        varint((f as u64) << 3, out);
        varint(v, out);
    }
    fn field_bytes(f: u32, bytes: &[u8], out: &mut Vec<u8>) {
        varint(((f as u64) << 3) | 2, out);
        varint(bytes.len() as u64, out);
        out.extend_from_slice(bytes);
    }
    // TensorShapeProto with symbolic dims (`dim_param`).
    fn shape(names: &[&str]) -> Vec<u8> {
        let mut s = Vec::new();
        for n in names {
            let mut d = Vec::new();
            field_bytes(2, n.as_bytes(), &mut d);
            field_bytes(1, &d, &mut s);
        }
        s
    }
    fn value_info(name: &str, dims: &[&str]) -> Vec<u8> {
        let mut tensor = Vec::new();
        field_varint(1, 1, &mut tensor); // elem_type FLOAT
        field_bytes(2, &shape(dims), &mut tensor);
        let mut ty = Vec::new();
        field_bytes(1, &tensor, &mut ty); // tensor_type
        let mut vi = Vec::new();
        field_bytes(1, name.as_bytes(), &mut vi);
        field_bytes(2, &ty, &mut vi);
        vi
    }
    let mut node = Vec::new();
    field_bytes(1, b"image", &mut node);
    field_bytes(1, b"threshold", &mut node);
    field_bytes(2, b"masks", &mut node);
    field_bytes(3, b"sub", &mut node);
    field_bytes(4, b"Sub", &mut node);
    let mut init = Vec::new();
    field_varint(2, 1, &mut init); // data_type FLOAT; no dims: a scalar
    field_bytes(4, &threshold.to_le_bytes(), &mut init); // packed float_data
    field_bytes(8, b"threshold", &mut init);
    let mut graph = Vec::new();
    field_bytes(1, &node, &mut graph);
    field_bytes(2, b"threshold_masks", &mut graph);
    field_bytes(5, &init, &mut graph);
    field_bytes(11, &value_info("image", &["N", "C", "H", "W"]), &mut graph);
    field_bytes(12, &value_info("masks", &["N", "C", "H", "W"]), &mut graph);
    let mut opset = Vec::new();
    field_bytes(1, b"", &mut opset);
    field_varint(2, 13, &mut opset);
    let mut model = Vec::new();
    field_varint(1, 8, &mut model); // ir_version
    field_bytes(2, b"blox-perception", &mut model);
    field_bytes(7, &graph, &mut model);
    field_bytes(8, &opset, &mut model);
    model
}
