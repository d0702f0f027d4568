//! The energy model of a flown path, and the turn convention.
//!
//! The paper's model (after Modares et al., UB-ANC): energy = lambda x
//! distance + gamma x turning, lambda = 0.1164 kJ/m, gamma = 0.0173 kJ/deg, the
//! turn at a vertex being the change of heading there (0..180 degrees).
//!
//! Convention (GUARD's default, stated in every plan): a path runs from the
//! station back to it; no turn is charged for the first departure from the
//! station nor on arrival back at it; the turn at every other vertex of the
//! flown path is charged: every waypoint, the last one before the return
//! included, and every detour point. [`EnergyModel`] is a trait so a
//! calibrated model (speed-dependent power, hover, acceleration) can replace
//! the linear one without touching the planners.

use crate::geometry::turn_angle_deg;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// The turn convention, in words, as written into every plan.
pub const TURN_CONVENTION: &str = "turns are charged at every vertex of the flown path except the station: no turn on the first departure from the station nor on arrival back at it; the last waypoint before the return and every detour point are charged";

/// Energy of flying straight and of turning.
pub trait EnergyModel {
    /// Energy of one straight segment of `length_m`, kJ.
    fn segment_kj(&self, length_m: f64) -> f64;
    /// Energy of one change of heading of `turn_deg` (0..=180), kJ.
    fn turn_kj(&self, turn_deg: f64) -> f64;
}

/// The paper's linear model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearEnergyModel {
    /// Energy per metre of straight flight, kJ/m (paper: 0.1164).
    pub kj_per_m: f64,
    /// Energy per degree of turning, kJ/deg (paper: 0.0173).
    pub kj_per_deg: f64,
}

impl Default for LinearEnergyModel {
    fn default() -> Self {
        Self {
            kj_per_m: 0.1164,
            kj_per_deg: 0.0173,
        }
    }
}

impl EnergyModel for LinearEnergyModel {
    fn segment_kj(&self, length_m: f64) -> f64 {
        self.kj_per_m * length_m
    }
    fn turn_kj(&self, turn_deg: f64) -> f64 {
        self.kj_per_deg * turn_deg
    }
}

/// Distance, turning and energy of a path, reported separately.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PathCost {
    /// Total straight-line length, metres.
    pub distance_m: f64,
    /// Total charged change of heading, degrees.
    pub turn_deg: f64,
    /// Energy, kJ.
    pub energy_kj: f64,
}

/// Cost of flying `path` (station first and last) under the convention:
/// turns at interior vertices only. Repeated points are skipped.
pub fn path_cost(model: &dyn EnergyModel, path: &[DVec2]) -> PathCost {
    let mut pts: Vec<DVec2> = Vec::with_capacity(path.len());
    for p in path {
        if pts.last() != Some(p) {
            pts.push(*p);
        }
    }
    let mut c = PathCost::default();
    for w in pts.windows(2) {
        let d = w[0].distance(w[1]);
        c.distance_m += d;
        c.energy_kj += model.segment_kj(d);
    }
    for w in pts.windows(3) {
        let t = turn_angle_deg(w[1] - w[0], w[2] - w[1]);
        c.turn_deg += t;
        c.energy_kj += model.turn_kj(t);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_lap() {
        let m = LinearEnergyModel::default();
        let p = [
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 10.0),
            DVec2::new(0.0, 10.0),
            DVec2::new(0.0, 0.0),
        ];
        let c = path_cost(&m, &p);
        assert_eq!(c.distance_m, 40.0);
        // Three charged corners; none at the station.
        assert!((c.turn_deg - 270.0).abs() < 1e-9);
        assert!((c.energy_kj - (40.0 * 0.1164 + 270.0 * 0.0173)).abs() < 1e-9);
    }
}
