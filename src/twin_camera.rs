//! The twin's camera moments as the renderer draws them: its deer with
//! their pose, and its light, for the station's frames and the closed-loop
//! replay alike.

use guard_render::{Deer, DeerPose, Light, LightKind};
use guard_twin::CameraMoment;

/// The renderer's deer for a twin moment.
pub fn deer_of(m: &CameraMoment) -> Vec<Deer> {
    m.deer
        .iter()
        .map(|d| Deer {
            position_m: d.position_m,
            heading_rad: d.heading_rad,
            pose: if d.fleeing {
                DeerPose::Running
            } else if d.moving {
                DeerPose::Walking
            } else {
                DeerPose::Grazing
            },
            scale: 1.0,
            coat: 0.3,
            shade: 1.0,
            stride: 0.3,
        })
        .collect()
}

/// The renderer's light for a twin moment.
pub fn light_of(m: &CameraMoment) -> Light {
    Light::nominal(match m.light {
        guard_twin::sensing::Light::Day => LightKind::Day,
        guard_twin::sensing::Light::Dusk => LightKind::Dusk,
        guard_twin::sensing::Light::Night => LightKind::Night,
    })
}
