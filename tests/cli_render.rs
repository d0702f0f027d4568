//! `guard render` end to end: a dataset as Ultralytics and COCO tools read
//! it, byte-identical for the same seed; one view of the dock that OpenCV's
//! aruco module decodes; bad arguments named in the error.
//!
//! Needs a graphics adapter (scripts/setup.sh installs Mesa's software
//! Vulkan). Without one these tests say why and pass, unless
//! GUARD_REQUIRE_RENDER=1, which the test command sets.

mod common;

use common::{fixture, run, run_ok, tempdir};
use std::path::Path;

fn have_renderer() -> bool {
    let d = tempdir("probe");
    let out = run(&[
        "render",
        "frame",
        "--farm",
        fixture("farms/guard-paper.geojson").to_str().expect("path"),
        "--x",
        "100",
        "--y",
        "100",
        "--alt",
        "15",
        "--size",
        "64",
        "--out",
        d.join("p.png").to_str().expect("path"),
    ]);
    common::rendered(&out)
}

fn python_with_cv2() -> Option<std::path::PathBuf> {
    common::venv_python("cv2", "GUARD_REQUIRE_RENDER")
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn a_dataset_is_complete_consistent_and_reproducible() {
    if !have_renderer() {
        return;
    }
    let d = tempdir("dataset");
    let farm = fixture("farms/guard-paper.geojson");
    let make = |name: &str| {
        let out = d.join(name);
        run_ok(&[
            "render",
            "dataset",
            "--farm",
            farm.to_str().expect("path"),
            "--n",
            "20",
            "--seed",
            "5",
            "--size",
            "320",
            "--val-every",
            "5",
            "--out",
            out.to_str().expect("path"),
        ]);
        out
    };
    let a = make("a");
    for f in ["data.yaml", "annotations.json", "contact_sheet.png"] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    let train = files(&a.join("images/train"));
    let val = files(&a.join("images/val"));
    assert_eq!((train.len(), val.len()), (16, 4));
    let yaml = std::fs::read_to_string(a.join("data.yaml")).expect("yaml");
    assert!(
        yaml.contains("train: images/train")
            && yaml.contains("val: images/val")
            && yaml.contains("0: deer")
    );
    // COCO agrees with the YOLO files: every counted deer is a YOLO line.
    let coco: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("annotations.json")).expect("coco"))
            .expect("json");
    let images = coco["images"].as_array().expect("images");
    assert_eq!(images.len(), 20);
    let mut counted = 0;
    for img in images {
        let file = img["file_name"].as_str().expect("name");
        assert!(a.join(file).is_file(), "{file}");
        let id = img["id"].as_u64().expect("id");
        let anns: Vec<&serde_json::Value> = coco["annotations"]
            .as_array()
            .expect("anns")
            .iter()
            .filter(|x| x["image_id"].as_u64() == Some(id) && x["ignore"] == false)
            .collect();
        let label = a.join(file.replace("images/", "labels/").replace(".png", ".txt"));
        let text = std::fs::read_to_string(&label).expect("label file");
        let lines: Vec<Vec<f64>> = text
            .lines()
            .map(|l| l.split(' ').map(|x| x.parse().expect("number")).collect())
            .collect();
        assert_eq!(lines.len(), anns.len(), "{file}");
        for (l, ann) in lines.iter().zip(&anns) {
            let b: Vec<f64> = ann["bbox"]
                .as_array()
                .expect("bbox")
                .iter()
                .map(|v| v.as_f64().expect("n"))
                .collect();
            assert_eq!(l[0], 0.0);
            assert!((l[1] * 320.0 - (b[0] + b[2] / 2.0)).abs() < 0.01);
            assert!((l[3] * 320.0 - b[2]).abs() < 0.01 && (l[4] * 320.0 - b[3]).abs() < 0.01);
            assert!(l[1..].iter().all(|v| (0.0..=1.0).contains(v)));
        }
        counted += lines.len();
    }
    assert!(counted > 10, "only {counted} deer in 20 images");
    // Same seed, same bytes.
    let b = make("b");
    for f in &train {
        let x = std::fs::read(a.join("images/train").join(f)).expect("a");
        let y = std::fs::read(b.join("images/train").join(f)).expect("b");
        assert!(x == y, "{f} differs between two runs of the same seed");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn opencv_decodes_the_dock_marker() {
    if !have_renderer() {
        return;
    }
    let Some(py) = python_with_cv2() else { return };
    let d = tempdir("aruco");
    let farm = fixture("farms/guard-paper.geojson");
    // Station S1 is at (105, 150); look straight down from 2.5 m and from a
    // slant, for two dictionaries.
    for (dict, id, alt, pitch, x) in [
        ("DICT_4X4_50", "7", "2.5", "-90", "105"),
        ("DICT_6X6_250", "123", "2.0", "-70", "104.4"),
    ] {
        let png = d.join(format!("{dict}.png"));
        run_ok(&[
            "render",
            "frame",
            "--farm",
            farm.to_str().expect("path"),
            "--x",
            x,
            "--y",
            "150",
            "--alt",
            alt,
            "--pitch",
            pitch,
            "--yaw",
            "90",
            "--marker-dict",
            dict,
            "--marker-id",
            id,
            "--out",
            png.to_str().expect("path"),
        ]);
        let script = format!(
            "import cv2\nimg = cv2.imread({png:?})\nd = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.{dict}), cv2.aruco.DetectorParameters())\nc, ids, _ = d.detectMarkers(img)\nprint(' '.join(str(int(i)) for i in (ids.flatten() if ids is not None else [])))\n",
            png = png.display().to_string()
        );
        let out = std::process::Command::new(&py)
            .args(["-c", &script])
            .output()
            .expect("python");
        let got = String::from_utf8_lossy(&out.stdout).trim().to_string();
        assert_eq!(
            got,
            id,
            "{dict}: OpenCV read '{got}' ({})",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn low_views_render_from_the_ground_and_a_low_drone() {
    if !have_renderer() {
        return;
    }
    let d = tempdir("dataset-low");
    let farm = fixture("farms/guard-paper.geojson");
    run_ok(&[
        "render",
        "dataset",
        "--farm",
        farm.to_str().expect("path"),
        "--n",
        "16",
        "--seed",
        "8",
        "--size",
        "256",
        "--hfov-deg",
        "60",
        "--view",
        "ground,oblique",
        "--out",
        d.to_str().expect("path"),
    ]);
    let coco: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("annotations.json")).expect("coco"))
            .expect("json");
    let images = coco["images"].as_array().expect("images");
    assert_eq!(images.len(), 16);
    let mut seen = std::collections::BTreeSet::new();
    for img in images {
        let view = img["view"].as_str().expect("view");
        let alt = img["camera"]["position_m"][2].as_f64().expect("altitude");
        let top = if view == "ground" { 2.2 } else { 10.0 };
        assert!(alt <= top, "{view} camera {alt} m up");
        seen.insert(view.to_string());
    }
    assert_eq!(seen.len(), 2, "{seen:?}");
    assert!(
        !coco["annotations"]
            .as_array()
            .expect("annotations")
            .is_empty(),
        "no deer in 16 low views"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_arguments_are_named() {
    let d = tempdir("render-bad");
    let farm = fixture("farms/guard-paper.geojson");
    let f = farm.to_str().expect("path");
    let o = d.join("x.png");
    let o = o.to_str().expect("path");
    for (args, needle) in [
        (vec!["--light", "noon"], "unknown light 'noon'"),
        (
            vec!["--marker-id", "50"],
            "ArUco id 50 is not in DICT_4X4_50",
        ),
        (
            vec!["--marker-dict", "DICT_9X9_1"],
            "unknown ArUco dictionary",
        ),
        (vec!["--size", "8"], "--size 8"),
        (vec!["--pitch", "45"], "--pitch 45"),
        (vec!["--deer", "3,x"], "--deer '3,x': y 'x' is not a number"),
        (vec!["--deer", "3,4,dancing"], "pose 'dancing'"),
        (vec!["--alt", "0"], "--alt 0"),
    ] {
        let mut all = vec![
            "render", "frame", "--farm", f, "--x", "100", "--y", "100", "--out", o,
        ];
        if !args.contains(&"--alt") {
            all.extend(["--alt", "15"]);
        }
        all.extend(args.iter().copied());
        let out = run(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} accepted");
        assert!(err.contains(needle), "{args:?}: '{err}' lacks '{needle}'");
    }
    let out = run(&[
        "render",
        "dataset",
        "--farm",
        "nowhere.geojson",
        "--n",
        "3",
        "--out",
        o,
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere.geojson"));
    let out = run(&["render", "dataset", "--farm", f, "--n", "0", "--out", o]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--n 0"));
    let out = run(&[
        "render",
        "dataset",
        "--farm",
        f,
        "--n",
        "2",
        "--view",
        "ground,sky",
        "--out",
        o,
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--view: 'sky' is not a view"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Without a Vulkan driver (the loader pointed at no driver, as on a fresh
/// machine without Mesa's), wgpu falls back to GL, whose software
/// adapter cannot draw the depth target: `guard render` says what to
/// install and exits 2, never a wgpu panic (exit 101).
#[test]
fn without_vulkan_the_renderer_says_what_to_install_and_does_not_panic() {
    let dir = common::tempdir("render-no-vulkan");
    let out = std::process::Command::new(common::guard_bin())
        .args(["render", "frame", "--farm"])
        .arg(common::fixture("farms/guard-paper.geojson"))
        .args([
            "--x", "105", "--y", "150", "--alt", "2", "--pitch", "-90", "--out",
        ])
        .arg(dir.join("f.png"))
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .output()
        .expect("guard runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("mesa-vulkan-drivers"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
