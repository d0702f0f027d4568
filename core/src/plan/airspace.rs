//! Where the drone may fly at a given altitude: inside the boundary (with a
//! margin), outside holes and no-fly zones, and never within the clearance
//! of an obstacle.
//!
//! Obstacles are 3D solids in parry3d (prisms from the ground to their
//! height, cylinders for trees given as point + radius) and the flight is a
//! segment at the flight altitude. The keep-out around an obstacle is an
//! ellipsoidal clearance: `horizontal_m` sideways, `vertical_m` above its top
//! (vertical is larger by default: tree heights are uncertain, barometric
//! altitude drifts, downwash tears greenhouse film). It is computed exactly as
//! a Euclidean distance in a frame whose z axis is scaled by
//! horizontal / vertical, so a low building well under the flight altitude
//! does not block and a tall tree does. Boundary and no-fly zones are unbounded upwards and checked in the
//! plane. This module answers questions; it never changes a plan.

use crate::farm::{Farm, Footprint};
use crate::geometry::{
    convex_hull, point_in_ring, point_outline_distance, segment_outline_distance,
    segment_ring_distance, triangulate,
};
use glam::DVec2;
use parry3d::math::{Pose, Vector};
use parry3d::shape::{Compound, ConvexPolyhedron, Cuboid, Cylinder, Segment, SharedShape};
use serde::Serialize;

/// Tolerance on clearance comparisons, metres (parry3d works in f32).
const TOLERANCE_M: f64 = 1e-3;

/// Why a point or a segment is not flyable.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", content = "what", rename_all = "snake_case")]
pub enum Conflict {
    /// Outside the field, or closer to its edge than the boundary margin.
    OutsideBoundary,
    /// In a hole of the boundary (or within the margin of one).
    InHole(usize),
    /// In or too near a no-fly zone.
    NoFly(String),
    /// Within the clearance of an obstacle.
    Obstacle(String),
    /// No safe path joins it to its station.
    Unreachable,
}

impl std::fmt::Display for Conflict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Conflict::OutsideBoundary => write!(f, "outside the boundary or within its margin"),
            Conflict::InHole(k) => write!(f, "in boundary hole {k}"),
            Conflict::NoFly(n) => write!(f, "in or near no-fly zone '{n}'"),
            Conflict::Obstacle(n) => write!(f, "within the clearance of obstacle '{n}'"),
            Conflict::Unreachable => write!(f, "no safe path from the station"),
        }
    }
}

/// Clearance kept from obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Clearance {
    /// Sideways, metres (also kept from no-fly zones).
    pub horizontal_m: f64,
    /// Above an obstacle's top, metres.
    pub vertical_m: f64,
}

/// An obstacle as a solid.
struct Solid {
    name: String,
    shape: SharedShape,
    pose: Pose,
    lo: DVec2,
    hi: DVec2,
    footprint: Footprint,
    /// Horizontal keep-out radius around the footprint at flight altitude
    /// (0 when the drone clears the top by the clearance).
    horizontal_m: f64,
}

/// A region to keep out of in the plane, with the distance to keep.
pub struct Keepout<'a> {
    /// Its outline.
    pub footprint: &'a Footprint,
    /// Distance to keep from it, metres.
    pub margin_m: f64,
    /// Whether the outline is the field's outer edge (keep inside it).
    pub keep_inside: bool,
}

/// The flyable space at one altitude.
pub struct Airspace {
    altitude_m: f64,
    clearance_m: f64,
    /// z scale of the clearance frame (horizontal / vertical clearance).
    z_scale: f64,
    boundary_margin_m: f64,
    outer: Footprint,
    holes: Vec<Footprint>,
    no_fly: Vec<(String, Footprint)>,
    solids: Vec<Solid>,
}

fn prism(ring: &[DVec2], height: f32) -> Option<SharedShape> {
    let pts3 = |corners: &[DVec2]| -> Vec<Vector> {
        corners
            .iter()
            .flat_map(|p| {
                [
                    Vector::new(p.x as f32, p.y as f32, 0.0),
                    Vector::new(p.x as f32, p.y as f32, height),
                ]
            })
            .collect()
    };
    let hull = convex_hull(ring);
    let convex = hull.len() == ring.len();
    if convex {
        return ConvexPolyhedron::from_convex_hull(&pts3(ring)).map(SharedShape::new);
    }
    let parts: Vec<(Pose, SharedShape)> = triangulate(ring)
        .iter()
        .filter_map(|t| {
            ConvexPolyhedron::from_convex_hull(&pts3(&[ring[t[0]], ring[t[1]], ring[t[2]]]))
                .map(|c| (Pose::IDENTITY, SharedShape::new(c)))
        })
        .collect();
    if parts.is_empty() {
        return None;
    }
    Some(SharedShape::new(Compound::new(parts)))
}

