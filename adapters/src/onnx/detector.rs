//! The deer detector: a YOLO model in ONNX Runtime. Letterbox to the
//! model's input size (read from the model), run, decode the output (the
//! YOLOv8/11 layout `[1, 4 + classes, N]` without objectness, or YOLOv5's
//! `[1, N, 5 + classes]`), map boxes back to the image, non-maximum
//! suppression (the core's). With a [`Tiling`], the frame is also cut
//! into overlapping tiles, each resized to the model's input (sliced
//! inference, as SAHI does for small objects from the air), run in one
//! batch when the model's batch axis is dynamic (else one after another),
//! and merged with the whole frame's detections (`guard_core::vision::tiles`).
//!
//! It only turns pixels into detections; what they mean on the map is the
//! core's business (`guard_core::vision`).

use super::image::{ImageError, RgbImage, letterbox_into};
use super::light::{Light, Thresholds};
use super::providers::{self, Choice, Provider};
use super::runtime;
use guard_core::vision::Detection;
use guard_core::vision::nms::nms;
use guard_core::vision::tiles::{Tile, Tiling, merge, tile_grid};
use ort::session::Session;
use ort::value::{TensorRef, ValueType};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How the detector runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// ONNX Runtime intra-op threads.
    pub threads: usize,
    /// Detections below their frame's light's threshold are dropped
    /// before NMS (a frame's light is read only when the two differ).
    pub min_confidence: Thresholds,
    /// NMS overlap, IoU (Ultralytics' default: 0.7).
    pub nms_iou: f64,
    /// Most detections kept per image.
    pub max_detections: usize,
    /// Sliced inference: tiles as well as the whole frame (`None`: the
    /// whole frame only).
    pub tiling: Option<Tiling>,
    /// Try TensorRT, then CUDA, before the CPU ([`providers`]); `false`:
    /// the CPU only.
    pub accelerate: bool,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            threads: 2,
            min_confidence: Thresholds::one(0.25),
            nms_iou: 0.7,
            max_detections: 300,
            tiling: None,
            accelerate: true,
        }
    }
}

/// The output layout of a YOLO export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// YOLOv8/11: `[1, 4 + classes, anchors]`, class scores only.
    V8 {
        /// Classes.
        classes: usize,
    },
    /// YOLOv5: `[1, anchors, 5 + classes]`, objectness times class score.
    V5 {
        /// Classes.
        classes: usize,
    },
    /// An end-to-end export with its own NMS (YOLOv10, YOLO26, or
    /// Ultralytics' `nms=True`): `[1, kept, 6]`, each row x1 y1 x2 y2
    /// score class, at most [`END_TO_END_MAX_ROWS`] rows.
    EndToEnd,
}

/// Most rows an end-to-end head is taken to have (Ultralytics keeps 300 by
/// default); a `[1, N, 6]` head with more rows is a one-class YOLOv5 head,
/// which has thousands of anchors at any input of 128 px or more.
pub const END_TO_END_MAX_ROWS: i64 = 1000;

/// Why detection failed.
#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    /// ONNX Runtime could not be loaded.
    #[error("{0}")]
    Runtime(String),
    /// The model is unreadable or not a YOLO detector GUARD understands.
    #[error("model {path}: {reason}")]
    Model {
        /// Model file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// An image could not be read.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// Inference failed.
    #[error("inference failed: {0}")]
    Run(String),
}

/// Where the time of one detection went.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Letterbox and normalisation.
    pub preprocess: Duration,
    /// ONNX Runtime's `Session::run`.
    pub inference: Duration,
    /// Decoding and NMS.
    pub postprocess: Duration,
}

/// A loaded detector.
pub struct Detector {
    session: Session,
    side: usize,
    layout: Option<Layout>,
    cfg: DetectorConfig,
    /// The batch axis is dynamic: every view of a frame goes in one run.
    batched: bool,
    /// The execution provider that runs it.
    provider: Choice,
    input: Vec<f32>,
    /// A tile's pixels, reused from frame to frame.
    tile: RgbImage,
    path: PathBuf,
}

