//! The coverage planner: from a farm map to one energy-efficient, flyable
//! tour per drone.
//!
//! Steps: lay the waypoint grid ([`grid`]), drop waypoints that are not
//! flyable ([`airspace`]), join every pair of nodes by a safe leg
//! ([`routes`]), split the waypoints among the drones ([`split`]), order each
//! drone's waypoints with a solver ([`solvers`]) under the energy model
//! ([`energy`], [`costs`]), give crossing drones different altitudes, and
//! check every tour independently before calling it valid. Output formats are
//! in [`export`]. Nothing here reads files or clocks.

pub mod airspace;
pub mod costs;
pub mod energy;
pub mod export;
pub mod grid;
pub mod routes;
pub mod solvers;
pub mod split;

use crate::farm::{Farm, StationId};
use crate::geometry::segments_cross_properly;
use airspace::{Airspace, Clearance, Conflict};
use costs::Costs;
use energy::{LinearEnergyModel, TURN_CONVENTION};
use glam::DVec2;
use grid::{GridConfig, grid_points};
use routes::Routes;
use serde::{Deserialize, Serialize};
use solvers::aco::{self, AcoParams, Variant};
use solvers::best::{self, BestParams};
use solvers::{Problem, SolverKind, back_and_forth};
use split::{SplitMethod, SplitObjective, split};

/// Everything that shapes a plan. Every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlanConfig {
    /// Flight altitude above ground, metres (the lowest drone's).
    pub altitude_m: f64,
    /// Clearance kept sideways from obstacles and no-fly zones, metres.
    pub clearance_m: f64,
    /// Clearance kept above an obstacle's top to fly over it, metres.
    pub vertical_clearance_m: f64,
    /// Margin kept inside the boundary, metres.
    pub boundary_margin_m: f64,
    /// Waypoint grid.
    pub grid: GridConfig,
    /// Number of drones.
    pub drones: usize,
    /// Station ids to use, one per drone; empty: the first ones in the map.
    pub stations: Vec<String>,
    /// Solver.
    pub solver: SolverKind,
    /// Seed of every random choice.
    pub seed: u64,
    /// Ant colony parameters (AS and MMAS).
    pub aco: AcoParams,
    /// Best-solver parameters.
    pub best: BestParams,
    /// How waypoints are split among drones.
    pub split: SplitMethod,
    /// What the optimised split minimises.
    pub split_objective: SplitObjective,
    /// Altitude step between drones whose paths cross, metres.
    pub altitude_step_m: f64,
    /// Highest altitude allowed, metres (120 m is the usual legal ceiling).
    pub max_altitude_m: f64,
    /// Most waypoints a grid may have.
    pub max_waypoints: usize,
    /// Energy model.
    pub energy: LinearEnergyModel,
    /// The paper's rule: no detours; a blocked edge makes a tour invalid.
    pub direct_edges_only: bool,
}

impl Default for PlanConfig {
    fn default() -> Self {
        Self {
            altitude_m: 15.0,
            clearance_m: 3.0,
            vertical_clearance_m: 10.0,
            boundary_margin_m: 2.0,
            grid: GridConfig::default(),
            drones: 1,
            stations: Vec::new(),
            solver: SolverKind::Best,
            seed: 0,
            aco: AcoParams::default(),
            best: BestParams::default(),
            split: SplitMethod::Strips,
            split_objective: SplitObjective::Longest,
            altitude_step_m: 5.0,
            max_altitude_m: 120.0,
            max_waypoints: 20_000,
            energy: LinearEnergyModel::default(),
            direct_edges_only: false,
        }
    }
}

