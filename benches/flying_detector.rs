//! The detector at flight settings on this machine: frames a second on a
//! rendered 640 x 640 patrol frame, 2 ONNX Runtime threads, for the whole
//! frame alone (the baseline) against sliced inference (tiles of
//! `GUARD_BENCH_TILE` px, default 256, with the whole frame), FP32
//! against INT8, and a frame's tiles in one batched run against one run
//! each. Interleaved in one run, medians, ratios to the baseline printed.
//!
//! Models: `GUARD_BENCH_FP32` (default the committed low-camera model, whose
//! batch axis is fixed: its tiles run one by one), `GUARD_BENCH_FP32_BATCH`
//! (default `out/models/deer-low-dyn.onnx`, from
//! `scripts/gen/dynamic_batch.py`) and `GUARD_BENCH_INT8` (default
//! `out/models/deer-low-int8.onnx`, from `scripts/train/quantize_int8.py`);
//! a missing one is skipped, saying so. Run with
//! `cargo bench --bench flying_detector`.

mod common;

use guard_adapters::onnx::{Detector, DetectorConfig, Thresholds};
use guard_core::vision::tiles::Tiling;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn path(var: &str, default: &str) -> PathBuf {
    std::env::var_os(var).map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join(default),
        PathBuf::from,
    )
}

struct Row {
    name: String,
    det: Detector,
    ms: Vec<f64>,
}

fn main() {
    let Some(img) = common::herd_frame() else {
        return;
    };
    let tile: u32 = std::env::var("GUARD_BENCH_TILE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let models = [
        (
            "FP32",
            path("GUARD_BENCH_FP32", "fixtures/models/deer-low-yolov5nu.onnx"),
        ),
        (
            "FP32 batched",
            path("GUARD_BENCH_FP32_BATCH", "out/models/deer-low-dyn.onnx"),
        ),
        (
            "INT8 batched",
            path("GUARD_BENCH_INT8", "out/models/deer-low-int8.onnx"),
        ),
    ];
    let mut rows = Vec::new();
    for (name, model) in &models {
        if !model.is_file() {
            println!("{name}: skipped, no {}", model.display());
            continue;
        }
        for tiling in [None, Some(Tiling::of(tile))] {
            if tiling.is_none() && name.ends_with("batched") && name.starts_with("FP32") {
                // The same model as "FP32" for the whole frame alone.
                continue;
            }
            let cfg = DetectorConfig {
                threads: 2,
                min_confidence: Thresholds::one(0.25),
                tiling,
                ..DetectorConfig::default()
            };
            match Detector::load(model, cfg) {
                Ok(det) => rows.push(Row {
                    name: format!(
                        "{name}, {}",
                        if tiling.is_some() {
                            format!("tiles of {tile} px and the whole frame")
                        } else {
                            "the whole frame alone".into()
                        }
                    ),
                    det,
                    ms: Vec::new(),
                }),
                Err(e) => println!("{name}: skipped, {e}"),
            }
        }
    }
    if rows.is_empty() {
        return;
    }
    for r in &mut rows {
        r.det.detect(&img).expect("warm-up");
    }
    let n = 40;
    for _ in 0..n {
        for r in &mut rows {
            let s = Instant::now();
            black_box(r.det.detect(&img).expect("detect"));
            r.ms.push(s.elapsed().as_secs_f64() * 1e3);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let base = median(&mut rows[0].ms);
    println!(
        "\n== the detector at flight settings: a 640 x 640 patrol frame, 2 threads (median of {n}, interleaved, same run) =="
    );
    for r in &mut rows {
        let m = median(&mut r.ms);
        let views = r.det.views(img.width, img.height).len();
        println!(
            "{}: {} run(s) of {} px{}, {m:.1} ms, {:.1} frames/s, {:.2}x the baseline's time",
            r.name,
            views,
            r.det.input_side(),
            if views > 1 && r.det.batches_tiles() {
                " in one batch"
            } else {
                ""
            },
            1e3 / m,
            m / base
        );
    }
}
