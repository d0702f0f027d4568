//! The scenario: every model's parameters, read from a TOML file where each
//! field has a documented default with its unit in its name. Values marked
//! "assumed" have no source; the others cite one. Unknown fields are errors,
//! so a typo never silently falls back to a default.

mod sensing;

pub use sensing::{DEFAULT_SENSING_TABLE, LightRow, SensingModel, SensingTable};

use guard_core::mission::MissionConfig;
use guard_core::plan::PlanConfig;
use serde::{Deserialize, Serialize};

/// Why a scenario cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The text is not valid TOML for a scenario (the message has the line).
    #[error("{0}")]
    Parse(String),
    /// A value is out of range.
    #[error("[{section}] {field} = {value}: {problem}")]
    Invalid {
        /// Section.
        section: &'static str,
        /// Field.
        field: String,
        /// Value.
        value: String,
        /// What is wrong.
        problem: String,
    },
    /// A precision-landing setting is out of range (the message names it).
    #[error("[landing] {0}")]
    Landing(String),
}

fn invalid(
    section: &'static str,
    field: &str,
    value: impl std::fmt::Display,
    problem: &str,
) -> ScenarioError {
    ScenarioError::Invalid {
        section,
        field: field.to_string(),
        value: value.to_string(),
        problem: problem.to_string(),
    }
}

/// The drone as the world has it (the mission has its own beliefs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleModel {
    /// Cruise energy per metre, kJ/m (the paper: 0.1164).
    pub kj_per_m: f64,
    /// Energy per degree of turning, kJ/deg (the paper: 0.0173).
    pub kj_per_deg: f64,
    /// Hover power, kW (assumed).
    pub hover_kw: f64,
    /// Climb rate, m/s (assumed).
    pub climb_mps: f64,
    /// Descent rate, m/s (assumed).
    pub descent_mps: f64,
    /// GPS noise of reported positions, metres, 1 sigma (RTK fixed: 2 cm).
    pub gps_noise_m: f64,
    /// Horizontal uncertainty reported with a good fix, metres.
    pub gps_eph_m: f64,
    /// ... and with a degraded one, metres (assumed).
    pub gps_degraded_eph_m: f64,
    /// Telemetry period while airborne, seconds.
    pub telemetry_period_s: f64,
}

impl Default for VehicleModel {
    fn default() -> Self {
        VehicleModel {
            kj_per_m: 0.1164,
            kj_per_deg: 0.0173,
            hover_kw: 0.45,
            climb_mps: 2.0,
            descent_mps: 1.0,
            gps_noise_m: 0.02,
            gps_eph_m: 0.05,
            gps_degraded_eph_m: 4.0,
            telemetry_period_s: 10.0,
        }
    }
}

/// The 6-cell pack and its balance charger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BatteryModel {
    /// Cells in series (the paper: 6).
    pub cells: u32,
    /// Rated capacity, Ah (the paper: 0.8 C = 6 A, so 7.5 Ah).
    pub capacity_ah: f64,
    /// Cell-to-cell capacity spread, fraction, 1 sigma (assumed).
    pub capacity_spread: f64,
    /// Cell-to-cell state-of-charge spread at start, fraction (assumed).
    pub soc_spread: f64,
    /// Nominal cell voltage, V (LiPo: 3.7).
    pub nominal_cell_v: f64,
    /// Internal resistance per cell, milliohm (assumed).
    pub cell_resistance_mohm: f64,
    /// Charge current, A (the paper: ISDT Q8 at 0.8 C, 6 A).
    pub charge_current_a: f64,
    /// Constant-voltage cell limit, V (LiPo: 4.20).
    pub cv_cell_v: f64,
    /// End of charge when the current falls below this, A (C/10, assumed).
    pub cutoff_current_a: f64,
    /// Balancing bleed current, A (assumed).
    pub balance_current_a: f64,
    /// Heat capacity of the pack, J/K (assumed: ~1 kg of cells).
    pub heat_capacity_j_per_k: f64,
    /// Heat loss to the air, W/K (assumed).
    pub cooling_w_per_k: f64,
    /// Ambient temperature at night, Celsius (assumed).
    pub ambient_c: f64,
    /// The charger pauses above this pack temperature, Celsius (assumed).
    pub charge_pause_c: f64,
    /// ... and resumes below this one, Celsius (assumed).
    pub charge_resume_c: f64,
    /// The thermal fuse bonded to the pack opens here, Celsius (the paper: 75).
    pub fuse_c: f64,
    /// Charger update period, seconds.
    pub charger_tick_s: f64,
}

