//! Property tests over random farms: every returned tour starts and ends at
//! its station, visits every kept waypoint exactly once, never comes within
//! the clearance of an obstacle or outside the boundary margin, and its
//! reported distance, turning and energy equal a recomputation from the
//! path. Geometry is rechecked here in the plane, not with parry3d.

mod common;

use common::random_farm::{build, cases, spec};
use common::v;
use glam::DVec2;
use guard_core::farm::{Farm, Footprint};
use guard_core::geometry::{
    point_in_ring, point_segment_distance, segment_outline_distance, segment_ring_distance,
};
use guard_core::plan::airspace::Conflict;
use guard_core::plan::solvers::SolverKind;
use guard_core::plan::{Plan, PlanConfig, PlanError, plan};
use proptest::prelude::*;

/// Distance in the plane from a segment to an obstacle's footprint.
fn obstacle_distance(a: DVec2, b: DVec2, fp: &Footprint) -> f64 {
    match fp {
        Footprint::Polygon(r) => segment_ring_distance(a, b, r),
        Footprint::Circle { center, radius_m } => {
            (point_segment_distance(*center, a, b) - radius_m).max(0.0)
        }
    }
}

fn recompute(path: &[[f64; 2]]) -> (f64, f64) {
    let p: Vec<DVec2> = path.iter().map(|q| v(q[0], q[1])).collect();
    let dist: f64 = p.windows(2).map(|w| w[0].distance(w[1])).sum();
    let turn: f64 = p
        .windows(3)
        .map(|w| {
            let (d1, d2) = (w[1] - w[0], w[2] - w[1]);
            if d1.length() == 0.0 || d2.length() == 0.0 {
                0.0
            } else {
                (d1.dot(d2) / (d1.length() * d2.length()))
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees()
            }
        })
        .sum();
    (dist, turn)
}

fn check(farm: &Farm, cfg: &PlanConfig, p: &Plan) -> Result<(), TestCaseError> {
    let tol = 2e-2;
    let mut seen = vec![0usize; p.coverage_waypoints_local_m.len()];
    for d in &p.drones {
        prop_assert!(d.valid, "drone {} invalid: {:?}", d.drone, d.problems);
        let st = farm.station(&d.station.0).expect("station exists").position;
        let first = d.path_local_m[0];
        let last = d.path_local_m[d.path_local_m.len() - 1];
        prop_assert_eq!(v(first[0], first[1]), st);
        prop_assert_eq!(v(last[0], last[1]), st);
        for k in &d.waypoint_order {
            seen[*k] += 1;
            let w = p.coverage_waypoints_local_m[*k];
            let on_path = d.path_local_m.iter().filter(|q| **q == w).count();
            prop_assert_eq!(
                on_path,
                1,
                "waypoint {} appears {} times on the path",
                k,
                on_path
            );
        }
        for s in d.path_local_m.windows(2) {
            let (a, b) = (v(s[0][0], s[0][1]), v(s[1][0], s[1][1]));
            for o in &farm.obstacles {
                let dist = obstacle_distance(a, b, &o.footprint);
                prop_assert!(
                    dist >= cfg.clearance_m - tol,
                    "segment {a}->{b} is {dist:.3} m from {}",
                    o.name
                );
            }
            prop_assert!(point_in_ring(a, &farm.boundary.outer));
            let edge = segment_outline_distance(a, b, &farm.boundary.outer);
            prop_assert!(
                edge >= cfg.boundary_margin_m - tol,
                "segment {a}->{b} is {edge:.3} m from the boundary"
            );
        }
        let (dist, turn) = recompute(&d.path_local_m);
        prop_assert!(
            (dist - d.distance_m).abs() < 1e-6,
            "distance {} vs {}",
            dist,
            d.distance_m
        );
        prop_assert!(
            (turn - d.turn_deg).abs() < 1e-4,
            "turn {} vs {}",
            turn,
            d.turn_deg
        );
        let e = 0.1164 * dist + 0.0173 * turn;
        prop_assert!(
            (e - d.energy_kj).abs() < 1e-5,
            "energy {} vs {}",
            e,
            d.energy_kj
        );
    }
    prop_assert!(
        seen.iter().all(|n| *n == 1),
        "every kept waypoint exactly once: {:?}",
        seen
    );
    for dr in &p.dropped_waypoints {
        let w = v(dr.local_m[0], dr.local_m[1]);
        if let Conflict::Obstacle(name) = &dr.reason {
            let o = farm
                .obstacles
                .iter()
                .find(|o| &o.name == name)
                .expect("named obstacle exists");
            prop_assert!(obstacle_distance(w, w, &o.footprint) < cfg.clearance_m + tol);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(48), ..ProptestConfig::default() })]

    #[test]
    fn every_tour_is_valid_complete_and_honestly_priced(s in spec()) {
        let Some(farm) = build(&s) else { return Ok(()) };
        prop_assume!(farm.stations.len() >= s.drones);
        let mut cfg = PlanConfig {
            drones: s.drones,
            seed: s.seed,
            solver: [SolverKind::Best, SolverKind::BackAndForth, SolverKind::As, SolverKind::Mmas][s.solver],
            ..PlanConfig::default()
        };
        cfg.grid.spacing_m = s.spacing;
        cfg.aco.ants = 20;
        cfg.aco.iterations = 8;
        cfg.best.kicks = 20;
        match plan(&farm, &cfg) {
            Ok(p) => check(&farm, &cfg, &p)?,
            // A random farm may leave nothing to cover, or a station hemmed
            // in; those are honest refusals, not failures.
            Err(PlanError::NoWaypoints { .. } | PlanError::TooFewWaypoints { .. }
                | PlanError::StationNotFlyable { .. } | PlanError::StationsDisconnected(..)) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}
