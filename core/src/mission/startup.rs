//! The start-up rules: what GUARD does with the vehicle as it finds it
//! when it starts (a reboot of the drone's computer, a crash of GUARD, a
//! restart by its service), before it may fly. Pure rules over what the
//! flight controller reports; the mission carries them out (`resume.rs`),
//! as it carries out the takeover rules (`takeover.rs`).
//!
//! The rules (docs/unattended.md has them with PX4's parameters):
//! * Disarmed on its pad: the usual start. It docks and flies in the
//!   night's window, once the pack allows.
//! * Armed on the ground: GUARD never arms, takes off or disarms from
//!   there. PX4 disarms a vehicle armed on the ground that does not take
//!   off (`COM_DISARM_PRFLT`); GUARD waits for that, then finds it again.
//! * In the air under OFFBOARD: GUARD's own flight, whose setpoints
//!   stopped with the old process. PX4's offboard-loss failsafe
//!   (`COM_OF_LOSS_T`, then `COM_OBL_RC_ACT`) acts first: GUARD streams
//!   nothing until PX4 has left OFFBOARD on its own.
//! * In the air in any of PX4's own modes: a takeover for the lost
//!   companion link, answered by the takeover rules. Holding, it is taken
//!   back once and flown home; a return or a landing PX4 flies is left to
//!   finish (on the pad it docks, elsewhere it stays). Under a pilot's
//!   sticks the pilot keeps it.
//! * Disarmed away from its pad: it stays there until a person brings it
//!   back.
//! * No link: nothing is decided until PX4 is heard.
//!
//! This module never sends anything; it only classifies and answers.

use super::io::{AutopilotMode, LandedState, TakeoverCause};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A vehicle higher than this above the pad is in the air whatever its
/// landed flag says (the flag may not have been reported yet), metres.
pub const IN_AIR_ABOVE_M: f64 = 1.0;

/// The state the vehicle is found in at start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum Found {
    /// Disarmed on the ground within the pad's radius.
    OnPad,
    /// Armed on the ground.
    ArmedOnGround {
        /// How far from the pad's centre, metres.
        distance_m: f64,
    },
    /// In the air, in this mode of the flight controller's.
    InAir {
        /// Its mode.
        mode: AutopilotMode,
    },
    /// Disarmed on the ground away from the pad.
    Away {
        /// How far from the pad's centre, metres.
        distance_m: f64,
    },
}

/// What GUARD does about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartAnswer {
    /// Docked as usual: flies in the night's window once the pack allows.
    Dock,
    /// Waits for the flight controller to disarm it, then finds it again.
    AwaitDisarm,
    /// Waits for the flight controller's offboard-loss failsafe to take
    /// it, then finds it again.
    AwaitFailsafe,
    /// A takeover for this cause, answered by the takeover rules.
    Takeover {
        /// The cause.
        cause: TakeoverCause,
    },
    /// Stays where it is until a person brings it to the pad.
    StayAway,
}

/// What the vehicle reports at start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    /// Its position, local metres (z above the pad).
    pub position_m: [f64; 3],
    /// Motors armed (from its heartbeat).
    pub armed: bool,
    /// Its landed flag.
    pub landed: LandedState,
    /// Its mode (from its heartbeat).
    pub mode: AutopilotMode,
}

/// The state the report shows, for a pad at `station_m` of radius
/// `pad_radius_m`.
pub fn classify(r: &Report, station_m: DVec2, pad_radius_m: f64) -> Found {
    let distance_m = DVec2::new(r.position_m[0], r.position_m[1]).distance(station_m);
    let high = r.position_m[2] > IN_AIR_ABOVE_M;
    if r.armed && (high || r.landed == LandedState::InAir) {
        Found::InAir { mode: r.mode }
    } else if r.armed {
        Found::ArmedOnGround { distance_m }
    } else if distance_m < pad_radius_m && !high {
        Found::OnPad
    } else {
        // Disarmed and away (or, impossibly, disarmed up high: never
        // flown from there).
        Found::Away { distance_m }
    }
}

