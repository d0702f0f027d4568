//! A minimal multi-target tracker on the ground plane.
//!
//! Each frame's sightings are associated greedily, nearest first, with the
//! live tracks within a gate; a track is confirmed once it has N hits in its
//! last M frames, and dropped when unseen for longer than its maximum age.
//! Track ids are never reused. The mission confirms deer with it while the
//! drone flies; [`super::iou_track`] tracks boxes in the image while the
//! camera holds still.

use super::Sighting;
use crate::time::{Duration, Timestamp};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A track's id: unique for the life of a tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TrackId(pub u64);

/// Tracker parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Largest distance between a track and a sighting of it, metres.
    pub gate_m: f64,
    /// Hits needed to confirm (N).
    pub confirm_hits: u32,
    /// ... within this many latest frames (M, at most 32).
    pub window_frames: u32,
    /// Drop a track unseen for this long, seconds.
    pub max_age_s: f64,
}

impl Default for TrackerConfig {
    /// 3 hits in 5 frames, 10 m gate, 4 s (assumed).
    fn default() -> Self {
        TrackerConfig {
            gate_m: 10.0,
            confirm_hits: 3,
            window_frames: 5,
            max_age_s: 4.0,
        }
    }
}

/// A tracked object on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// Id.
    pub id: TrackId,
    /// Latest position, local metres.
    pub position_m: DVec2,
    /// When last seen.
    pub last_seen: Timestamp,
    /// Hit history, newest frame in bit 0.
    pub history: u32,
    /// Total hits.
    pub hits: u32,
    /// Sum of the hits' confidences.
    pub confidence_sum: f64,
    /// Whether it has been confirmed.
    pub confirmed: bool,
}

impl Track {
    /// Mean confidence of its hits.
    pub fn confidence(&self) -> f64 {
        if self.hits == 0 {
            0.0
        } else {
            self.confidence_sum / f64::from(self.hits)
        }
    }
}

/// The tracker.
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackerConfig,
    tracks: Vec<Track>,
    next_id: u64,
}

impl Tracker {
    /// An empty tracker.
    pub fn new(cfg: TrackerConfig) -> Self {
        Tracker {
            cfg,
            tracks: Vec::new(),
            next_id: 1,
        }
    }

    /// Live tracks.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// A live track by id.
    pub fn get(&self, id: TrackId) -> Option<&Track> {
        self.tracks.iter().find(|t| t.id == id)
    }

    /// Drop tracks unseen for longer than the maximum age.
    pub fn expire(&mut self, now: Timestamp) {
        let max_age = Duration::from_secs_f64(self.cfg.max_age_s);
        self.tracks.retain(|t| now.since(t.last_seen) <= max_age);
    }

    /// One frame's sightings; returns the tracks confirmed by this frame.
    pub fn update(&mut self, now: Timestamp, sightings: &[Sighting]) -> Vec<TrackId> {
        self.expire(now);
        for t in &mut self.tracks {
            t.history <<= 1;
        }
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate() {
            for (si, s) in sightings.iter().enumerate() {
                let d = t.position_m.distance(s.ground_m);
                if d <= self.cfg.gate_m {
                    pairs.push((d, ti, si));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut track_used = vec![false; self.tracks.len()];
        let mut sighting_used = vec![false; sightings.len()];
        for (_, ti, si) in pairs {
            if track_used[ti] || sighting_used[si] {
                continue;
            }
            track_used[ti] = true;
            sighting_used[si] = true;
            let t = &mut self.tracks[ti];
            let s = &sightings[si];
            t.position_m = s.ground_m;
            t.last_seen = now;
            t.history |= 1;
            t.hits += 1;
            t.confidence_sum += s.confidence;
        }
        for (si, s) in sightings.iter().enumerate() {
            if !sighting_used[si] {
                self.tracks.push(Track {
                    id: TrackId(self.next_id),
                    position_m: s.ground_m,
                    last_seen: now,
                    history: 1,
                    hits: 1,
                    confidence_sum: s.confidence,
                    confirmed: false,
                });
                self.next_id += 1;
            }
        }
        let window = self.cfg.window_frames.clamp(1, 32);
        let mask = if window == 32 {
            u32::MAX
        } else {
            (1u32 << window) - 1
        };
        let mut confirmed = Vec::new();
        for t in &mut self.tracks {
            if !t.confirmed && (t.history & mask).count_ones() >= self.cfg.confirm_hits {
                t.confirmed = true;
                confirmed.push(t.id);
            }
        }
        confirmed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: f64, y: f64) -> Sighting {
        Sighting {
            ground_m: DVec2::new(x, y),
            range_m: 20.0,
            confidence: 0.7,
        }
    }

    fn at(sec: f64) -> Timestamp {
        Timestamp(0) + Duration::from_secs_f64(sec)
    }

    #[test]
    fn confirms_after_n_hits_in_m_frames_and_never_reuses_ids() {
        let mut tr = Tracker::new(TrackerConfig::default());
        assert!(tr.update(at(0.0), &[s(10.0, 10.0)]).is_empty());
        assert!(tr.update(at(0.25), &[]).is_empty());
        assert!(tr.update(at(0.5), &[s(11.0, 10.0)]).is_empty());
        let c = tr.update(at(0.75), &[s(12.0, 10.5)]);
        assert_eq!(c, vec![TrackId(1)]);
        // Confirmed once only.
        assert!(tr.update(at(1.0), &[s(12.5, 10.5)]).is_empty());
        // Unseen past the maximum age: dropped; a new sighting is a new id.
        tr.update(at(10.0), &[s(12.0, 10.0)]);
        assert_eq!(tr.tracks().len(), 1);
        assert_eq!(tr.tracks()[0].id, TrackId(2));
    }

    #[test]
    fn a_single_false_positive_never_confirms() {
        let mut tr = Tracker::new(TrackerConfig::default());
        let mut confirmed = 0;
        for k in 0..40 {
            // A false positive at a different place every frame.
            let x = (k * 37 % 200) as f64;
            confirmed += tr
                .update(at(k as f64 * 0.25), &[s(x, (k * 53 % 150) as f64)])
                .len();
        }
        assert_eq!(confirmed, 0);
    }
}
