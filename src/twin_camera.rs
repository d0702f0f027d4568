//! The twin's camera moments as the renderer draws them: its deer with
//! their pose, and its light, for the station's frames, the closed-loop
//! replay and the hardware-in-the-loop twin's rendered patrol camera alike.

use guard_core::camera::{Camera, Intrinsics};
use guard_render::{Deer, Light, LightKind};
use guard_twin::CameraMoment;

/// Whether a deer of `m` is in the frame of a camera of `intr` (or within
/// 16 pixels of its edge, where part of one may show): the frames worth
/// drawing.
pub fn any_deer_in_view(intr: Intrinsics, m: &CameraMoment) -> bool {
    let cam = Camera::new(intr, &m.pose);
    let margin = 16.0;
    m.deer.iter().any(|d| {
        cam.project(glam::DVec3::new(d.position_m[0], d.position_m[1], 0.6))
            .is_some_and(|(px, _)| {
                (-margin..f64::from(intr.width_px) + margin).contains(&px[0])
                    && (-margin..f64::from(intr.height_px) + margin).contains(&px[1])
            })
    })
}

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
