//! The real-time driver (feature `flight`): the mission core in real time
//! against PX4 over MAVLink 2, with the camera's detector, the dock
//! controller and, for SITL, a simulated downward camera for precision
//! landing. It owns the clock, the sockets and the pose history; every
//! decision is the core's, every translation the other adapters'.
//!
//! Whoever runs it (`guard fly`, a ground station) watches it through
//! [`Watch`]: the log lines, the mission's events, snapshots of the same
//! shape as the twin's ([`guard_core::mission::Snapshot`]), and the
//! operator's requests, which go to the core like any other input. A
//! watcher never changes what the driver does otherwise.
//!
//! When PX4 takes the vehicle (the core's takeover rules), the driver keeps
//! running while PX4 flies; it stops once the drone is down and the core
//! will not fly again by itself: after a pilot's or a ground station's
//! takeover ([`FlightEnd::HandedOver`], on the pad) or a landing away from
//! the pad ([`FlightError::LandedAway`]).

pub mod clock;
pub mod poses;

use crate::camera::{CameraThread, Detected, Polled};
use crate::dock::DockCodec;
use crate::px4::codec::Codec;
use crate::px4::link::{Link, LinkError};
use crate::px4::vehicle::{Precision, Px4Vehicle, TruePose, VehicleConfig};
use clock::Clock;
use glam::DVec3;
use guard_core::farm::Farm;
use guard_core::landing::TagFix;
use guard_core::mission::{
    Assignment, ChargerState, Command, DockStatus, DroneSnapshot, Event, Frame, Input, Mission,
    MissionConfig, Snapshot, TakeoverCause, startup::StartAnswer, takeover,
};
use guard_core::time::{Duration, Timestamp};
use poses::PoseHistory;

/// What to fly and how.
pub struct FlightConfig {
    /// MAVLink link URL.
    pub link: String,
    /// MAVLink 2 signing key (`None`: signing off).
    pub signing_key: Option<[u8; 32]>,
    /// Dock controller link URL.
    pub dock: Option<String>,
    /// Fly this many laps, then land and stop.
    pub laps: Option<u64>,
    /// Patrol from now for this many hours instead of dusk to dawn.
    pub window_h: Option<f64>,
    /// Fly this one night (dusk, dawn), a service's, and end docked after
    /// its dawn ([`FlightEnd::NightDone`]); else night after night.
    pub night: Option<(Timestamp, Timestamp)>,
    /// Mission time at start (default: the wall clock's): a simulator's
    /// calendar, carried over a service's restarts.
    pub start_at: Option<Timestamp>,
    /// Mission seconds per wall second (SITL only; 1 for real flights).
    pub time_scale: f64,
    /// Connect, check, say what would happen; never arm.
    pub dry_run: bool,
    /// PX4's home must be within this of the station, metres.
    pub max_home_offset_m: f64,
    /// Give up when PX4 is not heard for this long at start, seconds.
    pub connect_timeout_s: f64,
    /// PX4's MAVLink system id (`MAV_SYS_ID`: 1, or i + 1 for SITL's
    /// instance i).
    pub system_id: u8,
    /// Also upload the tour as a PX4 mission.
    pub upload_mission: bool,
    /// Precision landing on the dock's tag (with a downward camera).
    pub precision: Option<Precision>,
    /// Ask PX4 for the simulator's ground truth (SITL's simulated camera).
    pub ask_truth: bool,
    /// Record every call into the core and its outputs ([`Watch::record`]).
    pub record: bool,
    /// Hand the watcher one camera frame with deer a second at most
    /// ([`Watch::frame`]).
    pub keep_images: bool,
    /// The places learned as clutter on earlier flights, given to the
    /// mission at start ([`Input::KnownClutter`]).
    pub known_clutter: Option<Vec<guard_core::vision::clutter_map::Place>>,
}

/// A downward camera that finds the dock's tag: in SITL, frames rendered
/// from the simulator's truth (the command-line program's renderer).
pub trait TagCamera {
    /// Asks for a frame from the vehicle's position (farm metres, z above
    /// the pad) and heading; false when it is busy or asked too soon.
    fn request(&mut self, taken: Timestamp, position_m: DVec3, yaw_rad: f64) -> bool;
    /// A frame's result, when one is ready.
    fn poll(&mut self) -> Option<Result<TagSeen, String>>;
    /// The landing controller's fix from a tag seen in the camera frame
    /// and the vehicle's estimated heading.
    fn fix(&self, tag_in_camera_m: [f64; 3], yaw_estimate_rad: f64) -> TagFix;
}

