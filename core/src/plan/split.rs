//! Dividing the waypoints among several drones, one sub-area and one
//! station each.
//!
//! * [`SplitMethod::Strips`]: balanced strips along x, assigned to the
//!   stations from west to east: the paper's split (on its farm, drone 1
//!   takes x <= 95 with S1, drone 2 the rest with S2).
//! * [`SplitMethod::Threshold`]: two drones, split at a given x.
//! * [`SplitMethod::Optimized`]: GUARD's own: starts from strips along x and
//!   along y and from sectors around the docks, keeps the best, and moves
//!   border waypoints between neighbouring sub-areas while
//!   the objective (total energy, or the longest tour) improves, each
//!   candidate priced by solving its tours.
//!
//! This module only partitions; it never changes the graph.

use super::costs::Costs;
use super::solvers::Problem;
use super::solvers::best::{self, BestParams};
use serde::{Deserialize, Serialize};

/// How to split.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "method")]
pub enum SplitMethod {
    /// Balanced strips along x, west to east (the paper's).
    Strips,
    /// Two sub-areas: x <= `x_m` and the rest.
    Threshold {
        /// Split line, local metres east.
        x_m: f64,
    },
    /// Local search on the sub-areas' borders.
    Optimized,
}

/// What the optimised split minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitObjective {
    /// Sum of the drones' tour energies.
    Total,
    /// The longest tour's energy (sets how often each part is seen), then
    /// the total.
    Longest,
}

/// One drone's share: its station node and its waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Share {
    /// Index into the stations given.
    pub station: usize,
    /// Waypoint nodes.
    pub waypoints: Vec<usize>,
}

fn assign_stations(costs: &Costs, stations: &[usize], groups: Vec<Vec<usize>>) -> Vec<Share> {
    let k = groups.len();
    let centroid = |g: &[usize]| {
        g.iter()
            .map(|w| costs.routes().node(*w))
            .fold(glam::DVec2::ZERO, |a, b| a + b)
            / g.len().max(1) as f64
    };
    let cents: Vec<_> = groups.iter().map(|g| centroid(g)).collect();
    // Try every assignment for few drones; west-to-east order otherwise.
    let mut best: Option<(f64, Vec<usize>)> = None;
    if k <= 7 {
        let mut perm: Vec<usize> = (0..k).collect();
        permute(&mut perm, 0, &mut |p| {
            let c: f64 = p
                .iter()
                .enumerate()
                .map(|(g, s)| costs.routes().node(stations[*s]).distance(cents[g]))
                .sum();
            if best.as_ref().is_none_or(|(b, _)| c < *b - 1e-9) {
                best = Some((c, p.to_vec()));
            }
        });
    }
    let perm = best.map(|b| b.1).unwrap_or_else(|| (0..k).collect());
    groups
        .into_iter()
        .enumerate()
        .map(|(g, w)| Share {
            station: perm[g],
            waypoints: w,
        })
        .collect()
}

fn permute(p: &mut Vec<usize>, k: usize, f: &mut impl FnMut(&[usize])) {
    if k == p.len() {
        f(p);
        return;
    }
    for i in k..p.len() {
        p.swap(k, i);
        permute(p, k + 1, f);
        p.swap(k, i);
    }
}

