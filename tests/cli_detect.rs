//! `guard detect` and `guard eval` end to end with ONNX Runtime: the test
//! heads in the YOLOv8, YOLOv5 and end-to-end layouts give their known
//! boxes; the trained model's
//! boxes match an independent pipeline on onnxruntime's Python API
//! (`scripts/check/ort_reference.py`) to 0.5 px; bad models, images and a missing
//! runtime get clear errors; a card's night threshold holds greyscale
//! frames to it; `guard eval` writes its metrics and curves and
//! `--calibrate` a sensing table the twin reads; `scripts/eval/model_card.py`
//! chooses a threshold per light, puts new tests into a card as it stands
//! and refuses reports scored at other thresholds.
//!
//! Needs onnxruntime and OpenCV in .venv (scripts/setup.sh); without them
//! these tests say why and pass, unless GUARD_REQUIRE_ONNX=1 (the test
//! command sets it).

mod common;

use common::{fixture, run, run_ok, tempdir};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The project's Python with onnxruntime and OpenCV.
fn python() -> Option<PathBuf> {
    common::venv_python("onnxruntime, cv2", "GUARD_REQUIRE_ONNX")
}

fn detect(model: &Path, image: &Path, extra: &[&str]) -> Vec<Value> {
    let mut args = vec![
        "detect",
        "--model",
        model.to_str().expect("p"),
        image.to_str().expect("p"),
    ];
    args.extend_from_slice(extra);
    let out = run_ok(&args);
    let v: Value = serde_json::from_slice(&out.stdout).expect("json");
    v[0]["detections"].as_array().expect("detections").clone()
}

fn boxes(v: &[Value]) -> Vec<[f64; 4]> {
    v.iter()
        .map(|d| {
            let b: Vec<f64> = d["bbox_px"]
                .as_array()
                .expect("box")
                .iter()
                .map(|x| x.as_f64().expect("n"))
                .collect();
            [b[0], b[1], b[2], b[3]]
        })
        .collect()
}

/// A 640 x 360 crop of a fixture render, so the letterbox pads.
fn wide_image(py: &Path, dir: &Path) -> PathBuf {
    let out = dir.join("wide.png");
    let src = fixture("render/day.png");
    let script = format!(
        "import cv2\nimg = cv2.imread({:?})\nimg = cv2.resize(img, (640, 640))[100:460, :]\ncv2.imwrite({:?}, img)\n",
        src.display().to_string(),
        out.display().to_string()
    );
    let st = std::process::Command::new(py)
        .args(["-c", &script])
        .status()
        .expect("python");
    assert!(st.success());
    out
}

