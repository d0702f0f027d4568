//! `guard fly`: the mission core in real time against PX4 over MAVLink 2,
//! with the dock controller when there is one. This file owns the clock
//! and the sockets; every decision is the core's, every translation the
//! adapters'. Each decision is logged on stderr as it happens, and the
//! event log (`--log`) is written however the flight ends.
//!
//! When PX4 takes the vehicle (the core's takeover rules), `guard fly`
//! keeps running while PX4 flies; it stops once the drone is down and the
//! core will not fly again by itself: after a pilot's or a ground
//! station's takeover (exit 0, on the pad) or a landing away from the pad
//! (exit 3, see [`Stopped`]).

use crate::season_cmd::read_scenario;
use crate::sim_camera::SimCamera;
use anyhow::{Context, Result, bail};
use glam::DVec2;
use guard_adapters::camera::{CameraThread, Polled, Source};
use guard_adapters::dock::DockCodec;
use guard_adapters::px4::codec::Codec;
use guard_adapters::px4::link::Link;
use guard_adapters::px4::vehicle::{Precision, Px4Vehicle, VehicleConfig};
use guard_core::camera::Intrinsics;
use guard_core::farm::Farm;
use guard_core::mission::{
    Assignment, ChargerState, Command, DockStatus, Event, Input, Mission, TakeoverCause, takeover,
};
use guard_core::plan::airspace::Clearance;
use guard_core::plan::energy::LinearEnergyModel;
use guard_core::time::{Duration, Timestamp};
use guard_render::{LightKind, Marker};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `guard fly` was asked.
pub struct FlyArgs {
    /// MAVLink link URL.
    pub link: String,
    /// A plan JSON from `guard plan` (default: plan the farm now).
    pub plan: Option<PathBuf>,
    /// Fly this many laps, then land and stop.
    pub laps: Option<u64>,
    /// Dock controller: `tcp:HOST:PORT` or `serial:DEV:BAUD`.
    pub dock: Option<String>,
    /// Signing key file (32 raw bytes or 64 hex digits).
    pub signing_key: Option<PathBuf>,
    /// Turn signing off.
    pub no_signing: bool,
    /// Connect, check, say what would happen; never arm.
    pub dry_run: bool,
    /// Scenario (its [plan] and [mission] sections).
    pub scenario: Option<PathBuf>,
    /// Which drone of the plan, from 1.
    pub drone: usize,
    /// Patrol from now for this many hours instead of dusk to dawn.
    pub window_h: Option<f64>,
    /// Simulation speed factor (SITL only; 1 for real flights).
    pub time_scale: f64,
    /// Write the event log here (the twin's format).
    pub log: Option<PathBuf>,
    /// PX4's home must be within this of the station, metres.
    pub max_home_offset_m: f64,
    /// Give up when PX4 is not heard for this long at start, seconds.
    pub connect_timeout_s: f64,
    /// Also upload the tour as a PX4 mission (a fall-back for flight
    /// without offboard).
    pub upload_mission: bool,
    /// Camera frames from this folder or video file.
    pub frames: Option<PathBuf>,
    /// Loop the recorded frames.
    pub frames_loop: bool,
    /// A live V4L2 camera device.
    pub camera: Option<PathBuf>,
    /// WIDTHxHEIGHT to ask the camera for.
    pub camera_size: Option<String>,
    /// A simulated downward camera in this light, for precision landing
    /// against PX4 SITL.
    pub sim_camera: Option<String>,
    /// Frames a second.
    pub fps: f64,
    /// Detector model.
    pub model: PathBuf,
}

/// The flight ended where only a person can go on: the drone is on the
/// ground away from its pad. `guard` exits with `code`.
#[derive(Debug)]
pub struct Stopped {
    /// The exit code.
    pub code: u8,
    /// What happened and what to do.
    pub message: String,
}

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Stopped {}

struct Clock {
    t0: Timestamp,
    i0: Instant,
    scale: f64,
}