impl Default for BatteryModel {
    fn default() -> Self {
        BatteryModel {
            cells: 6,
            capacity_ah: 7.5,
            capacity_spread: 0.01,
            soc_spread: 0.005,
            nominal_cell_v: 3.7,
            cell_resistance_mohm: 4.0,
            charge_current_a: 6.0,
            cv_cell_v: 4.2,
            cutoff_current_a: 0.75,
            balance_current_a: 0.3,
            heat_capacity_j_per_k: 900.0,
            cooling_w_per_k: 0.6,
            ambient_c: 15.0,
            charge_pause_c: 45.0,
            charge_resume_c: 40.0,
            fuse_c: 75.0,
            charger_tick_s: 30.0,
        }
    }
}

/// The dock's contacts (where a landing ends is flown: [`LandingScenario`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DockModel {
    /// Contact resistance once settled from a touchdown on the pad's
    /// centre, milliohm, mean (assumed).
    pub contact_mohm_mean: f64,
    /// ... from a touchdown at the envelope's edge, where the V-rails
    /// barely seat the pins (assumed); between the two it grows with the
    /// square of the touchdown's offset.
    pub contact_mohm_at_edge: f64,
    /// ... 1 sigma (assumed).
    pub contact_mohm_sigma: f64,
    /// Charging needs less than this, milliohm (the paper: < 50).
    pub max_contact_mohm: f64,
}

impl Default for DockModel {
    fn default() -> Self {
        DockModel {
            contact_mohm_mean: 22.0,
            contact_mohm_at_edge: 42.0,
            contact_mohm_sigma: 6.0,
            max_contact_mohm: 50.0,
        }
    }
}

/// Precision landing on the dock: the core's controller and the world the
/// twin flies it in (GPS bias, gusts, the tag's detection, the dock's
/// envelope); every landing on the pad is flown by them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LandingScenario {
    /// The safe spot beside the dock where a landing goes when every
    /// attempt fails, metres east and north of the station (assumed clear).
    pub divert_offset_m: [f64; 2],
    /// The core's controller.
    pub controller: guard_core::landing::LandingConfig,
    /// The world it flies in.
    pub world: crate::landing::LandingModel,
}

impl Default for LandingScenario {
    fn default() -> Self {
        LandingScenario {
            divert_offset_m: [3.0, 0.0],
            controller: guard_core::landing::LandingConfig::default(),
            world: crate::landing::LandingModel::default(),
        }
    }
}

