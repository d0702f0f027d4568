//! PX4's events (libevents, MAVLink `EVENT`), decoded far enough to name
//! why PX4 took the vehicle. Sans-IO: a message in, words and a cause out.
//!
//! PX4 announces most of its failsafes as events rather than STATUSTEXT:
//! `commander_failsafe_enter` carries the action and the cause as enum
//! arguments, and a failsafe with a generic cause (a geofence breach, a
//! lost position) comes with the health and arming report that says what
//! failed. An event's id is PX4's component (1, the autopilot) in the top
//! byte and the low 24 bits of the FNV-1a hash of its name, as
//! `px4_platform_common/events.h` computes it, so the ids below are
//! computed from the names and need no metadata file at run time. Only the
//! events that name a takeover's cause are known here; the rest are
//! ignored.
//!
//! This module never guesses: an event it does not know gives nothing.

use guard_core::mission::TakeoverCause;
use mavlink::dialects::common::EVENT_DATA;

/// PX4's id of the event `name` (`events::ID` in PX4).
pub const fn event_id(name: &str) -> u32 {
    let b = name.as_bytes();
    let mut h: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < b.len() {
        h ^= b[i] as u32;
        h = h.wrapping_mul(0x0100_0193);
        i += 1;
    }
    (h & 0x00ff_ffff) | (1 << 24)
}

/// How much an event says about a takeover's cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Weight {
    /// A STATUSTEXT's words.
    Text,
    /// A failed health or arming check reported around the failsafe.
    Check,
    /// The failsafe itself named its cause (or the pilot's override).
    Failsafe,
}

/// A decoded event.
#[derive(Debug, Clone, PartialEq)]
pub struct Px4Event {
    /// PX4's words, with the arguments filled in.
    pub text: String,
    /// The takeover cause it names, if any.
    pub cause: Option<TakeoverCause>,
    /// How much that says.
    pub weight: Weight,
}

#[derive(Clone, Copy)]
enum Kind {
    /// `commander_failsafe_enter*`: the action's byte and the cause's, if
    /// the event has one (after the 4-byte mode, and a 2-byte delay).
    Failsafe {
        action_at: usize,
        cause_at: Option<usize>,
        delay_at: Option<usize>,
    },
    /// A fixed text naming a cause.
    Named(TakeoverCause, Weight),
}

struct Known {
    id: u32,
    text: &'static str,
    kind: Kind,
}

const fn known(name: &str, text: &'static str, kind: Kind) -> Known {
    Known {
        id: event_id(name),
        text,
        kind,
    }
}

use TakeoverCause as C;

const fn failsafe(action_at: usize, delay_at: Option<usize>, cause_at: Option<usize>) -> Kind {
    Kind::Failsafe {
        action_at,
        cause_at,
        delay_at,
    }
}

const fn check(c: TakeoverCause) -> Kind {
    Kind::Named(c, Weight::Check)
}

/// The events that name a cause, with PX4's messages
/// (`build/*/events/all_events.json` of a PX4 build).
const KNOWN: &[Known] = &[
    known("commander_failsafe_enter", "", failsafe(4, None, Some(5))),
    known(
        "commander_failsafe_enter_hold",
        "",
        failsafe(4, Some(5), Some(7)),
    ),
    known(
        "commander_failsafe_enter_generic",
        "",
        failsafe(4, None, None),
    ),
    known(
        "commander_failsafe_enter_generic_hold",
        "",
        failsafe(4, Some(5), None),
    ),
    known(
        "commander_failsafe_enter_autopilot_disengaged",
        "",
        failsafe(4, None, None),
    ),
    known(
        "commander_failsafe_enter_low_bat",
        "Low battery level, return advised",
        Kind::Named(C::LowBattery, Weight::Failsafe),
    ),
    known(
        "commander_failsafe_enter_crit_bat_warn",
        "Critical battery level, land now",
        Kind::Named(C::LowBattery, Weight::Failsafe),
    ),
    known(
        "commander_failsafe_enter_crit_low_bat_warn",
        "Emergency battery level, land immediately",
        Kind::Named(C::LowBattery, Weight::Failsafe),
    ),
    known(
        "commander_failsafe_enter_low_flight_time_warn",
        "Low remaining flight time, return advised",
        Kind::Named(C::LowBattery, Weight::Failsafe),
    ),
    known(
        "commander_rc_override",
        "Pilot took over using sticks",
        Kind::Named(C::Pilot, Weight::Failsafe),
    ),
    known(
        "failsafe_rc_override",
        "Pilot took over using sticks",
        Kind::Named(C::Pilot, Weight::Failsafe),
    ),
    known(
        "check_gf_violation_custom_gf",
        "Geofence violation: approaching or outside geofence",
        check(C::Geofence),
    ),
    known(
        "check_gf_violation_max_hor_dist",
        "Geofence violation: exceeding maximum distance to Home",
        check(C::Geofence),
    ),
    known(
        "check_gf_violation_max_alt",
        "Geofence violation: exceeding maximum altitude above Home",
        check(C::Geofence),
    ),
    known("check_battery_low", "Low battery", check(C::LowBattery)),
    known(
        "check_battery_critical",
        "Critical battery",
        check(C::LowBattery),
    ),
    known(
        "check_battery_emergency",
        "Emergency battery level",
        check(C::LowBattery),
    ),
    known(
        "check_modes_global_pos",
        "Navigation error: No valid global position estimate",
        check(C::PositionLoss),
    ),
    known(
        "check_modes_local_pos",
        "Navigation error: No valid position estimate",
        check(C::PositionLoss),
    ),
    known(
        "check_system_no_global_pos",
        "Global position estimate required",
        check(C::PositionLoss),
    ),
    known(
        "check_estimator_gps_not_fusing",
        "Estimator not using GPS",
        check(C::PositionLoss),
    ),
];

