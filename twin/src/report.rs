//! What a run measured: one row a night, the incursions, a trace of one
//! night, and the season's summary (with the counterfactual season without
//! a drone on the same deer streams, so the damage prevented is measured).

use guard_core::time::{Date, Timestamp};
use serde::Serialize;

/// Broken safety rules, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Violations {
    /// Flown segments outside the boundary's margin or in a no-fly zone.
    pub geofence: u32,
    /// Flown segments inside an obstacle's clearance.
    pub obstacle_clearance: u32,
    /// Flights that went below the reserve.
    pub reserve: u32,
    /// Flights with a cell at 0 %.
    pub depleted_battery: u32,
    /// Dawns with a drone not on its pad.
    pub not_docked_at_dawn: u32,
}

impl Violations {
    /// All of them.
    pub fn total(&self) -> u32 {
        self.geofence
            + self.obstacle_clearance
            + self.reserve
            + self.depleted_battery
            + self.not_docked_at_dawn
    }

    fn add(&mut self, o: &Violations) {
        self.geofence += o.geofence;
        self.obstacle_clearance += o.obstacle_clearance;
        self.reserve += o.reserve;
        self.depleted_battery += o.depleted_battery;
        self.not_docked_at_dawn += o.not_docked_at_dawn;
    }
}

/// One night.
#[derive(Debug, Clone, Serialize)]
pub struct NightStats {
    /// Date of the evening.
    pub date: String,
    /// Sunset, seconds since the epoch.
    pub dusk_s: f64,
    /// Sunrise, seconds since the epoch.
    pub dawn_s: f64,
    /// Airborne time, all drones, seconds.
    pub flight_s: f64,
    /// Laps flown.
    pub laps: u64,
    /// Herds that entered the field.
    pub incursions: u32,
    /// ... of which a drone confirmed.
    pub deer_detected: u32,
    /// Confirmed tracks with no deer near them.
    pub false_confirmations: u32,
    /// Deterrence flights.
    pub deterrence_flights: u32,
    /// ... of which at a track with no deer near it.
    pub false_deterrence_flights: u32,
    /// Confirmed tracks of deer not chased because they stood on a place
    /// learned as clutter.
    pub deer_declined_as_clutter: u32,
    /// Deer-minutes in the field.
    pub deer_minutes: f64,
    /// Landings (retries included).
    pub landings: u32,
    /// Landings that were retries.
    pub landing_retries: u32,
    /// Least in-flight state of charge, 0..1 (1 when no flight).
    pub min_soc: f64,
    /// Strongest hourly wind, m/s.
    pub max_wind_mps: f64,
    /// Whether weather kept a drone on the ground at some point.
    pub weather_no_go: bool,
    /// Times the flight controller took a drone from GUARD.
    pub takeovers: u32,
    /// Drones the flight controller put down away from their pads (not
    /// on the pad at dawn, but no violation of GUARD's: see docs/twin.md).
    pub landed_away: u32,
    /// Landings that gave up on the tag and landed on the safe spot beside
    /// the dock (not on the pad at dawn, but a safe end: docs/twin.md).
    pub landed_beside_dock: u32,
    /// Violations.
    pub violations: Violations,
    /// Whether its dawn was reached.
    pub closed: bool,
}

impl NightStats {
    /// An empty night.
    pub fn new(date: Date, dusk: Timestamp, dawn: Timestamp) -> NightStats {
        NightStats {
            date: date.to_string(),
            dusk_s: dusk.as_secs_f64(),
            dawn_s: dawn.as_secs_f64(),
            flight_s: 0.0,
            laps: 0,
            incursions: 0,
            deer_detected: 0,
            false_confirmations: 0,
            deterrence_flights: 0,
            false_deterrence_flights: 0,
            deer_declined_as_clutter: 0,
            deer_minutes: 0.0,
            landings: 0,
            landing_retries: 0,
            min_soc: 1.0,
            max_wind_mps: 0.0,
            weather_no_go: false,
            takeovers: 0,
            landed_away: 0,
            landed_beside_dock: 0,
            violations: Violations::default(),
            closed: false,
        }
    }
}

/// One herd's visit to the field.
#[derive(Debug, Clone, Serialize)]
pub struct Incursion {
    /// Herd.
    pub herd: usize,
    /// Deer.
    pub size: u32,
    /// Entered, seconds since the epoch.
    pub start_s: f64,
    /// Left.
    pub end_s: f64,
    /// Where it entered, local metres.
    pub entry_m: [f64; 2],
    /// Where it meant to graze.
    pub spot_m: [f64; 2],
    /// Whether a drone confirmed it.
    pub detected: bool,
    /// Whether it was scared off.
    pub deterred: bool,
}

/// One night in detail.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trace {
    /// Date.
    pub date: String,
    /// (time s, state of charge, temperature C, airborne) of drone 1.
    pub battery: Vec<(f64, f64, f64, bool)>,
    /// Flown segments: (drone, from, to).
    pub track: Vec<(usize, [f64; 2], [f64; 2])>,
}

