//! Sensing, fast and statistical: per camera frame, each deer inside the
//! image is detected with the table's probability for its range and the
//! light, its box is the projection of a deer-sized box through the core's
//! camera model plus pixel noise; false positives appear at random places
//! in the image. No pixels are rendered here.

use crate::rng::Rand;
use crate::scenario::{LightRow, SensingModel};
use glam::{DVec2, DVec3};
use guard_core::camera::Camera;
use guard_core::mission::Detection;
use guard_core::time::{Duration, Timestamp};

/// The light a frame is taken in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Light {
    /// Daylight.
    Day,
    /// Twilight.
    Dusk,
    /// Night (infrared).
    Night,
}

/// The light at `t` in a night from `dusk` to `dawn`.
pub fn light(m: &SensingModel, t: Timestamp, dusk: Timestamp, dawn: Timestamp) -> Light {
    let tw = Duration::from_secs_f64(m.twilight_min * 60.0);
    if t < dusk || t > dawn {
        Light::Day
    } else if t < dusk + tw || t > dawn - tw {
        Light::Dusk
    } else {
        Light::Night
    }
}

fn row(m: &SensingModel, l: Light) -> &LightRow {
    match l {
        Light::Day => &m.table.day,
        Light::Dusk => &m.table.dusk,
        Light::Night => &m.table.night,
    }
}

/// Detection probability per frame at a range in a light.
pub fn p_detect(m: &SensingModel, l: Light, range_m: f64) -> f64 {
    let r = row(m, l);
    r.range_m
        .iter()
        .position(|x| range_m <= *x)
        .map_or(0.0, |k| r.p_detect[k])
}

/// False positives per frame in a light.
pub fn false_positive_rate(m: &SensingModel, l: Light) -> f64 {
    row(m, l).false_positives_per_frame
}

/// The detections of one frame: `deer` are ground positions.
pub fn frame_detections(
    m: &SensingModel,
    cam: &Camera,
    l: Light,
    deer: &[DVec2],
    rng: &mut Rand,
    out: &mut Vec<Detection>,
) {
    for d in deer {
        let g = DVec3::new(d.x, d.y, 0.0);
        let Some(b) = cam.box_of(g, m.deer_length_m, m.deer_height_m) else {
            continue;
        };
        let foot = [(b[0] + b[2]) / 2.0, b[3]];
        if !cam.in_image(foot) {
            continue;
        }
        let range = g.distance(cam.centre());
        if !rng.chance(p_detect(m, l, range)) {
            continue;
        }
        let n = m.box_noise_px;
        let w = f64::from(cam.intrinsics().width_px);
        let h = f64::from(cam.intrinsics().height_px);
        let bbox = [
            (b[0] + n * rng.normal()).clamp(0.0, w),
            (b[1] + n * rng.normal()).clamp(0.0, h),
            (b[2] + n * rng.normal()).clamp(0.0, w),
            (b[3] + n * rng.normal()).clamp(0.0, h),
        ];
        out.push(Detection {
            bbox_px: bbox,
            confidence: rng.range(0.34, 0.97),
            class: 0,
        });
    }
}

/// A false positive somewhere in the image.
pub fn false_positive(cam: &Camera, rng: &mut Rand) -> Detection {
    let w = f64::from(cam.intrinsics().width_px);
    let h = f64::from(cam.intrinsics().height_px);
    let bw = rng.range(8.0, 80.0);
    let bh = rng.range(8.0, 80.0);
    let x = rng.range(0.0, w - bw);
    let y = rng.range(0.0, h - bh);
    Detection {
        bbox_px: [x, y, x + bw, y + bh],
        confidence: rng.range(0.34, 0.8),
        class: 0,
    }
}
