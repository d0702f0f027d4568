//! GUARD's own solver: iterated local search with turn-aware 2-opt and
//! Or-opt.
//!
//! Start tours: every back-and-forth serpentine and a greedy
//! cheapest-next-step tour (turns included), each driven to a local optimum.
//! Then, from the best, rounds of double-bridge kicks, each followed by local
//! search around the kicked nodes; a kick is kept when it does not make the
//! tour worse. Several independent restarts, each with its own seeded
//! stream, and the best tour overall wins. Candidate lists keep large farms
//! fast. It always returns a complete tour.

use super::super::costs::LocalCosts;
use super::back_and_forth::serpentine;
use super::local_search::{Candidates, Tour};
use super::{Problem, below};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

/// Parameters of the iterated local search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BestParams {
    /// Independent restarts.
    pub restarts: usize,
    /// Kicks per restart.
    pub kicks: usize,
    /// Candidate list length (nearest neighbours tried per node).
    pub candidates: usize,
}

impl Default for BestParams {
    fn default() -> Self {
        Self {
            restarts: 2,
            kicks: 100,
            candidates: 12,
        }
    }
}

/// Cheapest next step (leg plus turn) among the candidates of the current
/// node; when all of those are visited, the nearest unvisited node by
/// straight distance, so big farms never price every pair.
fn greedy(lc: &LocalCosts, cand: &Candidates) -> Vec<usize> {
    let m = lc.len();
    let pos: Vec<glam::DVec2> = lc
        .nodes
        .iter()
        .map(|n| lc.global().routes().node(*n))
        .collect();
    let mut visited = vec![false; m];
    visited[0] = true;
    let (mut h, mut i) = (0usize, 0usize);
    let mut order = Vec::with_capacity(m - 1);
    for _ in 1..m {
        let mut best = (f64::INFINITY, usize::MAX);
        for &j in cand.of(i) {
            let j = j as usize;
            if j == 0 || visited[j] {
                continue;
            }
            let c = lc.leg(i, j) + lc.turn(h, i, j);
            if c < best.0 {
                best = (c, j);
            }
        }
        if best.1 == usize::MAX {
            best.1 = (1..m)
                .filter(|j| !visited[*j])
                .min_by(|a, b| {
                    pos[i]
                        .distance_squared(pos[*a])
                        .total_cmp(&pos[i].distance_squared(pos[*b]))
                })
                .unwrap_or(0);
        }
        visited[best.1] = true;
        order.push(best.1);
        h = i;
        i = best.1;
    }
    order
}

/// Double bridge on positions of the cycle (station fixed at 0): cuts at
/// three points and swaps the middle stretches. On long tours the cuts are
/// kept within a window so the kick stays local.
fn double_bridge(t: &mut Vec<usize>, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let n = t.len() - 1;
    if n < 8 {
        return Vec::new();
    }
    let window = n.min(60);
    let start = 1 + below(rng, n - window + 1);
    let mut cuts = [0usize; 3];
    loop {
        for c in cuts.iter_mut() {
            *c = start + 1 + below(rng, window - 1);
        }
        cuts.sort_unstable();
        if cuts[0] < cuts[1] && cuts[1] < cuts[2] {
            break;
        }
    }
    let [a, b, c] = cuts;
    let mut out = Vec::with_capacity(t.len());
    out.extend_from_slice(&t[..a]);
    out.extend_from_slice(&t[b..c]);
    out.extend_from_slice(&t[a..b]);
    out.extend_from_slice(&t[c..]);
    let touched = vec![
        t[a - 1],
        t[a],
        t[b - 1],
        t[b],
        t[c - 1],
        *t.get(c).unwrap_or(&0),
    ];
    *t = out;
    touched
}

/// The best order found, and its energy.
pub fn solve(p: &Problem, params: &BestParams, seed: u64) -> (Vec<usize>, f64) {
    let n = p.waypoints.len();
    if n == 0 {
        return (Vec::new(), 0.0);
    }
    let lc = LocalCosts::new(p.costs, p.station, &p.waypoints);
    // Local number of each global waypoint node (serpentines give globals).
    let mut local = vec![usize::MAX; p.costs.routes().len()];
    for (k, w) in p.waypoints.iter().enumerate() {
        local[*w] = k + 1;
    }
    let local_of = |w: usize| Some(local[w]).filter(|l| *l != usize::MAX);
    let cand = Candidates::nearest(&lc, params.candidates.max(4));
    let mut starts: Vec<Vec<usize>> = Vec::new();
    for by_rows in [true, false] {
        for low in [true, false] {
            for up in [true, false] {
                let s: Vec<usize> = serpentine(p, by_rows, low, up)
                    .into_iter()
                    .filter_map(local_of)
                    .collect();
                if s.len() == n {
                    starts.push(s);
                }
            }
        }
    }
    starts.push(greedy(&lc, &cand));
    // Local optima of every start.
    let mut pool: Vec<(f64, Vec<usize>)> = starts
        .iter()
        .map(|s| {
            let mut t = Tour::new(&lc, s);
            t.improve(&cand, None);
            (t.energy(), t.order())
        })
        .collect();
    pool.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = pool[0].clone();
    for r in 0..params.restarts.max(1) {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(r as u64 + 1)));
        let (mut cur_e, cur_order) = pool[r % pool.len()].clone();
        let mut cur = Tour::new(&lc, &cur_order);
        for _ in 0..params.kicks {
            let mut t = cur.t.clone();
            let touched = double_bridge(&mut t, &mut rng);
            if touched.is_empty() {
                break;
            }
            let mut trial = Tour::new(&lc, &t[1..]);
            trial.improve(&cand, Some(&touched));
            let e = trial.energy();
            if e <= cur_e + 1e-9 {
                cur = trial;
                cur_e = e;
            }
            if cur_e < best.0 - 1e-9 {
                best = (cur_e, cur.order());
            }
        }
    }
    let order: Vec<usize> = best.1.iter().map(|j| lc.nodes[*j]).collect();
    (order, best.0)
}
