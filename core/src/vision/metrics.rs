//! Detector evaluation, as the paper reports it: precision-recall curves,
//! mAP@0.5 and mAP@0.5:0.95 (COCO's 101-point interpolation), F1 against
//! the confidence threshold and the threshold that maximises it, recall
//! against confidence, and false positives per image.
//!
//! Matching is COCO's: per image, detections in falling confidence each take
//! the unmatched true box they overlap most (IoU at least the threshold); a
//! detection that only overlaps a box marked `ignore` (too small or too
//! hidden to be seen) counts neither way. Pure arithmetic.

use super::Detection;
use super::nms::iou;
use serde::{Deserialize, Serialize};

/// A labelled object in an image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Box in pixels: x1, y1, x2, y2.
    pub bbox_px: [f64; 4],
    /// Not to be counted either way.
    pub ignore: bool,
}

/// One image: its labels and what the detector said.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    /// Labels.
    pub truths: Vec<Truth>,
    /// Detections (any confidence).
    pub detections: Vec<Detection>,
}

/// What became of one detection at one IoU threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Matched this truth.
    True(usize),
    /// Matched nothing.
    False,
    /// Overlapped only an ignored truth.
    Ignored,
}

/// Matches one image's detections at `iou_threshold`: the outcome of each
/// detection, in the order given.
pub fn match_image(img: &Scored, iou_threshold: f64) -> Vec<Outcome> {
    let mut order: Vec<usize> = (0..img.detections.len()).collect();
    order.sort_by(|&a, &b| {
        img.detections[b]
            .confidence
            .total_cmp(&img.detections[a].confidence)
    });
    let mut taken = vec![false; img.truths.len()];
    let mut out = vec![Outcome::False; img.detections.len()];
    for i in order {
        let d = &img.detections[i];
        let mut best: Option<(usize, f64)> = None;
        let mut ignored = false;
        for (k, t) in img.truths.iter().enumerate() {
            let o = iou(&d.bbox_px, &t.bbox_px);
            if o < iou_threshold {
                continue;
            }
            if t.ignore {
                ignored = true;
            } else if !taken[k] && best.is_none_or(|(_, b)| o > b) {
                best = Some((k, o));
            }
        }
        out[i] = match best {
            Some((k, _)) => {
                taken[k] = true;
                Outcome::True(k)
            }
            None if ignored => Outcome::Ignored,
            None => Outcome::False,
        };
    }
    out
}

/// Precision, recall and F1 at every distinct confidence, falling.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// Confidence thresholds, falling.
    pub confidence: Vec<f64>,
    /// Precision of detections at or above each threshold.
    pub precision: Vec<f64>,
    /// Recall at or above each threshold.
    pub recall: Vec<f64>,
    /// F1 at or above each threshold.
    pub f1: Vec<f64>,
}

/// The curve of all images at one IoU threshold, and the count of truths
/// that count.
pub fn curve(images: &[Scored], iou_threshold: f64) -> (Curve, usize) {
    let mut scored: Vec<(f64, bool)> = Vec::new();
    let mut positives = 0;
    for img in images {
        positives += img.truths.iter().filter(|t| !t.ignore).count();
        for (d, o) in img.detections.iter().zip(match_image(img, iou_threshold)) {
            match o {
                Outcome::True(_) => scored.push((d.confidence, true)),
                Outcome::False => scored.push((d.confidence, false)),
                Outcome::Ignored => {}
            }
        }
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut c = Curve::default();
    let (mut tp, mut fp) = (0usize, 0usize);
    for (i, (conf, ok)) in scored.iter().enumerate() {
        if *ok {
            tp += 1;
        } else {
            fp += 1;
        }
        // One point per distinct confidence (ties enter together).
        if i + 1 < scored.len() && scored[i + 1].0 == *conf {
            continue;
        }
        let p = tp as f64 / (tp + fp) as f64;
        let r = if positives == 0 {
            0.0
        } else {
            tp as f64 / positives as f64
        };
        c.confidence.push(*conf);
        c.precision.push(p);
        c.recall.push(r);
        c.f1.push(if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        });
    }
    (c, positives)
}

