//! What a ground station shows of one drone's mission: the mission's own
//! view of itself (where it believes it is, what it is doing, its pack, its
//! deer tracks), as one plain, serialisable snapshot. The twin and the real
//! driver read the same snapshot from the same `Mission`, so a station
//! shows either the same way.
//!
//! Pure data: taking a view never changes the mission, and it never reads
//! a clock (the driver stamps it).

use super::io::{ChargerState, Frame, ReturnReason};
use super::policy::FlightStatus;
use crate::time::Timestamp;
use crate::vision::TrackId;
use serde::{Deserialize, Serialize};

/// One drone's mission, as it sees itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionView {
    /// Which drone (from 1).
    pub drone: usize,
    /// What it is doing.
    pub status: FlightStatus,
    /// Why it is going home, while it is.
    pub returning: Option<ReturnReason>,
    /// The track it is deterring, while it is.
    pub deterring: Option<TrackId>,
    /// Its position by the latest telemetry, local metres.
    pub position_m: Option<[f64; 2]>,
    /// Where it is flying to, local metres.
    pub target_m: Option<[f64; 2]>,
    /// Its station (the dock), local metres.
    pub station_m: [f64; 2],
    /// The pack's state of charge, 0..1.
    pub soc: f64,
    /// The charger's state.
    pub charger: ChargerState,
    /// Laps flown.
    pub laps: u64,
    /// The tour point it flies to next.
    pub next_waypoint: usize,
    /// The operator paused the patrol.
    pub paused: bool,
    /// The operator stopped flying.
    pub stopped: bool,
    /// The flight controller link is up.
    pub link_up: bool,
    /// GPS is good enough to fly on.
    pub gps_ok: bool,
    /// The detector is heard.
    pub detector_ok: bool,
    /// Deer tracks on the ground.
    pub tracks: Vec<TrackView>,
}

/// A deer track, as a station draws it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackView {
    /// Id.
    pub id: TrackId,
    /// Latest position, local metres.
    pub position_m: [f64; 2],
    /// Mean confidence of its detections.
    pub confidence: f64,
    /// Confirmed as deer.
    pub confirmed: bool,
}

/// What a ground station shows at one moment, from either driver: each
/// drone as its mission sees itself and as the driver sees it, and (in the
/// twin only) where the deer truly are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// When (the driver's clock: virtual in the twin, real in flight).
    pub time: Timestamp,
    /// The night's patrol window (dusk, dawn), once known.
    pub window: Option<(Timestamp, Timestamp)>,
    /// The drones.
    pub drones: Vec<DroneSnapshot>,
    /// Every deer in the field, local metres: the twin's truth (empty in
    /// flight, where only the tracks say where deer are).
    pub deer_truth: Vec<[f64; 2]>,
}

/// One drone in a [`Snapshot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DroneSnapshot {
    /// What its mission knows.
    pub mission: MissionView,
    /// Where it is, local metres (z above ground): the twin's truth, or
    /// the flight controller's estimate in flight.
    pub position_m: [f64; 3],
    /// Motors armed.
    pub armed: bool,
    /// Deterrent lights and sound on.
    pub deterrent: bool,
    /// Charging on the dock.
    pub charging: bool,
    /// The detector's latest frame with boxes: when, and its boxes.
    pub last_frame: Option<Frame>,
}
