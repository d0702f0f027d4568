//! Subpixel corners: each side of the marker's black square is found again
//! where the light across it crosses halfway between the black border and
//! the white around it (in linear light, decoded from the sRGB grey: the
//! edge of a pixel half covered is where half the light falls, whether the
//! camera's optics blur it or its pixels average it; for cells under
//! `MIN_CROSSING_CELL_PX`, with no black plateau to measure, where the
//! light climbs steepest, a parabola through the peak of its derivative),
//! a line is fitted to
//! those edge points by total least squares, and each corner is where two
//! neighbouring lines meet. Contour pixels lie on the dark side of the edge
//! and move by whole pixels; the fitted lines use every point along a side.

use super::GreyImage;

/// Bilinear sample of linear light at continuous coordinates (pixel
/// centres at integers).
fn sample_linear(img: &GreyImage, lut: &[f64; 256], x: f64, y: f64) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (xi, yi) = (x0 as isize, y0 as isize);
    let p = |dx: isize, dy: isize| lut[usize::from(img.at(xi + dx, yi + dy))];
    (p(0, 0) * (1.0 - fx) + p(1, 0) * fx) * (1.0 - fy) + (p(0, 1) * (1.0 - fx) + p(1, 1) * fx) * fy
}

/// Cells at least this wide, pixels, are edged by the halfway crossing;
/// narrower ones by the steepest climb.
const MIN_CROSSING_CELL_PX: f64 = 3.0;

/// Least rise in grey levels from the black border to the white around it
/// for an edge to count.
const MIN_CONTRAST: f64 = 4.0;

/// One side's edge points.
fn edge_points(
    img: &GreyImage,
    lut: &[f64; 256],
    a: [f64; 2],
    b: [f64; 2],
    reach: f64,
    crossing: bool,
) -> Vec<[f64; 2]> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    if len < 4.0 {
        return Vec::new();
    }
    let u = [dx / len, dy / len];
    // Outward for corners clockwise in the image (y down).
    let out = [u[1], -u[0]];
    let samples = ((len / 2.0) as usize).clamp(4, 48);
    let step = 0.25;
    let k = (reach / step).ceil() as isize;
    let mut pts = Vec::with_capacity(samples);
    for i in 0..samples {
        let t = 0.15 + 0.7 * (i as f64 + 0.5) / samples as f64;
        let base = [a[0] + dx * t, a[1] + dy * t];
        let (x, y) = (|s: f64| base[0] + out[0] * s, |s: f64| base[1] + out[1] * s);
        let grey: Vec<f64> = (-k - 1..=k + 1)
            .map(|j| img.sample(x(j as f64 * step), y(j as f64 * step)))
            .collect();
        let edge = if crossing {
            let light: Vec<f64> = (-k - 1..=k + 1)
                .map(|j| sample_linear(img, lut, x(j as f64 * step), y(j as f64 * step)))
                .collect();
            halfway(&light, &grey)
        } else {
            steepest(&grey)
        };
        let Some(e) = edge else {
            continue; // no clear edge here (shadow, glare, cut off)
        };
        let s = (e - (k + 1) as f64) * step;
        pts.push([base[0] + out[0] * s, base[1] + out[1] * s]);
    }
    pts
}

/// Where a profile of linear light (dark inside, light outside) first
/// climbs past halfway between its darkest sample inside and its lightest
/// outside, in samples; `None` without a clear edge in `grey`, the same
/// profile in grey levels.
fn halfway(profile: &[f64], grey: &[f64]) -> Option<f64> {
    let half = profile.len() / 2;
    let contrast = grey[half..].iter().copied().fold(f64::MIN, f64::max)
        - grey[..half].iter().copied().fold(f64::MAX, f64::min);
    if contrast < MIN_CONTRAST {
        return None;
    }
    let (dark_j, dark) = profile[..half]
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let light = profile[half..].iter().copied().fold(f64::MIN, f64::max);
    let mid = 0.5 * (dark + light);
    let j = (dark_j + 1..profile.len()).find(|&j| profile[j] >= mid)?;
    let (lo, hi) = (profile[j - 1], profile[j]);
    let frac = if hi > lo { (mid - lo) / (hi - lo) } else { 0.0 };
    Some((j - 1) as f64 + frac)
}

/// Where a profile of grey levels climbs steepest, in samples (a parabola
/// through the peak of its derivative); `None` without a clear edge.
fn steepest(profile: &[f64]) -> Option<f64> {
    let (mut best, mut best_j) = (f64::MIN, 0usize);
    for j in 1..profile.len() - 1 {
        let g = profile[j + 1] - profile[j - 1];
        if g > best {
            best = g;
            best_j = j;
        }
    }
    if best <= MIN_CONTRAST || best_j < 2 || best_j + 2 >= profile.len() {
        return None;
    }
    let g = |j: usize| profile[j + 1] - profile[j - 1];
    let (gm, g0, gp) = (g(best_j - 1), g(best_j), g(best_j + 1));
    let denom = gm - 2.0 * g0 + gp;
    let offset = if denom.abs() > 1e-12 {
        (0.5 * (gm - gp) / denom).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    Some(best_j as f64 + offset)
}

/// A line through points: (a point on it, its unit direction).
fn fit_line(pts: &[[f64; 2]]) -> Option<([f64; 2], [f64; 2])> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let c = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some((c, [angle.cos(), angle.sin()]))
}

/// Where two lines meet.
fn intersect(l1: ([f64; 2], [f64; 2]), l2: ([f64; 2], [f64; 2])) -> Option<[f64; 2]> {
    let ((p, d), (q, e)) = (l1, l2);
    let den = d[0] * e[1] - d[1] * e[0];
    if den.abs() < 1e-9 {
        return None;
    }
    let t = ((q[0] - p[0]) * e[1] - (q[1] - p[1]) * e[0]) / den;
    Some([p[0] + d[0] * t, p[1] + d[1] * t])
}

/// The corners refined (clockwise in the image, as given); a corner whose
/// lines cannot be fitted, or that would move by more than half a cell,
/// stays as it was. `cells` is the marker's side in cells, border included.
pub fn corners(img: &GreyImage, c: &[[f64; 2]; 4], cells: usize) -> [[f64; 2]; 4] {
    let lut = crate::vision::srgb::linear_table();
    let mut cur = *c;
    for _ in 0..2 {
        let side = (0..4)
            .map(|i| (cur[i][0] - cur[(i + 1) % 4][0]).hypot(cur[i][1] - cur[(i + 1) % 4][1]))
            .sum::<f64>()
            / 4.0;
        let cell = side / cells as f64;
        let reach = (cell * 0.6).clamp(1.0, 4.0);
        let lines: Vec<Option<([f64; 2], [f64; 2])>> = (0..4)
            .map(|i| {
                let (a, b) = (cur[i], cur[(i + 1) % 4]);
                fit_line(&edge_points(
                    img,
                    &lut,
                    a,
                    b,
                    reach,
                    cell >= MIN_CROSSING_CELL_PX,
                ))
            })
            .collect();
        let mut next = cur;
        for i in 0..4 {
            // Corner i joins side i-1 (from corner i-1) and side i.
            if let (Some(a), Some(b)) = (lines[(i + 3) % 4], lines[i])
                && let Some(p) = intersect(a, b)
                && (p[0] - c[i][0]).hypot(p[1] - c[i][1]) <= (cell * 0.5).max(1.5)
            {
                next[i] = p;
            }
        }
        cur = next;
    }
    cur
}