/// Why no plan could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A configuration value is out of range.
    #[error("{field} = {value}: {problem}")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is wrong.
        problem: String,
    },
    /// The map has fewer stations than drones.
    #[error("{drones} drones need {drones} stations; the map has {stations}")]
    TooFewStations {
        /// Drones asked for.
        drones: usize,
        /// Stations in the map.
        stations: usize,
    },
    /// A station id asked for is not in the map.
    #[error("station '{0}' is not in the map")]
    UnknownStation(String),
    /// A station cannot be flown from or to.
    #[error("station '{station}' is not flyable at {altitude_m} m: {conflict}")]
    StationNotFlyable {
        /// The station.
        station: String,
        /// Altitude.
        altitude_m: f64,
        /// Why.
        conflict: Conflict,
    },
    /// Two stations are not joined by any safe path.
    #[error("station '{0}' cannot be reached from station '{1}' by any safe path")]
    StationsDisconnected(String, String),
    /// Nothing left to cover.
    #[error(
        "no coverage waypoint is flyable ({dropped} dropped); try a smaller spacing, a lower clearance or another grid offset"
    )]
    NoWaypoints {
        /// How many grid points were dropped.
        dropped: usize,
    },
    /// The grid would be too big.
    #[error("spacing {spacing_m} m gives more than {max} grid points over this farm")]
    TooManyWaypoints {
        /// Spacing asked for.
        spacing_m: f64,
        /// Limit.
        max: usize,
    },
    /// Fewer waypoints than drones.
    #[error("{waypoints} waypoints cannot be shared among {drones} drones")]
    TooFewWaypoints {
        /// Waypoints.
        waypoints: usize,
        /// Drones.
        drones: usize,
    },
}

/// A grid point that was left out, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dropped {
    /// Position, local metres.
    pub local_m: [f64; 2],
    /// Why.
    pub reason: Conflict,
}

/// The energy model as written into a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyInfo {
    /// kJ per metre.
    pub kj_per_m: f64,
    /// kJ per degree of turning.
    pub kj_per_deg: f64,
    /// Where turns are charged.
    pub convention: &'static str,
}

/// One drone's tour.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DronePlan {
    /// Drone number, from 1.
    pub drone: usize,
    /// Its station.
    pub station: StationId,
    /// Flight altitude above ground, metres.
    pub altitude_m: f64,
    /// Coverage waypoints (indices into `coverage_waypoints_local_m`) in
    /// visiting order.
    pub waypoint_order: Vec<usize>,
    /// The whole flown path, station to station, detour points included.
    pub path_local_m: Vec<[f64; 2]>,
    /// The same path as [lat, lon].
    pub path_wgs84: Vec<[f64; 2]>,
    /// Flown distance, metres.
    pub distance_m: f64,
    /// Charged turning, degrees.
    pub turn_deg: f64,
    /// Energy, kJ.
    pub energy_kj: f64,
    /// Legs flown as detours around something.
    pub detour_legs: usize,
    /// Whether the independent check found nothing wrong.
    pub valid: bool,
    /// What the independent check found wrong (empty when valid).
    pub problems: Vec<String>,
}

/// A coverage plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// Farm name.
    pub farm: String,
    /// Solver used.
    pub solver: SolverKind,
    /// Seed used.
    pub seed: u64,
    /// The energy model and turn convention.
    pub energy_model: EnergyInfo,
    /// Grid spacing, metres.
    pub spacing_m: f64,
    /// Clearance kept sideways from obstacles, metres.
    pub clearance_m: f64,
    /// Clearance kept above obstacles, metres.
    pub vertical_clearance_m: f64,
    /// Margin kept inside the boundary, metres.
    pub boundary_margin_m: f64,
    /// How the waypoints were split.
    pub split: Option<SplitMethod>,
    /// Grid points kept, local metres.
    pub coverage_waypoints_local_m: Vec<[f64; 2]>,
    /// Grid points left out.
    pub dropped_waypoints: Vec<Dropped>,
    /// One tour per drone.
    pub drones: Vec<DronePlan>,
    /// Sum of the drones' energies, kJ.
    pub total_energy_kj: f64,
    /// The most energy any one drone's tour takes, kJ.
    pub longest_tour_energy_kj: f64,
    /// Proper crossings between different drones' paths.
    pub path_crossings: usize,
}

