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
use super::{Assignment, Mission, MissionConfig, Policy, RulePolicy};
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

/// One kind of output (commands or events) checked against the record's,
/// in order.
struct Expect<'r, T> {
    kind: &'static str,
    want: Vec<&'r T>,
    /// Outputs matched so far.
    seen: usize,
    /// Outputs beyond the record's last one of this kind.
    untaken: usize,
}

impl<'r, T: PartialEq + Serialize> Expect<'r, T> {
    fn new(kind: &'static str, want: Vec<&'r T>) -> Self {
        Expect {
            kind,
            want,
            seen: 0,
            untaken: 0,
        }
    }

    /// Checks one replayed output; the divergence when it differs.
    fn check(&mut self, got: &T, after_call: usize, at: Timestamp) -> Option<Divergence> {
        match self.want.get(self.seen) {
            // The recorder had not taken it yet when the record ended.
            None => {
                self.untaken += 1;
                None
            }
            Some(w) if *w == got => {
                self.seen += 1;
                None
            }
            Some(w) => Some(Divergence {
                kind: self.kind,
                index: self.seen,
                after_call,
                at,
                recorded: Some(json(*w)),
                replayed: Some(json(got)),
            }),
        }
    }

    /// The first recorded output the replay never gave, if any.
    fn missing(&self, after_call: usize, at: Timestamp) -> Option<Divergence> {
        self.want.get(self.seen).map(|w| Divergence {
            kind: self.kind,
            index: self.seen,
            after_call,
            at,
            recorded: Some(json(*w)),
            replayed: None,
        })
    }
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
    replay_with(farm, assignment, cfg, RulePolicy, records)
}

/// [`replay`] with the supervisor policy the record was flown by.
pub fn replay_with<P: Policy>(
    farm: &Farm,
    assignment: Assignment,
    cfg: MissionConfig,
    policy: P,
    records: &[Record],
) -> Result<ReplayReport, ReplayError> {
    let mut m = Mission::with_policy(farm, assignment, cfg, policy)
        .map_err(|e| ReplayError::Setup(e.to_string()))?;
    let mut cmds = Expect::new(
        "command",
        records
            .iter()
            .filter_map(|r| match r {
                Record::Command(c) => Some(c),
                _ => None,
            })
            .collect(),
    );
    let mut events = Expect::new(
        "event",
        records
            .iter()
            .filter_map(|r| match r {
                Record::Event(e) => Some(e),
                _ => None,
            })
            .collect(),
    );
    let report = |calls: usize, cmds: &Expect<Command>, events: &Expect<Event>, d| ReplayReport {
        calls,
        commands: cmds.seen,
        events: events.seen,
        untaken: cmds.untaken + events.untaken,
        divergence: d,
    };
    let calls: Vec<&Call> = records
        .iter()
        .filter_map(|r| match r {
            Record::Call(c) => Some(c),
            _ => None,
        })
        .collect();
    let mut last_at = Timestamp(0);
    for (k, call) in calls.iter().enumerate() {
        last_at = call.time();
        match call {
            Call::Input { t_us, input } => m.handle_input(Timestamp(*t_us), input.clone()),
            Call::Timeout { t_us } => m.handle_timeout(Timestamp(*t_us)),
        }
        while let Some(c) = m.poll_command() {
            if let Some(d) = cmds.check(&c, k, last_at) {
                return Ok(report(k + 1, &cmds, &events, Some(d)));
            }
        }
        while let Some(e) = m.poll_event() {
            if let Some(d) = events.check(&e, k, last_at) {
                return Ok(report(k + 1, &cmds, &events, Some(d)));
            }
        }
    }
    let last = calls.len().saturating_sub(1);
    let missing = cmds
        .missing(last, last_at)
        .or_else(|| events.missing(last, last_at));
    Ok(report(calls.len(), &cmds, &events, missing))
}
