//! The supervisor's choices: an observation in, an action out.
//!
//! The observation is the paper's aggregated state vector (detection
//! confidence, flight status, battery, waypoints, the time of night),
//! never pixels. The rule-based policy is the default; a learned policy
//! ([`mlp::MlpPolicy`]) or one driven from outside (a reinforcement
//! learner's environment) implements the same trait.
//!
//! The safety rules (reserve, weather, dawn, faults) are a shield: at each
//! decision the mission tells the policy which actions they allow
//! ([`Observation::allowed`]), and a choice outside that set is replaced
//! by the rules' own and counted as an override. No policy can fly the
//! drone below its reserve, past dawn or in a storm. This module never
//! does I/O.

pub mod mlp;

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

impl FlightStatus {
    /// Every status, in a fixed order (a learner's one-hot encoding).
    pub const ALL: [FlightStatus; 8] = [
        FlightStatus::Docked,
        FlightStatus::TakingOff,
        FlightStatus::Patrolling,
        FlightStatus::Deterring,
        FlightStatus::Returning,
        FlightStatus::Landing,
        FlightStatus::Autopilot,
        FlightStatus::Away,
    ];

    /// This status's place in [`FlightStatus::ALL`].
    pub fn index(self) -> usize {
        FlightStatus::ALL
            .iter()
            .position(|s| *s == self)
            .unwrap_or(0)
    }
}

/// Where in the mission a policy is asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// On the pad, free to take off: take off (`Continue`) or `Wait`.
    TakeOff,
    /// At a tour waypoint: fly on (`Continue`) or go home.
    Waypoint,
    /// A confirmed deer is on offer: `Deter` it, ignore it (`Continue`) or
    /// go home.
    Deer,
}

/// The state vector a policy sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The decision asked for.
    pub decision: Decision,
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
    /// Energy left beyond what the way home and the reserve need, kJ
    /// (for a deer: after flying to it and back).
    pub energy_margin_kj: f64,
    /// Index of the next tour waypoint.
    pub waypoint_index: usize,
    /// Waypoints in the tour.
    pub waypoints_total: usize,
    /// How far through the night's patrol window: 0 at dusk, 1 at dawn.
    pub night_fraction: f64,
    /// Deer confirmed in this flight so far.
    pub deer_this_flight: u32,
    /// The actions the safety rules allow now; any other is overridden.
    pub allowed: Actions,
}

/// What a policy may choose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Go on with the tour (on the pad: take off).
    Continue,
    /// Deter the track on offer.
    Deter,
    /// Go home now.
    ReturnToDock,
    /// Stay on the pad for now (`MissionConfig::policy_wait_s`).
    Wait,
}

impl Action {
    /// Every action, in the order of a learner's discrete action space.
    pub const ALL: [Action; 4] = [
        Action::Continue,
        Action::Deter,
        Action::ReturnToDock,
        Action::Wait,
    ];

    /// This action's place in [`Action::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The action at `i` in [`Action::ALL`].
    pub fn from_index(i: usize) -> Option<Action> {
        Action::ALL.get(i).copied()
    }
}

/// A set of actions (the ones the safety rules allow).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Actions(u8);

impl Actions {
    /// The set of `list`.
    pub fn of(list: &[Action]) -> Actions {
        Actions(list.iter().fold(0, |m, a| m | 1 << a.index()))
    }

    /// Whether `a` is in the set.
    pub fn contains(self, a: Action) -> bool {
        self.0 & (1 << a.index()) != 0
    }

    /// The set as one flag an action, in [`Action::ALL`]'s order.
    pub fn mask(self) -> [bool; 4] {
        Action::ALL.map(|a| self.contains(a))
    }
}

/// A supervisor policy.
pub trait Policy {
    /// The action for this observation.
    fn decide(&mut self, obs: &Observation) -> Action;
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn decide(&mut self, obs: &Observation) -> Action {
        (**self).decide(obs)
    }
}

/// The default rules: take off when free to, deter every confirmed deer
/// the rules allow, otherwise fly the tour; home only when the rules say.
#[derive(Debug, Clone, Copy, Default)]
pub struct RulePolicy;

impl Policy for RulePolicy {
    fn decide(&mut self, obs: &Observation) -> Action {
        let ok = |a| obs.allowed.contains(a);
        if obs.track.is_some() && ok(Action::Deter) {
            Action::Deter
        } else if ok(Action::Continue) {
            Action::Continue
        } else {
            Action::ReturnToDock
        }
    }
}