/// A simulated world the patrol camera looks at, in a simulator (a
/// hardware-in-the-loop twin): told where the vehicle truly is, it moves
/// its deer (which flee from the vehicle as from any drone) and gives the
/// detections of a patrol frame when one is due. Never for a real flight.
pub trait SimWorld {
    /// The world at mission time `now` with the vehicle truly at `truth`,
    /// its deterrent on or off: a patrol frame's detections when one is
    /// ready (taken now, or earlier where the frame was drawn and run
    /// through a detector meanwhile), or why a frame failed.
    fn look(
        &mut self,
        now: Timestamp,
        truth: &TruePose,
        deterrent: bool,
    ) -> Option<Result<SimFrame, String>>;
}

/// A patrol frame of a [`SimWorld`].
#[derive(Debug, Clone)]
pub struct SimFrame {
    /// When it was taken, mission time.
    pub taken: Timestamp,
    /// What was found, in the mission's camera pixels.
    pub detections: Vec<guard_core::vision::Detection>,
}

/// What the tag camera saw in one frame.
#[derive(Debug, Clone, Copy)]
pub struct TagSeen {
    /// When the pose it was drawn from came.
    pub taken: Timestamp,
    /// The tag's centre in the camera frame (x right, y down, z forward),
    /// metres, if the tag was found.
    pub tag_in_camera_m: Option<[f64; 3]>,
    /// Milliseconds the frame took to draw and search.
    pub took_ms: f64,
}

/// Watches a flight. Every method has a default that does nothing.
pub trait Watch {
    /// A line for the operator's log, `at_s` mission seconds from start.
    fn note(&mut self, at_s: f64, text: &str) {
        let _ = (at_s, text);
    }
    /// One of the mission's events.
    fn event(&mut self, now: Timestamp, drone: usize, e: &Event) {
        let _ = (now, drone, e);
    }
    /// A snapshot (a few a second of wall time).
    fn snapshot(&mut self, s: &Snapshot) {
        let _ = s;
    }
    /// The places learned as clutter, each time a place gets a strike
    /// (to keep them for the next night).
    fn clutter_map(&mut self, map: &guard_core::vision::ClutterMap) {
        let _ = map;
    }
    /// One of the core's recorded calls or outputs (when
    /// [`FlightConfig::record`] is on), stamped with its call's time.
    fn record(&mut self, drone: usize, t: Timestamp, r: &guard_core::mission::record::Record) {
        let _ = (drone, t, r);
    }
    /// A camera frame with deer (when [`FlightConfig::keep_images`] is on),
    /// taken at `t`, with the detector's boxes in its own pixels.
    fn frame(
        &mut self,
        t: Timestamp,
        drone: usize,
        image: &crate::onnx::RgbImage,
        detections: &[guard_core::vision::Detection],
    ) {
        let _ = (t, drone, image, detections);
    }
    /// The control loop turned (a watchdog feeds on it); called once
    /// each loop.
    fn alive(&mut self) {}
    /// An operator's request for the core (`OperatorStop`, `OperatorPause`,
    /// `OperatorResume`), asked for once each loop.
    fn operator(&mut self) -> Option<Input> {
        None
    }
}

/// How a flight ended well.
#[derive(Debug, Clone, PartialEq)]
pub enum FlightEnd {
    /// The laps asked for were flown; on the pad.
    Done {
        /// Laps flown.
        laps: u64,
    },
    /// PX4 had the vehicle (a pilot, a ground station) and it is on the
    /// pad: GUARD stays on the ground until started again.
    HandedOver {
        /// Why PX4 had it.
        cause: TakeoverCause,
    },
    /// The night asked for ([`FlightConfig::night`]) is over: on the pad
    /// after its dawn.
    NightDone {
        /// Laps flown.
        laps: u64,
    },
    /// A dry run: what it found, line by line.
    DryRun {
        /// What to tell the user.
        lines: Vec<String>,
    },
}

