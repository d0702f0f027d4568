//! Record and replay of a mission: every call a driver makes into the
//! core (an input or a timeout, with its time) and everything the core
//! gives out (commands and events), and a replay that feeds the recorded
//! calls to a fresh mission and checks that it gives out the same.
//!
//! The core is pure, so the same calls give the same outputs: a replay
//! that differs means a different build of the core decided differently
//! (or the record was changed), and [`replay`] names the first output that
//! differs and the call after which it came. Recording is off unless a
//! driver asks for it ([`super::Mission::record`]); it never changes what
//! the mission does.

use super::io::{Command, Event, Input};
use super::{Assignment, Mission, MissionConfig};
use crate::farm::Farm;
use crate::time::Timestamp;
use serde::{Deserialize, Serialize};

/// One call into the mission, with its time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "call", rename_all = "snake_case")]
pub enum Call {
    /// `Mission::handle_input`.
    Input {
        /// When.
        t_us: i64,
        /// What.
        input: Input,
    },
    /// `Mission::handle_timeout`.
    Timeout {
        /// When.
        t_us: i64,
    },
}

impl Call {
    /// When it was made.
    pub fn time(&self) -> Timestamp {
        match self {
            Call::Input { t_us, .. } | Call::Timeout { t_us } => Timestamp(*t_us),
        }
    }
}

/// One thing recorded, in the order it happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "record", rename_all = "snake_case")]
pub enum Record {
    /// A call into the mission.
    Call(Call),
    /// A command it gave out.
    Command(Command),
    /// An event it gave out.
    Event(Event),
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Calls fed to the mission.
    pub calls: usize,
    /// Commands compared (all equal when `divergence` is `None`).
    pub commands: usize,
    /// Events compared.
    pub events: usize,
    /// Outputs the replay gave beyond the last one of their kind in the
    /// record: the driver had not taken them yet when the record ended.
    pub untaken: usize,
    /// The first output that differs, if any.
    pub divergence: Option<Divergence>,
}

/// The first output of a replay that differs from the record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    /// "command" or "event".
    pub kind: &'static str,
    /// Its number among its kind, from 0.
    pub index: usize,
    /// The call after which the replay gave it (or would have), from 0.
    pub after_call: usize,
    /// That call's time.
    pub at: Timestamp,
    /// What the record holds there (JSON), if anything.
    pub recorded: Option<String>,
    /// What the replay gave there (JSON), if anything.
    pub replayed: Option<String>,
}

/// Why a replay could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The recorded set-up does not make a mission.
    #[error("the recorded mission cannot be set up: {0}")]
    Setup(String),
}

fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|e| format!("(not serialisable: {e})"))
}

/// Feeds `records`' calls to a fresh mission of `farm`, `assignment` and
/// `cfg`, and compares what it gives out with `records`' commands and
/// events, in order.
pub fn replay(
    farm: &Farm,
    assignment: Assignment,
    cfg: MissionConfig,
    records: &[Record],
) -> Result<ReplayReport, ReplayError> {
    let mut m =
        Mission::new(farm, assignment, cfg).map_err(|e| ReplayError::Setup(e.to_string()))?;
    let want_cmds: Vec<&Command> = records
        .iter()
        .filter_map(|r| match r {
            Record::Command(c) => Some(c),
            _ => None,
        })
        .collect();
    let want_events: Vec<&Event> = records
        .iter()
        .filter_map(|r| match r {
            Record::Event(e) => Some(e),
            _ => None,
        })
        .collect();
    let (mut cmds, mut events) = (0usize, 0usize);
    let mut calls = 0usize;
    let mut last_at = Timestamp(0);
    let differs = |kind: &'static str,
                   index: usize,
                   after_call: usize,
                   at: Timestamp,
                   recorded: Option<String>,
                   replayed: Option<String>| Divergence {
        kind,
        index,
        after_call,
        at,
        recorded,
        replayed,
    };
    let all_calls: Vec<&Call> = records
        .iter()
        .filter_map(|r| match r {
            Record::Call(c) => Some(c),
            _ => None,
        })
        .collect();
    let mut untaken = 0usize;
    for call in &all_calls {
        last_at = call.time();
        match call {
            Call::Input { t_us, input } => m.handle_input(Timestamp(*t_us), input.clone()),
            Call::Timeout { t_us } => m.handle_timeout(Timestamp(*t_us)),
        }
        while let Some(c) = m.poll_command() {
            if cmds >= want_cmds.len() {
                untaken += 1;
                continue;
            }
            if want_cmds.get(cmds) != Some(&&c) {
                return Ok(ReplayReport {
                    calls: calls + 1,
                    commands: cmds,
                    events,
                    untaken,
                    divergence: Some(differs(
                        "command",
                        cmds,
                        calls,
                        last_at,
                        want_cmds.get(cmds).map(|w| json(*w)),
                        Some(json(&c)),
                    )),
                });
            }
            cmds += 1;
        }
        while let Some(e) = m.poll_event() {
            if events >= want_events.len() {
                untaken += 1;
                continue;
            }
            if want_events.get(events) != Some(&&e) {
                return Ok(ReplayReport {
                    calls: calls + 1,
                    commands: cmds,
                    events,
                    untaken,
                    divergence: Some(differs(
                        "event",
                        events,
                        calls,
                        last_at,
                        want_events.get(events).map(|w| json(*w)),
                        Some(json(&e)),
                    )),
                });
            }
            events += 1;
        }
        calls += 1;
    }
    // Outputs the record holds that the replay never gave.
    let missing = if cmds < want_cmds.len() {
        Some(("command", cmds, json(want_cmds[cmds])))
    } else if events < want_events.len() {
        Some(("event", events, json(want_events[events])))
    } else {
        None
    };
    Ok(ReplayReport {
        calls,
        commands: cmds,
        events,
        untaken,
        divergence: missing.map(|(kind, index, recorded)| {
            differs(
                kind,
                index,
                calls.saturating_sub(1),
                last_at,
                Some(recorded),
                None,
            )
        }),
    })
}
