//! Candidate quadrilaterals: the outer contours of the dark regions of each
//! adaptive threshold, simplified by Douglas-Peucker, kept when they are
//! convex quads of a plausible size away from the image's edge (OpenCV's
//! `_findMarkerContours`), their corners ordered clockwise as seen in the
//! image.

use super::threshold::{Integral, dark_mask};
use super::{GreyImage, Params};

/// A candidate's four corners, pixels.
pub type Quad = [[f64; 2]; 4];

/// The 8 neighbours, clockwise as seen in the image (y down), from east.
const DIRS: [(isize, isize); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// Every candidate quad of every threshold window.
pub fn candidates(img: &GreyImage, p: &Params) -> Vec<Quad> {
    let integral = Integral::new(img);
    let longest = img.width.max(img.height) as f64;
    let (min_len, max_len) = (
        p.min_perimeter_rate * longest,
        p.max_perimeter_rate * longest,
    );
    let mut out = Vec::new();
    let mut win = p.window_min.max(3) | 1;
    while win <= p.window_max.max(3) {
        let mask = dark_mask(img, &integral, win, p.threshold_c);
        for contour in outer_contours(&mask, img.width, img.height, min_len, max_len) {
            if let Some(q) = quad_of(&contour, img, p) {
                out.push(q);
            }
        }
        win += p.window_step.max(1);
    }
    out
}

/// The outer contour of every 8-connected dark region whose bounding box
/// could hold a contour of `min_len..=max_len` points, traced clockwise.
/// Regions are found as runs of dark pixels joined row to row (union-find
/// over runs, not pixels); tracing then needs only the mask, since every
/// dark pixel next to a region is in it.
pub fn outer_contours(
    mask: &[u8],
    w: usize,
    h: usize,
    min_len: f64,
    max_len: f64,
) -> Vec<Vec<[isize; 2]>> {
    // Runs [x0, x1) of dark pixels, row by row, and each region's bounding
    // box, kept at its root (merged as regions join, so no pass over the
    // runs is needed afterwards).
    let mut runs: Vec<[u32; 3]> = Vec::with_capacity(w * h / 16); // y, x0, x1
    let mut parent: Vec<u32> = Vec::with_capacity(w * h / 16);
    let mut bbox: Vec<[u32; 4]> = Vec::with_capacity(w * h / 16); // x0, y0, x1, y1
    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            parent[a as usize] = parent[parent[a as usize] as usize];
            a = parent[a as usize];
        }
        a
    }
    let mut prev = 0..0; // the previous row's runs
    for y in 0..h {
        let row = &mask[y * w..(y + 1) * w];
        let start = runs.len();
        let mut x = 0;
        loop {
            let x0 = next(row, x, 1);
            if x0 >= w {
                break;
            }
            x = next(row, x0, 0);
            let (yy, a, b) = (y as u32, x0 as u32, x as u32);
            runs.push([yy, a, b]);
            parent.push((runs.len() - 1) as u32);
            bbox.push([a, yy, b - 1, yy]);
        }
        // Join with the previous row's runs that touch, diagonals included.
        let mut j = prev.start;
        for i in start..runs.len() {
            let [_, a0, a1] = runs[i];
            while j < prev.end && runs[j][2] < a0 {
                j += 1;
            }
            let mut k = j;
            while k < prev.end && runs[k][1] <= a1 {
                let (ri, rk) = (find(&mut parent, i as u32), find(&mut parent, k as u32));
                if ri != rk {
                    // The root is the region's first run in raster order.
                    let (lo, hi) = (ri.min(rk) as usize, ri.max(rk) as usize);
                    parent[hi] = lo as u32;
                    let (a, b) = (bbox[lo], bbox[hi]);
                    bbox[lo] = [
                        a[0].min(b[0]),
                        a[1].min(b[1]),
                        a[2].max(b[2]),
                        a[3].max(b[3]),
                    ];
                }
                k += 1;
            }
        }
        prev = start..runs.len();
    }
    let n = runs.len();
    // The mask with a border of light pixels, so tracing needs no bounds
    // checks: a neighbour is one index offset away.
    let pw = w + 2;
    let mut padded = vec![0u8; pw * (h + 2)];
    for y in 0..h {
        padded[(y + 1) * pw + 1..(y + 1) * pw + 1 + w].copy_from_slice(&mask[y * w..(y + 1) * w]);
    }
    let mut out = Vec::new();
    for r in 0..n {
        if parent[r] as usize != r {
            continue;
        }
        let b = bbox[r];
        let box_len = 2.0 * f64::from((b[2] - b[0]) + (b[3] - b[1]));
        // The outer contour of a convex region has between half its box's
        // perimeter (a square turned 45 degrees) and the whole of it (one
        // along the axes) in pixels: too small or too large a box cannot
        // give a quad of a length kept.
        if box_len < min_len || box_len * 0.5 > max_len {
            continue;
        }
        let s = [runs[r][1] as isize, runs[r][0] as isize];
        let contour = trace(
            &padded,
            pw,
            s,
            (max_len * 2.0) as usize + 8,
            box_len as usize,
        );
        let len = contour.len() as f64;
        if len >= min_len && len <= max_len {
            out.push(contour);
        }
    }
    out
}

