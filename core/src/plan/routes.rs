//! Safe legs between every pair of plan nodes (stations and waypoints).
//!
//! A leg is the straight segment where that is flyable, else the shortest
//! detour found on a visibility graph of points placed just outside every
//! keep-out (obstacles grown by their horizontal clearance, no-fly zones,
//! holes, concave corners of the boundary). Legs are resolved lazily and
//! memoised, so a 2,000-waypoint farm only pays for the legs a solver asks
//! about. Every leg returned is checked segment by segment against the
//! [`Airspace`]; a pair with no safe path is reported as unreachable, never
//! as a straight line through an obstacle.

use super::airspace::Airspace;
use crate::farm::Footprint;
use crate::geometry::{convex_hull, orient, turn_angle_deg};
use glam::DVec2;
use std::cell::{Cell, RefCell};

const UNKNOWN: u32 = 0;
const STRAIGHT: u32 = 1;
const UNREACHABLE: u32 = 2;
const DETOUR_BASE: u32 = 3;

/// A detour: the intermediate points from the lower-numbered node to the
/// higher-numbered one.
#[derive(Debug, Clone)]
struct Detour {
    via: Vec<DVec2>,
    length_m: f64,
}

/// What a solver needs to know of a directed leg.
#[derive(Debug, Clone, Copy)]
pub struct Leg {
    /// Flown length, metres.
    pub length_m: f64,
    /// Heading on leaving the first node (unit vector, or zero).
    pub depart: DVec2,
    /// Heading on reaching the second node (unit vector, or zero).
    pub arrive: DVec2,
    /// Whether the leg bends around something.
    pub is_detour: bool,
}

/// The plan's nodes and the safe legs between them.
pub struct Routes {
    airspace: Airspace,
    nodes: Vec<DVec2>,
    state: Vec<Cell<u32>>,
    detours: RefCell<Vec<Detour>>,
    vis_points: Vec<DVec2>,
    /// Row-major adjacency of `vis_points`: free segment or not.
    vis_free: Vec<bool>,
}

fn unit(v: DVec2) -> DVec2 {
    let l = v.length();
    if l > 0.0 { v / l } else { DVec2::ZERO }
}

/// Points on an arc around `v` from direction `n1` to `n2` (turning the short
/// way), at a radius such that every chord between neighbours stays at least
/// `r` from `v`.
fn arc_points(v: DVec2, n1: DVec2, n2: DVec2, r: f64, out: &mut Vec<DVec2>) {
    let a1 = n1.y.atan2(n1.x);
    let mut da = n2.y.atan2(n2.x) - a1;
    while da > std::f64::consts::PI {
        da -= std::f64::consts::TAU;
    }
    while da < -std::f64::consts::PI {
        da += std::f64::consts::TAU;
    }
    let steps = ((da.abs() / (std::f64::consts::PI / 8.0)).ceil() as usize).max(1);
    let step = da / steps as f64;
    let rho = r / (step.abs() / 2.0).cos() * 1.01 + 0.05;
    for k in 0..=steps {
        let a = a1 + step * k as f64;
        out.push(v + DVec2::new(a.cos(), a.sin()) * rho);
    }
}

/// Candidate detour points around one keep-out.
fn keepout_points(fp: &Footprint, margin: f64, keep_inside: bool, out: &mut Vec<DVec2>) {
    match fp {
        Footprint::Circle { center, radius_m } => {
            if keep_inside {
                return;
            }
            let k = 16;
            let rho = (radius_m + margin) / (std::f64::consts::PI / k as f64).cos() * 1.01 + 0.05;
            for i in 0..k {
                let a = i as f64 / k as f64 * std::f64::consts::TAU;
                out.push(*center + DVec2::new(a.cos(), a.sin()) * rho);
            }
        }
        Footprint::Polygon(ring) => {
            let margin = margin.max(0.5);
            if keep_inside {
                // Go round the concave corners of the field, inside it. The
                // ring is counter-clockwise, so inward is to the left.
                let n = ring.len();
                for i in 0..n {
                    let (p, v, q) = (ring[(i + n - 1) % n], ring[i], ring[(i + 1) % n]);
                    if orient(p, v, q) < 0.0 {
                        let n1 = unit(v - p).perp();
                        let n2 = unit(q - v).perp();
                        arc_points(v, n1, n2, margin, out);
                    }
                }
            } else {
                // Going round a keep-out only ever bends at its hull.
                let hull = convex_hull(ring);
                let n = hull.len();
                for i in 0..n {
                    let (p, v, q) = (hull[(i + n - 1) % n], hull[i], hull[(i + 1) % n]);
                    let n1 = -unit(v - p).perp();
                    let n2 = -unit(q - v).perp();
                    arc_points(v, n1, n2, margin, out);
                }
            }
        }
    }
}