/// Deer: herds, visits, grazing and flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeerModel {
    /// Herds living around the farm (assumed).
    pub herds: u32,
    /// Mean deer per herd (assumed; white-tailed doe groups are 2-6).
    pub herd_size_mean: f64,
    /// Largest herd.
    pub herd_size_max: u32,
    /// Natural visits per night, mean, all herds together (assumed).
    pub visits_per_night: f64,
    /// Share of visits around dusk (the farmer: "particularly around dusk").
    pub dusk_share: f64,
    /// Share around dawn (white-tailed deer are crepuscular).
    pub dawn_share: f64,
    /// Spread of arrivals around dusk and dawn, minutes, 1 sigma (assumed).
    pub peak_sigma_min: f64,
    /// Mean grazing time of a visit, minutes (assumed).
    pub graze_mean_min: f64,
    /// Walking speed, m/s (assumed).
    pub walk_mps: f64,
    /// Running speed when scared, m/s (white-tailed deer run 13 m/s or more;
    /// assumed lower over crops).
    pub flee_mps: f64,
    /// Flight-initiation distance from the drone, metres, slant range
    /// (assumed; drone studies report 20-100 m for ungulates).
    pub flight_initiation_m: f64,
    /// Probability of fleeing at a check with the deterrent on, for a herd
    /// never scared before (assumed).
    pub flee_probability: f64,
    /// ... with the deterrent off: a drone passing by (assumed).
    pub flee_probability_passing: f64,
    /// Each past scare multiplies it by (1 - this) (assumed: habituation;
    /// static repellents habituate fully in 2-4 weeks).
    pub habituation_per_scare: f64,
    /// Least flee probability habituation leaves, fraction of the first.
    pub habituation_floor: f64,
    /// Seconds between flee checks of a herd.
    pub flee_check_s: f64,
    /// Mean time before a scared herd comes back, minutes (the farmer: they
    /// go where they remember food and come back later; assumed value).
    pub return_mean_min: f64,
    /// Share of its unfinished grazing a scared herd still wants when it
    /// comes back (the farmer: they eat at "other areas they remember have
    /// food" meanwhile; assumed).
    pub return_appetite_share: f64,
    /// Crop damage per deer-minute in the field, kg (assumed).
    pub damage_kg_per_deer_min: f64,
    /// First day of the growing season, MM-DD (the farmer: mid-April).
    pub planting: String,
    /// Last day, MM-DD (the farmer: end of October).
    pub harvest: String,
}

impl Default for DeerModel {
    fn default() -> Self {
        DeerModel {
            herds: 3,
            herd_size_mean: 2.5,
            herd_size_max: 8,
            visits_per_night: 1.6,
            dusk_share: 0.5,
            dawn_share: 0.3,
            peak_sigma_min: 50.0,
            graze_mean_min: 45.0,
            walk_mps: 0.8,
            flee_mps: 8.0,
            flight_initiation_m: 45.0,
            flee_probability: 0.6,
            flee_probability_passing: 0.15,
            habituation_per_scare: 0.01,
            habituation_floor: 0.4,
            flee_check_s: 5.0,
            return_mean_min: 90.0,
            return_appetite_share: 0.5,
            damage_kg_per_deer_min: 0.03,
            planting: "04-15".into(),
            harvest: "10-31".into(),
        }
    }
}

/// Wind and rain: seeded, or read from a CSV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WeatherModel {
    /// Mean wind, m/s (assumed; Minnesota night means are 3-5 m/s).
    pub wind_mean_mps: f64,
    /// Wind spread, m/s, 1 sigma (assumed).
    pub wind_sigma_mps: f64,
    /// Hour-to-hour correlation of the wind (AR(1), assumed).
    pub wind_correlation: f64,
    /// Chance per hour that rain starts (assumed).
    pub rain_start_per_h: f64,
    /// Chance per hour that rain stops (assumed).
    pub rain_stop_per_h: f64,
    /// Rain rate while raining, mm/h (assumed).
    pub rain_mm_h: f64,
    /// A CSV of `time_utc,wind_mps,rain_mm_h` rows (time as
    /// `YYYY-MM-DDTHH:MM`), hourly or finer, instead of the seeded model;
    /// relative to the scenario file.
    pub csv: Option<String>,
}

impl Default for WeatherModel {
    fn default() -> Self {
        WeatherModel {
            wind_mean_mps: 3.5,
            wind_sigma_mps: 2.2,
            wind_correlation: 0.85,
            rain_start_per_h: 0.02,
            rain_stop_per_h: 0.35,
            rain_mm_h: 2.0,
            csv: None,
        }
    }
}

