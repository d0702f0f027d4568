//! ArUco benchmark: the core's detector (`guard_core::vision::aruco::detect`,
//! subpixel corners on) against OpenCV's `ArucoDetector` (Python, in
//! `.venv`, CORNER_REFINE_SUBPIX) on the same rendered views of the dock,
//! 640 x 640: straight down from 1, 2 and 4 m, by day and at dusk. The
//! baseline is OpenCV, timed in the same run on the same files
//! (`scripts/bench/aruco_bench.py`); the ratio is printed. Goal: faster than
//! OpenCV. Run with `cargo bench --bench aruco`.

mod common;

use common::paper_farm;
use criterion::{Criterion, criterion_group};
use guard_core::camera::{CameraPose, Intrinsics};
use guard_core::vision::aruco::{self, Dictionary, GreyImage, Params};
use guard_render::{Light, LightKind, Renderer, Style};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A grey image: width, height and bytes.
type Grey = (usize, usize, Vec<u8>);

/// Grey views of the dock and the PNG files they were written to.
fn views() -> Option<(Vec<Grey>, Vec<PathBuf>)> {
    let r = match Renderer::new(Intrinsics::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("aruco bench skipped: {e}");
            return None;
        }
    };
    let m = r.load_farm(&paper_farm(), &Style::default());
    let dir = std::env::temp_dir().join("guard-aruco-bench");
    std::fs::create_dir_all(&dir).ok()?;
    let (mut grey, mut files) = (Vec::new(), Vec::new());
    for (k, (h, light)) in [
        (1.0, LightKind::Day),
        (2.0, LightKind::Day),
        (4.0, LightKind::Day),
        (2.0, LightKind::Dusk),
    ]
    .into_iter()
    .enumerate()
    {
        let pose = CameraPose {
            position_m: [105.0, 150.0, h],
            yaw_rad: (55f64).to_radians(),
            pitch_rad: (-90f64).to_radians(),
        };
        let f = r.render(&m, &[], &pose, &Light::nominal(light)).ok()?;
        let path = dir.join(format!("view{k}.png"));
        f.write_rgb(&path).ok()?;
        grey.push((
            f.width as usize,
            f.height as usize,
            aruco::grey_from_rgb(&f.rgb),
        ));
        files.push(path);
    }
    Some((grey, files))
}

fn detect_all(grey: &[Grey]) -> usize {
    grey.iter()
        .map(|(w, h, g)| {
            let img = GreyImage::new(*w, *h, g).expect("image");
            aruco::detect(&img, Dictionary::Dict4x4_50, &Params::default()).len()
        })
        .sum()
}

fn bench(c: &mut Criterion) {
    let Some((grey, _)) = views() else { return };
    let mut g = c.benchmark_group("aruco_4_views_640");
    g.sample_size(20).measurement_time(Duration::from_secs(5));
    g.bench_function("guard_core_detect", |b| {
        b.iter(|| black_box(detect_all(&grey)))
    });
    g.finish();
}

fn ratio() {
    let Some((grey, files)) = views() else { return };
    let found = detect_all(&grey);
    let n = 30;
    let mut times: Vec<f64> = (0..n)
        .map(|_| {
            let s = Instant::now();
            black_box(detect_all(&grey));
            s.elapsed().as_secs_f64() / grey.len() as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let ours = times[n / 2] * 1e3;
    println!(
        "\n== ArUco on {} rendered 640 x 640 views of the dock (median of {n}, same run) ==",
        grey.len()
    );
    println!("guard_core::vision::aruco::detect: {ours:.2} ms a view, {found} tags found");
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    let out = std::process::Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/bench/aruco_bench.py"))
        .arg(n.to_string())
        .args(&files)
        .output();
    let line = out.ok().and_then(|o| {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .find(|l| l.starts_with("opencv_ms "))
            .map(str::to_string)
    });
    match line.as_deref().and_then(|l| {
        let mut w = l.split_whitespace().skip(1);
        Some((
            w.next()?.parse::<f64>().ok()?,
            w.next()?.parse::<usize>().ok()?,
        ))
    }) {
        Some((cv, cv_found)) => println!(
            "OpenCV ArucoDetector (Python, CORNER_REFINE_SUBPIX, baseline): {cv:.2} ms a view, {cv_found} tags found; guard is {:.2}x {}",
            if ours < cv { cv / ours } else { ours / cv },
            if ours < cv { "faster" } else { "slower" }
        ),
        None => println!("OpenCV: skipped (no OpenCV in .venv; scripts/setup.sh installs it)"),
    }
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratio();
}
