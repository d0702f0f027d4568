//! What a mission says of itself: getters for drivers and the station, the
//! policy's counters, and the policy itself (for a trainer to adjust).
//! Nothing here changes the mission's own state.

use super::*;

impl<P: Policy> Mission<P> {
    /// The drone this mission flies.
    pub fn drone(&self) -> usize {
        self.a.drone
    }

    /// The assignment.
    pub fn assignment(&self) -> &Assignment {
        &self.a
    }

    /// The charge manager.
    pub fn charge(&self) -> &ChargeManager {
        &self.charge
    }

    /// The places learned as clutter so far (strikes and all).
    pub fn clutter_map(&self) -> &ClutterMap {
        &self.clutter
    }

    /// Laps completed.
    pub fn laps(&self) -> u64 {
        self.laps
    }

    /// The flight status, as a policy sees it.
    pub fn flight_status(&self) -> FlightStatus {
        match (self.phase, self.activity) {
            (Phase::Docked | Phase::Abandoned, _) => FlightStatus::Docked,
            (Phase::Yielded | Phase::Starting, _) => FlightStatus::Autopilot,
            (Phase::Away, _) => FlightStatus::Away,
            (Phase::TakingOff { .. }, _) => FlightStatus::TakingOff,
            (Phase::Landing { .. }, _) => FlightStatus::Landing,
            (Phase::Airborne, Activity::Patrol) => FlightStatus::Patrolling,
            (Phase::Airborne, Activity::Deter { .. }) => FlightStatus::Deterring,
            (Phase::Airborne, Activity::Return(_)) => FlightStatus::Returning,
        }
    }

    /// Whether the drone gave up docking and waits for an operator.
    pub fn docking_abandoned(&self) -> bool {
        self.phase == Phase::Abandoned
    }

    /// Whether the flight controller put the drone down away from its
    /// pad, where it waits for an operator.
    pub fn landed_away(&self) -> bool {
        self.phase == Phase::Away
    }

    /// The mission as a ground station shows it.
    pub fn view(&self) -> MissionView {
        let (returning, deterring) = match self.activity {
            Activity::Return(r) => (Some(r), None),
            Activity::Deter { track, .. } => (None, Some(track)),
            Activity::Patrol => (None, None),
        };
        MissionView {
            drone: self.a.drone,
            status: self.flight_status(),
            returning,
            deterring,
            position_m: self.last_position.map(|p| [p.x, p.y]),
            target_m: self.target.map(|p| [p.x, p.y]),
            station_m: [self.a.station_m.x, self.a.station_m.y],
            soc: self.charge.soc(),
            charger: self.charge.charger(),
            laps: self.laps,
            next_waypoint: self.next_wp,
            paused: self.paused,
            stopped: self.operator_stop,
            link_up: self.link_up,
            gps_ok: self.gps_bad_since.is_none(),
            detector_ok: !self.detector_fault,
            tracks: self
                .tracker
                .tracks()
                .iter()
                .map(|t| TrackView {
                    id: t.id,
                    position_m: [t.position_m.x, t.position_m.y],
                    confidence: t.confidence(),
                    confirmed: t.confirmed,
                })
                .collect(),
        }
    }

    /// The policy, to change it between decisions.
    pub fn policy_mut(&mut self) -> &mut P {
        &mut self.policy
    }

    /// Decisions asked of the policy so far, and how many of its choices
    /// the safety rules overrode.
    pub fn policy_counts(&self) -> (u64, u64) {
        (self.policy_asked, self.shield_overrides)
    }
}
