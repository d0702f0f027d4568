//! The supervisor's choices: an observation in, an action out.
//!
//! The observation is the paper's aggregated state vector (detection
//! confidence, flight status, battery, waypoints), never pixels. The
//! rule-based policy is the default; a learned policy implements the same
//! trait. A policy only chooses among actions the safety rules allow: the
//! mission's shield (reserve, weather, dawn, faults) acts before and
//! regardless of it, so no policy can fly the drone below its reserve.

use crate::vision::TrackId;
use serde::{Deserialize, Serialize};

/// What the drone is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightStatus {
    /// On the dock.
    Docked,
    /// Climbing from the dock.
    TakingOff,
    /// Flying the coverage tour.
    Patrolling,
    /// Deterring a herd.
    Deterring,
    /// Flying home.
    Returning,
    /// Descending onto the pad.
    Landing,
    /// The flight controller has the vehicle (its failsafe, a pilot, a
    /// ground station).
    Autopilot,
    /// Put down away from the dock; waits for an operator.
    Away,
}

/// The state vector a policy sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Mean confidence of the confirmed track on offer (0 when none).
    pub detection_confidence: f64,
    /// The confirmed track on offer, if any.
    pub track: Option<TrackId>,
    /// Distance to that track, metres (0 when none).
    pub track_distance_m: f64,
    /// Flight status.
    pub flight: FlightStatus,
    /// State of charge, 0..1.
    pub battery_soc: f64,
    /// Energy left beyond what the way home and the reserve need, kJ.
    pub energy_margin_kj: f64,
    /// Index of the next tour waypoint.
    pub waypoint_index: usize,
    /// Waypoints in the tour.
    pub waypoints_total: usize,
}

/// What a policy may choose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Go on with the tour.
    Continue,
    /// Deter the track on offer.
    Deter,
    /// Go home now.
    ReturnToDock,
}

/// A supervisor policy.
pub trait Policy {
    /// The action for this observation.
    fn decide(&mut self, obs: &Observation) -> Action;
}

/// The default rules: deter every confirmed deer on offer, otherwise fly
/// the tour.
#[derive(Debug, Clone, Copy, Default)]
pub struct RulePolicy;

impl Policy for RulePolicy {
    fn decide(&mut self, obs: &Observation) -> Action {
        if obs.track.is_some() {
            Action::Deter
        } else {
            Action::Continue
        }
    }
}