/// The flight controller's failsafes, by PX4's parameter names and in
/// PX4's units. The defaults are PX4's, except the two that GUARD's PX4
/// set-up requires (docs/flying.md): `COM_OBL_RC_ACT` 3 (PX4: 0) and
/// `COM_LOW_BAT_ACT` 3 (PX4: 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Px4Params {
    /// Offboard loss timeout, s.
    #[serde(rename = "COM_OF_LOSS_T")]
    pub com_of_loss_t: f64,
    /// Offboard loss action: 0 position, 1 altitude, 2 stabilized (each
    /// falls back to hold without a pilot's sticks), 3 return, 4 land, 5
    /// hold.
    #[serde(rename = "COM_OBL_RC_ACT")]
    pub com_obl_rc_act: i32,
    /// Hold this long before a return or land failsafe, s.
    #[serde(rename = "COM_FAIL_ACT_T")]
    pub com_fail_act_t: f64,
    /// Battery failsafe: 0 warning, 2 land at critical, 3 return at
    /// critical and land at emergency.
    #[serde(rename = "COM_LOW_BAT_ACT")]
    pub com_low_bat_act: i32,
    /// Critical state of charge.
    #[serde(rename = "BAT_CRIT_THR")]
    pub bat_crit_thr: f64,
    /// Emergency state of charge.
    #[serde(rename = "BAT_EMERGEN_THR")]
    pub bat_emergen_thr: f64,
    /// Without GPS the position is invalid after this long, microseconds;
    /// then the failsafe descends blind where it is.
    #[serde(rename = "EKF2_NOAID_TOUT")]
    pub ekf2_noaid_tout: i64,
    /// Return altitude above home, m.
    #[serde(rename = "RTL_RETURN_ALT")]
    pub rtl_return_alt: f64,
    /// Return speed, m/s.
    #[serde(rename = "MPC_XY_CRUISE")]
    pub mpc_xy_cruise: f64,
    /// Landing speed, m/s.
    #[serde(rename = "MPC_LAND_SPEED")]
    pub mpc_land_speed: f64,
}

impl Default for Px4Params {
    fn default() -> Self {
        Px4Params {
            com_of_loss_t: 1.0,
            com_obl_rc_act: 3,
            com_fail_act_t: 5.0,
            com_low_bat_act: 3,
            bat_crit_thr: 0.07,
            bat_emergen_thr: 0.05,
            ekf2_noaid_tout: 5_000_000,
            rtl_return_alt: 60.0,
            mpc_xy_cruise: 5.0,
            mpc_land_speed: 0.7,
        }
    }
}

impl Px4Params {
    fn validate(&self) -> Result<(), ScenarioError> {
        for (f, x) in [
            ("COM_OF_LOSS_T", self.com_of_loss_t),
            ("RTL_RETURN_ALT", self.rtl_return_alt),
            ("MPC_XY_CRUISE", self.mpc_xy_cruise),
            ("MPC_LAND_SPEED", self.mpc_land_speed),
            ("EKF2_NOAID_TOUT", self.ekf2_noaid_tout as f64),
        ] {
            check_positive("px4", f, x)?;
        }
        check_non_negative("px4", "COM_FAIL_ACT_T", self.com_fail_act_t)?;
        if !(0..=5).contains(&self.com_obl_rc_act) {
            return Err(invalid(
                "px4",
                "COM_OBL_RC_ACT",
                self.com_obl_rc_act,
                "the twin models 0 to 5 (termination and disarm are not flown)",
            ));
        }
        if ![0, 2, 3].contains(&self.com_low_bat_act) {
            return Err(invalid(
                "px4",
                "COM_LOW_BAT_ACT",
                self.com_low_bat_act,
                "must be 0 (warning), 2 (land) or 3 (return, then land)",
            ));
        }
        if !(0.0 < self.bat_emergen_thr
            && self.bat_emergen_thr < self.bat_crit_thr
            && self.bat_crit_thr < 1.0)
        {
            return Err(invalid(
                "px4",
                "BAT_CRIT_THR",
                self.bat_crit_thr,
                "must be above BAT_EMERGEN_THR, both between 0 and 1",
            ));
        }
        Ok(())
    }
}