fn config_err(field: &'static str, value: impl ToString, problem: &str) -> PlanError {
    PlanError::Config {
        field,
        value: value.to_string(),
        problem: problem.to_string(),
    }
}

impl PlanConfig {
    /// The obstacle clearance.
    pub fn clearance(&self) -> Clearance {
        Clearance {
            horizontal_m: self.clearance_m,
            vertical_m: self.vertical_clearance_m,
        }
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<(), PlanError> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        if !pos(self.altitude_m) || self.altitude_m > self.max_altitude_m {
            return Err(config_err(
                "altitude_m",
                self.altitude_m,
                &format!(
                    "must be above 0 and at most max_altitude_m ({})",
                    self.max_altitude_m
                ),
            ));
        }
        if !nonneg(self.clearance_m) {
            return Err(config_err(
                "clearance_m",
                self.clearance_m,
                "must be 0 or more",
            ));
        }
        if !pos(self.vertical_clearance_m) {
            return Err(config_err(
                "vertical_clearance_m",
                self.vertical_clearance_m,
                "must be above 0",
            ));
        }
        if !nonneg(self.boundary_margin_m) {
            return Err(config_err(
                "boundary_margin_m",
                self.boundary_margin_m,
                "must be 0 or more",
            ));
        }
        if !pos(self.grid.spacing_m) {
            return Err(config_err(
                "spacing_m",
                self.grid.spacing_m,
                "must be above 0",
            ));
        }
        if !self.grid.angle_deg.is_finite() || !self.grid.offset_m.iter().all(|x| x.is_finite()) {
            return Err(config_err(
                "grid",
                format!("{:?}", self.grid),
                "angle and offset must be finite",
            ));
        }
        if self.drones == 0 {
            return Err(config_err("drones", 0, "at least one drone"));
        }
        if !nonneg(self.altitude_step_m) {
            return Err(config_err(
                "altitude_step_m",
                self.altitude_step_m,
                "must be 0 or more",
            ));
        }
        let a = &self.aco;
        if a.ants == 0 || a.iterations == 0 {
            return Err(config_err(
                "aco",
                format!("{} ants x {} iterations", a.ants, a.iterations),
                "needs at least one ant and one iteration",
            ));
        }
        if !(a.evaporation > 0.0 && a.evaporation < 1.0) {
            return Err(config_err(
                "aco.evaporation",
                a.evaporation,
                "must be in (0, 1)",
            ));
        }
        if !(pos(a.tau_min) && pos(a.tau_max) && a.tau_min <= a.tau_max) {
            return Err(config_err(
                "aco.tau",
                format!("[{}, {}]", a.tau_min, a.tau_max),
                "bounds must be positive with min <= max",
            ));
        }
        if !(nonneg(a.alpha) && nonneg(a.beta) && pos(a.deposit_q)) {
            return Err(config_err(
                "aco",
                format!("alpha {} beta {} Q {}", a.alpha, a.beta, a.deposit_q),
                "exponents must be 0 or more and Q above 0",
            ));
        }
        if !(pos(self.energy.kj_per_m) && nonneg(self.energy.kj_per_deg)) {
            return Err(config_err(
                "energy",
                format!("{:?}", self.energy),
                "kJ/m must be above 0 and kJ/deg 0 or more",
            ));
        }
        if let SplitMethod::Threshold { x_m } = self.split {
            if !x_m.is_finite() {
                return Err(config_err("split", x_m, "threshold must be finite"));
            }
            if self.drones != 2 {
                return Err(config_err(
                    "split",
                    "threshold",
                    "a threshold split is for exactly 2 drones",
                ));
            }
        }
        Ok(())
    }
}