/// GUARD's answer to what it found.
pub fn answer(found: Found) -> StartAnswer {
    use AutopilotMode as M;
    match found {
        Found::OnPad => StartAnswer::Dock,
        Found::ArmedOnGround { .. } => StartAnswer::AwaitDisarm,
        Found::InAir { mode: M::Guided } => StartAnswer::AwaitFailsafe,
        Found::InAir { mode: M::Manual } => StartAnswer::Takeover {
            cause: TakeoverCause::Pilot,
        },
        Found::InAir { .. } => StartAnswer::Takeover {
            cause: TakeoverCause::LinkLoss,
        },
        Found::Away { .. } => StartAnswer::StayAway,
    }
}

/// The state in words, for an operator.
pub fn describe(found: Found) -> String {
    match found {
        Found::OnPad => "disarmed on its pad".into(),
        Found::ArmedOnGround { distance_m } => {
            format!("armed on the ground, {distance_m:.1} m from its pad")
        }
        Found::InAir { mode } => format!("in the air, the flight controller in {mode:?}"),
        Found::Away { distance_m } => format!("on the ground, {distance_m:.1} m from its pad"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(z: f64, x: f64, armed: bool, landed: LandedState, mode: AutopilotMode) -> Report {
        Report {
            position_m: [x, 0.0, z],
            armed,
            landed,
            mode,
        }
    }

    #[test]
    fn each_state_is_told_apart_by_what_the_vehicle_reports() {
        use AutopilotMode as M;
        use LandedState::{InAir, OnGround};
        let pad = DVec2::ZERO;
        let c = |r: Report| classify(&r, pad, 2.0);
        assert_eq!(c(report(0.0, 0.3, false, OnGround, M::Hold)), Found::OnPad);
        assert_eq!(
            c(report(0.0, 0.3, true, OnGround, M::Hold)),
            Found::ArmedOnGround { distance_m: 0.3 }
        );
        // High up with the landed flag not yet heard: in the air.
        assert_eq!(
            c(report(15.0, 40.0, true, OnGround, M::Guided)),
            Found::InAir { mode: M::Guided }
        );
        assert_eq!(
            c(report(0.4, 40.0, true, InAir, M::Return)),
            Found::InAir { mode: M::Return }
        );
        assert_eq!(
            c(report(0.0, 40.0, false, OnGround, M::Hold)),
            Found::Away { distance_m: 40.0 }
        );
        // Disarmed but reported high above the pad: never taken as docked.
        assert!(matches!(
            c(report(8.0, 0.0, false, InAir, M::Hold)),
            Found::Away { .. }
        ));
    }

    #[test]
    fn guard_flies_only_from_its_pad_and_never_before_px4_has_let_go() {
        use AutopilotMode as M;
        assert_eq!(answer(Found::OnPad), StartAnswer::Dock);
        assert_eq!(
            answer(Found::ArmedOnGround { distance_m: 0.1 }),
            StartAnswer::AwaitDisarm
        );
        assert_eq!(
            answer(Found::InAir { mode: M::Guided }),
            StartAnswer::AwaitFailsafe
        );
        assert_eq!(
            answer(Found::InAir { mode: M::Manual }),
            StartAnswer::Takeover {
                cause: TakeoverCause::Pilot
            }
        );
        for mode in [
            M::Hold,
            M::Return,
            M::Land,
            M::Mission,
            M::TakeOff,
            M::Other,
        ] {
            assert_eq!(
                answer(Found::InAir { mode }),
                StartAnswer::Takeover {
                    cause: TakeoverCause::LinkLoss
                }
            );
        }
        assert_eq!(
            answer(Found::Away { distance_m: 30.0 }),
            StartAnswer::StayAway
        );
    }
}
