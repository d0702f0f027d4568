//! `guard season` and `guard night`: run the twin and write what it saw.

use crate::files::write_file;
use crate::svg;
use anyhow::{Context, Result};
use guard_core::farm::Farm;
use guard_core::time::Date;
use guard_twin::Scenario;
use guard_twin::season::{Season, run_season};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What to run and where to write it.
pub struct SeasonArgs {
    /// Drones.
    pub drones: usize,
    /// First evening.
    pub from: Date,
    /// Last evening.
    pub to: Date,
    /// Seed.
    pub seed: u64,
    /// Scenario file.
    pub scenario: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Night to trace (battery plot, track map).
    pub trace: Option<Date>,
    /// Also write the trace as JSON (`guard night`).
    pub full_trace: bool,
}

/// Read a scenario file (or the defaults) and its weather CSV.
pub fn read_scenario(path: Option<&Path>) -> Result<(Scenario, Option<String>)> {
    Scenario::read_file(path).map_err(anyhow::Error::msg)
}

/// Run and write every output.
pub fn run(farm: &Farm, a: &SeasonArgs) -> Result<()> {
    let (sc, weather) = read_scenario(a.scenario.as_deref())?;
    let nights = a.to.days_since_epoch() - a.from.days_since_epoch() + 1;
    if nights < 1 {
        anyhow::bail!("--to {} is before --from {}", a.to, a.from);
    }
    if nights > 3660 {
        anyhow::bail!("{nights} nights is more than ten years; split the run");
    }
    let trace = a.trace.unwrap_or_else(|| {
        Date::from_days_since_epoch(a.from.days_since_epoch() + (nights - 1) / 2)
    });
    crate::files::prepare_out_dir(&a.out, "--out")?;
    let started = std::time::Instant::now();
    let total = nights as usize;
    let mut bar = |done: usize| {
        let w = 30;
        let filled = (done * w / total.max(1)).min(w);
        eprint!(
            "\r[{}{}] {done}/{total} nights",
            "#".repeat(filled),
            ".".repeat(w - filled)
        );
        let _ = std::io::stderr().flush();
    };
    let season = run_season(
        farm,
        &sc,
        a.drones,
        a.from,
        a.to,
        a.seed,
        Some(trace),
        true,
        weather.as_deref(),
        &mut bar,
    )
    .map_err(anyhow::Error::msg)?;
    eprintln!(
        " in {:.2} s (and the season without a drone)",
        started.elapsed().as_secs_f64()
    );
    write_outputs(farm, &sc, &season, &a.out)?;
    if a.full_trace
        && let Some(tr) = &season.trace
    {
        write_file(
            &a.out.join("trace.json"),
            &(serde_json::to_string_pretty(tr)? + "\n"),
        )?;
    }
    print_summary(&season);
    println!("wrote {}", a.out.display());
    Ok(())
}

fn print_summary(s: &Season) {
    let m = &s.summary;
    println!(
        "{}: {} night(s) {} .. {}, {} drone(s), seed {}",
        m.farm, m.nights, m.from, m.to, m.drones, m.seed
    );
    println!(
        "  flight {:.1} h, {} laps, {:.0} kJ, {:.1} charge cycles, {} landings ({} retries)",
        m.flight_hours, m.laps, m.energy_kj, m.charge_cycles, m.landings, m.landing_retries
    );
    if m.takeovers > 0 {
        println!(
            "  the flight controller took over {} time(s); {} put the drone down away from its pad",
            m.takeovers, m.landed_away
        );
    }
    if m.landed_beside_dock > 0 {
        println!(
            "  {} landing(s) gave up on the dock's tag and landed on the safe spot beside the dock",
            m.landed_beside_dock
        );
    }
    println!(
        "  deer: {} incursions, {} detected, {} deterrence flights, {} scared off, median time to deter {}",
        m.deer_incursions,
        m.deer_detected,
        m.deterrence_flights,
        m.deer_deterred,
        m.median_time_to_deter_s
            .map_or("-".into(), |t| format!("{t:.0} s"))
    );
    let c = &m.clutter;
    println!(
        "  false positives: {} deterrence flights at no deer, {} confirmed tracks at no deer, {} deer not chased on places learned as clutter; {} pieces of clutter, each taken for a deer in {:.0}/{:.0}/{:.0} % of the frames that see it (day/dusk/night)",
        m.false_deterrence_flights,
        m.false_confirmations,
        m.deer_declined_as_clutter,
        c.pieces,
        c.chance_day_dusk_night[0] * 100.0,
        c.chance_day_dusk_night[1] * 100.0,
        c.chance_day_dusk_night[2] * 100.0
    );
    println!(
        "  deer-minutes in the field {:.0} (without a drone {:.0}): damage {:.1} kg vs {:.1} kg, reduced by {:.1} %",
        m.deer_minutes_in_field,
        m.deer_minutes_in_field_without_drone,
        m.damage_kg,
        m.damage_kg_without_drone,
        m.damage_reduction_pct
    );
    let v = &m.violations;
    println!(
        "  violations: geofence {}, obstacle clearance {}, reserve {}, depleted battery {}, not docked at dawn {}; min in-flight SoC {:.1} %",
        v.geofence,
        v.obstacle_clearance,
        v.reserve,
        v.depleted_battery,
        v.not_docked_at_dawn,
        m.min_in_flight_soc_pct
    );
    println!(
        "  event log {} lines, sha256 {}",
        m.event_log_lines, m.event_log_sha256
    );
}