/// The season's summary.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Farm.
    pub farm: String,
    /// Seed.
    pub seed: u64,
    /// First evening.
    pub from: String,
    /// Last evening.
    pub to: String,
    /// Drones.
    pub drones: usize,
    /// Nights simulated.
    pub nights: usize,
    /// Airborne hours, all drones.
    pub flight_hours: f64,
    /// Laps.
    pub laps: u64,
    /// Herd incursions.
    pub deer_incursions: u32,
    /// ... confirmed by a drone.
    pub deer_detected: u32,
    /// Confirmed tracks with no deer near them.
    pub false_confirmations: u32,
    /// Deterrence flights.
    pub deterrence_flights: u32,
    /// ... of which at a track with no deer near it (false deterrence).
    pub false_deterrence_flights: u32,
    /// Confirmed tracks of deer not chased because they stood on a place
    /// learned as clutter.
    pub deer_declined_as_clutter: u32,
    /// The field's clutter, where false positives come from.
    pub clutter: crate::world::ClutterSummary,
    /// Herds scared off.
    pub deer_deterred: usize,
    /// Median time from a herd's entry to its flight, seconds.
    pub median_time_to_deter_s: Option<f64>,
    /// Deer-minutes in the field with GUARD.
    pub deer_minutes_in_field: f64,
    /// ... in the same season without a drone.
    pub deer_minutes_in_field_without_drone: f64,
    /// Crop damage with GUARD, kg.
    pub damage_kg: f64,
    /// ... without, kg.
    pub damage_kg_without_drone: f64,
    /// 100 x (1 - with / without).
    pub damage_reduction_pct: f64,
    /// Energy drawn from the packs in flight, kJ.
    pub energy_kj: f64,
    /// Equivalent full charge cycles, all drones.
    pub charge_cycles: f64,
    /// Least in-flight state of charge, percent.
    pub min_in_flight_soc_pct: f64,
    /// Landings.
    pub landings: u32,
    /// Landing retries.
    pub landing_retries: u32,
    /// Nights weather kept a drone down at some point.
    pub weather_no_go_nights: u32,
    /// Times the flight controller took a drone from GUARD (its
    /// failsafes, a pilot, a ground station).
    pub takeovers: u32,
    /// ... of which it put the drone down away from its pad.
    pub landed_away: u32,
    /// Precision landings that diverted to the safe spot beside the dock.
    pub landed_beside_dock: u32,
    /// Violations.
    pub violations: Violations,
    /// The supervisor policy that flew (`rules` or `learned`).
    pub policy: crate::policy::PolicyKind,
    /// Decisions asked of the policy.
    pub policy_decisions: u64,
    /// ... of which the safety rules overrode.
    pub shield_overrides: u64,
    /// Lines in the event log.
    pub event_log_lines: u64,
    /// SHA-256 of `events.jsonl`.
    pub event_log_sha256: String,
}

/// Median of a list (None when empty).
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    })
}

/// Totals of the nights.
pub fn totals(
    nights: &[NightStats],
) -> (f64, u64, u32, u32, u32, u32, f64, u32, u32, u32, Violations) {
    let mut v = Violations::default();
    let (mut fs, mut laps, mut inc, mut det, mut fc, mut dfl, mut dm, mut land, mut retr, mut wx) =
        (0.0, 0, 0, 0, 0, 0, 0.0, 0, 0, 0);
    for n in nights {
        fs += n.flight_s;
        laps += n.laps;
        inc += n.incursions;
        det += n.deer_detected;
        fc += n.false_confirmations;
        dfl += n.deterrence_flights;
        dm += n.deer_minutes;
        land += n.landings;
        retr += n.landing_retries;
        wx += u32::from(n.weather_no_go);
        v.add(&n.violations);
    }
    (fs, laps, inc, det, fc, dfl, dm, land, retr, wx, v)
}

/// `nights.csv`.
pub fn nights_csv(nights: &[NightStats], without: &[NightStats], kg_per_deer_min: f64) -> String {
    let mut s = String::from(
        "date,night_h,flight_h,laps,incursions,deer_detected,deterrence_flights,deer_minutes,deer_minutes_without_drone,damage_kg,damage_kg_without_drone,landings,landing_retries,min_soc_pct,max_wind_mps,weather_no_go,violations\n",
    );
    for (k, n) in nights.iter().enumerate() {
        let wo = without.get(k).map_or(0.0, |w| w.deer_minutes);
        s.push_str(&format!(
            "{},{:.2},{:.2},{},{},{},{},{:.1},{:.1},{:.2},{:.2},{},{},{:.1},{:.1},{},{}\n",
            n.date,
            (n.dawn_s - n.dusk_s) / 3600.0,
            n.flight_s / 3600.0,
            n.laps,
            n.incursions,
            n.deer_detected,
            n.deterrence_flights,
            n.deer_minutes,
            wo,
            n.deer_minutes * kg_per_deer_min,
            wo * kg_per_deer_min,
            n.landings,
            n.landing_retries,
            n.min_soc * 100.0,
            n.max_wind_mps,
            n.weather_no_go,
            n.violations.total()
        ));
    }
    s
}
