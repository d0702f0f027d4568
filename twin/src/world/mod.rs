//! The discrete-event world: an event queue of (time, seq, event) that
//! drives the farm, each drone's vehicle, pack, charger and dock, the deer,
//! sensing, weather and injected faults, and feeds one `Mission` per drone
//! through exactly its public API. It also referees: every flown segment is
//! checked against the geofence and obstacle clearance, the pack against the
//! reserve and depletion, and the pad at every dawn.

mod autopilot;
mod calendar;
mod clutter;
mod herds;
mod moment;
mod outcome;
mod vehicle;
mod visitor;

pub use moment::{CameraDetector, CameraMoment, CameraTap, MomentDeer};
pub use outcome::{ClutterSummary, Outcome};
pub use visitor::VisitorView;

use autopilot::{Delayed, Fc};
use clutter::Clutter;

use crate::battery::Pack;
use crate::charger::Charger;
use crate::deer::{self, Herd, Motion, Terrain, Visit};
use crate::log::{EventLog, WorldEvent};
use crate::policy::{ExternalPolicy, Ledger, TwinPolicy};
use crate::report::{Incursion, NightStats, Trace};
use crate::rng::{Rand, Stream};
use crate::scenario::{FaultKind, Scenario, parse_month_day};
use crate::sensing;
use crate::weather::WeatherSource;
use glam::{DVec2, DVec3};
use guard_core::camera::{Camera, CameraPose};
use guard_core::farm::Farm;
use guard_core::mission::watch::{DroneSnapshot, Snapshot};
use guard_core::mission::{
    Assignment, BatteryStatus, ChargerState, Command, DockStatus, Event, Frame, GpsStatus, Input,
    LandedState, Mission, Telemetry,
};
use guard_core::plan::Plan;
use guard_core::plan::airspace::{Airspace, Conflict};
use guard_core::sun;
use guard_core::time::{Date, Duration, Timestamp};
use std::cell::RefCell;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, VecDeque};
use std::rc::Rc;