impl Clock {
    fn now(&self) -> Timestamp {
        self.t0 + Duration::from_secs_f64(self.i0.elapsed().as_secs_f64() * self.scale)
    }
    fn wall(&self, d: Duration) -> std::time::Duration {
        std::time::Duration::from_secs_f64((d.as_secs_f64() / self.scale).clamp(0.0, 0.05))
    }
}

/// Opens a V4L2 camera before flight, so that a bad device is refused on
/// the ground; gives the source and its description for the log.
#[cfg(feature = "v4l2")]
fn open_device(dev: &Path, size: Option<&str>) -> Result<(Source, String)> {
    use guard_adapters::camera::v4l2;
    let size = size
        .map(v4l2::parse_size)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--camera-size: {e}"))?;
    let spec = v4l2::DeviceSpec {
        path: dev.to_path_buf(),
        size,
    };
    let cap = v4l2::Capturer::open(&spec).map_err(|e| anyhow::anyhow!("--camera: {e}"))?;
    let from = cap.description.clone();
    Ok((Source::Device(cap), from))
}

/// Without the `v4l2` feature there is no live capture: says how to get it.
#[cfg(not(feature = "v4l2"))]
fn open_device(dev: &Path, _size: Option<&str>) -> Result<(Source, String)> {
    bail!(
        "--camera {}: this guard is built without V4L2 capture; build it with `cargo build --release --features v4l2` (needs libclang: scripts/setup.sh installs it)",
        dev.display()
    )
}

/// Starts the camera and detector when a source is given; without one the
/// mission flies with its detector watchdog off and sees no deer.
fn start_camera(
    a: &FlyArgs,
    cfg: &mut guard_core::mission::MissionConfig,
) -> Result<Option<CameraThread>> {
    if !(a.fps.is_finite() && (0.1..=120.0).contains(&a.fps)) {
        bail!("--fps {}: expected 0.1..=120", a.fps);
    }
    let (source, from) = if let Some(dev) = &a.camera {
        open_device(dev, a.camera_size.as_deref())?
    } else if let Some(path) = &a.frames {
        let source =
            Source::recorded(path, a.frames_loop).map_err(|e| anyhow::anyhow!("--frames: {e}"))?;
        (source, path.display().to_string())
    } else {
        cfg.require_detector = false;
        eprintln!("no camera: flying without the detector; no deer will be seen");
        return Ok(None);
    };
    let threshold =
        guard_adapters::onnx::read_card(&a.model)?.map_or(cfg.confidence_threshold, |c| c.threshold);
    cfg.confidence_threshold = threshold;
    let det = crate::detect_cmd::load(&a.model, 2, threshold)
        .with_context(|| format!("--model {}", a.model.display()))?;
    eprintln!(
        "camera: frames from {from} at {} fps, detector {} (input {} px, threshold {threshold:.3})",
        a.fps,
        a.model.display(),
        det.input_side()
    );
    // Frames a second of mission time (faster than the wall at --time-scale).
    // A dry run also looks for the dock's tag, to say whether the camera
    // sees the pad.
    let tags = a.dry_run.then_some(DOCK_TAG_DICT);
    Ok(Some(CameraThread::spawn(
        source,
        det,
        a.fps * a.time_scale,
        tags,
    )))
}

/// The simulated downward camera's frames.
const SIM_CAMERA: Intrinsics = Intrinsics {
    width_px: 640,
    height_px: 480,
    hfov_deg: 70.0,
};

/// The dock's ArUco dictionary (the pad's tag: `guard render` draws
/// DICT_4X4_50 id 0 by default).
const DOCK_TAG_DICT: guard_core::vision::aruco::Dictionary =
    guard_core::vision::aruco::Dictionary::Dict4x4_50;

