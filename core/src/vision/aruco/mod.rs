//! ArUco marker detection in pure Rust, after OpenCV's `aruco` module: the
//! dock's tag found in a grey camera frame, decoded with error correction,
//! its corners refined to subpixel and its pose estimated, for precision
//! landing.
//!
//! The pipeline: adaptive thresholds at three window sizes
//! ([`threshold`]), outer contours of the dark regions and their
//! quadrilaterals ([`contour`]), the cells read through the quad's
//! perspective and matched to the dictionary in four rotations
//! ([`decode`]), the edges refined to subpixel ([`refine`]) and the pose
//! from the corners ([`pose`]). Pure: it reads a borrowed image and
//! allocates its working buffers; no I/O, no clock.

pub mod contour;
pub mod decode;
mod dicts;
pub mod pose;
pub mod refine;
pub mod threshold;

pub use pose::{CameraMatrix, MarkerPose, estimate_pose};

use serde::{Deserialize, Serialize};

/// An ArUco dictionary (OpenCV's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dictionary {
    /// 4 x 4 bits, 50 markers.
    #[serde(rename = "DICT_4X4_50")]
    Dict4x4_50,
    /// 5 x 5 bits, 100 markers.
    #[serde(rename = "DICT_5X5_100")]
    Dict5x5_100,
    /// 6 x 6 bits, 250 markers.
    #[serde(rename = "DICT_6X6_250")]
    Dict6x6_250,
}

impl Dictionary {
    /// Every dictionary GUARD can draw.
    pub const ALL: [Dictionary; 3] = [
        Dictionary::Dict4x4_50,
        Dictionary::Dict5x5_100,
        Dictionary::Dict6x6_250,
    ];

    /// OpenCV's name, e.g. `DICT_4X4_50`.
    pub fn name(self) -> &'static str {
        match self {
            Dictionary::Dict4x4_50 => "DICT_4X4_50",
            Dictionary::Dict5x5_100 => "DICT_5X5_100",
            Dictionary::Dict6x6_250 => "DICT_6X6_250",
        }
    }

    /// The dictionary called `name` (OpenCV's spelling, any case).
    pub fn parse(name: &str) -> Result<Dictionary, String> {
        Dictionary::ALL
            .into_iter()
            .find(|d| d.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                format!(
                    "unknown ArUco dictionary '{name}': known are {}",
                    Dictionary::ALL.map(Dictionary::name).join(", ")
                )
            })
    }

    /// Bits a side.
    pub fn bits(self) -> usize {
        match self {
            Dictionary::Dict4x4_50 => 4,
            Dictionary::Dict5x5_100 => 5,
            Dictionary::Dict6x6_250 => 6,
        }
    }

    /// The codes, `bits()^2` bits each, first bit most significant (row-major
    /// from the marker's top-left, 1 = white).
    pub fn codes(self) -> &'static [u64] {
        match self {
            Dictionary::Dict4x4_50 => &dicts::DICT_4X4_50,
            Dictionary::Dict5x5_100 => &dicts::DICT_5X5_100,
            Dictionary::Dict6x6_250 => &dicts::DICT_6X6_250,
        }
    }

    /// Markers in the dictionary.
    pub fn len(self) -> usize {
        self.codes().len()
    }

    /// Never empty.
    pub fn is_empty(self) -> bool {
        false
    }
}

/// A grey image borrowed from the caller: row-major bytes, `width` a row.
#[derive(Debug, Clone, Copy)]
pub struct GreyImage<'a> {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` bytes, 0 black, 255 white.
    pub data: &'a [u8],
}

impl<'a> GreyImage<'a> {
    /// Wraps `data`; `None` when its length is not `width * height` or the
    /// image is empty.
    pub fn new(width: usize, height: usize, data: &'a [u8]) -> Option<Self> {
        (width > 0 && height > 0 && data.len() == width * height).then_some(GreyImage {
            width,
            height,
            data,
        })
    }

    /// The pixel at integer coordinates (clamped to the image).
    pub fn at(&self, x: isize, y: isize) -> u8 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.data[y * self.width + x]
    }

    /// Bilinear sample at continuous coordinates in OpenCV's convention
    /// (pixel centres at integers).
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (xi, yi) = (x0 as isize, y0 as isize);
        let p = |dx: isize, dy: isize| f64::from(self.at(xi + dx, yi + dy));
        (p(0, 0) * (1.0 - fx) + p(1, 0) * fx) * (1.0 - fy)
            + (p(0, 1) * (1.0 - fx) + p(1, 1) * fx) * fy
    }
}

/// Grey from 8-bit RGB as OpenCV's `cvtColor(RGB2GRAY)` computes it (fixed
/// point, 0.299 R + 0.587 G + 0.114 B), so both detectors read the same
/// pixels.
pub fn grey_from_rgb(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| {
            let v = u32::from(p[0]) * 4899 + u32::from(p[1]) * 9617 + u32::from(p[2]) * 1868;
            ((v + 8192) >> 14).min(255) as u8
        })
        .collect()
}

