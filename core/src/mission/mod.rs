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
pub mod takeover;
pub mod watch;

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
use crate::vision::{GroundFilter, TrackId, Tracker};
use glam::DVec2;
use std::cell::RefCell;
use std::collections::{BTreeMap, VecDeque};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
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
    charge: ChargeManager,
    /// Safe path from tour point k-1 (the station for k = 0) to tour point
    /// k; entry n is from the last waypoint to the station.
    legs: Vec<Vec<DVec2>>,
    /// Energy home (path, landing) from each tour point.
    home_kj: Vec<f64>,
    phase: Phase,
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
            charge: ChargeManager::new(cfg.pack, cfg.charge, cfg.initial_pack_safe),
            legs,
            home_kj: Vec::new(),
            phase: Phase::Docked,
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

    /// Laps completed.
    pub fn laps(&self) -> u64 {
        self.laps
    }

    /// The flight status, as a policy sees it.
    pub fn flight_status(&self) -> FlightStatus {
        match (self.phase, self.activity) {
            (Phase::Docked | Phase::Abandoned, _) => FlightStatus::Docked,
            (Phase::Yielded, _) => FlightStatus::Autopilot,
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

    // ----- energy and time estimates -------------------------------------

    fn landing_kj(&self) -> f64 {
        self.cfg.hover_kw * self.a.altitude_m / self.cfg.descent_mps
    }

    fn contingency_kj(&self) -> f64 {
        // One hover contingency and one worst-case turn.
        self.cfg.hover_kw * self.cfg.contingency_hover_s + self.a.energy.turn_kj(180.0)
    }

    /// Energy of flying `pts` from the current point (turn there included
    /// when the incoming heading is known).
    fn route_kj(&self, pts: &[DVec2]) -> f64 {
        let mut path = Vec::with_capacity(pts.len() + 2);
        if let Some(c) = self.came_from {
            path.push(c);
        }
        path.push(self.at);
        path.extend_from_slice(pts);
        let mut e = path_cost(&self.a.energy, &path).energy_kj;
        if let Some(c) = self.came_from {
            e -= self.a.energy.segment_kj(c.distance(self.at));
        }
        e
    }

    fn route_len(&self, pts: &[DVec2]) -> f64 {
        let mut prev = self.at;
        let mut l = 0.0;
        for p in pts {
            l += prev.distance(*p);
            prev = *p;
        }
        l
    }

    /// The safe path from `a` to `b` (memoised: tour points, the station and
    /// deterrence points repeat all season).
    fn safe_path(&self, a: DVec2, b: DVec2) -> Option<Vec<DVec2>> {
        let key = [a.x.to_bits(), a.y.to_bits(), b.x.to_bits(), b.y.to_bits()];
        if let Some(p) = self.paths.borrow().get(&key) {
            return p.clone();
        }
        let p = self.routes.path_between(a, b);
        let mut cache = self.paths.borrow_mut();
        if cache.len() > 50_000 {
            cache.clear();
        }
        cache.insert(key, p.clone());
        p
    }

    /// Energy from `p` home along the safe path, landing included, with an
    /// unknown heading at `p` (a worst-case turn there).
    fn home_from(&self, p: DVec2) -> Option<f64> {
        let path = self.safe_path(p, self.a.station_m)?;
        let mut full = vec![p];
        full.extend(path);
        Some(
            path_cost(&self.a.energy, &full).energy_kj
                + self.a.energy.turn_kj(180.0)
                + self.landing_kj(),
        )
    }

    fn home_time_s(&self, p: DVec2) -> f64 {
        let len = match self.safe_path(p, self.a.station_m) {
            Some(path) => {
                let mut prev = p;
                path.iter()
                    .map(|q| {
                        let d = prev.distance(*q);
                        prev = *q;
                        d
                    })
                    .sum()
            }
            None => 0.0,
        };
        len / self.cfg.cruise_speed_mps + self.a.altitude_m / self.cfg.descent_mps
    }

    /// The goal point of patrol index `k` (n: the station).
    fn goal(&self, k: usize) -> DVec2 {
        self.a.tour_m.get(k).copied().unwrap_or(self.a.station_m)
    }

    fn home_kj_of_goal(&self, k: usize) -> f64 {
        match self.home_kj.get(k) {
            Some(e) => *e,
            None => self.landing_kj(),
        }
    }

    /// Whether a point is in this drone's sub-area.
    fn owns(&self, p: DVec2) -> bool {
        if self.a.others_m.is_empty() {
            return true;
        }
        let mine = self
            .a
            .tour_m
            .iter()
            .map(|q| q.distance_squared(p))
            .fold(f64::INFINITY, f64::min);
        let theirs = self
            .a
            .others_m
            .iter()
            .map(|q| q.distance_squared(p))
            .fold(f64::INFINITY, f64::min);
        mine <= theirs
    }

    // ----- commands -------------------------------------------------------

    fn next_seq(&mut self) -> u32 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    fn send_vehicle(&mut self, now: Timestamp, cmd: Command, expected_s: f64) {
        let deadline = now + Duration::from_secs_f64(expected_s * 1.5 + self.cfg.command_timeout_s);
        let sent = self.link_up;
        if sent {
            self.commands.push_back(cmd.clone());
        }
        self.pending = Some(Pending {
            cmd,
            deadline,
            tries: 0,
            sent,
        });
    }

    fn goto(&mut self, now: Timestamp, p: DVec2) {
        let speed = match self.activity {
            Activity::Deter { .. } => self.cfg.deter_speed_mps,
            _ => self.cfg.cruise_speed_mps,
        };
        let seq = self.next_seq();
        self.target = Some(p);
        let dist = self.at.distance(p);
        self.send_vehicle(
            now,
            Command::GoTo {
                seq,
                target_m: [p.x, p.y, self.a.altitude_m],
                speed_mps: speed,
            },
            dist / speed,
        );
    }

    fn set_deterrent(&mut self, on: bool) {
        if self.deterrent_on != on {
            self.deterrent_on = on;
            self.commands.push_back(Command::Deterrent { on });
        }
    }

    // ----- the decisions ---------------------------------------------------

    /// A reason to go home now that no policy may override.
    fn shield(&self, now: Timestamp) -> Option<ReturnReason> {
        if self.operator_stop {
            return Some(ReturnReason::Operator);
        }
        if !self.weather_ok() {
            return Some(ReturnReason::Weather);
        }
        if self.detector_fault
            && now.since(self.detector_seen)
                > Duration::from_secs_f64(2.0 * self.cfg.detector_timeout_s)
        {
            return Some(ReturnReason::Detector);
        }
        if let Some(since) = self.gps_bad_since
            && now.since(since) > Duration::from_secs_f64(self.cfg.gps_hold_s)
        {
            return Some(ReturnReason::Gps);
        }
        match self.window {
            Some((dusk, dawn)) if now >= dusk => {
                let need = self.home_time_s(self.at) + self.cfg.dawn_margin_s;
                (now + Duration::from_secs_f64(need) >= dawn).then_some(ReturnReason::Dawn)
            }
            _ => Some(ReturnReason::Dawn),
        }
    }

    fn weather_ok(&self) -> bool {
        self.weather.wind_mps <= self.cfg.max_wind_mps
            && self.weather.rain_mm_h <= self.cfg.max_rain_mm_h
    }

    fn start_return(&mut self, now: Timestamp, reason: ReturnReason) {
        if matches!(self.activity, Activity::Return(_)) {
            return;
        }
        self.end_deterrence(now, DeterOutcome::Aborted);
        let home_kj = self
            .home_from(self.target.unwrap_or(self.at))
            .unwrap_or(f64::INFINITY);
        self.events.push_back(Event::Returning {
            reason,
            home_kj,
            energy_left_kj: self.charge.energy_left_kj(),
        });
        self.activity = Activity::Return(reason);
        self.replan = true;
        self.route.clear();
        if self.target.is_none() && !self.holding {
            self.advance(now);
        }
    }

    fn end_deterrence(&mut self, now: Timestamp, outcome: DeterOutcome) {
        if let Activity::Deter { track, since, .. } = self.activity {
            self.set_deterrent(false);
            self.events.push_back(Event::DeterrenceEnded {
                track,
                outcome,
                duration_s: now.since(since).as_secs_f64(),
            });
            self.activity = Activity::Patrol;
            self.replan = true;
            self.route.clear();
        }
    }

    /// Asks the policy for `decision`, with `allowed` the actions the
    /// safety rules leave open, and answers with its choice when allowed,
    /// else with `rules` (the shield's), counting the override.
    fn ask(
        &mut self,
        now: Timestamp,
        decision: Decision,
        track: Option<(TrackId, f64, DVec2)>,
        margin_kj: f64,
        allowed: Actions,
        rules: Action,
    ) -> Action {
        let night_fraction = match self.window {
            Some((dusk, dawn)) if dawn > dusk => {
                (now.since(dusk).as_secs_f64() / dawn.since(dusk).as_secs_f64()).clamp(0.0, 1.0)
            }
            _ => 0.0,
        };
        let obs = Observation {
            decision,
            detection_confidence: track.map_or(0.0, |t| t.1),
            track: track.map(|t| t.0),
            track_distance_m: track.map_or(0.0, |t| t.2.distance(self.at)),
            flight: self.flight_status(),
            battery_soc: self.charge.soc(),
            energy_margin_kj: margin_kj,
            waypoint_index: self.next_wp,
            waypoints_total: self.a.tour_m.len(),
            night_fraction,
            deer_this_flight: self.deer_this_flight,
            allowed,
        };
        self.policy_asked += 1;
        let wanted = self.policy.decide(&obs);
        if allowed.contains(wanted) {
            wanted
        } else {
            self.shield_overrides += 1;
            rules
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

    /// Whether a herd at `p` is far enough from the drone to follow it.
    fn should_retarget(&self, p: DVec2) -> bool {
        // The cheap test first: the safe target is never farther than the herd.
        p.distance(self.at) > self.cfg.deter_retarget_m
            && self.safe_target(p).distance(self.at) > self.cfg.deter_retarget_m
    }

    /// A point near `p` the drone may fly to: `p` itself when free, else
    /// the first free point on the way to the nearest tour waypoint.
    fn safe_target(&self, p: DVec2) -> DVec2 {
        let airspace = self.routes.airspace();
        if airspace.point_conflict(p).is_none() {
            return p;
        }
        let nearest = self
            .a
            .tour_m
            .iter()
            .copied()
            .min_by(|x, y| x.distance_squared(p).total_cmp(&y.distance_squared(p)))
            .unwrap_or(self.a.station_m);
        let d = nearest.distance(p);
        let steps = (d.ceil() as usize).max(1);
        for s in 1..steps {
            let q = p + (nearest - p) * (s as f64 / steps as f64);
            if airspace.point_conflict(q).is_none() {
                return q;
            }
        }
        nearest
    }

    /// The drone is at `self.at` with nothing to fly: choose what next.
    fn advance(&mut self, now: Timestamp) {
        if self.phase != Phase::Airborne || self.holding {
            return;
        }
        if self.replan {
            self.replan = false;
            self.plan_activity(now);
            return;
        }
        if let Some(p) = self.route.pop_front() {
            self.target_is_goal = self.route.is_empty() && self.activity == Activity::Patrol;
            self.goto(now, p);
            return;
        }
        match self.activity {
            Activity::Patrol => self.patrol_decision(now),
            Activity::Deter { track, .. } => {
                if let Some(t) = self.tracker.get(track).copied()
                    && self.should_retarget(t.position_m)
                {
                    self.replan = true;
                    self.advance(now);
                } else {
                    self.check_deterrence(now);
                }
            }
            Activity::Return(_) => {
                // Over the pad: land.
                self.landing_attempt = 1;
                self.land(now);
            }
        }
    }

    fn land(&mut self, now: Timestamp) {
        self.set_deterrent(false);
        self.phase = Phase::Landing { touched: false };
        let seq = self.next_seq();
        self.send_vehicle(
            now,
            Command::Land { seq },
            self.a.altitude_m / self.cfg.descent_mps + self.cfg.landing_settle_s,
        );
    }

    /// Plan the route of the current activity from `self.at`.
    fn plan_activity(&mut self, now: Timestamp) {
        match self.activity {
            Activity::Patrol => {
                let goal = self.goal(self.next_wp);
                let path = self.safe_path(self.at, goal).unwrap_or_else(|| vec![goal]);
                self.route = path.into();
                self.advance(now);
            }
            Activity::Return(_) => {
                let station = self.a.station_m;
                let path = self
                    .safe_path(self.at, station)
                    .unwrap_or_else(|| vec![station]);
                self.route = path.into();
                self.advance(now);
            }
            Activity::Deter { track, since, .. } => {
                let last = self.tracker.get(track).map(|t| t.position_m);
                let Some(herd) = last else {
                    self.check_deterrence(now);
                    return;
                };
                let target = self.safe_target(herd);
                match self.safe_path(self.at, target) {
                    Some(path) => {
                        let leg = self.route_kj(&path);
                        let home = self.home_from(target).unwrap_or(f64::INFINITY);
                        if !self.charge.can_afford(leg + self.contingency_kj(), home) {
                            self.start_return(now, ReturnReason::Battery);
                            return;
                        }
                        self.activity = Activity::Deter {
                            track,
                            since,
                            last_m: herd,
                        };
                        self.route = path.into();
                        self.advance(now);
                    }
                    None => self.end_deterrence(now, DeterOutcome::Lost),
                }
            }
        }
    }

    /// At a tour point: go on, deter, or go home.
    fn patrol_decision(&mut self, now: Timestamp) {
        if let Some(r) = self.shield(now) {
            self.start_return(now, r);
            return;
        }
        let goal = self.goal(self.next_wp);
        let on_tour = self.came_from.is_some() && self.at == self.prev_goal();
        let path = if on_tour {
            self.legs[self.next_wp].clone()
        } else {
            self.safe_path(self.at, goal).unwrap_or_else(|| vec![goal])
        };
        let leg = self.route_kj(&path);
        let home = self.home_kj_of_goal(self.next_wp);
        let margin = self.charge.energy_left_kj()
            - leg
            - home
            - self.contingency_kj()
            - self.charge.reserve_kj();
        let t_need = self.route_len(&path) / self.cfg.cruise_speed_mps
            + self.home_time_s(goal)
            + self.cfg.dawn_margin_s;
        let forced = if margin < 0.0 {
            Some(ReturnReason::Battery)
        } else if let Some((_, dawn)) = self.window
            && now + Duration::from_secs_f64(t_need) >= dawn
        {
            Some(ReturnReason::Dawn)
        } else {
            None
        };
        if let Some(r) = forced {
            let home = Actions::of(&[Action::ReturnToDock]);
            self.ask(
                now,
                Decision::Waypoint,
                None,
                margin,
                home,
                Action::ReturnToDock,
            );
            self.start_return(now, r);
            return;
        }
        if self.paused {
            // Hover here; the rules above are checked again soon.
            self.pause_check = Some(now + Duration::from_secs_f64(PAUSE_CHECK_S));
            return;
        }
        let open = Actions::of(&[Action::Continue, Action::ReturnToDock]);
        match self.ask(
            now,
            Decision::Waypoint,
            None,
            margin,
            open,
            Action::Continue,
        ) {
            Action::ReturnToDock => self.start_return(now, ReturnReason::Policy),
            _ => {
                self.route = path.into();
                self.advance(now);
            }
        }
    }

    fn prev_goal(&self) -> DVec2 {
        if self.next_wp == 0 {
            self.a.station_m
        } else {
            self.a.tour_m[self.next_wp - 1]
        }
    }

    fn check_deterrence(&mut self, now: Timestamp) {
        let Activity::Deter {
            track,
            since,
            last_m,
        } = self.activity
        else {
            return;
        };
        let outcome = match self.tracker.get(track) {
            _ if now.since(since) >= Duration::from_secs_f64(self.cfg.deter_max_s) => {
                Some(DeterOutcome::TimeLimit)
            }
            Some(t) if !self.owns(t.position_m) => Some(DeterOutcome::DeerLeft),
            Some(_) => None,
            None => {
                let near_edge =
                    self.routes.airspace().point_conflict(last_m).is_some() || !self.owns(last_m);
                Some(if near_edge {
                    DeterOutcome::DeerLeft
                } else {
                    DeterOutcome::Lost
                })
            }
        };
        if let Some(o) = outcome {
            self.end_deterrence(now, o);
            if self.target.is_none() {
                self.advance(now);
            }
        }
    }

    fn on_confirmed(&mut self, now: Timestamp, id: TrackId) {
        let Some(t) = self.tracker.get(id).copied() else {
            return;
        };
        self.events.push_back(Event::DeerConfirmed {
            track: id,
            position_m: [t.position_m.x, t.position_m.y],
            confidence: t.confidence(),
        });
        self.deer_this_flight = self.deer_this_flight.saturating_add(1);
        if self.phase != Phase::Airborne {
            return;
        }
        let declined = match self.activity {
            Activity::Return(r) => Some(Declined::Returning(r)),
            Activity::Deter { .. } => Some(Declined::Busy),
            Activity::Patrol if self.paused => Some(Declined::Paused),
            Activity::Patrol if !self.owns(t.position_m) => Some(Declined::OtherDrone),
            Activity::Patrol => None,
        };
        if let Some(reason) = declined {
            self.events
                .push_back(Event::DeterrenceDeclined { track: id, reason });
            return;
        }
        let offer = Some((id, t.confidence(), t.position_m));
        if let Some(r) = self.shield(now) {
            let home = Actions::of(&[Action::ReturnToDock]);
            self.ask(
                now,
                Decision::Deer,
                offer,
                f64::NEG_INFINITY,
                home,
                Action::ReturnToDock,
            );
            self.events.push_back(Event::DeterrenceDeclined {
                track: id,
                reason: Declined::Returning(r),
            });
            self.start_return(now, r);
            return;
        }
        let from = self.target.unwrap_or(self.at);
        let herd = self.safe_target(t.position_m);
        let leg_len = from.distance(herd) + self.at.distance(from);
        let leg_kj = self.a.energy.segment_kj(leg_len * 1.5) + self.a.energy.turn_kj(360.0);
        let home = self.home_from(herd).unwrap_or(f64::INFINITY);
        let margin = self.charge.energy_left_kj()
            - leg_kj
            - home
            - self.contingency_kj()
            - self.charge.reserve_kj();
        let allowed = if margin < 0.0 {
            Actions::of(&[Action::Continue, Action::ReturnToDock])
        } else {
            Actions::of(&[Action::Deter, Action::Continue, Action::ReturnToDock])
        };
        match self.ask(
            now,
            Decision::Deer,
            offer,
            margin,
            allowed,
            Action::Continue,
        ) {
            Action::Continue if margin < 0.0 => self.events.push_back(Event::DeterrenceDeclined {
                track: id,
                reason: Declined::Energy,
            }),
            Action::Deter => {
                self.events
                    .push_back(Event::DeterrenceStarted { track: id });
                self.set_deterrent(true);
                self.activity = Activity::Deter {
                    track: id,
                    since: now,
                    last_m: t.position_m,
                };
                self.replan = true;
                self.route.clear();
                if self.target.is_none() && !self.holding {
                    self.advance(now);
                }
            }
            Action::Continue | Action::Wait => self.events.push_back(Event::DeterrenceDeclined {
                track: id,
                reason: Declined::Policy,
            }),
            Action::ReturnToDock => {
                self.events.push_back(Event::DeterrenceDeclined {
                    track: id,
                    reason: Declined::Policy,
                });
                self.start_return(now, ReturnReason::Policy);
            }
        }
    }

    // ----- on the ground -----------------------------------------------------

    fn try_take_off(&mut self, now: Timestamp) {
        if self.phase != Phase::Docked || self.pending.is_some() {
            return;
        }
        if self.takeoff_retry_at.is_some_and(|t| now < t) {
            return;
        }
        let reason = self.no_go(now);
        match reason {
            None => {
                let open = Actions::of(&[Action::Continue, Action::Wait]);
                let margin =
                    self.charge.energy_left_kj() - self.contingency_kj() - self.charge.reserve_kj();
                let choice = self.ask(now, Decision::TakeOff, None, margin, open, Action::Continue);
                if choice == Action::Wait {
                    let wait_s = self.cfg.policy_wait_s;
                    self.takeoff_retry_at = Some(now + Duration::from_secs_f64(wait_s));
                    self.events.push_back(Event::PolicyWaits { wait_s });
                    return;
                }
                self.deer_this_flight = 0;
                if self.charging_requested {
                    self.charging_requested = false;
                    self.commands.push_back(Command::StopCharge);
                }
                self.last_nogo = None;
                self.events.push_back(Event::TookOff {
                    soc: self.charge.soc(),
                });
                self.commands.push_back(Command::Detector { on: true });
                self.detector_seen = now;
                self.detector_fault = false;
                self.tracker = Tracker::new(self.cfg.tracker);
                self.engaged = false;
                self.reengaged = 0;
                self.takeoff_offboard = false;
                self.phase = Phase::TakingOff { retry: false };
                let seq = self.next_seq();
                self.send_vehicle(
                    now,
                    Command::TakeOff {
                        seq,
                        altitude_m: self.a.altitude_m,
                    },
                    self.a.altitude_m / self.cfg.climb_mps,
                );
            }
            Some(r) => {
                let in_window = self
                    .window
                    .is_some_and(|(dusk, dawn)| now >= dusk && now < dawn);
                // Report each kind of reason once, not every percent of charge.
                let kind: String = r
                    .chars()
                    .take_while(|c| !c.is_ascii_digit() && *c != '(')
                    .collect();
                if in_window && self.last_nogo.as_deref() != Some(kind.as_str()) {
                    self.events.push_back(Event::NoGo { reason: r });
                    self.last_nogo = Some(kind);
                }
            }
        }
    }

    fn no_go(&self, now: Timestamp) -> Option<String> {
        let Some((dusk, dawn)) = self.window else {
            return Some("no patrol window yet".into());
        };
        if now < dusk
            || now + Duration::from_secs_f64(self.cfg.min_sortie_s + self.cfg.dawn_margin_s) >= dawn
        {
            return Some("outside the patrol window".into());
        }
        if self.operator_stop {
            return Some("stopped by the operator".into());
        }
        if self.paused {
            return Some("patrol paused by the operator".into());
        }
        if !self.weather_ok() {
            return Some(format!(
                "weather: wind {:.1} m/s (limit {:.1}), rain {:.1} mm/h (limit {:.1})",
                self.weather.wind_mps,
                self.cfg.max_wind_mps,
                self.weather.rain_mm_h,
                self.cfg.max_rain_mm_h
            ));
        }
        if !self.link_up {
            return Some("no link to the flight controller".into());
        }
        if self.gps_bad_since.is_some() {
            return Some("GPS degraded".into());
        }
        if let Err(e) = self.charge.go_no_go() {
            return Some(e);
        }
        let climb = self.cfg.hover_kw * self.a.altitude_m / self.cfg.climb_mps;
        let first = self.goal(self.next_wp);
        let leg = self
            .safe_path(self.a.station_m, first)
            .map_or(f64::INFINITY, |p| {
                let mut full = vec![self.a.station_m];
                full.extend(p);
                path_cost(&self.a.energy, &full).energy_kj
            });
        if !self.charge.can_afford(
            climb + leg + self.contingency_kj(),
            self.home_kj_of_goal(self.next_wp),
        ) {
            return Some("not enough energy for the first leg and the way home".into());
        }
        None
    }

    fn on_docked(&mut self, now: Timestamp) {
        self.phase = Phase::Docked;
        self.activity = Activity::Patrol;
        self.target = None;
        self.came_from = None;
        self.route.clear();
        self.replan = false;
        self.at = self.a.station_m;
        self.holding = false;
        self.events.push_back(Event::Docked);
        self.charge.on_landed();
        self.commands.push_back(Command::Detector { on: false });
        self.start_charge(now);
    }

    fn start_charge(&mut self, _now: Timestamp) {
        if self.charge.fuse_open() {
            return;
        }
        self.charging_requested = true;
        self.charge_retry_at = None;
        self.events.push_back(Event::ChargeStarted {
            soc: self.charge.soc(),
        });
        self.commands.push_back(Command::StartCharge);
    }

    // ----- the driver's API -------------------------------------------------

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
            Input::Telemetry(t) => {
                self.armed = t.armed;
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
                self.on_autopilot(now, s)
            }
        }
        self.try_take_off(now);
    }

    fn resend_pending(&mut self, now: Timestamp) {
        if let Some(p) = &mut self.pending
            && !p.sent
        {
            p.sent = true;
            p.deadline = now + Duration::from_secs_f64(self.cfg.command_timeout_s * 3.0);
            self.commands.push_back(p.cmd.clone());
        }
    }

    fn on_telemetry(&mut self, now: Timestamp, t: &Telemetry) {
        let p = DVec2::new(t.position_m[0], t.position_m[1]);
        if p.is_finite() {
            self.last_position = Some(p);
        }
        let own = match self.phase {
            Phase::Airborne | Phase::Yielded => true,
            Phase::TakingOff { .. } => self.takeoff_offboard,
            _ => false,
        };
        if own && t.landed == LandedState::OnGround && !t.armed && p.is_finite() {
            self.came_down_on_its_own(now, p);
        }
    }

    /// The vehicle landed on its own (the flight controller's failsafe, a
    /// pilot) and is disarmed at `p`: on the pad it docks as usual;
    /// elsewhere it stays.
    fn came_down_on_its_own(&mut self, now: Timestamp, p: DVec2) {
        if self.phase != Phase::Yielded {
            // It came down while GUARD could not hear it (a lost link):
            // record the takeover it did not see happen.
            let s = AutopilotStatus {
                mode: self
                    .autopilot_mode
                    .filter(|m| *m != AutopilotMode::Guided)
                    .unwrap_or(AutopilotMode::Land),
                failsafe: true,
                armed: false,
                cause: None,
                detail: "found on the ground".into(),
            };
            let rules = self.cfg.takeover;
            let mut ctx = self.takeover_context(now);
            // Found as the link came back: the loss hid the landing, however
            // long it lasted.
            ctx.link_recent |= self.last_link_loss.is_some()
                && now.since(self.link_since) <= Duration::from_secs_f64(rules.link_recent_s);
            let cause = takeover::cause(&s, &ctx, &rules);
            self.events.push_back(Event::Takeover {
                cause,
                mode: s.mode,
                answer: TakeoverAnswer::Yield,
                detail: s.detail,
            });
        }
        self.pending = None;
        self.takeover = None;
        self.holding = false;
        self.target = None;
        self.route.clear();
        self.end_deterrence(now, DeterOutcome::Aborted);
        self.set_deterrent(false);
        self.commands.push_back(Command::Release);
        let distance_m = p.distance(self.a.station_m);
        if distance_m < self.cfg.takeover.pad_radius_m {
            self.phase = Phase::Landing { touched: true };
            self.landing_attempt = 1;
            self.events.push_back(Event::Landed { attempt: 1 });
        } else {
            self.phase = Phase::Away;
            self.commands.push_back(Command::Detector { on: false });
            self.events.push_back(Event::Fault {
                fault: Fault::Takeover,
                detail: format!(
                    "the flight controller put the drone down {distance_m:.1} m from its pad"
                ),
            });
            self.events.push_back(Event::LandedAway {
                position_m: [p.x, p.y],
                distance_m,
            });
        }
    }

    /// An operator says the drone that was put down away is back: docked
    /// when telemetry puts it on its pad.
    fn back_from_away(&mut self, now: Timestamp) {
        let d = self
            .last_position
            .map_or(f64::INFINITY, |p| p.distance(self.a.station_m));
        if d < self.cfg.takeover.pad_radius_m {
            self.on_docked(now);
        } else {
            self.events.push_back(Event::NoGo {
                reason: format!("the drone is {d:.1} m from its pad: bring it back first"),
            });
        }
    }

    // ----- the flight controller's own decisions (see `takeover`) ------------

    fn on_autopilot(&mut self, now: Timestamp, s: AutopilotStatus) {
        use AutopilotMode as M;
        self.autopilot_mode = Some(s.mode);
        if let Some(t) = &mut self.takeover {
            t.failsafe = s.failsafe;
            if let Some(c) = s.cause.filter(|c| !t.named && *c != t.cause) {
                // It named the cause after it took the vehicle.
                t.named = true;
                t.cause = c;
                if !t.acted {
                    let may = self.reengaged < self.cfg.takeover.max_reengagements;
                    t.answer = takeover::answer(c, t.mode, may);
                }
                let answer = t.answer;
                if takeover::stops_flying(c) {
                    self.operator_stop = true;
                }
                self.events.push_back(Event::TakeoverNamed {
                    cause: c,
                    answer,
                    detail: s.detail.clone(),
                });
            }
            if t.mode != s.mode {
                t.mode = s.mode;
                t.mode_since = now;
                self.events.push_back(Event::AutopilotMode {
                    mode: s.mode,
                    detail: s.detail,
                });
            }
            return;
        }
        if !s.armed {
            // On the ground after a landing: whatever mode it shows now is
            // not flying anyone's way (PX4 shows the mode it would go back
            // to, OFFBOARD too). A take-off GUARD was flying that PX4
            // disarmed came down under PX4's failsafe (the climb is
            // straight up: where it was is where it is); said now, before
            // a restored link resends the take-off.
            if matches!(self.phase, Phase::TakingOff { .. })
                && self.takeoff_offboard
                && let Some(p) = self.last_position
            {
                self.came_down_on_its_own(now, p);
            }
            return;
        }
        if s.mode == M::Guided {
            // GUARD's own control: nothing was taken.
            self.engaged = true;
            if matches!(self.phase, Phase::TakingOff { .. }) {
                self.takeoff_offboard = true;
            }
            return;
        }
        let taken = match self.phase {
            // Armed in whatever mode it was in, before PX4 takes OFFBOARD
            // for the take-off: only a failsafe counts; after, any mode.
            Phase::TakingOff { .. } => s.failsafe || self.takeoff_offboard,
            Phase::Airborne => {
                s.failsafe
                    || !matches!(s.mode, M::TakeOff | M::Hold)
                    || (self.engaged && s.mode != M::Guided)
            }
            // Its own landing is what GUARD asked for; a take-off mode is
            // the hop's own take-off (a retried landing), its heartbeat
            // late.
            Phase::Landing { touched: false } => {
                s.failsafe || !matches!(s.mode, M::Land | M::TakeOff)
            }
            _ => false,
        };
        if taken {
            self.take_over(now, &s, None);
        }
    }

    fn takeover_context(&self, now: Timestamp) -> takeover::Context {
        let r = &self.cfg.takeover;
        let recent = |t: Option<Timestamp>, s: f64| {
            t.is_some_and(|t| now.since(t) <= Duration::from_secs_f64(s))
        };
        takeover::Context {
            link_recent: !self.link_up || recent(self.last_link_loss, r.link_recent_s),
            gps_recent: self.gps_bad_since.is_some() || recent(self.last_gps_bad, r.gps_recent_s),
            soc: self.charge.soc(),
        }
    }

    /// The flight controller has the vehicle: hands off, alert, record.
    fn take_over(&mut self, now: Timestamp, s: &AutopilotStatus, cause: Option<TakeoverCause>) {
        let rules = self.cfg.takeover;
        let named = cause.is_some() || s.cause.is_some();
        let cause =
            cause.unwrap_or_else(|| takeover::cause(s, &self.takeover_context(now), &rules));
        let may = self.reengaged < rules.max_reengagements;
        let answer = takeover::answer(cause, s.mode, may);
        self.pending = None;
        self.holding = false;
        self.route.clear();
        // Vehicle commands not yet carried out are void.
        self.commands.retain(|c| c.vehicle_seq().is_none());
        self.end_deterrence(now, DeterOutcome::Aborted);
        self.set_deterrent(false);
        self.commands.push_back(Command::Release);
        self.events.push_back(Event::Fault {
            fault: Fault::Takeover,
            detail: format!("{cause:?} ({})", s.detail),
        });
        self.events.push_back(Event::Takeover {
            cause,
            mode: s.mode,
            answer,
            detail: s.detail.clone(),
        });
        if takeover::stops_flying(cause) {
            self.operator_stop = true;
        }
        self.phase = Phase::Yielded;
        self.takeover = Some(Takeover {
            cause,
            answer,
            mode: s.mode,
            mode_since: now,
            failsafe: s.failsafe,
            acted: false,
            named,
        });
        if cause == TakeoverCause::Refused {
            // GUARD already waited out its retries.
            self.ask_return(now);
        }
    }

    fn ask_return(&mut self, now: Timestamp) {
        let Some(t) = &mut self.takeover else { return };
        if t.acted {
            return;
        }
        t.acted = true;
        let cause = t.cause;
        self.events.push_back(Event::AskedReturn { cause });
        let seq = self.next_seq();
        self.send_vehicle(now, Command::ReturnHome { seq }, 0.0);
    }

    /// When the takeover's answer is next due.
    fn takeover_due(&self) -> Option<Timestamp> {
        let t = self.takeover?;
        if t.acted || t.mode != AutopilotMode::Hold {
            return None;
        }
        let r = &self.cfg.takeover;
        let ask = t.mode_since + Duration::from_secs_f64(r.ask_return_after_s);
        match t.answer {
            TakeoverAnswer::ReengageOnce => {
                let back =
                    self.link_since.max(t.mode_since) + Duration::from_secs_f64(r.reengage_after_s);
                Some(back.min(ask))
            }
            TakeoverAnswer::AskReturn => Some(ask),
            TakeoverAnswer::Yield => None,
        }
    }

    fn takeover_timeout(&mut self, now: Timestamp) {
        let Some(t) = self.takeover else { return };
        if t.acted || t.mode != AutopilotMode::Hold || !self.link_up {
            return;
        }
        let r = self.cfg.takeover;
        let held = now.since(t.mode_since).as_secs_f64();
        match t.answer {
            TakeoverAnswer::ReengageOnce => {
                let steady = now.since(self.link_since.max(t.mode_since)).as_secs_f64()
                    >= r.reengage_after_s;
                // PX4 keeps its offboard-loss failsafe flag up until
                // setpoints flow again: for that cause alone, with a good
                // fix and charge, the flag is what engaging clears.
                let clear = !t.failsafe
                    || (t.cause == TakeoverCause::LinkLoss
                        && self.charge.soc() > r.low_battery_soc);
                if steady && clear && self.gps_bad_since.is_none() {
                    if let Some(t) = &mut self.takeover {
                        t.acted = true;
                    }
                    let seq = self.next_seq();
                    self.send_vehicle(now, Command::Engage { seq }, 0.0);
                } else if held >= r.ask_return_after_s {
                    self.ask_return(now);
                }
            }
            TakeoverAnswer::AskReturn if held >= r.ask_return_after_s => self.ask_return(now),
            _ => {}
        }
    }

    /// Control is back after a takeover: finish the segment, go home.
    fn reengaged(&mut self, now: Timestamp) {
        let Some(t) = self.takeover.take() else {
            return;
        };
        self.reengaged += 1;
        self.phase = Phase::Airborne;
        self.engaged = true;
        self.events.push_back(Event::Reengaged { cause: t.cause });
        self.activity = Activity::Patrol;
        self.start_return(now, ReturnReason::Takeover);
        if let Some(p) = self.target {
            self.goto(now, p);
        }
    }

    fn on_gps(&mut self, now: Timestamp, g: &GpsStatus) {
        let bad = !g.fix || g.eph_m.is_nan() || g.eph_m > self.cfg.max_gps_eph_m;
        if bad {
            self.last_gps_bad = Some(now);
        }
        if bad && self.gps_bad_since.is_none() {
            self.gps_bad_since = Some(now);
            self.events.push_back(Event::Fault {
                fault: Fault::GpsDegraded,
                detail: format!("fix {}, eph {:.1} m", g.fix, g.eph_m),
            });
            if self.phase == Phase::Airborne && self.target.is_some() && !self.holding {
                self.holding = true;
                self.events.push_back(Event::Holding {
                    fault: Fault::GpsDegraded,
                });
                let seq = self.next_seq();
                self.send_vehicle(now, Command::Hold { seq }, 0.0);
            }
        } else if !bad && self.gps_bad_since.is_some() {
            self.gps_bad_since = None;
            self.events.push_back(Event::Cleared {
                fault: Fault::GpsDegraded,
            });
            self.resume_from_hold(now);
        }
    }

    fn resume_from_hold(&mut self, now: Timestamp) {
        if !self.holding {
            return;
        }
        self.holding = false;
        match self.target {
            // The rest of the segment it was on: a part of a safe segment.
            Some(p) => self.goto(now, p),
            None => self.advance(now),
        }
    }

    fn on_detector_alive(&mut self, now: Timestamp) {
        self.detector_seen = now;
        if self.detector_fault {
            self.detector_fault = false;
            self.events.push_back(Event::Cleared {
                fault: Fault::DetectorSilent,
            });
        }
    }

    fn on_frame(&mut self, now: Timestamp, f: &Frame) {
        self.on_detector_alive(now);
        if self.phase != Phase::Airborne {
            return;
        }
        let cam = Camera::new(self.cfg.camera, &f.camera);
        let sightings: Vec<_> = f
            .detections
            .iter()
            .filter_map(|d| self.filter.locate(&cam, d).ok())
            .collect();
        let confirmed = self.tracker.update(f.taken_at, &sightings);
        for id in confirmed {
            self.on_confirmed(now, id);
        }
        if let Activity::Deter { track, since, .. } = self.activity {
            if let Some(t) = self.tracker.get(track).copied() {
                self.activity = Activity::Deter {
                    track,
                    since,
                    last_m: t.position_m,
                };
                if self.target.is_none() && !self.holding && self.should_retarget(t.position_m) {
                    self.replan = true;
                    self.advance(now);
                    return;
                }
            }
            self.check_deterrence(now);
        }
    }

    fn on_dock(&mut self, now: Timestamp, d: &DockStatus) {
        for note in self.charge.on_dock(d) {
            match note {
                ChargeNote::Complete { ah } => {
                    self.charging_requested = false;
                    self.events.push_back(Event::ChargeComplete {
                        ah,
                        cycles: self.charge.cycles(),
                    });
                }
                ChargeNote::Fault(fault) => {
                    self.events.push_back(Event::Fault {
                        fault,
                        detail: format!(
                            "charger {:?}, pack {:.1} C",
                            d.charger, d.pack_temperature_c
                        ),
                    });
                    if fault == Fault::Charger && self.charging_requested {
                        self.charging_requested = false;
                        self.commands.push_back(Command::StopCharge);
                        self.charge_retry_at = Some(
                            now + Duration::from_secs_f64(self.charge.config().charger_retry_s),
                        );
                    }
                }
                ChargeNote::Cleared(fault) => self.events.push_back(Event::Cleared { fault }),
            }
        }
        if let Phase::Landing { touched: true } = self.phase {
            let why = match d.contact_resistance_mohm {
                Some(r) if d.contacts_ok => format!("contacts at {r:.0} mOhm"),
                _ => "contacts open".to_string(),
            };
            if self.charge.contacts_good(d) {
                self.on_docked(now);
            } else if self.landing_attempt < self.cfg.landing_attempts {
                self.landing_attempt += 1;
                self.events.push_back(Event::Fault {
                    fault: Fault::DockContact,
                    detail: format!("{why} after landing {}", self.landing_attempt - 1),
                });
                self.events.push_back(Event::LandingRetry {
                    attempt: self.landing_attempt,
                });
                self.takeoff_offboard = false;
                self.phase = Phase::TakingOff { retry: true };
                let seq = self.next_seq();
                self.send_vehicle(
                    now,
                    Command::TakeOff {
                        seq,
                        altitude_m: self.cfg.retry_altitude_m,
                    },
                    self.cfg.retry_altitude_m / self.cfg.climb_mps,
                );
            } else {
                self.phase = Phase::Abandoned;
                self.events.push_back(Event::Fault {
                    fault: Fault::DockContact,
                    detail: format!("{why} after {} landings", self.landing_attempt),
                });
                self.events.push_back(Event::DockingAbandoned {
                    attempts: self.landing_attempt,
                });
            }
        }
    }

    fn on_reached(&mut self, now: Timestamp, seq: u32) {
        let Some(p) = &self.pending else { return };
        if p.cmd.vehicle_seq() != Some(seq) {
            return;
        }
        let cmd = p.cmd.clone();
        self.pending = None;
        match (self.phase, cmd) {
            (Phase::Yielded, Command::Engage { .. }) => self.reengaged(now),
            (Phase::TakingOff { retry: true }, _) => {
                // Hop done: land again.
                self.phase = Phase::Landing { touched: false };
                let seq = self.next_seq();
                self.send_vehicle(
                    now,
                    Command::Land { seq },
                    self.cfg.retry_altitude_m / self.cfg.descent_mps + self.cfg.landing_settle_s,
                );
            }
            (Phase::TakingOff { retry: false }, _) => {
                self.takeoff_refusals = 0;
                self.takeoff_retry_at = None;
                self.phase = Phase::Airborne;
                self.activity = Activity::Patrol;
                self.at = self.a.station_m;
                self.came_from = None;
                self.target = None;
                self.replan = true;
                self.advance(now);
            }
            (Phase::Landing { .. }, Command::Land { .. }) => {
                self.phase = Phase::Landing { touched: true };
                self.events.push_back(Event::Landed {
                    attempt: self.landing_attempt.max(1),
                });
            }
            (Phase::Airborne, Command::GoTo { .. }) => {
                let Some(t) = self.target.take() else { return };
                self.came_from = Some(self.at);
                self.at = t;
                if self.target_is_goal {
                    self.target_is_goal = false;
                    if self.next_wp >= self.a.tour_m.len() {
                        self.next_wp = 0;
                        self.laps += 1;
                        self.events
                            .push_back(Event::LapComplete { laps: self.laps });
                    } else {
                        self.next_wp += 1;
                    }
                }
                self.advance(now);
            }
            _ => {}
        }
    }

    fn on_rejected(&mut self, now: Timestamp, seq: u32, reason: String) {
        let Some(p) = &mut self.pending else { return };
        if p.cmd.vehicle_seq() != Some(seq) {
            return;
        }
        if matches!(p.cmd, Command::Engage { .. }) {
            // Refused: never insist; leave it to the autopilot.
            self.events.push_back(Event::Fault {
                fault: Fault::CommandRejected,
                detail: format!("taking control back refused: {reason}"),
            });
            self.pending = None;
            if let Some(t) = &mut self.takeover {
                t.answer = TakeoverAnswer::AskReturn;
                t.acted = false;
            }
            self.ask_return(now);
            return;
        }
        self.events.push_back(Event::Fault {
            fault: Fault::CommandRejected,
            detail: format!("command {seq} refused: {reason}"),
        });
        if p.tries < self.cfg.command_retries {
            p.tries += 1;
            // Send it again after a short pause (handled by the deadline).
            p.sent = false;
            p.deadline = now + Duration::from_secs(2);
            return;
        }
        if let Phase::TakingOff { retry: true } = self.phase {
            // The hop back onto the pad, refused each time: the vehicle
            // did not arm, so it sits disarmed by the dock. Asking every
            // few seconds all night would not move it (PX4 SITL refused
            // for health failures after a landing beside the dock); give
            // docking up and wait for an operator, as after the last
            // landing on bad contacts.
            self.pending = None;
            self.phase = Phase::Abandoned;
            let attempts = self.landing_attempt.saturating_sub(1).max(1);
            self.events.push_back(Event::DockingAbandoned { attempts });
            return;
        }
        self.give_up_command(now);
    }

    fn give_up_command(&mut self, now: Timestamp) {
        let Some(p) = self.pending.take() else { return };
        match (self.phase, &p.cmd) {
            (Phase::TakingOff { retry: false }, _) => {
                // Ask again later, later each time: a vehicle that will not
                // arm is not asked every few seconds all night.
                self.phase = Phase::Docked;
                self.takeoff_refusals += 1;
                let wait_s = self.cfg.takeoff_retry_s * f64::from(self.takeoff_refusals.min(10));
                self.takeoff_retry_at = Some(now + Duration::from_secs_f64(wait_s));
                self.events.push_back(Event::NoGo {
                    reason: format!(
                        "the vehicle refused to take off: trying again in {wait_s:.0} s"
                    ),
                });
            }
            (Phase::Airborne, Command::GoTo { .. })
                if !matches!(self.activity, Activity::Return(_)) =>
            {
                // Keep the target: going home starts from it.
                self.start_return(now, ReturnReason::VehicleRefused);
                if let Some(t) = self.target {
                    self.goto(now, t);
                }
            }
            (Phase::Airborne, Command::GoTo { .. }) if !self.engaged => {
                // It never let GUARD fly it: its own return takes it home.
                let s = AutopilotStatus {
                    mode: AutopilotMode::Hold,
                    failsafe: false,
                    armed: true,
                    cause: Some(TakeoverCause::Refused),
                    detail: "GUARD's control refused".into(),
                };
                self.take_over(now, &s, Some(TakeoverCause::Refused));
            }
            _ => {
                // Nothing better to do than to ask again.
                self.pending = Some(Pending {
                    tries: 0,
                    sent: false,
                    ..p
                });
                self.resend_pending(now);
            }
        }
    }

    fn hover_energy_check(&mut self, now: Timestamp) {
        if self.phase != Phase::Airborne || self.target.is_some() {
            return;
        }
        if matches!(self.activity, Activity::Deter { .. }) {
            let home = self.home_from(self.at).unwrap_or(f64::INFINITY);
            if !self.charge.can_afford(self.contingency_kj(), home) {
                self.start_return(now, ReturnReason::Battery);
            }
        }
    }

    /// When [`Mission::handle_timeout`] should next be called: always
    /// later than the latest time handed in, so a driver cannot spin.
    pub fn poll_timeout(&self) -> Option<Timestamp> {
        let mut t: Option<Timestamp> = None;
        let floor = self.last_now;
        let mut at = |x: Timestamp| {
            if x > floor {
                t = Some(t.map_or(x, |y: Timestamp| y.min(x)));
            }
        };
        if let Some(p) = &self.pending {
            at(p.deadline);
        }
        match self.phase {
            Phase::Docked => {
                if let Some((dusk, _)) = self.window {
                    at(dusk);
                }
                if let Some(r) = self.takeoff_retry_at {
                    at(r);
                }
                if let Some(r) = self.charge_retry_at {
                    at(r);
                }
            }
            Phase::Yielded => {
                if let Some(x) = self.takeover_due() {
                    at(x);
                }
            }
            Phase::Airborne => {
                at(self.detector_seen + Duration::from_secs_f64(self.cfg.detector_timeout_s));
                if self.detector_fault {
                    at(self.detector_seen
                        + Duration::from_secs_f64(2.0 * self.cfg.detector_timeout_s));
                }
                if let Some(s) = self.gps_bad_since {
                    at(s + Duration::from_secs_f64(self.cfg.gps_hold_s));
                }
                if let Some(c) = self.pause_check.filter(|_| self.paused) {
                    at(c);
                }
                if let Activity::Deter { since, track, .. } = self.activity {
                    at(since + Duration::from_secs_f64(self.cfg.deter_max_s));
                    // Tracks expire: check for a lost herd.
                    if let Some(t) = self.tracker.get(track) {
                        at(t.last_seen
                            + Duration::from_secs_f64(self.cfg.tracker.max_age_s)
                            + Duration(1));
                    }
                    if let Some((_, dawn)) = self.window {
                        at(dawn
                            - Duration::from_secs_f64(
                                self.home_time_s(self.at) + self.cfg.dawn_margin_s,
                            ));
                    }
                }
            }
            _ => {}
        }
        t
    }

    /// Time passed: act on whatever is due. Safe to call at any time.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        if let Some(r) = &mut self.recording {
            r.push_back(record::Record::Call(record::Call::Timeout { t_us: now.0 }));
        }
        self.last_now = self.last_now.max(now);
        if let Some(p) = &self.pending
            && now >= p.deadline
        {
            if !p.sent && self.link_up {
                self.resend_pending(now);
            } else if self.link_up {
                let tries = p.tries;
                if tries < self.cfg.command_retries {
                    if let Some(p) = &mut self.pending {
                        p.tries += 1;
                        p.sent = false;
                    }
                    self.resend_pending(now);
                } else {
                    self.give_up_command(now);
                }
            }
        }
        if let Some(r) = self.charge_retry_at
            && now >= r
            && self.phase == Phase::Docked
        {
            self.start_charge(now);
        }
        if self.phase == Phase::Yielded && self.pending.is_none() {
            self.takeover_timeout(now);
        }
        if self.phase == Phase::Airborne {
            let silent = now.since(self.detector_seen)
                >= Duration::from_secs_f64(self.cfg.detector_timeout_s);
            if silent && !self.detector_fault && self.cfg.require_detector {
                self.detector_fault = true;
                self.events.push_back(Event::Fault {
                    fault: Fault::DetectorSilent,
                    detail: format!(
                        "no frames for {:.0} s; restarting it",
                        self.cfg.detector_timeout_s
                    ),
                });
                self.commands.push_back(Command::Detector { on: false });
                self.commands.push_back(Command::Detector { on: true });
            }
            self.tracker.expire(now);
            if let Activity::Deter { .. } = self.activity {
                if let Some(r) = self.shield(now) {
                    self.start_return(now, r);
                } else {
                    self.check_deterrence(now);
                }
            }
            if self.holding
                && let Some(s) = self.gps_bad_since
                && now.since(s) >= Duration::from_secs_f64(self.cfg.gps_hold_s)
            {
                // Waited long enough: finish the segment and go home.
                self.start_return(now, ReturnReason::Gps);
                self.resume_from_hold(now);
            }
            if self.target.is_none() && !self.holding && self.pending.is_none() {
                self.advance(now);
            }
        }
        self.try_take_off(now);
    }
}

/// How often a paused drone checks the safety rules again, seconds.
const PAUSE_CHECK_S: f64 = 5.0;

#[cfg(test)]
mod tests;
