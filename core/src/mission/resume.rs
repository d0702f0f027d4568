//! The mission's side of the start-up rules (`startup.rs`): in
//! [`Phase::Starting`] it keeps what the vehicle reports, and once it has
//! both the heartbeat's word (armed, mode) and a position after it, it
//! classifies the state, says so ([`Event::Started`]) and carries out the
//! answer: docked as usual, a takeover for the lost companion (the
//! takeover rules then decide), left where it is, or waiting (for PX4 to
//! disarm, or for its offboard-loss failsafe) and finding it again. It
//! never commands the vehicle before PX4 has let go.

use super::startup::{self, Found, Report, StartAnswer};
use super::*;

/// What the start-up rules have heard, and what they last said.
#[derive(Debug, Clone, Default)]
pub(super) struct Start {
    /// The flight controller's latest word (from its heartbeat).
    status: Option<AutopilotStatus>,
    /// The latest telemetry heard after that word.
    telemetry: Option<Telemetry>,
    /// The last answer said, so a wait is said once.
    said: Option<StartAnswer>,
    /// Found on its pad: the dock is asked to charge once it says the
    /// contacts are good.
    charge_on_contacts: bool,
}

impl<P: Policy> Mission<P> {
    /// Keeps the flight controller's word while starting.
    pub(super) fn start_heard_autopilot(&mut self, s: &AutopilotStatus) {
        self.start.status = Some(s.clone());
    }

    /// Keeps a position while starting (only once the heartbeat's word is
    /// in: before it, "disarmed" is only the adapter's default).
    pub(super) fn start_heard_telemetry(&mut self, t: &Telemetry) {
        if self.start.status.is_some() {
            self.start.telemetry = Some(*t);
        }
    }

    /// A restart finds the pack as the last night left it: once the dock
    /// says the contacts are good, it is asked to charge (a full pack's
    /// charge completes at once), or a low pack would never fly.
    pub(super) fn start_on_dock(&mut self, now: Timestamp, d: &DockStatus) {
        if self.phase == Phase::Docked
            && self.start.charge_on_contacts
            && self.charge.contacts_good(d)
        {
            self.start.charge_on_contacts = false;
            if !self.charging_requested {
                self.start_charge(now);
            }
        }
    }

    /// Classifies and answers once the vehicle has said enough.
    pub(super) fn try_start(&mut self, now: Timestamp) {
        if self.phase != Phase::Starting || !self.link_up {
            return;
        }
        let (Some(s), Some(t)) = (self.start.status.clone(), self.start.telemetry) else {
            return;
        };
        let report = Report {
            position_m: t.position_m,
            armed: s.armed,
            landed: t.landed,
            mode: s.mode,
        };
        let found = startup::classify(&report, self.a.station_m, self.cfg.takeover.pad_radius_m);
        let answer = startup::answer(found);
        if self.start.said != Some(answer) {
            self.start.said = Some(answer);
            self.events.push_back(Event::Started {
                found,
                answer,
                detail: format!("{} ({})", startup::describe(found), s.detail),
            });
        }
        let p = DVec2::new(t.position_m[0], t.position_m[1]);
        match answer {
            StartAnswer::Dock => {
                self.phase = Phase::Docked;
                self.start.charge_on_contacts = true;
            }
            StartAnswer::AwaitDisarm | StartAnswer::AwaitFailsafe => {}
            StartAnswer::Takeover { cause } => {
                // It holds (or flies PX4's way) from where it is: the way
                // home starts there.
                self.at = p;
                self.take_over(now, &s, Some(cause));
            }
            StartAnswer::StayAway => {
                let Found::Away { distance_m } = found else {
                    return;
                };
                self.phase = Phase::Away;
                self.commands.push_back(Command::Detector { on: false });
                self.events.push_back(Event::LandedAway {
                    position_m: [p.x, p.y],
                    distance_m,
                });
            }
        }
    }
}