/// What to run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// First evening.
    pub from: Date,
    /// Last evening (inclusive).
    pub to: Date,
    /// Seed of every stream.
    pub seed: u64,
    /// Fly the drones (false: the counterfactual season without them).
    pub with_drones: bool,
    /// Record a full trace of this night.
    pub trace_night: Option<Date>,
    /// Keep the event log's text.
    pub keep_log: bool,
    /// Record every mission's calls and outputs from the start, for a
    /// flight record ([`World::take_records`]).
    pub record_missions: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Ev {
    Noon(i64),
    Dawn(usize),
    Weather,
    Visit(usize),
    HerdStep(usize, u32),
    Arrive(usize, u32),
    Tick(usize, u32),
    ChargerTick(usize, u32),
    Sense,
    FalsePositive(usize, u32),
    /// Drone `d`'s camera comes near clutter (its clutter generation).
    ClutterNear(usize, u32),
    FaultStart(usize),
    FaultEnd(usize),
    /// The companion's setpoints have been missing for `COM_OF_LOSS_T`.
    OffboardLost(usize, u32),
    FcDelayed(usize, u32, Delayed),
    PositionLost(usize, u32),
    BatteryFailsafe(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum VMotion {
    Ground,
    Hover,
    Cruise {
        from: DVec3,
        to: DVec3,
        t0: Timestamp,
        t1: Timestamp,
    },
    Vertical {
        from_z: f64,
        to_z: f64,
        t0: Timestamp,
        t1: Timestamp,
    },
}

struct Drone {
    mission: Mission<TwinPolicy>,
    station: DVec2,
    altitude_m: f64,
    airspace: Airspace,
    /// The airspace at PX4's return altitude (`RTL_RETURN_ALT`).
    rtl_airspace: Airspace,
    seg_cache: BTreeMap<[u64; 4], Option<Conflict>>,
    pos: DVec3,
    motion: VMotion,
    motion_gen: u32,
    last_dir: Option<DVec2>,
    armed: bool,
    /// The command the vehicle is executing for the mission, if any.
    seq: Option<u32>,
    /// The flight controller flies (its failsafe): the points of its own
    /// route still to fly.
    autonomous: Option<VecDeque<DVec2>>,
    fc: Fc,
    fc_gen: u32,
    /// What the mission last heard of the flight controller's mode.
    fc_reported: Option<(guard_core::mission::AutopilotMode, bool)>,
    /// Battery failsafe levels taken in this flight (1 critical, 2 emergency).
    bat_level: u8,
    /// Put down away from the pad by the flight controller.
    put_down: bool,
    last_settle: Timestamp,
    pack: Pack,
    charger: Charger,
    charger_gen: u32,
    charger_ticking: bool,
    contact_mohm: Option<f64>,
    deterrent: bool,
    detector_on: bool,
    // Faults.
    link_up: bool,
    link_gen: u32,
    gps_degraded: bool,
    gps_lost: bool,
    gps_gen: u32,
    detector_broken: bool,
    contact_fault: bool,
    tag_hidden: bool,
    /// On the ground at the safe spot beside the dock (a diverted landing).
    beside_dock: bool,
    reject_commands: bool,
    // Bookkeeping.
    tick_gen: u32,
    fp_gen: u32,
    /// Invalidates a pending [`Ev::ClutterNear`] when the motion changes.
    clutter_gen: u32,
    /// Frames are being drawn for the clutter near its view.
    clutter_frames: bool,
    /// Frames since the last one with a false positive in them.
    quiet_frames: u32,
    reserve_hit: bool,
    depleted_hit: bool,
    frames: u64,
    gps: Rand,
    sensing: Rand,
    dock_rng: Rand,
    /// The latest frame handed to the mission (for a station to show).
    last_frame: Option<Frame>,
    /// The time of the latest recorded call (for [`World::take_records`]).
    record_time: Timestamp,
}

/// The world.
pub struct World<'a> {
    farm: &'a Farm,
    sc: &'a Scenario,
    cfg: RunConfig,
    now: Timestamp,
    end: Timestamp,
    queue: BinaryHeap<Reverse<(Timestamp, u64, Ev)>>,
    seq: u64,
    drones: Vec<Drone>,
    terrain: Terrain,
    clutter: Clutter,
    /// An aircraft the world does not fly, told where it is.
    visitor: Option<visitor::Visitor>,
    herds: Vec<Herd>,
    visits: Vec<Visit>,
    visits_rng: Rand,
    behaviour_rng: Rand,
    weather: WeatherSource,
    /// The latest hour's mean wind, m/s (what a landing flies in).
    wind_mps: f64,
    log: EventLog,
    nights: Vec<NightStats>,
    night: Option<(Date, Timestamp, Timestamp)>,
    incursions: Vec<Incursion>,
    sense_on: bool,
    /// Whether the latest confirmed track had no deer near it.
    last_confirmation_false: bool,
    trace: Option<Trace>,
    tracing: bool,
    time_to_deter: Vec<f64>,
    min_soc: f64,
    energy_kj: f64,
    stalled: Option<String>,
    season: ((u32, u32), (u32, u32)),
    deer_buf: Vec<DVec2>,
    camera_tap: Option<CameraTap<'a>>,
    camera_detector: Option<CameraDetector<'a>>,
    /// The time of the latest step and the steps taken at it (a stalled
    /// run is a bug; it ends the run with a reason).
    stall: (Timestamp, u64),
    /// The ledger an external policy reads, kept current before every
    /// call into a mission ([`World::with_external_policy`]).
    ledger: Option<Rc<RefCell<Ledger>>>,
}

/// What one step of the run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Done,
    /// The next event is after the limit asked for.
    Later,
    Ended,
}

fn key(a: DVec2, b: DVec2) -> [u64; 4] {
    [a.x.to_bits(), a.y.to_bits(), b.x.to_bits(), b.y.to_bits()]
}