/// The graph and problem set-up of a plan, before solving: exposed so
/// benchmarks and tests can solve the same problem many times.
pub struct Prepared {
    /// The safe legs between all nodes (stations first, then waypoints).
    pub routes: Routes,
    /// Station ids used, one per drone.
    pub stations: Vec<StationId>,
    /// Coverage waypoints kept, local metres (node `stations.len() + k`).
    pub waypoints: Vec<DVec2>,
    /// Grid (row, column) of each kept waypoint.
    pub grid: Vec<(i64, i64)>,
    /// Grid points left out.
    pub dropped: Vec<Dropped>,
}

impl Prepared {
    /// Node number of waypoint `k`.
    pub fn waypoint_node(&self, k: usize) -> usize {
        self.stations.len() + k
    }
}

/// Lays the grid, filters it and builds the graph.
pub fn prepare(farm: &Farm, cfg: &PlanConfig) -> Result<Prepared, PlanError> {
    cfg.validate()?;
    let ids: Vec<StationId> = if cfg.stations.is_empty() {
        if farm.stations.len() < cfg.drones {
            return Err(PlanError::TooFewStations {
                drones: cfg.drones,
                stations: farm.stations.len(),
            });
        }
        farm.stations[..cfg.drones]
            .iter()
            .map(|s| s.id.clone())
            .collect()
    } else {
        if cfg.stations.len() != cfg.drones {
            return Err(config_err(
                "stations",
                cfg.stations.join(","),
                &format!("give one station per drone ({} drones)", cfg.drones),
            ));
        }
        cfg.stations.iter().map(|s| StationId(s.clone())).collect()
    };
    let mut station_pos = Vec::new();
    for id in &ids {
        let s = farm
            .station(&id.0)
            .ok_or_else(|| PlanError::UnknownStation(id.0.clone()))?;
        station_pos.push(s.position);
    }
    let airspace = Airspace::new(farm, cfg.altitude_m, cfg.clearance(), cfg.boundary_margin_m);
    for (id, p) in ids.iter().zip(&station_pos) {
        // The station is where the drone climbs and lands: it must be
        // inside the field and clear of obstacles at flight altitude.
        if let Some(c) = airspace.point_conflict(*p) {
            return Err(PlanError::StationNotFlyable {
                station: id.0.clone(),
                altitude_m: cfg.altitude_m,
                conflict: c,
            });
        }
    }
    let pts = grid_points(&farm.boundary, &cfg.grid, cfg.max_waypoints).ok_or(
        PlanError::TooManyWaypoints {
            spacing_m: cfg.grid.spacing_m,
            max: cfg.max_waypoints,
        },
    )?;
    let mut dropped = Vec::new();
    let mut kept = Vec::new();
    for g in pts {
        match airspace.point_conflict(g.position) {
            Some(reason) => dropped.push(Dropped {
                local_m: [g.position.x, g.position.y],
                reason,
            }),
            None => kept.push(g),
        }
    }
    let ns = ids.len();
    let mut nodes: Vec<DVec2> = station_pos.clone();
    nodes.extend(kept.iter().map(|g| g.position));
    let routes = Routes::new(airspace, nodes);
    for k in 1..ns {
        if !routes.reachable(0, k) {
            return Err(PlanError::StationsDisconnected(
                ids[k].0.clone(),
                ids[0].0.clone(),
            ));
        }
    }
    // Keep only waypoints every station can reach; the graph was built with
    // all of them, so node numbers are re-based below.
    let reachable: Vec<bool> = (0..kept.len())
        .map(|k| (0..ns).all(|s| routes.reachable(s, ns + k)))
        .collect();
    let (routes, kept) = if reachable.iter().all(|r| *r) {
        (routes, kept)
    } else {
        let mut still = Vec::new();
        for (g, r) in kept.into_iter().zip(&reachable) {
            if *r {
                still.push(g);
            } else {
                dropped.push(Dropped {
                    local_m: [g.position.x, g.position.y],
                    reason: Conflict::Unreachable,
                });
            }
        }
        let mut nodes = station_pos;
        nodes.extend(still.iter().map(|g| g.position));
        (routes.with_nodes(nodes), still)
    };
    if kept.is_empty() {
        return Err(PlanError::NoWaypoints {
            dropped: dropped.len(),
        });
    }
    if kept.len() < cfg.drones {
        return Err(PlanError::TooFewWaypoints {
            waypoints: kept.len(),
            drones: cfg.drones,
        });
    }
    Ok(Prepared {
        routes,
        stations: ids,
        waypoints: kept.iter().map(|g| g.position).collect(),
        grid: kept.iter().map(|g| (g.row, g.col)).collect(),
        dropped,
    })
}