impl Routes {
    /// Legs between `nodes` in `airspace`.
    pub fn new(airspace: Airspace, nodes: Vec<DVec2>) -> Self {
        let mut cand = Vec::new();
        for k in airspace.keepouts() {
            keepout_points(k.footprint, k.margin_m, k.keep_inside, &mut cand);
        }
        let vis_points: Vec<DVec2> = cand
            .into_iter()
            .filter(|p| airspace.point_conflict(*p).is_none())
            .collect();
        let m = vis_points.len();
        let mut vis_free = vec![false; m * m];
        for i in 0..m {
            for j in (i + 1)..m {
                let free = airspace
                    .segment_conflict(vis_points[i], vis_points[j])
                    .is_none();
                vis_free[i * m + j] = free;
                vis_free[j * m + i] = free;
            }
        }
        let n = nodes.len();
        Routes {
            airspace,
            nodes,
            state: (0..n * n).map(|_| Cell::new(UNKNOWN)).collect(),
            detours: RefCell::new(Vec::new()),
            vis_points,
            vis_free,
        }
    }

    /// The same airspace and visibility graph over other nodes; their legs
    /// are resolved afresh.
    pub fn with_nodes(self, nodes: Vec<DVec2>) -> Self {
        let n = nodes.len();
        Routes {
            nodes,
            state: (0..n * n).map(|_| Cell::new(UNKNOWN)).collect(),
            detours: RefCell::new(Vec::new()),
            ..self
        }
    }