/// The first pixel at or after `x` of `row` (a mask of 0 and 1 bytes)
/// whose value is `want`, or the row's length: eight pixels at a time,
/// since runs of either kind are often longer than a pixel or two.
fn next(row: &[u8], mut x: usize, want: u8) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    // Bytes equal to `want` become non-zero.
    let flip = if want == 1 { 0 } else { ONES };
    while x + 8 <= row.len() {
        let mut b = [0u8; 8];
        b.copy_from_slice(&row[x..x + 8]);
        let v = u64::from_le_bytes(b) ^ flip;
        if v != 0 {
            return x + (v.trailing_zeros() / 8) as usize;
        }
        x += 8;
    }
    while x < row.len() && row[x] != want {
        x += 1;
    }
    x
}

/// Moore-neighbour tracing of the region of `padded` (the mask with a
/// light border, `pw` wide) from `s`, its first pixel in raster order (so
/// its west neighbour is outside), clockwise as seen in the image; stops
/// when the first move repeats (Jacob's criterion) or after `cap` pixels
/// (`expect` sizes the first allocation).
fn trace(padded: &[u8], pw: usize, s: [isize; 2], cap: usize, expect: usize) -> Vec<[isize; 2]> {
    // Index of (x, y) in the padded mask, and of each neighbour from it.
    let at = |p: [isize; 2]| (p[1] + 1) as usize * pw + (p[0] + 1) as usize;
    let step: [isize; 8] = DIRS.map(|(dx, dy)| dy * pw as isize + dx);
    let dir_of = |dx: isize, dy: isize| DIRS.iter().position(|&d| d == (dx, dy)).unwrap_or(0);
    // After a move in direction d, the search starts at the last outside
    // pixel looked at, as seen from the new pixel: a function of d alone.
    let resume: [usize; 8] = std::array::from_fn(|d| {
        let back = DIRS[(d + 7) % 8];
        dir_of(back.0 - DIRS[d].0, back.1 - DIRS[d].1)
    });
    let mut contour = Vec::with_capacity(expect.min(cap) + 1);
    contour.push(s);
    let (mut c, mut start_dir, mut first_move) = (s, 4usize, None);
    let mut ci = at(s);
    // A single pixel has no neighbour to move to.
    while let Some(d) = (0..8)
        .map(|i| (start_dir + i) % 8)
        .find(|&d| padded[ci.wrapping_add_signed(step[d])] != 0)
    {
        if c == s {
            match first_move {
                Some(f) if f == d => break,
                None => first_move = Some(d),
                Some(_) => {}
            }
        }
        c = [c[0] + DIRS[d].0, c[1] + DIRS[d].1];
        ci = ci.wrapping_add_signed(step[d]);
        start_dir = resume[d];
        contour.push(c);
        if contour.len() > cap {
            break;
        }
    }
    if contour.len() > 1 && contour.last() == Some(&s) {
        contour.pop();
    }
    contour
}

