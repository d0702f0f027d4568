//! A twin run written as a flight record (MCAP): the missions' calls and
//! outputs, each drone's fix every second of the night and its state, and
//! the event log, for Foxglove and `guard replay`. Used by `guard night
//! --record` (flat out) and `guard serve --twin --record` (paced).

use anyhow::Result;
use guard_adapters::record::{DroneSetup, RecordWriter, Setup};
use guard_core::farm::Farm;
use guard_core::mission::Assignment;
use guard_core::time::{Duration, Timestamp};
use guard_twin::{Scenario, World};
use std::path::Path;

/// Opens a record of a twin run of `tours` on `farm`.
pub fn create(
    path: &Path,
    farm: &Farm,
    farm_geojson: &str,
    tours: &[Assignment],
    sc: &Scenario,
) -> Result<RecordWriter> {
    Ok(RecordWriter::create(
        path,
        farm.frame,
        &Setup {
            source: "twin".into(),
            farm_geojson: farm_geojson.to_string(),
            drones: tours
                .iter()
                .map(|t| DroneSetup {
                    assignment: t.clone(),
                    mission: sc.mission.clone(),
                    policy: sc.policy.learned.as_ref().map(|p| p.file().clone()),
                })
                .collect(),
        },
    )?)
}

/// Moves what the world recorded since the last call into `r`: the
/// missions' calls and outputs, and the event log's new lines (also
/// given back, for whoever else shows them).
pub fn drain(world: &mut World, r: &mut RecordWriter) -> Vec<u8> {
    for (drone, t, rec) in world.take_records() {
        r.mission_record(drone, t, &rec);
    }
    let bytes = world.take_log();
    for line in String::from_utf8_lossy(&bytes).lines() {
        let t = serde_json::from_str::<serde_json::Value>(line)
            .ok()
            .and_then(|v| v["t_us"].as_i64())
            .map_or(world.now(), Timestamp);
        r.log_line(t, line);
    }
    bytes
}

/// Runs `world` up to `target` a second of the night at a time, writing
/// each drone's snapshot every second; false once the run has ended.
pub fn run_until(world: &mut World, target: Timestamp, r: &mut RecordWriter) -> bool {
    loop {
        let step = world.now() + Duration::from_secs(1);
        let t = if step < target { step } else { target };
        let more = world.run_until(t);
        for d in &world.view().drones {
            r.snapshot(t, d);
        }
        if !more || t >= target {
            return more;
        }
    }
}

/// Runs one twin night of `drones` drones again, recorded, to `path`;
/// gives the event log's hash (the very run `guard night` made).
pub fn record_night(
    farm: &Farm,
    farm_geojson: &str,
    scenario: Option<&Path>,
    drones: usize,
    date: guard_core::time::Date,
    seed: u64,
    path: &Path,
) -> Result<String> {
    let (sc, weather) = crate::season_cmd::read_scenario(scenario)?;
    if weather.is_some() {
        anyhow::bail!(
            "--record runs the scenario's seeded weather; a weather.csv is not supported here"
        );
    }
    let mut pc = sc.plan.clone();
    pc.drones = drones;
    let plan = guard_core::plan::plan(farm, &pc)?;
    let tours: Vec<Assignment> = (0..plan.drones.len())
        .filter_map(|i| Assignment::from_plan(&plan, farm, i))
        .collect();
    let cfg = guard_twin::RunConfig {
        from: date,
        to: date,
        seed,
        with_drones: true,
        trace_night: None,
        keep_log: true,
        record_missions: true,
    };
    let mut world = World::new(farm, &plan, &sc, cfg).map_err(anyhow::Error::msg)?;
    let mut r = create(path, farm, farm_geojson, &tours, &sc)?;
    let mut t = world.now();
    loop {
        t = t + Duration::from_secs(600);
        let more = run_until(&mut world, t, &mut r);
        drain(&mut world, &mut r);
        if !more {
            break;
        }
    }
    let n = r.finish()?;
    let outcome = world.into_outcome();
    eprintln!(
        "flight record {} ({n} messages; event log sha256 {})",
        path.display(),
        outcome.log_sha256
    );
    Ok(outcome.log_sha256)
}