impl Airspace {
    /// The airspace of `farm` for flight at `altitude_m`, keeping
    /// `clearance` from obstacles (horizontal also from no-fly zones) and
    /// `boundary_margin_m` inside the boundary.
    pub fn new(farm: &Farm, altitude_m: f64, clearance: Clearance, boundary_margin_m: f64) -> Self {
        let clearance_m = clearance.horizontal_m;
        let z_scale = clearance.z_scale();
        let solids = farm
            .obstacles
            .iter()
            .filter_map(|o| {
                let h = (o.height_m * z_scale) as f32;
                let (shape, pose) = match &o.footprint {
                    Footprint::Polygon(ring) => {
                        // An axis-aligned rectangle is a cuboid; anything
                        // else a prism.
                        let (lo, hi) = bounds(ring);
                        let is_box = ring.len() == 4
                            && ring.iter().all(|p| {
                                (p.x == lo.x || p.x == hi.x) && (p.y == lo.y || p.y == hi.y)
                            });
                        if is_box {
                            let c = (lo + hi) / 2.0;
                            let half = (hi - lo) / 2.0;
                            (
                                SharedShape::new(Cuboid::new(Vector::new(
                                    half.x as f32,
                                    half.y as f32,
                                    h / 2.0,
                                ))),
                                Pose::translation(c.x as f32, c.y as f32, h / 2.0),
                            )
                        } else {
                            (prism(ring, h)?, Pose::IDENTITY)
                        }
                    }
                    Footprint::Circle { center, radius_m } => (
                        SharedShape::new(Cylinder::new(h / 2.0, *radius_m as f32)),
                        Pose::from_parts(
                            Vector::new(center.x as f32, center.y as f32, h / 2.0),
                            parry3d::math::Rot3::from_rotation_x(std::f32::consts::FRAC_PI_2),
                        ),
                    ),
                };
                let over = (altitude_m - o.height_m) * z_scale;
                let horizontal_m = if over <= 0.0 {
                    clearance_m
                } else if over >= clearance_m {
                    0.0
                } else {
                    (clearance_m * clearance_m - over * over).sqrt()
                };
                let (lo, hi) = bounds(&o.footprint.outline());
                let pad = DVec2::splat(clearance_m + 1.0);
                Some(Solid {
                    name: o.name.clone(),
                    shape,
                    pose,
                    lo: lo - pad,
                    hi: hi + pad,
                    footprint: o.footprint.clone(),
                    horizontal_m,
                })
            })
            .collect();
        Airspace {
            altitude_m,
            clearance_m,
            z_scale,
            boundary_margin_m,
            outer: Footprint::Polygon(farm.boundary.outer.clone()),
            holes: farm
                .boundary
                .holes
                .iter()
                .map(|h| Footprint::Polygon(h.clone()))
                .collect(),
            no_fly: farm
                .no_fly
                .iter()
                .map(|z| (z.name.clone(), z.footprint.clone()))
                .collect(),
            solids,
        }
    }

    /// Flight altitude, metres above ground.
    pub fn altitude_m(&self) -> f64 {
        self.altitude_m
    }

    /// Horizontal clearance kept from obstacles and no-fly zones, metres.
    pub fn clearance_m(&self) -> f64 {
        self.clearance_m
    }

    /// Flight altitude in the clearance frame.
    fn z(&self) -> f64 {
        self.altitude_m * self.z_scale
    }

    /// Margin kept inside the boundary, metres.
    pub fn boundary_margin_m(&self) -> f64 {
        self.boundary_margin_m
    }