/// Why a flight stopped short.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    /// A link could not be opened.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The mission could not be set up.
    #[error("setting up the mission: {0}")]
    Mission(String),
    /// PX4 was never heard.
    #[error("no heartbeat from PX4 on {link} within {timeout_s:.0} s")]
    NoHeartbeat {
        /// The link.
        link: String,
        /// How long it waited.
        timeout_s: f64,
    },
    /// The link closed.
    #[error("link {0} closed")]
    LinkClosed(String),
    /// PX4's home is too far from the station to fly.
    #[error("PX4's home is {offset_m:.1} m from the station: refusing to fly")]
    HomeTooFar {
        /// The offset.
        offset_m: f64,
    },
    /// No night here these days.
    #[error("the sun neither sets nor rises here these days")]
    NoNight,
    /// PX4 put the drone down away from its pad; only a person can go on.
    #[error("{0}")]
    LandedAway(String),
    /// Docking was abandoned; only a person can go on.
    #[error("docking abandoned: the drone is down {place}, disarmed, not charging; {then}")]
    DockingAbandoned {
        /// Where it is: on the pad, or how far from it.
        place: String,
        /// What a person must do.
        then: &'static str,
    },
}

/// Within this of its pad a drone is on it, m (the dock's guides take
/// a few centimetres; the safe spot beside it is metres off).
const ON_PAD_M: f64 = 0.5;

/// What docking given up leaves for a person: a drone on its pad on bad
/// contacts, or one down beside the dock, where a landing that never
/// found the tag put it.
fn docking_abandoned(position_m: Option<[f64; 2]>, pad_m: [f64; 2]) -> FlightError {
    let off = position_m.map(|p| (p[0] - pad_m[0]).hypot(p[1] - pad_m[1]));
    match off {
        Some(d) if d > ON_PAD_M => FlightError::DockingAbandoned {
            place: format!("{d:.1} m from its pad"),
            then: "bring it to the pad and look at the dock's tag and contacts",
        },
        Some(_) => FlightError::DockingAbandoned {
            place: "on its pad".into(),
            then: "an operator must look at the contacts",
        },
        None => FlightError::DockingAbandoned {
            place: "where its last landing ended".into(),
            then: "an operator must find it and look at the dock's tag and contacts",
        },
    }
}

/// The dock's ArUco dictionary (the pad's tag: `guard render` draws
/// DICT_4X4_50 id 0 by default).
pub const DOCK_TAG_DICT: guard_core::vision::aruco::Dictionary =
    guard_core::vision::aruco::Dictionary::Dict4x4_50;

/// What a dry run says of a camera frame: whether the dock's tag is in
/// view.
pub fn tag_report(f: &Detected) -> String {
    match f.tags.first() {
        Some(t) => {
            let c = t.corners;
            let side = (0..4)
                .map(|i| (c[i][0] - c[(i + 1) % 4][0]).hypot(c[i][1] - c[(i + 1) % 4][1]))
                .sum::<f64>()
                / 4.0;
            let centre = [
                c.iter().map(|p| p[0]).sum::<f64>() / 4.0,
                c.iter().map(|p| p[1]).sum::<f64>() / 4.0,
            ];
            format!(
                "camera: the dock's tag ({} id {}) is in view in {}, {side:.0} px a side, centred at ({:.0}, {:.0}) of {} x {}",
                DOCK_TAG_DICT.name(),
                t.id,
                f.name,
                centre[0],
                centre[1],
                f.size_px.0,
                f.size_px.1
            )
        }
        None => format!(
            "camera: no dock tag ({}) in {}: is the camera over the pad, looking down, and lit?",
            DOCK_TAG_DICT.name(),
            f.name
        ),
    }
}

/// Length of a lap of the tour from the station and back, metres.
pub fn lap_length_m(a: &Assignment) -> f64 {
    let mut p = a.station_m;
    let mut l = 0.0;
    for q in a.tour_m.iter().chain(std::iter::once(&a.station_m)) {
        l += p.distance(*q);
        p = *q;
    }
    l
}

/// Hands the mission's new records to the watcher, each output stamped
/// with the time of the call before it (`at`, kept between calls).
fn pass_records(mission: &mut Mission, at: &mut Timestamp, watch: &mut dyn Watch) {
    while let Some(r) = mission.poll_record() {
        if let guard_core::mission::record::Record::Call(c) = &r {
            *at = c.time();
        }
        watch.record(mission.drone(), *at, &r);
    }
}