/// The scenario's seeded weather; a weather table is loaded with
/// [`World::with_weather_table`].
fn seeded_weather(sc: &Scenario, cfg: &RunConfig) -> Result<WeatherSource, String> {
    if sc.weather.csv.is_some() {
        return Err("weather.csv must be loaded with World::with_weather_table".into());
    }
    Ok(WeatherSource::Seeded {
        m: sc.weather.clone(),
        rng: Rand::new(cfg.seed, Stream::Weather.id(0)),
        wind: sc.weather.wind_mean_mps,
        raining: false,
    })
}

impl<'a> World<'a> {
    /// A world for `farm` flying `plan` (ignored without drones).
    pub fn new(
        farm: &'a Farm,
        plan: &Plan,
        sc: &'a Scenario,
        cfg: RunConfig,
    ) -> Result<World<'a>, String> {
        let weather = seeded_weather(sc, &cfg)?;
        World::build(farm, Some(plan), sc, cfg, weather)
    }

    /// A world for `farm` with no drones of its own (its deer, weather and
    /// clutter, for a visitor to fly in: a hardware-in-the-loop twin).
    pub fn without_drones(
        farm: &'a Farm,
        sc: &'a Scenario,
        mut cfg: RunConfig,
    ) -> Result<World<'a>, String> {
        cfg.with_drones = false;
        let weather = seeded_weather(sc, &cfg)?;
        World::build(farm, None, sc, cfg, weather)
    }

    /// Calls `tap` with every camera frame the sensing model takes (what
    /// the camera sees, for rendering). Observing never changes the run.
    pub fn on_camera_frame(mut self, tap: impl FnMut(&CameraMoment) + 'a) -> Self {
        self.camera_tap = Some(Box::new(tap));
        self
    }

    /// Hands every drone's decisions to `policy` in place of the
    /// scenario's, telling it the run's ledger at each one. The mission's
    /// shield still has the last word.
    pub fn with_external_policy(mut self, policy: Rc<RefCell<dyn ExternalPolicy>>) -> Self {
        let ledger = Rc::new(RefCell::new(Ledger::default()));
        for (drone, d) in self.drones.iter_mut().enumerate() {
            *d.mission.policy_mut() = TwinPolicy::External {
                drone,
                policy: policy.clone(),
                ledger: ledger.clone(),
            };
        }
        self.ledger = Some(ledger);
        self.refresh_ledger();
        self
    }

    /// What the run has cost and achieved so far (herds still in the
    /// field counted to now).
    pub fn ledger(&self) -> Ledger {
        let now = self.now;
        let open: f64 = self
            .herds
            .iter()
            .filter_map(|h| {
                h.incursion_start
                    .map(|s| now.since(s).as_secs_f64() / 60.0 * f64::from(h.size))
            })
            .sum();
        let deer_minutes = self.nights.iter().map(|n| n.deer_minutes).sum::<f64>() + open;
        Ledger {
            now_s: now.as_secs_f64(),
            deer_minutes,
            damage_kg: deer_minutes * self.sc.deer.damage_kg_per_deer_min,
            energy_kj: self.energy_kj,
            flight_s: self.nights.iter().map(|n| n.flight_s).sum(),
            landings: self.nights.iter().map(|n| n.landings).sum(),
            deterrence_flights: self.nights.iter().map(|n| n.deterrence_flights).sum(),
            violations: self.nights.iter().map(|n| n.violations.total()).sum(),
        }
    }

    /// Every mission's decisions asked of its policy, and the choices the
    /// shield overrode, summed over the drones.
    pub fn policy_counts(&self) -> (u64, u64) {
        self.drones.iter().fold((0, 0), |(asked, over), d| {
            let (a, o) = d.mission.policy_counts();
            (asked + a, over + o)
        })
    }

    fn refresh_ledger(&mut self) {
        if self.ledger.is_some() {
            let now = self.ledger();
            if let Some(l) = &self.ledger {
                *l.borrow_mut() = now;
            }
        }
    }

    /// Puts `detect` in place of the sensing table: every sensing frame
    /// (with deer in the field) and every frame the table would have given
    /// a false positive (with none) goes to it as a [`CameraMoment`], and
    /// the mission gets what it finds. The run is then as deterministic as
    /// `detect` is.
    pub fn with_camera_detector(
        mut self,
        detect: impl FnMut(&CameraMoment) -> Vec<guard_core::vision::Detection> + 'a,
    ) -> Self {
        self.camera_detector = Some(Box::new(detect));
        self
    }

    /// A world whose weather comes from a table.
    pub fn with_weather_table(
        farm: &'a Farm,
        plan: &Plan,
        sc: &'a Scenario,
        cfg: RunConfig,
        table: Vec<(Timestamp, guard_core::mission::Weather)>,
    ) -> Result<World<'a>, String> {
        World::build(farm, Some(plan), sc, cfg, WeatherSource::Table(table))
    }

    fn build(
        farm: &'a Farm,
        plan: Option<&Plan>,
        sc: &'a Scenario,
        cfg: RunConfig,
        weather: WeatherSource,
    ) -> Result<World<'a>, String> {
        if cfg.to < cfg.from {
            return Err(format!(
                "the season ends ({}) before it starts ({})",
                cfg.to, cfg.from
            ));
        }
        let start = Timestamp::from_date(cfg.from);
        let end = Timestamp::from_date(cfg.to.succ().succ());
        let mut drones = Vec::new();
        if let Some(plan) = plan.filter(|_| cfg.with_drones) {
            for i in 0..plan.drones.len() {
                let a = Assignment::from_plan(plan, farm, i).ok_or_else(|| {
                    format!("drone {} of the plan has no station on the farm", i + 1)
                })?;
                let policy = TwinPolicy::from_spec(&sc.policy)?;
                let mut mission = Mission::with_policy(farm, a.clone(), sc.mission.clone(), policy)
                    .map_err(|e| e.to_string())?;
                mission.record(cfg.record_missions);
                let airspace = Airspace::new(farm, a.altitude_m, a.clearance, a.boundary_margin_m);
                let k = i as u64;
                let mut batt = Rand::new(cfg.seed, Stream::Battery.id(k));
                drones.push(Drone {
                    mission,
                    station: a.station_m,
                    altitude_m: a.altitude_m,
                    airspace,
                    rtl_airspace: Airspace::new(
                        farm,
                        a.altitude_m.max(sc.px4.rtl_return_alt),
                        a.clearance,
                        a.boundary_margin_m,
                    ),
                    seg_cache: BTreeMap::new(),
                    pos: DVec3::new(a.station_m.x, a.station_m.y, 0.0),
                    motion: VMotion::Ground,
                    motion_gen: 0,
                    last_dir: None,
                    armed: false,
                    seq: None,
                    autonomous: None,
                    fc: Fc::GROUND,
                    fc_gen: 0,
                    fc_reported: None,
                    bat_level: 0,
                    put_down: false,
                    last_settle: start,
                    pack: Pack::new(&sc.battery, &mut batt),
                    charger: Charger::default(),
                    charger_gen: 0,
                    charger_ticking: false,
                    contact_mohm: Some(sc.dock.contact_mohm_mean),
                    deterrent: false,
                    detector_on: false,
                    link_up: true,
                    link_gen: 0,
                    gps_degraded: false,
                    gps_lost: false,
                    gps_gen: 0,
                    detector_broken: false,
                    contact_fault: false,
                    tag_hidden: false,
                    beside_dock: false,
                    reject_commands: false,
                    tick_gen: 0,
                    fp_gen: 0,
                    clutter_gen: 0,
                    clutter_frames: false,
                    quiet_frames: 0,
                    reserve_hit: false,
                    depleted_hit: false,
                    frames: 0,
                    gps: Rand::new(cfg.seed, Stream::Gps.id(k)),
                    sensing: Rand::new(cfg.seed, Stream::Sensing.id(k)),
                    dock_rng: Rand::new(cfg.seed, Stream::Dock.id(k)),
                    last_frame: None,
                    record_time: start,
                });
            }
        }
        let mut visits_rng = Rand::new(cfg.seed, Stream::DeerVisits.id(0));
        let sizes = deer::draw_herd_sizes(&sc.deer, &mut visits_rng);
        let herds = sizes
            .into_iter()
            .map(|size| Herd {
                size,
                scares: 0,
                motion: Motion::Away,
                generation: 0,
                incursion_start: None,
                incursion: 0,
                graze_left_s: 0.0,
                last_check: Timestamp(i64::MIN / 2),
                fleeing: false,
            })
            .collect();
        let planting = parse_month_day(&sc.deer.planting).unwrap_or((4, 15));
        let harvest = parse_month_day(&sc.deer.harvest).unwrap_or((10, 31));
        let terrain = Terrain::new(farm);
        let clutter = Clutter::new(farm, &terrain, sc, cfg.seed);
        let mut w = World {
            farm,
            sc,
            now: start,
            end,
            queue: BinaryHeap::new(),
            seq: 0,
            drones,
            terrain,
            clutter,
            visitor: None,
            herds,
            visits: Vec::new(),
            visits_rng,
            behaviour_rng: Rand::new(cfg.seed, Stream::DeerBehaviour.id(0)),
            weather,
            wind_mps: sc.weather.wind_mean_mps,
            log: EventLog::new(cfg.keep_log),
            nights: Vec::new(),
            night: None,
            incursions: Vec::new(),
            sense_on: false,
            last_confirmation_false: false,
            trace: None,
            tracing: false,
            time_to_deter: Vec::new(),
            min_soc: 1.0,
            energy_kj: 0.0,
            stalled: None,
            season: (planting, harvest),
            deer_buf: Vec::new(),
            camera_tap: None,
            camera_detector: None,
            stall: (Timestamp(i64::MIN), 0),
            ledger: None,
            cfg,
        };
        // Local solar noon, near enough: 12:00 minus the longitude's hours.
        let noon = Timestamp::from_date(w.cfg.from)
            + Duration::from_secs_f64((12.0 - farm.frame.origin.lon_deg / 15.0) * 3600.0);
        w.push(noon, Ev::Noon(w.cfg.from.days_since_epoch()));
        w.push(start, Ev::Weather);
        for d in 0..w.drones.len() {
            let b = w.battery_status(d);
            w.deliver(d, Input::Battery(b));
        }
        Ok(w)
    }

    fn push(&mut self, t: Timestamp, e: Ev) {
        self.seq += 1;
        self.queue.push(Reverse((t, self.seq, e)));
    }

    /// Run to the end.
    pub fn run(self) -> Outcome {
        self.run_with(&mut |_| {})
    }

    /// Run to the end, calling `progress` with the nights begun so far.
    pub fn run_with(mut self, progress: &mut dyn FnMut(usize)) -> Outcome {
        let mut reported = 0;
        loop {
            if self.nights.len() != reported {
                reported = self.nights.len();
                progress(reported);
            }
            if self.step(self.end) != Step::Done {
                break;
            }
        }
        self.finish()
    }

    /// Runs everything due up to `t` (virtual time), for a driver that
    /// paces the run (a ground station's twin). Returns false once the run
    /// has ended; running in pieces gives the same run as [`World::run`].
    pub fn run_until(&mut self, t: Timestamp) -> bool {
        let limit = t.min(self.end);
        loop {
            match self.step(limit) {
                Step::Done => {}
                Step::Later => {
                    // Nothing until after `limit`: the world's clock stands
                    // there (an operator's request is heard then).
                    self.now = self.now.max(limit);
                    return t < self.end;
                }
                Step::Ended => return false,
            }
        }
    }

    /// The world's time.
    pub fn now(&self) -> Timestamp {
        self.now
    }

    /// The patrol window of the night under way or next, once its noon
    /// has passed.
    pub fn patrol_window(&self) -> Option<(Timestamp, Timestamp)> {
        self.night.map(|(_, dusk, dawn)| (dusk, dawn))
    }

    /// An operator's request to drone `drone` (from 1), delivered now:
    /// `OperatorStop`, `OperatorPause` or `OperatorResume`, nothing else.
    pub fn operator(&mut self, drone: usize, input: Input) -> Result<(), String> {
        if !matches!(
            input,
            Input::OperatorStop | Input::OperatorPause | Input::OperatorResume
        ) {
            return Err(format!("{input:?} is not an operator's request"));
        }
        if drone == 0 || drone > self.drones.len() {
            return Err(format!(
                "no drone {drone}: this world has {}",
                self.drones.len()
            ));
        }
        self.deliver(drone - 1, input);
        Ok(())
    }

    /// What the missions recorded since the last call, as (drone from 1,
    /// time, record): an output is stamped with the time of the call before
    /// it.
    pub fn take_records(&mut self) -> Vec<(usize, Timestamp, guard_core::mission::record::Record)> {
        use guard_core::mission::record::Record;
        let mut out = Vec::new();
        for (k, d) in self.drones.iter_mut().enumerate() {
            while let Some(r) = d.mission.poll_record() {
                if let Record::Call(c) = &r {
                    d.record_time = c.time();
                }
                out.push((k + 1, d.record_time, r));
            }
        }
        out
    }

    /// The event log's lines written since the last call (the log must
    /// be kept: `RunConfig::keep_log`).
    pub fn take_log(&mut self) -> Vec<u8> {
        self.log.take_kept()
    }

    /// What a ground station shows now.
    pub fn view(&self) -> Snapshot {
        let now = self.now;
        let mut deer = Vec::new();
        let mut buf = Vec::new();
        for h in &self.herds {
            h.deer(now, &mut buf);
            deer.extend(buf.iter().map(|p| p.to_array()));
        }
        Snapshot {
            time: now,
            window: self.patrol_window(),
            drones: (0..self.drones.len())
                .map(|d| {
                    let dr = &self.drones[d];
                    DroneSnapshot {
                        mission: dr.mission.view(),
                        position_m: self.position(d, now).to_array(),
                        armed: dr.armed,
                        deterrent: dr.deterrent,
                        charging: dr.charger.active(),
                        last_frame: dr.last_frame.clone(),
                    }
                })
                .collect(),
            deer_truth: deer,
        }
    }

    /// The outcome so far, ending the run (after [`World::run_until`]).
    pub fn into_outcome(self) -> Outcome {
        self.finish()
    }

    /// One event, if one is due at or before `limit`.
    fn step(&mut self, limit: Timestamp) -> Step {
        if self.now == self.stall.0 {
            self.stall.1 += 1;
            if self.stall.1 == 1_000_000 {
                let status: Vec<_> = self
                    .drones
                    .iter()
                    .map(|d| d.mission.flight_status())
                    .collect();
                self.stalled = Some(format!(
                    "the simulation stalled at t = {} us (no time passed in a million steps; drones {status:?})",
                    self.now.0
                ));
                return Step::Ended;
            }
        } else {
            self.stall = (self.now, 0);
        }
        let tq = self.queue.peek().map(|Reverse((t, _, _))| *t);
        let tm = self
            .drones
            .iter()
            .enumerate()
            .filter_map(|(k, d)| d.mission.poll_timeout().map(|t| (t, k)))
            .min();
        match (tq, tm) {
            (_, Some((t, k))) if tq.is_none_or(|q| t <= q) => {
                if t > limit {
                    return if t > self.end {
                        Step::Ended
                    } else {
                        Step::Later
                    };
                }
                self.now = self.now.max(t);
                let now = self.now;
                self.refresh_ledger();
                self.drones[k].mission.handle_timeout(now);
                self.drain(k);
                Step::Done
            }
            (Some(t), _) => {
                if t > limit {
                    return if t > self.end {
                        Step::Ended
                    } else {
                        Step::Later
                    };
                }
                let Some(Reverse((t, _, e))) = self.queue.pop() else {
                    return Step::Ended;
                };
                self.now = self.now.max(t);
                self.handle(e);
                Step::Done
            }
            _ => Step::Ended,
        }
    }

    fn finish(mut self) -> Outcome {
        // Close incursions still open.
        let now = self.now;
        for h in 0..self.herds.len() {
            if self.herds[h].in_field() {
                self.close_incursion(h, now);
            }
        }
        let cycles = self
            .drones
            .iter()
            .map(|d| d.mission.charge().cycles())
            .collect();
        let lines = self.log.lines();
        let policy_counts = self.policy_counts();
        let (hash, log) = self.log.finish();
        Outcome {
            clutter: self.clutter.summary(),
            nights: self.nights,
            incursions: self.incursions,
            log_sha256: hash,
            log,
            log_lines: lines,
            trace: self.trace,
            time_to_deter_s: self.time_to_deter,
            charge_cycles: cycles,
            min_in_flight_soc: self.min_soc,
            energy_kj: self.energy_kj,
            stalled: self.stalled,
            policy_counts,
        }
    }

    // ----- delivery to the mission ------------------------------------------

    fn deliver(&mut self, d: usize, input: Input) {
        let now = self.now;
        self.refresh_ledger();
        self.drones[d].mission.handle_input(now, input);
        self.drain(d);
    }

    /// A detector frame to the mission; one with boxes is also kept for
    /// [`World::view`].
    fn deliver_frame(&mut self, d: usize, f: Frame) {
        if !f.detections.is_empty() {
            self.drones[d].last_frame = Some(f.clone());
        }
        self.deliver(d, Input::Frame(f));
    }

    fn drain(&mut self, d: usize) {
        loop {
            let mut progressed = false;
            while let Some(e) = self.drones[d].mission.poll_event() {
                progressed = true;
                self.on_mission_event(&e);
                self.log.mission(self.now, d + 1, &e);
            }
            if let Some(c) = self.drones[d].mission.poll_command() {
                progressed = true;
                self.execute(d, c);
            }
            if !progressed {
                break;
            }
        }
    }

    fn night_mut(&mut self) -> Option<&mut NightStats> {
        self.nights.last_mut()
    }

    fn on_mission_event(&mut self, e: &Event) {
        match e {
            Event::LapComplete { .. } => {
                if let Some(n) = self.night_mut() {
                    n.laps += 1;
                }
            }
            Event::DeterrenceStarted { .. } => {
                // The mission answers a confirmation at once: the latest
                // one is this flight's.
                let at_no_deer = self.last_confirmation_false;
                if let Some(n) = self.night_mut() {
                    n.deterrence_flights += 1;
                    n.false_deterrence_flights += u32::from(at_no_deer);
                }
            }
            Event::Landed { attempt } => {
                if let Some(n) = self.night_mut() {
                    n.landings += 1;
                    if *attempt > 1 {
                        n.landing_retries += 1;
                    }
                }
            }
            Event::Takeover { .. } => {
                if let Some(n) = self.night_mut() {
                    n.takeovers += 1;
                }
            }
            Event::LandedAway { .. } => {
                if let Some(n) = self.night_mut() {
                    n.landed_away += 1;
                }
            }
            Event::NoGo { reason } if reason.starts_with("weather") => {
                if let Some(n) = self.night_mut() {
                    n.weather_no_go = true;
                }
            }
            Event::DeterrenceDeclined {
                reason: guard_core::mission::Declined::KnownClutter,
                ..
            } if !self.last_confirmation_false => {
                // Deer on a place learned as clutter: the map's cost.
                if let Some(n) = self.night_mut() {
                    n.deer_declined_as_clutter += 1;
                }
            }
            Event::DeerConfirmed { position_m, .. } => {
                let p = DVec2::new(position_m[0], position_m[1]);
                let now = self.now;
                let best = self
                    .herds
                    .iter()
                    .enumerate()
                    .filter_map(|(k, h)| h.position(now).map(|q| (q.distance(p), k)))
                    .filter(|(dist, _)| *dist < 25.0)
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                self.last_confirmation_false = best.is_none();
                if let Some((_, k)) = best {
                    let inc = self.herds[k].incursion;
                    if let Some(i) = self.incursions.get_mut(inc)
                        && !i.detected
                    {
                        i.detected = true;
                        if let Some(n) = self.nights.last_mut() {
                            n.deer_detected += 1;
                        }
                    }
                } else if let Some(n) = self.night_mut() {
                    n.false_confirmations += 1;
                }
            }
            _ => {}
        }
    }

    fn handle(&mut self, e: Ev) {
        match e {
            Ev::Noon(day) => self.noon(day),
            Ev::Dawn(idx) => self.dawn(idx),
            Ev::Weather => {
                let now = self.now;
                let w = self.weather.next(now);
                self.wind_mps = w.wind_mps;
                if let Some(n) = self.nights.last_mut() {
                    n.max_wind_mps = n.max_wind_mps.max(w.wind_mps);
                }
                for d in 0..self.drones.len() {
                    self.deliver(d, Input::Weather(w));
                }
                self.push(now + Duration::from_secs(3600), Ev::Weather);
            }
            Ev::Visit(k) => {
                let v = self.visits[k].clone();
                self.start_visit(v);
            }
            Ev::HerdStep(h, g) => self.herd_step(h, g),
            Ev::Arrive(d, g) => self.arrive(d, g),
            Ev::Tick(d, g) => {
                if self.drones[d].tick_gen != g || self.drones[d].motion == VMotion::Ground {
                    return;
                }
                self.settle(d);
                if self.drones[d].link_up {
                    let b = self.battery_status(d);
                    self.deliver(d, Input::Battery(b));
                    if self.detector_working(d) {
                        let f = self.drones[d].frames;
                        self.deliver(d, Input::DetectorAlive { frames: f });
                    }
                }
                let t = self.now + Duration::from_secs_f64(self.sc.vehicle.telemetry_period_s);
                self.push(t, Ev::Tick(d, g));
            }
            Ev::ChargerTick(d, g) => {
                if self.drones[d].charger_gen != g {
                    return;
                }
                self.settle(d);
                if !self.drones[d].charger.active() {
                    self.drones[d].charger_ticking = false;
                } else {
                    let t = self.now + Duration::from_secs_f64(self.sc.battery.charger_tick_s);
                    self.push(t, Ev::ChargerTick(d, g));
                }
                self.report_dock(d);
            }
            Ev::Sense => self.sense(),
            Ev::ClutterNear(d, g) => self.clutter_near(d, g),
            Ev::FalsePositive(d, g) => {
                if self.drones[d].fp_gen != g {
                    return;
                }
                let herds_in = self.herds.iter().any(|h| h.in_field());
                if !herds_in && self.detector_working(d) {
                    let (cam, pose) = self.camera(d);
                    let now = self.now;
                    let detections = match &mut self.camera_detector {
                        // A closed loop: an empty frame for the real detector.
                        Some(detect) => {
                            let (dusk, dawn) = self.night.map_or((now, now), |n| (n.1, n.2));
                            let light = sensing::light(&self.sc.sensing, now, dusk, dawn);
                            detect(&CameraMoment::empty(now, d, &cam, pose, light))
                        }
                        None => vec![sensing::false_positive(&cam, &mut self.drones[d].sensing)],
                    };
                    self.drones[d].frames += 1;
                    self.deliver_frame(
                        d,
                        Frame {
                            taken_at: now,
                            camera: pose,
                            detections,
                        },
                    );
                }
                self.schedule_fp(d, g);
            }
            Ev::FaultStart(k) => self.fault(k, true),
            Ev::FaultEnd(k) => self.fault(k, false),
            Ev::OffboardLost(d, g) => self.offboard_lost(d, g),
            Ev::FcDelayed(d, g, what) => self.fc_delayed(d, g, what),
            Ev::PositionLost(d, g) => self.position_lost(d, g),
            Ev::BatteryFailsafe(d) => self.battery_failsafe(d),
        }
    }
}
