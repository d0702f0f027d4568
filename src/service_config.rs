//! The service's configuration file (`guard run CONFIG`, `guard doctor
//! CONFIG`): one TOML file with the farm, the plan, the MAVLink link and
//! its signing key, the dock, the camera, the detector, the station, the
//! records folder and the calendar. Every field has a default where one
//! makes sense and a unit in its name; unknown fields are refused, and an
//! error names the file and the field. Relative paths are taken from the
//! file's folder. Only data and its checks: it starts nothing.

use anyhow::{Context, Result, bail};
use guard_core::schedule::{MonthDay, Season};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceConfig {
    /// The farm and its plan.
    pub farm: FarmSection,
    /// The flight controller.
    pub link: LinkSection,
    /// The dock controller.
    #[serde(default)]
    pub dock: DockSection,
    /// The patrol camera (or the simulator's downward camera).
    #[serde(default)]
    pub camera: CameraSection,
    /// The detector.
    #[serde(default)]
    pub detector: DetectorSection,
    /// The ground station, served while flying.
    #[serde(default)]
    pub station: Option<StationSection>,
    /// Where records and logs go, and how much disk they may take.
    pub records: RecordsSection,
    /// When to fly.
    #[serde(default)]
    pub schedule: ScheduleSection,
    /// Simulator runs only.
    #[serde(default)]
    pub sim: Option<SimSection>,
}

/// `[farm]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FarmSection {
    /// The farm map (GeoJSON).
    pub map: PathBuf,
    /// A plan from `guard plan` (default: plan the farm at start).
    #[serde(default)]
    pub plan: Option<PathBuf>,
    /// A scenario whose [plan], [mission] and [landing] sections are used.
    #[serde(default)]
    pub scenario: Option<PathBuf>,
    /// Which drone of the plan this computer flies, from 1.
    #[serde(default = "one")]
    pub drone: usize,
    /// Drones on the farm when the plan is made at start (default: the
    /// scenario's [plan] drones, else 1); the same on every drone.
    #[serde(default)]
    pub drones: Option<usize>,
}

/// `[link]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSection {
    /// MAVLink link URL (serial:/dev/ttyTHS1:921600, udpin:0.0.0.0:14540).
    pub url: String,
    /// MAVLink 2 signing key: a file of 32 bytes or 64 hex digits.
    #[serde(default)]
    pub signing_key_file: Option<PathBuf>,
    /// Sign MAVLink 2 (on unless turned off knowingly).
    #[serde(default = "yes")]
    pub signing: bool,
    /// PX4's home must be within this of the dock, metres.
    #[serde(default = "five")]
    pub max_home_offset_m: f64,
    /// Give up a start when PX4 is not heard for this long, seconds (the
    /// service tries again).
    #[serde(default = "thirty")]
    pub connect_timeout_s: f64,
    /// PX4's MAVLink system id (`MAV_SYS_ID`; SITL's instance i is i + 1).
    #[serde(default = "system_one")]
    pub system_id: u8,
}

/// `[dock]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DockSection {
    /// The dock controller: tcp:HOST:PORT or serial:DEVICE:BAUD.
    #[serde(default)]
    pub url: Option<String>,
}

/// `[camera]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// A live V4L2 camera (e.g. /dev/video0).
    #[serde(default)]
    pub device: Option<PathBuf>,
    /// WIDTHxHEIGHT to ask the camera for.
    #[serde(default)]
    pub size: Option<String>,
    /// Frames from a folder or video file instead (bench tests).
    #[serde(default)]
    pub frames: Option<PathBuf>,
    /// Start the frames again after the last.
    #[serde(default)]
    pub frames_loop: bool,
    /// Frames a second given to the detector.
    #[serde(default)]
    pub fps: Option<f64>,
    /// PX4 SITL only: the simulated downward camera's light (day, dusk,
    /// night), for landings on the dock's tag.
    #[serde(default)]
    pub sim_light: Option<String>,
}

/// `[detector]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorSection {
    /// The model (ONNX), its card beside it (default: as `guard fly`).
    #[serde(default)]
    pub model: Option<PathBuf>,
    /// Fly a model whose card has no figure on real photographs.
    #[serde(default)]
    pub allow_unproven_model: bool,
}

/// `[station]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationSection {
    /// Where to serve the page (e.g. 0.0.0.0:8780).
    pub address: String,
    /// The operators' tokens, one a line, readable by its owner only.
    pub token_file: PathBuf,
    /// Where the self-signed TLS certificate is kept (default: the
    /// records folder's `station-tls`).
    #[serde(default)]
    pub tls_dir: Option<PathBuf>,
    /// Names the station answers to beyond addresses (e.g. guard.farm.lan).
    #[serde(default)]
    pub allow_host: Vec<String>,
}

/// `[records]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordsSection {
    /// The folder for each night's flight record and event log.
    pub dir: PathBuf,
    /// The most the folder may hold, megabytes; the oldest go first.
    #[serde(default = "two_gb")]
    pub budget_mb: f64,
    /// Write a flight record (MCAP) each night.
    #[serde(default = "yes")]
    pub flight_record: bool,
}

