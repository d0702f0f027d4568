//! The farm map in the local frame: boundary, obstacles, zones and charging
//! stations, validated on construction.
//!
//! A [`Farm`] that exists is valid: closed simple rings, finite coordinates,
//! at least one station, every station inside the boundary and clear of
//! obstacles. Reading from GeoJSON lives in [`geojson`]; this module never
//! touches the file system.

pub mod geojson;

use crate::geo::LocalFrame;
use crate::geometry::{point_in_ring, ring_area, ring_self_intersection, signed_area2};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Largest farm area accepted, square metres (100 km^2). The local frame is
/// a tangent plane: beyond this it is no longer centimetre-accurate, and no
/// small farm is this big.
pub const MAX_AREA_M2: f64 = 100.0e6;
/// Smallest farm area accepted, square metres.
pub const MIN_AREA_M2: f64 = 1.0;

/// Identifier of a charging station (its `id` in the map, e.g. "S1").
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct StationId(pub String);

impl std::fmt::Display for StationId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// What an obstacle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    /// A tree or tree line.
    Tree,
    /// A house, barn, greenhouse or other building.
    Building,
    /// Anything else that stands up: a mast, a silo, power lines.
    Other,
}

/// The ground outline of an obstacle or zone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Footprint {
    /// An open ring (last point not repeated), counter-clockwise.
    Polygon(Vec<DVec2>),
    /// A disc.
    Circle {
        /// Centre, local metres.
        center: DVec2,
        /// Radius, metres.
        radius_m: f64,
    },
}

impl Footprint {
    /// Whether a point lies inside.
    pub fn contains(&self, p: DVec2) -> bool {
        match self {
            Footprint::Polygon(ring) => point_in_ring(p, ring),
            Footprint::Circle { center, radius_m } => p.distance(*center) < *radius_m,
        }
    }

    /// Points on the outline (a circle is sampled), for drawing and bounds.
    pub fn outline(&self) -> Vec<DVec2> {
        match self {
            Footprint::Polygon(ring) => ring.clone(),
            Footprint::Circle { center, radius_m } => (0..32)
                .map(|k| {
                    let a = k as f64 / 32.0 * std::f64::consts::TAU;
                    *center + DVec2::new(a.cos(), a.sin()) * *radius_m
                })
                .collect(),
        }
    }
}

/// Something the drone must keep its clearance from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// Name from the map, or "obstacle #k".
    pub name: String,
    /// What it is.
    pub kind: ObstacleKind,
    /// Height above ground, metres.
    pub height_m: f64,
    /// Ground outline.
    pub footprint: Footprint,
}

/// A named area: a no-fly zone or a zone the camera cannot observe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Zone {
    /// Name from the map, or "no_fly #k".
    pub name: String,
    /// Outline.
    pub footprint: Footprint,
}

/// A charging dock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Station {
    /// Its id.
    pub id: StationId,
    /// Position, local metres.
    pub position: DVec2,
}

/// The field's outline with optional holes (areas that are not farm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Boundary {
    /// Outer ring, open, counter-clockwise.
    pub outer: Vec<DVec2>,
    /// Holes, open rings, clockwise.
    pub holes: Vec<Vec<DVec2>>,
}

impl Boundary {
    /// Whether `p` is inside the outer ring and outside every hole.
    pub fn contains(&self, p: DVec2) -> bool {
        point_in_ring(p, &self.outer) && !self.holes.iter().any(|h| point_in_ring(p, h))
    }

    /// Area, square metres, holes taken out.
    pub fn area_m2(&self) -> f64 {
        ring_area(&self.outer) - self.holes.iter().map(|h| ring_area(h)).sum::<f64>()
    }

    /// Axis-aligned bounds (min, max) of the outer ring.
    pub fn bounds(&self) -> (DVec2, DVec2) {
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for p in &self.outer {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        (lo, hi)
    }
}

/// A validated farm map in the local frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Farm {
    /// Name of the farm.
    pub name: String,
    /// The local frame the map is expressed in.
    pub frame: LocalFrame,
    /// The field.
    pub boundary: Boundary,
    /// Trees, buildings and other obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Areas the drone must never enter.
    pub no_fly: Vec<Zone>,
    /// Areas the camera cannot see (under canopy, behind buildings); deer
    /// seen there are not trusted.
    pub non_observable: Vec<Zone>,
    /// Charging stations.
    pub stations: Vec<Station>,
}

