//! Detector benchmark: the trained model on a rendered 640 x 640 frame with
//! 2 ONNX Runtime threads. The baseline in the same run is ONNX Runtime's
//! own `Session::run` on the prepared input; the Rust pipeline adds the
//! letterbox, decoding and NMS. Also runs Ultralytics' Python `predict` on
//! the same ONNX file and image (when `.venv-train` has ultralytics) and
//! prints both ratios. The detector runs at the model card's thresholds, so
//! a card with a night threshold has the pipeline read each frame's light
//! as it does in flight. Targets: the pipeline within 10 % of the session,
//! and faster than Ultralytics. Run with `cargo bench --bench detector`;
//! `GUARD_BENCH_MODEL=M.onnx` benches another model file.

mod common;

use common::herd_frame as frame;
use criterion::{Criterion, criterion_group};
use guard_adapters::onnx::{Detector, DetectorConfig, light_of, read_card};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The committed model, or `GUARD_BENCH_MODEL` (e.g. the same weights
/// exported at another input size by `scripts/train/choose_input_size.sh`).
fn model() -> PathBuf {
    std::env::var_os("GUARD_BENCH_MODEL").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/deer-yolov8n.onnx"),
        PathBuf::from,
    )
}

fn detector() -> Option<Detector> {
    let mut cfg = DetectorConfig::default();
    match read_card(&model()) {
        Ok(Some(card)) => cfg.min_confidence = card.thresholds(),
        Ok(None) => {}
        Err(e) => {
            eprintln!("detector bench skipped: {e}");
            return None;
        }
    }
    match Detector::load(&model(), cfg) {
        Ok(d) => Some(d),
        Err(e) => {
            eprintln!("detector bench skipped: {e}");
            None
        }
    }
}

fn bench(c: &mut Criterion) {
    let (Some(img), Some(mut det)) = (frame(), detector()) else {
        return;
    };
    let mut g = c.benchmark_group("detect_640_frame_2_threads");
    g.sample_size(30).measurement_time(Duration::from_secs(6));
    det.detect(&img).expect("detect");
    g.bench_function("onnxruntime_session_run_baseline", |b| {
        b.iter(|| det.run_session_only().expect("run"))
    });
    g.bench_function("guard_pipeline", |b| {
        b.iter(|| black_box(det.detect(&img).expect("detect")))
    });
    g.finish();
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn ratios() {
    let (Some(img), Some(mut det)) = (frame(), detector()) else {
        return;
    };
    let n = 100;
    det.detect(&img).expect("detect");
    // Interleaved, so both see the same machine.
    let (mut session, mut pipeline, mut pre, mut post, mut light) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let s = Instant::now();
        black_box(light_of(black_box(&img)));
        light.push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        det.run_session_only().expect("run");
        session.push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let (d, t) = det.detect_timed(&img).expect("detect");
        pipeline.push(s.elapsed().as_secs_f64());
        pre.push(t.preprocess.as_secs_f64());
        post.push(t.postprocess.as_secs_f64());
        black_box(d);
    }
    let (s, p) = (median(session), median(pipeline));
    println!(
        "\n== detector on a 640 x 640 frame, model input {} px, 2 threads, threshold {} (median of {n}, same run) ==",
        det.input_side(),
        det.config().min_confidence
    );
    println!(
        "onnxruntime Session::run alone (baseline): {:.2} ms",
        s * 1e3
    );
    println!(
        "guard pipeline (preprocessing: light and letterbox {:.2} ms + run + decode and NMS {:.3} ms): {:.2} ms, {:.3}x the session ({:+.1} %)",
        median(pre) * 1e3,
        median(post) * 1e3,
        p * 1e3,
        p / s,
        (p / s - 1.0) * 100.0
    );
    println!(
        "of which reading the frame's light (done when the card has a night threshold): {:.3} ms",
        median(light) * 1e3
    );
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-train/bin/python");
    let png = std::env::temp_dir().join("guard-detector-bench.png");
    if guard_render::frame::write_png(&png, img.width, img.height, 3, &img.data).is_err()
        || !py.is_file()
    {
        println!(
            "Ultralytics predict: skipped (no .venv-train with ultralytics; scripts/train/setup_train.sh makes one)"
        );
        return;
    }
    let out = std::process::Command::new(&py)
        .arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scripts/bench/ultralytics_predict_bench.py"),
        )
        .args([
            model().to_str().unwrap_or_default(),
            png.to_str().unwrap_or_default(),
            "50",
        ])
        .arg(det.input_side().to_string())
        .arg("2")
        .output();
    let ms = out.ok().and_then(|o| {
        String::from_utf8_lossy(&o.stdout).lines().find_map(|l| {
            l.strip_prefix("ultralytics_predict_ms ")
                .and_then(|v| v.trim().parse::<f64>().ok())
        })
    });
    match ms {
        Some(u) => println!(
            "Ultralytics predict (Python, same ONNX file and image): {u:.2} ms; guard is {:.2}x faster",
            u / (p * 1e3)
        ),
        None => println!("Ultralytics predict: failed to run"),
    }
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
