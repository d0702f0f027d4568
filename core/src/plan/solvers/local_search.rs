//! Turn-aware local search on a tour: 2-opt (reverse a stretch) and Or-opt
//! (move a stretch of 1 to 3 waypoints elsewhere, either way round), first
//! improvement, with candidate lists and a work queue of nodes to revisit.
//!
//! The tour is kept as a cycle with the station at position 0. A move only
//! changes the neighbours of a handful of nodes, and reversing a stretch
//! leaves the turns inside it unchanged, so each move is priced in O(1) from
//! the turns and half-legs at the nodes it touches. The station's turn is
//! never charged (the turn convention).

use super::super::costs::LocalCosts;
use std::collections::VecDeque;

/// Neighbour lists: for each local node, the nearby local nodes to try.
pub struct Candidates {
    lists: Vec<Vec<u32>>,
}

impl Candidates {
    /// The `k` nearest nodes (by straight distance) of each node; all of
    /// them when `k >= nodes - 1`.
    pub fn nearest(costs: &LocalCosts, k: usize) -> Self {
        let m = costs.len();
        let pos: Vec<_> = costs
            .nodes
            .iter()
            .map(|n| costs.global().routes().node(*n))
            .collect();
        let lists = (0..m)
            .map(|i| {
                let mut others: Vec<(f64, u32)> = (0..m)
                    .filter(|j| *j != i)
                    .map(|j| (pos[i].distance_squared(pos[j]), j as u32))
                    .collect();
                if k < others.len() {
                    others.select_nth_unstable_by(k, |a, b| a.0.total_cmp(&b.0));
                    others.truncate(k);
                }
                others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                others.into_iter().map(|(_, j)| j).collect()
            })
            .collect();
        Candidates { lists }
    }

    /// The candidates of local node `i`.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.lists[i]
    }
}

/// A tour under local search, in local node numbers (0 = station).
pub struct Tour<'a> {
    costs: &'a LocalCosts<'a>,
    /// Local node at each position; position 0 holds the station.
    pub t: Vec<usize>,
    pos: Vec<usize>,
}

const EPS: f64 = 1e-9;

impl<'a> Tour<'a> {
    /// A tour visiting `order` (local node numbers 1..m, each once).
    pub fn new(costs: &'a LocalCosts<'a>, order: &[usize]) -> Self {
        let mut t = Vec::with_capacity(order.len() + 1);
        t.push(0);
        t.extend_from_slice(order);
        let mut pos = vec![0; costs.len()];
        for (k, v) in t.iter().enumerate() {
            pos[*v] = k;
        }
        Tour { costs, t, pos }
    }

    fn m(&self) -> usize {
        self.t.len()
    }

    fn at(&self, k: usize) -> usize {
        self.t[k % self.m()]
    }

    fn prev(&self, v: usize) -> usize {
        let m = self.m();
        self.t[(self.pos[v] + m - 1) % m]
    }

    fn next(&self, v: usize) -> usize {
        self.t[(self.pos[v] + 1) % self.m()]
    }

    /// Turn plus half of each adjacent leg at `v`.
    #[inline]
    fn term(&self, p: usize, v: usize, n: usize) -> f64 {
        self.costs.turn(p, v, n) + 0.5 * (self.costs.leg(p, v) + self.costs.leg(v, n))
    }

    /// Price of a move given the new (prev, next) of every node whose
    /// neighbours change; all of them must be distinct.
    fn delta(&self, changes: &[(usize, usize, usize)]) -> f64 {
        changes
            .iter()
            .map(|&(v, np, nn)| self.term(np, v, nn) - self.term(self.prev(v), v, self.next(v)))
            .sum()
    }

    /// Energy of the whole tour, kJ.
    pub fn energy(&self) -> f64 {
        (0..self.m())
            .map(|k| self.term(self.at(k + self.m() - 1), self.t[k], self.at(k + 1)))
            .sum()
    }

    /// The order of waypoints (local numbers), station excluded.
    pub fn order(&self) -> Vec<usize> {
        self.t[1..].to_vec()
    }

    fn reindex(&mut self, from: usize, to: usize) {
        for k in from..=to {
            self.pos[self.t[k]] = k;
        }
    }