/// What is wrong with a farm map. Each variant names the feature.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FarmError {
    /// The text is not JSON.
    #[error("the map is not valid JSON: {0}")]
    Json(String),
    /// The JSON is not the GeoJSON GUARD expects.
    #[error("{feature}: {problem}")]
    Format {
        /// Which feature (e.g. "feature #3 (obstacle 'house')").
        feature: String,
        /// What is wrong.
        problem: String,
    },
    /// A ring is not closed (first and last positions differ).
    #[error("{feature}: ring {ring} is not closed: its first and last positions differ")]
    UnclosedRing {
        /// Which feature.
        feature: String,
        /// Ring index (0 = outer).
        ring: usize,
    },
    /// A ring crosses itself.
    #[error("{feature}: ring {ring} crosses itself (edges {edge_a} and {edge_b})")]
    SelfIntersecting {
        /// Which feature.
        feature: String,
        /// Ring index (0 = outer).
        ring: usize,
        /// First edge index.
        edge_a: usize,
        /// Second edge index.
        edge_b: usize,
    },
    /// A coordinate is not a finite number in range.
    #[error("{feature}: coordinate {value} is {problem}")]
    BadCoordinate {
        /// Which feature.
        feature: String,
        /// The value as read.
        value: String,
        /// Why it is refused.
        problem: String,
    },
    /// The map has no boundary, or more than one.
    #[error("the map must have exactly one feature with role \"boundary\"; it has {0}")]
    BoundaryCount(usize),
    /// The field is empty or absurdly large.
    #[error("the boundary encloses {area_m2:.1} m^2; accepted is {min} to {max} m^2")]
    Area {
        /// Enclosed area.
        area_m2: f64,
        /// Smallest accepted.
        min: f64,
        /// Largest accepted.
        max: f64,
    },
    /// There is no charging station.
    #[error("the map has no feature with role \"station\": GUARD needs a dock to start from")]
    NoStation,
    /// Two stations share an id.
    #[error("station id '{0}' is used twice")]
    DuplicateStation(String),
    /// A station lies outside the field.
    #[error("station '{0}' is outside the boundary")]
    StationOutside(String),
    /// A station lies inside an obstacle or a no-fly zone.
    #[error("station '{station}' is inside {what}")]
    StationBlocked {
        /// The station.
        station: String,
        /// The obstacle or zone.
        what: String,
    },
    /// A hole is not inside the outer ring.
    #[error("boundary hole {0} is not inside the outer ring")]
    HoleOutside(usize),
}

fn check_ring(feature: &str, ring_index: usize, ring: &[DVec2]) -> Result<(), FarmError> {
    if ring.len() < 3 {
        return Err(FarmError::Format {
            feature: feature.to_string(),
            problem: format!(
                "ring {ring_index} has {} distinct positions; a ring needs at least 3",
                ring.len()
            ),
        });
    }
    if let Some((a, b)) = ring_self_intersection(ring) {
        return Err(FarmError::SelfIntersecting {
            feature: feature.to_string(),
            ring: ring_index,
            edge_a: a,
            edge_b: b,
        });
    }
    if signed_area2(ring).abs() < 1e-9 {
        return Err(FarmError::Format {
            feature: feature.to_string(),
            problem: format!("ring {ring_index} encloses no area"),
        });
    }
    Ok(())
}

fn check_footprint(feature: &str, fp: &Footprint) -> Result<(), FarmError> {
    match fp {
        Footprint::Polygon(ring) => check_ring(feature, 0, ring),
        Footprint::Circle { center, radius_m } => {
            if !(center.is_finite() && radius_m.is_finite() && *radius_m > 0.0) {
                return Err(FarmError::Format {
                    feature: feature.to_string(),
                    problem: format!("radius_m must be a positive number, got {radius_m}"),
                });
            }
            Ok(())
        }
    }
}

