//! The scenario's sensing: how often the twin draws a detector frame, the
//! deer's size, the clutter false positives come from, and the detection
//! table by range and light (the built-in one is
//! `fixtures/sensing/detection.toml`). Parsing and checking only; the
//! twin's sensing itself is `crate::sensing`.

use super::{ScenarioError, invalid};
use serde::{Deserialize, Serialize};

/// Sensing: the detection table and the frame rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingModel {
    /// Detector frames per second the twin draws (assumed; the paper's
    /// Jetson runs faster, neighbouring frames are not independent).
    pub frame_hz: f64,
    /// Deer body length, metres (white-tailed deer: 1.5-2 m).
    pub deer_length_m: f64,
    /// Deer height, metres (about 1 m at the shoulder).
    pub deer_height_m: f64,
    /// Box corner noise, pixels, 1 sigma (assumed).
    pub box_noise_px: f64,
    /// Minutes after sunset and before sunrise counted as dusk light.
    pub twilight_min: f64,
    /// Clutter: things at fixed places in the field that the detector
    /// takes for deer (stumps, rocks, bales, feeders, other animals at
    /// rest), per hectare of the field, placed by the run's seed (assumed).
    /// The table's false positives come from them, each seen in a frame
    /// with the chance that gives the table's rate per frame on average,
    /// so the same places come back on every pass as a real detector's
    /// do. 0: false positives at random places in the frame instead.
    pub clutter_per_ha: f64,
    /// The table; the built-in default is `fixtures/sensing/detection.toml`.
    pub table: SensingTable,
}

impl Default for SensingModel {
    fn default() -> Self {
        SensingModel {
            frame_hz: 4.0,
            deer_length_m: 1.6,
            deer_height_m: 1.0,
            box_noise_px: 2.0,
            twilight_min: 40.0,
            clutter_per_ha: 3.0,
            table: SensingTable::default(),
        }
    }
}

/// One light's row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightRow {
    /// Upper ends of the range bins, metres, increasing.
    pub range_m: Vec<f64>,
    /// Detection probability per frame in each bin.
    pub p_detect: Vec<f64>,
    /// False positives per frame (confidence above threshold).
    pub false_positives_per_frame: f64,
}

/// Detection probability by range and light, false positives by light.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensingTable {
    /// Daylight.
    pub day: LightRow,
    /// Dusk and dawn twilight.
    pub dusk: LightRow,
    /// Night, infrared.
    pub night: LightRow,
}

/// The built-in sensing table.
pub const DEFAULT_SENSING_TABLE: &str = include_str!("../../../fixtures/sensing/detection.toml");

impl Default for SensingTable {
    fn default() -> Self {
        match SensingTable::parse(DEFAULT_SENSING_TABLE) {
            Ok(t) => t,
            // The file is part of the build and tested; an empty table only
            // if it were broken.
            Err(_) => {
                let row = LightRow {
                    range_m: vec![],
                    p_detect: vec![],
                    false_positives_per_frame: 0.0,
                };
                SensingTable {
                    day: row.clone(),
                    dusk: row.clone(),
                    night: row,
                }
            }
        }
    }
}

impl SensingTable {
    /// Parse and check a table.
    pub fn parse(text: &str) -> Result<SensingTable, ScenarioError> {
        let t: SensingTable = toml::from_str(text)
            .map_err(|e| ScenarioError::Parse(format!("sensing table: {e}")))?;
        t.validate()?;
        Ok(t)
    }

    pub(super) fn validate(&self) -> Result<(), ScenarioError> {
        for (name, row) in [
            ("day", &self.day),
            ("dusk", &self.dusk),
            ("night", &self.night),
        ] {
            if row.range_m.len() != row.p_detect.len() {
                return Err(invalid(
                    "sensing.table",
                    name,
                    row.range_m.len(),
                    "range_m and p_detect must have the same length",
                ));
            }
            if row
                .range_m
                .windows(2)
                .any(|w| w[1].is_nan() || w[1] <= w[0])
                || row.range_m.iter().any(|r| r.is_nan() || *r <= 0.0)
            {
                return Err(invalid(
                    "sensing.table",
                    &format!("{name}.range_m"),
                    format!("{:?}", row.range_m),
                    "must be positive and increasing",
                ));
            }
            if let Some(p) = row.p_detect.iter().find(|p| !(0.0..=1.0).contains(*p)) {
                return Err(invalid(
                    "sensing.table",
                    &format!("{name}.p_detect"),
                    p,
                    "must be between 0 and 1",
                ));
            }
            if !(0.0..=1.0).contains(&row.false_positives_per_frame) {
                return Err(invalid(
                    "sensing.table",
                    &format!("{name}.false_positives_per_frame"),
                    row.false_positives_per_frame,
                    "must be between 0 and 1",
                ));
            }
        }
        Ok(())
    }
}
