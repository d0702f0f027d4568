//! The paper's experiment, as targets: on the paper's farm every solver
//! GUARD ships returns a valid tour on every seed, and the best solver
//! reaches the independent search's optimum (154.66 kJ for one drone,
//! 156.82 kJ for two with the paper's split, direct edges only) on every
//! seed, and does at least as well when detours are allowed.

mod common;

use guard_core::plan::solvers::SolverKind;
use guard_core::plan::split::SplitMethod;
use guard_core::plan::{PlanConfig, plan, plan_prepared, prepare};

fn cfg(drones: usize, solver: SolverKind, direct: bool) -> PlanConfig {
    PlanConfig {
        drones,
        solver,
        direct_edges_only: direct,
        ..PlanConfig::default()
    }
}

#[test]
fn grid_is_the_papers_and_the_maple_waypoint_is_dropped() {
    let farm = common::paper_farm();
    let p = plan(&farm, &cfg(1, SolverKind::BackAndForth, false)).expect("plans");
    assert_eq!(
        p.coverage_waypoints_local_m.len() + p.dropped_waypoints.len(),
        30
    );
    assert_eq!(p.dropped_waypoints.len(), 1);
    assert_eq!(p.dropped_waypoints[0].local_m, [57.0, 133.0]);
    for w in &p.coverage_waypoints_local_m {
        assert_eq!((w[0] - 19.0) % 38.0, 0.0);
        assert_eq!((w[1] - 19.0) % 38.0, 0.0);
    }
}

#[test]
fn best_solver_reaches_the_independent_optimum_on_every_seed() {
    let farm = common::paper_farm();
    for (drones, direct, target) in [
        (1, true, 154.7),
        (2, true, 156.9),
        (1, false, 154.7),
        (2, false, 156.9),
    ] {
        let c = cfg(drones, SolverKind::Best, direct);
        let prep = prepare(&farm, &c).expect("prepares");
        for seed in 0..30 {
            let p = plan_prepared(&farm, &PlanConfig { seed, ..c.clone() }, &prep).expect("plans");
            assert!(
                p.drones.iter().all(|d| d.valid),
                "seed {seed}: {:?}",
                p.drones.iter().map(|d| &d.problems).collect::<Vec<_>>()
            );
            assert!(
                p.total_energy_kj <= target,
                "{drones} drone(s), direct only {direct}, seed {seed}: {:.3} kJ > {target}",
                p.total_energy_kj
            );
        }
    }
}

#[test]
fn ant_colonies_return_valid_tours_on_every_seed() {
    let farm = common::paper_farm();
    for drones in [1, 2] {
        for solver in [SolverKind::As, SolverKind::Mmas] {
            let mut c = cfg(drones, solver, false);
            // Validity does not depend on colony size: keep the test fast.
            c.aco.ants = 40;
            c.aco.iterations = 15;
            let prep = prepare(&farm, &c).expect("prepares");
            for seed in 0..30 {
                let p =
                    plan_prepared(&farm, &PlanConfig { seed, ..c.clone() }, &prep).expect("plans");
                for d in &p.drones {
                    assert!(
                        d.valid,
                        "{solver:?} seed {seed} drone {}: {:?}",
                        d.drone, d.problems
                    );
                }
                // Never worse than the paper's own means by much: every
                // waypoint is on the tour, so it is at least the best tour.
                assert!(
                    p.total_energy_kj >= 152.0 && p.total_energy_kj < 200.0,
                    "{}",
                    p.total_energy_kj
                );
            }
        }
    }
}

#[test]
fn ant_system_with_the_papers_parameters_beats_the_papers_mean() {
    let farm = common::paper_farm();
    let p = plan(
        &farm,
        &PlanConfig {
            seed: 7,
            ..cfg(1, SolverKind::As, false)
        },
    )
    .expect("plans");
    assert!(p.drones[0].valid);
    assert!(p.total_energy_kj < 154.9, "AS {:.2} kJ", p.total_energy_kj);
}

