//! Sensing, fast and statistical: per camera frame, each deer inside the
//! image is detected with the table's probability for its range and the
//! light, its box is the projection of a deer-sized box through the core's
//! camera model plus pixel noise. False positives stick to clutter, things
//! at fixed places in the field that the detector takes for deer (stumps,
//! rocks, bales, other animals at rest), each seen in a frame with the
//! chance that gives the table's rate per frame on average; without
//! clutter they appear at random places in the image. No pixels are
//! rendered here, and nothing here reads a clock or draws ambient
//! randomness.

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

/// How far the table reaches in light `l`, metres: the upper end of its
/// last range bin (0 for an empty row).
pub fn reach_m(m: &SensingModel, l: Light) -> f64 {
    row(m, l).range_m.last().copied().unwrap_or(0.0)
}

/// The ground a frame sees within `reach_m` of the camera: its area, m²,
/// and the smallest circle found around it (centre, radius, m), from a
/// grid of the image's cells. `None` when the frame sees no ground.
pub fn view_of(cam: &Camera, reach_m: f64) -> Option<(f64, DVec2, f64)> {
    const N: u32 = 48;
    let w = f64::from(cam.intrinsics().width_px);
    let h = f64::from(cam.intrinsics().height_px);
    let at = |i: u32, j: u32| {
        cam.ground_point([
            w * f64::from(i) / f64::from(N),
            h * f64::from(j) / f64::from(N),
        ])
    };
    let mut area = 0.0;
    let mut corners = Vec::new();
    for i in 0..N {
        for j in 0..N {
            let (Some(a), Some(b), Some(c), Some(d)) =
                (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1))
            else {
                continue;
            };
            if ((a + c) / 2.0).distance(cam.centre()) > reach_m {
                continue;
            }
            let q = [a.truncate(), b.truncate(), c.truncate(), d.truncate()];
            let shoelace: f64 = (0..4).map(|k| q[k].perp_dot(q[(k + 1) % 4])).sum();
            area += shoelace.abs() / 2.0;
            corners.extend(q);
        }
    }
    if corners.is_empty() {
        return None;
    }
    let centre = corners.iter().copied().sum::<DVec2>() / corners.len() as f64;
    let radius = corners
        .iter()
        .map(|p| p.distance(centre))
        .fold(0.0, f64::max);
    Some((area, centre, radius))
}

/// The chance that one piece of clutter in view is taken for a deer in a
/// frame in light `l`, so that a frame seeing `view_m2` of ground has the
/// table's false positives on average (at most 1: a table asking for more
/// than its clutter can give gets what the clutter gives).
pub fn clutter_chance(m: &SensingModel, l: Light, view_m2: f64) -> f64 {
    let in_view = m.clutter_per_ha * view_m2 / 10_000.0;
    if in_view <= 0.0 {
        return 0.0;
    }
    (false_positive_rate(m, l) / in_view).min(1.0)
}

/// The false positives of one frame from `clutter` (ground positions),
/// each in view and within the table's reach taken for a deer with
/// probability `chance`: a deer-sized box where it stands.
pub fn clutter_detections(
    m: &SensingModel,
    cam: &Camera,
    l: Light,
    clutter: &[DVec2],
    chance: f64,
    rng: &mut Rand,
    out: &mut Vec<Detection>,
) {
    let reach = reach_m(m, l);
    for c in clutter {
        let g = DVec3::new(c.x, c.y, 0.0);
        if g.distance(cam.centre()) > reach {
            continue;
        }
        let Some((px, _)) = cam.project(g) else {
            continue;
        };
        if !cam.in_image(px) || !rng.chance(chance) {
            continue;
        }
        if let Some(b) = cam.box_of(g, m.deer_length_m, m.deer_height_m) {
            out.push(noisy(m, cam, b, rng.range(0.34, 0.8), rng));
        }
    }
}

/// A projected box with the table's corner noise, clamped to the image.
fn noisy(
    m: &SensingModel,
    cam: &Camera,
    b: [f64; 4],
    confidence: f64,
    rng: &mut Rand,
) -> Detection {
    let n = m.box_noise_px;
    let w = f64::from(cam.intrinsics().width_px);
    let h = f64::from(cam.intrinsics().height_px);
    Detection {
        bbox_px: [
            (b[0] + n * rng.normal()).clamp(0.0, w),
            (b[1] + n * rng.normal()).clamp(0.0, h),
            (b[2] + n * rng.normal()).clamp(0.0, w),
            (b[3] + n * rng.normal()).clamp(0.0, h),
        ],
        confidence,
        class: 0,
    }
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
        // The noise is drawn before the confidence, as it always was.
        let d = noisy(m, cam, b, 0.0, rng);
        out.push(Detection {
            confidence: rng.range(0.34, 0.97),
            ..d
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