/// A kind of injected fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The companion loses its link to the flight controller.
    LinkLoss,
    /// GPS degraded (the flight controller still has a position).
    GpsDegraded,
    /// GPS lost: no fix; the flight controller's position runs out after
    /// `EKF2_NOAID_TOUT` and its failsafe descends blind.
    GpsLoss,
    /// The detector produces nothing.
    DetectorSilent,
    /// The dock's contacts fail on every landing while it lasts.
    DockContact,
    /// The dock's tag cannot be seen while it lasts (glare, a blocked or
    /// dirty pad): landings abort and divert beside the dock.
    TagHidden,
    /// The charger stops with a fault.
    ChargerFault,
    /// The pack heats (a failing cell): `heat_w` watts while it lasts.
    Overheat,
    /// The flight controller refuses vehicle commands while it lasts.
    CommandRejected,
}

/// One injected fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// What.
    pub kind: FaultKind,
    /// Night of the run, from 0.
    pub night: u32,
    /// Hours after that night's dusk.
    pub at_h: f64,
    /// How long, seconds.
    pub duration_s: f64,
    /// Extra heat for `overheat`, watts.
    #[serde(default)]
    pub heat_w: f64,
    /// Drone, from 1 (default 1).
    #[serde(default = "one")]
    pub drone: usize,
}

fn one() -> usize {
    1
}

/// The whole scenario.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// The coverage plan's settings (the drone count comes from the run).
    pub plan: PlanConfig,
    /// The mission core's settings.
    pub mission: MissionConfig,
    /// The vehicle.
    pub vehicle: VehicleModel,
    /// The pack and charger.
    pub battery: BatteryModel,
    /// The dock's contacts.
    pub dock: DockModel,
    /// Precision landing: the controller and the world it lands in.
    pub landing: LandingScenario,
    /// Deer.
    pub deer: DeerModel,
    /// Sensing.
    pub sensing: SensingModel,
    /// Weather.
    pub weather: WeatherModel,
    /// The flight controller's failsafes.
    pub px4: Px4Params,
    /// Injected faults.
    pub faults: Vec<FaultSpec>,
    /// The supervisor policy.
    pub policy: crate::policy::PolicySpec,
    /// What a learner is paid.
    pub reward: crate::policy::RewardWeights,
}

/// Lays `over` onto `base`, table into table, value over value.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Parse "MM-DD".
pub fn parse_month_day(s: &str) -> Option<(u32, u32)> {
    let (m, d) = s.split_once('-')?;
    let (m, d) = (m.parse().ok()?, d.parse().ok()?);
    ((1..=12).contains(&m) && (1..=31).contains(&d)).then_some((m, d))
}

impl Scenario {
    /// Reads a scenario file (or the defaults, without one), the weather
    /// CSV and the learned policy it names, beside it: the one way `guard`
    /// and the Python module load a scenario. The error names the file and
    /// what is wrong.
    pub fn read_file(path: Option<&std::path::Path>) -> Result<(Scenario, Option<String>), String> {
        Scenario::read_file_with(path, None)
    }

