//! Camera frames against OpenCV, an independent implementation: the pixel
//! formats a V4L2 camera sends (YUYV, I420) and the video files `guard fly
//! --frames` reads (Motion JPEG, Y4M) decode to the RGB OpenCV gives, and a
//! device that is not a camera is refused by name. Needs OpenCV in .venv
//! (scripts/setup.sh); skips without it unless GUARD_REQUIRE_RENDER is set.

mod common;

use guard_adapters::camera::pixels::{self, Chroma, Range};
use guard_adapters::camera::{Source, VideoFile};
use std::path::{Path, PathBuf};

/// Writes OpenCV's vectors into a fresh folder; `None` without OpenCV.
fn vectors(name: &str) -> Option<(PathBuf, u32, u32, usize)> {
    let py = common::venv_python("cv2", "GUARD_REQUIRE_RENDER")?;
    let dir = common::tempdir(name);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/gen/camera_vectors.py");
    let out = std::process::Command::new(py)
        .arg(script)
        .arg(&dir)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "camera_vectors.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<usize> = text
        .split_whitespace()
        .map(|t| t.parse().expect("a number"))
        .collect();
    Some((dir, v[0] as u32, v[1] as u32, v[2]))
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).expect("vector file")
}

/// Largest and mean absolute difference.
fn diff(a: &[u8], b: &[u8]) -> (u8, f64) {
    assert_eq!(a.len(), b.len(), "sizes differ");
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0);
    let sum: u64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| u64::from(x.abs_diff(*y)))
        .sum();
    (max, sum as f64 / a.len() as f64)
}

#[test]
fn camera_pixel_formats_match_opencv() {
    let Some((dir, ..)) = vectors("pixels") else {
        return;
    };
    let yuyv = pixels::yuyv(&read(&dir, "yuyv.bin"), 64, 48, 128, Range::Limited).expect("YUYV");
    let (max, mean) = diff(&yuyv.data, &read(&dir, "yuyv_rgb.bin"));
    assert!(
        max <= 1,
        "YUYV differs from OpenCV by up to {max} (mean {mean:.3})"
    );
    let i420 = pixels::planar(
        &read(&dir, "i420.bin"),
        64,
        48,
        Chroma::C420,
        Range::Limited,
    )
    .expect("I420");
    let (max, mean) = diff(&i420.data, &read(&dir, "i420_rgb.bin"));
    assert!(
        max <= 1,
        "I420 differs from OpenCV by up to {max} (mean {mean:.3})"
    );
}

#[test]
fn video_files_decode_as_opencv_does_and_loop() {
    let Some((dir, w, h, n)) = vectors("video") else {
        return;
    };
    let frame_len = (w * h * 3) as usize;
    for (clip, reference, max_ok, mean_ok) in [
        ("clip.y4m", "clip_y4m_rgb.bin", 1u8, 0.05f64),
        // Two JPEG decoders (jpeg-decoder, libjpeg-turbo) round their IDCT
        // differently: measured up to 3 levels, 0.06 on average.
        ("clip.mjpeg", "clip_mjpeg_rgb.bin", 8, 0.3),
    ] {
        let want = read(&dir, reference);
        let mut v = VideoFile::open(&dir.join(clip)).expect("opens");
        for k in 0..n {
            let img = v.next_frame().expect("decodes").expect("a frame");
            assert_eq!((img.width, img.height), (w, h), "{clip} frame {k}");
            let (max, mean) = diff(&img.data, &want[k * frame_len..(k + 1) * frame_len]);
            assert!(
                max <= max_ok && mean <= mean_ok,
                "{clip} frame {k}: differs from OpenCV by up to {max}, mean {mean:.3}"
            );
        }
        assert!(
            v.next_frame().expect("the end").is_none(),
            "{clip}: {n} frames only"
        );
        v.rewind().expect("rewinds");
        assert!(
            v.next_frame().expect("again").is_some(),
            "{clip}: frames after rewinding"
        );
        assert!(matches!(
            Source::recorded(&dir.join(clip), true),
            Ok(Source::Video { looping: true, .. })
        ));
    }
    // A clip cut inside its last frame: the whole frames still come, then
    // an error that names the file and the frame.
    for clip in ["clip.y4m", "clip.mjpeg"] {
        let bytes = read(&dir, clip);
        let cut = dir.join(format!("cut-{clip}"));
        std::fs::write(&cut, &bytes[..bytes.len() - 5000]).expect("write");
        let mut v = VideoFile::open(&cut).expect("opens");
        for _ in 0..n - 1 {
            v.next_frame().expect("whole frame").expect("a frame");
        }
        let e = v.next_frame().expect_err("cut frame");
        assert!(e.contains(&format!("cut-{clip}, frame {}", n - 1)), "{e}");
    }
    // Files that are not video are refused before flight, by name.
    let text = dir.join("notes.y4m");
    std::fs::write(&text, "hello").expect("write");
    let e = Source::recorded(&text, false).expect_err("not video");
    assert!(
        e.contains("notes.y4m") && e.contains("neither Motion JPEG nor YUV4MPEG2"),
        "{e}"
    );
    let e = Source::recorded(&dir.join("missing.mjpeg"), false).expect_err("missing");
    assert!(e.contains("no such folder or video file"), "{e}");
    let e = Source::recorded(&dir.join("yuyv.bin"), false).expect_err("not a video name");
    assert!(
        e.contains("neither a folder of frames nor a video file"),
        "{e}"
    );
}

#[test]
fn fly_refuses_a_device_that_is_not_a_camera() {
    let out = common::run(&[
        "fly",
        "--farm",
        &common::fixture("farms/guard-paper.geojson").to_string_lossy(),
        "--camera",
        "/dev/null",
        "--no-signing",
        "--dry-run",
        "--link",
        "udpin:127.0.0.1:0",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("--camera: camera /dev/null: not a V4L2 device"),
        "{err}"
    );
    let out = common::run(&[
        "fly",
        "--farm",
        "x.toml",
        "--camera",
        "/dev/null",
        "--frames",
        "f",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
}
