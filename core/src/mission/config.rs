//! The mission's configuration: every field with a default, unit and
//! source, and its validation. Only data: no behaviour beyond checking.

use super::charge::{ChargeConfig, PackSpec};
use super::takeover::TakeoverRules;
use crate::camera::Intrinsics;
use crate::vision::{ClutterMapConfig, TrackerConfig};
use serde::{Deserialize, Serialize};

/// Everything that shapes the mission's behaviour. Every field has a
/// default; "assumed" marks values no source gives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionConfig {
    /// Patrol ground speed, m/s (assumed).
    pub cruise_speed_mps: f64,
    /// Speed towards a herd, m/s (assumed).
    pub deter_speed_mps: f64,
    /// Climb rate on take-off, m/s (assumed; PX4 `MPC_Z_VEL_MAX_UP` is 3).
    pub climb_mps: f64,
    /// Descent rate on landing, m/s (assumed; PX4 `MPC_LAND_SPEED` is 0.7).
    pub descent_mps: f64,
    /// Power while hovering, kW (assumed for a 6S quadcopter of this size).
    pub hover_kw: f64,
    /// Hover time every flight decision budgets for (a GPS hold, a link
    /// failsafe), seconds.
    pub contingency_hover_s: f64,
    /// Time a landing may spend over the pad before it descends (the PX4
    /// adapter settles there first), seconds, added to the descent when the
    /// core waits to hear the landing end (measured: 27 s in PX4 SITL).
    pub landing_settle_s: f64,
    /// Altitude of the hop when a landing is retried, metres.
    pub retry_altitude_m: f64,
    /// Landings tried before giving up docking.
    pub landing_attempts: u32,
    /// No flight above this mean wind, m/s (assumed: small quadcopters'
    /// usual limit).
    pub max_wind_mps: f64,
    /// No flight above this rain rate, mm/h (assumed: no IP rating).
    pub max_rain_mm_h: f64,
    /// GPS is degraded above this horizontal uncertainty, metres.
    pub max_gps_eph_m: f64,
    /// Hover this long waiting for GPS before going home, seconds.
    pub gps_hold_s: f64,
    /// The detector is silent after this long without word, seconds.
    pub detector_timeout_s: f64,
    /// Whether a silent detector sends the drone home (off only for flights
    /// without a camera, which then see no deer).
    pub require_detector: bool,
    /// Longest deterrence, seconds (assumed).
    pub deter_max_s: f64,
    /// Follow a herd once it has moved this far, metres.
    pub deter_retarget_m: f64,
    /// Be on the pad this long before dawn, seconds.
    pub dawn_margin_s: f64,
    /// Don't start a sortie shorter than this before dawn, seconds.
    pub min_sortie_s: f64,
    /// How long the drone stays on the pad when its policy chooses to
    /// wait before it asks again, seconds (assumed).
    pub policy_wait_s: f64,
    /// Wait this long for a vehicle command's answer beyond its expected
    /// duration, seconds.
    pub command_timeout_s: f64,
    /// Times a refused or unanswered command is sent again.
    pub command_retries: u32,
    /// Detector confidence threshold (the paper's F1-optimal 0.337).
    pub confidence_threshold: f64,
    /// Camera intrinsics.
    pub camera: Intrinsics,
    /// Camera gimbal pitch, degrees (negative looks down; assumed).
    pub camera_pitch_deg: f64,
    /// Track confirmation.
    pub tracker: TrackerConfig,
    /// Places learned as clutter (deterrence flights that found nothing
    /// there), no longer chased.
    pub clutter_map: ClutterMapConfig,
    /// Charge management.
    pub charge: ChargeConfig,
    /// The flight pack.
    pub pack: PackSpec,
    /// Whether the pack on board at start was charged safely.
    pub initial_pack_safe: bool,
    /// What to do when the flight controller takes the vehicle.
    pub takeover: TakeoverRules,
    /// After the vehicle refuses a take-off, wait this long (times the
    /// refusals in a row, up to ten) before asking again, seconds.
    pub takeoff_retry_s: f64,
    /// Find the vehicle as it is at start and answer by the start-up
    /// rules (`startup.rs`), instead of taking it as docked on its pad.
    /// Every real driver turns this on; the twin starts its drones docked.
    pub startup_rules: bool,
}

impl Default for MissionConfig {
    fn default() -> Self {
        MissionConfig {
            cruise_speed_mps: 5.0,
            deter_speed_mps: 8.0,
            climb_mps: 2.0,
            descent_mps: 1.0,
            hover_kw: 0.45,
            contingency_hover_s: 90.0,
            landing_settle_s: 45.0,
            retry_altitude_m: 3.0,
            landing_attempts: 3,
            max_wind_mps: 10.0,
            max_rain_mm_h: 0.5,
            max_gps_eph_m: 1.5,
            gps_hold_s: 60.0,
            detector_timeout_s: 15.0,
            require_detector: true,
            deter_max_s: 240.0,
            deter_retarget_m: 5.0,
            dawn_margin_s: 300.0,
            min_sortie_s: 600.0,
            policy_wait_s: 300.0,
            command_timeout_s: 20.0,
            command_retries: 3,
            confidence_threshold: 0.337,
            camera: Intrinsics::default(),
            camera_pitch_deg: -60.0,
            tracker: TrackerConfig::default(),
            clutter_map: ClutterMapConfig::default(),
            charge: ChargeConfig::default(),
            pack: PackSpec::default(),
            initial_pack_safe: true,
            takeover: TakeoverRules::default(),
            takeoff_retry_s: 60.0,
            startup_rules: false,
        }
    }
}

