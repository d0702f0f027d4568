//! The twin's camera moments as the renderer draws them: its deer with
//! their pose, and its light, for the station's frames and the closed-loop
//! replay alike.

use guard_render::{Deer, Light, LightKind};
use guard_twin::CameraMoment;

/// The renderer's deer for a twin moment.
pub fn deer_of(m: &CameraMoment) -> Vec<Deer> {
    m.deer
        .iter()
        .map(|d| Deer::doe(d.position_m, d.heading_rad, d.moving, d.fleeing))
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