/// `[schedule]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSection {
    /// Start a night's flight (link, checks) this long before dusk,
    /// minutes.
    #[serde(default = "ten")]
    pub lead_min: f64,
    /// The season's first evening, MM-DD.
    #[serde(default = "season_first")]
    pub season_first: String,
    /// The season's last evening, MM-DD.
    #[serde(default = "season_last")]
    pub season_last: String,
}

impl Default for ScheduleSection {
    fn default() -> Self {
        ScheduleSection {
            lead_min: ten(),
            season_first: season_first(),
            season_last: season_last(),
        }
    }
}

/// `[sim]`: a simulator's run (PX4 SITL at a speed factor, the test
/// vehicle), with compressed nights.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Mission seconds per wall second; the simulator's speed factor.
    #[serde(default = "one_f")]
    pub time_scale: f64,
    /// Length of a night, hours.
    pub night_h: f64,
    /// Length of a day between nights, hours.
    pub day_h: f64,
    /// A hardware-in-the-loop twin: the twin's deer of this seed in the
    /// patrol camera, seen from the simulator's true pose
    /// (`guard fly --sim-deer`).
    #[serde(default)]
    pub deer_seed: Option<u64>,
    /// ... on the twin's night of this date (YYYY-MM-DD).
    #[serde(default = "deer_date")]
    pub deer_date: String,
    /// ... rendered into the patrol camera and run through the detector
    /// (`guard fly --sim-deer-render`).
    #[serde(default)]
    pub deer_render: bool,
}

fn deer_date() -> String {
    "2025-07-01".into()
}

fn one() -> usize {
    1
}
fn one_f() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}
fn five() -> f64 {
    5.0
}
fn ten() -> f64 {
    10.0
}
fn thirty() -> f64 {
    30.0
}
fn system_one() -> u8 {
    1
}
fn two_gb() -> f64 {
    2048.0
}
fn season_first() -> String {
    "04-15".into()
}
fn season_last() -> String {
    "10-31".into()
}

fn month_day(field: &str, text: &str) -> Result<MonthDay> {
    let bad = || anyhow::anyhow!("[schedule] {field} = {text:?}: give MM-DD, e.g. \"04-15\"");
    let (m, d) = text.split_once('-').ok_or_else(bad)?;
    let (month, day) = (
        m.parse::<u32>().map_err(|_| bad())?,
        d.parse::<u32>().map_err(|_| bad())?,
    );
    if !(1..=12).contains(&month) || !(1..=31).contains(&day) {
        return Err(bad());
    }
    Ok(MonthDay { month, day })
}

impl ServiceConfig {
    /// Reads and checks `path`; relative paths become relative to its
    /// folder.
    pub fn read(path: &Path) -> Result<ServiceConfig> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the service's config {}", path.display()))?;
        let mut c: ServiceConfig = toml::from_str(&text)
            .with_context(|| format!("the service's config {} is not valid", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        c.resolve(base);
        c.check()
            .with_context(|| format!("the service's config {}", path.display()))?;
        Ok(c)
    }

    fn resolve(&mut self, base: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        fix(&mut self.farm.map);
        self.farm.plan.as_mut().map(fix);
        self.farm.scenario.as_mut().map(fix);
        self.link.signing_key_file.as_mut().map(fix);
        self.camera.frames.as_mut().map(fix);
        self.detector.model.as_mut().map(fix);
        if let Some(s) = &mut self.station {
            fix(&mut s.token_file);
            s.tls_dir.as_mut().map(fix);
        }
        fix(&mut self.records.dir);
    }

    fn check(&self) -> Result<()> {
        if self.farm.drone == 0 {
            bail!("[farm] drone counts from 1");
        }
        match (&self.link.signing_key_file, self.link.signing) {
            (None, true) => bail!(
                "[link] MAVLink signing is on: give signing_key_file, or signing = false to fly without it"
            ),
            (Some(_), false) => {
                bail!("[link] signing_key_file and signing = false contradict each other")
            }
            _ => {}
        }
        if self.link.system_id == 0 || self.link.system_id == 255 {
            bail!(
                "[link] system_id = {} must be from 1 to 254 (PX4's MAV_SYS_ID)",
                self.link.system_id
            );
        }
        if self.records.budget_mb.is_nan() || self.records.budget_mb <= 0.0 {
            bail!(
                "[records] budget_mb = {} must be more than 0",
                self.records.budget_mb
            );
        }
        if self.camera.device.is_some() && self.camera.frames.is_some() {
            bail!("[camera] give device or frames, not both");
        }
        if !(self.schedule.lead_min >= 0.0 && self.schedule.lead_min <= 180.0) {
            bail!(
                "[schedule] lead_min = {} must be from 0 to 180",
                self.schedule.lead_min
            );
        }
        self.season()?;
        if let Some(s) = &self.sim {
            if !(s.time_scale > 0.0 && s.time_scale <= 100.0) {
                bail!("[sim] time_scale = {} must be in (0, 100]", s.time_scale);
            }
            if s.night_h.is_nan() || s.night_h <= 0.0 || s.day_h.is_nan() || s.day_h < 0.0 {
                bail!("[sim] night_h must be more than 0 and day_h 0 or more");
            }
        }
        Ok(())
    }

    /// The season's evenings.
    pub fn season(&self) -> Result<Season> {
        Ok(Season {
            first: month_day("season_first", &self.schedule.season_first)?,
            last: month_day("season_last", &self.schedule.season_last)?,
        })
    }
}