    /// [`Scenario::read_file`], with `overrides` (a table of tables, as
    /// the scenario's TOML nests them) laid over the file's values before
    /// they are checked: how a sweep varies one scenario. Without a file,
    /// files named in the overrides are read from the working folder.
    pub fn read_file_with(
        path: Option<&std::path::Path>,
        overrides: Option<&toml::Table>,
    ) -> Result<(Scenario, Option<String>), String> {
        let (text, path) = match path {
            Some(p) => (
                std::fs::read_to_string(p)
                    .map_err(|e| format!("cannot read scenario {}: {e}", p.display()))?,
                p,
            ),
            None if overrides.is_none() => return Ok((Scenario::default(), None)),
            None => (String::new(), std::path::Path::new("scenario overrides")),
        };
        let invalid = |e: ScenarioError| format!("scenario {} is not valid: {e}", path.display());
        let mut sc = match overrides {
            // Straight from the text, so errors name their line.
            None => Scenario::parse(&text).map_err(invalid)?,
            Some(o) => {
                let mut table: toml::Table = toml::from_str(&text)
                    .map_err(|e| invalid(ScenarioError::Parse(e.to_string())))?;
                merge(&mut table, o);
                let sc: Scenario = toml::Value::Table(table)
                    .try_into()
                    .map_err(|e: toml::de::Error| invalid(ScenarioError::Parse(e.to_string())))?;
                sc.validate().map_err(invalid)?;
                sc
            }
        };
        let beside = |f: &str| path.parent().unwrap_or(std::path::Path::new(".")).join(f);
        if let Some(f) = &sc.policy.file {
            let p = beside(f);
            let json = std::fs::read_to_string(&p).map_err(|e| {
                format!(
                    "cannot read the policy {} named in {}: {e}",
                    p.display(),
                    path.display()
                )
            })?;
            let mlp = guard_core::mission::policy::mlp::MlpPolicy::from_json(&json)
                .map_err(|e| format!("policy {} named in {}: {e}", p.display(), path.display()))?;
            sc.policy.learned = Some(mlp);
        }
        let weather = match &sc.weather.csv {
            Some(csv) => {
                let p = beside(csv);
                Some(std::fs::read_to_string(&p).map_err(|e| {
                    format!(
                        "cannot read the weather CSV {} named in {}: {e}",
                        p.display(),
                        path.display()
                    )
                })?)
            }
            None => None,
        };
        Ok((sc, weather))
    }

