//! The discrete-event world: an event queue of (time, seq, event) that
//! drives the farm, each drone's vehicle, pack, charger and dock, the deer,
//! sensing, weather and injected faults, and feeds one `Mission` per drone
//! through exactly its public API. It also referees: every flown segment is
//! checked against the geofence and obstacle clearance, the pack against the
//! reserve and depletion, and the pad at every dawn.

use crate::battery::Pack;
use crate::charger::Charger;
use crate::deer::{self, Herd, Motion, Terrain, Visit};
use crate::log::{EventLog, WorldEvent};
use crate::report::{Incursion, NightStats, Trace};
use crate::rng::{Rand, Stream};
use crate::scenario::{FaultKind, Scenario, parse_month_day};
use crate::sensing;
use crate::weather::WeatherSource;
use glam::{DVec2, DVec3};
use guard_core::camera::{Camera, CameraPose};
use guard_core::farm::Farm;
use guard_core::mission::{
    Assignment, BatteryStatus, ChargerState, Command, DockStatus, Event, Frame, GpsStatus, Input,
    LandedState, Mission, Telemetry,
};
use guard_core::plan::Plan;
use guard_core::plan::airspace::{Airspace, Conflict};
use guard_core::plan::routes::Routes;
use guard_core::sun;
use guard_core::time::{Date, Duration, Timestamp};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, VecDeque};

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
    FaultStart(usize),
    FaultEnd(usize),
    Failsafe(usize, u32),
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
    mission: Mission,
    station: DVec2,
    altitude_m: f64,
    airspace: Airspace,
    routes: Routes,
    seg_cache: BTreeMap<[u64; 4], Option<Conflict>>,
    pos: DVec3,
    motion: VMotion,
    motion_gen: u32,
    last_dir: Option<DVec2>,
    armed: bool,
    /// The command the vehicle is executing for the mission, if any.
    seq: Option<u32>,
    /// Landing in progress is the vehicle's own (failsafe).
    autonomous: Option<VecDeque<DVec2>>,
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
    detector_broken: bool,
    contact_fault: bool,
    reject_commands: bool,
    // Bookkeeping.
    tick_gen: u32,
    fp_gen: u32,
    reserve_hit: bool,
    depleted_hit: bool,
    frames: u64,
    gps: Rand,
    sensing: Rand,
    dock_rng: Rand,
}

/// The outcome of a run.
pub struct Outcome {
    /// One row a night.
    pub nights: Vec<NightStats>,
    /// Every incursion.
    pub incursions: Vec<Incursion>,
    /// SHA-256 of the event log.
    pub log_sha256: String,
    /// The log's text, when kept.
    pub log: Option<Vec<u8>>,
    /// Lines in the log.
    pub log_lines: u64,
    /// The trace night's details, when asked for.
    pub trace: Option<Trace>,
    /// Time-to-deter samples, seconds.
    pub time_to_deter_s: Vec<f64>,
    /// Equivalent full charge cycles per drone.
    pub charge_cycles: Vec<f64>,
    /// Least in-flight state of charge seen, 0..1.
    pub min_in_flight_soc: f64,
    /// Energy drawn in flight, kJ, all drones.
    pub energy_kj: f64,
    /// Why the run stopped early, if it did (a bug guard: never expected).
    pub stalled: Option<String>,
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
    herds: Vec<Herd>,
    visits: Vec<Visit>,
    visits_rng: Rand,
    behaviour_rng: Rand,
    weather: WeatherSource,
    log: EventLog,
    nights: Vec<NightStats>,
    night: Option<(Date, Timestamp, Timestamp)>,
    incursions: Vec<Incursion>,
    sense_on: bool,
    trace: Option<Trace>,
    tracing: bool,
    time_to_deter: Vec<f64>,
    min_soc: f64,
    energy_kj: f64,
    stalled: Option<String>,
    season: ((u32, u32), (u32, u32)),
    deer_buf: Vec<DVec2>,
}

fn key(a: DVec2, b: DVec2) -> [u64; 4] {
    [a.x.to_bits(), a.y.to_bits(), b.x.to_bits(), b.y.to_bits()]
}

