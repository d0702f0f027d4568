//! The mission: the supervisor that patrols, deters, goes home, charges and
//! resumes, as a sans-IO state machine (after `quinn-proto`).
//!
//! Drivers (the twin, the real adapters) push what happened with
//! [`Mission::handle_input`], call [`Mission::handle_timeout`] when
//! [`Mission::poll_timeout`] is due (spurious calls are harmless), and pull
//! [`Command`]s and [`Event`]s. The mission composes the planner's routes
//! and energy model, the vision filter and tracker, the charge manager and a
//! [`Policy`]; it never does I/O, reads a clock or draws random numbers.
//!
//! Safety rules act before the policy (a shield): the drone only leaves a
//! known safe point for the next one when the energy left covers that leg,
//! the safe path home from its end, landing, a contingency hover and the
//! reserve; it goes home for weather, dawn, a silent detector or degraded
//! GPS; it never takes off on a pack that was not charged safely. Every
//! flight starts and ends at a point the mission commanded, so its paths
//! are the planner's checked legs or safe paths between such points.
//!
//! The rooms: this file holds the state, the constructors, the driver's
//! API (`handle_input`, `poll_timeout`, `handle_timeout`, the `poll_*`
//! methods); each concern has an `impl` block of its own beside it:
//! `queries` (getters), `estimates` (energy and time), `shield` (the rules
//! before the policy), `patrol`, `deter` (deterrence), `dock` (take-off,
//! docking, charging), `autopilot` (what the flight controller does on its
//! own), `health` (GPS, the detector), `commands` (to the vehicle, and
//! their results), `timers` (every deadline, one `enum`). Helpers they
//! share are `pub(super)`; fields stay here.
//!
//! Several drones: one mission per drone, each with its station and tour.
//! A herd belongs to the drone whose tour waypoint is nearest to it; a drone
//! answers only herds in its own sub-area and ends a deterrence when the
//! herd crosses into another's, whose drone then confirms and answers it on
//! its own. No messages between drones are needed.

pub mod assignment;
pub mod charge;
pub mod config;
pub mod io;
pub mod policy;
pub mod record;
pub mod startup;
pub mod takeover;
pub mod watch;

mod autopilot;
mod commands;
mod deter;
mod dock;
mod estimates;
mod health;
mod patrol;
mod queries;
mod resume;
mod shield;
mod timers;

pub use assignment::Assignment;
pub use charge::{ChargeConfig, ChargeManager, ChargeNote, PackSpec};
pub use config::{MissionConfig, MissionError};
pub use io::*;
pub use policy::{Action, Actions, Decision, FlightStatus, Observation, Policy, RulePolicy};
pub use takeover::TakeoverRules;
pub use watch::{DroneSnapshot, MissionView, Snapshot, TrackView};

use crate::camera::Camera;
use crate::farm::Farm;
use crate::plan::airspace::Airspace;
use crate::plan::energy::{EnergyModel, path_cost};
use crate::plan::routes::Routes;
use crate::time::{Duration, Timestamp};
use crate::vision::{ClutterMap, GroundFilter, TrackId, Tracker};
use glam::DVec2;
use std::cell::RefCell;
use std::collections::{BTreeMap, VecDeque};
use timers::Timer;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not yet known: the start-up rules wait for the vehicle's report
    /// (see [`startup`]).
    Starting,
    Docked,
    TakingOff {
        retry: bool,
    },
    Airborne,
    Landing {
        touched: bool,
    },
    Abandoned,
    /// In the air, the flight controller's (see [`takeover`]).
    Yielded,
    /// Put down away from the pad by the flight controller.
    Away,
}

/// A takeover under way.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Takeover {
    cause: TakeoverCause,
    answer: TakeoverAnswer,
    mode: AutopilotMode,
    /// When the autopilot entered `mode`.
    mode_since: Timestamp,
    /// The autopilot's failsafe flag, latest.
    failsafe: bool,
    /// `Engage` or `ReturnHome` was sent.
    acted: bool,
    /// The autopilot named the cause (else the mission guessed it).
    named: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Activity {
    Patrol,
    Deter {
        track: TrackId,
        since: Timestamp,
        /// Where the track was confirmed.
        from_m: DVec2,
        last_m: DVec2,
    },
    Return(ReturnReason),
}

