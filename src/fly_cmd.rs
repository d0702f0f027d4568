//! `guard fly`: the real-time driver (`guard_adapters::flight`) against
//! PX4 over MAVLink 2, with the dock controller when there is one, and the
//! ground station attached on request (`--serve`). This file parses and
//! prints: it reads the plan, the key and the scenario, opens the camera,
//! logs each decision on stderr as it happens, and writes the event log
//! (`--log`) line by line, so it is whole however the flight ends.
//!
//! Exits 3 when PX4 put the drone down away from its pad (see
//! [`Stopped`]): only a person can go on from there.

use crate::season_cmd::read_scenario;
use crate::sim_camera::SimCamera;
use crate::station::{StationArgs, operator_input, start_station, station_map};
use anyhow::{Context, Result, bail};
use glam::DVec2;
use guard_adapters::camera::{CameraThread, Source};
use guard_adapters::flight::{
    DOCK_TAG_DICT, FlightConfig, FlightEnd, FlightError, SimWorld, TagCamera, Watch, fly,
    lap_length_m,
};
use guard_adapters::px4::vehicle::Precision;
use guard_adapters::record::{DroneSetup, RecordWriter, Setup};
use guard_adapters::service::watchdog::Watchdog;
use guard_core::camera::Intrinsics;
use guard_core::farm::Farm;
use guard_core::mission::{Assignment, Event, Input, Snapshot};
use guard_core::plan::airspace::Clearance;
use guard_core::plan::energy::LinearEnergyModel;
use guard_core::time::Timestamp;
use guard_render::{LightKind, Marker};
use guard_station::{Hub, Order};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
    /// Drones on the farm, when the plan is made at start (default: the
    /// scenario's).
    pub drones: Option<usize>,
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
    /// PX4's MAVLink system id.
    pub system_id: u8,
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
    /// A hardware-in-the-loop twin against PX4 SITL: the twin's deer of
    /// this seed and night (YYYY-MM-DD) in the patrol camera.
    pub sim_deer: Option<(u64, String)>,
    /// With `sim_deer`: frames with a deer in view rendered and run
    /// through `model`, not drawn from the sensing table.
    pub sim_deer_render: bool,
    /// Each step of the landing's servo in the log.
    pub landing_trace: bool,
    /// Frames a second.
    pub fps: f64,
    /// Detector model.
    pub model: PathBuf,
    /// With a live camera, fly a model without a figure on real photos.
    pub allow_unproven_model: bool,
    /// Attach the ground station: serve it here while flying.
    pub serve: Option<StationArgs>,
    /// Or feed a station that outlives the flight (the service's, served
    /// between nights too).
    pub station: Option<Attached>,
    /// Write a flight record (MCAP) here.
    pub record: Option<PathBuf>,
    /// The farm map's text, for the record.
    pub farm_geojson: String,
    /// The service's: fly this one night (dusk, dawn), then end docked.
    pub night: Option<(Timestamp, Timestamp)>,
    /// The service's: mission time at start (a simulator's calendar).
    pub start_at: Option<Timestamp>,
    /// The service's watchdog, fed each turn of the control loop.
    pub watchdog: Option<Arc<Watchdog>>,
    /// Fault injection for the watchdog's test: the control loop hangs
    /// this many wall seconds after start.
    pub hang_after_s: Option<f64>,
    /// The service's: a record or event log that cannot be created (a
    /// full disk) is left out, said on stderr, instead of refusing to fly.
    pub records_optional: bool,
    /// The places learned as clutter: read at start, written as they are
    /// learned (`clutter_file`), so that the next flight knows them.
    pub clutter_map: Option<PathBuf>,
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

/// A live camera's default model: the only one whose card has a figure on
/// real photographs.
pub const LIVE_CAMERA_MODEL: &str = "fixtures/models/deer-low-yolov5nu.onnx";

/// The default model on rendered and recorded frames: the patrol's.
pub const PATROL_MODEL: &str = "fixtures/models/deer-yolov8n.onnx";

