//! The model card: `MODEL.json` beside `MODEL.onnx`, which stores the
//! F1-optimal threshold with the model (and whatever else its training
//! wrote: data, metrics), so every user of a model applies the threshold
//! it was chosen with, and a threshold for infrared night frames where
//! the model needs one of its own. Reads only; never changes a card.

use super::light::Thresholds;
use guard_core::vision::tiles::Tiling;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What is stored beside a model: where it came from, how it scored, and
/// the threshold to use.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelCard {
    /// The confidence threshold (F1-optimal, or the lowest above it within
    /// a false-positive budget); for colour frames when the card has a
    /// night one.
    pub threshold: f64,
    /// The threshold for greyscale infrared night frames
    /// ([`super::light::Light::Night`]), where the model's confidences run
    /// differently; `threshold` applies to them when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub night_threshold: Option<f64>,
    /// How to tile frames for sliced inference (`None`: the whole frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tiling: Option<Tiling>,
    /// Anything else (training data, metrics), kept as written.
    #[serde(flatten)]
    pub rest: serde_json::Map<String, serde_json::Value>,
}

impl ModelCard {
    /// The threshold of each light.
    pub fn thresholds(&self) -> Thresholds {
        Thresholds {
            day: self.threshold,
            night: self.night_threshold.unwrap_or(self.threshold),
        }
    }
}

/// Why a model card could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CardError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The card.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is not a card.
    #[error("model card {path} is not valid: {reason}")]
    Invalid {
        /// The card.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// The card of `model` (`MODEL.json`), if there is one.
pub fn read_card(model: &Path) -> Result<Option<ModelCard>, CardError> {
    let p = model.with_extension("json");
    if !p.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|source| CardError::Read {
        path: p.clone(),
        source,
    })?;
    let card: ModelCard = serde_json::from_str(&text).map_err(|e| CardError::Invalid {
        path: p.clone(),
        reason: e.to_string(),
    })?;
    let named = [
        ("threshold", Some(card.threshold)),
        ("night_threshold", card.night_threshold),
    ];
    for (name, t) in named {
        if let Some(t) = t
            && !(t.is_finite() && (0.0..=1.0).contains(&t))
        {
            return Err(CardError::Invalid {
                path: p,
                reason: format!("{name} {t} is not in 0..=1"),
            });
        }
    }
    if let Some(t) = &card.tiling {
        t.check().map_err(|reason| CardError::Invalid {
            path: p.clone(),
            reason: format!("tiling: {reason}"),
        })?;
    }
    Ok(Some(card))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_card_gives_its_threshold_and_a_bad_one_says_why() {
        let dir = std::env::temp_dir().join(format!("guard-card-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let model = dir.join("m.onnx");
        assert!(read_card(&model).expect("no card").is_none());
        std::fs::write(dir.join("m.json"), r#"{"threshold": 0.42, "run": 10}"#).expect("write");
        let c = read_card(&model).expect("card").expect("some");
        assert_eq!(c.threshold, 0.42);
        assert_eq!(c.thresholds(), Thresholds::one(0.42));
        assert_eq!(c.rest["run"], 10);
        std::fs::write(
            dir.join("m.json"),
            r#"{"threshold": 0.42, "night_threshold": 0.6}"#,
        )
        .expect("write");
        let c = read_card(&model).expect("card").expect("some");
        assert_eq!(
            c.thresholds(),
            Thresholds {
                day: 0.42,
                night: 0.6
            }
        );
        std::fs::write(dir.join("m.json"), r#"{"threshold": 1.5}"#).expect("write");
        let e = read_card(&model).expect_err("bad threshold").to_string();
        assert!(e.contains("threshold 1.5"), "{e}");
        std::fs::write(
            dir.join("m.json"),
            r#"{"threshold": 0.5, "night_threshold": -0.1}"#,
        )
        .expect("write");
        let e = read_card(&model)
            .expect_err("bad night threshold")
            .to_string();
        assert!(e.contains("night_threshold -0.1"), "{e}");
        std::fs::write(dir.join("m.json"), "{").expect("write");
        assert!(read_card(&model).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
