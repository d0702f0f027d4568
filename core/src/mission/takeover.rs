//! The failsafe policy: what GUARD does when the flight controller takes
//! the vehicle on its own (its failsafe lands it or flies it home, a
//! pilot takes the sticks, an operator changes its mode from a ground
//! station). Pure rules over what the flight controller said and what the
//! mission knows; the mission carries them out.
//!
//! The rules (docs/flying.md has them with PX4's parameters):
//! * Never fight the autopilot. On a takeover GUARD stops streaming
//!   setpoints (`Command::Release`), drops the command under way, switches
//!   the deterrent off, raises an alert and records what the autopilot did.
//! * The pilot and the ground station always win: after their mode change
//!   GUARD sends nothing more in that flight, and it does not take off
//!   again until an operator resumes it.
//! * A landing or a return that the autopilot flies by itself is left to
//!   finish. A drone it lands on the pad docks as usual; one it lands in
//!   the field stays there, disarmed, until an operator brings it back.
//! * Only a takeover for a lost companion link, with the autopilot merely
//!   holding, may be undone: once the link has been back for a while, with
//!   a good position and charge (PX4's failsafe flag stays up until
//!   setpoints flow again, so it is not asked to clear), GUARD takes
//!   control back once in that flight (`Command::Engage`) and flies home.
//! * When the autopilot holds for any other cause (a geofence, a refused
//!   mode switch, a failsafe it does not name) and keeps holding, GUARD
//!   asks it once to fly home by itself (`Command::ReturnHome`). A vehicle
//!   that refused GUARD's control, or whose fence GUARD's plan crossed, is
//!   not flown again until an operator resumes it.
//!
//! This module never sends anything; it only classifies and answers.

use super::io::{AutopilotMode, AutopilotStatus, TakeoverAnswer, TakeoverCause};
use serde::{Deserialize, Serialize};

/// The policy's knobs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TakeoverRules {
    /// Take control back after a link-loss takeover only once the link has
    /// been back this long, seconds.
    pub reengage_after_s: f64,
    /// Ask for the autopilot's own return after it has held this long on
    /// its own, seconds.
    pub ask_return_after_s: f64,
    /// Re-engagements allowed in one flight (0 forbids them).
    pub max_reengagements: u32,
    /// A failsafe this soon after a link loss is taken as the link's,
    /// seconds.
    pub link_recent_s: f64,
    /// ... this soon after a GPS fault as the position's, seconds.
    pub gps_recent_s: f64,
    /// ... and at or below this state of charge as the battery's (PX4's
    /// `BAT_LOW_THR`).
    pub low_battery_soc: f64,
    /// A drone the autopilot puts down within this of the pad's centre is
    /// on the pad, metres.
    pub pad_radius_m: f64,
}

impl Default for TakeoverRules {
    fn default() -> Self {
        TakeoverRules {
            reengage_after_s: 5.0,
            ask_return_after_s: 30.0,
            max_reengagements: 1,
            link_recent_s: 120.0,
            gps_recent_s: 60.0,
            low_battery_soc: 0.15,
            pad_radius_m: 2.0,
        }
    }
}

/// What the mission knows that helps to name a cause the autopilot did not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Context {
    /// The companion link is down, or came back within `link_recent_s`.
    pub link_recent: bool,
    /// GPS is degraded, or was within `gps_recent_s`.
    pub gps_recent: bool,
    /// The pack's state of charge.
    pub soc: f64,
}

/// The cause of a takeover: what the autopilot named, else what the
/// mission saw coming, else who changes modes without a failsafe.
pub fn cause(s: &AutopilotStatus, ctx: &Context, rules: &TakeoverRules) -> TakeoverCause {
    if let Some(c) = s.cause {
        return c;
    }
    if ctx.link_recent {
        // While the link was down the failsafe's heartbeats did not reach
        // GUARD: the flag may already be clear when they do.
        return TakeoverCause::LinkLoss;
    }
    if s.failsafe {
        if ctx.gps_recent {
            TakeoverCause::PositionLoss
        } else if ctx.soc <= rules.low_battery_soc {
            TakeoverCause::LowBattery
        } else {
            TakeoverCause::Failsafe
        }
    } else if s.mode == AutopilotMode::Manual {
        TakeoverCause::Pilot
    } else {
        TakeoverCause::Operator
    }
}