    /// Tries 2-opt reversals of positions a..=b; returns touched nodes.
    fn try_reverse(&mut self, a: usize, b: usize) -> Option<[usize; 4]> {
        let n = self.m() - 1;
        if a < 1 || b > n || a >= b || (a == 1 && b == n) {
            return None;
        }
        let (p, f, l, nx) = (self.t[a - 1], self.t[a], self.t[b], self.at(b + 1));
        let d = self.delta(&[
            (p, self.prev(p), l),
            (l, p, self.t[b - 1]),
            (f, self.t[a + 1], nx),
            (nx, f, self.next(nx)),
        ]);
        if d < -EPS {
            self.t[a..=b].reverse();
            self.reindex(a, b);
            Some([p, f, l, nx])
        } else {
            None
        }
    }

    /// Tries moving positions s..=e to between positions x and x+1, either
    /// way round; returns touched nodes.
    fn try_move(&mut self, s: usize, e: usize, x: usize) -> Option<[usize; 6]> {
        let m = self.m();
        let n = m - 1;
        if s < 1 || e > n || s > e {
            return None;
        }
        // Positions that would overlap or make it a no-op.
        let bad = |q: usize| {
            q + 2 == s + m || q + 2 == s || (q + 1 >= s && q <= e + 1) || (e + 1 == m && q == 0)
        };
        if bad(x) || x > n {
            return None;
        }
        let (pp, f, l, nn) = (self.t[s - 1], self.t[s], self.t[e], self.at(e + 1));
        let (xx, yy) = (self.t[x], self.at(x + 1));
        let single = s == e;
        let f_in = if single { 0 } else { self.t[s + 1] };
        let l_in = if single { 0 } else { self.t[e - 1] };
        let common = [(pp, self.prev(pp), nn), (nn, pp, self.next(nn))];
        let fwd = if single {
            self.delta(&[
                common[0],
                common[1],
                (xx, self.prev(xx), f),
                (f, xx, yy),
                (yy, f, self.next(yy)),
            ])
        } else {
            self.delta(&[
                common[0],
                common[1],
                (xx, self.prev(xx), f),
                (f, xx, f_in),
                (l, l_in, yy),
                (yy, l, self.next(yy)),
            ])
        };
        let rev = if single {
            f64::INFINITY
        } else {
            self.delta(&[
                common[0],
                common[1],
                (xx, self.prev(xx), l),
                (l, xx, l_in),
                (f, f_in, yy),
                (yy, f, self.next(yy)),
            ])
        };
        let (d, reversed) = if rev < fwd { (rev, true) } else { (fwd, false) };
        if d >= -EPS {
            return None;
        }
        let mut seg: Vec<usize> = self.t[s..=e].to_vec();
        if reversed {
            seg.reverse();
        }
        let mut rest: Vec<usize> = Vec::with_capacity(m);
        for (k, v) in self.t.iter().enumerate() {
            if k < s || k > e {
                rest.push(*v);
            }
            if k == x {
                // Inserted after x once x itself is placed.
                rest.extend_from_slice(&seg);
            }
        }
        self.t = rest;
        self.reindex(0, m - 1);
        Some([pp, nn, xx, yy, f, l])
    }

