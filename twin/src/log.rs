//! The run's event log: one JSON object a line, in time order, hashed with
//! SHA-256 as it is written, so two runs can be compared by one hash.

use guard_core::mission::Event;
use guard_core::time::Timestamp;
use serde::Serialize;
use sha2::{Digest, Sha256};

/// Something the world did (the mission's events are logged as they are).
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "world", rename_all = "snake_case")]
pub enum WorldEvent {
    /// A night's patrol window.
    Night {
        /// Date of the evening.
        date: String,
        /// Sunset, seconds since the epoch.
        dusk_s: i64,
        /// Sunrise.
        dawn_s: i64,
    },
    /// A herd entered the field.
    DeerEntered {
        /// Herd.
        herd: usize,
        /// Deer in it.
        size: u32,
        /// Where, local metres.
        at_m: [f64; 2],
    },
    /// A herd ran from the drone.
    DeerFled {
        /// Herd.
        herd: usize,
        /// Seconds since it entered.
        after_s: f64,
    },
    /// A herd left the field.
    DeerLeft {
        /// Herd.
        herd: usize,
    },
    /// A fault was injected.
    FaultInjected {
        /// What.
        kind: String,
        /// Drone.
        drone: usize,
    },
    /// A fault ended.
    FaultEnded {
        /// What.
        kind: String,
        /// Drone.
        drone: usize,
    },
    /// The flight controller acted on its own (its failsafe).
    Autopilot {
        /// What it did.
        action: String,
        /// The PX4 parameter that chose it.
        parameter: String,
    },
    /// A drone the flight controller put down in the field, or that landed
    /// beside its dock, was carried back to its pad.
    CarriedBack {},
    /// A precision landing gave up every attempt and landed on the safe
    /// spot beside the dock.
    LandingDiverted {
        /// Attempts flown.
        attempts: u32,
        /// Where it touched down, metres east and north of the station.
        at_m: [f64; 2],
    },
    /// A safety rule was broken.
    Violation {
        /// Which.
        kind: String,
        /// Drone.
        drone: usize,
        /// Details.
        detail: String,
    },
}

#[derive(Serialize)]
struct Line<'a, E: Serialize> {
    t_us: i64,
    drone: usize,
    #[serde(flatten)]
    what: &'a E,
}

/// The log.
pub struct EventLog {
    hash: Sha256,
    lines: u64,
    keep: Option<Vec<u8>>,
}

impl EventLog {
    /// A log; `keep` keeps the text (for `events.jsonl`).
    pub fn new(keep: bool) -> EventLog {
        EventLog {
            hash: Sha256::new(),
            lines: 0,
            keep: keep.then(Vec::new),
        }
    }

    fn write<E: Serialize>(&mut self, t: Timestamp, drone: usize, what: &E) {
        let line = Line {
            t_us: t.0,
            drone,
            what,
        };
        // Serialising these plain enums cannot fail; an empty object if it did.
        let mut s = serde_json::to_string(&line).unwrap_or_else(|_| "{}".into());
        s.push('\n');
        self.hash.update(s.as_bytes());
        self.lines += 1;
        if let Some(k) = &mut self.keep {
            k.extend_from_slice(s.as_bytes());
        }
    }

    /// Log a mission event of drone `drone` (from 1).
    pub fn mission(&mut self, t: Timestamp, drone: usize, e: &Event) {
        self.write(t, drone, e);
    }

    /// Log a world event (`drone` 0 when it is nobody's).
    pub fn world(&mut self, t: Timestamp, drone: usize, e: &WorldEvent) {
        self.write(t, drone, e);
    }

    /// The kept text written since the last call (a driver that streams
    /// the log to a file as it goes, so a kill loses nothing).
    pub fn take_kept(&mut self) -> Vec<u8> {
        self.keep.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Lines so far.
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// The hash (hex) and the text if kept.
    pub fn finish(self) -> (String, Option<Vec<u8>>) {
        let digest = self.hash.finalize();
        let hex = digest.iter().map(|b| format!("{b:02x}")).collect();
        (hex, self.keep)
    }
}
