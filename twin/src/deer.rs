//! Deer herds: natural visits drawn per night, walking in from the field's
//! edge, grazing, walking out; fleeing from the drone with a probability
//! that falls as they habituate; and coming back later to finish eating
//! after a scare (the farmer: "they run to other areas they remember have
//! food"). Positions are piecewise linear in time, computed on demand.

use crate::rng::Rand;
use crate::scenario::DeerModel;
use glam::DVec2;
use guard_core::farm::{Farm, Footprint};
use guard_core::geometry::point_in_ring;
use guard_core::time::{Duration, Timestamp};

/// A visit to the field, natural or a return after a scare.
#[derive(Debug, Clone, PartialEq)]
pub struct Visit {
    /// Which herd.
    pub herd: usize,
    /// When it reaches the field's edge.
    pub arrive: Timestamp,
    /// Where it enters.
    pub entry: DVec2,
    /// Where it grazes.
    pub spot: DVec2,
    /// How long it means to graze, seconds.
    pub graze_s: f64,
}

/// What a herd is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Not in the field.
    Away,
    /// Walking or running from `from` to `to` between `t0` and `t1`; then
    /// grazing (`exit` false) or leaving the field (`exit` true).
    Moving {
        /// Start point.
        from: DVec2,
        /// End point.
        to: DVec2,
        /// Start time.
        t0: Timestamp,
        /// End time.
        t1: Timestamp,
        /// Whether the end is the field's edge.
        exit: bool,
    },
    /// Grazing at a spot until a time.
    Grazing {
        /// Where.
        at: DVec2,
        /// Until when.
        until: Timestamp,
    },
}

/// A herd.
#[derive(Debug, Clone)]
pub struct Herd {
    /// Deer in it.
    pub size: u32,
    /// Times it was scared off (its habituation).
    pub scares: u32,
    /// Motion.
    pub motion: Motion,
    /// Bumped on every change of plan, so stale events are ignored.
    pub generation: u32,
    /// When the current incursion began.
    pub incursion_start: Option<Timestamp>,
    /// Index of the current incursion in the run's record.
    pub incursion: usize,
    /// Grazing still wanted, seconds (kept over a scare).
    pub graze_left_s: f64,
    /// Last flee check.
    pub last_check: Timestamp,
    /// Whether it is running from the drone.
    pub fleeing: bool,
}

impl Herd {
    /// Where the herd is at `t` (its centre), when in the field.
    pub fn position(&self, t: Timestamp) -> Option<DVec2> {
        match self.motion {
            Motion::Away => None,
            Motion::Grazing { at, .. } => Some(at),
            Motion::Moving {
                from, to, t0, t1, ..
            } => {
                let span = t1.since(t0).0.max(1) as f64;
                let f = (t.since(t0).0 as f64 / span).clamp(0.0, 1.0);
                Some(from + (to - from) * f)
            }
        }
    }

    /// Positions of its deer at `t` (a loose group around the centre).
    pub fn deer(&self, t: Timestamp, out: &mut Vec<DVec2>) {
        out.clear();
        if let Some(c) = self.position(t) {
            for k in 0..self.size {
                let a = f64::from(k) * 2.4;
                let r = if k == 0 {
                    0.0
                } else {
                    1.5 + 0.6 * f64::from(k)
                };
                out.push(c + DVec2::new(a.cos(), a.sin()) * r);
            }
        }
    }

    /// Whether it is in the field.
    pub fn in_field(&self) -> bool {
        self.motion != Motion::Away
    }
}

/// Where deer can go on a farm.
#[derive(Debug, Clone)]
pub struct Terrain {
    outer: Vec<DVec2>,
    perimeter: Vec<f64>,
    lo: DVec2,
    hi: DVec2,
    farm: Farm,
}

impl Terrain {
    /// The farm's terrain.
    pub fn new(farm: &Farm) -> Terrain {
        let outer = farm.boundary.outer.clone();
        let mut perimeter = vec![0.0];
        for k in 0..outer.len() {
            let d = outer[k].distance(outer[(k + 1) % outer.len()]);
            perimeter.push(perimeter[k] + d);
        }
        let (lo, hi) = farm.boundary.bounds();
        Terrain {
            outer,
            perimeter,
            lo,
            hi,
            farm: farm.clone(),
        }
    }

