//! Sliced inference's arithmetic (after SAHI, "Slicing Aided Hyper
//! Inference" for small objects in aerial images): the overlapping tiles a
//! frame is cut into so that a model sees small deer near its own input
//! scale, and the merge of what the tiles and the whole frame found.
//!
//! Pure arithmetic on pixel rectangles and boxes: it never reads an image
//! or runs a model (the adapter does).

use super::Detection;
use super::nms::{area, iou};
use serde::{Deserialize, Serialize};

/// How a frame is tiled: a model card's `tiling`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tiling {
    /// A tile's side in frame pixels (a tile is resized to the model's
    /// input: equal to it is the model's own scale).
    pub tile_px: u32,
    /// Overlap of neighbouring tiles, a fraction of the side (0..0.9).
    #[serde(default = "default_overlap")]
    pub overlap: f64,
    /// Also run the whole frame, for deer too big for a tile.
    #[serde(default = "default_whole")]
    pub whole_frame: bool,
    /// Two boxes whose intersection covers this much of the smaller one
    /// are one deer (a deer cut by a tile's edge is a part of the box the
    /// next tile sees whole).
    #[serde(default = "default_merge")]
    pub merge_ios: f64,
}

fn default_overlap() -> f64 {
    0.2
}
fn default_whole() -> bool {
    true
}
fn default_merge() -> f64 {
    0.6
}

impl Tiling {
    /// Tiles of `tile_px` with the default overlap, the whole frame and
    /// the default merge.
    pub fn of(tile_px: u32) -> Tiling {
        Tiling {
            tile_px,
            overlap: default_overlap(),
            whole_frame: default_whole(),
            merge_ios: default_merge(),
        }
    }

    /// What is wrong with these settings, if anything.
    pub fn check(&self) -> Result<(), String> {
        if !(32..=8192).contains(&self.tile_px) {
            return Err(format!("tile_px {} is not in 32..=8192", self.tile_px));
        }
        if !(self.overlap.is_finite() && (0.0..=0.9).contains(&self.overlap)) {
            return Err(format!("overlap {} is not in 0..=0.9", self.overlap));
        }
        if !(self.merge_ios.is_finite() && self.merge_ios > 0.0 && self.merge_ios <= 1.0) {
            return Err(format!("merge_ios {} is not in (0, 1]", self.merge_ios));
        }
        Ok(())
    }
}

/// A tile: its left, top, width and height in frame pixels.
pub type Tile = [u32; 4];

/// Start positions along one side of `len` for tiles of `t` stepping by
/// `step`, the last flush with the edge.
fn starts(len: u32, t: u32, step: u32) -> Vec<u32> {
    if len <= t {
        return vec![0];
    }
    let mut v: Vec<u32> = (0..)
        .map(|k| k * step)
        .take_while(|&x| x + t < len)
        .collect();
    v.push(len - t);
    v.dedup();
    v
}

/// The tiles of a `w` x `h` frame, row by row; one tile (the frame) when
/// the frame fits in a tile.
pub fn tile_grid(w: u32, h: u32, t: &Tiling) -> Vec<Tile> {
    let side = t.tile_px;
    let step = ((f64::from(side) * (1.0 - t.overlap)).round() as u32).max(1);
    let (tw, th) = (side.min(w), side.min(h));
    let mut out = Vec::new();
    for y in starts(h, th, step) {
        for x in starts(w, tw, step) {
            out.push([x, y, tw, th]);
        }
    }
    out
}

/// Intersection over the smaller box's area, 0..1; 0 when either box is
/// degenerate or not finite.
pub fn ios(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    if !a.iter().chain(b).all(|v| v.is_finite()) {
        return 0.0;
    }
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let small = area(a).min(area(b));
    if small <= 0.0 { 0.0 } else { w * h / small }
}