#[test]
fn direct_only_back_and_forth_is_invalid_as_in_the_paper() {
    // The paper's baseline row passes through the oak between (95, 19) and
    // (133, 19): without detours that tour cannot be flown.
    let farm = common::paper_farm();
    let p = plan(&farm, &cfg(1, SolverKind::BackAndForth, true)).expect("plans");
    assert!(!p.drones[0].valid);
    let p = plan(&farm, &cfg(1, SolverKind::BackAndForth, false)).expect("plans");
    assert!(p.drones[0].valid);
    assert!(p.drones[0].detour_legs > 0);
}

#[test]
fn paper_split_is_x_le_95_with_s1_and_the_optimised_split_is_no_longer() {
    let farm = common::paper_farm();
    let p = plan(&farm, &cfg(2, SolverKind::Best, false)).expect("plans");
    let d1 = &p.drones[0];
    assert_eq!(d1.station.0, "S1");
    for k in &d1.waypoint_order {
        assert!(p.coverage_waypoints_local_m[*k][0] <= 95.0);
    }
    for k in &p.drones[1].waypoint_order {
        assert!(p.coverage_waypoints_local_m[*k][0] > 95.0);
    }
    let o = plan(
        &farm,
        &PlanConfig {
            split: SplitMethod::Optimized,
            ..cfg(2, SolverKind::Best, false)
        },
    )
    .expect("plans");
    assert!(o.drones.iter().all(|d| d.valid));
    assert!(o.longest_tour_energy_kj <= p.longest_tour_energy_kj + 1e-6);
}

#[test]
fn crossing_drones_fly_at_different_altitudes() {
    let farm = common::paper_farm();
    for split in [SplitMethod::Strips, SplitMethod::Optimized] {
        let p = plan(
            &farm,
            &PlanConfig {
                split,
                ..cfg(2, SolverKind::Best, false)
            },
        )
        .expect("plans");
        if p.path_crossings > 0 {
            assert_ne!(p.drones[0].altitude_m, p.drones[1].altitude_m);
        } else {
            assert_eq!(p.drones[0].altitude_m, p.drones[1].altitude_m);
        }
    }
}

#[test]
fn a_fenced_in_waypoint_is_dropped_as_unreachable() {
    use guard_core::farm::{Boundary, Farm, Footprint, Obstacle, ObstacleKind, Station, StationId};
    use guard_core::geo::{LatLon, LocalFrame};
    let wall = |x0, y0, x1, y1| Obstacle {
        name: format!("wall {x0},{y0}"),
        kind: ObstacleKind::Other,
        height_m: 20.0,
        footprint: Footprint::Polygon(common::rect(x0, y0, x1, y1)),
    };
    let farm = Farm::new(
        "pen".into(),
        LocalFrame::new(LatLon {
            lat_deg: 45.0,
            lon_deg: -93.0,
        }),
        Boundary {
            outer: common::rect(0.0, 0.0, 190.0, 190.0),
            holes: vec![],
        },
        vec![
            wall(80.0, 80.0, 110.0, 82.0),
            wall(80.0, 108.0, 110.0, 110.0),
            wall(80.0, 80.0, 82.0, 110.0),
            wall(108.0, 80.0, 110.0, 110.0),
        ],
        vec![],
        vec![],
        vec![Station {
            id: StationId("S1".into()),
            position: common::v(100.0, 170.0),
        }],
    )
    .expect("valid farm");
    let p = plan(&farm, &cfg(1, SolverKind::Best, false)).expect("plans");
    let unreachable: Vec<_> = p
        .dropped_waypoints
        .iter()
        .filter(|d| d.reason == guard_core::plan::airspace::Conflict::Unreachable)
        .collect();
    assert_eq!(unreachable.len(), 1);
    assert_eq!(unreachable[0].local_m, [95.0, 95.0]);
    assert!(p.drones[0].valid, "{:?}", p.drones[0].problems);
    assert_eq!(p.coverage_waypoints_local_m.len(), 24);
}