impl<'a> World<'a> {
    /// A world for `farm` flying `plan` (ignored without drones).
    pub fn new(
        farm: &'a Farm,
        plan: &Plan,
        sc: &'a Scenario,
        cfg: RunConfig,
    ) -> Result<World<'a>, String> {
        if cfg.to < cfg.from {
            return Err(format!(
                "the season ends ({}) before it starts ({})",
                cfg.to, cfg.from
            ));
        }
        let weather = match &sc.weather.csv {
            Some(_) => {
                return Err("weather.csv must be loaded with World::with_weather_table".into());
            }
            None => WeatherSource::Seeded {
                m: sc.weather.clone(),
                rng: Rand::new(cfg.seed, Stream::Weather, 0),
                wind: sc.weather.wind_mean_mps,
                raining: false,
            },
        };
        World::build(farm, plan, sc, cfg, weather)
    }

    /// A world whose weather comes from a table.
    pub fn with_weather_table(
        farm: &'a Farm,
        plan: &Plan,
        sc: &'a Scenario,
        cfg: RunConfig,
        table: Vec<(Timestamp, guard_core::mission::Weather)>,
    ) -> Result<World<'a>, String> {
        World::build(farm, plan, sc, cfg, WeatherSource::Table(table))
    }

    fn build(
        farm: &'a Farm,
        plan: &Plan,
        sc: &'a Scenario,
        cfg: RunConfig,
        weather: WeatherSource,
    ) -> Result<World<'a>, String> {
        let start = Timestamp::from_date(cfg.from);
        let end = Timestamp::from_date(cfg.to.succ().succ());
        let mut drones = Vec::new();
        if cfg.with_drones {
            for i in 0..plan.drones.len() {
                let a = Assignment::from_plan(plan, farm, i).ok_or_else(|| {
                    format!("drone {} of the plan has no station on the farm", i + 1)
                })?;
                let mission =
                    Mission::new(farm, a.clone(), sc.mission.clone()).map_err(|e| e.to_string())?;
                let airspace = Airspace::new(farm, a.altitude_m, a.clearance, a.boundary_margin_m);
                let routes = Routes::new(
                    Airspace::new(farm, a.altitude_m, a.clearance, a.boundary_margin_m),
                    vec![a.station_m],
                );
                let k = i as u64;
                let mut batt = Rand::new(cfg.seed, Stream::Battery, k);
                drones.push(Drone {
                    mission,
                    station: a.station_m,
                    altitude_m: a.altitude_m,
                    airspace,
                    routes,
                    seg_cache: BTreeMap::new(),
                    pos: DVec3::new(a.station_m.x, a.station_m.y, 0.0),
                    motion: VMotion::Ground,
                    motion_gen: 0,
                    last_dir: None,
                    armed: false,
                    seq: None,
                    autonomous: None,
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
                    detector_broken: false,
                    contact_fault: false,
                    reject_commands: false,
                    tick_gen: 0,
                    fp_gen: 0,
                    reserve_hit: false,
                    depleted_hit: false,
                    frames: 0,
                    gps: Rand::new(cfg.seed, Stream::Gps, k),
                    sensing: Rand::new(cfg.seed, Stream::Sensing, k),
                    dock_rng: Rand::new(cfg.seed, Stream::Dock, k),
                });
            }
        }
        let mut visits_rng = Rand::new(cfg.seed, Stream::DeerVisits, 0);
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
        let mut w = World {
            farm,
            sc,
            now: start,
            end,
            queue: BinaryHeap::new(),
            seq: 0,
            drones,
            terrain: Terrain::new(farm),
            herds,
            visits: Vec::new(),
            visits_rng,
            behaviour_rng: Rand::new(cfg.seed, Stream::DeerBehaviour, 0),
            weather,
            log: EventLog::new(cfg.keep_log),
            nights: Vec::new(),
            night: None,
            incursions: Vec::new(),
            sense_on: false,
            trace: None,
            tracing: false,
            time_to_deter: Vec::new(),
            min_soc: 1.0,
            energy_kj: 0.0,
            stalled: None,
            season: (planting, harvest),
            deer_buf: Vec::new(),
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
        let mut same = 0u64;
        let mut last_t = self.now;
        loop {
            if self.now == last_t {
                same += 1;
                if same == 1_000_000 {
                    let status: Vec<_> = self
                        .drones
                        .iter()
                        .map(|d| d.mission.flight_status())
                        .collect();
                    self.stalled = Some(format!(
                        "the simulation stalled at t = {} us (no time passed in a million steps; drones {status:?})",
                        self.now.0
                    ));
                    break;
                }
            } else {
                same = 0;
                last_t = self.now;
            }
            if self.nights.len() != reported {
                reported = self.nights.len();
                progress(reported);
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
                    if t > self.end {
                        break;
                    }
                    self.now = self.now.max(t);
                    let now = self.now;
                    self.drones[k].mission.handle_timeout(now);
                    self.drain(k);
                }
                (Some(t), _) => {
                    if t > self.end {
                        break;
                    }
                    let Some(Reverse((t, _, e))) = self.queue.pop() else {
                        break;
                    };
                    self.now = self.now.max(t);
                    self.handle(e);
                }
                _ => break,
            }
        }
        self.finish()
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
        let (hash, log) = self.log.finish();
        Outcome {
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
        }
    }

    // ----- delivery to the mission ------------------------------------------

    fn deliver(&mut self, d: usize, input: Input) {
        let now = self.now;
        self.drones[d].mission.handle_input(now, input);
        self.drain(d);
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
                if let Some(n) = self.night_mut() {
                    n.deterrence_flights += 1;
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
            Event::NoGo { reason } if reason.starts_with("weather") => {
                if let Some(n) = self.night_mut() {
                    n.weather_no_go = true;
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

    // ----- the vehicle ---------------------------------------------------------

    fn position(&self, d: usize, t: Timestamp) -> DVec3 {
        let dr = &self.drones[d];
        match dr.motion {
            VMotion::Cruise { from, to, t0, t1 } => {
                let f = (t.since(t0).0 as f64 / t1.since(t0).0.max(1) as f64).clamp(0.0, 1.0);
                from + (to - from) * f
            }
            VMotion::Vertical {
                from_z,
                to_z,
                t0,
                t1,
            } => {
                let f = (t.since(t0).0 as f64 / t1.since(t0).0.max(1) as f64).clamp(0.0, 1.0);
                DVec3::new(dr.pos.x, dr.pos.y, from_z + (to_z - from_z) * f)
            }
            _ => dr.pos,
        }
    }

    /// Integrate energy, heat and charge up to now.
    fn settle(&mut self, d: usize) {
        let now = self.now;
        let pos = self.position(d, now);
        let v = &self.sc.vehicle;
        let dr = &mut self.drones[d];
        let dt = now.since(dr.last_settle).as_secs_f64();
        dr.last_settle = now;
        if dt <= 0.0 {
            return;
        }
        match dr.motion {
            VMotion::Ground => {
                if dr.charger.active() {
                    let r = dr.contact_mohm.unwrap_or(0.0);
                    dr.charger.step(&mut dr.pack, r, dt);
                } else {
                    dr.pack.rest(dt);
                }
            }
            VMotion::Cruise { .. } => {
                let moved = pos.truncate().distance(dr.pos.truncate());
                dr.pack.draw(v.kj_per_m * moved, dt);
                self.energy_kj += v.kj_per_m * moved;
            }
            VMotion::Hover | VMotion::Vertical { .. } => {
                dr.pack.draw(v.hover_kw * dt, dt);
                self.energy_kj += v.hover_kw * dt;
            }
        }
        if dr.motion != VMotion::Ground {
            dr.pos = pos;
            if let Some(n) = self.nights.last_mut() {
                n.flight_s += dt;
            }
            self.check_pack(d);
        }
        if self.tracing {
            let dr = &self.drones[d];
            if let Some(tr) = &mut self.trace
                && d == 0
            {
                tr.battery.push((
                    now.as_secs_f64(),
                    dr.pack.soc_min(),
                    dr.pack.temperature_c,
                    dr.motion != VMotion::Ground,
                ));
            }
        }
    }

    fn check_pack(&mut self, d: usize) {
        let reserve = self.sc.mission.charge.reserve_fraction;
        let soc = self.drones[d].pack.soc_min();
        self.min_soc = self.min_soc.min(soc);
        if let Some(n) = self.nights.last_mut() {
            n.min_soc = n.min_soc.min(soc);
        }
        if soc < reserve && !self.drones[d].reserve_hit {
            self.drones[d].reserve_hit = true;
            self.violation(
                d,
                "reserve",
                format!(
                    "state of charge {:.1} % in flight, reserve {:.0} %",
                    soc * 100.0,
                    reserve * 100.0
                ),
            );
        }
        if soc <= 0.0 && !self.drones[d].depleted_hit {
            self.drones[d].depleted_hit = true;
            self.violation(d, "depleted_battery", "a cell reached 0 % in flight".into());
        }
    }

    fn violation(&mut self, d: usize, kind: &str, detail: String) {
        if let Some(n) = self.nights.last_mut() {
            match kind {
                "geofence" => n.violations.geofence += 1,
                "obstacle_clearance" => n.violations.obstacle_clearance += 1,
                "reserve" => n.violations.reserve += 1,
                "depleted_battery" => n.violations.depleted_battery += 1,
                _ => n.violations.not_docked_at_dawn += 1,
            }
        }
        let e = WorldEvent::Violation {
            kind: kind.into(),
            drone: d + 1,
            detail,
        };
        self.log.world(self.now, d + 1, &e);
    }

    fn check_segment(&mut self, d: usize, a: DVec2, b: DVec2) {
        let k = key(a, b);
        let dr = &mut self.drones[d];
        let c = match dr.seg_cache.get(&k) {
            Some(c) => c.clone(),
            None => {
                let c = dr.airspace.segment_conflict(a, b);
                if dr.seg_cache.len() < 200_000 {
                    dr.seg_cache.insert(k, c.clone());
                }
                c
            }
        };
        if let Some(c) = c {
            let kind = if matches!(c, Conflict::Obstacle(_)) {
                "obstacle_clearance"
            } else {
                "geofence"
            };
            self.violation(
                d,
                kind,
                format!(
                    "segment ({:.1}, {:.1}) -> ({:.1}, {:.1}): {c}",
                    a.x, a.y, b.x, b.y
                ),
            );
        }
    }

    fn start_cruise(&mut self, d: usize, to: DVec2, speed: f64) {
        self.settle(d);
        let now = self.now;
        let v = self.sc.vehicle.clone();
        let from = self.drones[d].pos;
        let alt = self.drones[d].altitude_m.max(from.z);
        let to3 = DVec3::new(to.x, to.y, alt);
        let dir = (to - from.truncate()).normalize_or_zero();
        if let Some(last) = self.drones[d].last_dir
            && dir != DVec2::ZERO
        {
            let turn = guard_core::geometry::turn_angle_deg(last, dir);
            self.drones[d].pack.draw(v.kj_per_deg * turn, 0.0);
            self.energy_kj += v.kj_per_deg * turn;
        }
        if dir != DVec2::ZERO {
            self.drones[d].last_dir = Some(dir);
        }
        self.check_segment(d, from.truncate(), to);
        let dist = from.truncate().distance(to);
        let t1 = now + Duration::from_secs_f64(dist / speed.max(0.1));
        let dr = &mut self.drones[d];
        dr.motion_gen += 1;
        dr.motion = VMotion::Cruise {
            from,
            to: to3,
            t0: now,
            t1,
        };
        let g = dr.motion_gen;
        self.push(t1, Ev::Arrive(d, g));
        if self.tracing
            && let Some(tr) = &mut self.trace
        {
            tr.track.push((d + 1, [from.x, from.y], [to.x, to.y]));
        }
    }

    fn start_vertical(&mut self, d: usize, to_z: f64) {
        self.settle(d);
        let now = self.now;
        let v = &self.sc.vehicle;
        let dr = &mut self.drones[d];
        let dz = to_z - dr.pos.z;
        let rate = if dz > 0.0 { v.climb_mps } else { v.descent_mps };
        let t1 = now + Duration::from_secs_f64(dz.abs() / rate);
        dr.motion_gen += 1;
        dr.motion = VMotion::Vertical {
            from_z: dr.pos.z,
            to_z,
            t0: now,
            t1,
        };
        dr.last_dir = None;
        let g = dr.motion_gen;
        self.push(t1, Ev::Arrive(d, g));
    }

    fn hover(&mut self, d: usize) {
        self.settle(d);
        let dr = &mut self.drones[d];
        dr.motion_gen += 1;
        dr.motion = VMotion::Hover;
    }

    fn start_ticks(&mut self, d: usize) {
        let now = self.now;
        let p = Duration::from_secs_f64(self.sc.vehicle.telemetry_period_s);
        let dr = &mut self.drones[d];
        dr.tick_gen += 1;
        let g = dr.tick_gen;
        dr.fp_gen += 1;
        let fg = dr.fp_gen;
        self.push(now + p, Ev::Tick(d, g));
        self.schedule_fp(d, fg);
    }

    fn schedule_fp(&mut self, d: usize, g: u32) {
        let (dusk, dawn) = self.night.map_or((self.now, self.now), |n| (n.1, n.2));
        let l = sensing::light(&self.sc.sensing, self.now, dusk, dawn);
        let rate = sensing::false_positive_rate(&self.sc.sensing, l) * self.sc.sensing.frame_hz;
        if rate > 0.0 {
            let dt = self.drones[d].sensing.exponential(1.0 / rate);
            let t = self.now + Duration::from_secs_f64(dt.max(0.01));
            self.push(t, Ev::FalsePositive(d, g));
        }
    }

    fn execute(&mut self, d: usize, c: Command) {
        let link = self.drones[d].link_up;
        let vehicle_cmd = matches!(
            c,
            Command::TakeOff { .. }
                | Command::GoTo { .. }
                | Command::Hold { .. }
                | Command::Land { .. }
        );
        if vehicle_cmd && !link {
            return;
        }
        if vehicle_cmd && (self.drones[d].reject_commands || self.drones[d].autonomous.is_some()) {
            let seq = match &c {
                Command::TakeOff { seq, .. }
                | Command::GoTo { seq, .. }
                | Command::Hold { seq }
                | Command::Land { seq } => *seq,
                _ => 0,
            };
            let reason = if self.drones[d].autonomous.is_some() {
                "failsafe in progress"
            } else {
                "command denied"
            };
            self.deliver(
                d,
                Input::Rejected {
                    seq,
                    reason: reason.into(),
                },
            );
            return;
        }
        match c {
            Command::TakeOff { seq, altitude_m } => {
                if self.drones[d].pack.fuse_open {
                    self.deliver(
                        d,
                        Input::Rejected {
                            seq,
                            reason: "battery fuse open".into(),
                        },
                    );
                    return;
                }
                self.settle(d);
                let dr = &mut self.drones[d];
                dr.charger.stop();
                dr.armed = true;
                dr.seq = Some(seq);
                dr.reserve_hit = false;
                dr.depleted_hit = false;
                let was_ground = dr.motion == VMotion::Ground;
                self.start_vertical(d, altitude_m);
                if was_ground {
                    self.start_ticks(d);
                }
            }
            Command::GoTo {
                seq,
                target_m,
                speed_mps,
            } => {
                if self.drones[d].motion == VMotion::Ground {
                    self.deliver(
                        d,
                        Input::Rejected {
                            seq,
                            reason: "on the ground".into(),
                        },
                    );
                    return;
                }
                self.drones[d].seq = Some(seq);
                self.start_cruise(d, DVec2::new(target_m[0], target_m[1]), speed_mps);
            }
            Command::Hold { seq } => {
                if self.drones[d].motion != VMotion::Ground {
                    self.hover(d);
                }
                self.drones[d].seq = None;
                self.deliver(d, Input::Reached { seq });
            }
            Command::Land { seq } => {
                self.drones[d].seq = Some(seq);
                if self.drones[d].motion == VMotion::Ground {
                    self.touchdown(d, true);
                } else {
                    self.start_vertical(d, 0.0);
                }
            }
            Command::Deterrent { on } => self.drones[d].deterrent = on,
            Command::Detector { on } => self.drones[d].detector_on = on,
            Command::StartCharge => {
                self.settle(d);
                let dr = &mut self.drones[d];
                let ok = dr.motion == VMotion::Ground && dr.contact_mohm.is_some();
                dr.charger.start(&dr.pack, ok);
                self.ensure_charger_ticks(d);
                self.report_dock(d);
            }
            Command::StopCharge => {
                self.settle(d);
                self.drones[d].charger.stop();
            }
        }
    }

    fn ensure_charger_ticks(&mut self, d: usize) {
        if self.drones[d].charger.active() && !self.drones[d].charger_ticking {
            let dr = &mut self.drones[d];
            dr.charger_ticking = true;
            dr.charger_gen += 1;
            let g = dr.charger_gen;
            let t = self.now + Duration::from_secs_f64(self.sc.battery.charger_tick_s);
            self.push(t, Ev::ChargerTick(d, g));
        }
    }

    fn battery_status(&mut self, d: usize) -> BatteryStatus {
        let dr = &self.drones[d];
        BatteryStatus {
            soc: dr.pack.soc_min().max(0.0),
            voltage_v: dr.pack.voltage_v(),
            current_a: dr.pack.current_a,
            temperature_c: dr.pack.temperature_c,
        }
    }

    fn dock_status(&self, d: usize) -> DockStatus {
        let dr = &self.drones[d];
        let on_pad = dr.motion == VMotion::Ground;
        DockStatus {
            contacts_ok: on_pad && dr.contact_mohm.is_some(),
            contact_resistance_mohm: if on_pad { dr.contact_mohm } else { None },
            charger: dr.charger.state,
            pack_temperature_c: dr.pack.temperature_c,
            thermal_fuse_open: dr.pack.fuse_open,
            session_ah: dr.charger.session_ah,
        }
    }

    fn report_dock(&mut self, d: usize) {
        let s = self.dock_status(d);
        let b = self.battery_status(d);
        self.deliver(d, Input::Battery(b));
        self.deliver(d, Input::Dock(s));
    }

    fn telemetry(&mut self, d: usize) -> Telemetry {
        let p = self.position(d, self.now);
        let n = self.sc.vehicle.gps_noise_m;
        let dr = &mut self.drones[d];
        let noise = if dr.gps_degraded {
            self.sc.vehicle.gps_degraded_eph_m
        } else {
            n
        };
        Telemetry {
            position_m: [
                p.x + noise * dr.gps.normal(),
                p.y + noise * dr.gps.normal(),
                p.z,
            ],
            armed: dr.armed,
            landed: if dr.motion == VMotion::Ground {
                LandedState::OnGround
            } else {
                LandedState::InAir
            },
        }
    }

    /// The vehicle is on the ground (landed now, or asked to land on it).
    fn touchdown(&mut self, d: usize, already: bool) {
        self.settle(d);
        let sigma = self.sc.dock.touchdown_sigma_m;
        let dm = self.sc.dock.clone();
        let dr = &mut self.drones[d];
        if !already {
            let (ex, ey) = (sigma * dr.dock_rng.normal(), sigma * dr.dock_rng.normal());
            let r = (ex * ex + ey * ey).sqrt();
            let mohm =
                (dm.contact_mohm_mean + dm.contact_mohm_sigma * dr.dock_rng.normal()).max(5.0);
            dr.contact_mohm =
                (r <= dm.settle_radius_m && mohm < dm.max_contact_mohm && !dr.contact_fault)
                    .then_some(mohm);
            dr.pos = DVec3::new(dr.station.x, dr.station.y, 0.0);
        }
        dr.motion_gen += 1;
        dr.motion = VMotion::Ground;
        dr.armed = false;
        dr.last_dir = None;
        dr.tick_gen += 1;
        dr.fp_gen += 1;
        dr.autonomous = None;
        let seq = dr.seq.take();
        if let Some(seq) = seq
            && dr.link_up
        {
            self.deliver(d, Input::Reached { seq });
        }
        if self.drones[d].link_up {
            let t = self.telemetry(d);
            self.deliver(d, Input::Telemetry(t));
            self.report_dock(d);
        }
    }

    fn arrive(&mut self, d: usize, g: u32) {
        if self.drones[d].motion_gen != g {
            return;
        }
        self.settle(d);
        let motion = self.drones[d].motion;
        match motion {
            VMotion::Cruise { to, .. } => {
                let dr = &mut self.drones[d];
                dr.pos = to;
                dr.motion = VMotion::Hover;
                if let Some(route) = &mut dr.autonomous {
                    match route.pop_front() {
                        Some(p) => {
                            let speed = self.sc.mission.cruise_speed_mps;
                            self.start_cruise(d, p, speed);
                        }
                        None => self.start_vertical(d, 0.0),
                    }
                    return;
                }
            }
            VMotion::Vertical { to_z, .. } => {
                self.drones[d].pos.z = to_z;
                if to_z <= 0.0 {
                    self.touchdown(d, false);
                    return;
                }
                self.drones[d].motion = VMotion::Hover;
                if self.drones[d].autonomous.is_some() {
                    return;
                }
            }
            _ => return,
        }
        if !self.drones[d].link_up {
            return;
        }
        let b = self.battery_status(d);
        self.deliver(d, Input::Battery(b));
        if self.detector_working(d) {
            let f = self.drones[d].frames;
            self.deliver(d, Input::DetectorAlive { frames: f });
        }
        if let Some(seq) = self.drones[d].seq.take() {
            self.deliver(d, Input::Reached { seq });
        }
    }

    fn detector_working(&self, d: usize) -> bool {
        let dr = &self.drones[d];
        dr.detector_on && !dr.detector_broken && dr.motion != VMotion::Ground
    }

    fn camera(&mut self, d: usize) -> (Camera, CameraPose) {
        let p = self.position(d, self.now);
        let n = if self.drones[d].gps_degraded {
            self.sc.vehicle.gps_degraded_eph_m
        } else {
            self.sc.vehicle.gps_noise_m
        };
        let dr = &mut self.drones[d];
        let dir = dr.last_dir.unwrap_or(DVec2::X);
        let pose = CameraPose {
            position_m: [p.x + n * dr.gps.normal(), p.y + n * dr.gps.normal(), p.z],
            yaw_rad: dir.y.atan2(dir.x),
            pitch_rad: self.sc.mission.camera_pitch_deg.to_radians(),
        };
        let truth = CameraPose {
            position_m: p.to_array(),
            ..pose
        };
        (Camera::new(self.sc.mission.camera, &truth), pose)
    }

    // ----- deer ----------------------------------------------------------------

    fn start_visit(&mut self, v: Visit) {
        let h = v.herd;
        if self.herds[h].in_field() {
            return;
        }
        let m = &self.sc.deer;
        let dur = v.entry.distance(v.spot) / m.walk_mps;
        let now = self.now;
        let herd = &mut self.herds[h];
        herd.generation += 1;
        herd.motion = Motion::Moving {
            from: v.entry,
            to: v.spot,
            t0: now,
            t1: now + Duration::from_secs_f64(dur),
            exit: false,
        };
        herd.graze_left_s = v.graze_s;
        herd.incursion_start = Some(now);
        herd.fleeing = false;
        herd.incursion = self.incursions.len();
        let g = herd.generation;
        let size = herd.size;
        self.incursions.push(Incursion {
            herd: h,
            size,
            start_s: now.as_secs_f64(),
            end_s: now.as_secs_f64(),
            entry_m: [v.entry.x, v.entry.y],
            spot_m: [v.spot.x, v.spot.y],
            detected: false,
            deterred: false,
        });
        if let Some(n) = self.nights.last_mut() {
            n.incursions += 1;
        }
        self.log.world(
            now,
            0,
            &WorldEvent::DeerEntered {
                herd: h,
                size,
                at_m: [v.entry.x, v.entry.y],
            },
        );
        self.push(now + Duration::from_secs_f64(dur), Ev::HerdStep(h, g));
        if !self.sense_on && !self.drones.is_empty() {
            self.sense_on = true;
            self.push(now, Ev::Sense);
        }
    }

    fn herd_step(&mut self, h: usize, g: u32) {
        if self.herds[h].generation != g {
            return;
        }
        let now = self.now;
        let m = self.sc.deer.clone();
        match self.herds[h].motion {
            Motion::Moving {
                to, exit: false, ..
            } => {
                let until = now + Duration::from_secs_f64(self.herds[h].graze_left_s);
                self.herds[h].motion = Motion::Grazing { at: to, until };
                self.push(until, Ev::HerdStep(h, g));
            }
            Motion::Grazing { at, .. } => {
                let out = self.terrain.nearest_edge(at);
                let t1 = now + Duration::from_secs_f64(at.distance(out) / m.walk_mps);
                self.herds[h].graze_left_s = 0.0;
                self.herds[h].motion = Motion::Moving {
                    from: at,
                    to: out,
                    t0: now,
                    t1,
                    exit: true,
                };
                self.push(t1, Ev::HerdStep(h, g));
            }
            Motion::Moving { exit: true, .. } => {
                self.close_incursion(h, now);
                self.herds[h].motion = Motion::Away;
                self.herds[h].generation += 1;
                self.log.world(now, 0, &WorldEvent::DeerLeft { herd: h });
            }
            Motion::Away => {}
        }
    }

    fn close_incursion(&mut self, h: usize, now: Timestamp) {
        let Some(start) = self.herds[h].incursion_start.take() else {
            return;
        };
        let minutes = now.since(start).as_secs_f64() / 60.0 * f64::from(self.herds[h].size);
        if let Some(i) = self.incursions.get_mut(self.herds[h].incursion) {
            i.end_s = now.as_secs_f64();
        }
        if let Some(n) = self.nights.last_mut() {
            n.deer_minutes += minutes;
        }
    }

    fn flee(&mut self, h: usize, from_drone: DVec2) {
        let now = self.now;
        let m = self.sc.deer.clone();
        let Some(p) = self.herds[h].position(now) else {
            return;
        };
        let away = (p - from_drone).normalize_or_zero();
        let out = self.terrain.nearest_edge(p + away * 30.0);
        let unfinished = match self.herds[h].motion {
            Motion::Grazing { until, .. } => until.since(now).as_secs_f64().max(0.0),
            Motion::Moving { exit: false, .. } => self.herds[h].graze_left_s,
            _ => 0.0,
        };
        let remaining = unfinished * m.return_appetite_share;
        let herd = &mut self.herds[h];
        herd.scares += 1;
        herd.fleeing = true;
        herd.generation += 1;
        let t1 = now + Duration::from_secs_f64(p.distance(out) / m.flee_mps);
        herd.motion = Motion::Moving {
            from: p,
            to: out,
            t0: now,
            t1,
            exit: true,
        };
        let g = herd.generation;
        let after = herd
            .incursion_start
            .map_or(0.0, |s| now.since(s).as_secs_f64());
        self.time_to_deter.push(after);
        if let Some(i) = self.incursions.get_mut(self.herds[h].incursion) {
            i.deterred = true;
        }
        self.log.world(
            now,
            0,
            &WorldEvent::DeerFled {
                herd: h,
                after_s: after,
            },
        );
        self.push(t1, Ev::HerdStep(h, g));
        // They come back later to finish eating.
        if remaining > 300.0 {
            let back = now
                + Duration::from_secs_f64(
                    t1.since(now).as_secs_f64()
                        + self.behaviour_rng.exponential(m.return_mean_min * 60.0),
                );
            if let Some((_, _, dawn)) = self.night
                && back < dawn
            {
                let v = Visit {
                    herd: h,
                    arrive: back,
                    entry: self.terrain.edge_point(&mut self.behaviour_rng),
                    spot: self.terrain.crop_point(&mut self.behaviour_rng),
                    graze_s: remaining,
                };
                self.visits.push(v);
                let k = self.visits.len() - 1;
                self.push(back, Ev::Visit(k));
            }
        }
    }

    fn sense(&mut self) {
        let now = self.now;
        let any = self.herds.iter().any(|h| h.in_field());
        if !any {
            self.sense_on = false;
            return;
        }
        let (dusk, dawn) = self.night.map_or((now, now), |n| (n.1, n.2));
        let l = sensing::light(&self.sc.sensing, now, dusk, dawn);
        let fp_rate = sensing::false_positive_rate(&self.sc.sensing, l);
        let fid = self.sc.deer.flight_initiation_m;
        let check = Duration::from_secs_f64(self.sc.deer.flee_check_s);
        for d in 0..self.drones.len() {
            if !self.detector_working(d) {
                continue;
            }
            let (cam, pose) = self.camera(d);
            let mut dets = Vec::new();
            for h in 0..self.herds.len() {
                let mut buf = std::mem::take(&mut self.deer_buf);
                self.herds[h].deer(now, &mut buf);
                sensing::frame_detections(
                    &self.sc.sensing,
                    &cam,
                    l,
                    &buf,
                    &mut self.drones[d].sensing,
                    &mut dets,
                );
                self.deer_buf = buf;
            }
            if self.drones[d].sensing.chance(fp_rate) {
                dets.push(sensing::false_positive(&cam, &mut self.drones[d].sensing));
            }
            self.drones[d].frames += 1;
            self.deliver(
                d,
                Input::Frame(Frame {
                    taken_at: now,
                    camera: pose,
                    detections: dets,
                }),
            );
        }
        // Flee checks: deer near an airborne drone.
        for h in 0..self.herds.len() {
            if !self.herds[h].in_field()
                || self.herds[h].fleeing
                || now.since(self.herds[h].last_check) < check
            {
                continue;
            }
            let Some(p) = self.herds[h].position(now) else {
                continue;
            };
            for d in 0..self.drones.len() {
                if self.drones[d].motion == VMotion::Ground {
                    continue;
                }
                let q = self.position(d, now);
                let slant = DVec3::new(p.x, p.y, 0.0).distance(q);
                if slant <= fid {
                    self.herds[h].last_check = now;
                    let pr = deer::flee_probability(
                        &self.sc.deer,
                        self.herds[h].scares,
                        self.drones[d].deterrent,
                    );
                    if self.behaviour_rng.chance(pr) {
                        self.flee(h, q.truncate());
                    }
                    break;
                }
            }
        }
        let t = now + Duration::from_secs_f64(1.0 / self.sc.sensing.frame_hz);
        self.push(t, Ev::Sense);
    }

    // ----- the calendar -------------------------------------------------------

    fn in_season(&self, date: Date) -> bool {
        let md = (date.month, date.day);
        let (a, b) = self.season;
        md >= a && md <= b
    }

    fn noon(&mut self, day: i64) {
        let date = Date::from_days_since_epoch(day);
        if date > self.cfg.to {
            return;
        }
        let next = self.now + Duration::from_secs(86_400);
        self.push(next, Ev::Noon(day + 1));
        let o = self.farm.frame.origin;
        let Some(n) = sun::night(date, o.lat_deg, o.lon_deg) else {
            return;
        };
        self.night = Some((date, n.dusk, n.dawn));
        self.nights.push(NightStats::new(date, n.dusk, n.dawn));
        self.tracing = self.cfg.trace_night == Some(date);
        if self.tracing {
            self.trace = Some(Trace {
                date: date.to_string(),
                ..Trace::default()
            });
        }
        self.log.world(
            self.now,
            0,
            &WorldEvent::Night {
                date: date.to_string(),
                dusk_s: n.dusk.0 / 1_000_000,
                dawn_s: n.dawn.0 / 1_000_000,
            },
        );
        for d in 0..self.drones.len() {
            self.deliver(
                d,
                Input::PatrolWindow {
                    dusk: n.dusk,
                    dawn: n.dawn,
                },
            );
        }
        if self.in_season(date) {
            let vs = deer::draw_visits(
                &self.sc.deer,
                &self.terrain,
                n.dusk,
                n.dawn,
                &mut self.visits_rng,
            );
            for v in vs {
                self.visits.push(v);
                let k = self.visits.len() - 1;
                let t = self.visits[k].arrive;
                self.push(t, Ev::Visit(k));
            }
        }
        let idx = self.nights.len() - 1;
        self.push(n.dawn, Ev::Dawn(idx));
        let night_index = idx as u32;
        for (k, f) in self.sc.faults.iter().enumerate() {
            if f.night == night_index && f.drone <= self.drones.len() {
                let t = n.dusk + Duration::from_secs_f64(f.at_h * 3600.0);
                self.push(t, Ev::FaultStart(k));
                self.push(t + Duration::from_secs_f64(f.duration_s), Ev::FaultEnd(k));
            }
        }
    }

    fn dawn(&mut self, idx: usize) {
        for d in 0..self.drones.len() {
            self.settle(d);
            let dr = &self.drones[d];
            let docked =
                dr.motion == VMotion::Ground && dr.pos.truncate().distance(dr.station) < 0.5;
            if !docked {
                self.violation(
                    d,
                    "not_docked_at_dawn",
                    format!("at ({:.1}, {:.1}, {:.1})", dr.pos.x, dr.pos.y, dr.pos.z),
                );
            }
        }
        if let Some(n) = self.nights.get_mut(idx) {
            n.closed = true;
        }
        self.tracing = false;
    }

    fn fault(&mut self, k: usize, start: bool) {
        let f = self.sc.faults[k].clone();
        let d = f.drone - 1;
        let kind = format!("{:?}", f.kind);
        let e = if start {
            WorldEvent::FaultInjected {
                kind,
                drone: f.drone,
            }
        } else {
            WorldEvent::FaultEnded {
                kind,
                drone: f.drone,
            }
        };
        self.log.world(self.now, f.drone, &e);
        match f.kind {
            FaultKind::LinkLoss => {
                if start {
                    if !self.drones[d].link_up {
                        return;
                    }
                    self.drones[d].link_up = false;
                    self.drones[d].link_gen += 1;
                    let g = self.drones[d].link_gen;
                    if matches!(self.drones[d].motion, VMotion::Cruise { .. }) {
                        self.hover(d);
                    }
                    self.drones[d].seq = None;
                    self.deliver(d, Input::LinkLost);
                    let t = self.now + Duration::from_secs_f64(self.sc.vehicle.link_failsafe_s);
                    self.push(t, Ev::Failsafe(d, g));
                } else if !self.drones[d].link_up {
                    self.drones[d].link_up = true;
                    let t = self.telemetry(d);
                    self.deliver(d, Input::Telemetry(t));
                    if self.drones[d].motion == VMotion::Ground {
                        self.report_dock(d);
                    }
                    self.deliver(d, Input::LinkRestored);
                }
            }
            FaultKind::GpsDegraded => {
                self.drones[d].gps_degraded = start;
                let v = &self.sc.vehicle;
                let eph = if start {
                    v.gps_degraded_eph_m
                } else {
                    v.gps_eph_m
                };
                self.deliver(
                    d,
                    Input::Gps(GpsStatus {
                        fix: true,
                        eph_m: eph,
                    }),
                );
            }
            FaultKind::DetectorSilent => self.drones[d].detector_broken = start,
            FaultKind::DockContact => self.drones[d].contact_fault = start,
            FaultKind::ChargerFault => {
                self.settle(d);
                self.drones[d].charger.broken = start;
                if start && self.drones[d].charger.active() {
                    self.drones[d].charger.state = ChargerState::Fault;
                    self.report_dock(d);
                } else if !start && self.drones[d].charger.state == ChargerState::Fault {
                    self.drones[d].charger.state = ChargerState::Idle;
                    self.report_dock(d);
                }
            }
            FaultKind::Overheat => {
                self.settle(d);
                self.drones[d].pack.extra_heat_w = if start { f.heat_w } else { 0.0 };
            }
            FaultKind::CommandRejected => self.drones[d].reject_commands = start,
        }
    }

    fn failsafe(&mut self, d: usize, g: u32) {
        if self.drones[d].link_up || self.drones[d].link_gen != g {
            return;
        }
        if matches!(self.drones[d].motion, VMotion::Ground) {
            return;
        }
        // The flight controller flies home on its own along the safe path.
        self.settle(d);
        let p = self.drones[d].pos.truncate();
        let station = self.drones[d].station;
        let mut route: VecDeque<DVec2> = self.drones[d]
            .routes
            .path_between(p, station)
            .unwrap_or_else(|| vec![station])
            .into();
        self.drones[d].seq = None;
        match route.pop_front() {
            Some(first) => {
                self.drones[d].autonomous = Some(route);
                let speed = self.sc.mission.cruise_speed_mps;
                if self.drones[d].pos.z < self.drones[d].altitude_m - 0.01 {
                    // Still climbing or descending: land where the pad is.
                    self.drones[d].autonomous = Some(VecDeque::new());
                    self.start_vertical(d, 0.0);
                } else {
                    self.start_cruise(d, first, speed);
                }
            }
            None => {
                self.drones[d].autonomous = Some(VecDeque::new());
                self.start_vertical(d, 0.0);
            }
        }
    }

    fn handle(&mut self, e: Ev) {
        match e {
            Ev::Noon(day) => self.noon(day),
            Ev::Dawn(idx) => self.dawn(idx),
            Ev::Weather => {
                let now = self.now;
                let w = self.weather.next(now);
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
            Ev::FalsePositive(d, g) => {
                if self.drones[d].fp_gen != g {
                    return;
                }
                let herds_in = self.herds.iter().any(|h| h.in_field());
                if !herds_in && self.detector_working(d) {
                    let (cam, pose) = self.camera(d);
                    let fp = sensing::false_positive(&cam, &mut self.drones[d].sensing);
                    self.drones[d].frames += 1;
                    let now = self.now;
                    self.deliver(
                        d,
                        Input::Frame(Frame {
                            taken_at: now,
                            camera: pose,
                            detections: vec![fp],
                        }),
                    );
                }
                self.schedule_fp(d, g);
            }
            Ev::FaultStart(k) => self.fault(k, true),
            Ev::FaultEnd(k) => self.fault(k, false),
            Ev::Failsafe(d, g) => self.failsafe(d, g),
        }
    }
}
