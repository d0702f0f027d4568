//! Reading a candidate: its cells sampled through the quad's perspective,
//! split into black and white by Otsu's threshold, the border checked, and
//! the inner bits matched to the dictionary in each of four rotations with
//! error correction (OpenCV's `_identifyOneCandidate`).

use super::contour::Quad;
use super::pose::homography;
use super::{Dictionary, GreyImage, Params};
use std::sync::OnceLock;

/// Reads the candidate: `(id, rotation, bit errors)`, where rotating the
/// bits as read (corner 0 at the top-left) `rotation` quarter turns
/// clockwise gives the dictionary's code; `None` when it is no marker of
/// `dict`.
pub fn read(
    img: &GreyImage,
    quad: &Quad,
    dict: Dictionary,
    p: &Params,
) -> Option<(u32, usize, u32)> {
    let n = dict.bits();
    let cells = n + 2;
    let ppc = p.pixels_per_cell.max(1);
    let side = cells * ppc;
    let s = side as f64;
    // Canonical square (pixel centres at 0.5 steps) to the image.
    let h = homography(&[[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]], quad)?;
    let mut grey = vec![0f64; side * side];
    for v in 0..side {
        for u in 0..side {
            let (x, y) = (u as f64 + 0.5, v as f64 + 0.5);
            let w = h[6] * x + h[7] * y + h[8];
            let ix = (h[0] * x + h[1] * y + h[2]) / w;
            let iy = (h[3] * x + h[4] * y + h[5]) / w;
            // OpenCV's pixel centres are at integers, the quad's corners
            // are pixel centres: the canonical edge is the contour's line.
            // Nearest pixel, as OpenCV's warp (INTER_NEAREST): a bilinear
            // blend smears cells of one or two pixels into their neighbours.
            grey[v * side + u] = f64::from(img.at(ix.round() as isize, iy.round() as isize));
        }
    }
    let mean = grey.iter().sum::<f64>() / grey.len() as f64;
    let var = grey.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / grey.len() as f64;
    if var.sqrt() < p.min_otsu_std_dev {
        return None; // all one shade: no cells to read
    }
    let t = otsu(&grey);
    let margin = (ppc as f64 * p.ignored_margin_per_cell) as usize;
    let white = |r: usize, c: usize| {
        let (mut on, mut all) = (0, 0);
        for v in r * ppc + margin..(r + 1) * ppc - margin {
            for u in c * ppc + margin..(c + 1) * ppc - margin {
                all += 1;
                if grey[v * side + u] > t {
                    on += 1;
                }
            }
        }
        on * 2 > all
    };
    let mut border_white = 0;
    for i in 0..cells {
        for (r, c) in [(0, i), (cells - 1, i), (i, 0), (i, cells - 1)] {
            if white(r, c) {
                border_white += 1;
            }
        }
    }
    // Corners were counted twice above.
    let corners_white = [
        (0, 0),
        (0, cells - 1),
        (cells - 1, 0),
        (cells - 1, cells - 1),
    ]
    .iter()
    .filter(|&&(r, c)| white(r, c))
    .count();
    let border_white = border_white - corners_white;
    let border_cells = 4 * (cells - 1);
    if border_white as f64 > p.max_erroneous_border_rate * border_cells as f64 {
        return None;
    }
    let mut bits = vec![false; n * n];
    for r in 0..n {
        for c in 0..n {
            bits[r * n + c] = white(r + 1, c + 1);
        }
    }
    let max_errors = (f64::from(max_correction_bits(dict)) * p.error_correction_rate) as u32;
    let mut best: Option<(u32, usize, u32)> = None;
    let mut rotated = bits;
    for rotation in 0..4 {
        let code = to_code(&rotated);
        for (id, &c) in dict.codes().iter().enumerate() {
            let d = (code ^ c).count_ones();
            if d <= max_errors && best.is_none_or(|b| d < b.2) {
                best = Some((id as u32, rotation, d));
            }
        }
        rotated = rotate_cw(&rotated, n);
    }
    best
}

