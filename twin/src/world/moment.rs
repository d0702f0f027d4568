//! What one drone's camera sees at one frame of a run, for camera replays
//! (frames rendered with `guard-render`) and for a real detector in the
//! loop, and the callbacks that are given it. Plain data; nothing here
//! draws pixels or runs the world.

use crate::deer::{Herd, Motion};
use crate::sensing;
use glam::DVec2;
use guard_core::camera::{Camera, CameraPose};
use guard_core::time::Timestamp;

/// What one drone's camera sees at one sensing frame of a run: its true
/// pose, the light, and every deer in the field, so the frame can be
/// rendered (`guard-render`) for camera replays. Plain data.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CameraMoment {
    /// When.
    pub time: Timestamp,
    /// Which drone (0-based).
    pub drone: usize,
    /// The camera's true pose (not the GPS-noisy one the mission gets).
    pub pose: CameraPose,
    /// Day, dusk or night.
    pub light: sensing::Light,
    /// Every deer in the field.
    pub deer: Vec<MomentDeer>,
}

impl CameraMoment {
    /// A moment of drone `d` (from 0) with no deer yet: the camera at its
    /// true centre, looking as `pose` says.
    pub(super) fn empty(
        time: Timestamp,
        d: usize,
        cam: &Camera,
        pose: CameraPose,
        light: sensing::Light,
    ) -> Self {
        CameraMoment {
            time,
            drone: d,
            pose: CameraPose {
                position_m: cam.centre().to_array(),
                ..pose
            },
            light,
            deer: Vec::new(),
        }
    }
}

/// One deer at a [`CameraMoment`].
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct MomentDeer {
    /// Where, local metres.
    pub position_m: [f64; 2],
    /// Heading, radians counter-clockwise from east.
    pub heading_rad: f64,
    /// Walking or running (false: grazing).
    pub moving: bool,
    /// Running from a drone.
    pub fleeing: bool,
    /// Its herd.
    pub herd: usize,
}

impl MomentDeer {
    /// Herd `h`'s deer standing at `at` (as [`Herd::deer`] gives them), for
    /// a moment's `out`.
    pub(super) fn of_herd(herd: &Herd, h: usize, at: &[DVec2], out: &mut Vec<MomentDeer>) {
        let (moving, dir) = match herd.motion {
            Motion::Moving { from, to, .. } => (true, Some(to - from)),
            _ => (false, None),
        };
        for (k, p) in at.iter().enumerate() {
            // Grazing deer face every way; a fixed spread per deer keeps
            // replays deterministic.
            let heading = dir.map_or(h as f64 * 2.39 + k as f64 * 1.7, |v| {
                v.y.atan2(v.x) + (k as f64 * 0.37).sin() * 0.3
            });
            out.push(MomentDeer {
                position_m: p.to_array(),
                heading_rad: heading,
                moving,
                fleeing: herd.fleeing,
                herd: h,
            });
        }
    }
}

/// A callback given every camera frame of a run.
pub type CameraTap<'a> = Box<dyn FnMut(&CameraMoment) + 'a>;

/// A detector that sees the camera's frames in place of the sensing table
/// (a closed loop: frames rendered and run through the real detector).
pub type CameraDetector<'a> =
    Box<dyn FnMut(&CameraMoment) -> Vec<guard_core::vision::Detection> + 'a>;