/// The detector's settings; the defaults are OpenCV's `DetectorParameters`
/// where the same setting exists.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Adaptive threshold windows: smallest, largest and step, pixels
    /// (OpenCV: 3, 23, 10).
    pub window_min: usize,
    /// Largest window.
    pub window_max: usize,
    /// Window step.
    pub window_step: usize,
    /// Darker than the window's mean by this much is dark (OpenCV: 7).
    pub threshold_c: f64,
    /// Smallest and largest contour length as a fraction of the image's
    /// larger side (OpenCV: 0.03 and 4).
    pub min_perimeter_rate: f64,
    /// Largest contour length.
    pub max_perimeter_rate: f64,
    /// Douglas-Peucker accuracy as a fraction of the contour's length
    /// (OpenCV: 0.03).
    pub polygon_accuracy_rate: f64,
    /// Shortest side as a fraction of the perimeter (OpenCV: 0.05).
    pub min_corner_distance_rate: f64,
    /// Corners at least this far from the image's edge, pixels (OpenCV: 3).
    pub min_distance_to_border: f64,
    /// Candidates whose corners lie this close (fraction of the smaller
    /// perimeter) are one marker (OpenCV's minMarkerDistanceRate: 0.05).
    pub min_marker_distance_rate: f64,
    /// Pixels a cell when the candidate is read (OpenCV: 4).
    pub pixels_per_cell: usize,
    /// Margin ignored in each cell, fraction (OpenCV: 0.13).
    pub ignored_margin_per_cell: f64,
    /// Below this spread of grey in the candidate the cells are not read
    /// (OpenCV: 5).
    pub min_otsu_std_dev: f64,
    /// Fraction of the border cells that may read white (OpenCV: 0.35).
    pub max_erroneous_border_rate: f64,
    /// Fraction of the dictionary's correctable bits corrected (OpenCV: 0.6).
    pub error_correction_rate: f64,
    /// Refine the corners to subpixel from the edges.
    pub refine_corners: bool,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            window_min: 3,
            window_max: 23,
            window_step: 10,
            threshold_c: 7.0,
            min_perimeter_rate: 0.03,
            max_perimeter_rate: 4.0,
            polygon_accuracy_rate: 0.03,
            min_corner_distance_rate: 0.05,
            min_distance_to_border: 3.0,
            min_marker_distance_rate: 0.05,
            pixels_per_cell: 4,
            ignored_margin_per_cell: 0.13,
            min_otsu_std_dev: 5.0,
            max_erroneous_border_rate: 0.35,
            error_correction_rate: 0.6,
            refine_corners: true,
        }
    }
}

/// A marker found in an image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detected {
    /// Its id in the dictionary.
    pub id: u32,
    /// Its corners in pixels (OpenCV's convention: pixel centres at
    /// integers), the marker's top-left first, then clockwise as seen in the
    /// image: OpenCV's order.
    pub corners: [[f64; 2]; 4],
    /// Bits that differed from the dictionary's code (corrected).
    pub bit_errors: u32,
}

/// Finds the markers of `dict` in `img`, each id at most once (the candidate
/// with the fewest bit errors, then the largest).
pub fn detect(img: &GreyImage, dict: Dictionary, params: &Params) -> Vec<Detected> {
    let candidates = contour::candidates(img, params);
    let mut found: Vec<(Detected, f64)> = Vec::new();
    for quad in candidates {
        // Contour pixels lie half a pixel inside the dark square's edge:
        // the edges found to subpixel first, so the cells are read where
        // they are (this decides small tags of one or two pixels a cell).
        let quad = if params.refine_corners {
            refine::corners(img, &quad, dict.bits() + 2)
        } else {
            contour::grown(&quad, 0.5)
        };
        let Some((id, rotation, errors)) = decode::read(img, &quad, dict, params) else {
            continue;
        };
        // The marker's own top-left first (see `decode::read`).
        let k = (4 - rotation) % 4;
        let corners = [
            quad[k],
            quad[(k + 1) % 4],
            quad[(k + 2) % 4],
            quad[(k + 3) % 4],
        ];
        let size = contour::perimeter(&corners);
        let d = Detected {
            id,
            corners,
            bit_errors: errors,
        };
        match found.iter_mut().find(|(f, _)| f.id == id) {
            Some(slot) if (errors, -size) < (slot.0.bit_errors, -slot.1) => *slot = (d, size),
            Some(_) => {}
            None => found.push((d, size)),
        }
    }
    let mut out: Vec<Detected> = found.into_iter().map(|(d, _)| d).collect();
    out.sort_by_key(|d| d.id);
    out
}

#[cfg(test)]
mod tests;