/// How often a watcher gets a snapshot, wall seconds.
const SNAPSHOT_EVERY_S: f64 = 0.2;

/// Flies `assignment` of `farm` with `mission_cfg`, the camera's detector
/// (`camera`) and a tag camera for precision landing, until the flight
/// ends; `watch` sees it all.
#[allow(clippy::too_many_arguments)]
pub fn fly(
    farm: &Farm,
    assignment: Assignment,
    mission_cfg: MissionConfig,
    cfg: &FlightConfig,
    mut camera: Option<CameraThread>,
    mut tag_camera: Option<&mut dyn TagCamera>,
    mut sim_world: Option<&mut dyn SimWorld>,
    watch: &mut dyn Watch,
) -> Result<FlightEnd, FlightError> {
    let mut link = Link::open(&cfg.link)?;
    let mut codec = Codec::new(245, 191, cfg.signing_key);
    let clock = match cfg.start_at {
        Some(t0) => Clock::start_at(t0, cfg.time_scale),
        None => Clock::start(cfg.time_scale),
    };
    let now = clock.now();
    let exclusions = farm
        .no_fly
        .iter()
        .map(|z| z.footprint.outline())
        .chain(farm.boundary.holes.iter().cloned())
        .collect();
    let mut vehicle = Px4Vehicle::new(
        VehicleConfig {
            target_system: cfg.system_id,
            target_component: 1,
            heartbeat_timeout_s: 3.0,
            ack_timeout_s: 1.5,
            retries: 3,
            setpoint_hz: 20.0,
            acceptance_m: 1.0,
            altitude_tolerance_m: 0.6,
            pad_tolerance_m: 0.05,
            station_m: assignment.station_m,
            frame: farm.frame,
            max_home_offset_m: cfg.max_home_offset_m,
            fence_inclusion: farm.boundary.outer.clone(),
            fence_exclusions: exclusions,
            mission_tour: cfg.upload_mission.then(|| assignment.tour_m.clone()),
            mission_altitude_m: assignment.altitude_m,
            precision: cfg.precision,
            ask_truth: cfg.ask_truth,
        },
        now,
    );
    let tour_len = lap_length_m(&assignment);
    let camera_pitch_deg = mission_cfg.camera_pitch_deg;
    let intrinsics = mission_cfg.camera;
    let mut mission = Mission::new(farm, assignment, mission_cfg)
        .map_err(|e| FlightError::Mission(e.to_string()))?;
    if let Some(c) = &camera {
        c.keep_images(cfg.keep_images);
    }
    mission.record(cfg.record);
    if let Some(places) = &cfg.known_clutter {
        mission.handle_input(
            now,
            Input::KnownClutter {
                places: places.clone(),
            },
        );
    }
    let mut record_time = now;
    let mut dock = match &cfg.dock {
        Some(url) => Some((Link::open(url)?, DockCodec::new())),
        None => None,
    };
    let note = |watch: &mut dyn Watch, t: Timestamp, text: &str| {
        watch.note(clock.since_start_s(t), text);
    };
    let tonight = |t: Timestamp| -> Result<(Timestamp, Timestamp), FlightError> {
        let o = farm.frame.origin;
        let n = guard_core::sun::current_or_next_night(t, o.lat_deg, o.lon_deg)
            .ok_or(FlightError::NoNight)?;
        Ok((n.dusk, n.dawn))
    };
    let (mut dusk, mut dawn) = match (cfg.window_h, cfg.night) {
        (Some(h), _) => (now, now + Duration::from_secs_f64(h * 3600.0)),
        (None, Some(night)) => night,
        (None, None) => tonight(now)?,
    };
    // The patrol window is given once PX4 is heard and has the geofence.
    let mut window_sent = false;
    if dusk > now {
        note(
            watch,
            now,
            &format!(
                "patrol window opens at dusk, in {:.0} min",
                dusk.since(now).as_secs_f64() / 60.0
            ),
        );
    }
    let mut poses = PoseHistory::default();
    let mut frames_seen = 0u64;
    // The tag camera's frames: how many, with the tag, milliseconds.
    let mut tag_frames = (0u64, 0u64, 0.0f64);
    // A dry run's word on the dock's tag, from the first frame.
    let mut dry_tag: Option<String> = None;
    let mut last_alive: Option<Timestamp> = None;
    let mut last_frame: Option<Frame> = None;
    let mut deterrent = false;
    let mut last_snapshot: Option<std::time::Instant> = None;
    let mut laps = 0u64;
    let mut stopping = false;
    let mut frame_errors = 0u64;
    let started = std::time::Instant::now();
    let mut heard = false;
    let mut taken: Option<TakeoverCause> = None;
    // The start-up rules found it away from its pad.
    let mut found_away = false;
    let mut flight = || -> Result<FlightEnd, FlightError> {
        loop {
            watch.alive();
            let now = clock.now();
            vehicle.handle_timeout(now);
            mission.handle_timeout(now);
            // The operator's requests, checked by the core like any input.
            while let Some(i) = watch.operator() {
                if !cfg.dry_run {
                    note(watch, now, &format!("operator: {i:?}"));
                    mission.handle_input(now, i);
                }
            }
            // Pump until quiet.
            let mut finished = false;
            loop {
                let mut busy = false;
                while let Some(m) = vehicle.poll_transmit() {
                    busy = true;
                    let bytes = codec.encode(&m);
                    if let Err(e) = link.send(&bytes) {
                        note(watch, now, &format!("link send failed: {e}"));
                    }
                }
                while let Some(l) = vehicle.poll_log() {
                    note(watch, now, &format!("px4: {l}"));
                }
                while let Some(i) = vehicle.poll_input() {
                    busy = true;
                    if cfg.dry_run {
                        continue;
                    }
                    if let Input::Telemetry(t) = &i {
                        poses.push(now, t.position_m, vehicle.yaw_rad());
                    }
                    mission.handle_input(now, i);
                }
                // Camera: detections with the pose at the moment of the frame.
                let mut ended = false;
                while let Some(cam) = &camera {
                    let r = match cam.poll() {
                        Polled::Frame(r) => r,
                        Polled::Empty => break,
                        Polled::Ended => {
                            // No more frames: DetectorAlive stops with them,
                            // and the core's detector watchdog decides.
                            note(
                                watch,
                                now,
                                "camera: no more frames (the recording ended or the camera failed)",
                            );
                            ended = true;
                            break;
                        }
                    };
                    busy = true;
                    match r {
                        Ok(mut f) if !cfg.dry_run => {
                            frames_seen += 1;
                            let taken_at = now
                                - Duration::from_secs_f64(f.latency.as_secs_f64() * clock.scale());
                            let Some(pose) = poses.camera_at(taken_at, camera_pitch_deg) else {
                                continue;
                            };
                            if let Some(img) = f.image.take() {
                                watch.frame(taken_at, mission.drone(), &img, &f.detections);
                            }
                            if !f.detections.is_empty() {
                                note(
                                    watch,
                                    now,
                                    &format!(
                                        "camera: {} deer detection(s) in {} ({:.0} ms)",
                                        f.detections.len(),
                                        f.name,
                                        f.latency.as_secs_f64() * 1e3
                                    ),
                                );
                            }
                            // Boxes in the pixels of the camera model the core
                            // projects with, whatever the frame's resolution.
                            let (sx, sy) = (
                                f64::from(intrinsics.width_px) / f64::from(f.size_px.0),
                                f64::from(intrinsics.height_px) / f64::from(f.size_px.1),
                            );
                            let detections = f
                                .detections
                                .into_iter()
                                .map(|mut d| {
                                    d.bbox_px = [
                                        d.bbox_px[0] * sx,
                                        d.bbox_px[1] * sy,
                                        d.bbox_px[2] * sx,
                                        d.bbox_px[3] * sy,
                                    ];
                                    d
                                })
                                .collect();
                            let frame = Frame {
                                taken_at,
                                camera: pose,
                                detections,
                            };
                            if !frame.detections.is_empty() {
                                last_frame = Some(frame.clone());
                            }
                            mission.handle_input(now, Input::Frame(frame));
                        }
                        Ok(f) => {
                            if dry_tag.is_none() {
                                dry_tag = Some(tag_report(&f));
                            }
                        }
                        Err(e) => note(watch, now, &format!("camera: {e}")),
                    }
                }
                if ended {
                    camera = None;
                }
                // The simulated world's patrol frames, from the truth.
                if let Some(w) = sim_world.as_deref_mut()
                    && !cfg.dry_run
                    && let Some(t) = vehicle.true_pose()
                    && let Some(seen) = w.look(now, &t, deterrent)
                {
                    busy = true;
                    match seen {
                        Ok(SimFrame { taken, detections }) => {
                            frames_seen += 1;
                            if let Some(pose) = poses.camera_at(taken, camera_pitch_deg) {
                                if !detections.is_empty() {
                                    note(
                                        watch,
                                        now,
                                        &format!(
                                            "simulated world: {} deer detection(s)",
                                            detections.len()
                                        ),
                                    );
                                }
                                let frame = Frame {
                                    taken_at: taken,
                                    camera: pose,
                                    detections,
                                };
                                mission.handle_input(now, Input::Frame(frame));
                            }
                        }
                        Err(e) => note(watch, now, &format!("simulated world: {e}")),
                    }
                }
                // The tag camera, while a precision landing wants the tag.
                if let Some(cam) = tag_camera.as_deref_mut() {
                    if vehicle.wants_tag()
                        && let Some(t) = vehicle.true_pose()
                    {
                        let _ = cam.request(t.at, t.position_m, t.yaw_rad);
                    }
                    while let Some(r) = cam.poll() {
                        busy = true;
                        match r {
                            Ok(seen) => {
                                if let (Some(tag), Some(yaw)) =
                                    (seen.tag_in_camera_m, vehicle.yaw_estimate())
                                {
                                    vehicle.tag_fix(seen.taken, cam.fix(tag, yaw));
                                }
                                tag_frames.0 += 1;
                                tag_frames.1 += u64::from(seen.tag_in_camera_m.is_some());
                                tag_frames.2 += seen.took_ms;
                            }
                            Err(e) => note(watch, now, &format!("simulated camera: {e}")),
                        }
                    }
                }
                if (camera.is_some() || sim_world.is_some())
                    && !cfg.dry_run
                    && last_alive.is_none_or(|t| now.since(t) >= Duration::from_secs_f64(2.0))
                {
                    last_alive = Some(now);
                    mission.handle_input(
                        now,
                        Input::DetectorAlive {
                            frames: frames_seen,
                        },
                    );
                }
                while let Some(c) = mission.poll_command() {
                    busy = true;
                    note(
                        watch,
                        now,
                        &format!("core: {}", serde_json::to_string(&c).unwrap_or_default()),
                    );
                    if let Command::Deterrent { on } = c {
                        deterrent = on;
                    }
                    match (&c, &mut dock) {
                        (Command::StartCharge | Command::StopCharge, Some((l, _))) => {
                            if let Some(b) = DockCodec::encode(&c)
                                && let Err(e) = l.send(b)
                            {
                                note(watch, now, &format!("dock send failed: {e}"));
                            }
                        }
                        (Command::StartCharge, None) => note(watch, now, "no dock: not charging"),
                        _ => vehicle.handle_command(now, &c),
                    }
                }
                while let Some(e) = mission.poll_event() {
                    busy = true;
                    note(
                        watch,
                        now,
                        &format!("event: {}", serde_json::to_string(&e).unwrap_or_default()),
                    );
                    watch.event(now, mission.drone(), &e);
                    if matches!(e, Event::NothingThere { .. }) {
                        watch.clutter_map(mission.clutter_map());
                    }
                    match e {
                        Event::LapComplete { .. } => {
                            laps += 1;
                            if cfg.laps.is_some_and(|n| laps >= n) && !stopping {
                                stopping = true;
                                note(watch, now, &format!("{laps} lap(s) flown: going home"));
                                mission.handle_input(now, Input::OperatorStop);
                            }
                        }
                        Event::Landed { .. } if dock.is_none() => {
                            // No dock controller: the pad is taken as the
                            // pad, unless the landing went beside it.
                            mission.handle_input(
                                now,
                                Input::Dock(DockStatus {
                                    contacts_ok: !vehicle.landed_beside_dock(),
                                    contact_resistance_mohm: None,
                                    charger: ChargerState::Idle,
                                    pack_temperature_c: 20.0,
                                    thermal_fuse_open: false,
                                    session_ah: 0.0,
                                }),
                            );
                        }
                        Event::Docked if stopping => finished = true,
                        Event::Takeover { cause, .. } | Event::TakeoverNamed { cause, .. } => {
                            taken = Some(cause);
                        }
                        Event::Docked if taken.is_some_and(takeover::stops_flying) => {
                            let cause = taken.unwrap_or(TakeoverCause::Operator);
                            note(
                                watch,
                                now,
                                &format!(
                                    "PX4 had the vehicle ({cause:?}) and it is on the pad: GUARD stays on the ground until started again"
                                ),
                            );
                            return Ok(FlightEnd::HandedOver { cause });
                        }
                        Event::Started {
                            answer: StartAnswer::StayAway,
                            ..
                        } => found_away = true,
                        Event::LandedAway {
                            position_m,
                            distance_m,
                        } if found_away => {
                            return Err(FlightError::LandedAway(format!(
                                "GUARD started and found the drone on the ground at ({:.1}, {:.1}), {distance_m:.1} m from its pad; it stays there, disarmed: bring it to the pad, then start guard again",
                                position_m[0], position_m[1]
                            )));
                        }
                        Event::LandedAway {
                            position_m,
                            distance_m,
                        } => {
                            return Err(FlightError::LandedAway(format!(
                                "PX4 ({}) put the drone down at ({:.1}, {:.1}), {distance_m:.1} m from its pad; it stays there, disarmed: bring it to the pad, then start guard fly again",
                                taken.map_or("its own landing".to_string(), |c| format!("{c:?}")),
                                position_m[0],
                                position_m[1]
                            )));
                        }
                        Event::DockingAbandoned { .. } => {
                            let v = mission.view();
                            return Err(docking_abandoned(v.position_m, v.station_m));
                        }
                        _ => {}
                    }
                }
                pass_records(&mut mission, &mut record_time, watch);
                if !busy {
                    break;
                }
            }
            if last_snapshot.is_none_or(|t| t.elapsed().as_secs_f64() >= SNAPSHOT_EVERY_S) {
                last_snapshot = Some(std::time::Instant::now());
                let view = mission.view();
                let charging = matches!(
                    view.charger,
                    ChargerState::ConstantCurrent | ChargerState::ConstantVoltage
                );
                watch.snapshot(&Snapshot {
                    time: now,
                    window: window_sent.then_some((dusk, dawn)),
                    drones: vec![DroneSnapshot {
                        position_m: vehicle
                            .position()
                            .map(|p| p.to_array())
                            .or(poses.latest())
                            .unwrap_or([view.station_m[0], view.station_m[1], 0.0]),
                        mission: view,
                        armed: vehicle.armed(),
                        deterrent,
                        charging,
                        last_frame: last_frame.clone(),
                    }],
                    deer_truth: Vec::new(),
                });
            }
            if finished {
                note(watch, now, &format!("done: {laps} lap(s), on the pad"));
                return Ok(FlightEnd::Done { laps });
            }
            heard |= vehicle.link_up();
            if !window_sent
                && !cfg.dry_run
                && vehicle.link_up()
                && vehicle.fence_accepted()
                && vehicle.home_offset_m().is_some()
            {
                window_sent = true;
                mission.handle_input(now, Input::PatrolWindow { dusk, dawn });
            }
            // The service's one night: over once docked after its dawn.
            if cfg.night.is_some()
                && window_sent
                && now >= dawn
                && mission.flight_status() == guard_core::mission::FlightStatus::Docked
            {
                note(
                    watch,
                    now,
                    &format!("dawn: {laps} lap(s) tonight, on the pad"),
                );
                return Ok(FlightEnd::NightDone { laps });
            }
            // Dusk to dawn, night after night.
            if window_sent && cfg.window_h.is_none() && cfg.night.is_none() && now >= dawn {
                (dusk, dawn) = tonight(now)?;
                note(
                    watch,
                    now,
                    &format!(
                        "next patrol window opens at dusk, in {:.0} min",
                        dusk.since(now).as_secs_f64() / 60.0
                    ),
                );
                mission.handle_input(now, Input::PatrolWindow { dusk, dawn });
            }
            if !heard && started.elapsed().as_secs_f64() > cfg.connect_timeout_s {
                return Err(FlightError::NoHeartbeat {
                    link: cfg.link.clone(),
                    timeout_s: cfg.connect_timeout_s,
                });
            }
            if cfg.dry_run && vehicle.fence_accepted() && vehicle.home_offset_m().is_some() {
                let off = vehicle.home_offset_m().unwrap_or(f64::NAN);
                let mut lines = vec![format!(
                    "dry run: PX4 in {} ({}), geofence accepted, home {:.1} m from the station (limit {:.1} m)",
                    vehicle.mode(),
                    if vehicle.armed() { "armed" } else { "disarmed" },
                    off,
                    cfg.max_home_offset_m
                )];
                if off > cfg.max_home_offset_m {
                    return Err(FlightError::HomeTooFar { offset_m: off });
                }
                if camera.is_some() || dry_tag.is_some() {
                    // Give the camera a moment for its first frame.
                    let waited = std::time::Instant::now();
                    while dry_tag.is_none() && waited.elapsed() < std::time::Duration::from_secs(5)
                    {
                        match camera.as_ref().map(|c| c.poll()) {
                            Some(Polled::Frame(Ok(f))) => dry_tag = Some(tag_report(&f)),
                            Some(Polled::Frame(Err(e))) => dry_tag = Some(format!("camera: {e}")),
                            Some(Polled::Empty) => {
                                std::thread::sleep(std::time::Duration::from_millis(20))
                            }
                            Some(Polled::Ended) | None => break,
                        }
                    }
                    lines.push(
                        dry_tag
                            .clone()
                            .unwrap_or_else(|| "camera: no frame within 5 s".into()),
                    );
                }
                lines.push(format!(
                    "would take off at {} and fly {} of the {:.0} m tour at {:.0} m, then land on the pad; nothing was armed",
                    if dusk > now { "dusk" } else { "once" },
                    cfg.laps
                        .map_or("laps until dawn".to_string(), |n| format!("{n} lap(s)")),
                    tour_len,
                    mission.assignment().altitude_m
                ));
                return Ok(FlightEnd::DryRun { lines });
            }
            // Wait for bytes or the next deadline.
            let next = vehicle
                .poll_timeout()
                .min(mission.poll_timeout().unwrap_or(vehicle.poll_timeout()));
            let wait = clock.wall(next.since(clock.now()));
            if let Some(bytes) = link.recv(wait) {
                let now = clock.now();
                if bytes.is_empty() {
                    return Err(FlightError::LinkClosed(cfg.link.clone()));
                }
                codec.push(&bytes);
                while let Some(r) = codec.next_frame() {
                    match r {
                        Ok((h, m)) => vehicle.handle_message(now, h.system_id, &m),
                        Err(e) => {
                            frame_errors += 1;
                            if frame_errors <= 5 || frame_errors.is_multiple_of(100) {
                                note(watch, now, &format!("link: {e} ({frame_errors} so far)"));
                            }
                        }
                    }
                }
            }
            if let Some((l, codec)) = &mut dock
                && let Some(bytes) = l.recv(std::time::Duration::ZERO)
            {
                let now = clock.now();
                for r in codec.push(&bytes) {
                    match r {
                        Ok(i) if !cfg.dry_run => mission.handle_input(now, i),
                        Ok(_) => {}
                        Err(e) => note(watch, now, &format!("dock: {e}")),
                    }
                }
            }
        }
    };
    let flown = flight();
    // What the last pump left.
    pass_records(&mut mission, &mut record_time, watch);
    if tag_frames.0 > 0 {
        let (n, found, total_ms) = tag_frames;
        let ms = total_ms / n as f64;
        let at = clock.since_start_s(clock.now());
        watch.note(
            at,
            &format!(
                "simulated camera: {n} frame(s), the tag found in {found}, {ms:.0} ms a frame to render and search"
            ),
        );
    }
    flown
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn docking_given_up_says_where_the_drone_is() {
        let beside = docking_abandoned(Some([108.2, 150.1]), [105.0, 150.0]).to_string();
        assert!(beside.contains("down 3.2 m from its pad"), "{beside}");
        assert!(beside.contains("bring it to the pad"), "{beside}");
        let on = docking_abandoned(Some([105.02, 150.0]), [105.0, 150.0]).to_string();
        assert!(on.contains("down on its pad"), "{on}");
        assert!(on.contains("look at the contacts"), "{on}");
        let unknown = docking_abandoned(None, [105.0, 150.0]).to_string();
        assert!(
            unknown.contains("where its last landing ended"),
            "{unknown}"
        );
    }
}