/// The model flown when none is named: with a live camera the one proven
/// on real photographs, else the patrol's. In a checkout it is the
/// repository's file; an installed guard (the package: /usr/bin/guard)
/// finds it in its share folder (/usr/share/guard/models). When neither
/// is there, the repository's path, for the error to name.
pub fn default_model(live_camera: bool) -> PathBuf {
    let repo = Path::new(if live_camera {
        LIVE_CAMERA_MODEL
    } else {
        PATROL_MODEL
    });
    if repo.exists() {
        return repo.to_path_buf();
    }
    let installed = std::env::current_exe().ok().and_then(|exe| {
        let prefix = exe.parent()?.parent()?;
        Some(prefix.join("share/guard/models").join(repo.file_name()?))
    });
    match installed {
        Some(p) if p.exists() => p,
        _ => repo.to_path_buf(),
    }
}

/// The least mAP@0.5 on real photographs (its card's `real_validation`)
/// a model needs to fly on a live camera without `--allow-unproven-model`.
pub const MIN_REAL_MAP50: f64 = 0.5;

/// A live camera sees real deer: a model whose card gives no figure on
/// real photographs (`real_validation`), or one under [`MIN_REAL_MAP50`],
/// is refused unless the operator says so, and then flown with a warning.
fn check_proven_on_real(a: &FlyArgs) -> Result<()> {
    if a.camera.is_none() {
        return Ok(());
    }
    let Some(why) = unproven_on_real(&a.model)? else {
        return Ok(());
    };
    if a.allow_unproven_model {
        eprintln!(
            "WARNING: --model {}: {why}; flying it on a live camera as --allow-unproven-model asks",
            a.model.display()
        );
        return Ok(());
    }
    bail!(
        "--model {}: {why}, and a live camera sees real deer; use --model {LIVE_CAMERA_MODEL} (the default with --camera), or --allow-unproven-model to fly it anyway",
        a.model.display()
    )
}

/// Why `model`'s card does not show it sees real deer ([`MIN_REAL_MAP50`]
/// on real photographs), or `None` when it does.
pub fn unproven_on_real(model: &Path) -> Result<Option<String>> {
    let card = guard_adapters::onnx::read_card(model)?;
    let real = card
        .as_ref()
        .and_then(|c| c.rest.get("real_validation"))
        .and_then(|r| r.get("map50"))
        .and_then(|m| m.as_f64());
    let why = match (&card, real) {
        (_, Some(m)) if m >= MIN_REAL_MAP50 => return Ok(None),
        (_, Some(m)) => format!(
            "its card gives mAP@0.5 {m:.3} on real photographs, under {MIN_REAL_MAP50}: it is nearly blind to real deer"
        ),
        (Some(_), None) => {
            "its card has no figure on real photographs (real_validation)".to_string()
        }
        (None, None) => {
            "it has no card, so nothing says how it does on real photographs".to_string()
        }
    };
    Ok(Some(why))
}