/// The quad with each corner moved `by` pixels away from its centre along
/// the diagonal: contour pixels to the dark square's edge.
pub fn grown(q: &Quad, by: f64) -> Quad {
    let c = [
        q.iter().map(|p| p[0]).sum::<f64>() / 4.0,
        q.iter().map(|p| p[1]).sum::<f64>() / 4.0,
    ];
    q.map(|p| {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        let d = dx.hypot(dy).max(1e-9);
        // Half a pixel across each edge is about 0.71 along a diagonal.
        let s = by * std::f64::consts::SQRT_2 / d;
        [p[0] + dx * s, p[1] + dy * s]
    })
}

/// The length of a closed contour of neighbouring pixels: 1 a straight
/// step, the square root of 2 a diagonal one.
fn pixel_length(contour: &[[isize; 2]]) -> f64 {
    let n = contour.len();
    let diagonal = (0..n)
        .filter(|&i| {
            let (a, b) = (contour[i], contour[(i + 1) % n]);
            a[0] != b[0] && a[1] != b[1]
        })
        .count();
    (n - diagonal) as f64 + diagonal as f64 * std::f64::consts::SQRT_2
}

/// The length of a closed polygon.
pub fn perimeter(pts: &[[f64; 2]]) -> f64 {
    (0..pts.len())
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            (a[0] - b[0]).hypot(a[1] - b[1])
        })
        .sum()
}

/// Squared distance from `p` to the segment a-b.
fn seg_dist2(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)
}

/// Douglas-Peucker on the open polyline `pts[i..=j]` (indices into a
/// closed contour, wrapping), pushing kept vertex indices after `i`; it
/// gives up once `out` holds more than `limit` (the caller then discards
/// the polygon, so what it would have become does not matter).
fn dp(pts: &[[f64; 2]], i: usize, j: usize, eps: f64, out: &mut Vec<usize>, limit: usize) {
    if out.len() > limit {
        return;
    }
    let n = pts.len();
    let span = (j + n - i) % n;
    if span < 2 {
        out.push(j);
        return;
    }
    let (mut far, mut far_d) = (0, -1.0);
    for k in 1..span {
        let idx = (i + k) % n;
        let d = seg_dist2(pts[idx], pts[i], pts[j]);
        if d > far_d {
            far = idx;
            far_d = d;
        }
    }
    if far_d > eps * eps {
        dp(pts, i, far, eps, out, limit);
        dp(pts, far, j, eps, out, limit);
    } else {
        out.push(j);
    }
}

/// The closed contour simplified with tolerance `eps`.
pub fn approx_polygon(contour: &[[isize; 2]], eps: f64) -> Vec<[f64; 2]> {
    approx_polygon_upto(contour, eps, usize::MAX).unwrap_or_default()
}

/// [`approx_polygon`], or None as soon as it would have more than
/// `most` vertices.
fn approx_polygon_upto(contour: &[[isize; 2]], eps: f64, most: usize) -> Option<Vec<[f64; 2]>> {
    let pts: Vec<[f64; 2]> = contour.iter().map(|p| [p[0] as f64, p[1] as f64]).collect();
    if pts.len() < 3 {
        return (pts.len() <= most).then_some(pts);
    }
    // Squared distances: only compared.
    let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    // Two far-apart points split the closed curve into two polylines.
    let a = (0..pts.len())
        .max_by(|&x, &y| d(pts[0], pts[x]).total_cmp(&d(pts[0], pts[y])))
        .unwrap_or(0);
    let b = (0..pts.len())
        .max_by(|&x, &y| d(pts[a], pts[x]).total_cmp(&d(pts[a], pts[y])))
        .unwrap_or(0);
    if a == b {
        return Some(vec![pts[a]]);
    }
    let mut keep = vec![a];
    // `keep` ends with `a` again: one more than the vertices.
    let limit = most.saturating_add(1);
    dp(&pts, a, b, eps, &mut keep, limit);
    dp(&pts, b, a, eps, &mut keep, limit);
    if keep.len() > limit {
        return None;
    }
    keep.pop(); // `a` again
    Some(keep.into_iter().map(|k| pts[k]).collect())
}