/// Whether GUARD stays on the ground after a takeover for `cause` until an
/// operator resumes it: someone took the vehicle on purpose, it will not
/// let GUARD fly it, or its fence and GUARD's plan disagree.
pub fn stops_flying(cause: TakeoverCause) -> bool {
    matches!(
        cause,
        TakeoverCause::Pilot
            | TakeoverCause::Operator
            | TakeoverCause::Refused
            | TakeoverCause::Geofence
    )
}

/// GUARD's answer to a takeover for `cause` into `mode`. `may_reengage`
/// is false once the flight's re-engagements are spent.
pub fn answer(cause: TakeoverCause, mode: AutopilotMode, may_reengage: bool) -> TakeoverAnswer {
    use AutopilotMode as M;
    use TakeoverCause as C;
    match (cause, mode) {
        (C::Pilot | C::Operator, _) => TakeoverAnswer::Yield,
        (_, M::Land | M::Return | M::Manual) => TakeoverAnswer::Yield,
        (C::LinkLoss, M::Hold) if may_reengage => TakeoverAnswer::ReengageOnce,
        (_, M::Hold) => TakeoverAnswer::AskReturn,
        _ => TakeoverAnswer::Yield,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(mode: AutopilotMode, failsafe: bool) -> AutopilotStatus {
        AutopilotStatus {
            mode,
            failsafe,
            armed: true,
            cause: None,
            detail: String::new(),
        }
    }

    const QUIET: Context = Context {
        link_recent: false,
        gps_recent: false,
        soc: 0.8,
    };

    #[test]
    fn causes_come_from_the_autopilot_then_the_mission_then_who_changes_modes() {
        let r = TakeoverRules::default();
        let mut s = st(AutopilotMode::Hold, true);
        s.cause = Some(TakeoverCause::Geofence);
        assert_eq!(cause(&s, &QUIET, &r), TakeoverCause::Geofence);
        let link = Context {
            link_recent: true,
            ..QUIET
        };
        assert_eq!(
            cause(&st(AutopilotMode::Hold, false), &link, &r),
            TakeoverCause::LinkLoss
        );
        let gps = Context {
            gps_recent: true,
            ..QUIET
        };
        assert_eq!(
            cause(&st(AutopilotMode::Land, true), &gps, &r),
            TakeoverCause::PositionLoss
        );
        let low = Context { soc: 0.1, ..QUIET };
        assert_eq!(
            cause(&st(AutopilotMode::Return, true), &low, &r),
            TakeoverCause::LowBattery
        );
        assert_eq!(
            cause(&st(AutopilotMode::Land, true), &QUIET, &r),
            TakeoverCause::Failsafe
        );
        // A position-loss failsafe may pass through a stick mode: still PX4's.
        assert_eq!(
            cause(&st(AutopilotMode::Manual, true), &gps, &r),
            TakeoverCause::PositionLoss
        );
        assert_eq!(
            cause(&st(AutopilotMode::Manual, false), &QUIET, &r),
            TakeoverCause::Pilot
        );
        assert_eq!(
            cause(&st(AutopilotMode::Hold, false), &QUIET, &r),
            TakeoverCause::Operator
        );
    }

    #[test]
    fn only_a_link_loss_hold_is_undone_and_the_pilot_always_wins() {
        use AutopilotMode as M;
        use TakeoverCause as C;
        for mode in [M::Hold, M::Land, M::Return, M::Manual, M::Mission, M::Other] {
            assert_eq!(answer(C::Pilot, mode, true), TakeoverAnswer::Yield);
            assert_eq!(answer(C::Operator, mode, true), TakeoverAnswer::Yield);
        }
        for c in [
            C::PositionLoss,
            C::LowBattery,
            C::Geofence,
            C::LinkLoss,
            C::Refused,
            C::Failsafe,
        ] {
            assert_eq!(answer(c, M::Land, true), TakeoverAnswer::Yield);
            assert_eq!(answer(c, M::Return, true), TakeoverAnswer::Yield);
            let hold = answer(c, M::Hold, true);
            if c == C::LinkLoss {
                assert_eq!(hold, TakeoverAnswer::ReengageOnce);
            } else {
                assert_eq!(hold, TakeoverAnswer::AskReturn);
            }
            assert_ne!(answer(c, M::Hold, false), TakeoverAnswer::ReengageOnce);
        }
    }
}
