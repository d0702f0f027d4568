//! ArUco markers for the dock pad: the marker as geometry (black border, data cells, white quiet zone), so a rendered view
//! of the pad decodes with OpenCV's aruco module.
//!
//! This module only says what the marker looks like; the dictionaries
//! (OpenCV's) and the detector that reads the marker live in the core
//! (`guard_core::vision::aruco`).

use crate::mesh::{Class, Id, Mesh, Paint, material};
use glam::{Vec2, Vec3};
pub use guard_core::vision::aruco::Dictionary;
use serde::{Deserialize, Serialize};

/// A marker: dictionary, id and printed side length (black border included).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Dictionary.
    pub dictionary: Dictionary,
    /// Marker id in the dictionary.
    pub id: u32,
    /// Side of the black square, metres (the paper's pad: 0.16).
    pub side_m: f64,
}

impl Default for Marker {
    /// `DICT_4X4_50` id 0, 16 cm.
    fn default() -> Self {
        Marker {
            dictionary: Dictionary::Dict4x4_50,
            id: 0,
            side_m: 0.16,
        }
    }
}

/// How far a marker's black cells are drawn above its white, metres.
pub(crate) const BLACK_LIFT_M: f32 = 0.001;

impl Marker {
    /// Checks the id against the dictionary and the size.
    pub fn validate(&self) -> Result<(), String> {
        if self.id as usize >= self.dictionary.len() {
            return Err(format!(
                "ArUco id {} is not in {} (ids 0..{})",
                self.id,
                self.dictionary.name(),
                self.dictionary.len() - 1
            ));
        }
        if !(self.side_m.is_finite() && (0.02..=2.0).contains(&self.side_m)) {
            return Err(format!(
                "marker side {} m is out of range (0.02..=2 m)",
                self.side_m
            ));
        }
        Ok(())
    }

    /// The cell grid, border included: `(bits + 2)^2` cells, row-major from
    /// the marker's top-left, `true` = white.
    pub fn cells(&self) -> Vec<bool> {
        let n = self.dictionary.bits();
        let code = self.dictionary.codes()[self.id as usize % self.dictionary.len()];
        let side = n + 2;
        let mut out = vec![false; side * side];
        for r in 0..n {
            for c in 0..n {
                let bit = n * n - 1 - (r * n + c);
                out[(r + 1) * side + c + 1] = (code >> bit) & 1 == 1;
            }
        }
        out
    }

    /// The marker as flat quads at height `z` centred at `centre`, its top
    /// edge facing `up_dir` (a unit vector in the ground plane), with a white
    /// quiet zone of one cell around it. Black cells are drawn a millimetre
    /// above the white, so there is no depth fighting.
    pub fn mesh(&self, centre: Vec2, up_dir: Vec2, z: f32) -> Mesh {
        let mut m = Mesh::new();
        let n = self.dictionary.bits() + 2;
        let cell = self.side_m as f32 / n as f32;
        let up = up_dir.normalize_or(Vec2::Y);
        let right = -up.perp();
        let white = Paint {
            color: Vec3::splat(0.85),
            id: Id::new(Class::Marker, 0),
            material: material::PLAIN,
        };
        let black = Paint {
            color: Vec3::splat(0.03),
            ..white
        };
        let half = self.side_m as f32 / 2.0 + cell;
        let at = |x: f32, y: f32, h: f32| (centre + right * x + up * y).extend(h);
        m.quad(
            &white,
            at(-half, -half, z),
            at(half, -half, z),
            at(half, half, z),
            at(-half, half, z),
        );
        let cells = self.cells();
        let x0 = -(self.side_m as f32) / 2.0;
        let y0 = self.side_m as f32 / 2.0;
        let zb = z + BLACK_LIFT_M;
        for r in 0..n {
            for c in 0..n {
                if cells[r * n + c] {
                    continue;
                }
                let (xa, xb) = (x0 + c as f32 * cell, x0 + (c + 1) as f32 * cell);
                let (ya, yb) = (y0 - (r + 1) as f32 * cell, y0 - r as f32 * cell);
                m.quad(
                    &black,
                    at(xa, ya, zb),
                    at(xb, ya, zb),
                    at(xb, yb, zb),
                    at(xa, yb, zb),
                );
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_have_a_black_border() {
        let m = Marker::default();
        let cells = m.cells();
        let n = 6;
        for i in 0..n {
            assert!(!cells[i] && !cells[(n - 1) * n + i] && !cells[i * n] && !cells[i * n + n - 1]);
        }
        // DICT_4X4_50 id 0 is 0xb532 (OpenCV): first row 1011.
        assert_eq!(&cells[n + 1..n + 5], &[true, false, true, true]);
    }

    #[test]
    fn bad_ids_and_names_are_refused() {
        let m = Marker {
            id: 50,
            ..Marker::default()
        };
        assert!(m.validate().is_err_and(|e| e.contains("ids 0..49")));
        assert!(Dictionary::parse("DICT_7X7_1").is_err_and(|e| e.contains("DICT_4X4_50")));
        assert_eq!(
            Dictionary::parse("dict_6x6_250"),
            Ok(Dictionary::Dict6x6_250)
        );
    }
}