/// Orders one drone's waypoints with the configured solver.
pub fn solve_share(problem: &Problem, cfg: &PlanConfig, seed: u64) -> Vec<usize> {
    match cfg.solver {
        SolverKind::BackAndForth => back_and_forth::solve(problem),
        SolverKind::As => aco::solve(problem, Variant::AntSystem, &cfg.aco, seed).0,
        SolverKind::Mmas => aco::solve(problem, Variant::MaxMin, &cfg.aco, seed).0,
        SolverKind::Best => best::solve(problem, &cfg.best, seed).0,
    }
}

/// Checks a tour independently of the solver: it starts and ends at the
/// station, visits each of its waypoints exactly once, and every straight
/// piece of the flown path is flyable.
pub fn check_tour(
    airspace: &Airspace,
    station: DVec2,
    waypoints: &[DVec2],
    path: &[DVec2],
) -> Vec<String> {
    let mut problems = Vec::new();
    if path.first() != Some(&station) || path.last() != Some(&station) {
        problems.push("the path does not start and end at its station".to_string());
    }
    // Waypoints are counted between the two station ends, so one that sits
    // on the station itself is still counted once.
    let interior: &[DVec2] = if path.len() >= 2 {
        &path[1..path.len() - 1]
    } else {
        &[]
    };
    for (k, w) in waypoints.iter().enumerate() {
        let visits = interior.iter().filter(|p| *p == w).count();
        if visits != 1 {
            problems.push(format!(
                "waypoint {k} at ({:.1}, {:.1}) is visited {visits} times",
                w.x, w.y
            ));
        }
    }
    for (k, s) in path.windows(2).enumerate() {
        if let Some(c) = airspace.segment_conflict(s[0], s[1]) {
            problems.push(format!(
                "segment {k} ({:.1}, {:.1}) -> ({:.1}, {:.1}) is not flyable: {c}",
                s[0].x, s[0].y, s[1].x, s[1].y
            ));
        }
    }
    problems
}

/// Makes a plan for `farm`.
pub fn plan(farm: &Farm, cfg: &PlanConfig) -> Result<Plan, PlanError> {
    let prep = prepare(farm, cfg)?;
    plan_prepared(farm, cfg, &prep)
}

