//! Renderer benchmark: 640 x 640 frames rendered and read back (colour, ids,
//! depth, and the deer-only pass for visibility), the paper's farm with a
//! herd of six against the baseline of an empty scene in the same run;
//! prints frames per second for both and their ratio. Target: at least 30
//! frames per second on the farm. Also the low views' frame (a camera
//! 1.2 m up at a wood's edge: trunks, bushes, tall grass, a turkey) against
//! the patrol's frame, the ratio the training set's low views cost, and
//! the share of that frame's time its labels take. Run with
//! `cargo bench --bench render`.

mod common;

use common::paper_farm;
use criterion::{Criterion, criterion_group};
use guard_core::camera::{CameraPose, Intrinsics};
use guard_render::animals::{Other, OtherKind};
use guard_render::{Deer, DeerPose, FarmModel, Light, LightKind, Renderer, Style};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn herd() -> Vec<Deer> {
    (0..6)
        .map(|k| Deer {
            position_m: [95.0 + 2.5 * k as f64, 110.0 + (k % 3) as f64 * 2.0],
            heading_rad: 0.4 * k as f64,
            pose: DeerPose::ALL[k % 5],
            scale: 0.9 + 0.05 * k as f64,
            coat: 0.3,
            shade: 1.0,
            stride: 0.1 * k as f64,
        })
        .collect()
}

fn pose() -> CameraPose {
    CameraPose {
        position_m: [100.0, 95.0, 15.0],
        yaw_rad: std::f64::consts::FRAC_PI_2,
        pitch_rad: (-60.0f64).to_radians(),
    }
}

/// A camera 1.2 m up, looking level along the herd.
fn low_pose() -> CameraPose {
    CameraPose {
        position_m: [100.0, 95.0, 1.2],
        yaw_rad: std::f64::consts::FRAC_PI_2,
        pitch_rad: (-8.0f64).to_radians(),
    }
}

/// A wood's edge behind the herd, grass near the lens, a turkey.
fn woods() -> Vec<Other> {
    let kinds = [OtherKind::Trunk, OtherKind::Bush, OtherKind::Grass];
    let mut out: Vec<Other> = (0..60)
        .map(|k| {
            let kind = kinds[k % 3];
            let d = if kind == OtherKind::Grass { 2.0 } else { 14.0 } + (k % 7) as f64 * 1.5;
            let a = (k as f64 * 0.37).sin() * 0.45;
            Other {
                kind,
                position_m: [100.0 + d * a.sin() * 2.0, 95.0 + d * a.cos()],
                heading_rad: k as f64,
                scale: 1.0,
                tint: (k % 5) as f64 / 5.0,
            }
        })
        .collect();
    out.push(Other {
        kind: OtherKind::Turkey,
        position_m: [101.0, 104.0],
        heading_rad: 1.0,
        scale: 1.0,
        tint: 0.8,
    });
    out
}

fn setup() -> Option<(Renderer, FarmModel, FarmModel)> {
    let r = match Renderer::new(Intrinsics::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("render bench skipped: {e}");
            return None;
        }
    };
    let farm = r.load_farm(&paper_farm(), &Style::default());
    let empty = r.empty_farm();
    Some((r, farm, empty))
}

fn bench(c: &mut Criterion) {
    let Some((r, farm, empty)) = setup() else {
        return;
    };
    let light = Light::nominal(LightKind::Day);
    let deer = herd();
    let mut g = c.benchmark_group("render_640");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    g.bench_function("empty_scene_baseline", |b| {
        b.iter(|| black_box(r.render(&empty, &[], &pose(), &light).expect("frame")))
    });
    g.bench_function("paper_farm_herd_of_6", |b| {
        b.iter(|| black_box(r.render(&farm, &deer, &pose(), &light).expect("frame")))
    });
    g.finish();
}

fn ratios() {
    let Some((r, farm, empty)) = setup() else {
        return;
    };
    let deer = herd();
    // Median of 60 frames, robust to the other tenants of a shared machine;
    // the fastest frame is printed too.
    let time = |m: &FarmModel, d: &[Deer], light: &Light| {
        let mut t: Vec<f64> = (0..60)
            .map(|_| {
                let s = Instant::now();
                black_box(r.render(m, d, &pose(), light).expect("frame"));
                s.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        (t[30], t[0])
    };
    println!(
        "\n== render 640 x 640 on {} (median of 60 frames, same run) ==",
        r.adapter()
    );
    let (base, base_min) = time(&empty, &[], &Light::nominal(LightKind::Day));
    println!(
        "empty scene (baseline): {:.2} ms a frame (fastest {:.2}), {:.0} fps",
        base * 1e3,
        base_min * 1e3,
        1.0 / base
    );
    for kind in LightKind::ALL {
        let (t, t_min) = time(&farm, &deer, &Light::nominal(kind));
        println!(
            "paper farm, herd of 6, {}: {:.2} ms a frame (fastest {:.2}), {:.0} fps, {:.2}x the baseline's frame time",
            kind.name(),
            t * 1e3,
            t_min * 1e3,
            1.0 / t,
            t / base
        );
    }
    let light = Light::nominal(LightKind::Day);
    let (drone, _) = time(&farm, &deer, &light);
    let clutter = woods();
    let mut t: Vec<f64> = (0..60)
        .map(|_| {
            let s = Instant::now();
            black_box(
                r.render_with_others(&farm, &deer, &clutter, &low_pose(), &light)
                    .expect("frame"),
            );
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    println!(
        "low view at a wood's edge, herd of 6 and {} things, day: {:.2} ms a frame (fastest {:.2}), {:.2}x the patrol frame's time",
        clutter.len(),
        t[30] * 1e3,
        t[0] * 1e3,
        t[30] / drone
    );
    // The labels of that frame again (boxes, visibility and each deer's
    // contrast against its surround), as a share of the frame's time. The
    // frame's own ids stand in for the deer-only pass's: the same work.
    let low = r
        .render_with_others(&farm, &deer, &clutter, &low_pose(), &light)
        .expect("frame");
    let mut l: Vec<f64> = (0..60)
        .map(|_| {
            let s = Instant::now();
            black_box(guard_render::frame::labels(
                &low.rgb,
                &low.ids,
                &low.ids,
                low.width,
                deer.len(),
                |_| 0.0,
            ));
            s.elapsed().as_secs_f64()
        })
        .collect();
    l.sort_by(f64::total_cmp);
    println!(
        "its labels ({} deer in view; boxes, visibility, contrast): {:.3} ms, {:.1} % of the frame's time",
        low.labels.len(),
        l[30] * 1e3,
        100.0 * l[30] / t[30]
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
