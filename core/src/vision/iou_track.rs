//! A SORT-like tracker in the image: each track predicts its box with a
//! constant pixel velocity, detections are associated greedily by IoU
//! (highest first), a track is confirmed after `confirm_hits` hits and
//! dropped after `max_misses` frames without one. Track ids are never
//! reused.
//!
//! For a camera that holds still (hovering, deterring) this is the paper's
//! temporal filter; while the drone flies, the mission confirms deer on the
//! ground plane instead ([`super::track`]), where a moving camera does not
//! move the deer. Pure: frames come in order, with their detections.

use super::Detection;
use super::nms::iou;
use serde::{Deserialize, Serialize};

/// Tracker settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IouTrackerConfig {
    /// Least IoU between a prediction and a detection to associate them.
    pub min_iou: f64,
    /// Hits before a track is confirmed.
    pub confirm_hits: u32,
    /// Frames without a hit before a track is dropped.
    pub max_misses: u32,
    /// Detections below this confidence are not tracked.
    pub min_confidence: f64,
}

impl Default for IouTrackerConfig {
    /// IoU 0.3, confirmed after 3 hits, dropped after 5 misses, confidence
    /// 0.337 (the paper's F1-optimal threshold).
    fn default() -> Self {
        IouTrackerConfig {
            min_iou: 0.3,
            confirm_hits: 3,
            max_misses: 5,
            min_confidence: 0.337,
        }
    }
}

/// One track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxTrack {
    /// Its id, never reused.
    pub id: u64,
    /// Latest box (the detection's when it was hit this frame, else the
    /// prediction).
    pub bbox_px: [f64; 4],
    /// Box velocity, pixels a frame (x1, y1, x2, y2).
    pub velocity: [f64; 4],
    /// Hits so far.
    pub hits: u32,
    /// Frames since the last hit.
    pub misses: u32,
    /// Confirmed (reached `confirm_hits`).
    pub confirmed: bool,
    /// Latest confidence.
    pub confidence: f64,
}

/// The tracker.
#[derive(Debug, Clone, Default)]
pub struct IouTracker {
    cfg: IouTrackerConfig,
    tracks: Vec<BoxTrack>,
    next_id: u64,
}

impl IouTracker {
    /// An empty tracker.
    pub fn new(cfg: IouTrackerConfig) -> IouTracker {
        IouTracker {
            cfg,
            tracks: Vec::new(),
            next_id: 1,
        }
    }

    /// Live tracks.
    pub fn tracks(&self) -> &[BoxTrack] {
        &self.tracks
    }

    /// Feeds one frame's detections; returns the ids confirmed by it.
    pub fn update(&mut self, dets: &[Detection]) -> Vec<u64> {
        // Predict.
        for t in &mut self.tracks {
            for k in 0..4 {
                t.bbox_px[k] += t.velocity[k];
            }
        }
        let dets: Vec<&Detection> = dets
            .iter()
            .filter(|d| d.confidence >= self.cfg.min_confidence)
            .collect();
        // Greedy association, highest IoU first (ties: track, then
        // detection order).
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate() {
            for (di, d) in dets.iter().enumerate() {
                let o = iou(&t.bbox_px, &d.bbox_px);
                if o >= self.cfg.min_iou {
                    pairs.push((o, ti, di));
                }
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut t_used = vec![false; self.tracks.len()];
        let mut d_used = vec![false; dets.len()];
        let mut confirmed = Vec::new();
        for (_, ti, di) in pairs {
            if t_used[ti] || d_used[di] {
                continue;
            }
            t_used[ti] = true;
            d_used[di] = true;
            let t = &mut self.tracks[ti];
            let d = dets[di];
            for k in 0..4 {
                // Blend the observed motion in (a light alpha filter).
                let predicted_from = t.bbox_px[k] - t.velocity[k];
                t.velocity[k] = 0.5 * t.velocity[k] + 0.5 * (d.bbox_px[k] - predicted_from);
            }
            t.bbox_px = d.bbox_px;
            t.hits += 1;
            t.misses = 0;
            t.confidence = d.confidence;
            if !t.confirmed && t.hits >= self.cfg.confirm_hits {
                t.confirmed = true;
                confirmed.push(t.id);
            }
        }
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if !t_used[ti] {
                t.misses += 1;
            }
        }
        let max = self.cfg.max_misses;
        self.tracks.retain(|t| t.misses <= max);
        for (di, d) in dets.iter().enumerate() {
            if d_used[di] {
                continue;
            }
            let id = self.next_id;
            self.next_id += 1;
            let confirmed_now = self.cfg.confirm_hits <= 1;
            if confirmed_now {
                confirmed.push(id);
            }
            self.tracks.push(BoxTrack {
                id,
                bbox_px: d.bbox_px,
                velocity: [0.0; 4],
                hits: 1,
                misses: 0,
                confirmed: confirmed_now,
                confidence: d.confidence,
            });
        }
        confirmed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(x: f64, c: f64) -> Detection {
        Detection {
            bbox_px: [x, 100.0, x + 30.0, 120.0],
            confidence: c,
            class: 0,
        }
    }

    #[test]
    fn a_moving_deer_is_confirmed_once_and_keeps_its_id() {
        let mut t = IouTracker::new(IouTrackerConfig::default());
        let mut confirmed = Vec::new();
        for k in 0..8 {
            confirmed.extend(t.update(&[d(100.0 + 6.0 * f64::from(k), 0.8)]));
        }
        assert_eq!(confirmed, vec![1]);
        assert_eq!(t.tracks().len(), 1);
        assert_eq!(t.tracks()[0].hits, 8);
        // The velocity has been learnt: about 6 px a frame.
        assert!((t.tracks()[0].velocity[0] - 6.0).abs() < 0.5);
    }

    #[test]
    fn a_single_false_positive_never_confirms_and_ids_are_not_reused() {
        let mut t = IouTracker::new(IouTrackerConfig::default());
        assert!(t.update(&[d(300.0, 0.9)]).is_empty());
        for _ in 0..6 {
            assert!(t.update(&[]).is_empty());
        }
        assert!(t.tracks().is_empty(), "dropped after 5 misses");
        t.update(&[d(300.0, 0.9)]);
        assert_eq!(t.tracks()[0].id, 2);
        // Below the confidence floor: not tracked at all.
        t.update(&[d(10.0, 0.1)]);
        assert_eq!(t.tracks().len(), 1);
    }

    #[test]
    fn a_short_gap_is_bridged_by_the_prediction() {
        let mut t = IouTracker::new(IouTrackerConfig::default());
        for k in 0..3 {
            t.update(&[d(100.0 + 4.0 * f64::from(k), 0.8)]);
        }
        t.update(&[]);
        t.update(&[]);
        t.update(&[d(120.0, 0.8)]);
        assert_eq!(t.tracks().len(), 1);
        assert_eq!(t.tracks()[0].id, 1);
    }
}