    /// Parse a scenario file's text and check every value.
    pub fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// Check every value.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.mission
            .validate()
            .map_err(|e| invalid("mission", "", "", &e.to_string()))?;
        self.plan
            .validate()
            .map_err(|e| invalid("plan", "", "", &e.to_string()))?;
        let v = &self.vehicle;
        for (f, x) in [
            ("kj_per_m", v.kj_per_m),
            ("climb_mps", v.climb_mps),
            ("descent_mps", v.descent_mps),
            ("telemetry_period_s", v.telemetry_period_s),
        ] {
            check_positive("vehicle", f, x)?;
        }
        for (f, x) in [
            ("kj_per_deg", v.kj_per_deg),
            ("hover_kw", v.hover_kw),
            ("gps_noise_m", v.gps_noise_m),
            ("gps_eph_m", v.gps_eph_m),
            ("gps_degraded_eph_m", v.gps_degraded_eph_m),
        ] {
            check_non_negative("vehicle", f, x)?;
        }
        self.px4.validate()?;
        let b = &self.battery;
        if b.cells == 0 || b.cells > 14 {
            return Err(invalid("battery", "cells", b.cells, "must be 1 to 14"));
        }
        for (f, x) in [
            ("capacity_ah", b.capacity_ah),
            ("nominal_cell_v", b.nominal_cell_v),
            ("charge_current_a", b.charge_current_a),
            ("cv_cell_v", b.cv_cell_v),
            ("cutoff_current_a", b.cutoff_current_a),
            ("heat_capacity_j_per_k", b.heat_capacity_j_per_k),
            ("cooling_w_per_k", b.cooling_w_per_k),
            ("charger_tick_s", b.charger_tick_s),
            ("cell_resistance_mohm", b.cell_resistance_mohm),
        ] {
            check_positive("battery", f, x)?;
        }
        for (f, x) in [
            ("capacity_spread", b.capacity_spread),
            ("soc_spread", b.soc_spread),
            ("balance_current_a", b.balance_current_a),
        ] {
            check_non_negative("battery", f, x)?;
        }
        if b.capacity_spread > 0.2 || b.soc_spread > 0.2 {
            return Err(invalid(
                "battery",
                "capacity_spread / soc_spread",
                b.capacity_spread.max(b.soc_spread),
                "must be at most 0.2",
            ));
        }
        if !(b.charge_resume_c < b.charge_pause_c && b.charge_pause_c < b.fuse_c) {
            return Err(invalid(
                "battery",
                "charge_resume_c < charge_pause_c < fuse_c",
                format!(
                    "{} / {} / {}",
                    b.charge_resume_c, b.charge_pause_c, b.fuse_c
                ),
                "must increase",
            ));
        }
        let d = &self.dock;
        for (f, x) in [
            ("max_contact_mohm", d.max_contact_mohm),
            ("contact_mohm_mean", d.contact_mohm_mean),
            ("contact_mohm_at_edge", d.contact_mohm_at_edge),
        ] {
            check_positive("dock", f, x)?;
        }
        check_non_negative("dock", "contact_mohm_sigma", d.contact_mohm_sigma)?;
        self.landing
            .world
            .validate()
            .and_then(|()| self.landing.controller.validate())
            .map_err(ScenarioError::Landing)?;
        if !self.landing.divert_offset_m.iter().all(|v| v.is_finite())
            || self.landing.divert_offset_m[0].hypot(self.landing.divert_offset_m[1])
                <= self.landing.world.pad_half_m * std::f64::consts::SQRT_2
        {
            return Err(invalid(
                "landing",
                "divert_offset_m",
                format!("{:?}", self.landing.divert_offset_m),
                "must be finite and off the pad",
            ));
        }
        let e = &self.deer;
        for (f, x) in [
            ("herd_size_mean", e.herd_size_mean),
            ("graze_mean_min", e.graze_mean_min),
            ("walk_mps", e.walk_mps),
            ("flee_mps", e.flee_mps),
            ("flee_check_s", e.flee_check_s),
            ("return_mean_min", e.return_mean_min),
            ("peak_sigma_min", e.peak_sigma_min),
        ] {
            check_positive("deer", f, x)?;
        }
        for (f, x) in [
            ("visits_per_night", e.visits_per_night),
            ("flight_initiation_m", e.flight_initiation_m),
            ("damage_kg_per_deer_min", e.damage_kg_per_deer_min),
        ] {
            check_non_negative("deer", f, x)?;
        }
        for (f, x) in [
            ("dusk_share", e.dusk_share),
            ("dawn_share", e.dawn_share),
            ("flee_probability", e.flee_probability),
            ("flee_probability_passing", e.flee_probability_passing),
            ("habituation_per_scare", e.habituation_per_scare),
            ("habituation_floor", e.habituation_floor),
            ("return_appetite_share", e.return_appetite_share),
        ] {
            if !(0.0..=1.0).contains(&x) {
                return Err(invalid("deer", f, x, "must be between 0 and 1"));
            }
        }
        if e.dusk_share + e.dawn_share > 1.0 {
            return Err(invalid(
                "deer",
                "dusk_share + dawn_share",
                e.dusk_share + e.dawn_share,
                "must be at most 1",
            ));
        }
        if e.herds == 0 || e.herd_size_max == 0 {
            return Err(invalid(
                "deer",
                "herds / herd_size_max",
                0,
                "must be at least 1",
            ));
        }
        for (f, x) in [("planting", &e.planting), ("harvest", &e.harvest)] {
            if parse_month_day(x).is_none() {
                return Err(invalid("deer", f, format!("'{x}'"), "must be MM-DD"));
            }
        }
        let s = &self.sensing;
        for (f, x) in [
            ("frame_hz", s.frame_hz),
            ("deer_length_m", s.deer_length_m),
            ("deer_height_m", s.deer_height_m),
        ] {
            check_positive("sensing", f, x)?;
        }
        if s.frame_hz > 60.0 {
            return Err(invalid(
                "sensing",
                "frame_hz",
                s.frame_hz,
                "must be at most 60",
            ));
        }
        check_non_negative("sensing", "box_noise_px", s.box_noise_px)?;
        check_non_negative("sensing", "twilight_min", s.twilight_min)?;
        check_non_negative("sensing", "clutter_per_ha", s.clutter_per_ha)?;
        if s.clutter_per_ha > 1000.0 {
            return Err(invalid(
                "sensing",
                "clutter_per_ha",
                s.clutter_per_ha,
                "must be at most 1000",
            ));
        }
        s.table.validate()?;
        let w = &self.weather;
        check_non_negative("weather", "wind_mean_mps", w.wind_mean_mps)?;
        check_non_negative("weather", "wind_sigma_mps", w.wind_sigma_mps)?;
        check_non_negative("weather", "rain_mm_h", w.rain_mm_h)?;
        for (f, x) in [
            ("wind_correlation", w.wind_correlation),
            ("rain_start_per_h", w.rain_start_per_h),
            ("rain_stop_per_h", w.rain_stop_per_h),
        ] {
            if !(0.0..=1.0).contains(&x) {
                return Err(invalid("weather", f, x, "must be between 0 and 1"));
            }
        }
        for (k, f) in self.faults.iter().enumerate() {
            if !(f.at_h.is_finite() && f.at_h >= 0.0 && f.at_h < 24.0) {
                return Err(invalid(
                    "faults",
                    &format!("[{k}].at_h"),
                    f.at_h,
                    "must be between 0 and 24 hours after dusk",
                ));
            }
            if !(f.duration_s.is_finite() && f.duration_s > 0.0) {
                return Err(invalid(
                    "faults",
                    &format!("[{k}].duration_s"),
                    f.duration_s,
                    "must be a positive number",
                ));
            }
            if !(f.heat_w.is_finite() && f.heat_w >= 0.0) {
                return Err(invalid(
                    "faults",
                    &format!("[{k}].heat_w"),
                    f.heat_w,
                    "must be a number >= 0",
                ));
            }
            if f.drone == 0 {
                return Err(invalid(
                    "faults",
                    &format!("[{k}].drone"),
                    0,
                    "drones are numbered from 1",
                ));
            }
        }
        check_non_negative("reward", "energy_kg_per_mj", self.reward.energy_kg_per_mj)?;
        check_non_negative(
            "reward",
            "wear_kg_per_flight_h",
            self.reward.wear_kg_per_flight_h,
        )?;
        if self.policy.kind == crate::policy::PolicyKind::Learned && self.policy.file.is_none() {
            return Err(invalid(
                "policy",
                "file",
                "(none)",
                "kind = \"learned\" needs the policy's file",
            ));
        }
        Ok(())
    }
}