/// The contour as a candidate quad, when it is one.
fn quad_of(contour: &[[isize; 2]], img: &GreyImage, p: &Params) -> Option<Quad> {
    let eps = pixel_length(contour) * p.polygon_accuracy_rate;
    let poly = approx_polygon_upto(contour, eps, 4)?;
    if poly.len() != 4 {
        return None;
    }
    let mut q = [poly[0], poly[1], poly[2], poly[3]];
    // Convex: the turn has the same sign at every corner.
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
    };
    let turns: Vec<f64> = (0..4)
        .map(|i| cross(q[i], q[(i + 1) % 4], q[(i + 2) % 4]))
        .collect();
    if !(turns.iter().all(|&t| t > 0.0) || turns.iter().all(|&t| t < 0.0)) {
        return None;
    }
    let min_side = (0..4)
        .map(|i| (q[i][0] - q[(i + 1) % 4][0]).hypot(q[i][1] - q[(i + 1) % 4][1]))
        .fold(f64::INFINITY, f64::min);
    if min_side < contour.len() as f64 * p.min_corner_distance_rate {
        return None;
    }
    let b = p.min_distance_to_border;
    let (w, h) = (img.width as f64, img.height as f64);
    if q.iter()
        .any(|c| c[0] < b || c[1] < b || c[0] > w - 1.0 - b || c[1] > h - 1.0 - b)
    {
        return None;
    }
    // Clockwise as seen in the image (OpenCV's order).
    let (d1, d2) = (
        [q[1][0] - q[0][0], q[1][1] - q[0][1]],
        [q[2][0] - q[0][0], q[2][1] - q[0][1]],
    );
    if d1[0] * d2[1] - d1[1] * d2[0] < 0.0 {
        q.swap(1, 3);
    }
    Some(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_mask(w: usize, h: usize, x0: usize, y0: usize, s: usize) -> Vec<u8> {
        let mut m = vec![0; w * h];
        for y in y0..y0 + s {
            for x in x0..x0 + s {
                m[y * w + x] = 1;
            }
        }
        m
    }

    #[test]
    fn runs_are_found_eight_pixels_at_a_time_as_one_at_a_time() {
        let mut rng = crate::rng::Rand::new(5, 0);
        for len in [0, 1, 7, 8, 9, 17, 64, 77] {
            for density in [0.05, 0.5, 0.95] {
                let row: Vec<u8> = (0..len)
                    .map(|_| u8::from(rng.uniform() < density))
                    .collect();
                for x in 0..=len {
                    for want in [0, 1] {
                        let slow = (x..len).find(|&i| row[i] == want).unwrap_or(len);
                        assert_eq!(next(&row, x, want), slow, "{row:?} from {x} for {want}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_square_traces_to_its_outline_and_four_corners() {
        let (w, h) = (40, 40);
        let m = square_mask(w, h, 10, 12, 15);
        let cs = outer_contours(&m, w, h, 4.0, 400.0);
        assert_eq!(cs.len(), 1);
        // The outline of a 15 x 15 block: 4 * 14 pixels.
        assert_eq!(cs[0].len(), 56, "{:?}", cs[0]);
        let poly = approx_polygon(&cs[0], 1.0);
        assert_eq!(poly.len(), 4, "{poly:?}");
        for c in [[10.0, 12.0], [24.0, 12.0], [24.0, 26.0], [10.0, 26.0]] {
            assert!(poly.contains(&c), "{c:?} not in {poly:?}");
        }
    }

    #[test]
    fn a_ring_gives_one_outer_contour() {
        let (w, h) = (40, 40);
        let mut m = square_mask(w, h, 5, 5, 20);
        for y in 9..21 {
            for x in 9..21 {
                m[y * w + x] = 0;
            }
        }
        let cs = outer_contours(&m, w, h, 4.0, 400.0);
        assert_eq!(cs.len(), 1);
        assert_eq!(cs[0].len(), 76);
    }
}
