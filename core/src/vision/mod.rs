//! What the camera saw, turned into deer on the map.
//!
//! Detections (pixel boxes with a confidence) are placed on the ground
//! through the camera model and filtered by the farm map
//! ([`ground`]: geofence-aware rejection), then associated over frames into
//! tracks ([`track`]) so that one false positive never triggers a
//! deterrence flight; places that keep fooling the detector are learned
//! ([`clutter_map`]). Pure: the detector itself runs in an adapter.

pub mod aruco;
pub mod clutter_map;
pub mod ground;
pub mod iou_track;
pub mod metrics;
pub mod nms;
pub mod srgb;
pub mod tiles;
pub mod track;

pub use clutter_map::{ClutterMap, ClutterMapConfig};
pub use ground::{GroundFilter, Rejection, Sighting};
pub use iou_track::{BoxTrack, IouTracker, IouTrackerConfig};
pub use track::{Track, TrackId, Tracker, TrackerConfig};

use serde::{Deserialize, Serialize};

/// The detector's class index for deer (GUARD's models have one class).
pub const DEER_CLASS: u32 = 0;

/// One object the detector found in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Box in pixels: x1, y1, x2, y2.
    pub bbox_px: [f64; 4],
    /// Confidence, 0..1.
    pub confidence: f64,
    /// Class index (0: deer).
    pub class: u32,
}