fn write_outputs(farm: &Farm, sc: &Scenario, s: &Season, out: &Path) -> Result<()> {
    let json = serde_json::to_string_pretty(&s.summary)?;
    write_file(&out.join("summary.json"), &(json + "\n"))?;
    let csv = guard_twin::report::nights_csv(
        &s.nights,
        &s.nights_without,
        sc.deer.damage_kg_per_deer_min,
    );
    write_file(&out.join("nights.csv"), &csv)?;
    if let Some(log) = &s.log {
        let p = out.join("events.jsonl");
        std::fs::write(&p, log).with_context(|| format!("cannot write {}", p.display()))?;
    }
    // Damage per night with and without the drone.
    let kg = sc.deer.damage_kg_per_deer_min;
    let ticks: Vec<(f64, String)> = s
        .nights
        .iter()
        .enumerate()
        .filter(|(k, n)| *k == 0 || n.date.ends_with("-01"))
        .map(|(k, n)| (k as f64, n.date[5..].to_string()))
        .collect();
    let with: Vec<(f64, f64)> = s
        .nights
        .iter()
        .enumerate()
        .map(|(k, n)| (k as f64, n.deer_minutes * kg))
        .collect();
    let without: Vec<(f64, f64)> = s
        .nights_without
        .iter()
        .enumerate()
        .map(|(k, n)| (k as f64, n.deer_minutes * kg))
        .collect();
    let title = format!(
        "{}: crop damage per night, {:.1} % less with GUARD ({:.0} kg vs {:.0} kg)",
        farm.name,
        s.summary.damage_reduction_pct,
        s.summary.damage_kg,
        s.summary.damage_kg_without_drone
    );
    let chart = svg::line_chart(
        &title,
        "damage, kg per night",
        &ticks,
        &[
            ("without a drone".into(), without),
            ("with GUARD".into(), with),
        ],
        None,
    );
    write_file(&out.join("damage.svg"), &chart)?;
    if let Some(tr) = &s.trace {
        let t0 = tr.battery.first().map_or(0.0, |b| b.0);
        let soc: Vec<(f64, f64)> = tr
            .battery
            .iter()
            .map(|b| ((b.0 - t0) / 3600.0, b.1 * 100.0))
            .collect();
        let temp: Vec<(f64, f64)> = tr
            .battery
            .iter()
            .map(|b| ((b.0 - t0) / 3600.0, b.2))
            .collect();
        let hours = soc.last().map_or(0.0, |p| p.0).ceil() as i64;
        let ticks: Vec<(f64, String)> =
            (0..=hours).map(|h| (h as f64, format!("+{h} h"))).collect();
        let reserve = sc.mission.charge.reserve_fraction * 100.0;
        let line: Vec<(f64, f64)> = vec![(0.0, reserve), (hours as f64, reserve)];
        let chart = svg::line_chart(
            &format!(
                "drone 1, night of {}: state of charge (weakest cell) and pack temperature",
                tr.date
            ),
            "percent / Celsius",
            &ticks,
            &[
                ("state of charge, %".into(), soc),
                ("pack temperature, C".into(), temp),
                ("reserve, %".into(), line),
            ],
            Some((0.0, 100.0)),
        );
        write_file(&out.join("battery.svg"), &chart)?;
        let inc: Vec<([f64; 2], [f64; 2], bool)> = s
            .incursions
            .iter()
            .map(|i| (i.entry_m, i.spot_m, i.deterred))
            .collect();
        let map = svg::season_map(
            farm,
            &format!(
                "{}: {} deer incursions this season; drone track of {}",
                farm.name,
                inc.len(),
                tr.date
            ),
            &inc,
            &tr.track,
        );
        write_file(&out.join("map.svg"), &map)?;
    }
    Ok(())
}