/// PX4's `failsafe_action_t`, as its ground stations word it.
fn action_name(a: u8) -> &'static str {
    match a {
        0 => "none",
        1 => "warning",
        2 => "Position mode",
        3 => "Altitude mode",
        4 => "Stabilized mode",
        5 => "Hold",
        6 => "RTL",
        7 => "Land",
        8 => "Descend",
        9 => "disarm",
        10 => "terminate",
        _ => "an unknown action",
    }
}

/// PX4's `failsafe_cause_t`: its words and the takeover cause.
fn cause_of(c: u8) -> (&'static str, Option<TakeoverCause>) {
    match c {
        1 => ("Manual control loss", None),
        2 => ("GCS connection loss", Some(C::LinkLoss)),
        3 => ("Low battery level", Some(C::LowBattery)),
        4 => ("Critical battery level", Some(C::LowBattery)),
        5 => ("Emergency battery level", Some(C::LowBattery)),
        6 => ("Remaining flight time low", Some(C::LowBattery)),
        _ => ("Failsafe activated", None),
    }
}

/// The event's words and cause, if it is one that names a cause.
pub fn decode(e: &EVENT_DATA) -> Option<Px4Event> {
    let k = KNOWN.iter().find(|k| k.id == e.id)?;
    let args = &e.arguments;
    Some(match k.kind {
        Kind::Named(cause, weight) => Px4Event {
            text: k.text.to_string(),
            cause: Some(cause),
            weight,
        },
        Kind::Failsafe {
            action_at,
            cause_at,
            delay_at,
        } => {
            let action = action_name(args[action_at]);
            let (what, cause) =
                cause_at.map_or(("Failsafe activated", None), |i| cause_of(args[i]));
            let mut text = format!("{what}: switching to {action}");
            if let Some(i) = delay_at {
                let s = u16::from_le_bytes([args[i], args[i + 1]]);
                text.push_str(&format!(" in {s} seconds"));
            }
            Px4Event {
                text,
                cause,
                weight: Weight::Failsafe,
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(name: &str, args: &[u8]) -> EVENT_DATA {
        let mut e = EVENT_DATA {
            id: event_id(name),
            ..EVENT_DATA::default()
        };
        e.arguments[..args.len()].copy_from_slice(args);
        e
    }

    #[test]
    fn ids_match_px4s_metadata() {
        // From a PX4 build's all_events.json (component 1, "px4"): the
        // 24-bit sub-ids of these events.
        for (name, sub) in [
            ("commander_failsafe_enter", 9_751_178),
            ("commander_failsafe_enter_hold", 13_704_694),
            ("commander_rc_override", 1_746_622),
            ("check_gf_violation_max_hor_dist", 4_065_583),
            ("check_modes_global_pos", 10_011_251),
            ("check_battery_low", 5_049_764),
        ] {
            assert_eq!(event_id(name), (1 << 24) | sub, "{name}");
        }
    }

    #[test]
    fn failsafes_name_their_action_and_cause() {
        // mode (u32), action RTL (6), cause low battery (3)
        let e = decode(&ev("commander_failsafe_enter", &[0, 0, 4, 3, 6, 3])).expect("known");
        assert_eq!(e.text, "Low battery level: switching to RTL");
        assert_eq!(e.cause, Some(TakeoverCause::LowBattery));
        assert_eq!(e.weight, Weight::Failsafe);
        // ... with a delay: Hold for 5 s, then Land (7), GCS link lost (2)
        let e = decode(&ev(
            "commander_failsafe_enter_hold",
            &[0, 0, 4, 3, 7, 5, 0, 2],
        ))
        .expect("known");
        assert_eq!(
            e.text,
            "GCS connection loss: switching to Land in 5 seconds"
        );
        assert_eq!(e.cause, Some(TakeoverCause::LinkLoss));
        // A generic failsafe names no cause: the health report does.
        let e = decode(&ev("commander_failsafe_enter_generic", &[0, 0, 4, 3, 5])).expect("known");
        assert_eq!(e.text, "Failsafe activated: switching to Hold");
        assert_eq!(e.cause, None);
        let e = decode(&ev("check_gf_violation_max_hor_dist", &[1, 0, 0, 0, 7])).expect("known");
        assert_eq!(e.cause, Some(TakeoverCause::Geofence));
        assert_eq!(e.weight, Weight::Check);
        assert!(e.text.starts_with("Geofence violation"));
    }

    #[test]
    fn unknown_events_say_nothing() {
        assert_eq!(decode(&ev("commander_arming_check_summary", &[])), None);
        let e = EVENT_DATA {
            id: 0xdead_beef,
            ..EVENT_DATA::default()
        };
        assert_eq!(decode(&e), None);
    }
}
