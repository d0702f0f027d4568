//! Box overlap and non-maximum suppression for detector output.
//!
//! Deterministic: equal confidences keep the order they came in. Pure
//! arithmetic on pixel boxes; it knows nothing of models or images.

use super::Detection;

/// Area of a box (x1, y1, x2, y2); zero when degenerate.
pub fn area(b: &[f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

/// Intersection over union of two boxes, 0..1; 0 when either has a
/// coordinate that is not finite.
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    if !a.iter().chain(b).all(|v| v.is_finite()) {
        return 0.0;
    }
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = area(a) + area(b) - inter;
    if union <= 0.0 { 0.0 } else { inter / union }
}

/// Keeps the most confident detection of each group overlapping by more
/// than `iou_threshold`, class by class; the result is sorted by falling
/// confidence. Non-finite boxes or confidences are dropped.
pub fn nms(mut dets: Vec<Detection>, iou_threshold: f64) -> Vec<Detection> {
    dets.retain(|d| d.confidence.is_finite() && d.bbox_px.iter().all(|v| v.is_finite()));
    // Stable: equal confidences keep their input order.
    dets.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    let mut keep: Vec<Detection> = Vec::with_capacity(dets.len().min(300));
    for d in dets {
        if keep
            .iter()
            .all(|k| k.class != d.class || iou(&k.bbox_px, &d.bbox_px) <= iou_threshold)
        {
            keep.push(d);
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(b: [f64; 4], c: f64, class: u32) -> Detection {
        Detection {
            bbox_px: b,
            confidence: c,
            class,
        }
    }

    #[test]
    fn iou_of_known_boxes() {
        assert_eq!(iou(&[0.0, 0.0, 2.0, 2.0], &[0.0, 0.0, 2.0, 2.0]), 1.0);
        assert_eq!(iou(&[0.0, 0.0, 1.0, 1.0], &[2.0, 2.0, 3.0, 3.0]), 0.0);
        assert!((iou(&[0.0, 0.0, 2.0, 2.0], &[1.0, 0.0, 3.0, 2.0]) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(iou(&[0.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0]), 0.0);
        assert_eq!(
            iou(&[f64::NAN, 0.0, 5.0, 10.0], &[0.0, 0.0, 10.0, 10.0]),
            0.0
        );
        assert_eq!(
            iou(&[0.0, 0.0, 10.0, 10.0], &[0.0, 0.0, f64::INFINITY, 10.0]),
            0.0
        );
    }

    #[test]
    fn nms_keeps_the_best_of_each_cluster_per_class() {
        let out = nms(
            vec![
                d([0.0, 0.0, 10.0, 10.0], 0.6, 0),
                d([1.0, 1.0, 11.0, 11.0], 0.9, 0),
                d([1.0, 1.0, 11.0, 11.0], 0.8, 1),
                d([50.0, 50.0, 60.0, 60.0], 0.3, 0),
                d([f64::NAN, 0.0, 1.0, 1.0], 0.99, 0),
            ],
            0.5,
        );
        let conf: Vec<f64> = out.iter().map(|x| x.confidence).collect();
        assert_eq!(conf, vec![0.9, 0.8, 0.3]);
    }
}