#[derive(Debug, Clone)]
struct Pending {
    cmd: Command,
    deadline: Timestamp,
    tries: u32,
    sent: bool,
}

/// One drone's mission.
pub struct Mission<P: Policy = RulePolicy> {
    cfg: MissionConfig,
    policy: P,
    a: Assignment,
    routes: Routes,
    filter: GroundFilter,
    tracker: Tracker,
    /// Places learned as clutter, kept from night to night.
    clutter: ClutterMap,
    charge: ChargeManager,
    /// Safe path from tour point k-1 (the station for k = 0) to tour point
    /// k; entry n is from the last waypoint to the station.
    legs: Vec<Vec<DVec2>>,
    /// Energy home (path, landing) from each tour point.
    home_kj: Vec<f64>,
    phase: Phase,
    /// What the start-up rules have heard and said (in [`Phase::Starting`]).
    start: resume::Start,
    activity: Activity,
    next_wp: usize,
    laps: u64,
    at: DVec2,
    came_from: Option<DVec2>,
    target: Option<DVec2>,
    target_is_goal: bool,
    route: VecDeque<DVec2>,
    replan: bool,
    seq: u32,
    pending: Option<Pending>,
    window: Option<(Timestamp, Timestamp)>,
    weather: Weather,
    gps_bad_since: Option<Timestamp>,
    holding: bool,
    link_up: bool,
    detector_seen: Timestamp,
    detector_fault: bool,
    landing_attempt: u32,
    charge_retry_at: Option<Timestamp>,
    charging_requested: bool,
    /// When the dock was last asked to charge, until it starts.
    charge_asked_at: Option<Timestamp>,
    operator_stop: bool,
    /// The operator paused the patrol: the drone hovers at the end of its
    /// segment, and the safety rules are checked again at `pause_check`.
    paused: bool,
    pause_check: Option<Timestamp>,
    last_nogo: Option<String>,
    deterrent_on: bool,
    takeover: Option<Takeover>,
    /// The autopilot has been in GUARD's mode since the last take-off.
    engaged: bool,
    /// Re-engagements in this flight.
    reengaged: u32,
    link_since: Timestamp,
    last_link_loss: Option<Timestamp>,
    last_gps_bad: Option<Timestamp>,
    last_position: Option<DVec2>,
    /// The autopilot's latest mode.
    autopilot_mode: Option<AutopilotMode>,
    /// The take-off under way is flown under GUARD's control (OFFBOARD
    /// seen since it began): from then on, any other mode is a takeover,
    /// and a vehicle found disarmed on the ground came down on its own.
    takeoff_offboard: bool,
    /// Whether the vehicle's motors were armed by its latest telemetry or
    /// status (a pack reading counts as one under load only then).
    armed: bool,
    /// Take-offs the vehicle refused in a row, and when to try again.
    takeoff_refusals: u32,
    takeoff_retry_at: Option<Timestamp>,
    /// Latest time handed in: timeouts at or before it are done.
    last_now: Timestamp,
    /// Safe paths already found, by their end points' bits.
    paths: RefCell<BTreeMap<[u64; 4], Option<Vec<DVec2>>>>,
    commands: VecDeque<Command>,
    events: VecDeque<Event>,
    /// Every call and output, while a driver records ([`Mission::record`]).
    recording: Option<VecDeque<record::Record>>,
    /// Deer confirmed since the last take-off.
    deer_this_flight: u32,
    /// Decisions asked of the policy, and those the shield overrode.
    policy_asked: u64,
    shield_overrides: u64,
}

impl Mission<RulePolicy> {
    /// A mission with the rule-based policy.
    pub fn new(farm: &Farm, a: Assignment, cfg: MissionConfig) -> Result<Self, MissionError> {
        Mission::with_policy(farm, a, cfg, RulePolicy)
    }
}