/// The flight's detector: `--model` at its card's thresholds and tiling.
/// The detector holds each frame to its light's threshold; the core's
/// filter (`cfg`) is set to the lowest, so it never drops what the
/// detector kept.
fn flight_detector(
    a: &FlyArgs,
    cfg: &mut guard_core::mission::MissionConfig,
) -> Result<(
    guard_adapters::onnx::Detector,
    guard_adapters::onnx::Thresholds,
)> {
    let (threshold, _) = crate::detect_cmd::thresholds(&a.model, None, cfg.confidence_threshold)?;
    cfg.confidence_threshold = threshold.lowest();
    let tiles = crate::detect_cmd::tiling(&a.model, crate::detect_cmd::TileArg::Card)?;
    let det = crate::detect_cmd::load(&a.model, 2, threshold, tiles)
        .with_context(|| format!("--model {}", a.model.display()))?;
    Ok((det, threshold))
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
    check_proven_on_real(a)?;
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
    let (det, threshold) = flight_detector(a, cfg)?;
    eprintln!(
        "camera: frames from {from} at {} fps, detector {} (input {} px, threshold {threshold}{})",
        a.fps,
        a.model.display(),
        det.input_side(),
        det.config()
            .tiling
            .map_or(String::new(), |t| format!(", tiles of {} px", t.tile_px)),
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

pub fn read_key(path: &PathBuf) -> Result<[u8; 32]> {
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
fn assignment_from_plan_json(farm: &Farm, path: &Path, drone: usize) -> Result<Assignment> {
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

/// A station's side the flight feeds: its hub, and the operators' orders.
#[derive(Clone)]
pub struct Attached {
    /// What the station shows.
    pub hub: Arc<Hub>,
    /// What its operators send.
    pub orders: Arc<std::sync::Mutex<std::sync::mpsc::Receiver<Order>>>,
}

impl std::fmt::Debug for Attached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Attached")
    }
}

/// What `guard fly` shows of the flight: each line on stderr with its
/// time, the event log to its file, and the station's hub when attached.
struct CliWatch {
    log: guard_twin::log::EventLog,
    log_file: Option<std::fs::File>,
    station: Option<Attached>,
    record: Option<RecordWriter>,
    watchdog: Option<Arc<Watchdog>>,
    /// When the loop is to hang (the watchdog's test).
    hang_at: Option<std::time::Instant>,
    /// Where the places learned as clutter are kept.
    clutter_file: Option<PathBuf>,
}

impl Watch for CliWatch {
    fn alive(&mut self) {
        if self.hang_at.is_some_and(|t| std::time::Instant::now() >= t) {
            eprintln!("fault injection: the control loop hangs now");
            loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            }
        }
        if let Some(w) = &self.watchdog {
            w.feed();
        }
    }

    fn note(&mut self, at_s: f64, text: &str) {
        eprintln!("[{at_s:9.2} s] {text}");
    }

    fn event(&mut self, now: Timestamp, drone: usize, e: &Event) {
        self.log.mission(now, drone, e);
        let bytes = self.log.take_kept();
        if let Some(f) = &mut self.log_file
            && let Err(err) = f.write_all(&bytes).and_then(|()| f.flush())
        {
            eprintln!("event log: {err}");
        }
        if let Some(s) = &self.station {
            s.hub.publish_log(&bytes);
        }
        if let Some(r) = &mut self.record {
            r.log_line(now, &String::from_utf8_lossy(&bytes));
        }
    }

    fn clutter_map(&mut self, map: &guard_core::vision::ClutterMap) {
        if let Some(path) = &self.clutter_file
            && let Err(e) = crate::clutter_file::write(path, map)
        {
            eprintln!("clutter map {}: not written: {e}", path.display());
        }
    }

    fn snapshot(&mut self, s: &Snapshot) {
        if let Some(st) = &self.station {
            st.hub.publish_state(s);
        }
        if let Some(r) = &mut self.record {
            for d in &s.drones {
                r.snapshot(s.time, d);
            }
        }
    }

    fn frame(
        &mut self,
        t: Timestamp,
        drone: usize,
        image: &guard_adapters::onnx::RgbImage,
        detections: &[guard_core::vision::Detection],
    ) {
        if self.station.is_none() && self.record.is_none() {
            return;
        }
        let jpeg = match crate::jpeg::encode(image.width, image.height, &image.data) {
            Ok(j) => j,
            Err(e) => {
                eprintln!("camera frame for the station: {e}");
                return;
            }
        };
        if let Some(r) = &mut self.record {
            r.camera_image(t, drone, &jpeg, "jpeg");
        }
        if let Some(s) = &self.station {
            s.hub.publish_frame(
                jpeg,
                "image/jpeg",
                serde_json::json!({ "taken_at": t, "drone": drone, "detections": detections.len() }),
            );
        }
    }

    fn record(&mut self, drone: usize, t: Timestamp, rec: &guard_core::mission::record::Record) {
        if let Some(r) = &mut self.record {
            r.mission_record(drone, t, rec);
        }
    }

    fn operator(&mut self) -> Option<Input> {
        let s = self.station.as_ref()?;
        let o = s.orders.lock().ok()?.try_recv().ok()?;
        eprintln!(
            "station: operator #{} from {}: {:?}",
            o.id, o.from, o.request
        );
        Some(operator_input(o.request))
    }
}

/// Drone `drone`'s part (from 1) of the plan file, or of the farm planned
/// now with the scenario's [plan] for `drones` drones (the scenario's
/// number when not given). Every drone's computer must plan for the same
/// number: a drone that planned the farm alone flies its neighbours' parts
/// too, so a drone past the plan's number is an error, never a bigger plan.
pub fn assignment(
    farm: &Farm,
    plan: Option<&Path>,
    sc: &guard_twin::Scenario,
    drone: usize,
    drones: Option<usize>,
) -> Result<Assignment> {
    match plan {
        Some(p) => assignment_from_plan_json(farm, p, drone),
        None => {
            let mut pc = sc.plan.clone();
            pc.drones = drones.unwrap_or(pc.drones);
            if pc.drones == 0 || drone > pc.drones {
                bail!(
                    "drone {drone} of a plan for {} drone(s): give the number of drones on the farm (guard fly --drones N, the service's [farm] drones = N, or the scenario's [plan] drones), the same on every drone",
                    pc.drones
                );
            }
            let plan = guard_core::plan::plan(farm, &pc).context("planning the farm")?;
            Assignment::from_plan(&plan, farm, drone - 1)
                .ok_or_else(|| anyhow::anyhow!("the plan has no drone {drone}"))
        }
    }
}

/// A file the flight writes, or (the service's `records_optional`) none,
/// said on stderr, when it cannot be created: a full disk never stops a
/// flight.
fn left_out_if<T>(optional: bool, created: Result<T>, what: &str) -> Result<Option<T>> {
    match created {
        Ok(f) => Ok(Some(f)),
        Err(e) if optional => {
            eprintln!("{e:#}: flying without {what}");
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// Run `guard fly`; how the flight ended (a dry run's lines printed).
pub fn run(farm: &Farm, a: &FlyArgs) -> Result<FlightEnd> {
    if !(a.time_scale > 0.0 && a.time_scale <= 100.0) {
        bail!("--time-scale {} must be in (0, 100]", a.time_scale);
    }
    if a.drone == 0 {
        bail!("--drone counts from 1");
    }
    let (sc, _) = read_scenario(a.scenario.as_deref())?;
    let assignment = assignment(farm, a.plan.as_deref(), &sc, a.drone, a.drones)?;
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
    eprintln!(
        "guard fly: drone {} from ({:.1}, {:.1}) at {:.0} m, {} waypoints, {:.0} m a lap; link {}; signing {}",
        assignment.drone,
        assignment.station_m.x,
        assignment.station_m.y,
        assignment.altitude_m,
        assignment.tour_m.len(),
        lap_length_m(&assignment),
        a.link,
        if key.is_some() { "on" } else { "OFF" }
    );
    let mut mission_cfg = sc.mission.clone();
    // A real vehicle is found as it is, never taken as docked.
    mission_cfg.startup_rules = true;
    let camera = start_camera(a, &mut mission_cfg)?;
    let mut sim_world = match &a.sim_deer {
        Some(_) if camera.is_some() => {
            bail!(
                "--sim-deer makes the patrol camera's frames: give it without a camera or --frames"
            )
        }
        Some((seed, date)) => {
            let date: guard_core::time::Date = date
                .parse()
                .map_err(|e| anyhow::anyhow!("--sim-deer-date {date}: {e}"))?;
            let mut w = crate::sim_world::TwinWorld::new(farm, &sc, *seed, date)?;
            // The world's frames feed the detector's watchdog.
            mission_cfg.require_detector = true;
            if a.sim_deer_render {
                let (det, threshold) = flight_detector(a, &mut mission_cfg)?;
                eprintln!(
                    "simulated world: the twin's deer of {date} (seed {seed}) rendered into the patrol camera from PX4 SITL's truth, detector {} (input {} px, threshold {threshold}); clutter from the scenario's sensing table",
                    a.model.display(),
                    det.input_side()
                );
                let r = crate::sim_patrol::PatrolRenderer::spawn(farm, sc.mission.camera, det)?;
                w = w.with_renderer(r);
            } else {
                eprintln!(
                    "simulated world: the twin's deer of {date} (seed {seed}) in the patrol camera, seen from PX4 SITL's truth through the scenario's sensing table"
                );
            }
            Some(w)
        }
        None => None,
    };
    // The event log goes to its file line by line, flushed, so that a
    // killed flight keeps its record.
    let log_file = match &a.log {
        Some(path) => {
            let created = (|| -> Result<std::fs::File> {
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("cannot create folder {}", dir.display()))?;
                }
                std::fs::File::create(path)
                    .with_context(|| format!("cannot write the event log {}", path.display()))
            })();
            left_out_if(a.records_optional, created, "the event log")?
        }
        None => None,
    };
    // The station (its own kept until the flight ends, or the service's)
    // and what feeds it.
    let (station, station_feed) = match (&a.station, &a.serve) {
        (Some(att), _) => (None, Some(att.clone())),
        (None, Some(s)) => {
            let hub = Hub::new();
            let (station, orders) = start_station(s, hub.clone(), None)?;
            let orders = Arc::new(std::sync::Mutex::new(orders));
            (Some(station), Some(Attached { hub, orders }))
        }
        (None, None) => (None, None),
    };
    if let Some(s) = &station_feed {
        let mut map = station_map(farm, std::slice::from_ref(&assignment));
        map["camera"] = serde_json::json!(mission_cfg.camera);
        s.hub.set_setup("fly", 1, map);
    }
    let record = match &a.record {
        Some(path) => {
            let created = RecordWriter::create(
                path,
                farm.frame,
                &Setup {
                    source: "fly".into(),
                    farm_geojson: a.farm_geojson.clone(),
                    drones: vec![DroneSetup {
                        assignment: assignment.clone(),
                        mission: mission_cfg.clone(),
                        policy: None,
                    }],
                },
            )
            .map_err(anyhow::Error::from);
            left_out_if(a.records_optional, created, "a record")?
        }
        None => None,
    };
    let mut watch = CliWatch {
        log: guard_twin::log::EventLog::new(
            a.log.is_some() || station_feed.is_some() || record.is_some(),
        ),
        log_file,
        station: station_feed,
        record,
        watchdog: a.watchdog.clone(),
        hang_at: a
            .hang_after_s
            .map(|s| std::time::Instant::now() + std::time::Duration::from_secs_f64(s)),
        clutter_file: a.clutter_map.clone(),
    };
    let cfg = FlightConfig {
        link: a.link.clone(),
        signing_key: key,
        dock: a.dock.clone(),
        laps: a.laps,
        window_h: a.window_h,
        night: a.night,
        start_at: a.start_at,
        time_scale: a.time_scale,
        dry_run: a.dry_run,
        max_home_offset_m: a.max_home_offset_m,
        connect_timeout_s: a.connect_timeout_s,
        system_id: a.system_id,
        upload_mission: a.upload_mission,
        precision: sim_light.map(|_| Precision {
            landing: sc.landing.controller,
            divert_offset_m: DVec2::from_array(sc.landing.divert_offset_m),
            trace: a.landing_trace,
        }),
        ask_truth: sim_light.is_some() || sim_world.is_some(),
        record: a.record.is_some(),
        keep_images: a.serve.is_some() || a.record.is_some(),
        known_clutter: a.clutter_map.as_deref().and_then(crate::clutter_file::read),
    };
    let tag_camera = sim_camera.as_mut().map(|c| c as &mut dyn TagCamera);
    let flown = fly(
        farm,
        assignment,
        mission_cfg,
        &cfg,
        camera,
        tag_camera,
        sim_world.as_mut().map(|w| w as &mut dyn SimWorld),
        &mut watch,
    );
    if let Some(w) = &sim_world {
        let (came, scared, deer_min, kg) = w.summary();
        eprintln!(
            "simulated world: {} patrol frames, {} with detections; {came} herd(s) came in, {scared} scared off; {deer_min:.0} deer-minutes in the field, {kg:.1} kg of crop eaten",
            w.frames.0, w.frames.1,
        );
        let (drawn, found, ms) = w.rendered;
        if a.sim_deer_render {
            eprintln!(
                "simulated world: {drawn} frames with deer in view rendered, the detector found something in {found}; {:.0} ms a frame to draw and detect",
                ms / drawn.max(1) as f64
            );
        }
    }
    if let (Some(r), Some(path)) = (watch.record.take(), &a.record) {
        match r.finish() {
            Ok(n) => eprintln!("flight record {} ({n} messages)", path.display()),
            Err(e) => eprintln!("{e}"),
        }
    }
    if let Some(path) = &a.log {
        let (hash, _) = watch.log.finish();
        eprintln!("event log {} (sha256 {hash})", path.display());
    }
    drop(station);
    match flown {
        Ok(FlightEnd::DryRun { lines }) => {
            for l in &lines {
                println!("{l}");
            }
            Ok(FlightEnd::DryRun { lines })
        }
        Ok(end) => Ok(end),
        Err(FlightError::LandedAway(message)) => Err(Stopped { code: 3, message }.into()),
        Err(e) => Err(e.into()),
    }
}
