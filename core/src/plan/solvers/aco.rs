//! Ant System and Max-Min Ant System over the turn-aware energy graph,
//! faithful to the paper.
//!
//! Each ant starts at the station and picks the next waypoint j from i (having
//! come from h) with probability proportional to tau_ij^alpha * eta_hij^beta,
//! eta_hij = 1 / (E_ij + T_hij): the leg's energy plus the energy of the turn at
//! i (none when i is the station). After each iteration pheromone evaporates by
//! rho; in AS every ant deposits Q / E(tour) on its edges, in MMAS only the
//! iteration-best (or global-best) ant does and pheromone is kept within
//! [tau_min, tau_max]. Defaults are the paper's tuned values.
//!
//! Unlike the paper's code, ants never get stuck: every pair of nodes is
//! joined by a safe leg (a detour where the straight edge is blocked), and
//! ants are ranked validity first (back at the station, every waypoint
//! visited), then energy.

use super::super::costs::LocalCosts;
use super::{Problem, uniform};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

/// Which ant colony.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// Dorigo's Ant System: every ant deposits.
    AntSystem,
    /// Stuetzle and Hoos' Max-Min Ant System: the best ant deposits, bounded.
    MaxMin,
}

/// Which ant deposits in MMAS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MmasDeposit {
    /// The best ant of each iteration.
    IterationBest,
    /// The best ant so far.
    GlobalBest,
}

/// Ant colony parameters; defaults are the paper's tuned values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AcoParams {
    /// Ants per iteration (paper: 414).
    pub ants: usize,
    /// Iterations (paper: 138).
    pub iterations: usize,
    /// Evaporation rate rho (paper: 0.01336).
    pub evaporation: f64,
    /// Pheromone exponent alpha (paper: 2.391).
    pub alpha: f64,
    /// Heuristic exponent beta (paper: 3.985).
    pub beta: f64,
    /// Lower pheromone bound, MMAS (paper: 1.0).
    pub tau_min: f64,
    /// Upper pheromone bound, MMAS (paper: 2.027); also the initial pheromone.
    pub tau_max: f64,
    /// Deposit constant Q: an ant deposits Q / E(tour in kJ). Assumed 1.0.
    pub deposit_q: f64,
    /// Which ant deposits in MMAS. Assumed iteration-best.
    pub mmas_deposit: MmasDeposit,
}

impl Default for AcoParams {
    fn default() -> Self {
        Self {
            ants: 414,
            iterations: 138,
            evaporation: 0.01336,
            alpha: 2.391,
            beta: 3.985,
            tau_min: 1.0,
            tau_max: 2.027,
            deposit_q: 1.0,
            mmas_deposit: MmasDeposit::IterationBest,
        }
    }
}

/// Largest problem whose eta^beta values are tabulated (m^3 entries).
const ETA_CUBE_LIMIT: usize = 100;