/// Makes a plan from a prepared graph.
pub fn plan_prepared(farm: &Farm, cfg: &PlanConfig, prep: &Prepared) -> Result<Plan, PlanError> {
    let costs = Costs::new(&prep.routes, &cfg.energy).direct_only(cfg.direct_edges_only);
    let ns = prep.stations.len();
    let station_nodes: Vec<usize> = (0..ns).collect();
    let wp_nodes: Vec<usize> = (0..prep.waypoints.len())
        .map(|k| prep.waypoint_node(k))
        .collect();
    let grid_of = |node: usize| prep.grid[node - ns];
    let shares = split(
        &costs,
        &station_nodes,
        &wp_nodes,
        &grid_of,
        cfg.split,
        cfg.split_objective,
        cfg.seed,
    );
    let mut paths: Vec<(usize, Vec<usize>, Vec<DVec2>)> = Vec::new();
    for (d, share) in shares.iter().enumerate() {
        let problem = Problem {
            costs: &costs,
            station: share.station,
            waypoints: share.waypoints.clone(),
            grid: share.waypoints.iter().map(|w| grid_of(*w)).collect(),
        };
        let order = solve_share(&problem, cfg, cfg.seed.wrapping_add(d as u64));
        let path = costs.flown_path(share.station, &order);
        paths.push((share.station, order, path));
    }
    // Crossing drones fly at different altitudes: greedy levels.
    let crosses = |a: &[DVec2], b: &[DVec2]| -> usize {
        let mut n = 0;
        for s in a.windows(2) {
            for t in b.windows(2) {
                if segments_cross_properly(s[0], s[1], t[0], t[1]) {
                    n += 1;
                }
            }
        }
        n
    };
    let mut level = vec![0usize; paths.len()];
    let mut crossings = 0;
    for d in 0..paths.len() {
        let mut used = Vec::new();
        for e in 0..d {
            let c = crosses(&paths[d].2, &paths[e].2);
            crossings += c;
            if c > 0 {
                used.push(level[e]);
            }
        }
        level[d] = (0..).find(|l| !used.contains(l)).unwrap_or(0);
    }
    let mut drones = Vec::new();
    for (d, (station, order, path)) in paths.iter().enumerate() {
        let altitude_m = cfg.altitude_m + level[d] as f64 * cfg.altitude_step_m;
        let cost = costs.tour_cost(*station, order);
        let wps: Vec<DVec2> = order.iter().map(|n| prep.routes.node(*n)).collect();
        let detour_legs = std::iter::once(*station)
            .chain(order.iter().copied())
            .zip(order.iter().copied().chain(std::iter::once(*station)))
            .filter(|(a, b)| !prep.routes.via(*a, *b).is_empty())
            .count();
        let mut problems = check_tour(
            prep.routes.airspace(),
            prep.routes.node(*station),
            &wps,
            path,
        );
        if cfg.direct_edges_only && detour_legs > 0 {
            problems.push(format!(
                "{detour_legs} leg(s) need a detour round an obstacle, and detours are off (direct edges only)"
            ));
        }
        if altitude_m > cfg.max_altitude_m {
            problems.push(format!(
                "altitude {altitude_m} m is above max_altitude_m {}",
                cfg.max_altitude_m
            ));
        }
        drones.push(DronePlan {
            drone: d + 1,
            station: prep.stations[*station].clone(),
            altitude_m,
            waypoint_order: order.iter().map(|n| n - ns).collect(),
            path_local_m: path.iter().map(|p| [p.x, p.y]).collect(),
            path_wgs84: path
                .iter()
                .map(|p| {
                    let g = farm.frame.to_wgs84(*p);
                    [g.lat_deg, g.lon_deg]
                })
                .collect(),
            distance_m: cost.distance_m,
            turn_deg: cost.turn_deg,
            energy_kj: cost.energy_kj,
            detour_legs,
            valid: problems.is_empty(),
            problems,
        });
    }
    let total = drones.iter().map(|d| d.energy_kj).sum();
    let longest = drones.iter().map(|d| d.energy_kj).fold(0.0, f64::max);
    Ok(Plan {
        farm: farm.name.clone(),
        solver: cfg.solver,
        seed: cfg.seed,
        energy_model: EnergyInfo {
            kj_per_m: cfg.energy.kj_per_m,
            kj_per_deg: cfg.energy.kj_per_deg,
            convention: TURN_CONVENTION,
        },
        spacing_m: cfg.grid.spacing_m,
        clearance_m: cfg.clearance_m,
        vertical_clearance_m: cfg.vertical_clearance_m,
        boundary_margin_m: cfg.boundary_margin_m,
        split: (cfg.drones > 1).then_some(cfg.split),
        coverage_waypoints_local_m: prep.waypoints.iter().map(|p| [p.x, p.y]).collect(),
        dropped_waypoints: prep.dropped.clone(),
        drones,
        total_energy_kj: total,
        longest_tour_energy_kj: longest,
        path_crossings: crossings,
    })
}