/// What a dry run says of the camera's first frame: whether the dock's tag
/// is in view.
fn tag_report(f: &guard_adapters::camera::Detected) -> String {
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

/// Recent positions from telemetry, for the camera pose at a frame's time:
/// the position then, PX4's heading (ATTITUDE; the direction of motion
/// until one arrives), the gimbal's pitch.
#[derive(Default)]
struct PoseHistory {
    points: std::collections::VecDeque<(Timestamp, [f64; 3])>,
    heading_rad: f64,
}

impl PoseHistory {
    fn push(&mut self, t: Timestamp, p: [f64; 3], yaw_rad: Option<f64>) {
        if let Some(y) = yaw_rad {
            self.heading_rad = y;
        } else if let Some((_, q)) = self.points.back() {
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            if dx.hypot(dy) > 0.05 {
                self.heading_rad = dy.atan2(dx);
            }
        }
        self.points.push_back((t, p));
        while self.points.len() > 200 {
            self.points.pop_front();
        }
    }

    fn camera_at(&self, t: Timestamp, pitch_deg: f64) -> Option<guard_core::camera::CameraPose> {
        let (_, p) = self
            .points
            .iter()
            .rev()
            .find(|(s, _)| *s <= t)
            .or(self.points.front())?;
        Some(guard_core::camera::CameraPose {
            position_m: *p,
            yaw_rad: self.heading_rad,
            pitch_rad: pitch_deg.to_radians(),
        })
    }
}

fn read_key(path: &PathBuf) -> Result<[u8; 32]> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("cannot read signing key {}", path.display()))?;
    let text = String::from_utf8_lossy(&bytes);
    let hex = text.trim();
    let mut key = [0u8; 32];
    if bytes.len() == 32 {
        key.copy_from_slice(&bytes);
        return Ok(key);
    }
    if hex.len() == 64 && hex.chars().all(|c| c.is_ascii_hexdigit()) {
        for (k, b) in key.iter_mut().enumerate() {
            *b = u8::from_str_radix(&hex[2 * k..2 * k + 2], 16).context("hex digit")?;
        }
        return Ok(key);
    }
    bail!(
        "signing key {} must be 32 raw bytes or 64 hex digits (it has {} bytes)",
        path.display(),
        bytes.len()
    )
}

/// The drone's tour from a plan JSON written by `guard plan`.
fn assignment_from_plan_json(farm: &Farm, path: &PathBuf, drone: usize) -> Result<Assignment> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read plan {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("plan {} is not JSON", path.display()))?;
    let bad = |what: &str| anyhow::anyhow!("plan {}: {what}", path.display());
    let wps: Vec<DVec2> = v["coverage_waypoints_local_m"]
        .as_array()
        .ok_or_else(|| bad("no coverage_waypoints_local_m"))?
        .iter()
        .map(|p| Some(DVec2::new(p.get(0)?.as_f64()?, p.get(1)?.as_f64()?)))
        .collect::<Option<_>>()
        .ok_or_else(|| bad("a waypoint is not [x, y]"))?;
    let drones = v["drones"].as_array().ok_or_else(|| bad("no drones"))?;
    let order_of = |d: &serde_json::Value| -> Option<Vec<DVec2>> {
        d["waypoint_order"]
            .as_array()?
            .iter()
            .map(|k| wps.get(k.as_u64()? as usize).copied())
            .collect()
    };
    let me = drones
        .get(drone - 1)
        .ok_or_else(|| bad(&format!("has {} drone(s), not drone {drone}", drones.len())))?;
    let station_id = me["station"]
        .as_str()
        .ok_or_else(|| bad("drone without a station"))?;
    let station = farm
        .station(station_id)
        .ok_or_else(|| bad(&format!("station '{station_id}' is not on the farm")))?;
    let num = |key: &str| v[key].as_f64().ok_or_else(|| bad(&format!("no {key}")));
    Ok(Assignment {
        drone,
        station_m: station.position,
        altitude_m: me["altitude_m"]
            .as_f64()
            .ok_or_else(|| bad("no altitude_m"))?,
        tour_m: order_of(me).ok_or_else(|| bad("waypoint_order refers to missing waypoints"))?,
        others_m: drones
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != drone - 1)
            .filter_map(|(_, d)| order_of(d))
            .flatten()
            .collect(),
        clearance: Clearance {
            horizontal_m: num("clearance_m")?,
            vertical_m: num("vertical_clearance_m")?,
        },
        boundary_margin_m: num("boundary_margin_m")?,
        energy: LinearEnergyModel {
            kj_per_m: v["energy_model"]["kj_per_m"]
                .as_f64()
                .ok_or_else(|| bad("no energy_model.kj_per_m"))?,
            kj_per_deg: v["energy_model"]["kj_per_deg"]
                .as_f64()
                .ok_or_else(|| bad("no energy_model.kj_per_deg"))?,
        },
    })
}