/// Average precision of a curve: COCO's, precision made monotone and read
/// at 101 recall points.
pub fn average_precision(c: &Curve) -> f64 {
    let n = c.recall.len();
    if n == 0 {
        return 0.0;
    }
    let mut prec = c.precision.clone();
    for i in (0..n.saturating_sub(1)).rev() {
        prec[i] = prec[i].max(prec[i + 1]);
    }
    let mut sum = 0.0;
    for k in 0..=100 {
        let r = k as f64 / 100.0;
        if let Some(i) = c.recall.iter().position(|x| *x >= r) {
            sum += prec[i];
        }
    }
    sum / 101.0
}

/// An evaluation's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Images.
    pub images: usize,
    /// Truths that count.
    pub positives: usize,
    /// mAP at IoU 0.5 (one class: AP).
    pub map50: f64,
    /// mAP averaged over IoU 0.5, 0.55, ..., 0.95.
    pub map50_95: f64,
    /// Best F1 at IoU 0.5.
    pub best_f1: f64,
    /// The confidence threshold that gives it.
    pub best_threshold: f64,
    /// Precision at that threshold.
    pub precision_at_best: f64,
    /// Recall (true-positive rate) at that threshold.
    pub recall_at_best: f64,
    /// False positives per image at that threshold.
    pub false_positives_per_image: f64,
    /// Share of images without deer that have a false positive at that
    /// threshold (image-level false-positive rate).
    pub background_false_positive_rate: f64,
    /// Recall at the lowest confidence given.
    pub max_recall: f64,
    /// The IoU 0.5 curve.
    pub curve50: Curve,
}

/// Evaluates a set of images.
pub fn evaluate(images: &[Scored]) -> Evaluation {
    let (c50, positives) = curve(images, 0.5);
    let map50 = average_precision(&c50);
    let map50_95 = (0..10)
        .map(|k| average_precision(&curve(images, 0.5 + 0.05 * k as f64).0))
        .sum::<f64>()
        / 10.0;
    let best = (0..c50.f1.len()).max_by(|&a, &b| c50.f1[a].total_cmp(&c50.f1[b]).then(b.cmp(&a)));
    let (best_f1, thr, p, r) = best.map_or((0.0, 1.0, 0.0, 0.0), |i| {
        (
            c50.f1[i],
            c50.confidence[i],
            c50.precision[i],
            c50.recall[i],
        )
    });
    let mut fps = 0usize;
    let (mut background, mut background_hit) = (0usize, 0usize);
    for img in images {
        let n = at_threshold(img, thr).false_positives;
        fps += n;
        if img.truths.iter().all(|t| t.ignore) {
            background += 1;
            background_hit += usize::from(n > 0);
        }
    }
    Evaluation {
        images: images.len(),
        positives,
        map50,
        map50_95,
        best_f1,
        best_threshold: thr,
        precision_at_best: p,
        recall_at_best: r,
        false_positives_per_image: fps as f64 / images.len().max(1) as f64,
        background_false_positive_rate: if background == 0 {
            0.0
        } else {
            background_hit as f64 / background as f64
        },
        max_recall: c50.recall.last().copied().unwrap_or(0.0),
        curve50: c50,
    }
}

/// One image at a confidence threshold, matched at IoU 0.5.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AtThreshold {
    /// For each truth, whether a detection at or above the threshold
    /// matches it (ignored truths: `None`).
    pub found: Vec<Option<bool>>,
    /// Detections at or above the threshold that match nothing.
    pub false_positives: usize,
}

/// Keeps the detections at or above `threshold` and matches them. The same
/// as matching everything and reading off the kept ones: matching takes
/// detections in falling confidence, so weaker ones never change it.
pub fn at_threshold(img: &Scored, threshold: f64) -> AtThreshold {
    let mut hit = vec![false; img.truths.len()];
    let mut false_positives = 0;
    for (d, o) in img.detections.iter().zip(match_image(img, 0.5)) {
        if d.confidence.is_nan() || d.confidence < threshold {
            continue;
        }
        match o {
            Outcome::True(k) => hit[k] = true,
            Outcome::False => false_positives += 1,
            Outcome::Ignored => {}
        }
    }
    AtThreshold {
        found: img
            .truths
            .iter()
            .zip(hit)
            .map(|(t, h)| (!t.ignore).then_some(h))
            .collect(),
        false_positives,
    }
}

