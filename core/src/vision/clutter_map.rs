//! Places the detector keeps taking for deer: learned from deterrence
//! flights that found nothing there, so that the drone stops flying at the
//! same stump, rock or bale pass after pass (a radar's clutter map).
//!
//! A strike is a deterrence flight whose track never left the place it was
//! confirmed at and was lost once the drone came (a deer flees, and its
//! track moves with it; a stump stays put until the camera passes it). A
//! place with `learn_after` strikes is known clutter: a track confirmed
//! there is not chased. A track that moves off the place is no longer at
//! it, so a deer walking across a known place is still chased once it has
//! left it. Pure: no I/O, no clock; the mission gives the time.

use crate::time::Timestamp;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// How places are learned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClutterMapConfig {
    /// Strikes at a place before it is known clutter; 0 turns the map off
    /// (assumed: one strike may be a deer the detector lost).
    pub learn_after: u32,
    /// How near a track must stay to count as at a place, metres (a few
    /// GPS and box errors; a deer that flees goes farther).
    pub radius_m: f64,
    /// Places kept at most; the one struck longest ago goes first.
    pub max_places: usize,
}

impl Default for ClutterMapConfig {
    fn default() -> Self {
        ClutterMapConfig {
            learn_after: 2,
            radius_m: 4.0,
            max_places: 256,
        }
    }
}

/// One place.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Place {
    /// Where, local metres (the mean of its strikes).
    pub at_m: DVec2,
    /// Deterrence flights that found nothing there.
    pub strikes: u32,
    /// The latest of them.
    pub last: Timestamp,
}

/// The map.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClutterMap {
    cfg: ClutterMapConfig,
    places: Vec<Place>,
}

impl ClutterMap {
    /// An empty map.
    pub fn new(cfg: ClutterMapConfig) -> ClutterMap {
        ClutterMap {
            cfg,
            places: Vec::new(),
        }
    }

    /// A map of `places` learned before (the newest `max_places` of them,
    /// those with a bad position or no strikes left out).
    pub fn with_places(cfg: ClutterMapConfig, mut places: Vec<Place>) -> ClutterMap {
        places.retain(|p| p.at_m.is_finite() && p.strikes > 0);
        places.sort_by_key(|p| std::cmp::Reverse(p.last));
        places.truncate(cfg.max_places);
        ClutterMap { cfg, places }
    }

    /// Its settings.
    pub fn config(&self) -> ClutterMapConfig {
        self.cfg
    }

    /// Every place, known clutter or not yet.
    pub fn places(&self) -> &[Place] {
        &self.places
    }

    fn nearest(&self, p: DVec2) -> Option<usize> {
        let r2 = self.cfg.radius_m * self.cfg.radius_m;
        self.places
            .iter()
            .enumerate()
            .map(|(k, q)| (k, q.at_m.distance_squared(p)))
            .filter(|(_, d2)| *d2 <= r2)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }

    /// Whether `p` is at a place known to be clutter.
    pub fn is_clutter(&self, p: DVec2) -> bool {
        self.cfg.learn_after > 0
            && self
                .nearest(p)
                .is_some_and(|k| self.places[k].strikes >= self.cfg.learn_after)
    }

    /// Whether a track confirmed at `from` and last seen at `last` stayed
    /// at one place.
    pub fn stayed(&self, from: DVec2, last: DVec2) -> bool {
        from.distance(last) <= self.cfg.radius_m
    }

    /// A deterrence flight found nothing at `p`: its place's strikes (the
    /// place made if new). Nothing is learned with the map off (0).
    pub fn strike(&mut self, p: DVec2, now: Timestamp) -> u32 {
        if self.cfg.learn_after == 0 {
            return 0;
        }
        match self.nearest(p) {
            Some(k) => {
                let q = &mut self.places[k];
                q.strikes = q.strikes.saturating_add(1);
                q.at_m += (p - q.at_m) / f64::from(q.strikes);
                q.last = now;
                q.strikes
            }
            None => {
                if self.places.len() >= self.cfg.max_places
                    && let Some(k) = (0..self.places.len()).min_by_key(|&k| self.places[k].last)
                {
                    self.places.swap_remove(k);
                }
                self.places.push(Place {
                    at_m: p,
                    strikes: 1,
                    last: now,
                });
                1
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_place_is_known_after_its_strikes_and_only_there() {
        let mut m = ClutterMap::new(ClutterMapConfig::default());
        let stump = DVec2::new(40.0, 12.0);
        assert!(!m.is_clutter(stump));
        assert_eq!(m.strike(stump, Timestamp(1)), 1);
        assert!(!m.is_clutter(stump), "one strike may be a lost deer");
        assert_eq!(m.strike(stump + DVec2::new(1.5, -1.0), Timestamp(2)), 2);
        assert!(m.is_clutter(stump));
        assert!(m.is_clutter(stump + DVec2::new(0.0, 3.0)));
        assert!(!m.is_clutter(stump + DVec2::new(0.0, 6.0)));
        assert_eq!(m.places().len(), 1);
        // Far off: a place of its own.
        assert_eq!(m.strike(DVec2::new(100.0, 0.0), Timestamp(3)), 1);
        assert_eq!(m.places().len(), 2);
    }

    #[test]
    fn places_learned_before_are_kept_the_newest_first() {
        let cfg = ClutterMapConfig {
            max_places: 2,
            ..ClutterMapConfig::default()
        };
        let place = |x: f64, strikes: u32, t: i64| Place {
            at_m: DVec2::new(x, 0.0),
            strikes,
            last: Timestamp(t),
        };
        let m = ClutterMap::with_places(
            cfg,
            vec![
                place(0.0, 3, 1),
                place(f64::NAN, 3, 9),
                place(50.0, 2, 3),
                place(75.0, 0, 8),
                place(100.0, 1, 2),
            ],
        );
        let xs: Vec<f64> = m.places().iter().map(|q| q.at_m.x).collect();
        assert_eq!(xs, vec![50.0, 100.0]);
        assert!(m.is_clutter(DVec2::new(50.0, 1.0)));
        assert!(!m.is_clutter(DVec2::new(100.0, 0.0)));
    }

    #[test]
    fn a_track_that_moved_did_not_stay() {
        let m = ClutterMap::new(ClutterMapConfig::default());
        let p = DVec2::new(10.0, 10.0);
        assert!(m.stayed(p, p + DVec2::new(2.0, 2.0)));
        assert!(!m.stayed(p, p + DVec2::new(10.0, 0.0)));
    }

    #[test]
    fn off_learns_nothing_and_the_oldest_place_goes_first() {
        let mut off = ClutterMap::new(ClutterMapConfig {
            learn_after: 0,
            ..ClutterMapConfig::default()
        });
        let p = DVec2::new(5.0, 5.0);
        for t in 0..5 {
            assert_eq!(off.strike(p, Timestamp(t)), 0);
        }
        assert!(!off.is_clutter(p) && off.places().is_empty());

        let mut m = ClutterMap::new(ClutterMapConfig {
            max_places: 2,
            ..ClutterMapConfig::default()
        });
        m.strike(DVec2::new(0.0, 0.0), Timestamp(1));
        m.strike(DVec2::new(50.0, 0.0), Timestamp(2));
        m.strike(DVec2::new(100.0, 0.0), Timestamp(3));
        let xs: Vec<f64> = m.places().iter().map(|q| q.at_m.x).collect();
        assert_eq!(xs.len(), 2);
        assert!(!xs.contains(&0.0), "{xs:?}");
    }
}
