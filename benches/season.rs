//! Twin benchmark: a whole season (15 April to 31 October, one drone, the
//! paper's farm, the default scenario) against the baseline of the same
//! season without a drone (deer, weather and calendar only) in the same
//! run; prints simulated time over wall time for both and their ratio.
//! Target: the season in at most 1 s on one core. Run with
//! `cargo bench --bench season`.

mod common;

use common::paper_farm;
use criterion::{Criterion, criterion_group};
use guard_core::farm::Farm;
use guard_core::plan::{Plan, plan};
use guard_core::time::Date;
use guard_twin::{RunConfig, Scenario, World};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn cfg(with_drones: bool) -> RunConfig {
    RunConfig {
        from: "2025-04-15".parse::<Date>().expect("date"),
        to: "2025-10-31".parse::<Date>().expect("date"),
        seed: 0,
        with_drones,
        trace_night: None,
        keep_log: false,
        record_missions: false,
    }
}

fn season(farm: &Farm, p: &Plan, sc: &Scenario, with_drones: bool) -> u64 {
    let w = World::new(farm, p, sc, cfg(with_drones)).expect("world");
    let o = w.run();
    assert!(o.stalled.is_none());
    o.log_lines
}

fn bench(c: &mut Criterion) {
    let farm = paper_farm();
    let sc = Scenario::default();
    let p = plan(&farm, &sc.plan).expect("plan");
    let mut g = c.benchmark_group("season_paper_farm");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("no_drone_baseline", |b| {
        b.iter(|| black_box(season(&farm, &p, &sc, false)))
    });
    g.bench_function("one_drone", |b| {
        b.iter(|| black_box(season(&farm, &p, &sc, true)))
    });
    g.finish();
}

fn ratios() {
    let farm = paper_farm();
    let sc = Scenario::default();
    let p = plan(&farm, &sc.plan).expect("plan");
    let c = cfg(true);
    let simulated_s = (c.to.days_since_epoch() - c.from.days_since_epoch() + 1) as f64 * 86_400.0;
    let time = |with: bool| {
        let mut t: Vec<f64> = (0..5)
            .map(|_| {
                let s = Instant::now();
                black_box(season(&farm, &p, &sc, with));
                s.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[2]
    };
    let (base, one) = (time(false), time(true));
    println!("\n== season, 200 nights (median of 5, same run) ==");
    println!(
        "no drone (baseline): {:.1} ms, {:.2e} x real time; one drone: {:.1} ms, {:.2e} x real time; the drone's mission costs {:.1}x the baseline",
        base * 1e3,
        simulated_s / base,
        one * 1e3,
        simulated_s / one,
        one / base
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
