//! The grid of coverage waypoints over the field.
//!
//! Points sit at `offset + spacing/2 + (i, j) * spacing` in a frame rotated by
//! the grid angle and anchored at the south-west corner of the field's
//! bounding box in that frame, which is the paper's layout: on the paper's
//! 245 m x 190 m field with 38 m spacing, (19 + 38 i, 19 + 38 j). Spacing is
//! given in metres or derived from the camera footprint as QGroundControl's
//! survey does. This module only places points; filtering them against the
//! airspace is the planner's job.

use crate::farm::Boundary;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// How the grid is laid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridConfig {
    /// Distance between neighbouring waypoints, metres.
    pub spacing_m: f64,
    /// Rotation of the grid's rows from east, degrees counter-clockwise.
    pub angle_deg: f64,
    /// Shift of the grid in its own frame, metres.
    pub offset_m: [f64; 2],
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            spacing_m: 38.0,
            angle_deg: 0.0,
            offset_m: [0.0, 0.0],
        }
    }
}

/// Spacing that makes neighbouring camera footprints overlap by `overlap`
/// (0..1) for a nadir camera with horizontal field of view `fov_deg` at
/// `altitude_m`: footprint = 2 h tan(fov / 2), spacing = footprint (1 - overlap).
pub fn camera_spacing_m(altitude_m: f64, fov_deg: f64, overlap: f64) -> f64 {
    2.0 * altitude_m * (fov_deg.to_radians() / 2.0).tan() * (1.0 - overlap)
}

fn rotate(p: DVec2, angle_rad: f64) -> DVec2 {
    let (s, c) = angle_rad.sin_cos();
    DVec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// A grid point with its row and column in the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    /// Position, local metres.
    pub position: DVec2,
    /// Row (along the grid's y axis).
    pub row: i64,
    /// Column (along the grid's x axis).
    pub col: i64,
}

/// Grid points inside the boundary, row by row from the south-west (empty
/// when none falls inside). `None` when the spacing is not a positive number
/// or would lay more than `max_points` candidate points.
pub fn grid_points(
    boundary: &Boundary,
    cfg: &GridConfig,
    max_points: usize,
) -> Option<Vec<GridPoint>> {
    let s = cfg.spacing_m;
    if !(s.is_finite() && s > 0.0) {
        return None;
    }
    let a = cfg.angle_deg.to_radians();
    let local: Vec<DVec2> = boundary.outer.iter().map(|p| rotate(*p, -a)).collect();
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for p in &local {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let start = lo + DVec2::new(cfg.offset_m[0], cfg.offset_m[1]) + DVec2::splat(s / 2.0);
    let nx = ((hi.x - start.x) / s).floor() as i64 + 1;
    let ny = ((hi.y - start.y) / s).floor() as i64 + 1;
    if (nx.max(0) as f64) * (ny.max(0) as f64) > max_points as f64 {
        return None;
    }
    let mut out = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let q = start + DVec2::new(i as f64 * s, j as f64 * s);
            let p = rotate(q, a);
            if boundary.contains(p) {
                out.push(GridPoint {
                    position: p,
                    row: j,
                    col: i,
                });
            }
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_grid() {
        let b = Boundary {
            outer: vec![
                DVec2::new(0.0, 0.0),
                DVec2::new(245.0, 0.0),
                DVec2::new(245.0, 190.0),
                DVec2::new(0.0, 190.0),
            ],
            holes: vec![],
        };
        let g = grid_points(&b, &GridConfig::default(), 1_000_000).expect("small grid");
        assert_eq!(g.len(), 30);
        assert_eq!(g[0].position, DVec2::new(19.0, 19.0));
        assert_eq!(g[29].position, DVec2::new(209.0, 171.0));
    }

    #[test]
    fn camera_spacing_matches_footprint() {
        // 90 degree lens at 19 m sees 38 m; no overlap keeps it.
        assert!((camera_spacing_m(19.0, 90.0, 0.0) - 38.0).abs() < 1e-9);
        assert!((camera_spacing_m(19.0, 90.0, 0.5) - 19.0).abs() < 1e-9);
    }
}
