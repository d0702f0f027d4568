//! Closed-loop benchmark: ten minutes of a twin night from dusk (paper
//! farm, seed 5: a herd comes in at dusk) with the camera rendered and the
//! ONNX detector in place of the sensing table, against the baseline of
//! the same ten minutes with the sensing table, in the same run. Prints
//! simulated time over wall time for both and their ratio. Frames are
//! drawn as `guard replay --twin` draws them: those with a deer in view
//! and the table's false-positive samples. Run with
//! `cargo bench --bench closed_loop` (needs the renderer and ONNX
//! Runtime, as the detector bench does).

mod common;

use common::paper_farm;
use criterion::{Criterion, criterion_group};
use guard_adapters::onnx::{Detector, DetectorConfig, RgbImage};
use guard_core::camera::Camera;
use guard_core::farm::Farm;
use guard_core::plan::{Plan, plan};
use guard_core::time::{Date, Duration};
use guard_render::{Deer, FarmModel, Light, LightKind, Renderer, Style};
use guard_twin::{CameraMoment, RunConfig, Scenario, World};
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

const WINDOW_S: i64 = 600;

fn cfg() -> RunConfig {
    RunConfig {
        from: "2025-07-01".parse::<Date>().expect("date"),
        to: "2025-07-01".parse::<Date>().expect("date"),
        seed: 5,
        with_drones: true,
        trace_night: None,
        keep_log: false,
        record_missions: false,
    }
}

/// A world run to dusk, then through the window; gives the seconds the
/// window took and the frames the mission was given.
fn window(mut w: World) -> f64 {
    let mut t = w.now();
    while w.patrol_window().is_none() && w.run_until(t + Duration::from_secs(3600)) {
        t = t + Duration::from_secs(3600);
    }
    let (dusk, _) = w.patrol_window().expect("a night");
    w.run_until(dusk);
    let t0 = Instant::now();
    w.run_until(dusk + Duration::from_secs(WINDOW_S));
    t0.elapsed().as_secs_f64()
}

struct Eyes {
    r: Renderer,
    scene: FarmModel,
    det: Detector,
}

fn eyes(farm: &Farm, sc: &Scenario) -> Option<Eyes> {
    let r = match Renderer::new(sc.mission.camera) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("closed-loop bench skipped: {e}");
            return None;
        }
    };
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/deer-yolov8n.onnx");
    let det = match Detector::load(&model, DetectorConfig::default()) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("closed-loop bench skipped: {e}");
            return None;
        }
    };
    let scene = r.load_farm(farm, &Style::default());
    Some(Eyes { r, scene, det })
}

/// What the camera's frame at `m` gives the real detector (nothing when
/// the deer in the field are out of view: that frame is not drawn).
fn see(
    e: &mut Eyes,
    m: &CameraMoment,
    intr: guard_core::camera::Intrinsics,
) -> Vec<guard_core::vision::Detection> {
    let cam = Camera::new(intr, &m.pose);
    let in_view = m.deer.iter().any(|d| {
        cam.project(glam::DVec3::new(d.position_m[0], d.position_m[1], 0.6))
            .is_some_and(|(px, _)| {
                (-16.0..f64::from(intr.width_px) + 16.0).contains(&px[0])
                    && (-16.0..f64::from(intr.height_px) + 16.0).contains(&px[1])
            })
    });
    if !m.deer.is_empty() && !in_view {
        return Vec::new();
    }
    let deer: Vec<Deer> = m
        .deer
        .iter()
        .map(|d| Deer::doe(d.position_m, d.heading_rad, d.moving, d.fleeing))
        .collect();
    let light = Light::nominal(match m.light {
        guard_twin::sensing::Light::Day => LightKind::Day,
        guard_twin::sensing::Light::Dusk => LightKind::Dusk,
        guard_twin::sensing::Light::Night => LightKind::Night,
    });
    let Ok(f) = e.r.render(&e.scene, &deer, &m.pose, &light) else {
        return Vec::new();
    };
    let img = RgbImage {
        width: f.width,
        height: f.height,
        data: f.rgb,
    };
    e.det.detect(&img).unwrap_or_default()
}

fn table(farm: &Farm, p: &Plan, sc: &Scenario) -> f64 {
    window(World::new(farm, p, sc, cfg()).expect("world"))
}

fn closed(farm: &Farm, p: &Plan, sc: &Scenario, e: &mut Eyes) -> f64 {
    let intr = sc.mission.camera;
    let w = World::new(farm, p, sc, cfg())
        .expect("world")
        .with_camera_detector(|m| see(e, m, intr));
    window(w)
}

fn bench(c: &mut Criterion) {
    let farm = paper_farm();
    let sc = Scenario::default();
    let p = plan(&farm, &sc.plan).expect("plan");
    let Some(mut e) = eyes(&farm, &sc) else {
        return;
    };
    let mut g = c.benchmark_group("twin_10_min_from_dusk");
    g.sample_size(10)
        .measurement_time(std::time::Duration::from_secs(30));
    g.bench_function("sensing_table_baseline", |b| {
        b.iter(|| black_box(table(&farm, &p, &sc)))
    });
    g.bench_function("closed_loop_rendered", |b| {
        b.iter(|| black_box(closed(&farm, &p, &sc, &mut e)))
    });
    g.finish();
    // The windows alone (the day before dusk is run flat out in both),
    // median of 3, in this run.
    let median = |f: &mut dyn FnMut() -> f64| {
        let mut t: Vec<f64> = (0..3).map(|_| f()).collect();
        t.sort_by(f64::total_cmp);
        t[1]
    };
    let base = median(&mut || table(&farm, &p, &sc));
    let looped = median(&mut || closed(&farm, &p, &sc, &mut e));
    println!("\n== ten minutes from dusk, seed 5 (median of 3, same run) ==");
    println!(
        "sensing table: {:.3} ms, {:.0}x real time; closed loop (rendered, detector): {:.2} s, {:.0}x real time; the closed loop costs {:.0}x the table",
        base * 1e3,
        WINDOW_S as f64 / base,
        looped,
        WINDOW_S as f64 / looped,
        looped / base
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
}
