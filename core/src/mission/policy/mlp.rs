//! A learned supervisor policy: a small multilayer perceptron over the
//! observation's features, read from GUARD's own JSON format
//! (`guard-policy-mlp/1`) and run in plain `f64` arithmetic.
//!
//! [`features`] is the one encoding of an [`Observation`] as numbers: the
//! Python environment hands the learner exactly these, so a policy trained
//! there sees the same inputs here. The policy takes the action of the
//! largest output, allowed or not: the mission's shield replaces a
//! forbidden one and counts the override, which is how a learned policy's
//! grasp of the rules is measured. This module never does I/O; the caller
//! reads the file.

use super::{Action, Decision, Observation, Policy};
use serde::{Deserialize, Serialize};

/// The format tag a policy file must carry.
pub const FORMAT: &str = "guard-policy-mlp/1";

/// How many features [`features`] gives.
pub const FEATURES: usize = 22;

/// Names of the features, in order (the file's `features` must match).
pub const FEATURE_NAMES: [&str; FEATURES] = [
    "decision_take_off",
    "decision_waypoint",
    "decision_deer",
    "detection_confidence",
    "track_distance_hm",
    "flight_docked",
    "flight_taking_off",
    "flight_patrolling",
    "flight_deterring",
    "flight_returning",
    "flight_landing",
    "flight_autopilot",
    "flight_away",
    "battery_soc",
    "energy_margin_hkj",
    "tour_progress",
    "night_fraction",
    "deer_this_flight_tens",
    "allowed_continue",
    "allowed_deter",
    "allowed_return_to_dock",
    "allowed_wait",
];

/// The observation as the numbers a learned policy sees.
pub fn features(obs: &Observation) -> [f64; FEATURES] {
    let mut f = [0.0; FEATURES];
    f[match obs.decision {
        Decision::TakeOff => 0,
        Decision::Waypoint => 1,
        Decision::Deer => 2,
    }] = 1.0;
    f[3] = obs.detection_confidence.clamp(0.0, 1.0);
    f[4] = (obs.track_distance_m / 100.0).clamp(0.0, 10.0);
    f[5 + obs.flight.index()] = 1.0;
    f[13] = obs.battery_soc.clamp(0.0, 1.0);
    f[14] = if obs.energy_margin_kj.is_finite() {
        (obs.energy_margin_kj / 100.0).clamp(-5.0, 5.0)
    } else {
        -5.0
    };
    f[15] = if obs.waypoints_total > 0 {
        obs.waypoint_index as f64 / obs.waypoints_total as f64
    } else {
        0.0
    };
    f[16] = obs.night_fraction.clamp(0.0, 1.0);
    f[17] = (f64::from(obs.deer_this_flight) / 10.0).min(1.0);
    for (i, ok) in obs.allowed.mask().into_iter().enumerate() {
        f[18 + i] = if ok { 1.0 } else { 0.0 };
    }
    f
}

/// One dense layer: `out = weights · in + bias`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// One row an output, one column an input.
    pub weights: Vec<Vec<f64>>,
    /// One an output.
    pub bias: Vec<f64>,
}

/// The hidden layers' activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// Hyperbolic tangent.
    Tanh,
    /// max(0, x).
    Relu,
}

/// A policy file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpFile {
    /// [`FORMAT`].
    pub format: String,
    /// [`FEATURE_NAMES`], as the policy was trained on them.
    pub features: Vec<String>,
    /// The actions of the outputs, in order (`continue`, `deter`,
    /// `return_to_dock`, `wait`).
    pub actions: Vec<Action>,
    /// Hidden layers' activation (the last layer has none).
    pub activation: Activation,
    /// The layers, input first.
    pub layers: Vec<Layer>,
    /// How it was made (free-form, kept for the reader).
    #[serde(default)]
    pub trained: serde_json::Value,
}

/// Why a policy file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MlpError {
    /// Not JSON of the expected shape.
    #[error("not a GUARD policy file: {0}")]
    Json(String),
    /// Something in it is wrong.
    #[error("{0}")]
    Invalid(String),
}

/// A learned policy.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpPolicy {
    file: MlpFile,
}

impl MlpPolicy {
    /// Reads a policy from its JSON text, checking every shape.
    pub fn from_json(text: &str) -> Result<MlpPolicy, MlpError> {
        let file: MlpFile =
            serde_json::from_str(text).map_err(|e| MlpError::Json(e.to_string()))?;
        MlpPolicy::new(file)
    }

    /// A policy from its parts, checking every shape.
    pub fn new(file: MlpFile) -> Result<MlpPolicy, MlpError> {
        let bad = |s: String| Err(MlpError::Invalid(s));
        if file.format != FORMAT {
            return bad(format!("format is {:?}, expected {FORMAT:?}", file.format));
        }
        if file.features != FEATURE_NAMES {
            return bad(format!(
                "features are {:?}, expected GUARD's {} features {:?}",
                file.features, FEATURES, FEATURE_NAMES
            ));
        }
        if file.actions.is_empty() {
            return bad("actions is empty".into());
        }
        if file.layers.is_empty() {
            return bad("layers is empty".into());
        }
        let mut inputs = FEATURES;
        for (i, l) in file.layers.iter().enumerate() {
            if l.weights.len() != l.bias.len() || l.bias.is_empty() {
                return bad(format!(
                    "layer {i}: {} rows of weights but {} biases",
                    l.weights.len(),
                    l.bias.len()
                ));
            }
            if let Some((r, row)) = l
                .weights
                .iter()
                .enumerate()
                .find(|(_, r)| r.len() != inputs)
            {
                return bad(format!(
                    "layer {i}: row {r} has {} weights, expected {inputs}",
                    row.len()
                ));
            }
            if l.weights
                .iter()
                .flatten()
                .chain(&l.bias)
                .any(|x| !x.is_finite())
            {
                return bad(format!("layer {i}: a weight or bias is not finite"));
            }
            inputs = l.bias.len();
        }
        if inputs != file.actions.len() {
            return bad(format!(
                "the last layer has {inputs} outputs for {} actions",
                file.actions.len()
            ));
        }
        Ok(MlpPolicy { file })
    }