/// Why a mission cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// A configuration value is out of range.
    #[error("mission config: {field} = {value}: {problem}")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        problem: &'static str,
    },
    /// The tour is empty.
    #[error("the tour of drone {0} has no waypoints")]
    EmptyTour(usize),
    /// A tour point has no safe path from the previous one.
    #[error("no safe path from the station or waypoint before tour point {0}")]
    Unreachable(usize),
}

impl MissionConfig {
    /// Check every value.
    pub fn validate(&self) -> Result<(), MissionError> {
        let positive = [
            ("cruise_speed_mps", self.cruise_speed_mps),
            ("deter_speed_mps", self.deter_speed_mps),
            ("climb_mps", self.climb_mps),
            ("descent_mps", self.descent_mps),
            ("retry_altitude_m", self.retry_altitude_m),
            ("landing_settle_s", self.landing_settle_s),
            ("detector_timeout_s", self.detector_timeout_s),
            ("deter_max_s", self.deter_max_s),
            ("command_timeout_s", self.command_timeout_s),
            ("pack.capacity_ah", self.pack.capacity_ah),
            ("charge.max_contact_mohm", self.charge.max_contact_mohm),
            ("pack.nominal_cell_v", self.pack.nominal_cell_v),
            ("tracker.max_age_s", self.tracker.max_age_s),
            ("tracker.gate_m", self.tracker.gate_m),
            ("camera.hfov_deg", self.camera.hfov_deg),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(MissionError::Config {
                    field,
                    value,
                    problem: "must be a positive number",
                });
            }
        }
        let non_negative = [
            ("hover_kw", self.hover_kw),
            ("contingency_hover_s", self.contingency_hover_s),
            ("max_wind_mps", self.max_wind_mps),
            ("max_rain_mm_h", self.max_rain_mm_h),
            ("max_gps_eph_m", self.max_gps_eph_m),
            ("gps_hold_s", self.gps_hold_s),
            ("deter_retarget_m", self.deter_retarget_m),
            ("dawn_margin_s", self.dawn_margin_s),
            ("min_sortie_s", self.min_sortie_s),
            ("policy_wait_s", self.policy_wait_s),
            ("charge.charger_retry_s", self.charge.charger_retry_s),
            ("charge.charger_start_s", self.charge.charger_start_s),
            ("takeoff_retry_s", self.takeoff_retry_s),
            ("takeover.reengage_after_s", self.takeover.reengage_after_s),
            (
                "takeover.ask_return_after_s",
                self.takeover.ask_return_after_s,
            ),
            ("takeover.link_recent_s", self.takeover.link_recent_s),
            ("takeover.gps_recent_s", self.takeover.gps_recent_s),
            ("takeover.pad_radius_m", self.takeover.pad_radius_m),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(MissionError::Config {
                    field,
                    value,
                    problem: "must be a number >= 0",
                });
            }
        }
        let fractions = [
            ("confidence_threshold", self.confidence_threshold),
            ("charge.reserve_fraction", self.charge.reserve_fraction),
            (
                "charge.estimate_margin_fraction",
                self.charge.estimate_margin_fraction,
            ),
            ("charge.takeoff_soc", self.charge.takeoff_soc),
            ("takeover.low_battery_soc", self.takeover.low_battery_soc),
        ];
        for (field, value) in fractions {
            if !(0.0..=1.0).contains(&value) {
                return Err(MissionError::Config {
                    field,
                    value,
                    problem: "must be between 0 and 1",
                });
            }
        }
        if self.camera.hfov_deg >= 170.0 {
            return Err(MissionError::Config {
                field: "camera.hfov_deg",
                value: self.camera.hfov_deg,
                problem: "must be under 170 (a pinhole camera)",
            });
        }
        for (field, px) in [
            ("camera.width_px", self.camera.width_px),
            ("camera.height_px", self.camera.height_px),
        ] {
            if !(1..=65_535).contains(&px) {
                return Err(MissionError::Config {
                    field,
                    value: f64::from(px),
                    problem: "must be 1 to 65535 pixels",
                });
            }
        }
        if !(-90.0..=0.0).contains(&self.camera_pitch_deg) {
            return Err(MissionError::Config {
                field: "camera_pitch_deg",
                value: self.camera_pitch_deg,
                problem: "must be between -90 (straight down) and 0 (level)",
            });
        }
        if self.landing_attempts == 0
            || self.tracker.confirm_hits == 0
            || self.tracker.window_frames == 0
        {
            return Err(MissionError::Config {
                field: "landing_attempts / tracker.confirm_hits / tracker.window_frames",
                value: 0.0,
                problem: "must be at least 1",
            });
        }
        let c = &self.clutter_map;
        if !(c.radius_m.is_finite() && c.radius_m > 0.0 && c.radius_m <= 50.0) {
            return Err(MissionError::Config {
                field: "clutter_map.radius_m",
                value: c.radius_m,
                problem: "must be in (0, 50]",
            });
        }
        if c.max_places == 0 {
            return Err(MissionError::Config {
                field: "clutter_map.max_places",
                value: 0.0,
                problem: "must be at least 1",
            });
        }
        if self.tracker.confirm_hits > self.tracker.window_frames.min(32) {
            return Err(MissionError::Config {
                field: "tracker.confirm_hits",
                value: f64::from(self.tracker.confirm_hits),
                problem: "cannot exceed tracker.window_frames (at most 32)",
            });
        }
        Ok(())
    }
}
