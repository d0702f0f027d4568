//! GUARD's ArUco detector (`guard tag`, `guard_core::vision::aruco`)
//! against OpenCV's aruco module, an independent implementation, and
//! against the renderer's ground truth, on rendered views of the dock from
//! 0.5 to 10 m: straight down and turned, by day, at dusk (noisy), at night
//! under the illuminator, and blurred (scripts/check/aruco_reference.py).
//!
//! Needs the renderer and OpenCV in .venv (scripts/setup.sh); skips
//! without them unless GUARD_REQUIRE_RENDER is set.

mod common;

use common::{fixture, run, run_ok, tempdir};
use guard_core::camera::{Camera, CameraPose, Intrinsics};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// The paper farm's station S1, where the dock is.
const DOCK: [f64; 2] = [105.0, 150.0];
/// Height of the marker's black cells above the ground.
const MARKER_Z: f64 = guard_render::scene::DOCK_TAG_HEIGHT_M;
/// Half the marker's side.
const HALF: f64 = 0.08;

/// One rendered view: (file stem, height, yaw degrees, light, size, hfov,
/// supersampling factor).
type View = (String, f64, f64, &'static str, u32, f64, u32);

fn render(dir: &Path, v: &View) -> bool {
    let (stem, h, yaw, light, size, hfov, ss) = v;
    let out = run(&[
        "render",
        "frame",
        "--farm",
        fixture("farms/guard-paper.geojson").to_str().expect("utf8"),
        "--x",
        &DOCK[0].to_string(),
        "--y",
        &DOCK[1].to_string(),
        "--alt",
        &h.to_string(),
        "--pitch",
        "-90",
        "--yaw",
        &yaw.to_string(),
        "--light",
        light,
        "--size",
        &size.to_string(),
        "--hfov-deg",
        &hfov.to_string(),
        "--supersample",
        &ss.to_string(),
        "--out",
        dir.join(format!("{stem}.png")).to_str().expect("utf8"),
    ]);
    common::rendered(&out)
}

/// The marker's corners (top-left first, clockwise in the image) where the
/// renderer's camera puts them, in OpenCV's pixel convention.
fn truth(v: &View) -> [[f64; 2]; 4] {
    let (_, h, yaw, _, size, hfov, _) = v;
    let cam = Camera::new(
        Intrinsics {
            width_px: *size,
            height_px: *size,
            hfov_deg: *hfov,
        },
        &CameraPose {
            position_m: [DOCK[0], DOCK[1], *h],
            yaw_rad: (90.0 - yaw).to_radians(),
            pitch_rad: (-90f64).to_radians(),
        },
    );
    [[-HALF, HALF], [HALF, HALF], [HALF, -HALF], [-HALF, -HALF]].map(|[dx, dy]| {
        let (px, _) = cam
            .project(glam::DVec3::new(DOCK[0] + dx, DOCK[1] + dy, MARKER_Z))
            .expect("in front");
        [px[0] - 0.5, px[1] - 0.5]
    })
}

/// Lines of JSON by image file name.
fn by_image(text: &str) -> BTreeMap<String, Value> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Value = serde_json::from_str(l).expect("json line");
            let name = Path::new(v["image"].as_str().expect("image"))
                .file_name()
                .expect("name")
                .to_string_lossy()
                .to_string();
            (name, v)
        })
        .collect()
}

fn corners(tag: &Value) -> [[f64; 2]; 4] {
    let c = tag["corners_px"].as_array().expect("corners");
    std::array::from_fn(|i| [c[i][0].as_f64().expect("x"), c[i][1].as_f64().expect("y")])
}

fn worst(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|i| (a[i][0] - b[i][0]).hypot(a[i][1] - b[i][1]))
        .fold(0.0, f64::max)
}