/// The best order found by the colony, and its energy.
pub fn solve(p: &Problem, variant: Variant, params: &AcoParams, seed: u64) -> (Vec<usize>, f64) {
    let n = p.waypoints.len();
    if n == 0 {
        return (Vec::new(), 0.0);
    }
    let lc = LocalCosts::new(p.costs, p.station, &p.waypoints);
    let m = lc.len();
    let eta_b = |h: usize, i: usize, j: usize| -> f64 {
        let c = lc.leg(i, j) + lc.turn(h, i, j);
        if c > 0.0 {
            (1.0 / c).powf(params.beta)
        } else {
            1e12
        }
    };
    // eta^beta tabulated when small.
    let eta_cube: Option<Vec<f64>> = (m <= ETA_CUBE_LIMIT).then(|| {
        let mut e = vec![0.0; m * m * m];
        for h in 0..m {
            for i in 0..m {
                for j in 1..m {
                    if i != j && h != j {
                        e[(h * m + i) * m + j] = eta_b(h, i, j);
                    }
                }
            }
        }
        e
    });

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tau = vec![params.tau_max; m * m];
    let mut tau_a = vec![0.0; m * m];
    let mut best: Option<(Vec<usize>, f64)> = None;
    let mut visited = vec![false; m];
    let mut weights = vec![0.0; m];
    let mut tours: Vec<(Vec<usize>, f64)> = Vec::with_capacity(params.ants);
    for _ in 0..params.iterations {
        for (a, t) in tau_a.iter_mut().zip(&tau) {
            *a = t.powf(params.alpha);
        }
        tours.clear();
        for _ in 0..params.ants {
            visited.iter_mut().for_each(|v| *v = false);
            visited[0] = true;
            let mut tour = Vec::with_capacity(n);
            let (mut h, mut i) = (0usize, 0usize);
            let mut energy = 0.0;
            for _ in 0..n {
                let mut sum = 0.0;
                for j in 1..m {
                    weights[j] = if visited[j] {
                        0.0
                    } else {
                        let eb = match &eta_cube {
                            Some(e) => e[(h * m + i) * m + j],
                            None => eta_b(h, i, j),
                        };
                        tau_a[i * m + j] * eb
                    };
                    sum += weights[j];
                }
                let j = if sum > 0.0 && sum.is_finite() {
                    let mut r = uniform(&mut rng) * sum;
                    let mut pick = 0;
                    for (j, w) in weights.iter().enumerate().skip(1) {
                        if *w > 0.0 {
                            pick = j;
                            r -= w;
                            if r <= 0.0 {
                                break;
                            }
                        }
                    }
                    pick
                } else {
                    // Every weight underflowed: take the cheapest next step.
                    (1..m)
                        .filter(|j| !visited[*j])
                        .min_by(|a, b| lc.leg(i, *a).total_cmp(&lc.leg(i, *b)))
                        .unwrap_or(0)
                };
                if j == 0 {
                    break;
                }
                energy += lc.leg(i, j) + lc.turn(h, i, j);
                visited[j] = true;
                tour.push(j);
                h = i;
                i = j;
            }
            energy += lc.leg(i, 0) + lc.turn(h, i, 0);
            // Validity first: an incomplete tour ranks after every complete one.
            if tour.len() < n {
                energy = f64::INFINITY;
            }
            tours.push((tour, energy));
        }
        for t in tau.iter_mut() {
            *t *= 1.0 - params.evaporation;
        }
        let deposit = |tau: &mut Vec<f64>, tour: &[usize], e: f64| {
            if !e.is_finite() || e <= 0.0 {
                return;
            }
            let d = params.deposit_q / e;
            let mut prev = 0;
            for &j in tour.iter().chain(std::iter::once(&0)) {
                tau[prev * m + j] += d;
                tau[j * m + prev] += d;
                prev = j;
            }
        };
        let iter_best = tours
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .cloned()
            .unwrap_or_default();
        if best.as_ref().is_none_or(|b| iter_best.1 < b.1) {
            best = Some(iter_best.clone());
        }
        match variant {
            Variant::AntSystem => {
                for (t, e) in &tours {
                    deposit(&mut tau, t, *e);
                }
            }
            Variant::MaxMin => {
                let (t, e) = match params.mmas_deposit {
                    MmasDeposit::IterationBest => (&iter_best.0, iter_best.1),
                    MmasDeposit::GlobalBest => {
                        let b = best.as_ref().map(|b| (&b.0, b.1));
                        b.unwrap_or((&iter_best.0, iter_best.1))
                    }
                };
                let t = t.clone();
                deposit(&mut tau, &t, e);
                for x in tau.iter_mut() {
                    *x = x.clamp(params.tau_min, params.tau_max);
                }
            }
        }
    }
    let (order, e) = best.unwrap_or_default();
    (order.into_iter().map(|j| lc.nodes[j]).collect(), e)
}