fn strips(costs: &Costs, waypoints: &[usize], k: usize, along_x: bool) -> Vec<Vec<usize>> {
    let mut w = waypoints.to_vec();
    w.sort_by(|a, b| {
        let (pa, pb) = (costs.routes().node(*a), costs.routes().node(*b));
        let (ka, kb) = if along_x {
            ((pa.x, pa.y), (pb.x, pb.y))
        } else {
            ((pa.y, pa.x), (pb.y, pb.x))
        };
        ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    let n = w.len();
    (0..k)
        .map(|g| w[g * n / k..(g + 1) * n / k].to_vec())
        .collect()
}

/// Sector partitions around the stations' centroid: waypoints sorted by
/// bearing, cut into `k` arcs at 16 rotations and, for two drones, with
/// the first arc a few waypoints smaller or larger than half. Docks often
/// sit mid-farm, where petals beat strips.
fn sectors(
    costs: &Costs,
    stations: &[usize],
    waypoints: &[usize],
    k: usize,
) -> Vec<Vec<Vec<usize>>> {
    let c = stations
        .iter()
        .map(|s| costs.routes().node(*s))
        .fold(glam::DVec2::ZERO, |a, b| a + b)
        / stations.len() as f64;
    let mut w: Vec<(f64, usize)> = waypoints
        .iter()
        .map(|p| {
            let d = costs.routes().node(*p) - c;
            (d.y.atan2(d.x), *p)
        })
        .collect();
    w.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let n = w.len();
    let mut out = Vec::new();
    let sizes: Vec<isize> = if k == 2 { (-3..=3).collect() } else { vec![0] };
    for rot in 0..16 {
        let shift = rot * n / 16;
        let rotated: Vec<usize> = (0..n).map(|i| w[(i + shift) % n].1).collect();
        for ds in &sizes {
            let mut cuts: Vec<usize> = (0..=k).map(|g| g * n / k).collect();
            if k == 2 {
                cuts[1] = (cuts[1] as isize + ds).clamp(1, n as isize - 1) as usize;
            }
            out.push(
                (0..k)
                    .map(|g| rotated[cuts[g]..cuts[g + 1]].to_vec())
                    .collect(),
            );
        }
    }
    out
}

/// Objective of a set of shares: (total, longest) energy, each tour solved
/// quickly with the best solver.
fn price(
    costs: &Costs,
    stations: &[usize],
    shares: &[Share],
    grid_of: &dyn Fn(usize) -> (i64, i64),
    seed: u64,
) -> (f64, f64) {
    let params = BestParams {
        restarts: 1,
        kicks: 60,
        candidates: 12,
    };
    let mut total = 0.0;
    let mut longest: f64 = 0.0;
    for s in shares {
        let p = Problem {
            costs,
            station: stations[s.station],
            waypoints: s.waypoints.clone(),
            grid: s.waypoints.iter().map(|w| grid_of(*w)).collect(),
        };
        let (_, e) = best::solve(&p, &params, seed);
        total += e;
        longest = longest.max(e);
    }
    (total, longest)
}

fn score(obj: SplitObjective, (total, longest): (f64, f64)) -> f64 {
    match obj {
        SplitObjective::Total => total,
        SplitObjective::Longest => longest + 1e-3 * total,
    }
}

/// Splits `waypoints` among `stations.len()` drones.
#[allow(clippy::too_many_arguments)]
pub fn split(
    costs: &Costs,
    stations: &[usize],
    waypoints: &[usize],
    grid_of: &dyn Fn(usize) -> (i64, i64),
    method: SplitMethod,
    objective: SplitObjective,
    seed: u64,
) -> Vec<Share> {
    let k = stations.len();
    if k == 1 {
        return vec![Share {
            station: 0,
            waypoints: waypoints.to_vec(),
        }];
    }
    match method {
        SplitMethod::Strips => assign_stations(costs, stations, strips(costs, waypoints, k, true)),
        SplitMethod::Threshold { x_m } => {
            let (west, east): (Vec<usize>, Vec<usize>) = waypoints
                .iter()
                .partition(|w| costs.routes().node(**w).x <= x_m);
            let mut groups = vec![west, east];
            groups.truncate(k);
            assign_stations(costs, stations, groups)
        }
        SplitMethod::Optimized => {
            let mut starts: Vec<Vec<Vec<usize>>> = vec![
                strips(costs, waypoints, k, true),
                strips(costs, waypoints, k, false),
            ];
            starts.extend(sectors(costs, stations, waypoints, k));
            let mut best: Option<(f64, Vec<Share>)> = None;
            for groups in starts {
                if groups.iter().any(|g| g.is_empty()) {
                    continue;
                }
                let shares = assign_stations(costs, stations, groups);
                let s = score(objective, price(costs, stations, &shares, grid_of, seed));
                if best.as_ref().is_none_or(|(b, _)| s < *b - 1e-9) {
                    best = Some((s, shares));
                }
            }
            let Some((mut cur_s, mut cur)) = best else {
                return Vec::new();
            };
            // Move border waypoints (a grid neighbour in another share).
            for _pass in 0..20 {
                let mut improved = false;
                let owner = |shares: &[Share], w: usize| {
                    shares.iter().position(|s| s.waypoints.contains(&w))
                };
                let all: Vec<usize> = waypoints.to_vec();
                for &w in &all {
                    let Some(from) = owner(&cur, w) else { continue };
                    if cur[from].waypoints.len() <= 1 {
                        continue;
                    }
                    let (r, c) = grid_of(w);
                    let mut targets: Vec<usize> = all
                        .iter()
                        .filter(|o| {
                            let (ro, co) = grid_of(**o);
                            (ro - r).abs().max((co - c).abs()) == 1
                        })
                        .filter_map(|o| owner(&cur, *o))
                        .filter(|g| *g != from)
                        .collect();
                    targets.sort_unstable();
                    targets.dedup();
                    for to in targets {
                        let mut trial = cur.clone();
                        trial[from].waypoints.retain(|x| *x != w);
                        trial[to].waypoints.push(w);
                        let s = score(objective, price(costs, stations, &trial, grid_of, seed));
                        if s < cur_s - 1e-6 {
                            cur = trial;
                            cur_s = s;
                            improved = true;
                            break;
                        }
                    }
                }
                if !improved {
                    break;
                }
            }
            cur
        }
    }
}
