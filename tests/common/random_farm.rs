//! Random farms for property tests: a star-shaped field with buildings and
//! trees, and up to two stations near its centre where they are clear.

use glam::DVec2;
use guard_core::farm::{Boundary, Farm, Footprint, Obstacle, ObstacleKind, Station, StationId};
use guard_core::geo::{LatLon, LocalFrame};
use guard_core::geometry::{point_in_ring, segment_ring_distance};
use proptest::prelude::*;

#[derive(Debug, Clone)]
pub struct Spec {
    pub radii: Vec<f64>,
    pub boxes: Vec<(f64, f64, f64, f64)>,
    pub trees: Vec<(f64, f64, f64)>,
    pub spacing: f64,
    pub drones: usize,
    pub solver: usize,
    pub seed: u64,
}

pub fn spec() -> impl Strategy<Value = Spec> {
    (
        prop::collection::vec(110.0f64..220.0, 5..11),
        prop::collection::vec(
            (
                -120.0f64..120.0,
                -100.0f64..100.0,
                5.0f64..35.0,
                5.0f64..35.0,
            ),
            0..5,
        ),
        prop::collection::vec((-120.0f64..120.0, -100.0f64..100.0, 2.0f64..9.0), 0..4),
        24.0f64..50.0,
        1usize..3,
        0usize..4,
        any::<u64>(),
    )
        .prop_map(
            |(radii, boxes, trees, spacing, drones, solver, seed)| Spec {
                radii,
                boxes,
                trees,
                spacing,
                drones,
                solver,
                seed,
            },
        )
}

const CENTRE: DVec2 = DVec2::new(250.0, 200.0);

pub fn build(s: &Spec) -> Option<Farm> {
    let k = s.radii.len();
    let outer: Vec<DVec2> = s
        .radii
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let a = i as f64 / k as f64 * std::f64::consts::TAU;
            CENTRE + DVec2::new(a.cos(), a.sin()) * *r
        })
        .collect();
    let mut obstacles = Vec::new();
    for (i, (x, y, w, h)) in s.boxes.iter().enumerate() {
        let (x0, y0) = (CENTRE.x + x, CENTRE.y + y);
        obstacles.push(Obstacle {
            name: format!("box{i}"),
            kind: ObstacleKind::Building,
            height_m: 30.0,
            footprint: Footprint::Polygon(super::rect(x0, y0, x0 + w, y0 + h)),
        });
    }
    for (i, (x, y, r)) in s.trees.iter().enumerate() {
        obstacles.push(Obstacle {
            name: format!("tree{i}"),
            kind: ObstacleKind::Tree,
            height_m: 25.0,
            footprint: Footprint::Circle {
                center: CENTRE + super::v(*x, *y),
                radius_m: *r,
            },
        });
    }
    // Stations: the first free spots near the centre.
    let mut stations = Vec::new();
    'search: for ring in 0..12 {
        for j in 0..12 {
            let a = j as f64 / 12.0 * std::f64::consts::TAU;
            let p = CENTRE + DVec2::new(a.cos(), a.sin()) * (ring as f64 * 9.0);
            let clear = obstacles.iter().all(|o| match &o.footprint {
                Footprint::Polygon(r) => {
                    !point_in_ring(p, r) && segment_ring_distance(p, p, r) > 6.0
                }
                Footprint::Circle { center, radius_m } => p.distance(*center) > radius_m + 6.0,
            });
            if clear
                && stations
                    .iter()
                    .all(|s: &Station| s.position.distance(p) > 15.0)
            {
                stations.push(Station {
                    id: StationId(format!("S{}", stations.len() + 1)),
                    position: p,
                });
                if stations.len() == 2 {
                    break 'search;
                }
            }
        }
    }
    Farm::new(
        "random".into(),
        LocalFrame::new(LatLon {
            lat_deg: 45.0,
            lon_deg: -93.0,
        }),
        Boundary {
            outer,
            holes: vec![],
        },
        obstacles,
        vec![],
        vec![],
        stations,
    )
    .ok()
}

/// Cases a property test draws: `default` in the test suite, or
/// `PROPTEST_CASES` where set (scripts/explore_props.sh draws many more).
pub fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