    /// A point on the field's edge, uniform along it.
    pub fn edge_point(&self, rng: &mut Rand) -> DVec2 {
        let total = self.perimeter[self.perimeter.len() - 1];
        let s = rng.uniform() * total;
        let k = self
            .perimeter
            .partition_point(|x| *x <= s)
            .saturating_sub(1)
            .min(self.outer.len() - 1);
        let (a, b) = (self.outer[k], self.outer[(k + 1) % self.outer.len()]);
        let seg = (self.perimeter[k + 1] - self.perimeter[k]).max(1e-9);
        a + (b - a) * ((s - self.perimeter[k]) / seg)
    }

    /// A grazing spot: in the field, not under a building or tree.
    pub fn crop_point(&self, rng: &mut Rand) -> DVec2 {
        let mut last = (self.lo + self.hi) / 2.0;
        for _ in 0..200 {
            let p = DVec2::new(
                rng.range(self.lo.x, self.hi.x),
                rng.range(self.lo.y, self.hi.y),
            );
            last = p;
            if !self.farm.boundary.contains(p) {
                continue;
            }
            let blocked = self.farm.obstacles.iter().any(|o| match &o.footprint {
                Footprint::Polygon(r) => point_in_ring(p, r),
                Footprint::Circle { center, radius_m } => p.distance(*center) <= *radius_m,
            });
            if !blocked {
                return p;
            }
        }
        last
    }

    /// The point of the field's edge nearest to `p`.
    pub fn nearest_edge(&self, p: DVec2) -> DVec2 {
        let mut best = self.outer[0];
        let mut bd = f64::INFINITY;
        for k in 0..self.outer.len() {
            let (a, b) = (self.outer[k], self.outer[(k + 1) % self.outer.len()]);
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
            let q = a + ab * t;
            let d = q.distance_squared(p);
            if d < bd {
                bd = d;
                best = q;
            }
        }
        best
    }
}

/// The night's natural visits, drawn from the visits stream only.
pub fn draw_visits(
    m: &DeerModel,
    terrain: &Terrain,
    dusk: Timestamp,
    dawn: Timestamp,
    rng: &mut Rand,
) -> Vec<Visit> {
    let n = rng.poisson(m.visits_per_night);
    let night_s = dawn.since(dusk).as_secs_f64();
    let sigma = m.peak_sigma_min * 60.0;
    let mut v: Vec<Visit> = (0..n)
        .map(|_| {
            let u = rng.uniform();
            let offset_s = if u < m.dusk_share {
                30.0 * 60.0 + sigma * rng.normal()
            } else if u < m.dusk_share + m.dawn_share {
                night_s - 75.0 * 60.0 + sigma * rng.normal()
            } else {
                rng.uniform() * night_s
            };
            let offset_s = offset_s.clamp(0.0, (night_s - 600.0).max(0.0));
            let herd = rng.below(m.herds as usize);
            Visit {
                herd,
                arrive: dusk + Duration::from_secs_f64(offset_s),
                entry: terrain.edge_point(rng),
                spot: terrain.crop_point(rng),
                graze_s: rng.exponential(m.graze_mean_min * 60.0).max(300.0),
            }
        })
        .collect();
    v.sort_by_key(|x| x.arrive);
    v
}

/// Size of each herd, drawn once for the run.
pub fn draw_herd_sizes(m: &DeerModel, rng: &mut Rand) -> Vec<u32> {
    (0..m.herds)
        .map(|_| (1 + rng.poisson((m.herd_size_mean - 1.0).max(0.0))).min(m.herd_size_max))
        .collect()
}

/// The probability that a herd flees at one check.
pub fn flee_probability(m: &DeerModel, scares: u32, deterrent_on: bool) -> f64 {
    let base = if deterrent_on {
        m.flee_probability
    } else {
        m.flee_probability_passing
    };
    let hab = (1.0 - m.habituation_per_scare)
        .powi(scares.min(10_000) as i32)
        .max(m.habituation_floor);
    base * hab
}