fn check_positive(section: &'static str, field: &str, x: f64) -> Result<(), ScenarioError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(section, field, x, "must be a positive number"))
    }
}

fn check_non_negative(section: &'static str, field: &str, x: f64) -> Result<(), ScenarioError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(invalid(section, field, x, "must be a number >= 0"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_table_parses_and_an_empty_file_is_the_default() {
        assert!(SensingTable::parse(DEFAULT_SENSING_TABLE).is_ok());
        assert_eq!(
            Scenario::parse("").expect("empty scenario"),
            Scenario::default()
        );
    }

    #[test]
    fn bad_files_name_the_field_and_line() {
        let e =
            Scenario::parse("[deer]\nherds = 3\nflee_mps = -2.0\n").expect_err("negative speed");
        assert_eq!(
            e.to_string(),
            "[deer] flee_mps = -2: must be a positive number"
        );
        let e = Scenario::parse("[deer]\nheards = 3\n").expect_err("typo");
        assert!(
            e.to_string().contains("heards") && e.to_string().contains("line 2"),
            "{e}"
        );
        let e = Scenario::parse("[battery]\ncapacity_ah = \"lots\"\n").expect_err("type");
        assert!(e.to_string().contains("capacity_ah"), "{e}");
        let e =
            Scenario::parse("[[faults]]\nkind = \"meteor\"\nnight = 0\nat_h = 1\nduration_s = 5\n")
                .expect_err("kind");
        assert!(e.to_string().contains("meteor"), "{e}");
        let e = Scenario::parse("[mission]\nconfidence_threshold = 1.5\n").expect_err("range");
        assert!(e.to_string().contains("confidence_threshold"), "{e}");
    }
}
