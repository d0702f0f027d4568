//! Planner benchmarks. Each group times GUARD's best solver against the
//! back-and-forth baseline on the same farm in the same run, and prints the
//! ratio: the paper's farm (target: a plan in under 50 ms) and a farm of
//! 2,000 waypoints (target: under 10 s). Run with `cargo bench --bench planner`.

mod common;

use common::paper_farm;
use criterion::{Criterion, criterion_group};
use glam::DVec2;
use guard_core::farm::{Boundary, Farm, Footprint, Obstacle, ObstacleKind, Station, StationId};
use guard_core::geo::{LatLon, LocalFrame};
use guard_core::plan::solvers::SolverKind;
use guard_core::plan::{PlanConfig, plan};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// A 1,900 m x 1,520 m field: a 50 x 40 grid of 38 m spacing (2,000
/// points) with twelve obstacles that drop some and force detours.
fn big_farm() -> Farm {
    let rect = |x0: f64, y0: f64, w: f64, h: f64| {
        vec![
            DVec2::new(x0, y0),
            DVec2::new(x0 + w, y0),
            DVec2::new(x0 + w, y0 + h),
            DVec2::new(x0, y0 + h),
        ]
    };
    let mut obstacles = Vec::new();
    for k in 0..12 {
        let x = 120.0 + 140.0 * k as f64;
        let y = 150.0 + 97.0 * ((k * 7) % 12) as f64;
        obstacles.push(Obstacle {
            name: format!("obstacle {k}"),
            kind: if k % 2 == 0 {
                ObstacleKind::Building
            } else {
                ObstacleKind::Tree
            },
            height_m: 20.0,
            footprint: if k % 3 == 0 {
                Footprint::Circle {
                    center: DVec2::new(x, y),
                    radius_m: 12.0,
                }
            } else {
                Footprint::Polygon(rect(x, y, 30.0 + 5.0 * k as f64, 25.0))
            },
        });
    }
    Farm::new(
        "2,000-waypoint farm".into(),
        LocalFrame::new(LatLon {
            lat_deg: 44.9,
            lon_deg: -93.0,
        }),
        Boundary {
            outer: rect(0.0, 0.0, 1900.0, 1520.0),
            holes: vec![],
        },
        obstacles,
        vec![],
        vec![],
        vec![Station {
            id: StationId("S1".into()),
            position: DVec2::new(950.0, 800.0),
        }],
    )
    .expect("valid big farm")
}

fn cfg(solver: SolverKind) -> PlanConfig {
    PlanConfig {
        solver,
        ..PlanConfig::default()
    }
}

fn median_time(f: &dyn Fn(), runs: usize) -> Duration {
    let mut t: Vec<Duration> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed()
        })
        .collect();
    t.sort();
    t[runs / 2]
}

fn paper(c: &mut Criterion) {
    let farm = paper_farm();
    plan(&farm, &cfg(SolverKind::Best)).expect("the paper farm plans");
    let mut g = c.benchmark_group("paper_farm_one_drone");
    g.bench_function("back_and_forth_baseline", |b| {
        b.iter(|| black_box(plan(&farm, &cfg(SolverKind::BackAndForth))))
    });
    g.bench_function("best", |b| {
        b.iter(|| black_box(plan(&farm, &cfg(SolverKind::Best))))
    });
    g.finish();
}

fn scale(c: &mut Criterion) {
    let farm = big_farm();
    plan(&farm, &cfg(SolverKind::Best)).expect("the big farm plans");
    let mut g = c.benchmark_group("farm_2000_waypoints");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_millis(10));
    g.bench_function("back_and_forth_baseline", |b| {
        b.iter(|| black_box(plan(&farm, &cfg(SolverKind::BackAndForth))))
    });
    g.bench_function("best", |b| {
        b.iter(|| black_box(plan(&farm, &cfg(SolverKind::Best))))
    });
    g.finish();
}

fn ratios() {
    println!("\n== ratios (median wall time, same run) ==");
    for (name, farm, runs) in [
        ("paper farm", paper_farm(), 21),
        ("2,000-waypoint farm", big_farm(), 3),
    ] {
        let base = median_time(
            &|| drop(black_box(plan(&farm, &cfg(SolverKind::BackAndForth)))),
            runs,
        );
        let best = median_time(
            &|| drop(black_box(plan(&farm, &cfg(SolverKind::Best)))),
            runs,
        );
        let p = plan(&farm, &cfg(SolverKind::Best)).expect("plans");
        let b = plan(&farm, &cfg(SolverKind::BackAndForth)).expect("plans");
        println!(
            "{name}: {} waypoints; back-and-forth {:.1} ms ({:.2} kJ), best {:.1} ms ({:.2} kJ): best takes {:.1}x the baseline's time for {:.1}% less energy",
            p.coverage_waypoints_local_m.len(),
            base.as_secs_f64() * 1e3,
            b.total_energy_kj,
            best.as_secs_f64() * 1e3,
            p.total_energy_kj,
            best.as_secs_f64() / base.as_secs_f64(),
            100.0 * (1.0 - p.total_energy_kj / b.total_energy_kj)
        );
    }
}

criterion_group!(benches, paper, scale);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
