//! Recent positions from telemetry, for the camera's pose at the moment a
//! frame was taken: the position then, PX4's heading (ATTITUDE; the
//! direction of motion until one arrives), the gimbal's pitch.

use guard_core::camera::CameraPose;
use guard_core::time::Timestamp;
use std::collections::VecDeque;

/// Positions kept.
const KEEP: usize = 200;

/// The vehicle's recent positions and heading.
#[derive(Default)]
pub struct PoseHistory {
    points: VecDeque<(Timestamp, [f64; 3])>,
    heading_rad: f64,
}

impl PoseHistory {
    /// A position at `t`, with PX4's heading when it sent one.
    pub fn push(&mut self, t: Timestamp, p: [f64; 3], yaw_rad: Option<f64>) {
        if let Some(y) = yaw_rad {
            self.heading_rad = y;
        } else if let Some((_, q)) = self.points.back() {
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            if dx.hypot(dy) > 0.05 {
                self.heading_rad = dy.atan2(dx);
            }
        }
        self.points.push_back((t, p));
        while self.points.len() > KEEP {
            self.points.pop_front();
        }
    }

    /// The camera's pose at `t` (the latest position at or before it, else
    /// the oldest kept); `None` before any telemetry.
    pub fn camera_at(&self, t: Timestamp, pitch_deg: f64) -> Option<CameraPose> {
        let (_, p) = self
            .points
            .iter()
            .rev()
            .find(|(s, _)| *s <= t)
            .or(self.points.front())?;
        Some(CameraPose {
            position_m: *p,
            yaw_rad: self.heading_rad,
            pitch_rad: pitch_deg.to_radians(),
        })
    }

    /// The latest position.
    pub fn latest(&self) -> Option<[f64; 3]> {
        self.points.back().map(|(_, p)| *p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pose_is_the_one_of_the_frame_s_moment() {
        let mut h = PoseHistory::default();
        assert!(h.camera_at(Timestamp(5), -60.0).is_none());
        h.push(Timestamp(10), [0.0, 0.0, 10.0], None);
        h.push(Timestamp(20), [1.0, 0.0, 10.0], None);
        h.push(Timestamp(30), [1.0, 1.0, 10.0], Some(0.5));
        let at = |t| h.camera_at(Timestamp(t), -60.0).expect("pose").position_m;
        assert_eq!(at(25), [1.0, 0.0, 10.0]);
        assert_eq!(at(5), [0.0, 0.0, 10.0]);
        assert_eq!(at(99), [1.0, 1.0, 10.0]);
        assert_eq!(
            h.camera_at(Timestamp(30), -60.0).expect("pose").yaw_rad,
            0.5
        );
        assert_eq!(h.latest(), Some([1.0, 1.0, 10.0]));
    }
}