    /// The file it was read from.
    pub fn file(&self) -> &MlpFile {
        &self.file
    }

    /// The outputs (one score an action) for `obs`.
    pub fn scores(&self, obs: &Observation) -> Vec<f64> {
        let mut x: Vec<f64> = features(obs).to_vec();
        let last = self.file.layers.len() - 1;
        for (i, l) in self.file.layers.iter().enumerate() {
            let mut y: Vec<f64> = l
                .weights
                .iter()
                .zip(&l.bias)
                .map(|(row, b)| row.iter().zip(&x).map(|(w, v)| w * v).sum::<f64>() + b)
                .collect();
            if i != last {
                for v in &mut y {
                    *v = match self.file.activation {
                        Activation::Tanh => v.tanh(),
                        Activation::Relu => v.max(0.0),
                    };
                }
            }
            x = y;
        }
        x
    }
}

impl Policy for MlpPolicy {
    fn decide(&mut self, obs: &Observation) -> Action {
        let s = self.scores(obs);
        // The first of the largest, so ties break the same way everywhere.
        let best = s
            .iter()
            .enumerate()
            .fold(0, |b, (i, v)| if *v > s[b] { i } else { b });
        self.file.actions[best]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::policy::{Actions, FlightStatus};

    fn obs(decision: Decision, allowed: &[Action]) -> Observation {
        Observation {
            decision,
            detection_confidence: 0.8,
            track: None,
            track_distance_m: 40.0,
            flight: FlightStatus::Patrolling,
            battery_soc: 0.6,
            energy_margin_kj: 120.0,
            waypoint_index: 3,
            waypoints_total: 12,
            night_fraction: 0.25,
            deer_this_flight: 2,
            allowed: Actions::of(allowed),
        }
    }

    fn file(layers: Vec<Layer>) -> MlpFile {
        MlpFile {
            format: FORMAT.into(),
            features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
            actions: Action::ALL.to_vec(),
            activation: Activation::Tanh,
            layers,
            trained: serde_json::Value::Null,
        }
    }

    #[test]
    fn features_encode_the_observation() {
        let f = features(&obs(Decision::Deer, &[Action::Deter, Action::Continue]));
        assert_eq!(&f[0..3], &[0.0, 0.0, 1.0]);
        assert_eq!(f[4], 0.4);
        assert_eq!(f[5 + FlightStatus::Patrolling.index()], 1.0);
        assert_eq!(f[14], 1.2);
        assert_eq!(f[15], 0.25);
        assert_eq!(&f[18..22], &[1.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn one_layer_picks_the_largest_output() {
        // Output k copies feature 18 + k (the allowed flags), plus a bias
        // that prefers deter: a policy that deters when allowed.
        let weights = (0..4)
            .map(|k| {
                (0..FEATURES)
                    .map(|j| if j == 18 + k { 1.0 } else { 0.0 })
                    .collect()
            })
            .collect();
        let mut p = MlpPolicy::new(file(vec![Layer {
            weights,
            bias: vec![0.0, 0.5, 0.0, 0.0],
        }]))
        .expect("valid");
        let a = p.decide(&obs(Decision::Deer, &[Action::Deter, Action::Continue]));
        assert_eq!(a, Action::Deter);
        let a = p.decide(&obs(Decision::Waypoint, &[Action::Continue]));
        assert_eq!(a, Action::Continue);
        let a = p.decide(&obs(Decision::Waypoint, &[]));
        assert_eq!(a, Action::Deter, "the raw choice; the shield overrides it");
        let text = serde_json::to_string(p.file()).expect("valid");
        assert_eq!(MlpPolicy::from_json(&text).expect("valid"), p);
    }

    #[test]
    fn bad_files_name_what_is_wrong() {
        let e = MlpPolicy::from_json("{}").expect_err("refused").to_string();
        assert!(e.contains("not a GUARD policy file"), "{e}");
        let e = MlpPolicy::new(file(vec![Layer {
            weights: vec![vec![0.0; 3]; 4],
            bias: vec![0.0; 4],
        }]))
        .expect_err("refused")
        .to_string();
        assert!(
            e.contains("layer 0: row 0 has 3 weights, expected 22"),
            "{e}"
        );
        let mut f = file(vec![Layer {
            weights: vec![vec![0.0; FEATURES]; 3],
            bias: vec![0.0; 3],
        }]);
        assert!(
            MlpPolicy::new(f.clone())
                .expect_err("refused")
                .to_string()
                .contains("3 outputs for 4 actions")
        );
        f.layers[0].weights[1][2] = f64::NAN;
        f.actions.truncate(3);
        assert!(
            MlpPolicy::new(f)
                .expect_err("refused")
                .to_string()
                .contains("not finite")
        );
    }
}