#[test]
fn ids_corners_pose_and_detection_rate_against_opencv_and_the_truth() {
    let Some(py) = common::venv_python("cv2", "GUARD_REQUIRE_RENDER") else {
        return;
    };
    let dir = tempdir("tag-sweep");
    let mut views: Vec<View> = Vec::new();
    for h in [0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0] {
        for yaw in [0.0, 35.0] {
            views.push((
                format!("h{h}-y{yaw}-day-sharp"),
                h,
                yaw,
                "day",
                640,
                90.0,
                1,
            ));
        }
        views.push((format!("h{h}-dusk"), h, 10.0, "dusk", 640, 90.0, 1));
        views.push((format!("h{h}-night"), h, 20.0, "night", 640, 90.0, 1));
    }
    // The landing camera at 2 m: 1280 px, 60 degrees; drawn as is (edges
    // snapped to whole pixels) and supersampled 3 x 3 (each pixel the mean
    // light over its area, as a camera's).
    for ss in [1, 3] {
        for yaw in [0.0, 35.0, 80.0] {
            views.push((
                format!("pose2m-ss{ss}-y{yaw}"),
                2.0 + MARKER_Z,
                yaw,
                "day",
                1280,
                60.0,
                ss,
            ));
        }
    }
    for v in &views {
        if !render(&dir, v) {
            return;
        }
    }
    // OpenCV's reference (it writes the blurred copies first).
    let out = std::process::Command::new(&py)
        .arg(fixture("../scripts/check/aruco_reference.py"))
        .arg(&dir)
        .args(["--hfov-deg", "90"])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference = by_image(&String::from_utf8_lossy(&out.stdout));
    let ours = by_image(&String::from_utf8_lossy(
        &run_ok(&["tag", dir.to_str().expect("utf8"), "--hfov-deg", "90"]).stdout,
    ));
    let pose_ours = by_image(&String::from_utf8_lossy(
        &run_ok(&["tag", dir.to_str().expect("utf8"), "--hfov-deg", "60"]).stdout,
    ));
    let mut blurred: Vec<View> = views
        .iter()
        .filter(|v| v.0.ends_with("-sharp"))
        .map(|v| (v.0.replace("-sharp", "-blur"), v.1, v.2, v.3, v.4, v.5, v.6))
        .collect();
    views.append(&mut blurred);

    let (mut found_cv, mut found_ours, mut err_cv, mut err_ours, mut both) = (0, 0, 0.0, 0.0, 0);
    let mut report = Vec::new();
    for v in views.iter().filter(|v| !v.0.starts_with("pose2m")) {
        let name = format!("{}.png", v.0);
        let t = truth(v);
        let r = reference[&name]["tags"].as_array().expect("tags").clone();
        let o = ours[&name]["tags"].as_array().expect("tags").clone();
        for tag in r.iter().chain(&o) {
            assert_eq!(tag["id"], 0, "{name}: a wrong id: {tag}");
        }
        found_cv += usize::from(!r.is_empty());
        found_ours += usize::from(!o.is_empty());
        let e_o = o.first().map(|tag| worst(&corners(tag), &t));
        let e_r = r.first().map(|tag| worst(&corners(tag), &t));
        if let Some(e) = e_o {
            assert!(e < 0.6, "{name}: our corners are {e:.3} px from the truth");
        }
        if let (Some(a), Some(b)) = (e_o, e_r) {
            both += 1;
            err_ours += a;
            err_cv += b;
        }
        report.push(format!("{name}: opencv {e_r:.3?} px, ours {e_o:.3?} px"));
    }
    let report = report.join("\n");
    eprintln!("{report}");
    eprintln!(
        "detected: opencv {found_cv}, ours {found_ours} of {}; mean worst corner error on the {both} both found: opencv {:.3} px, ours {:.3} px",
        views.iter().filter(|v| !v.0.starts_with("pose2m")).count(),
        err_cv / both as f64,
        err_ours / both as f64
    );
    assert!(
        found_ours >= found_cv,
        "fewer tags found than OpenCV:\n{report}"
    );
    assert!(
        err_ours <= err_cv,
        "corners farther from the truth than OpenCV's:\n{report}"
    );
    assert!(
        both >= 15,
        "too few views where both found the tag:\n{report}"
    );

    // Pose at 2 m with the landing camera: within 1 cm and 1 degree. Drawn
    // without supersampling, a tag whose edges run along the pixel rows
    // (yaw 0) has them snapped to whole pixels, up to half a pixel each:
    // 1.5 cm at 2 m measured (OpenCV: 1.9 cm); turned tags show their
    // edges' true place in the staircase. Supersampled, every view is
    // within 1 cm.
    let mut poses = Vec::new();
    for (ss, yaw, limit_m) in [
        (1, 0.0, 0.02),
        (1, 35.0, 0.01),
        (1, 80.0, 0.01),
        (3, 0.0, 0.01),
        (3, 35.0, 0.01),
        (3, 80.0, 0.01),
    ] {
        let name = format!("pose2m-ss{ss}-y{yaw}.png");
        let tags = pose_ours[&name]["tags"].as_array().expect("tags");
        assert_eq!(tags.len(), 1, "{name}: {tags:?}");
        let p = &tags[0]["pose"];
        let tr: Vec<f64> = p["translation_m"]
            .as_array()
            .expect("t")
            .iter()
            .map(|x| x.as_f64().expect("f64"))
            .collect();
        let dist = (tr[0] * tr[0] + tr[1] * tr[1] + tr[2] * tr[2]).sqrt();
        poses.push(format!("{name}: {dist:.4} m"));
        assert!((dist - 2.0).abs() < limit_m, "{name}: {dist:.4} m, not 2 m");
        assert!(tr[0].hypot(tr[1]) < 0.01, "{name}: off-centre {tr:?}");
        // The tag faces the camera: its z axis is the camera's -z.
        let r = p["rotation"].as_array().expect("r");
        let zz = r[2][2].as_f64().expect("f64");
        let tilt = (-zz).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(tilt < 1.0, "{name}: tilted {tilt:.2} degrees");
    }
    eprintln!("pose at 2 m: {}", poses.join(", "));
}

#[test]
fn bad_arguments_and_images_are_named() {
    let d = tempdir("tag-bad");
    let img = fixture("render/day.png");
    let i = img.to_str().expect("utf8");
    for (args, needle) in [
        (
            vec!["tag", i, "--dict", "DICT_9X9_1"],
            "unknown ArUco dictionary",
        ),
        (vec!["tag", i, "--side-m", "-1"], "--side-m -1"),
        (vec!["tag", i, "--hfov-deg", "190"], "--hfov-deg 190"),
        (vec!["tag", "no/such.png"], "no/such.png"),
    ] {
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: '{err}' lacks '{needle}'");
    }
    let broken = d.join("broken.png");
    std::fs::write(&broken, b"not a png").expect("write");
    let out = run(&["tag", broken.to_str().expect("utf8")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken.png"));
}