#[test]
fn without_a_gpu_build_the_detector_falls_back_to_the_cpu_and_says_why() {
    let Some(_py) = python() else { return };
    // The PyPI CPU wheel has neither TensorRT's nor CUDA's provider.
    let out = run_ok(&[
        "detect",
        "--model",
        fixture("models/test/v8.onnx").to_str().expect("p"),
        fixture("render/day.png").to_str().expect("p"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(
            "on CPU (TensorRT: not in this build of ONNX Runtime; CUDA: not in this build of ONNX Runtime)"
        ),
        "{err}"
    );
}

#[test]
fn tiles_find_the_boxes_of_each_tile_and_one_batched_run_gives_the_same() {
    let Some(_py) = python() else { return };
    // fixtures/render/day.png is 480 x 480: tiles of 320 px without
    // overlap start at 0 and 160 (the last flush with the edge), four of
    // them and the whole frame. The test head's two strong boxes come
    // from each view, mapped into the frame.
    let img = fixture("render/day.png");
    let whole = detect(&fixture("models/test/v8.onnx"), &img, &["--tile", "none"]);
    assert_eq!(whole.len(), 2, "{whole:?}");
    let one_by_one = detect(
        &fixture("models/test/v8.onnx"),
        &img,
        &["--tile", "320:0", "--threshold", "0.5"],
    );
    let batched = detect(
        &fixture("models/test/v8_batch.onnx"),
        &img,
        &["--tile", "320:0", "--threshold", "0.5"],
    );
    assert_eq!(
        boxes(&one_by_one),
        boxes(&batched),
        "one run per view or one for all"
    );
    let b = boxes(&batched);
    assert_eq!(b.len(), 2 * 5, "{b:?}");
    // The top-left tile's first box: the head's (160, 200), 16 x 10 in its
    // input, which is the tile itself at 320 px.
    assert!(b.contains(&[152.0, 195.0, 168.0, 205.0]), "{b:?}");
    // The bottom-right tile's: offset by (160, 160).
    assert!(b.contains(&[312.0, 355.0, 328.0, 365.0]), "{b:?}");
    // The whole frame's (1.5 frame pixels to an input pixel).
    let near = |a: &[f64; 4], e: [f64; 4]| a.iter().zip(e).all(|(x, y)| (x - y).abs() < 1e-6);
    assert!(
        b.iter().any(|x| near(x, [228.0, 292.5, 252.0, 307.5])),
        "{b:?}"
    );
    // Bad tiling is refused with its reason.
    let out = run(&[
        "detect",
        "--model",
        fixture("models/test/v8.onnx").to_str().expect("p"),
        img.to_str().expect("p"),
        "--tile",
        "16",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("tile_px 16 is not in 32..=8192"), "{err}");
}

#[test]
fn every_yolo_layout_gives_the_known_boxes() {
    let Some(py) = python() else { return };
    let d = tempdir("detect-layouts");
    let img = fixture("render/day.png");
    let wide = wide_image(&py, &d);
    for model in [
        "models/test/v8.onnx",
        "models/test/v5.onnx",
        "models/test/e2e.onnx",
    ] {
        let m = fixture(model);
        // 480 x 480 into 320: scale 2/3, no padding. Box (160, 200, 16, 10)
        // in input pixels is x 152..168, y 195..205 -> 228..252, 292.5..307.5.
        let got = boxes(&detect(&m, &img, &[]));
        assert_eq!(
            got,
            vec![[228.0, 292.5, 252.0, 307.5], [319.5, 336.0, 340.5, 354.0]],
            "{model}"
        );
        // The low-confidence box comes back with a low threshold.
        assert_eq!(
            detect(&m, &img, &["--threshold", "0.01"]).len(),
            3,
            "{model}"
        );
        // 640 x 360: scale 0.5, 70 px of padding above: y 195..205 in the
        // input is (195 - 70) / 0.5 = 250 .. 270 in the image.
        let got = boxes(&detect(&m, &wide, &[]));
        assert_eq!(got[0], [304.0, 250.0, 336.0, 270.0], "{model}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_card_with_a_night_threshold_holds_infrared_frames_to_it() {
    let Some(py) = python() else { return };
    let d = tempdir("detect-night");
    // The test head gives boxes of confidence 0.9, 0.75 and 0.05 whatever
    // the image.
    let m = d.join("m.onnx");
    std::fs::copy(fixture("models/test/v8.onnx"), &m).expect("copy");
    std::fs::write(
        d.join("m.json"),
        r#"{"threshold": 0.3, "night_threshold": 0.8}"#,
    )
    .expect("card");
    let colour = fixture("render/day.png");
    let grey = d.join("grey.png");
    let script = format!(
        "import cv2\nimg = cv2.imread({:?})\ng = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)\ncv2.imwrite({:?}, cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))\n",
        colour.display().to_string(),
        grey.display().to_string()
    );
    let st = std::process::Command::new(&py)
        .args(["-c", &script])
        .status()
        .expect("python");
    assert!(st.success());
    let both = |extra: &[&str]| {
        let mut args = vec![
            "detect",
            "--model",
            m.to_str().expect("p"),
            colour.to_str().expect("p"),
            grey.to_str().expect("p"),
        ];
        args.extend_from_slice(extra);
        let out = run_ok(&args);
        let v: Value = serde_json::from_slice(&out.stdout).expect("json");
        (v, String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (v, err) = both(&[]);
    let confidences = |k: usize| -> Vec<f64> {
        v[k]["detections"]
            .as_array()
            .expect("detections")
            .iter()
            .map(|d| d["confidence"].as_f64().expect("c"))
            .collect()
    };
    // The colour frame at 0.3 keeps two boxes; the grey one, at 0.8, one.
    assert_eq!(v[0]["light"], "day");
    assert_eq!(v[1]["light"], "night");
    assert_eq!(confidences(0).len(), 2, "{v}");
    assert_eq!(confidences(1).len(), 1, "{v}");
    assert!((confidences(1)[0] - 0.9).abs() < 1e-6);
    assert!(err.contains("0.300 by day, 0.800 at night"), "{err}");
    // --threshold holds every frame to one threshold, and then no light is read.
    let (v, _) = both(&["--threshold", "0.5"]);
    for k in 0..2 {
        assert_eq!(v[k]["detections"].as_array().map(Vec::len), Some(2), "{v}");
        assert!(v[k].get("light").is_none(), "{v}");
    }
    // A night threshold outside 0..1 is named.
    std::fs::write(
        d.join("m.json"),
        r#"{"threshold": 0.3, "night_threshold": 1.8}"#,
    )
    .expect("card");
    let out = run(&[
        "detect",
        "--model",
        m.to_str().expect("p"),
        colour.to_str().expect("p"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("m.json") && err.contains("night_threshold 1.8 is not in 0..=1"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// A `guard eval` report as `scripts/eval/model_card.py` reads it: false
/// positives per empty frame falling linearly to 0 at `zero_at`, for the
/// whole set at 0.75 and per light `(name, empty frames, zero_at)`.
fn report(thresholds: (f64, Option<f64>), lights: &[(&str, u64, f64)]) -> Value {
    let curve = |zero_at: f64| -> Vec<[f64; 2]> {
        (1..100)
            .map(|k| {
                let t = f64::from(k) / 100.0;
                [t, (zero_at - t).max(0.0)]
            })
            .collect()
    };
    let mut r = serde_json::json!({
        "best_threshold": 0.2,
        "map50": 0.5,
        "threshold_used": thresholds.0,
        "false_positives_per_empty_image_curve": curve(0.75),
        "by_light": lights.iter().map(|(name, empty, zero_at)| serde_json::json!({
            "light": name,
            "empty_images": empty,
            "false_positives_per_empty_image_curve": curve(*zero_at),
        })).collect::<Vec<_>>(),
    });
    if let Some(n) = thresholds.1 {
        r["night_threshold_used"] = serde_json::json!(n);
    }
    r
}

#[test]
fn model_card_chooses_a_threshold_per_light_and_refuses_reports_at_others() {
    let Some(py) = python() else { return };
    let d = tempdir("model-card");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/eval/model_card.py");
    std::fs::write(d.join("m.train.json"), r#"{"run": "test"}"#).expect("train");
    let write = |name: &str, v: &Value| {
        let p = d.join(name);
        std::fs::write(&p, v.to_string()).expect("report");
        p.display().to_string()
    };
    // Day frames reach 0.1 false positives per empty frame at 0.4, dusk ones
    // at 0.6: colour frames together (10 empty frames each) at 0.5. Night
    // ones at 0.8.
    let lights = [("day", 10, 0.5), ("dusk", 10, 0.7), ("night", 5, 0.9)];
    let val = write("val.json", &report((0.2, None), &lights));
    let card_of = |extra: &[&str]| {
        let mut args = vec![
            script.display().to_string(),
            d.join("m").display().to_string(),
            "--val".into(),
            val.clone(),
            "--max-fp-per-empty".into(),
            "0.1".into(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        std::process::Command::new(&py)
            .args(&args)
            .output()
            .expect("python")
    };
    // The card written, or why none was.
    let card_ok = |extra: &[&str]| -> Value {
        let out = card_of(extra);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_str(&std::fs::read_to_string(d.join("m.json")).expect("card"))
            .expect("json")
    };
    let card_err = |extra: &[&str]| -> String {
        let out = card_of(extra);
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let card = card_ok(&["--night-threshold"]);
    assert_eq!(card["threshold"].as_f64(), Some(0.5), "{card}");
    assert_eq!(card["night_threshold"].as_f64(), Some(0.8), "{card}");
    // The card quotes reports without their curves.
    assert!(
        card["validation"]["by_light"][0]
            .get("false_positives_per_empty_image_curve")
            .is_none()
    );
    // A test scored at the card's thresholds is quoted; one scored at one
    // threshold for every light is refused, naming why.
    let good = write("good.json", &report((0.5, Some(0.8)), &lights));
    card_ok(&["--night-threshold", "--test", &good]);
    let one = write("one.json", &report((0.5, None), &lights));
    let err = card_err(&["--night-threshold", "--test", &one]);
    assert!(
        err.contains("one.json was scored at night threshold None, not this card's 0.8"),
        "{err}"
    );
    // `--update` puts tests into the card as it stands, at its thresholds,
    // and leaves the card alone when a report was scored at others.
    let card = card_ok(&["--night-threshold"]);
    assert_eq!(card["tests"].as_array().map(Vec::len), Some(0), "{card}");
    let card = card_ok(&["--update", "--test", &good]);
    assert_eq!(card["threshold"].as_f64(), Some(0.5), "{card}");
    assert_eq!(card["night_threshold"].as_f64(), Some(0.8), "{card}");
    assert_eq!(card["tests"].as_array().map(Vec::len), Some(1), "{card}");
    let err = card_err(&["--update", "--test", &one]);
    assert!(
        err.contains("one.json was scored at night threshold None"),
        "{err}"
    );
    let kept: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("m.json")).expect("card"))
            .expect("json");
    assert_eq!(kept, card);
    // Without a night threshold, one threshold for all, from the whole
    // set's curve.
    let card = card_ok(&[]);
    assert_eq!(card["threshold"].as_f64(), Some(0.65), "{card}");
    assert!(card.get("night_threshold").is_none());
    // A report without night frames cannot give a night threshold.
    write("val.json", &report((0.2, None), &lights[..2]));
    let err = card_err(&["--night-threshold"]);
    assert!(err.contains("needs night frames without deer"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)
}

#[test]
fn the_trained_model_matches_onnxruntime_python_to_half_a_pixel() {
    let Some(py) = python() else { return };
    let model = fixture("models/deer-yolov8n.onnx");
    assert!(
        model.is_file(),
        "the trained model is missing: {}",
        model.display()
    );
    let d = tempdir("detect-reference");
    let wide = wide_image(&py, &d);
    let mut compared = 0;
    for img in [
        fixture("render/day.png"),
        fixture("render/dusk.png"),
        fixture("render/night.png"),
        wide,
    ] {
        let ours = detect(&model, &img, &["--threshold", "0.1"]);
        let out = std::process::Command::new(&py)
            .args([
                Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("scripts/check/ort_reference.py")
                    .to_str()
                    .expect("p"),
                model.to_str().expect("p"),
                img.to_str().expect("p"),
                "--conf",
                "0.1",
            ])
            .output()
            .expect("python");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let theirs: Vec<Value> = serde_json::from_slice(&out.stdout).expect("json");
        // Compare the detections both sides agree are clear of the
        // threshold (a score within 0.01 of it may fall either side).
        let clear = |v: &[Value]| -> Vec<[f64; 4]> {
            boxes(
                &v.iter()
                    .filter(|d| d["confidence"].as_f64().expect("c") > 0.11)
                    .cloned()
                    .collect::<Vec<_>>(),
            )
        };
        let (a, b) = (clear(&ours), clear(&theirs));
        // Every box on one side is on the other to half a pixel, except
        // where the two NMS implementations decide a pair whose IoU is
        // within 0.01 of the 0.7 threshold (IoU arithmetic in f32 and f64).
        let same = |x: &[f64; 4], y: &[f64; 4]| (0..4).all(|k| (x[k] - y[k]).abs() <= 0.5);
        let borderline =
            |x: &[f64; 4], side: &[[f64; 4]]| side.iter().any(|k| (iou(x, k) - 0.7).abs() < 0.01);
        for (one, other) in [(&a, &b), (&b, &a)] {
            for x in one.iter() {
                if other.iter().any(|y| same(x, y)) {
                    compared += 1;
                } else {
                    assert!(
                        borderline(x, other),
                        "{}: {x:?} has no match in {other:?}",
                        img.display()
                    );
                }
            }
        }
    }
    assert!(compared >= 6, "only {compared} boxes compared");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_models_images_and_a_missing_runtime_are_named() {
    if python().is_none() {
        return;
    }
    let d = tempdir("detect-bad");
    let img = fixture("render/day.png");
    let i = img.to_str().expect("p");
    let junk = d.join("junk.onnx");
    std::fs::write(&junk, b"not a model").expect("write");
    let text = d.join("image.png");
    std::fs::write(&text, b"not an image").expect("write");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                fixture("models/test/bad_rank.onnx").display().to_string(),
                i.into(),
            ],
            "expected rank 3",
        ),
        (
            vec![
                fixture("models/test/two_inputs.onnx").display().to_string(),
                i.into(),
            ],
            "expected one image input, found 2",
        ),
        (
            vec![junk.display().to_string(), i.into()],
            "ONNX Runtime cannot load it",
        ),
        (
            vec![d.join("none.onnx").display().to_string(), i.into()],
            "no such file",
        ),
        (
            vec![
                fixture("models/test/v8.onnx").display().to_string(),
                text.display().to_string(),
            ],
            "neither PNG nor JPEG",
        ),
        (
            vec![
                fixture("models/test/v8.onnx").display().to_string(),
                d.join("nope.png").display().to_string(),
            ],
            "no such file or folder",
        ),
    ];
    let v8 = fixture("models/test/v8.onnx").display().to_string();
    // --draw never writes over an input, nor two inputs to one file.
    let twins = [d.join("a"), d.join("b")];
    for t in &twins {
        std::fs::create_dir_all(t).expect("dir");
        std::fs::copy(&img, t.join("x.png")).expect("copy");
    }
    let draw_cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                v8.clone(),
                twins[0].display().to_string(),
                "--draw".into(),
                twins[0].display().to_string(),
            ],
            "would be drawn over the input image",
        ),
        (
            vec![
                v8.clone(),
                twins[0].display().to_string(),
                twins[1].display().to_string(),
                "--draw".into(),
                d.join("drawn").display().to_string(),
            ],
            "would both be drawn to x.png",
        ),
    ];
    for (args, needle) in cases.into_iter().chain(draw_cases) {
        let mut argv = vec!["detect", "--model"];
        argv.extend(args.iter().map(String::as_str));
        let out = run(&argv);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(needle),
            "{args:?}: '{err}' lacks '{needle}'"
        );
    }
    let before = std::fs::read(twins[0].join("x.png")).expect("input");
    assert_eq!(
        before,
        std::fs::read(&img).expect("fixture"),
        "input untouched"
    );
    let out = std::process::Command::new(common::guard_bin())
        .args([
            "detect",
            "--model",
            fixture("models/test/v8.onnx").to_str().expect("p"),
            i,
        ])
        .env("ORT_DYLIB_PATH", d.join("missing/libonnxruntime.so"))
        .output()
        .expect("guard");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("ONNX Runtime not found at ORT_DYLIB_PATH")
            && err.contains("scripts/setup.sh"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `guard eval --model M --data D --out O` and more.
fn eval_args<'a>(
    model: &'a Path,
    data: &'a Path,
    out: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut argv = vec![
        "eval",
        "--model",
        model.to_str().expect("p"),
        "--data",
        data.to_str().expect("p"),
        "--out",
        out.to_str().expect("p"),
    ];
    argv.extend_from_slice(extra);
    argv
}

#[test]
fn eval_writes_metrics_curves_and_a_sensing_table_the_twin_reads() {
    if python().is_none() {
        return;
    }
    let out = run(&[
        "render",
        "frame",
        "--farm",
        fixture("farms/guard-paper.geojson").to_str().expect("p"),
        "--x",
        "1",
        "--y",
        "1",
        "--alt",
        "10",
        "--size",
        "32",
        "--out",
        tempdir("eval-probe").join("p.png").to_str().expect("p"),
    ]);
    if !out.status.success() {
        assert!(
            std::env::var("GUARD_REQUIRE_RENDER").is_err(),
            "no renderer"
        );
        return;
    }
    let d = tempdir("eval");
    let data = d.join("data");
    run_ok(&[
        "render",
        "dataset",
        "--farm",
        fixture("farms/creek-bend.geojson").to_str().expect("p"),
        "--n",
        "24",
        "--seed",
        "77",
        "--size",
        "320",
        "--out",
        data.to_str().expect("p"),
    ]);
    let model = fixture("models/deer-yolov8n.onnx");
    let sensing = d.join("sensing.toml");
    std::fs::copy(fixture("sensing/detection.toml"), &sensing).expect("copy");
    let ev = d.join("eval");
    let calibrate = ["--calibrate", "--sensing", sensing.to_str().expect("p")];
    run_ok(&eval_args(&model, &data, &ev, &calibrate));
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(ev.join("eval.json")).expect("eval.json"))
            .expect("json");
    for k in [
        "map50",
        "map50_95",
        "best_f1",
        "best_threshold",
        "max_recall",
        "recall_at_best",
        "false_positives_per_image",
    ] {
        let x = v[k].as_f64().unwrap_or(-1.0);
        assert!(
            (0.0..=1.0).contains(&x) || k == "false_positives_per_image",
            "{k} = {x}"
        );
    }
    assert_eq!(v["images"].as_u64(), Some(24));
    // The input side the model ran at (the patrol's model: 960 px).
    assert_eq!(v["input_px"].as_u64(), Some(960));
    assert!(
        v["recall_by_light"]
            .as_array()
            .is_some_and(|a| !a.is_empty())
    );
    // Each light scored apart: as many images per light as annotations.json
    // marks with it, and a score wherever it has deer.
    let coco: Value = serde_json::from_str(
        &std::fs::read_to_string(data.join("annotations.json")).expect("coco"),
    )
    .expect("json");
    let lights = v["by_light"].as_array().expect("by_light");
    assert!(!lights.is_empty());
    let mut total = 0;
    for l in lights {
        let name = l["light"].as_str().expect("light");
        let marked = coco["images"]
            .as_array()
            .expect("images")
            .iter()
            .filter(|i| i["light"].as_str() == Some(name))
            .count();
        let n = l["images"].as_u64().expect("images") as usize;
        assert_eq!(n, marked, "{name}");
        total += n;
        if l["deer"].as_u64() > Some(0) {
            let m = l["map50"].as_f64().expect("map50");
            assert!((0.0..=1.0).contains(&m), "{name}: {m}");
        } else {
            assert!(l["map50"].is_null(), "{name}");
        }
        assert_eq!(
            l["false_positives_per_empty_image"].is_null(),
            l["empty_images"].as_u64() == Some(0),
            "{name}"
        );
    }
    assert_eq!(total, 24);
    // Without a night threshold there is one threshold, and every light
    // names it.
    assert!(v.get("night_threshold_used").is_none());
    // The renderer's night frames are greyscale: the detector reads each
    // as infrared, and every image it reads otherwise than annotations.json
    // counts as a disagreement.
    let mut other = 0;
    for l in lights {
        let read = l["read_as_night"].as_u64().expect("read_as_night");
        if l["light"] == "night" {
            assert_eq!(Some(read), l["images"].as_u64(), "{l}");
        } else {
            other += read;
        }
    }
    assert_eq!(v["light_disagreements"].as_u64(), Some(other));
    // With a card's night threshold, night frames are held to it: their
    // false positives at it are the night curve's at it.
    let carded = d.join("carded.onnx");
    std::fs::copy(&model, &carded).expect("copy");
    std::fs::write(
        d.join("carded.json"),
        r#"{"threshold": 0.2, "night_threshold": 0.6}"#,
    )
    .expect("card");
    let ev2 = d.join("eval-night");
    run_ok(&eval_args(&carded, &data, &ev2, &[]));
    let v2: Value =
        serde_json::from_str(&std::fs::read_to_string(ev2.join("eval.json")).expect("eval.json"))
            .expect("json");
    assert_eq!(v2["threshold_used"].as_f64(), Some(0.2));
    assert_eq!(v2["night_threshold_used"].as_f64(), Some(0.6));
    for l in v2["by_light"].as_array().expect("by_light") {
        let t = if l["light"] == "night" { 0.6 } else { 0.2 };
        assert_eq!(l["threshold"].as_f64(), Some(t), "{l}");
        let at = l["false_positives_per_empty_image_curve"]
            .as_array()
            .expect("curve")
            .iter()
            .find(|p| (p[0].as_f64().expect("t") - t).abs() < 1e-9)
            .map(|p| p[1].as_f64().expect("fp"));
        if l["light"] == "night" {
            assert_eq!(at, l["false_positives_per_empty_image"].as_f64(), "{l}");
        }
    }
    // False positives on empty frames fall as the threshold rises.
    let curve = v["false_positives_per_empty_image_curve"]
        .as_array()
        .expect("curve");
    let fp: Vec<f64> = curve.iter().map(|p| p[1].as_f64().expect("fp")).collect();
    assert!(fp.is_empty() || (fp.len() == 99 && fp.windows(2).all(|w| w[1] <= w[0])));
    for f in ["pr.svg", "f1.svg", "recall.svg"] {
        let s = std::fs::read_to_string(ev.join(f)).expect("svg");
        assert!(s.starts_with("<svg") || s.contains("<svg"), "{f}");
    }
    let table = std::fs::read_to_string(&sensing).expect("table");
    assert!(table.contains("CALIBRATED by `guard eval --calibrate`"));
    guard_twin::scenario::SensingTable::parse(&table).expect("the twin reads the calibrated table");
    // A dataset without labels has nothing to score.
    let plain = d.join("val/plain");
    std::fs::create_dir_all(plain.join("images/train")).expect("dir");
    std::fs::copy(fixture("render/day.png"), plain.join("images/train/a.png")).expect("copy");
    let eval_plain = |extra: &[&str]| {
        let out = run(&eval_args(&model, &plain, &ev, extra));
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let err = eval_plain(&[]);
    assert!(
        err.contains("1 of 1 images have no label file")
            && err.contains("no deer labelled with class 0 in 1 images"),
        "{err}"
    );
    // A split is looked for below --data only (here --data is under val/).
    let err = eval_plain(&["--split", "val"]);
    assert!(
        err.contains("no images under an images/ folder in split 'val'"),
        "{err}"
    );
    // A dataset without light and range cannot calibrate.
    std::fs::create_dir_all(plain.join("labels/train")).expect("dir");
    std::fs::write(plain.join("labels/train/a.txt"), "0 0.5 0.5 0.1 0.1\n").expect("label");
    let err = eval_plain(&calibrate);
    assert!(
        err.contains("--calibrate needs a dataset rendered by"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `--model` naming the models' folder says so and lists its models.
#[test]
fn a_model_folder_is_named_as_a_folder_with_its_models() {
    let out = run(&[
        "detect",
        "--model",
        fixture("models").to_str().expect("path"),
        fixture("render/day.png").to_str().expect("path"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("is a folder, not a model file"), "{err}");
    assert!(err.contains("deer-yolov8n.onnx"), "{err}");
}
