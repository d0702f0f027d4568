//! What a run of the world gives back: its nights, incursions, event
//! log and totals, and the clutter its false positives came from. Plain
//! data; nothing here runs the world.

use crate::report::{Incursion, NightStats, Trace};

/// The outcome of a run.
pub struct Outcome {
    /// One row a night.
    pub nights: Vec<NightStats>,
    /// Every incursion.
    pub incursions: Vec<Incursion>,
    /// SHA-256 of the event log.
    pub log_sha256: String,
    /// The log's text, when kept.
    pub log: Option<Vec<u8>>,
    /// Lines in the log.
    pub log_lines: u64,
    /// The trace night's details, when asked for.
    pub trace: Option<Trace>,
    /// Time-to-deter samples, seconds.
    pub time_to_deter_s: Vec<f64>,
    /// Equivalent full charge cycles per drone.
    pub charge_cycles: Vec<f64>,
    /// Least in-flight state of charge seen, 0..1.
    pub min_in_flight_soc: f64,
    /// Energy drawn in flight, kJ, all drones.
    pub energy_kj: f64,
    /// Why the run stopped early, if it did (a bug guard: never expected).
    pub stalled: Option<String>,
    /// Decisions asked of the policies, and the choices the shield overrode.
    pub policy_counts: (u64, u64),
    /// The field's clutter, where the false positives come from.
    pub clutter: ClutterSummary,
}

/// The clutter of a run: how many pieces, and the chance that a frame
/// seeing one takes it for a deer, by light.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClutterSummary {
    /// Pieces in the field.
    pub pieces: usize,
    /// Chance per frame of a piece in view, day, dusk and night.
    pub chance_day_dusk_night: [f64; 3],
    /// Ground a patrol frame sees within the table's reach, m².
    pub view_m2: f64,
}