    /// The airspace the legs were checked in.
    pub fn airspace(&self) -> &Airspace {
        &self.airspace
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Position of node `i`.
    pub fn node(&self, i: usize) -> DVec2 {
        self.nodes[i]
    }

    fn resolve(&self, i: usize, j: usize) -> u32 {
        let (a, b) = if i < j { (i, j) } else { (j, i) };
        let cell = &self.state[a * self.nodes.len() + b];
        let s = cell.get();
        if s != UNKNOWN {
            return s;
        }
        let (pa, pb) = (self.nodes[a], self.nodes[b]);
        let s = if pa == pb || self.airspace.segment_conflict(pa, pb).is_none() {
            STRAIGHT
        } else {
            match self.shortest_detour(pa, pb) {
                Some(d) => {
                    let mut ds = self.detours.borrow_mut();
                    ds.push(d);
                    DETOUR_BASE + (ds.len() - 1) as u32
                }
                None => UNREACHABLE,
            }
        };
        cell.set(s);
        s
    }

    /// Dijkstra over the visibility graph from `a` to `b`.
    fn shortest_detour(&self, a: DVec2, b: DVec2) -> Option<Detour> {
        let m = self.vis_points.len();
        if m == 0 {
            return None;
        }
        let src: Vec<bool> = self
            .vis_points
            .iter()
            .map(|p| self.airspace.segment_conflict(a, *p).is_none())
            .collect();
        let dst: Vec<bool> = self
            .vis_points
            .iter()
            .map(|p| self.airspace.segment_conflict(*p, b).is_none())
            .collect();
        let mut dist = vec![f64::INFINITY; m];
        let mut prev = vec![usize::MAX; m];
        let mut done = vec![false; m];
        for k in 0..m {
            if src[k] {
                dist[k] = a.distance(self.vis_points[k]);
            }
        }
        let mut best = f64::INFINITY;
        let mut best_last = usize::MAX;
        loop {
            let mut u = usize::MAX;
            let mut du = f64::INFINITY;
            for k in 0..m {
                if !done[k] && dist[k] < du {
                    du = dist[k];
                    u = k;
                }
            }
            if u == usize::MAX || du >= best {
                break;
            }
            done[u] = true;
            let pu = self.vis_points[u];
            if dst[u] {
                let total = du + pu.distance(b);
                if total < best {
                    best = total;
                    best_last = u;
                }
            }
            for k in 0..m {
                if !done[k] && self.vis_free[u * m + k] {
                    let nd = du + pu.distance(self.vis_points[k]);
                    if nd < dist[k] {
                        dist[k] = nd;
                        prev[k] = u;
                    }
                }
            }
        }
        if best_last == usize::MAX {
            return None;
        }
        let mut via = vec![self.vis_points[best_last]];
        let mut k = best_last;
        while prev[k] != usize::MAX {
            k = prev[k];
            via.push(self.vis_points[k]);
        }
        via.reverse();
        Some(Detour {
            via,
            length_m: best,
        })
    }

    /// The safe path from any point `a` to any point `b` (both flyable): the
    /// points after `a`, ending with `b`; `None` when no safe path exists.
    /// Used for flights off the plan's nodes (return to the dock from a
    /// deterrence, the approach to a herd).
    pub fn path_between(&self, a: DVec2, b: DVec2) -> Option<Vec<DVec2>> {
        if a == b || self.airspace.segment_conflict(a, b).is_none() {
            return Some(vec![b]);
        }
        let mut d = self.shortest_detour(a, b)?;
        d.via.push(b);
        Some(d.via)
    }

    /// The leg from node `i` to node `j`, or `None` when no safe path exists.
    pub fn leg(&self, i: usize, j: usize) -> Option<Leg> {
        let s = self.resolve(i, j);
        let (pi, pj) = (self.nodes[i], self.nodes[j]);
        match s {
            STRAIGHT => {
                let d = unit(pj - pi);
                Some(Leg {
                    length_m: pi.distance(pj),
                    depart: d,
                    arrive: d,
                    is_detour: false,
                })
            }
            UNREACHABLE => None,
            _ => {
                let ds = self.detours.borrow();
                let d = &ds[(s - DETOUR_BASE) as usize];
                let (first, last) = (d.via[0], d.via[d.via.len() - 1]);
                let (depart, arrive) = if i < j {
                    (unit(first - pi), unit(pj - last))
                } else {
                    (unit(last - pi), unit(pj - first))
                };
                Some(Leg {
                    length_m: d.length_m,
                    depart,
                    arrive,
                    is_detour: true,
                })
            }
        }
    }

    /// Whether a safe leg joins `i` and `j`.
    pub fn reachable(&self, i: usize, j: usize) -> bool {
        self.resolve(i, j) != UNREACHABLE
    }

    /// The intermediate points flown from `i` to `j` (empty when straight).
    pub fn via(&self, i: usize, j: usize) -> Vec<DVec2> {
        let s = self.resolve(i, j);
        if s < DETOUR_BASE {
            return Vec::new();
        }
        let ds = self.detours.borrow();
        let mut v = ds[(s - DETOUR_BASE) as usize].via.clone();
        if i > j {
            v.reverse();
        }
        v
    }

    /// Sum of the turns inside a detour leg (at its intermediate points),
    /// each as a separate change of heading, degrees.
    pub fn inner_turns_deg(&self, i: usize, j: usize) -> Vec<f64> {
        let via = self.via(i, j);
        if via.is_empty() {
            return Vec::new();
        }
        let mut pts = Vec::with_capacity(via.len() + 2);
        pts.push(self.nodes[i]);
        pts.extend(via);
        pts.push(self.nodes[j]);
        pts.windows(3)
            .map(|w| turn_angle_deg(w[1] - w[0], w[2] - w[1]))
            .collect()
    }

    /// The straight segments of the leg from `i` to `j`, as lengths.
    pub fn segment_lengths(&self, i: usize, j: usize) -> Vec<f64> {
        let mut pts = vec![self.nodes[i]];
        pts.extend(self.via(i, j));
        pts.push(self.nodes[j]);
        pts.windows(2).map(|w| w[0].distance(w[1])).collect()
    }
}
