//! A season end to end: plan the farm, run the twin with the drones and the
//! counterfactual without them on the same deer streams, and summarise.

use crate::report::{self, Incursion, NightStats, Summary, Trace};
use crate::scenario::Scenario;
use crate::weather;
use crate::world::{Outcome, RunConfig, World};
use guard_core::farm::Farm;
use guard_core::plan::{self, Plan};
use guard_core::time::Date;

/// Why a season cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeasonError {
    /// The planner refused.
    #[error("planning the farm: {0}")]
    Plan(String),
    /// The world could not be set up.
    #[error("{0}")]
    Setup(String),
}

/// What a season produced.
pub struct Season {
    /// The plan flown.
    pub plan: Plan,
    /// The summary.
    pub summary: Summary,
    /// Nights with the drones.
    pub nights: Vec<NightStats>,
    /// Nights without.
    pub nights_without: Vec<NightStats>,
    /// Incursions with the drones.
    pub incursions: Vec<Incursion>,
    /// The event log's text, when kept.
    pub log: Option<Vec<u8>>,
    /// The traced night.
    pub trace: Option<Trace>,
}

/// Run a season: `drones` drones from `from` to `to` (evenings, inclusive).
/// `weather_table` replaces the seeded weather when given.
#[allow(clippy::too_many_arguments)]
pub fn run_season(
    farm: &Farm,
    sc: &Scenario,
    drones: usize,
    from: Date,
    to: Date,
    seed: u64,
    trace_night: Option<Date>,
    keep_log: bool,
    weather_table: Option<&str>,
    progress: &mut dyn FnMut(usize),
) -> Result<Season, SeasonError> {
    let mut pc = sc.plan.clone();
    pc.drones = drones;
    let plan = plan::plan(farm, &pc).map_err(|e| SeasonError::Plan(e.to_string()))?;
    if let Some(bad) = plan.drones.iter().find(|d| !d.valid) {
        return Err(SeasonError::Plan(format!(
            "the tour of drone {} is not valid: {}",
            bad.drone,
            bad.problems.join("; ")
        )));
    }
    let table = match weather_table {
        Some(text) => Some(
            weather::parse_csv(text)
                .map_err(|e| SeasonError::Setup(format!("weather CSV: {e}")))?,
        ),
        None => None,
    };
    let run =
        |with_drones: bool, progress: &mut dyn FnMut(usize)| -> Result<Outcome, SeasonError> {
            let cfg = RunConfig {
                from,
                to,
                seed,
                with_drones,
                trace_night,
                keep_log: keep_log && with_drones,
                record_missions: false,
            };
            let w = match &table {
                Some(t) => World::with_weather_table(farm, &plan, sc, cfg, t.clone()),
                None => World::new(farm, &plan, sc, cfg),
            }
            .map_err(SeasonError::Setup)?;
            Ok(w.run_with(progress))
        };
    let with = run(true, progress)?;
    let without = run(false, &mut |_| {})?;
    if let Some(why) = with.stalled.as_ref().or(without.stalled.as_ref()) {
        return Err(SeasonError::Setup(why.clone()));
    }
    let (fs, laps, inc, det, fc, dfl, dm, land, retr, wx, v) = report::totals(&with.nights);
    let dm_without: f64 = without.nights.iter().map(|n| n.deer_minutes).sum();
    let kg = sc.deer.damage_kg_per_deer_min;
    let summary = Summary {
        farm: farm.name.clone(),
        seed,
        from: from.to_string(),
        to: to.to_string(),
        drones,
        nights: with.nights.len(),
        flight_hours: fs / 3600.0,
        laps,
        deer_incursions: inc,
        deer_detected: det,
        false_confirmations: fc,
        deterrence_flights: dfl,
        false_deterrence_flights: with.nights.iter().map(|n| n.false_deterrence_flights).sum(),
        deer_declined_as_clutter: with.nights.iter().map(|n| n.deer_declined_as_clutter).sum(),
        clutter: with.clutter,
        deer_deterred: with.time_to_deter_s.len(),
        median_time_to_deter_s: report::median(&with.time_to_deter_s),
        deer_minutes_in_field: dm,
        deer_minutes_in_field_without_drone: dm_without,
        damage_kg: dm * kg,
        damage_kg_without_drone: dm_without * kg,
        damage_reduction_pct: if dm_without > 0.0 {
            100.0 * (1.0 - dm / dm_without)
        } else {
            0.0
        },
        energy_kj: with.energy_kj,
        charge_cycles: with.charge_cycles.iter().sum(),
        min_in_flight_soc_pct: with.min_in_flight_soc * 100.0,
        landings: land,
        landing_retries: retr,
        weather_no_go_nights: wx,
        takeovers: with.nights.iter().map(|n| n.takeovers).sum(),
        landed_away: with.nights.iter().map(|n| n.landed_away).sum(),
        landed_beside_dock: with.nights.iter().map(|n| n.landed_beside_dock).sum(),
        violations: v,
        policy: sc.policy.kind,
        policy_decisions: with.policy_counts.0,
        shield_overrides: with.policy_counts.1,
        event_log_lines: with.log_lines,
        event_log_sha256: with.log_sha256.clone(),
    };
    Ok(Season {
        plan,
        summary,
        nights: with.nights,
        nights_without: without.nights,
        incursions: with.incursions,
        log: with.log,
        trace: with.trace,
    })
}