/// For each image, for each truth: whether a detection at or above
/// `threshold` matches it at IoU 0.5 (ignored truths: `None`).
pub fn found(images: &[Scored], threshold: f64) -> Vec<Vec<Option<bool>>> {
    images
        .iter()
        .map(|img| at_threshold(img, threshold).found)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(b: [f64; 4], c: f64) -> Detection {
        Detection {
            bbox_px: b,
            confidence: c,
            class: 0,
        }
    }

    fn truth(b: [f64; 4]) -> Truth {
        Truth {
            bbox_px: b,
            ignore: false,
        }
    }

    #[test]
    fn perfect_detections_score_one() {
        let imgs = vec![Scored {
            truths: vec![
                truth([0.0, 0.0, 10.0, 10.0]),
                truth([20.0, 20.0, 30.0, 30.0]),
            ],
            detections: vec![
                det([0.0, 0.0, 10.0, 10.0], 0.9),
                det([20.0, 20.0, 30.0, 30.0], 0.8),
            ],
        }];
        let e = evaluate(&imgs);
        assert!((e.map50 - 1.0).abs() < 1e-12 && (e.map50_95 - 1.0).abs() < 1e-12);
        assert!((e.best_f1 - 1.0).abs() < 1e-12);
        assert_eq!(e.best_threshold, 0.8);
        assert_eq!(e.false_positives_per_image, 0.0);
    }

    #[test]
    fn a_confident_false_positive_and_a_miss_cost_what_they_should() {
        // Two truths; detections: FP at 0.95, TP at 0.9, the second truth
        // missed. Precision-recall: (0, 0), (0.5, 0.5).
        let imgs = vec![Scored {
            truths: vec![
                truth([0.0, 0.0, 10.0, 10.0]),
                truth([20.0, 20.0, 30.0, 30.0]),
            ],
            detections: vec![
                det([50.0, 50.0, 60.0, 60.0], 0.95),
                det([0.0, 0.0, 10.0, 10.0], 0.9),
            ],
        }];
        let e = evaluate(&imgs);
        // Recall points 0..0.5 read precision 0.5 (made monotone): 51 of 101.
        assert!((e.map50 - 0.5 * 51.0 / 101.0).abs() < 1e-12, "{}", e.map50);
        assert_eq!(e.max_recall, 0.5);
        assert!((e.best_f1 - 0.5).abs() < 1e-12);
        assert_eq!(e.best_threshold, 0.9);
        assert_eq!(e.false_positives_per_image, 1.0);
    }

    #[test]
    fn ignored_truths_count_neither_way() {
        let imgs = vec![Scored {
            truths: vec![Truth {
                bbox_px: [0.0, 0.0, 4.0, 4.0],
                ignore: true,
            }],
            detections: vec![det([0.0, 0.0, 4.0, 4.0], 0.9)],
        }];
        let e = evaluate(&imgs);
        assert_eq!(e.positives, 0);
        assert_eq!(e.false_positives_per_image, 0.0);
        assert!(e.curve50.confidence.is_empty());
        assert_eq!(found(&imgs, 0.5), vec![vec![None]]);
    }

    #[test]
    fn one_detection_matches_one_truth() {
        let imgs = [Scored {
            truths: vec![truth([0.0, 0.0, 10.0, 10.0])],
            detections: vec![
                det([0.0, 0.0, 10.0, 10.0], 0.9),
                det([0.5, 0.0, 10.5, 10.0], 0.8),
            ],
        }];
        assert_eq!(
            match_image(&imgs[0], 0.5),
            vec![Outcome::True(0), Outcome::False]
        );
    }
}