/// Merges the detections of every tile and the whole frame (frame
/// pixels): the most confident of each group of one class that overlaps
/// by more than `iou_threshold` or covers more than `merge_ios` of the
/// smaller box survives, grown to the union of the group's boxes above
/// half its confidence, so a deer cut by tile edges comes back whole.
/// Sorted by falling confidence; deterministic.
pub fn merge(mut dets: Vec<Detection>, iou_threshold: f64, merge_ios: f64) -> Vec<Detection> {
    dets.retain(|d| d.confidence.is_finite() && d.bbox_px.iter().all(|v| v.is_finite()));
    dets.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    let mut keep: Vec<Detection> = Vec::with_capacity(dets.len().min(300));
    for d in dets {
        let same = keep.iter_mut().find(|k| {
            k.class == d.class
                && (iou(&k.bbox_px, &d.bbox_px) > iou_threshold
                    || ios(&k.bbox_px, &d.bbox_px) > merge_ios)
        });
        match same {
            Some(k) => {
                if d.confidence >= 0.5 * k.confidence {
                    let (a, b) = (k.bbox_px, d.bbox_px);
                    k.bbox_px = [
                        a[0].min(b[0]),
                        a[1].min(b[1]),
                        a[2].max(b[2]),
                        a[3].max(b[3]),
                    ];
                }
            }
            None => keep.push(d),
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(b: [f64; 4], c: f64) -> Detection {
        Detection {
            bbox_px: b,
            confidence: c,
            class: 0,
        }
    }

    #[test]
    fn tiles_cover_the_frame_with_the_overlap_asked_for() {
        let t = Tiling::of(384);
        let g = tile_grid(960, 960, &t);
        // Steps of 307 px: 0, 307 and the last flush at 576.
        let xs: Vec<u32> = g.iter().take(3).map(|t| t[0]).collect();
        assert_eq!(xs, vec![0, 307, 576]);
        assert_eq!(g.len(), 9);
        assert!(g.iter().all(|t| t[2] == 384 && t[3] == 384));
        // Every pixel is in some tile.
        for p in [0, 383, 384, 700, 959] {
            assert!(g.iter().any(|t| t[0] <= p && p < t[0] + t[2]), "x {p}");
            assert!(g.iter().any(|t| t[1] <= p && p < t[1] + t[3]), "y {p}");
        }
        // A frame smaller than a tile is one tile, itself.
        assert_eq!(tile_grid(300, 200, &t), vec![[0, 0, 300, 200]]);
        // A wide frame: tiles along it, one row.
        let g = tile_grid(1000, 384, &t);
        assert_eq!(g.iter().map(|t| t[1]).max(), Some(0));
        assert_eq!(g.last().map(|t| t[0] + t[2]), Some(1000));
    }

    #[test]
    fn bad_settings_are_named() {
        let mut t = Tiling::of(16);
        assert!(t.check().expect_err("small").contains("tile_px 16"));
        t.tile_px = 384;
        t.overlap = 0.95;
        assert!(t.check().expect_err("overlap").contains("overlap 0.95"));
        t.overlap = 0.2;
        t.merge_ios = 0.0;
        assert!(t.check().expect_err("merge").contains("merge_ios 0"));
        t.merge_ios = 0.6;
        assert!(t.check().is_ok());
    }

    #[test]
    fn a_deer_cut_by_a_tile_edge_comes_back_whole_and_neighbours_stay_apart() {
        // The whole deer from one tile, its left part from the next.
        let whole = d([100.0, 100.0, 140.0, 120.0], 0.9);
        let part = d([100.0, 100.0, 115.0, 120.0], 0.7);
        let m = merge(vec![part, whole], 0.7, 0.6);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].bbox_px, [100.0, 100.0, 140.0, 120.0]);
        assert_eq!(m[0].confidence, 0.9);
        // Two deer side by side, touching: two.
        let a = d([0.0, 0.0, 20.0, 10.0], 0.8);
        let b = d([19.0, 0.0, 40.0, 10.0], 0.8);
        assert_eq!(merge(vec![a, b], 0.7, 0.6).len(), 2);
        // A weak part does not stretch a strong box.
        let weak = d([90.0, 100.0, 120.0, 120.0], 0.3);
        let m = merge(vec![whole, weak], 0.7, 0.6);
        assert_eq!(m[0].bbox_px, whole.bbox_px);
        assert_eq!(ios(&[0.0; 4], &[0.0, 0.0, 1.0, 1.0]), 0.0);
    }
}
