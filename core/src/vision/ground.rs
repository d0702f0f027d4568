//! Geofence-aware rejection: a detection's ground contact point (the bottom
//! centre of its box) is projected through the camera onto the ground and
//! kept only inside the boundary, outside non-observable zones, and when
//! the box's size is plausible for a deer at that range. A box cut off by
//! the frame's edge is only a part of the deer, so it is never too small.

use super::Detection;
use crate::camera::Camera;
use crate::farm::{Boundary, Zone};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A detection placed on the map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sighting {
    /// Ground contact point, local metres.
    pub ground_m: DVec2,
    /// Distance from the camera, metres.
    pub range_m: f64,
    /// Detector confidence.
    pub confidence: f64,
}

/// Why a detection was not kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// Confidence under the threshold.
    BelowThreshold,
    /// Not the deer class.
    OtherClass,
    /// The box's foot is at or above the horizon.
    AboveHorizon,
    /// The ground point lies outside the field.
    OutsideBoundary,
    /// The ground point lies in a zone the camera cannot observe.
    NonObservable(String),
    /// The box is too small or too large for a deer at that range.
    ImplausibleSize {
        /// Size the box implies, metres.
        size_m: f64,
    },
}

/// The filter: a threshold and the parts of the map it needs.
#[derive(Debug, Clone)]
pub struct GroundFilter {
    /// Detections below this confidence are dropped (the paper's F1-optimal
    /// threshold is 0.337).
    pub threshold: f64,
    /// Smallest and largest plausible deer extent, metres.
    pub size_range_m: (f64, f64),
    boundary: Boundary,
    non_observable: Vec<Zone>,
}

/// A box side this close to the frame's edge, pixels, is cut off by it.
const EDGE_PX: f64 = 1.0;

impl GroundFilter {
    /// A filter for a field with its non-observable zones.
    pub fn new(threshold: f64, boundary: Boundary, non_observable: Vec<Zone>) -> Self {
        GroundFilter {
            threshold,
            size_range_m: (0.4, 3.5),
            boundary,
            non_observable,
        }
    }

    /// Place a detection on the map or say why not.
    pub fn locate(&self, camera: &Camera, d: &Detection) -> Result<Sighting, Rejection> {
        if d.class != super::DEER_CLASS {
            return Err(Rejection::OtherClass);
        }
        if d.confidence.is_nan() || d.confidence < self.threshold {
            return Err(Rejection::BelowThreshold);
        }
        let [x1, y1, x2, y2] = d.bbox_px;
        let foot = [(x1 + x2) / 2.0, y2];
        let g = camera.ground_point(foot).ok_or(Rejection::AboveHorizon)?;
        let ground = g.truncate();
        if !self.boundary.contains(ground) {
            return Err(Rejection::OutsideBoundary);
        }
        if let Some(z) = self
            .non_observable
            .iter()
            .find(|z| z.footprint.contains(ground))
        {
            return Err(Rejection::NonObservable(z.name.clone()));
        }
        let range = g.distance(camera.centre());
        let intr = camera.intrinsics();
        let extent_px = (x2 - x1).max(y2 - y1).max(0.0);
        let size_m = extent_px * range / intr.focal_px();
        let cut = x1 <= EDGE_PX
            || y1 <= EDGE_PX
            || x2 >= f64::from(intr.width_px) - EDGE_PX
            || y2 >= f64::from(intr.height_px) - EDGE_PX;
        let too_small = size_m < self.size_range_m.0 && !cut;
        if size_m.is_nan() || too_small || size_m > self.size_range_m.1 {
            return Err(Rejection::ImplausibleSize { size_m });
        }
        Ok(Sighting {
            ground_m: ground,
            range_m: range,
            confidence: d.confidence,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraPose, Intrinsics};
    use crate::farm::Footprint;
    use glam::DVec3;

    fn square() -> Boundary {
        Boundary {
            outer: vec![
                DVec2::new(0.0, 0.0),
                DVec2::new(100.0, 0.0),
                DVec2::new(100.0, 100.0),
                DVec2::new(0.0, 100.0),
            ],
            holes: vec![],
        }
    }

    fn cam(x: f64) -> Camera {
        Camera::new(
            Intrinsics::default(),
            &CameraPose {
                position_m: [x, 50.0, 15.0],
                yaw_rad: 0.0,
                pitch_rad: (-60.0f64).to_radians(),
            },
        )
    }

    #[test]
    fn a_deer_box_lands_where_the_deer_stands() {
        let zone = Zone {
            name: "shed shade".into(),
            footprint: Footprint::Circle {
                center: DVec2::new(30.0, 20.0),
                radius_m: 5.0,
            },
        };
        let f = GroundFilter::new(0.337, square(), vec![zone]);
        let c = cam(40.0);
        let deer = DVec3::new(52.0, 48.0, 0.0);
        let bbox = c.box_of(deer, 1.6, 1.0).expect("visible");
        let d = Detection {
            bbox_px: bbox,
            confidence: 0.8,
            class: 0,
        };
        let s = f.locate(&c, &d).expect("kept");
        assert!(
            s.ground_m.distance(deer.truncate()) < 1.5,
            "{:?}",
            s.ground_m
        );
        assert_eq!(
            f.locate(
                &c,
                &Detection {
                    confidence: 0.2,
                    ..d
                }
            ),
            Err(Rejection::BelowThreshold)
        );
        // The same box seen from a camera 60 m further east is outside.
        let outside = cam(100.0);
        let b2 = outside
            .box_of(DVec3::new(112.0, 48.0, 0.0), 1.6, 1.0)
            .expect("visible");
        assert_eq!(
            f.locate(&outside, &Detection { bbox_px: b2, ..d }),
            Err(Rejection::OutsideBoundary)
        );
        // A box the size of a barn is no deer.
        let big = c.box_of(deer, 9.0, 6.0).expect("visible");
        assert!(matches!(
            f.locate(&c, &Detection { bbox_px: big, ..d }),
            Err(Rejection::ImplausibleSize { .. })
        ));
        let shade = c.box_of(DVec3::new(30.0, 20.0, 0.0), 1.6, 1.0);
        if let Some(b) = shade {
            assert_eq!(
                f.locate(&c, &Detection { bbox_px: b, ..d }),
                Err(Rejection::NonObservable("shed shade".into()))
            );
        }
    }

    #[test]
    fn a_box_cut_off_by_the_frame_is_never_too_small() {
        let f = GroundFilter::new(0.337, square(), vec![]);
        let c = cam(40.0);
        let d = |bbox_px| Detection {
            bbox_px,
            confidence: 0.8,
            class: 0,
        };
        // 4 px is about 0.2 m at this range: too small for a whole deer.
        let inside = d([300.0, 400.0, 304.0, 404.0]);
        assert!(matches!(
            f.locate(&c, &inside),
            Err(Rejection::ImplausibleSize { size_m }) if size_m < 0.4
        ));
        // The same sliver at each edge of the 640 x 640 frame is a deer's
        // part and kept.
        for b in [
            [0.0, 400.0, 4.0, 404.0],
            [636.0, 400.0, 640.0, 404.0],
            [300.0, 636.0, 304.0, 640.0],
        ] {
            assert!(f.locate(&c, &d(b)).is_ok(), "{b:?}");
        }
        // A cut-off box still cannot be larger than a deer.
        let barn = d([0.0, 300.0, 400.0, 500.0]);
        assert!(matches!(
            f.locate(&c, &barn),
            Err(Rejection::ImplausibleSize { .. })
        ));
    }
}
