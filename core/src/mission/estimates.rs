//! Energy and time estimates: what a leg, the safe path home, a landing and
//! the contingency cost, and which sub-area a point is in. Pure reads of
//! the plan, the energy model and the drone's state; it never decides.

use super::*;

impl<P: Policy> Mission<P> {
    /// Energy of climbing `h_m` at the climb rate (hover power), kJ.
    pub(super) fn climb_kj(&self, h_m: f64) -> f64 {
        self.cfg.hover_kw * h_m / self.cfg.climb_mps
    }

    /// Energy of descending `h_m` at the descent rate (hover power), kJ.
    pub(super) fn descent_kj(&self, h_m: f64) -> f64 {
        self.cfg.hover_kw * h_m / self.cfg.descent_mps
    }

    pub(super) fn landing_kj(&self) -> f64 {
        self.descent_kj(self.a.altitude_m)
    }

    pub(super) fn contingency_kj(&self) -> f64 {
        // One hover contingency and one worst-case turn.
        self.cfg.hover_kw * self.cfg.contingency_hover_s + self.a.energy.turn_kj(180.0)
    }

    /// Energy of flying `pts` from the current point (turn there included
    /// when the incoming heading is known).
    pub(super) fn route_kj(&self, pts: &[DVec2]) -> f64 {
        let mut path = Vec::with_capacity(pts.len() + 2);
        if let Some(c) = self.came_from {
            path.push(c);
        }
        path.push(self.at);
        path.extend_from_slice(pts);
        let mut e = path_cost(&self.a.energy, &path).energy_kj;
        if let Some(c) = self.came_from {
            e -= self.a.energy.segment_kj(c.distance(self.at));
        }
        e
    }

    pub(super) fn route_len(&self, pts: &[DVec2]) -> f64 {
        let mut prev = self.at;
        let mut l = 0.0;
        for p in pts {
            l += prev.distance(*p);
            prev = *p;
        }
        l
    }

    /// The safe path from `a` to `b` (memoised: tour points, the station and
    /// deterrence points repeat all season).
    pub(super) fn safe_path(&self, a: DVec2, b: DVec2) -> Option<Vec<DVec2>> {
        let key = [a.x.to_bits(), a.y.to_bits(), b.x.to_bits(), b.y.to_bits()];
        if let Some(p) = self.paths.borrow().get(&key) {
            return p.clone();
        }
        let p = self.routes.path_between(a, b);
        let mut cache = self.paths.borrow_mut();
        if cache.len() > 50_000 {
            cache.clear();
        }
        cache.insert(key, p.clone());
        p
    }

    /// Energy from `p` home along the safe path, landing included, with an
    /// unknown heading at `p` (a worst-case turn there).
    pub(super) fn home_from(&self, p: DVec2) -> Option<f64> {
        let path = self.safe_path(p, self.a.station_m)?;
        let mut full = vec![p];
        full.extend(path);
        Some(
            path_cost(&self.a.energy, &full).energy_kj
                + self.a.energy.turn_kj(180.0)
                + self.landing_kj(),
        )
    }

    pub(super) fn home_time_s(&self, p: DVec2) -> f64 {
        let len = match self.safe_path(p, self.a.station_m) {
            Some(path) => {
                let mut prev = p;
                path.iter()
                    .map(|q| {
                        let d = prev.distance(*q);
                        prev = *q;
                        d
                    })
                    .sum()
            }
            None => 0.0,
        };
        len / self.cfg.cruise_speed_mps + self.a.altitude_m / self.cfg.descent_mps
    }

    /// The goal point of patrol index `k` (n: the station).
    pub(super) fn goal(&self, k: usize) -> DVec2 {
        self.a.tour_m.get(k).copied().unwrap_or(self.a.station_m)
    }

    pub(super) fn home_kj_of_goal(&self, k: usize) -> f64 {
        match self.home_kj.get(k) {
            Some(e) => *e,
            None => self.landing_kj(),
        }
    }

    /// Whether a point is in this drone's sub-area.
    pub(super) fn owns(&self, p: DVec2) -> bool {
        if self.a.others_m.is_empty() {
            return true;
        }
        let mine = self
            .a
            .tour_m
            .iter()
            .map(|q| q.distance_squared(p))
            .fold(f64::INFINITY, f64::min);
        let theirs = self
            .a
            .others_m
            .iter()
            .map(|q| q.distance_squared(p))
            .fold(f64::INFINITY, f64::min);
        mine <= theirs
    }
}
