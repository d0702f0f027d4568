//! Energy of legs, turns and whole tours on a [`Routes`] graph under an
//! [`EnergyModel`]: what every solver optimises.
//!
//! A tour is a station node and an order of waypoint nodes; it is flown
//! station -> order... -> station. Turns are charged at every waypoint and
//! inside detours, never at the station (see [`super::energy`]). Because a
//! turn's angle is the same flown either way, reversing a stretch of a tour
//! only changes the turns at its two ends: the local searches rely on that.

use super::energy::{EnergyModel, PathCost, path_cost};
use super::routes::Routes;
use crate::geometry::turn_angle_deg;
use glam::DVec2;
use std::cell::RefCell;
use std::collections::BTreeMap;

/// Energy charged for a blocked edge in direct-only mode, kJ: big enough
/// that no solver keeps one when any tour without it exists.
pub const BLOCKED_EDGE_KJ: f64 = 10_000.0;

/// Leg and turn energies on a routes graph.
pub struct Costs<'a> {
    routes: &'a Routes,
    model: &'a dyn EnergyModel,
    detour_kj: RefCell<BTreeMap<(u32, u32), f64>>,
    direct_only: bool,
}

impl<'a> Costs<'a> {
    /// Costs of `routes` under `model`.
    pub fn new(routes: &'a Routes, model: &'a dyn EnergyModel) -> Self {
        Self {
            routes,
            model,
            detour_kj: RefCell::new(BTreeMap::new()),
            direct_only: false,
        }
    }

    /// The paper's rule: blocked edges are not replaced by detours but
    /// priced at [`BLOCKED_EDGE_KJ`], so a tour that needs one is invalid.
    pub fn direct_only(mut self, on: bool) -> Self {
        self.direct_only = on;
        self
    }

    /// The graph.
    pub fn routes(&self) -> &'a Routes {
        self.routes
    }

    /// Energy of the leg from `i` to `j` (its straight segments and the
    /// turns inside a detour), kJ; infinite when unreachable.
    pub fn leg_kj(&self, i: usize, j: usize) -> f64 {
        let Some(leg) = self.routes.leg(i, j) else {
            return f64::INFINITY;
        };
        if !leg.is_detour {
            return self.model.segment_kj(leg.length_m);
        }
        if self.direct_only {
            return BLOCKED_EDGE_KJ;
        }
        let key = (i.min(j) as u32, i.max(j) as u32);
        if let Some(e) = self.detour_kj.borrow().get(&key) {
            return *e;
        }
        let e: f64 = self
            .routes
            .segment_lengths(i, j)
            .iter()
            .map(|l| self.model.segment_kj(*l))
            .sum::<f64>()
            + self
                .routes
                .inner_turns_deg(i, j)
                .iter()
                .map(|t| self.model.turn_kj(*t))
                .sum::<f64>();
        self.detour_kj.borrow_mut().insert(key, e);
        e
    }

    /// Change of heading at `v` when arriving from `u` and leaving for `w`,
    /// degrees.
    pub fn turn_deg(&self, u: usize, v: usize, w: usize) -> f64 {
        match (self.routes.leg(u, v), self.routes.leg(v, w)) {
            (Some(a), Some(b)) => turn_angle_deg(a.arrive, b.depart),
            _ => 180.0,
        }
    }

    /// Energy of the turn at `v` between `u` and `w`, kJ.
    pub fn turn_kj(&self, u: usize, v: usize, w: usize) -> f64 {
        self.model.turn_kj(self.turn_deg(u, v, w))
    }

    /// Energy of the tour `station -> order -> station`, kJ.
    pub fn tour_kj(&self, station: usize, order: &[usize]) -> f64 {
        if order.is_empty() {
            return 0.0;
        }
        let n = order.len();
        let mut e = self.leg_kj(station, order[0]) + self.leg_kj(order[n - 1], station);
        for k in 0..n {
            let prev = if k == 0 { station } else { order[k - 1] };
            let next = if k + 1 == n { station } else { order[k + 1] };
            if k + 1 < n {
                e += self.leg_kj(order[k], order[k + 1]);
            }
            e += self.turn_kj(prev, order[k], next);
        }
        e
    }

    /// The flown path of a tour: station, waypoints and detour points, and
    /// the station again.
    pub fn flown_path(&self, station: usize, order: &[usize]) -> Vec<DVec2> {
        let mut path = vec![self.routes.node(station)];
        let mut at = station;
        for &w in order.iter().chain(std::iter::once(&station)) {
            path.extend(self.routes.via(at, w));
            path.push(self.routes.node(w));
            at = w;
        }
        path
    }

    /// Distance, turning and energy of a tour, from its flown path.
    pub fn tour_cost(&self, station: usize, order: &[usize]) -> PathCost {
        if order.is_empty() {
            return PathCost::default();
        }
        path_cost(self.model, &self.flown_path(station, order))
    }
}

