//! Light and optics of a frame: day, dusk with a low sun, night under the
//! drone's infrared illuminator (grey, like the paper's night-vision
//! imagery), and optional haze and sensor noise.
//!
//! Plain parameters only; the shader does the shading.

use crate::gpu::Globals;
use serde::{Deserialize, Serialize};

/// Time of day of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LightKind {
    /// Sun high in a clear sky.
    Day,
    /// Sun a few degrees above the horizon: long light, warm and dim.
    Dusk,
    /// Dark: the camera's infrared illuminator, rendered grey.
    Night,
}

impl LightKind {
    /// Every kind, in order.
    pub const ALL: [LightKind; 3] = [LightKind::Day, LightKind::Dusk, LightKind::Night];

    /// Lower-case name (`day`, `dusk`, `night`).
    pub fn name(self) -> &'static str {
        match self {
            LightKind::Day => "day",
            LightKind::Dusk => "dusk",
            LightKind::Night => "night",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Result<LightKind, String> {
        LightKind::ALL
            .into_iter()
            .find(|k| k.name() == s.trim())
            .ok_or_else(|| format!("unknown light '{s}': use day, dusk or night"))
    }

    /// Parses a comma-separated list (`day,dusk,night`).
    pub fn parse_list(s: &str) -> Result<Vec<LightKind>, String> {
        let v = s
            .split(',')
            .filter(|p| !p.trim().is_empty())
            .map(LightKind::parse)
            .collect::<Result<Vec<_>, _>>()?;
        if v.is_empty() {
            return Err("no light given: use day, dusk or night".into());
        }
        Ok(v)
    }
}

/// The light of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// Day, dusk or night.
    pub kind: LightKind,
    /// Sun azimuth, degrees clockwise from north (ignored at night).
    pub sun_azimuth_deg: f64,
    /// Sun elevation, degrees (day: 25..70, dusk: 1..8).
    pub sun_elevation_deg: f64,
    /// Overall exposure factor (1 = nominal).
    pub exposure: f64,
    /// Haze extinction per metre (0 = clear air; 0.01 is a light haze).
    pub haze_per_m: f64,
    /// Sensor noise, standard deviation in 0..1 units of the output.
    pub noise_sigma: f64,
    /// Noise pattern seed.
    pub noise_seed: u32,
}

impl Light {
    /// The nominal light of a kind: day sun at 50 degrees from the
    /// south-west, dusk sun at 4 degrees in the west, night with grain.
    pub fn nominal(kind: LightKind) -> Light {
        let (az, el, noise) = match kind {
            LightKind::Day => (225.0, 50.0, 0.0),
            LightKind::Dusk => (270.0, 4.0, 0.01),
            LightKind::Night => (0.0, -20.0, 0.03),
        };
        Light {
            kind,
            sun_azimuth_deg: az,
            sun_elevation_deg: el,
            exposure: 1.0,
            haze_per_m: 0.0,
            noise_sigma: noise,
            noise_seed: 0,
        }
    }

    /// Background colour where nothing is drawn (linear RGB).
    pub(crate) fn sky(&self) -> [f64; 3] {
        match self.kind {
            LightKind::Day => [0.35, 0.55, 0.85],
            LightKind::Dusk => [0.55, 0.35, 0.25],
            LightKind::Night => [0.01, 0.01, 0.01],
        }
    }

    /// Shader globals for this light, camera fields left for the caller.
    pub(crate) fn globals(&self, cam_pos: [f32; 3], cam_fwd: [f32; 3]) -> Globals {
        let az = self.sun_azimuth_deg.to_radians();
        let el = self.sun_elevation_deg.to_radians();
        // Azimuth clockwise from north in an east-north-up frame.
        let sun = [
            (az.sin() * el.cos()) as f32,
            (az.cos() * el.cos()) as f32,
            el.sin() as f32,
        ];
        let e = self.exposure as f32;
        let (sun_color, ambient, fog): ([f32; 3], [f32; 3], [f32; 3]) = match self.kind {
            LightKind::Day => ([1.05, 1.0, 0.92], [0.32, 0.36, 0.45], [0.7, 0.75, 0.82]),
            LightKind::Dusk => ([0.55, 0.32, 0.16], [0.1, 0.09, 0.11], [0.35, 0.27, 0.25]),
            LightKind::Night => ([0.0; 3], [0.02, 0.02, 0.02], [0.03, 0.03, 0.03]),
        };
        let ir = if self.kind == LightKind::Night {
            1.0
        } else {
            0.0
        };
        Globals {
            view_proj: [[0.0; 4]; 4],
            cam_pos: [cam_pos[0], cam_pos[1], cam_pos[2], 0.0],
            cam_fwd: [cam_fwd[0], cam_fwd[1], cam_fwd[2], 0.0],
            sun_dir: [sun[0], sun[1], sun[2], 0.0],
            sun_color: [sun_color[0] * e, sun_color[1] * e, sun_color[2] * e, 0.0],
            ambient: [ambient[0] * e, ambient[1] * e, ambient[2] * e, 0.0],
            fog: [fog[0], fog[1], fog[2], self.haze_per_m as f32],
            params: [
                ir,
                300.0 * e,
                self.noise_sigma as f32,
                (self.noise_seed % 65_536) as f32,
            ],
            // Filled in by the renderer, which knows where the camera looks.
            shadow_view_proj: [[0.0; 4]; 4],
            shadow: [0.0; 4],
        }
    }
}
