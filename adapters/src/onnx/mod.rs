//! The ONNX Runtime deer detector (feature `onnx`): the runtime library
//! found and loaded at run time ([`runtime`]), camera images read and
//! letterboxed ([`image`]), infrared night frames told from colour ones
//! ([`light`]), the execution provider chosen ([`providers`]), and a YOLO
//! model run and decoded ([`detector`]), on tiles too. Never
//! downloads anything; never decides what a detection means (the core
//! does).

pub mod card;
pub mod detector;
pub mod image;
pub mod light;
pub mod providers;
pub mod runtime;

pub use card::{CardError, ModelCard, read_card};
pub use detector::{Detector, DetectorConfig, DetectorError, Layout, Timings};
pub use image::{ImageError, RgbImage};
pub use light::{Light, Thresholds, light_of};
pub use providers::{Choice, Provider};