    /// Runs local search until no move improves, starting from the nodes in
    /// `start` (all nodes when `None`).
    pub fn improve(&mut self, cand: &Candidates, start: Option<&[usize]>) {
        let m = self.m();
        if m < 4 {
            return;
        }
        let mut queued = vec![false; m];
        let mut queue: VecDeque<usize> = VecDeque::new();
        let push = |queue: &mut VecDeque<usize>, queued: &mut Vec<bool>, vs: &[usize]| {
            for &v in vs {
                if v != 0 && !queued[v] {
                    queued[v] = true;
                    queue.push_back(v);
                }
            }
        };
        let all: Vec<usize> = (1..m).collect();
        push(&mut queue, &mut queued, start.unwrap_or(&all));
        while let Some(v) = queue.pop_front() {
            queued[v] = false;
            let mut touched: Option<Vec<usize>> = None;
            'moves: for &c in &cand.lists[v] {
                let (i, j) = (self.pos[v], self.pos[c as usize]);
                for (a, b) in [
                    (i + 1, j),
                    (j + 1, i),
                    (j, i.wrapping_sub(1)),
                    (i, j.wrapping_sub(1)),
                ] {
                    if let Some(t) = self.try_reverse(a, b) {
                        touched = Some(t.to_vec());
                        break 'moves;
                    }
                }
                for len in 1..=3 {
                    // Stretch starting or ending at v, put after or before c.
                    for (s, e) in [(i, i + len - 1), (i.wrapping_sub(len - 1), i)] {
                        if s == usize::MAX || s < 1 || e >= m {
                            continue;
                        }
                        let jc = self.pos[c as usize];
                        for x in [jc, (jc + m - 1) % m] {
                            if let Some(t) = self.try_move(s, e, x) {
                                touched = Some(t.to_vec());
                                break 'moves;
                            }
                        }
                    }
                }
            }
            if let Some(t) = touched {
                push(&mut queue, &mut queued, &t);
                push(&mut queue, &mut queued, &[v]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::farm::{Boundary, Farm, Footprint, Obstacle, ObstacleKind, Station, StationId};
    use crate::geo::{LatLon, LocalFrame};
    use crate::plan::airspace::{Airspace, Clearance};
    use crate::plan::costs::Costs;
    use crate::plan::energy::LinearEnergyModel;
    use crate::plan::routes::Routes;
    use glam::DVec2;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{Rng, SeedableRng};

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<DVec2> {
        vec![
            DVec2::new(x0, y0),
            DVec2::new(x1, y0),
            DVec2::new(x1, y1),
            DVec2::new(x0, y1),
        ]
    }

    /// Every move the search applies lowers the tour's energy as recomputed
    /// from scratch, checked over random tours on a farm whose obstacles
    /// force detours.
    #[test]
    fn applied_moves_really_improve() {
        let farm = Farm::new(
            "t".into(),
            LocalFrame::new(LatLon {
                lat_deg: 45.0,
                lon_deg: -93.0,
            }),
            Boundary {
                outer: rect(0.0, 0.0, 200.0, 160.0),
                holes: vec![],
            },
            vec![
                Obstacle {
                    name: "a".into(),
                    kind: ObstacleKind::Building,
                    height_m: 30.0,
                    footprint: Footprint::Polygon(rect(60.0, 40.0, 90.0, 70.0)),
                },
                Obstacle {
                    name: "b".into(),
                    kind: ObstacleKind::Tree,
                    height_m: 30.0,
                    footprint: Footprint::Circle {
                        center: DVec2::new(140.0, 110.0),
                        radius_m: 8.0,
                    },
                },
            ],
            vec![],
            vec![],
            vec![Station {
                id: StationId("S".into()),
                position: DVec2::new(100.0, 150.0),
            }],
        )
        .expect("valid farm");
        let air = Airspace::new(
            &farm,
            15.0,
            Clearance {
                horizontal_m: 3.0,
                vertical_m: 10.0,
            },
            2.0,
        );
        let mut nodes = vec![DVec2::new(100.0, 150.0)];
        for j in 0..4 {
            for i in 0..5 {
                let p = DVec2::new(20.0 + 40.0 * i as f64, 15.0 + 40.0 * j as f64);
                if air.point_conflict(p).is_none() {
                    nodes.push(p);
                }
            }
        }
        let routes = Routes::new(air, nodes);
        let model = LinearEnergyModel::default();
        let costs = Costs::new(&routes, &model);
        let wps: Vec<usize> = (1..routes.len()).collect();
        let lc = LocalCosts::new(&costs, 0, &wps);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = wps.len();
        let mut applied = 0;
        for _ in 0..400 {
            let mut order: Vec<usize> = (1..=n).collect();
            for k in (1..n).rev() {
                order.swap(k, (rng.next_u64() % (k as u64 + 1)) as usize);
            }
            let mut t = Tour::new(&lc, &order);
            let (a, b) = (
                1 + (rng.next_u64() % n as u64) as usize,
                1 + (rng.next_u64() % n as u64) as usize,
            );
            // Local numbers equal node numbers here (station 0, waypoints 1..).
            let before = costs.tour_kj(0, &t.order());
            let moved = if rng.next_u64() % 2 == 0 {
                t.try_reverse(a.min(b), a.max(b)).is_some()
            } else {
                let e = (a + (rng.next_u64() % 3) as usize).min(n);
                t.try_move(a, e, (rng.next_u64() % (n as u64 + 1)) as usize)
                    .is_some()
            };
            if moved {
                applied += 1;
                let after = costs.tour_kj(0, &t.order());
                assert!(
                    after < before - 1e-9,
                    "a move made the tour worse: {before} -> {after}"
                );
                assert!((t.energy() - after).abs() < 1e-9);
            }
        }
        assert!(applied > 50, "only {applied} moves applied");
    }
}
