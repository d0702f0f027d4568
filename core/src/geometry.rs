//! Plane geometry in the local east-north frame (metres): rings, segments,
//! distances, point-in-polygon, triangulation.
//!
//! Everything here is exact double-precision arithmetic on `glam::DVec2`; it
//! never allocates on the query paths and never panics on degenerate input
//! (zero-length segments, collinear points).

use glam::DVec2;

/// Twice the signed area of a ring (positive when counter-clockwise).
/// The ring is open: its last point is not a copy of the first.
pub fn signed_area2(ring: &[DVec2]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|i| {
            let a = ring[i];
            let b = ring[(i + 1) % n];
            a.x * b.y - b.x * a.y
        })
        .sum()
}

/// Area of an open ring in square metres.
pub fn ring_area(ring: &[DVec2]) -> f64 {
    signed_area2(ring).abs() / 2.0
}

/// Cross product of `b - a` and `c - a`.
pub fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

/// Whether `p` lies inside the open ring (even-odd rule; points exactly on
/// the edge may go either way, callers that care use a distance margin).
pub fn point_in_ring(p: DVec2, ring: &[DVec2]) -> bool {
    let n = ring.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (ring[i], ring[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Distance from point `p` to segment `a`-`b`.
pub fn point_segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 <= 0.0 {
        return p.distance(a);
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    p.distance(a + ab * t)
}

/// Whether the closed segments `a`-`b` and `c`-`d` share a point.
pub fn segments_intersect(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let d1 = orient(c, d, a);
    let d2 = orient(c, d, b);
    let d3 = orient(a, b, c);
    let d4 = orient(a, b, d);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: DVec2, q: DVec2, r: DVec2| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

/// Whether the segments cross at a single interior point of both (touching
/// at an end point does not count). Used for counting path crossings.
pub fn segments_cross_properly(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let d1 = orient(c, d, a);
    let d2 = orient(c, d, b);
    let d3 = orient(a, b, c);
    let d4 = orient(a, b, d);
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Distance between segments `a`-`b` and `c`-`d` (zero when they meet).
pub fn segment_segment_distance(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

/// Distance from segment `a`-`b` to the region enclosed by the open ring
/// (zero when the segment touches or enters it).
pub fn segment_ring_distance(a: DVec2, b: DVec2, ring: &[DVec2]) -> f64 {
    if point_in_ring(a, ring) || point_in_ring(b, ring) {
        return 0.0;
    }
    ring_edges(ring)
        .map(|(c, d)| segment_segment_distance(a, b, c, d))
        .fold(f64::INFINITY, f64::min)
}

/// Distance from segment `a`-`b` to the ring's edges (its outline only).
pub fn segment_outline_distance(a: DVec2, b: DVec2, ring: &[DVec2]) -> f64 {
    ring_edges(ring)
        .map(|(c, d)| segment_segment_distance(a, b, c, d))
        .fold(f64::INFINITY, f64::min)
}

/// Distance from a point to the ring's edges (its outline only).
pub fn point_outline_distance(p: DVec2, ring: &[DVec2]) -> f64 {
    ring_edges(ring)
        .map(|(c, d)| point_segment_distance(p, c, d))
        .fold(f64::INFINITY, f64::min)
}

/// The edges of an open ring, the closing edge included.
pub fn ring_edges(ring: &[DVec2]) -> impl Iterator<Item = (DVec2, DVec2)> + '_ {
    let n = ring.len();
    (0..n).map(move |i| (ring[i], ring[(i + 1) % n]))
}

/// The first pair of non-adjacent edges of the ring that meet, if any
/// (indices of the edges' first points).
pub fn ring_self_intersection(ring: &[DVec2]) -> Option<(usize, usize)> {
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        for j in (i + 1)..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let (c, d) = (ring[j], ring[(j + 1) % n]);
            if adjacent {
                // Adjacent edges share one end; they may still fold back on
                // each other (collinear, pointing the same way).
                let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                if orient(shared, p, q).abs() <= 1e-12 && (p - shared).dot(q - shared) > 0.0 {
                    return Some((i, j));
                }
                continue;
            }
            if segments_intersect(a, b, c, d) {
                return Some((i, j));
            }
        }
    }
    None
}

/// Convex hull (counter-clockwise, no collinear points) of a point set.
pub fn convex_hull(points: &[DVec2]) -> Vec<DVec2> {
    let mut pts: Vec<DVec2> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut lower: Vec<DVec2> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && orient(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<DVec2> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && orient(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Triangulates a simple open ring by ear clipping. Returns triangles as
/// index triples into `ring`; an empty result means the ring is degenerate.
pub fn triangulate(ring: &[DVec2]) -> Vec<[usize; 3]> {
    let n = ring.len();
    if n < 3 {
        return Vec::new();
    }
    let ccw = signed_area2(ring) > 0.0;
    let mut idx: Vec<usize> = if ccw {
        (0..n).collect()
    } else {
        (0..n).rev().collect()
    };
    let mut tris = Vec::with_capacity(n - 2);
    let mut guard = 0;
    while idx.len() > 3 && guard < n * n {
        guard += 1;
        let m = idx.len();
        let mut clipped = false;
        for k in 0..m {
            let (ia, ib, ic) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
            let (a, b, c) = (ring[ia], ring[ib], ring[ic]);
            if orient(a, b, c) <= 1e-12 {
                continue;
            }
            let contains_other = idx.iter().any(|&o| {
                if o == ia || o == ib || o == ic {
                    return false;
                }
                let p = ring[o];
                orient(a, b, p) >= 0.0 && orient(b, c, p) >= 0.0 && orient(c, a, p) >= 0.0
            });
            if contains_other {
                continue;
            }
            tris.push([ia, ib, ic]);
            idx.remove(k);
            clipped = true;
            break;
        }
        if !clipped {
            // Only collinear points left: drop one and go on.
            idx.remove(0);
        }
    }
    if idx.len() == 3 && orient(ring[idx[0]], ring[idx[1]], ring[idx[2]]).abs() > 1e-12 {
        tris.push([idx[0], idx[1], idx[2]]);
    }
    tris
}

/// Angle in degrees (0..=180) between two directions; 0 when either is zero.
pub fn turn_angle_deg(incoming: DVec2, outgoing: DVec2) -> f64 {
    if incoming.length_squared() == 0.0 || outgoing.length_squared() == 0.0 {
        return 0.0;
    }
    let cross = incoming.perp_dot(outgoing);
    let dot = incoming.dot(outgoing);
    cross.atan2(dot).abs().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> DVec2 {
        DVec2::new(x, y)
    }

    #[test]
    fn square_area_and_containment() {
        let sq = [v(0.0, 0.0), v(10.0, 0.0), v(10.0, 10.0), v(0.0, 10.0)];
        assert_eq!(ring_area(&sq), 100.0);
        assert!(point_in_ring(v(5.0, 5.0), &sq));
        assert!(!point_in_ring(v(15.0, 5.0), &sq));
        assert_eq!(segment_ring_distance(v(12.0, 0.0), v(12.0, 10.0), &sq), 2.0);
        assert_eq!(segment_ring_distance(v(-5.0, 5.0), v(15.0, 5.0), &sq), 0.0);
    }

    #[test]
    fn bow_tie_is_self_intersecting() {
        let bow = [v(0.0, 0.0), v(10.0, 10.0), v(10.0, 0.0), v(0.0, 10.0)];
        assert!(ring_self_intersection(&bow).is_some());
        let sq = [v(0.0, 0.0), v(10.0, 0.0), v(10.0, 10.0), v(0.0, 10.0)];
        assert!(ring_self_intersection(&sq).is_none());
    }

    #[test]
    fn l_shape_triangulates_to_its_area() {
        let l = [
            v(0.0, 0.0),
            v(20.0, 0.0),
            v(20.0, 10.0),
            v(10.0, 10.0),
            v(10.0, 20.0),
            v(0.0, 20.0),
        ];
        let tris = triangulate(&l);
        assert_eq!(tris.len(), 4);
        let area: f64 = tris
            .iter()
            .map(|t| ring_area(&[l[t[0]], l[t[1]], l[t[2]]]))
            .sum();
        assert!((area - 300.0).abs() < 1e-9);
    }

    #[test]
    fn turn_angles() {
        assert!((turn_angle_deg(v(1.0, 0.0), v(0.0, 1.0)) - 90.0).abs() < 1e-12);
        assert!((turn_angle_deg(v(1.0, 0.0), v(-1.0, 0.0)) - 180.0).abs() < 1e-12);
        assert_eq!(turn_angle_deg(v(1.0, 0.0), v(2.0, 0.0)), 0.0);
    }
}