/// Orients an open ring counter-clockwise (`ccw`) or clockwise.
pub fn orient_ring(mut ring: Vec<DVec2>, ccw: bool) -> Vec<DVec2> {
    if (signed_area2(&ring) > 0.0) != ccw {
        ring.reverse();
    }
    ring
}

impl Farm {
    /// Builds and validates a farm from its parts, given in the local frame.
    /// Rings are re-oriented (outer and footprints counter-clockwise, holes
    /// clockwise).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: String,
        frame: LocalFrame,
        boundary: Boundary,
        obstacles: Vec<Obstacle>,
        no_fly: Vec<Zone>,
        non_observable: Vec<Zone>,
        stations: Vec<Station>,
    ) -> Result<Farm, FarmError> {
        check_ring("boundary", 0, &boundary.outer)?;
        for (k, h) in boundary.holes.iter().enumerate() {
            check_ring("boundary", k + 1, h)?;
            if !h.iter().all(|p| point_in_ring(*p, &boundary.outer)) {
                return Err(FarmError::HoleOutside(k + 1));
            }
        }
        let boundary = Boundary {
            outer: orient_ring(boundary.outer, true),
            holes: boundary
                .holes
                .into_iter()
                .map(|h| orient_ring(h, false))
                .collect(),
        };
        let area = boundary.area_m2();
        if !(MIN_AREA_M2..=MAX_AREA_M2).contains(&area) {
            return Err(FarmError::Area {
                area_m2: area,
                min: MIN_AREA_M2,
                max: MAX_AREA_M2,
            });
        }
        let reorient = |fp: Footprint| match fp {
            Footprint::Polygon(r) => Footprint::Polygon(orient_ring(r, true)),
            c => c,
        };
        let mut obs = Vec::with_capacity(obstacles.len());
        for o in obstacles {
            let feature = format!("obstacle '{}'", o.name);
            check_footprint(&feature, &o.footprint)?;
            if !(o.height_m.is_finite() && o.height_m > 0.0) {
                return Err(FarmError::Format {
                    feature,
                    problem: format!("height_m must be a positive number, got {}", o.height_m),
                });
            }
            obs.push(Obstacle {
                footprint: reorient(o.footprint),
                ..o
            });
        }
        let zones = |list: Vec<Zone>, role: &str| -> Result<Vec<Zone>, FarmError> {
            let mut out = Vec::with_capacity(list.len());
            for z in list {
                check_footprint(&format!("{role} '{}'", z.name), &z.footprint)?;
                out.push(Zone {
                    footprint: reorient(z.footprint),
                    ..z
                });
            }
            Ok(out)
        };
        let no_fly = zones(no_fly, "no_fly")?;
        let non_observable = zones(non_observable, "non_observable")?;
        if stations.is_empty() {
            return Err(FarmError::NoStation);
        }
        for (k, s) in stations.iter().enumerate() {
            if stations[..k].iter().any(|o| o.id == s.id) {
                return Err(FarmError::DuplicateStation(s.id.0.clone()));
            }
            if !boundary.contains(s.position) {
                return Err(FarmError::StationOutside(s.id.0.clone()));
            }
            if let Some(o) = obs.iter().find(|o| o.footprint.contains(s.position)) {
                return Err(FarmError::StationBlocked {
                    station: s.id.0.clone(),
                    what: format!("obstacle '{}'", o.name),
                });
            }
            if let Some(z) = no_fly.iter().find(|z| z.footprint.contains(s.position)) {
                return Err(FarmError::StationBlocked {
                    station: s.id.0.clone(),
                    what: format!("no-fly zone '{}'", z.name),
                });
            }
        }
        Ok(Farm {
            name,
            frame,
            boundary,
            obstacles: obs,
            no_fly,
            non_observable,
            stations,
        })
    }

    /// The station with this id.
    pub fn station(&self, id: &str) -> Option<&Station> {
        self.stations.iter().find(|s| s.id.0 == id)
    }
}
