//! What one drone is given to fly: its station, altitude and tour, the
//! other drones' waypoints (for sub-area ownership), and the planner's
//! clearance and energy model. Built from a plan; only data.

use crate::farm::Farm;
use crate::plan::airspace::Clearance;
use crate::plan::energy::LinearEnergyModel;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// The tour one drone flies, with its surroundings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// Drone number, from 1.
    pub drone: usize,
    /// Its station (dock), local metres.
    pub station_m: DVec2,
    /// Flight altitude, metres.
    pub altitude_m: f64,
    /// Tour waypoints in order (station excluded).
    pub tour_m: Vec<DVec2>,
    /// The other drones' tour waypoints (for sub-area ownership).
    pub others_m: Vec<DVec2>,
    /// Clearance kept from obstacles.
    pub clearance: Clearance,
    /// Margin kept inside the boundary, metres.
    pub boundary_margin_m: f64,
    /// Energy model.
    pub energy: LinearEnergyModel,
}

impl Assignment {
    /// Drone `index` (from 0) of a plan.
    pub fn from_plan(plan: &crate::plan::Plan, farm: &Farm, index: usize) -> Option<Assignment> {
        let d = plan.drones.get(index)?;
        let station = farm.station(&d.station.0)?.position;
        let pt = |k: &usize| {
            let p = plan.coverage_waypoints_local_m[*k];
            DVec2::new(p[0], p[1])
        };
        Some(Assignment {
            drone: d.drone,
            station_m: station,
            altitude_m: d.altitude_m,
            tour_m: d.waypoint_order.iter().map(pt).collect(),
            others_m: plan
                .drones
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != index)
                .flat_map(|(_, o)| o.waypoint_order.iter().map(pt))
                .collect(),
            clearance: Clearance {
                horizontal_m: plan.clearance_m,
                vertical_m: plan.vertical_clearance_m,
            },
            boundary_margin_m: plan.boundary_margin_m,
            energy: LinearEnergyModel {
                kj_per_m: plan.energy_model.kj_per_m,
                kj_per_deg: plan.energy_model.kj_per_deg,
            },
        })
    }
}