fn model_err(path: &Path, reason: impl Into<String>) -> DetectorError {
    DetectorError::Model {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

impl Detector {
    /// Loads a model, checking that it has one image input `[1, 3, S, S]`
    /// (float) and a rank-3 float output.
    pub fn load(path: &Path, cfg: DetectorConfig) -> Result<Detector, DetectorError> {
        if let Some(t) = &cfg.tiling {
            t.check()
                .map_err(|e| model_err(path, format!("tiling: {e}")))?;
        }
        if !(cfg.threads >= 1 && cfg.threads <= 256) {
            return Err(model_err(
                path,
                format!("thread count {} out of range 1..=256", cfg.threads),
            ));
        }
        if path.is_dir() {
            let mut models: Vec<String> = std::fs::read_dir(path)
                .map(|d| {
                    d.flatten()
                        .map(|e| e.file_name().to_string_lossy().to_string())
                        .filter(|n| n.ends_with(".onnx"))
                        .collect()
                })
                .unwrap_or_default();
            models.sort();
            let hint = if models.is_empty() {
                "it holds no .onnx model".to_string()
            } else {
                format!("give one of its models: {}", models.join(", "))
            };
            return Err(model_err(
                path,
                format!("is a folder, not a model file; {hint}"),
            ));
        }
        if !path.is_file() {
            return Err(model_err(path, "no such file"));
        }
        let env = runtime::environment().map_err(DetectorError::Runtime)?;
        let builder = Session::builder(env).map_err(|e| model_err(path, e.to_string()))?;
        let builder = builder
            .with_intra_threads(cfg.threads)
            .map_err(|e| model_err(path, e.to_string()))?;
        let mut builder = builder
            .with_inter_threads(1)
            .map_err(|e| model_err(path, e.to_string()))?;
        let wanted: &[Provider] = if cfg.accelerate {
            &Provider::ORDER
        } else {
            &[Provider::Cpu]
        };
        let provider = providers::register(&mut builder, wanted);
        let session = builder
            .commit_from_file(path)
            .map_err(|e| model_err(path, format!("ONNX Runtime cannot load it: {e}")))?;
        let inputs = session.inputs();
        if inputs.len() != 1 {
            return Err(model_err(
                path,
                format!("expected one image input, found {}", inputs.len()),
            ));
        }
        let batched;
        let side = match inputs[0].dtype() {
            ValueType::Tensor { ty, shape, .. } => {
                if !matches!(ty, ort::value::TensorElementType::Float32) {
                    return Err(model_err(
                        path,
                        format!("input '{}' is {ty:?}, expected float32", inputs[0].name()),
                    ));
                }
                let dims: &[i64] = shape;
                if dims.len() != 4 || dims[1] != 3 || !(dims[0] == 1 || dims[0] == -1) {
                    return Err(model_err(
                        path,
                        format!(
                            "input '{}' has shape {dims:?}, expected [1, 3, S, S]",
                            inputs[0].name()
                        ),
                    ));
                }
                batched = dims[0] == -1;
                match (dims[2], dims[3]) {
                    (h, w) if h == w && (32..=4096).contains(&h) => h as usize,
                    (-1, -1) => 640,
                    (h, w) if h == w && h > 0 => {
                        return Err(model_err(
                            path,
                            format!("input is {h} x {w}: the side must be 32 to 4096 pixels"),
                        ));
                    }
                    (h, w) if h < 0 || w < 0 => {
                        return Err(model_err(
                            path,
                            format!(
                                "input is {h} x {w}: one side is dynamic and the other fixed; export both fixed or both dynamic"
                            ),
                        ));
                    }
                    (h, w) => {
                        return Err(model_err(
                            path,
                            format!("input is {h} x {w}: only square inputs are supported"),
                        ));
                    }
                }
            }
            other => {
                return Err(model_err(
                    path,
                    format!("input is {other:?}, expected an image tensor"),
                ));
            }
        };
        let outputs = session.outputs();
        let layout = match outputs.first().map(|o| o.dtype()) {
            Some(ValueType::Tensor {
                ty: ort::value::TensorElementType::Float32,
                shape,
                ..
            }) => {
                let dims: &[i64] = shape;
                if dims.len() != 3 {
                    return Err(model_err(
                        path,
                        format!("output has shape {dims:?}, expected rank 3 (a YOLO head)"),
                    ));
                }
                layout_of(dims[1], dims[2])
            }
            Some(other) => {
                return Err(model_err(
                    path,
                    format!("output is {other:?}, expected a float tensor"),
                ));
            }
            None => return Err(model_err(path, "the model has no output")),
        };
        Ok(Detector {
            session,
            side,
            layout,
            cfg,
            batched,
            provider,
            input: vec![0.0; 3 * side * side],
            tile: RgbImage {
                width: 0,
                height: 0,
                data: Vec::new(),
            },
            path: path.to_path_buf(),
        })
    }

    /// Side of the model's square input, pixels.
    pub fn input_side(&self) -> usize {
        self.side
    }

    /// The model file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The configuration.
    pub fn config(&self) -> DetectorConfig {
        self.cfg
    }

    /// Detections in an image, boxes in its pixels, most confident first.
    pub fn detect(&mut self, img: &RgbImage) -> Result<Vec<Detection>, DetectorError> {
        self.run(img).map(|(d, _, _)| d)
    }

    /// Detections, and the light the frame was read in when the thresholds
    /// differ by light (`None` when one threshold holds for every frame).
    pub fn detect_in_light(
        &mut self,
        img: &RgbImage,
    ) -> Result<(Vec<Detection>, Option<Light>), DetectorError> {
        self.run(img).map(|(d, _, light)| (d, light))
    }

    /// Detections and where the time went.
    pub fn detect_timed(
        &mut self,
        img: &RgbImage,
    ) -> Result<(Vec<Detection>, Timings), DetectorError> {
        self.run(img).map(|(d, t, _)| (d, t))
    }

    /// The execution provider chosen, and why those before it were not.
    pub fn provider(&self) -> &Choice {
        &self.provider
    }

    /// Whether every view of a frame goes through one ONNX Runtime run.
    pub fn batches_tiles(&self) -> bool {
        self.batched
    }

    /// The views a frame is run on: the whole frame (unless the tiling
    /// leaves it out), then the tiles; the whole frame alone without
    /// tiling or when it fits in one tile.
    pub fn views(&self, w: u32, h: u32) -> Vec<Tile> {
        let whole = [0, 0, w, h];
        let Some(t) = &self.cfg.tiling else {
            return vec![whole];
        };
        let grid = tile_grid(w, h, t);
        if grid.len() <= 1 {
            return vec![whole];
        }
        let mut v = Vec::with_capacity(grid.len() + 1);
        if t.whole_frame {
            v.push(whole);
        }
        v.extend(grid);
        v
    }

    fn run(
        &mut self,
        img: &RgbImage,
    ) -> Result<(Vec<Detection>, Timings, Option<Light>), DetectorError> {
        let t0 = Instant::now();
        let (light, floor) = self.cfg.min_confidence.for_frame(img);
        let views = self.views(img.width, img.height);
        let plane = 3 * self.side * self.side;
        if self.input.len() < plane * views.len() {
            self.input.resize(plane * views.len(), 0.0);
        }
        let mut boxes = Vec::with_capacity(views.len());
        for (k, v) in views.iter().enumerate() {
            let slot = &mut self.input[k * plane..(k + 1) * plane];
            let lb = if *v == [0, 0, img.width, img.height] {
                letterbox_into(img, self.side, slot)
            } else {
                crop_into(img, *v, &mut self.tile);
                letterbox_into(&self.tile, self.side, slot)
            };
            boxes.push(lb);
        }
        let t1 = Instant::now();
        let mut per_view = Vec::with_capacity(views.len());
        let mut t2 = t1;
        let batch = if self.batched { views.len() } else { 1 };
        for first in (0..views.len()).step_by(batch) {
            let n = batch.min(views.len() - first);
            let (found, done) = self.infer(first, n, floor)?;
            t2 = done;
            per_view.extend(found);
        }
        let mut dets = Vec::new();
        for ((raw, lb), v) in per_view.into_iter().zip(&boxes).zip(&views) {
            for mut d in nms(raw, self.cfg.nms_iou) {
                let b = lb.unmap(d.bbox_px, v[2], v[3]);
                let (x, y) = (f64::from(v[0]), f64::from(v[1]));
                d.bbox_px = [b[0] + x, b[1] + y, b[2] + x, b[3] + y];
                dets.push(d);
            }
        }
        let mut dets = match (&self.cfg.tiling, views.len()) {
            (Some(t), n) if n > 1 => merge(dets, self.cfg.nms_iou, t.merge_ios),
            _ => dets,
        };
        dets.truncate(self.cfg.max_detections);
        let t3 = Instant::now();
        Ok((
            dets,
            Timings {
                preprocess: t1 - t0,
                inference: t2 - t1,
                postprocess: t3 - t2,
            },
            light,
        ))
    }

    /// Runs the session alone on whatever input was last prepared (the
    /// benchmark's baseline: ONNX Runtime's own time).
    pub fn run_session_only(&mut self) -> Result<(), DetectorError> {
        let s = self.side;
        let t = TensorRef::from_array_view(([1usize, 3, s, s], &self.input[..3 * s * s]))
            .map_err(|e| DetectorError::Run(e.to_string()))?;
        let out = self
            .session
            .run(ort::inputs![t])
            .map_err(|e| DetectorError::Run(e.to_string()))?;
        drop(out);
        Ok(())
    }

    /// Runs views `first..first + n` of the prepared input in one run;
    /// each view's candidates (input pixels) at or above `floor`.
    fn infer(
        &mut self,
        first: usize,
        n: usize,
        floor: f64,
    ) -> Result<(Vec<Vec<Detection>>, Instant), DetectorError> {
        let s = self.side;
        let plane = 3 * s * s;
        let t = TensorRef::from_array_view((
            [n, 3, s, s],
            &self.input[first * plane..(first + n) * plane],
        ))
        .map_err(|e| DetectorError::Run(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![t])
            .map_err(|e| DetectorError::Run(e.to_string()))?;
        let done = Instant::now();
        let (shape, data) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| DetectorError::Run(e.to_string()))?;
        let dims: &[i64] = shape;
        if dims.len() != 3 || dims[0] != n as i64 || dims[1] <= 0 || dims[2] <= 0 {
            return Err(model_err(
                &self.path,
                format!("output came back as {dims:?} for a batch of {n}"),
            ));
        }
        let layout = self
            .layout
            .or_else(|| layout_of(dims[1], dims[2]))
            .ok_or_else(|| {
                model_err(
                    &self.path,
                    format!("output {dims:?} is neither a YOLOv8 nor a YOLOv5 head"),
                )
            })?;
        let (a, b) = (dims[1] as usize, dims[2] as usize);
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let view = data.get(k * a * b..(k + 1) * a * b).unwrap_or(&[]);
            out.push(decode(layout, a, b, view, floor).map_err(|e| model_err(&self.path, e))?);
        }
        Ok((out, done))
    }
}

/// The `[x, y, w, h]` part of an image, copied into `out` (its buffer
/// reused).
fn crop_into(img: &RgbImage, v: Tile, out: &mut RgbImage) {
    let [x, y, w, h] = v.map(|c| c as usize);
    let stride = img.width as usize * 3;
    out.data.clear();
    for row in y..y + h {
        out.data
            .extend_from_slice(&img.data[row * stride + x * 3..row * stride + (x + w) * 3]);
    }
    out.width = w as u32;
    out.height = h as u32;
}

/// The layout a `[1, a, b]` output has: YOLOv8 when the channel axis (4 +
/// classes) is the short one, end-to-end when there are six columns and
/// few rows, YOLOv5 when the anchors come first.
pub fn layout_of(a: i64, b: i64) -> Option<Layout> {
    if a <= 0 || b <= 0 {
        return None;
    }
    if b == 6 && a <= END_TO_END_MAX_ROWS {
        Some(Layout::EndToEnd)
    } else if a < b && a > 4 {
        Some(Layout::V8 {
            classes: (a - 4) as usize,
        })
    } else if b > 5 {
        Some(Layout::V5 {
            classes: (b - 5) as usize,
        })
    } else {
        None
    }
}

/// Candidate boxes (input pixels, x1 y1 x2 y2) at or above `min_conf`
/// from a `[1, a, b]` output; an error names a shape that does not fit the
/// layout.
pub fn decode(
    layout: Layout,
    a: usize,
    b: usize,
    data: &[f32],
    min_conf: f64,
) -> Result<Vec<Detection>, String> {
    let fits = match layout {
        Layout::V8 { classes } => a == 4 + classes,
        Layout::V5 { classes } => b == 5 + classes,
        Layout::EndToEnd => b == 6,
    };
    if !fits || data.len() < a * b {
        return Err(format!(
            "output [1, {a}, {b}] ({} values) does not fit the {layout:?} layout",
            data.len()
        ));
    }
    let mut out = Vec::new();
    let push =
        |out: &mut Vec<Detection>, cx: f32, cy: f32, w: f32, h: f32, conf: f32, class: usize| {
            if f64::from(conf) >= min_conf {
                let (cx, cy, w, h) = (f64::from(cx), f64::from(cy), f64::from(w), f64::from(h));
                out.push(Detection {
                    bbox_px: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
                    confidence: f64::from(conf),
                    class: class as u32,
                });
            }
        };
    match layout {
        Layout::V8 { classes } => {
            let n = b;
            for i in 0..n {
                let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
                for c in 0..classes {
                    let v = data[(4 + c) * n + i];
                    if v > best {
                        best = v;
                        cls = c;
                    }
                }
                push(
                    &mut out,
                    data[i],
                    data[n + i],
                    data[2 * n + i],
                    data[3 * n + i],
                    best,
                    cls,
                );
            }
        }
        Layout::V5 { classes } => {
            for row in data.chunks_exact(b).take(a) {
                let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
                for c in 0..classes {
                    if row[5 + c] > best {
                        best = row[5 + c];
                        cls = c;
                    }
                }
                push(&mut out, row[0], row[1], row[2], row[3], row[4] * best, cls);
            }
        }
        Layout::EndToEnd => {
            for row in data.chunks_exact(6).take(a) {
                let class = row[5];
                if !(class >= 0.0 && class.fract() == 0.0 && class < 65_536.0) {
                    continue;
                }
                let (w, h) = (row[2] - row[0], row[3] - row[1]);
                push(
                    &mut out,
                    row[0] + w / 2.0,
                    row[1] + h / 2.0,
                    w,
                    h,
                    row[4],
                    class as usize,
                );
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_told_apart_by_shape() {
        assert_eq!(layout_of(5, 2100), Some(Layout::V8 { classes: 1 }));
        assert_eq!(layout_of(84, 8400), Some(Layout::V8 { classes: 80 }));
        assert_eq!(layout_of(25200, 85), Some(Layout::V5 { classes: 80 }));
        assert_eq!(layout_of(6300, 6), Some(Layout::V5 { classes: 1 }));
        assert_eq!(layout_of(300, 6), Some(Layout::EndToEnd));
        assert_eq!(layout_of(3, 3), None);
    }

    #[test]
    fn both_layouts_decode_the_same_box() {
        // Anchor 1 of 3 holds a box at (100, 50), 20 x 10, score 0.8.
        let mut v8 = vec![0.0f32; 5 * 3];
        for (k, v) in [100.0, 50.0, 20.0, 10.0, 0.8].into_iter().enumerate() {
            v8[k * 3 + 1] = v;
        }
        let d8 = decode(Layout::V8 { classes: 1 }, 5, 3, &v8, 0.5).expect("v8");
        let mut v5 = vec![0.0f32; 3 * 6];
        v5[6..12].copy_from_slice(&[100.0, 50.0, 20.0, 10.0, 0.8, 1.0]);
        let d5 = decode(Layout::V5 { classes: 1 }, 3, 6, &v5, 0.5).expect("v5");
        let mut e2e = vec![0.0f32; 2 * 6];
        e2e[..6].copy_from_slice(&[90.0, 45.0, 110.0, 55.0, 0.8, 0.0]);
        e2e[6..].copy_from_slice(&[0.0, 0.0, 10.0, 10.0, 0.1, 0.0]);
        let de = decode(Layout::EndToEnd, 2, 6, &e2e, 0.5).expect("end-to-end");
        assert_eq!(d8.len(), 1);
        assert_eq!(d8, d5);
        assert_eq!(d8, de);
        assert_eq!(d8[0].bbox_px, [90.0, 45.0, 110.0, 55.0]);
        assert!((d8[0].confidence - 0.8).abs() < 1e-6);
    }

    #[test]
    fn a_shape_that_does_not_fit_its_layout_is_an_error() {
        let e = decode(Layout::V8 { classes: 1 }, 6, 3, &[0.0; 18], 0.5).expect_err("6 rows");
        assert!(e.contains("[1, 6, 3]"), "{e}");
        assert!(decode(Layout::V5 { classes: 1 }, 3, 6, &[0.0; 5], 0.5).is_err());
    }
}