impl<P: Policy> Mission<P> {
    /// A mission with a policy of the caller's.
    pub fn with_policy(
        farm: &Farm,
        a: Assignment,
        cfg: MissionConfig,
        policy: P,
    ) -> Result<Self, MissionError> {
        cfg.validate()?;
        if a.tour_m.is_empty() {
            return Err(MissionError::EmptyTour(a.drone));
        }
        let airspace = Airspace::new(farm, a.altitude_m, a.clearance, a.boundary_margin_m);
        let mut nodes = vec![a.station_m];
        nodes.extend(a.tour_m.iter().copied());
        let routes = Routes::new(airspace, nodes);
        let n = a.tour_m.len();
        let mut legs = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let (i, j) = (k, if k == n { 0 } else { k + 1 });
            if !routes.reachable(i, j) {
                return Err(MissionError::Unreachable(k));
            }
            let mut leg = routes.via(i, j);
            leg.push(routes.node(j));
            legs.push(leg);
        }
        let mut m = Mission {
            filter: GroundFilter::new(
                cfg.confidence_threshold,
                farm.boundary.clone(),
                farm.non_observable.clone(),
            ),
            tracker: Tracker::new(cfg.tracker),
            clutter: ClutterMap::new(cfg.clutter_map),
            charge: ChargeManager::new(cfg.pack, cfg.charge, cfg.initial_pack_safe),
            legs,
            home_kj: Vec::new(),
            phase: if cfg.startup_rules {
                Phase::Starting
            } else {
                Phase::Docked
            },
            start: resume::Start::default(),
            activity: Activity::Patrol,
            next_wp: 0,
            laps: 0,
            at: a.station_m,
            came_from: None,
            target: None,
            target_is_goal: false,
            route: VecDeque::new(),
            replan: false,
            seq: 0,
            pending: None,
            window: None,
            weather: Weather {
                wind_mps: 0.0,
                rain_mm_h: 0.0,
            },
            gps_bad_since: None,
            holding: false,
            link_up: true,
            detector_seen: Timestamp(0),
            detector_fault: false,
            landing_attempt: 0,
            charge_retry_at: None,
            charging_requested: false,
            charge_asked_at: None,
            operator_stop: false,
            paused: false,
            pause_check: None,
            last_nogo: None,
            deterrent_on: false,
            takeover: None,
            engaged: false,
            reengaged: 0,
            link_since: Timestamp(i64::MIN),
            last_link_loss: None,
            last_gps_bad: None,
            last_position: None,
            autopilot_mode: None,
            takeoff_offboard: false,
            armed: false,
            takeoff_refusals: 0,
            takeoff_retry_at: None,
            deer_this_flight: 0,
            policy_asked: 0,
            shield_overrides: 0,
            last_now: Timestamp(i64::MIN),
            paths: RefCell::new(BTreeMap::new()),
            commands: VecDeque::new(),
            events: VecDeque::new(),
            recording: None,
            routes,
            a,
            cfg,
            policy,
        };
        m.home_kj = (0..n)
            .map(|k| {
                let p = m.a.tour_m[k];
                m.home_from(p).unwrap_or(f64::INFINITY)
            })
            .collect();
        Ok(m)
    }

    /// Next command to execute.
    pub fn poll_command(&mut self) -> Option<Command> {
        let c = self.commands.pop_front();
        if let (Some(r), Some(c)) = (&mut self.recording, &c) {
            r.push_back(record::Record::Command(c.clone()));
        }
        c
    }

    /// Next event to report.
    pub fn poll_event(&mut self) -> Option<Event> {
        let e = self.events.pop_front();
        if let (Some(r), Some(e)) = (&mut self.recording, &e) {
            r.push_back(record::Record::Event(e.clone()));
        }
        e
    }

    /// Starts (or stops) recording every call and output, for a flight
    /// record that [`record::replay`] can check; off by default.
    pub fn record(&mut self, on: bool) {
        self.recording = on.then(VecDeque::new);
    }

    /// The next thing recorded, in the order it happened.
    pub fn poll_record(&mut self) -> Option<record::Record> {
        self.recording.as_mut()?.pop_front()
    }

    /// Something happened at `now`.
    pub fn handle_input(&mut self, now: Timestamp, input: Input) {
        if let Some(r) = &mut self.recording {
            r.push_back(record::Record::Call(record::Call::Input {
                t_us: now.0,
                input: input.clone(),
            }));
        }
        self.last_now = self.last_now.max(now);
        match input {
            Input::PatrolWindow { dusk, dawn } => {
                if dawn > dusk {
                    self.window = Some((dusk, dawn));
                    self.last_nogo = None;
                }
            }
            Input::KnownClutter { places } => {
                self.clutter = ClutterMap::with_places(self.cfg.clutter_map, places);
            }
            Input::Telemetry(t) => {
                self.armed = t.armed;
                if self.phase == Phase::Starting {
                    self.start_heard_telemetry(&t);
                }
                self.on_telemetry(now, &t)
            }
            Input::Battery(b) => {
                // In flight by the mission and armed by the vehicle: a
                // reading under load (the phase alone lags a landing PX4
                // flew, the armed flag alone lags a docking).
                let flying = matches!(
                    self.phase,
                    Phase::Airborne
                        | Phase::TakingOff { .. }
                        | Phase::Landing { touched: false }
                        | Phase::Yielded
                );
                self.charge.on_battery(&b, flying && self.armed);
                self.hover_energy_check(now);
            }
            Input::Gps(g) => self.on_gps(now, &g),
            Input::Frame(f) => self.on_frame(now, &f),
            Input::DetectorAlive { .. } => self.on_detector_alive(now),
            Input::Dock(d) => self.on_dock(now, &d),
            Input::Reached { seq } => self.on_reached(now, seq),
            Input::Rejected { seq, reason } => self.on_rejected(now, seq, reason),
            Input::LinkLost => {
                if self.link_up {
                    self.link_up = false;
                    self.last_link_loss = Some(now);
                    self.events.push_back(Event::Fault {
                        fault: Fault::LinkLost,
                        detail: "no heartbeat from the flight controller".into(),
                    });
                    if let Some(p) = &mut self.pending {
                        p.sent = false;
                    }
                }
            }
            Input::LinkRestored => {
                if !self.link_up {
                    self.link_up = true;
                    self.link_since = now;
                    self.events.push_back(Event::Cleared {
                        fault: Fault::LinkLost,
                    });
                    self.resend_pending(now);
                }
            }
            Input::Weather(w) => {
                if w.wind_mps.is_finite() && w.rain_mm_h.is_finite() {
                    self.weather = w;
                }
                if self.phase == Phase::Airborne
                    && !self.weather_ok()
                    && !matches!(self.activity, Activity::Return(_))
                {
                    self.start_return(now, ReturnReason::Weather);
                }
            }
            Input::OperatorStop => {
                self.operator_stop = true;
                if self.phase == Phase::Airborne {
                    self.start_return(now, ReturnReason::Operator);
                }
            }
            Input::OperatorPause => {
                if !self.paused {
                    self.paused = true;
                    self.events.push_back(Event::Paused);
                }
            }
            Input::OperatorResume => {
                self.operator_stop = false;
                if self.paused {
                    self.paused = false;
                    self.pause_check = None;
                    self.events.push_back(Event::Resumed);
                    if self.phase == Phase::Airborne
                        && self.target.is_none()
                        && !self.holding
                        && self.pending.is_none()
                    {
                        self.advance(now);
                    }
                }
                if self.phase == Phase::Abandoned {
                    self.phase = Phase::Docked;
                    self.start_charge(now);
                }
                if self.phase == Phase::Away {
                    self.back_from_away(now);
                }
            }
            Input::Autopilot(s) => {
                self.armed = s.armed;
                if self.phase == Phase::Starting {
                    self.autopilot_mode = Some(s.mode);
                    self.start_heard_autopilot(&s);
                } else {
                    self.on_autopilot(now, s)
                }
            }
        }
        self.try_start(now);
        self.try_take_off(now);
    }

    /// When [`Mission::handle_timeout`] should next be called: the
    /// earliest [`Timer`] set, always later than the latest time handed
    /// in, so a driver cannot spin.
    pub fn poll_timeout(&self) -> Option<Timestamp> {
        Timer::ALL
            .into_iter()
            .filter_map(|timer| self.deadline(timer))
            .filter(|&t| t > self.last_now)
            .min()
    }

    /// Time passed: the timers due fire in [`Timer::ALL`]'s order, then
    /// the rules that depend on time are checked again. Safe to call at
    /// any time.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        if let Some(r) = &mut self.recording {
            r.push_back(record::Record::Call(record::Call::Timeout { t_us: now.0 }));
        }
        self.last_now = self.last_now.max(now);
        for timer in Timer::ALL {
            if self.expired(timer, now) {
                self.on_timer(timer, now);
            }
        }
        self.recheck(now);
    }
}

/// How often a paused drone checks the safety rules again, seconds.
const PAUSE_CHECK_S: f64 = 5.0;

#[cfg(test)]
mod tests;