    /// Everything to keep out of in the plane at this altitude, each with
    /// its margin: obstacles that block at this altitude, no-fly zones,
    /// holes and the outer edge. Used to place detour points.
    pub fn keepouts(&self) -> Vec<Keepout<'_>> {
        let mut out = vec![Keepout {
            footprint: &self.outer,
            margin_m: self.boundary_margin_m,
            keep_inside: true,
        }];
        out.extend(self.holes.iter().map(|h| Keepout {
            footprint: h,
            margin_m: self.boundary_margin_m,
            keep_inside: false,
        }));
        out.extend(self.no_fly.iter().map(|(_, z)| Keepout {
            footprint: z,
            margin_m: self.clearance_m,
            keep_inside: false,
        }));
        out.extend(
            self.solids
                .iter()
                .filter(|s| s.horizontal_m > 0.0)
                .map(|s| Keepout {
                    footprint: &s.footprint,
                    margin_m: s.horizontal_m,
                    keep_inside: false,
                }),
        );
        out
    }

    /// Why a hover point at the flight altitude is not flyable, if it is not.
    pub fn point_conflict(&self, p: DVec2) -> Option<Conflict> {
        let Footprint::Polygon(outer) = &self.outer else {
            return Some(Conflict::OutsideBoundary);
        };
        if !point_in_ring(p, outer) || point_outline_distance(p, outer) < self.boundary_margin_m {
            return Some(Conflict::OutsideBoundary);
        }
        for (k, h) in self.holes.iter().enumerate() {
            if planar_distance_point(p, h) < self.boundary_margin_m.max(TOLERANCE_M) {
                return Some(Conflict::InHole(k + 1));
            }
        }
        for (name, z) in &self.no_fly {
            if planar_distance_point(p, z) < self.clearance_m.max(TOLERANCE_M) {
                return Some(Conflict::NoFly(name.clone()));
            }
        }
        let q = Vector::new(p.x as f32, p.y as f32, self.z() as f32);
        for s in &self.solids {
            if p.x < s.lo.x || p.y < s.lo.y || p.x > s.hi.x || p.y > s.hi.y {
                continue;
            }
            let d = s.shape.distance_to_point(&s.pose, q, true) as f64;
            if d < self.clearance_m - TOLERANCE_M {
                return Some(Conflict::Obstacle(s.name.clone()));
            }
        }
        None
    }

    /// Why the straight flight from `a` to `b` is not flyable, if it is not.
    pub fn segment_conflict(&self, a: DVec2, b: DVec2) -> Option<Conflict> {
        let Footprint::Polygon(outer) = &self.outer else {
            return Some(Conflict::OutsideBoundary);
        };
        if !point_in_ring(a, outer)
            || segment_outline_distance(a, b, outer)
                < self.boundary_margin_m.max(TOLERANCE_M) - TOLERANCE_M
        {
            return Some(Conflict::OutsideBoundary);
        }
        for (k, h) in self.holes.iter().enumerate() {
            if planar_distance_segment(a, b, h) < self.boundary_margin_m.max(TOLERANCE_M) - 1e-9 {
                return Some(Conflict::InHole(k + 1));
            }
        }
        for (name, z) in &self.no_fly {
            if planar_distance_segment(a, b, z) < self.clearance_m.max(TOLERANCE_M) - TOLERANCE_M {
                return Some(Conflict::NoFly(name.clone()));
            }
        }
        let (lo, hi) = (a.min(b), a.max(b));
        let z = self.z() as f32;
        let seg = Segment::new(
            Vector::new(a.x as f32, a.y as f32, z),
            Vector::new(b.x as f32, b.y as f32, z),
        );
        for s in &self.solids {
            if hi.x < s.lo.x || hi.y < s.lo.y || lo.x > s.hi.x || lo.y > s.hi.y {
                continue;
            }
            // The distance in 3D is never below the distance in the plane:
            // a segment that far from the footprint needs no exact query.
            if planar_distance_segment(a, b, &s.footprint) >= self.clearance_m + TOLERANCE_M {
                continue;
            }
            let d = match parry3d::query::distance(&Pose::IDENTITY, &seg, &s.pose, s.shape.as_ref())
            {
                Ok(r) => r.distance as f64,
                // Every shape built here is supported; treat the impossible
                // as blocked rather than fly into it.
                Err(_) => 0.0,
            };
            if d < self.clearance_m - TOLERANCE_M {
                return Some(Conflict::Obstacle(s.name.clone()));
            }
        }
        None
    }
}

fn blocks(altitude_m: f64, height_m: f64, horizontal_m: f64, z_scale: f64) -> bool {
    (altitude_m - height_m) * z_scale < horizontal_m
}

impl Clearance {
    /// Scale of the vertical axis that makes this clearance a sphere.
    fn z_scale(&self) -> f64 {
        if self.horizontal_m > 0.0 && self.vertical_m > 0.0 {
            self.horizontal_m / self.vertical_m
        } else {
            1.0
        }
    }

    /// Whether an obstacle `height_m` tall must be flown round (not over)
    /// at `altitude_m`.
    pub fn blocks(&self, altitude_m: f64, height_m: f64) -> bool {
        blocks(altitude_m, height_m, self.horizontal_m, self.z_scale())
    }
}

fn bounds(pts: &[DVec2]) -> (DVec2, DVec2) {
    pts.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

/// Distance from a point to a region (zero inside).
pub fn planar_distance_point(p: DVec2, fp: &Footprint) -> f64 {
    match fp {
        Footprint::Polygon(r) => {
            if point_in_ring(p, r) {
                0.0
            } else {
                point_outline_distance(p, r)
            }
        }
        Footprint::Circle { center, radius_m } => (p.distance(*center) - radius_m).max(0.0),
    }
}

/// Distance from a segment to a region (zero when it touches or enters).
pub fn planar_distance_segment(a: DVec2, b: DVec2, fp: &Footprint) -> f64 {
    match fp {
        Footprint::Polygon(r) => segment_ring_distance(a, b, r),
        Footprint::Circle { center, radius_m } => {
            (crate::geometry::point_segment_distance(*center, a, b) - radius_m).max(0.0)
        }
    }
}