/// Largest problem whose leg energies are tabulated (m^2 entries).
const DENSE_LEGS: usize = 400;
/// Largest problem whose turn energies are tabulated (m^3 entries).
const DENSE_TURNS: usize = 100;

/// Costs of one drone's problem in local node numbers (0 = station,
/// then its waypoints), tabulated when small so solvers that price millions
/// of moves read arrays instead of resolving legs.
pub struct LocalCosts<'a> {
    costs: &'a Costs<'a>,
    /// Global node of each local node.
    pub nodes: Vec<usize>,
    m: usize,
    leg: Option<Vec<f64>>,
    turn: Option<Vec<f64>>,
}

impl<'a> LocalCosts<'a> {
    /// Local costs of `station` and `waypoints`.
    pub fn new(costs: &'a Costs<'a>, station: usize, waypoints: &[usize]) -> Self {
        let mut nodes = vec![station];
        nodes.extend_from_slice(waypoints);
        let m = nodes.len();
        let leg = (m <= DENSE_LEGS).then(|| {
            let mut l = vec![0.0; m * m];
            for i in 0..m {
                for j in (i + 1)..m {
                    let e = costs.leg_kj(nodes[i], nodes[j]);
                    l[i * m + j] = e;
                    l[j * m + i] = e;
                }
            }
            l
        });
        let turn = (m <= DENSE_TURNS).then(|| {
            let mut t = vec![0.0; m * m * m];
            for h in 0..m {
                for i in 1..m {
                    for j in 0..m {
                        if h != i && i != j {
                            t[(h * m + i) * m + j] = costs.turn_kj(nodes[h], nodes[i], nodes[j]);
                        }
                    }
                }
            }
            t
        });
        Self {
            costs,
            nodes,
            m,
            leg,
            turn,
        }
    }

    /// Number of local nodes (station included).
    pub fn len(&self) -> usize {
        self.m
    }

    /// Whether there are no waypoints.
    pub fn is_empty(&self) -> bool {
        self.m <= 1
    }

    /// The global costs.
    pub fn global(&self) -> &'a Costs<'a> {
        self.costs
    }

    /// Leg energy between local nodes, kJ.
    #[inline]
    pub fn leg(&self, i: usize, j: usize) -> f64 {
        match &self.leg {
            Some(l) => l[i * self.m + j],
            None => self.costs.leg_kj(self.nodes[i], self.nodes[j]),
        }
    }

    /// Turn energy at local node `i` (never the station: 0 there), kJ.
    #[inline]
    pub fn turn(&self, h: usize, i: usize, j: usize) -> f64 {
        if i == 0 {
            return 0.0;
        }
        match &self.turn {
            Some(t) => t[(h * self.m + i) * self.m + j],
            None => self
                .costs
                .turn_kj(self.nodes[h], self.nodes[i], self.nodes[j]),
        }
    }
}