fn stamp(clock: &Clock, now: Timestamp) -> String {
    format!("[{:9.2} s]", now.since(clock.t0).as_secs_f64())
}

/// Run `guard fly`.
pub fn run(farm: &Farm, a: &FlyArgs) -> Result<()> {
    if !(a.time_scale > 0.0 && a.time_scale <= 100.0) {
        bail!("--time-scale {} must be in (0, 100]", a.time_scale);
    }
    if a.drone == 0 {
        bail!("--drone counts from 1");
    }
    let (sc, _) = read_scenario(a.scenario.as_deref())?;
    let assignment = match &a.plan {
        Some(p) => assignment_from_plan_json(farm, p, a.drone)?,
        None => {
            let mut pc = sc.plan.clone();
            pc.drones = pc.drones.max(a.drone);
            let plan = guard_core::plan::plan(farm, &pc).context("planning the farm")?;
            Assignment::from_plan(&plan, farm, a.drone - 1)
                .ok_or_else(|| anyhow::anyhow!("the plan has no drone {}", a.drone))?
        }
    };
    let key = match (&a.signing_key, a.no_signing) {
        (Some(_), true) => bail!("--signing-key and --no-signing contradict each other"),
        (Some(p), false) => Some(read_key(p)?),
        (None, true) => None,
        (None, false) => bail!(
            "MAVLink signing is on by default: give --signing-key FILE, or --no-signing to fly without it"
        ),
    };
    let sim_light = a
        .sim_camera
        .as_deref()
        .map(|l| LightKind::parse(l).map_err(|e| anyhow::anyhow!("--sim-camera: {e}")))
        .transpose()?;
    let mut sim_camera = match sim_light {
        Some(light) => {
            let cam = SimCamera::spawn(farm, SIM_CAMERA, Marker::default(), light, 0.1)?;
            eprintln!(
                "simulated downward camera: {}x{} px, {:.0} deg, {} light, rendered from PX4 SITL's truth; landing on the dock's tag",
                SIM_CAMERA.width_px,
                SIM_CAMERA.height_px,
                SIM_CAMERA.hfov_deg,
                light.name()
            );
            Some(cam)
        }
        None => None,
    };
    let mut link = Link::open(&a.link)?;
    let mut codec = Codec::new(245, 191, key);
    let clock = Clock {
        t0: Timestamp(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_micros() as i64)
                .unwrap_or(0),
        ),
        i0: Instant::now(),
        scale: a.time_scale,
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
            target_system: 1,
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
            max_home_offset_m: a.max_home_offset_m,
            fence_inclusion: farm.boundary.outer.clone(),
            fence_exclusions: exclusions,
            mission_tour: a.upload_mission.then(|| assignment.tour_m.clone()),
            mission_altitude_m: assignment.altitude_m,
            precision: sim_light.map(|_| Precision {
                landing: sc.landing.controller,
                divert_offset_m: DVec2::from_array(sc.landing.divert_offset_m),
            }),
            ask_truth: sim_light.is_some(),
        },
        now,
    );
    let tour_len: f64 = {
        let mut p = assignment.station_m;
        let mut l = 0.0;
        for q in assignment
            .tour_m
            .iter()
            .chain(std::iter::once(&assignment.station_m))
        {
            l += p.distance(*q);
            p = *q;
        }
        l
    };
    eprintln!(
        "guard fly: drone {} from ({:.1}, {:.1}) at {:.0} m, {} waypoints, {:.0} m a lap; link {}; signing {}",
        assignment.drone,
        assignment.station_m.x,
        assignment.station_m.y,
        assignment.altitude_m,
        assignment.tour_m.len(),
        tour_len,
        a.link,
        if key.is_some() { "on" } else { "OFF" }
    );
    let mut mission_cfg = sc.mission.clone();
    let mut camera = start_camera(a, &mut mission_cfg)?;
    let mut poses = PoseHistory::default();
    let camera_pitch_deg = mission_cfg.camera_pitch_deg;
    let intrinsics = mission_cfg.camera;
    let mut frames_seen = 0u64;
    // The simulated camera's frames: how many, with the tag, milliseconds.
    let mut sim_frames = (0u64, 0u64, 0.0f64);
    // A dry run's word on the dock's tag, from the first frame.
    let mut dry_tag: Option<String> = None;
    let mut last_alive: Option<Timestamp> = None;
    let mut mission =
        Mission::new(farm, assignment, mission_cfg).context("setting up the mission")?;
    let mut dock = match &a.dock {
        Some(url) => Some((Link::open(url)?, DockCodec::new())),
        None => None,
    };
    let mut log = guard_twin::log::EventLog::new(a.log.is_some());
    // The event log goes to its file line by line, flushed, so that a
    // killed flight keeps its record.
    let mut log_file = match &a.log {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create folder {}", dir.display()))?;
            }
            Some(
                std::fs::File::create(path)
                    .with_context(|| format!("cannot write the event log {}", path.display()))?,
            )
        }
        None => None,
    };
    let tonight = |t: Timestamp| -> Result<(Timestamp, Timestamp)> {
        let o = farm.frame.origin;
        let n = guard_core::sun::current_or_next_night(t, o.lat_deg, o.lon_deg)
            .ok_or_else(|| anyhow::anyhow!("the sun neither sets nor rises here these days"))?;
        Ok((n.dusk, n.dawn))
    };
    let (mut dusk, mut dawn) = match a.window_h {
        Some(h) => (now, now + Duration::from_secs_f64(h * 3600.0)),
        None => tonight(now)?,
    };
    // The patrol window is given once PX4 is heard and has the geofence.
    let mut window_sent = false;
    if dusk > now {
        eprintln!(
            "{} patrol window opens at dusk, in {:.0} min",
            stamp(&clock, now),
            dusk.since(now).as_secs_f64() / 60.0
        );
    }
    let mut laps = 0u64;
    let mut stopping = false;
    let mut frame_errors = 0u64;
    let started = Instant::now();
    let mut heard = false;
    let mut taken: Option<TakeoverCause> = None;
    let mut flight = || -> Result<()> {
        loop {
            let now = clock.now();
            vehicle.handle_timeout(now);
            mission.handle_timeout(now);
            // Pump until quiet.
            let mut finished = false;
            loop {
                let mut busy = false;
                while let Some(m) = vehicle.poll_transmit() {
                    busy = true;
                    let bytes = codec.encode(&m);
                    if let Err(e) = link.send(&bytes) {
                        eprintln!("{} link send failed: {e}", stamp(&clock, now));
                    }
                }
                while let Some(l) = vehicle.poll_log() {
                    eprintln!("{} px4: {l}", stamp(&clock, now));
                }
                while let Some(i) = vehicle.poll_input() {
                    busy = true;
                    if a.dry_run {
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
                            eprintln!(
                                "{} camera: no more frames (the recording ended or the camera failed)",
                                stamp(&clock, now)
                            );
                            ended = true;
                            break;
                        }
                    };
                    busy = true;
                    match r {
                        Ok(f) if !a.dry_run => {
                            frames_seen += 1;
                            let taken_at = now
                                - Duration::from_secs_f64(f.latency.as_secs_f64() * a.time_scale);
                            let Some(pose) = poses.camera_at(taken_at, camera_pitch_deg) else {
                                continue;
                            };
                            if !f.detections.is_empty() {
                                eprintln!(
                                    "{} camera: {} deer detection(s) in {} ({:.0} ms)",
                                    stamp(&clock, now),
                                    f.detections.len(),
                                    f.name,
                                    f.latency.as_secs_f64() * 1e3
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
                            mission.handle_input(
                                now,
                                Input::Frame(guard_core::mission::Frame {
                                    taken_at,
                                    camera: pose,
                                    detections,
                                }),
                            );
                        }
                        Ok(f) => {
                            if dry_tag.is_none() {
                                dry_tag = Some(tag_report(&f));
                            }
                        }
                        Err(e) => eprintln!("{} camera: {e}", stamp(&clock, now)),
                    }
                }
                if ended {
                    camera = None;
                }
                // The simulated downward camera, while a precision landing
                // wants the tag.
                if let Some(cam) = &mut sim_camera {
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
                                sim_frames.0 += 1;
                                sim_frames.1 += u64::from(seen.tag_in_camera_m.is_some());
                                sim_frames.2 += seen.took_ms;
                            }
                            Err(e) => eprintln!("{} simulated camera: {e}", stamp(&clock, now)),
                        }
                    }
                }
                if camera.is_some()
                    && !a.dry_run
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
                    eprintln!(
                        "{} core: {}",
                        stamp(&clock, now),
                        serde_json::to_string(&c).unwrap_or_default()
                    );
                    match (&c, &mut dock) {
                        (Command::StartCharge | Command::StopCharge, Some((l, _))) => {
                            if let Some(b) = DockCodec::encode(&c)
                                && let Err(e) = l.send(b)
                            {
                                eprintln!("{} dock send failed: {e}", stamp(&clock, now));
                            }
                        }
                        (Command::StartCharge, None) => {
                            eprintln!("{} no dock: not charging", stamp(&clock, now))
                        }
                        _ => vehicle.handle_command(now, &c),
                    }
                }
                while let Some(e) = mission.poll_event() {
                    busy = true;
                    eprintln!(
                        "{} event: {}",
                        stamp(&clock, now),
                        serde_json::to_string(&e).unwrap_or_default()
                    );
                    log.mission(now, mission.drone(), &e);
                    if let Some(f) = &mut log_file {
                        use std::io::Write;
                        if let Err(err) = f.write_all(&log.take_kept()).and_then(|()| f.flush()) {
                            eprintln!("{} event log: {err}", stamp(&clock, now));
                        }
                    }
                    match e {
                        Event::LapComplete { .. } => {
                            laps += 1;
                            if a.laps.is_some_and(|n| laps >= n) && !stopping {
                                stopping = true;
                                eprintln!("{} {laps} lap(s) flown: going home", stamp(&clock, now));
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
                            eprintln!(
                                "{} PX4 had the vehicle ({:?}) and it is on the pad: GUARD stays on the ground until started again",
                                stamp(&clock, now),
                                taken.unwrap_or(TakeoverCause::Operator)
                            );
                            return Ok(());
                        }
                        Event::LandedAway {
                            position_m,
                            distance_m,
                        } => {
                            return Err(Stopped {
                            code: 3,
                            message: format!(
                                "PX4 ({}) put the drone down at ({:.1}, {:.1}), {distance_m:.1} m from its pad; it stays there, disarmed: bring it to the pad, then start guard fly again",
                                taken.map_or("its own landing".to_string(), |c| format!("{c:?}")),
                                position_m[0],
                                position_m[1]
                            ),
                        }
                        .into());
                        }
                        Event::DockingAbandoned { .. } => {
                            bail!(
                                "docking abandoned: the drone is on the pad, disarmed, not charging; an operator must look at the contacts"
                            )
                        }
                        _ => {}
                    }
                }
                if !busy {
                    break;
                }
            }
            if finished {
                eprintln!("{} done: {laps} lap(s), on the pad", stamp(&clock, now));
                break;
            }
            heard |= vehicle.link_up();
            if !window_sent
                && !a.dry_run
                && vehicle.link_up()
                && vehicle.fence_accepted()
                && vehicle.home_offset_m().is_some()
            {
                window_sent = true;
                mission.handle_input(now, Input::PatrolWindow { dusk, dawn });
            }
            // Dusk to dawn, night after night.
            if window_sent && a.window_h.is_none() && now >= dawn {
                (dusk, dawn) = tonight(now)?;
                eprintln!(
                    "{} next patrol window opens at dusk, in {:.0} min",
                    stamp(&clock, now),
                    dusk.since(now).as_secs_f64() / 60.0
                );
                mission.handle_input(now, Input::PatrolWindow { dusk, dawn });
            }
            if !heard && started.elapsed().as_secs_f64() > a.connect_timeout_s {
                bail!(
                    "no heartbeat from PX4 on {} within {:.0} s",
                    a.link,
                    a.connect_timeout_s
                );
            }
            if a.dry_run && vehicle.fence_accepted() && vehicle.home_offset_m().is_some() {
                let off = vehicle.home_offset_m().unwrap_or(f64::NAN);
                println!(
                    "dry run: PX4 in {} ({}), geofence accepted, home {:.1} m from the station (limit {:.1} m)",
                    vehicle.mode(),
                    if vehicle.armed() { "armed" } else { "disarmed" },
                    off,
                    a.max_home_offset_m
                );
                if off > a.max_home_offset_m {
                    bail!("PX4's home is {off:.1} m from the station: refusing to fly");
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
                    println!(
                        "{}",
                        dry_tag.as_deref().unwrap_or("camera: no frame within 5 s")
                    );
                }
                println!(
                    "would take off at {} and fly {} of the {:.0} m tour at {:.0} m, then land on the pad; nothing was armed",
                    if dusk > now { "dusk" } else { "once" },
                    a.laps
                        .map_or("laps until dawn".to_string(), |n| format!("{n} lap(s)")),
                    tour_len,
                    mission.assignment().altitude_m
                );
                break;
            }
            // Wait for bytes or the next deadline.
            let next = vehicle
                .poll_timeout()
                .min(mission.poll_timeout().unwrap_or(vehicle.poll_timeout()));
            let wait = clock.wall(next.since(clock.now()));
            if let Some(bytes) = link.recv(wait) {
                let now = clock.now();
                if bytes.is_empty() {
                    bail!("link {} closed", a.link);
                }
                codec.push(&bytes);
                while let Some(r) = codec.next_frame() {
                    match r {
                        Ok((h, m)) => vehicle.handle_message(now, h.system_id, &m),
                        Err(e) => {
                            frame_errors += 1;
                            if frame_errors <= 5 || frame_errors.is_multiple_of(100) {
                                eprintln!(
                                    "{} link: {e} ({frame_errors} so far)",
                                    stamp(&clock, now)
                                );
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
                        Ok(i) if !a.dry_run => mission.handle_input(now, i),
                        Ok(_) => {}
                        Err(e) => eprintln!("{} dock: {e}", stamp(&clock, now)),
                    }
                }
            }
        }
        Ok(())
    };
    let flown = flight();
    if sim_frames.0 > 0 {
        let (n, found, total_ms) = sim_frames;
        let ms = total_ms / n as f64;
        eprintln!(
            "simulated camera: {n} frame(s), the tag found in {found}, {ms:.0} ms a frame to render and search"
        );
    }
    if let Some(path) = &a.log {
        let (hash, _) = log.finish();
        eprintln!("event log {} (sha256 {hash})", path.display());
    }
    flown
}