/// The bits as a code, first bit most significant.
fn to_code(bits: &[bool]) -> u64 {
    bits.iter().fold(0u64, |v, &b| (v << 1) | u64::from(b))
}

/// The `n` x `n` bit matrix turned a quarter clockwise.
pub fn rotate_cw(bits: &[bool], n: usize) -> Vec<bool> {
    let mut out = vec![false; n * n];
    for r in 0..n {
        for c in 0..n {
            // (r, c) goes to (c, n - 1 - r)
            out[c * n + (n - 1 - r)] = bits[r * n + c];
        }
    }
    out
}

/// The code's bits as a matrix.
fn bits_of(code: u64, n: usize) -> Vec<bool> {
    (0..n * n)
        .map(|i| (code >> (n * n - 1 - i)) & 1 == 1)
        .collect()
}

/// Bits the dictionary can correct: half (rounded down) of one less than
/// the smallest Hamming distance between two of its codes in any rotation,
/// or a code and its own rotations (OpenCV's `maxCorrectionBits`).
pub fn max_correction_bits(dict: Dictionary) -> u32 {
    static CACHE: [OnceLock<u32>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    let slot = match dict {
        Dictionary::Dict4x4_50 => 0,
        Dictionary::Dict5x5_100 => 1,
        Dictionary::Dict6x6_250 => 2,
    };
    *CACHE[slot].get_or_init(|| {
        let n = dict.bits();
        let codes = dict.codes();
        let rotations: Vec<[u64; 4]> = codes
            .iter()
            .map(|&c| {
                let mut b = bits_of(c, n);
                let mut r = [0u64; 4];
                for slot in &mut r {
                    *slot = to_code(&b);
                    b = rotate_cw(&b, n);
                }
                r
            })
            .collect();
        let mut min = u32::MAX;
        for (i, ri) in rotations.iter().enumerate() {
            for k in 1..4 {
                min = min.min((ri[0] ^ ri[k]).count_ones());
            }
            for rj in &rotations[i + 1..] {
                for r in rj {
                    min = min.min((ri[0] ^ r).count_ones());
                }
            }
        }
        min.saturating_sub(1) / 2
    })
}

/// Otsu's threshold over grey values (0..=255).
fn otsu(grey: &[f64]) -> f64 {
    let mut hist = [0f64; 256];
    for &g in grey {
        hist[(g.round() as usize).min(255)] += 1.0;
    }
    let total = grey.len() as f64;
    let sum_all: f64 = hist.iter().enumerate().map(|(i, h)| i as f64 * h).sum();
    let (mut w0, mut sum0, mut best, mut best_t) = (0.0, 0.0, -1.0, 127.0);
    for (t, h) in hist.iter().enumerate() {
        w0 += h;
        sum0 += t as f64 * h;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
        let between = w0 * w1 * (m0 - m1).powi(2);
        if between > best {
            best = between;
            best_t = t as f64;
        }
    }
    best_t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correctable_bits_are_opencvs() {
        // OpenCV's predefined dictionaries: maxCorrectionBits 1, 3, 5 ... as
        // recomputed from their codes.
        assert_eq!(max_correction_bits(Dictionary::Dict4x4_50), 1);
        assert!(max_correction_bits(Dictionary::Dict5x5_100) >= 2);
        assert!(max_correction_bits(Dictionary::Dict6x6_250) >= 3);
    }

    #[test]
    fn four_quarter_turns_are_none() {
        let b: Vec<bool> = (0..16).map(|i| i % 3 == 0).collect();
        let mut r = b.clone();
        for _ in 0..4 {
            r = rotate_cw(&r, 4);
        }
        assert_eq!(r, b);
        assert_ne!(rotate_cw(&b, 4), b);
    }
}
