//! The drone camera's pinhole model: world <-> pixel.
//!
//! One projection for everyone: the twin's sensing uses it to place deer in
//! the image, the renderer will draw with the same intrinsics and pose, and
//! the vision post-processing uses its inverse to put a detection's ground
//! contact point on the map (geofence-aware rejection). World frame: the
//! farm's local ENU metres (x east, y north, z up, ground at z = 0). Camera
//! frame: x right, y down, z forward (OpenCV's). Yaw is the heading of the
//! optical axis, radians counter-clockwise from east; pitch is its elevation,
//! radians (0 level, -pi/2 straight down). No roll: the gimbal levels it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Image size and field of view (square pixels, centred principal point).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
}

impl Default for Intrinsics {
    /// 640 x 640, 90 degrees (assumed: a wide-angle companion camera).
    fn default() -> Self {
        Intrinsics {
            width_px: 640,
            height_px: 640,
            hfov_deg: 90.0,
        }
    }
}

impl Intrinsics {
    /// Focal length, pixels.
    pub fn focal_px(&self) -> f64 {
        f64::from(self.width_px) / 2.0 / (self.hfov_deg.to_radians() / 2.0).tan()
    }
}

/// Where the camera is and where it looks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPose {
    /// Optical centre, local metres (z above ground).
    pub position_m: [f64; 3],
    /// Heading of the optical axis, radians counter-clockwise from east.
    pub yaw_rad: f64,
    /// Elevation of the optical axis, radians (negative looks down).
    pub pitch_rad: f64,
}

/// A camera: intrinsics and pose, with its axes precomputed.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    intr: Intrinsics,
    centre: DVec3,
    forward: DVec3,
    right: DVec3,
    down: DVec3,
    focal: f64,
}

impl Camera {
    /// The camera at `pose`.
    pub fn new(intr: Intrinsics, pose: &CameraPose) -> Self {
        let (sy, cy) = pose.yaw_rad.sin_cos();
        let (sp, cp) = pose.pitch_rad.sin_cos();
        let forward = DVec3::new(cp * cy, cp * sy, sp);
        let right = DVec3::new(sy, -cy, 0.0);
        let down = forward.cross(right);
        Camera {
            intr,
            centre: DVec3::from_array(pose.position_m),
            forward,
            right,
            down,
            focal: intr.focal_px(),
        }
    }

    /// Optical centre, local metres.
    pub fn centre(&self) -> DVec3 {
        self.centre
    }

    /// The camera's axes in the world: (right, down, forward), unit vectors.
    pub fn axes(&self) -> (DVec3, DVec3, DVec3) {
        (self.right, self.down, self.forward)
    }

    /// Intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intr
    }

    /// Pixel of a world point and its depth along the axis, metres; `None`
    /// behind the camera. The pixel may lie outside the image.
    pub fn project(&self, p: DVec3) -> Option<([f64; 2], f64)> {
        let v = p - self.centre;
        let z = v.dot(self.forward);
        if z <= 1e-6 {
            return None;
        }
        let u = f64::from(self.intr.width_px) / 2.0 + self.focal * v.dot(self.right) / z;
        let w = f64::from(self.intr.height_px) / 2.0 + self.focal * v.dot(self.down) / z;
        Some(([u, w], z))
    }

    /// Whether a pixel lies in the image.
    pub fn in_image(&self, px: [f64; 2]) -> bool {
        (0.0..f64::from(self.intr.width_px)).contains(&px[0])
            && (0.0..f64::from(self.intr.height_px)).contains(&px[1])
    }

    /// Where the ray through pixel `px` meets the ground (z = 0), or `None`
    /// when it points at or above the horizon.
    pub fn ground_point(&self, px: [f64; 2]) -> Option<DVec3> {
        let dir = self.forward
            + self.right * ((px[0] - f64::from(self.intr.width_px) / 2.0) / self.focal)
            + self.down * ((px[1] - f64::from(self.intr.height_px) / 2.0) / self.focal);
        if dir.z >= -1e-9 || self.centre.z <= 0.0 {
            return None;
        }
        let t = -self.centre.z / dir.z;
        Some(self.centre + dir * t)
    }

    /// Pixel box (x1, y1, x2, y2) of an upright box standing on the ground at
    /// `ground`, `length_m` x `length_m` wide and `height_m` tall, seen from
    /// this camera; `None` when any corner is behind the camera.
    pub fn box_of(&self, ground: DVec3, length_m: f64, height_m: f64) -> Option<[f64; 4]> {
        let h = length_m / 2.0;
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for (dx, dy, dz) in [
            (-h, -h, 0.0),
            (h, -h, 0.0),
            (-h, h, 0.0),
            (h, h, 0.0),
            (-h, -h, height_m),
            (h, -h, height_m),
            (-h, h, height_m),
            (h, h, height_m),
        ] {
            let (px, _) = self.project(ground + DVec3::new(dx, dy, dz))?;
            b[0] = b[0].min(px[0]);
            b[1] = b[1].min(px[1]);
            b[2] = b[2].max(px[0]);
            b[3] = b[3].max(px[1]);
        }
        Some(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(pitch_deg: f64) -> Camera {
        Camera::new(
            Intrinsics::default(),
            &CameraPose {
                position_m: [10.0, 20.0, 15.0],
                yaw_rad: 0.3,
                pitch_rad: pitch_deg.to_radians(),
            },
        )
    }

    #[test]
    fn nadir_centre_sees_the_point_below() {
        let c = cam(-90.0);
        let (px, depth) = c.project(DVec3::new(10.0, 20.0, 0.0)).expect("in front");
        assert!((px[0] - 320.0).abs() < 1e-9 && (px[1] - 320.0).abs() < 1e-9);
        assert!((depth - 15.0).abs() < 1e-9);
        // 90 degrees of view at 15 m: the image edge is 15 m away.
        let g = c.ground_point([640.0, 320.0]).expect("ground");
        assert!((g.truncate().distance(glam::DVec2::new(10.0, 20.0)) - 15.0).abs() < 1e-9);
    }

    #[test]
    fn ground_point_inverts_project() {
        for pitch in [-90.0, -60.0, -35.0] {
            let c = cam(pitch);
            for px in [[12.0, 600.0], [320.0, 320.0], [500.0, 400.0]] {
                let Some(g) = c.ground_point(px) else {
                    continue;
                };
                let (back, _) = c.project(g).expect("in front");
                assert!((back[0] - px[0]).abs() < 1e-6 && (back[1] - px[1]).abs() < 1e-6);
            }
        }
        assert!(cam(10.0).ground_point([320.0, 320.0]).is_none());
    }
}
