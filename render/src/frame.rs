//! A rendered frame and its labels: per deer, the box of its visible pixels
//! in the id mask, its visible fraction, its contrast against what surrounds
//! it, its distance, and whether it is too small, too hidden or too faint to
//! count (marked `ignore`, for the evaluation).
//!
//! Labels come from the pixels only, never from projected geometry, so they
//! agree with what the image shows. PNG output lives here too.

use crate::mesh::{Class, Id};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Fewest visible pixels for a deer to count.
pub const MIN_VISIBLE_PX: u32 = 24;
/// Shortest box side for a deer to count, pixels.
pub const MIN_BOX_SIDE_PX: u32 = 5;
/// Least visible fraction for a deer to count.
pub const MIN_VISIBLE_FRACTION: f64 = 0.2;
/// Least contrast for a deer to count, as a signal-to-noise ratio (see
/// [`DeerLabel::contrast_snr`]): the Rose criterion (A. Rose, 1948), by
/// which an object is seen with certainty at a ratio of 5 or more. A deer
/// in full view but lost in dusk haze, darkness or noise is not in the
/// image, so it is no training target and no miss.
pub const MIN_CONTRAST_SNR: f64 = 5.0;
/// Largest contrast reported: a deer with hardly any surround in the frame
/// (one filling it) gets this.
pub const MAX_CONTRAST_SNR: f64 = 1000.0;

/// One deer's label in a frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeerLabel {
    /// Index of the deer in the scene's list.
    pub index: usize,
    /// Box of its visible pixels: x1, y1 (first pixel), x2, y2 (one past
    /// the last), in pixels.
    pub box_px: [u32; 4],
    /// Pixels it covers in the frame.
    pub visible_px: u32,
    /// Pixels it would cover with nothing else in the scene.
    pub alone_px: u32,
    /// `visible_px / alone_px` (occlusion by trees, crop, buildings and
    /// the frame's edge is counted; by other deer, not).
    pub visible_fraction: f64,
    /// How far it stands out from its surround, as a signal-to-noise ratio:
    /// in the colour channel where they differ most, the difference of the
    /// deer's mean and its surround's median, over the surround's noise
    /// (its standard deviation estimated from the median step between
    /// side-by-side pixels, so that an edge such as a bright trunk beside
    /// the deer does not count as noise; at least one grey level), times the
    /// square root of its pixel count. The surround is every pixel that is
    /// no deer's within its box grown by half its longer side (at least
    /// 3 px), in the final image (light, noise and blur applied). At most
    /// [`MAX_CONTRAST_SNR`].
    pub contrast_snr: f64,
    /// Distance from the camera to the deer's middle, metres.
    pub distance_m: f64,
    /// Too small, too hidden or too faint to be seen: not a training
    /// target, and the evaluation ignores it.
    pub ignore: bool,
}

/// A rendered frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// sRGB colour, 3 bytes a pixel, rows top to bottom.
    pub rgb: Vec<u8>,
    /// Id mask ([`Id`] bits) a pixel.
    pub ids: Vec<u32>,
    /// Depth along the optical axis, metres; 0 for sky.
    pub depth: Vec<f32>,
    /// Every deer that is at least partly in the image, in scene order.
    pub labels: Vec<DeerLabel>,
}

/// Per deer instance (1-based), pixel count and box, from an id mask.
fn deer_pixels(ids: &[u32], width: u32, deer: usize) -> Vec<(u32, [u32; 4])> {
    let mut out = vec![(0u32, [u32::MAX, u32::MAX, 0, 0]); deer];
    for (k, &raw) in ids.iter().enumerate() {
        let id = Id(raw);
        if id.class() != Some(Class::Deer) {
            continue;
        }
        let i = id.instance() as usize;
        if i == 0 || i > deer {
            continue;
        }
        let (x, y) = (k as u32 % width, k as u32 / width);
        let e = &mut out[i - 1];
        e.0 += 1;
        e.1 = [
            e.1[0].min(x),
            e.1[1].min(y),
            e.1[2].max(x + 1),
            e.1[3].max(y + 1),
        ];
    }
    out
}

/// Labels of `deer` deer from the final colour image (`rgb`, 3 bytes a
/// pixel) and the full and deer-only id masks; `distance` gives each deer's
/// distance from the camera.
pub fn labels(
    rgb: &[u8],
    ids: &[u32],
    ids_alone: &[u32],
    width: u32,
    deer: usize,
    distance: impl Fn(usize) -> f64,
) -> Vec<DeerLabel> {
    let seen = deer_pixels(ids, width, deer);
    let alone = deer_pixels(ids_alone, width, deer);
    let mut out = Vec::new();
    for (i, ((n, b), (na, _))) in seen.into_iter().zip(alone).enumerate() {
        if n == 0 {
            continue;
        }
        let fraction = f64::from(n) / f64::from(na.max(n));
        let side = (b[2] - b[0]).min(b[3] - b[1]);
        let contrast = contrast_snr(rgb, ids, width, i + 1, b);
        out.push(DeerLabel {
            index: i,
            box_px: b,
            visible_px: n,
            alone_px: na.max(n),
            visible_fraction: fraction,
            contrast_snr: contrast,
            distance_m: distance(i),
            ignore: n < MIN_VISIBLE_PX
                || side < MIN_BOX_SIDE_PX
                || fraction < MIN_VISIBLE_FRACTION
                || contrast < MIN_CONTRAST_SNR,
        });
    }
    out
}

/// [`DeerLabel::contrast_snr`] of deer `instance` (1-based), whose visible
/// pixels have the box `b`.
fn contrast_snr(rgb: &[u8], ids: &[u32], width: u32, instance: usize, b: [u32; 4]) -> f64 {
    #[derive(PartialEq)]
    enum Of {
        This,
        OtherDeer,
        Surround,
    }
    let of = |k: usize| {
        let id = Id(ids[k]);
        match id.class() {
            Some(Class::Deer) if id.instance() as usize == instance => Of::This,
            Some(Class::Deer) => Of::OtherDeer,
            _ => Of::Surround,
        }
    };
    let height = (ids.len() as u32 / width.max(1)).min(rgb.len() as u32 / 3 / width.max(1));
    let grow = ((b[2] - b[0]).max(b[3] - b[1]) / 2).max(3);
    let (x0, y0) = (b[0].saturating_sub(grow), b[1].saturating_sub(grow));
    let (x1, y1) = ((b[2] + grow).min(width), (b[3] + grow).min(height));
    // Per channel: the deer's sum; histograms of the surround's levels and
    // of the steps between side-by-side surround pixels.
    let (mut deer_n, mut deer_sum) = (0u32, [0.0f64; 3]);
    let (mut level_n, mut level) = (0u32, [[0u32; 256]; 3]);
    let (mut step_n, mut step) = (0u32, [[0u32; 256]; 3]);
    for y in y0..y1 {
        for x in x0..x1 {
            let k = (y * width + x) as usize;
            let px = &rgb[k * 3..k * 3 + 3];
            match of(k) {
                Of::This => {
                    deer_n += 1;
                    for c in 0..3 {
                        deer_sum[c] += f64::from(px[c]);
                    }
                }
                Of::OtherDeer => {}
                Of::Surround => {
                    level_n += 1;
                    for c in 0..3 {
                        level[c][usize::from(px[c])] += 1;
                    }
                    if x + 1 < x1 && of(k + 1) == Of::Surround {
                        step_n += 1;
                        for c in 0..3 {
                            step[c][usize::from(px[c].abs_diff(rgb[k * 3 + 3 + c]))] += 1;
                        }
                    }
                }
            }
        }
    }
    if deer_n == 0 {
        return 0.0;
    }
    if level_n < 8 || step_n < 8 {
        return MAX_CONTRAST_SNR;
    }
    let mut best = 0.0f64;
    for c in 0..3 {
        let surround = median(&level[c], level_n);
        // The noise's standard deviation from the median step between
        // neighbours, which edges (a trunk, a field's border) barely move:
        // for Gaussian noise a step's spread is sqrt(2) sigma, its median
        // absolute value 0.6745 times that.
        let sigma = (median(&step[c], step_n) / (0.6745 * std::f64::consts::SQRT_2)).max(1.0);
        best = best.max((deer_sum[c] / f64::from(deer_n) - surround).abs() / sigma);
    }
    (best * f64::from(deer_n).sqrt()).min(MAX_CONTRAST_SNR)
}

/// The median of `n` values counted in a histogram of 0-255.
fn median(hist: &[u32; 256], n: u32) -> f64 {
    let half = n.div_ceil(2);
    let mut seen = 0;
    for (v, &count) in hist.iter().enumerate() {
        seen += count;
        if seen >= half {
            return v as f64;
        }
    }
    255.0
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> crate::RenderError {
    crate::RenderError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Writes 8-bit RGB or grey pixels as PNG (`channels` 3 or 1).
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    channels: u8,
    data: &[u8],
) -> Result<(), crate::RenderError> {
    let file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    png_to(std::io::BufWriter::new(file), width, height, channels, data)
        .map_err(|e| io_err(path, e))
}

fn png_to(
    w: impl std::io::Write,
    width: u32,
    height: u32,
    channels: u8,
    data: &[u8],
) -> Result<(), png::EncodingError> {
    let mut enc = png::Encoder::new(w, width, height);
    enc.set_color(if channels == 1 {
        png::ColorType::Grayscale
    } else {
        png::ColorType::Rgb
    });
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header()?;
    w.write_image_data(data)?;
    w.finish()
}

/// Writes 16-bit grey pixels as PNG.
pub fn write_png16(
    path: &Path,
    width: u32,
    height: u32,
    data: &[u16],
) -> Result<(), crate::RenderError> {
    let file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_be_bytes()).collect();
    let mut w = enc.write_header().map_err(|e| io_err(path, e))?;
    w.write_image_data(&bytes).map_err(|e| io_err(path, e))?;
    w.finish().map_err(|e| io_err(path, e))
}

/// Draws a box outline into RGB pixels.
pub fn draw_box(rgb: &mut [u8], width: u32, height: u32, b: [u32; 4], color: [u8; 3], thick: u32) {
    let (w, h) = (width as i64, height as i64);
    let mut put = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && x < w && y < h {
            let k = ((y * w + x) * 3) as usize;
            rgb[k..k + 3].copy_from_slice(&color);
        }
    };
    let (x1, y1, x2, y2) = (
        i64::from(b[0]),
        i64::from(b[1]),
        i64::from(b[2]) - 1,
        i64::from(b[3]) - 1,
    );
    for t in 0..i64::from(thick) {
        for x in x1 - t..=x2 + t {
            put(x, y1 - t);
            put(x, y2 + t);
        }
        for y in y1 - t..=y2 + t {
            put(x1 - t, y);
            put(x2 + t, y);
        }
    }
}

impl Frame {
    /// Writes the colour image as PNG.
    pub fn write_rgb(&self, path: &Path) -> Result<(), crate::RenderError> {
        write_png(path, self.width, self.height, 3, &self.rgb)
    }

    /// Writes depth as 16-bit PNG, millimetres (0 = sky, saturating at
    /// 65.535 m).
    pub fn write_depth(&self, path: &Path) -> Result<(), crate::RenderError> {
        let mm: Vec<u16> = self
            .depth
            .iter()
            .map(|d| (f64::from(*d) * 1000.0).round().clamp(0.0, 65535.0) as u16)
            .collect();
        write_png16(path, self.width, self.height, &mm)
    }

    /// Writes the id mask as a false-colour PNG: a colour per class, deer
    /// instances in distinct hues.
    pub fn write_ids(&self, path: &Path) -> Result<(), crate::RenderError> {
        let mut rgb = Vec::with_capacity(self.ids.len() * 3);
        for &raw in &self.ids {
            let id = Id(raw);
            let c = match id.class() {
                Some(Class::Sky) | None => [0, 0, 0],
                Some(Class::Ground) => [60, 45, 30],
                Some(Class::Crop) => [40, 120, 40],
                Some(Class::Tree) => [20, 70, 20],
                Some(Class::Building) => [120, 120, 130],
                Some(Class::Dock) => [200, 200, 60],
                Some(Class::Marker) => [255, 255, 255],
                Some(Class::Animal) => [60, 160, 220],
                Some(Class::Deer) => {
                    let i = id.instance();
                    [
                        (200 + (i * 37) % 56) as u8,
                        ((i * 91) % 200) as u8,
                        ((i * 53) % 200) as u8,
                    ]
                }
            };
            rgb.extend_from_slice(&c);
        }
        write_png(path, self.width, self.height, 3, &rgb)
    }

    /// The colour image with each label's box drawn (green counted, orange
    /// ignored).
    pub fn annotated(&self) -> Vec<u8> {
        let mut rgb = self.rgb.clone();
        for l in &self.labels {
            let c = if l.ignore {
                [255, 140, 0]
            } else {
                [40, 255, 40]
            };
            draw_box(&mut rgb, self.width, self.height, l.box_px, c, 1);
        }
        rgb
    }
}

/// A frame drawn `factor` times larger, brought to its size: each pixel's
/// colour the mean light of its `factor` x `factor` block (in linear light,
/// as a sensor integrates it), ids and depth the block's centre sample's.
/// `factor` 1 returns the frame as it is.
pub(crate) fn downsample(raw: crate::gpu::RawFrame, factor: u32) -> crate::gpu::RawFrame {
    if factor <= 1 {
        return raw;
    }
    let (w, h) = (raw.width / factor, raw.height / factor);
    let (f, big_w) = (factor as usize, raw.width as usize);
    let to_linear = guard_core::vision::srgb::linear_table();
    let n = (f * f) as f64;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let mut ids = vec![0u32; (w * h) as usize];
    let mut ids_alone = vec![0u32; (w * h) as usize];
    let mut depth = vec![0f32; (w * h) as usize];
    for y in 0..h as usize {
        for x in 0..w as usize {
            let mut sum = [0f64; 3];
            for dy in 0..f {
                let row = (y * f + dy) * big_w;
                for dx in 0..f {
                    let k = (row + x * f + dx) * 3;
                    for c in 0..3 {
                        sum[c] += to_linear[usize::from(raw.rgb[k + c])];
                    }
                }
            }
            let o = y * w as usize + x;
            for c in 0..3 {
                rgb[o * 3 + c] = guard_core::vision::srgb::from_linear(sum[c] / n);
            }
            let centre = (y * f + f / 2) * big_w + x * f + f / 2;
            ids[o] = raw.ids[centre];
            ids_alone[o] = raw.ids_alone[centre];
            depth[o] = raw.depth[centre];
        }
    }
    crate::gpu::RawFrame {
        width: w,
        height: h,
        rgb,
        ids,
        depth,
        ids_alone,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_the_boxes_of_the_pixels() {
        let w = 8;
        let deer = Id::new(Class::Deer, 2).0;
        let tree = Id::new(Class::Tree, 0).0;
        let mut ids = vec![0u32; 64];
        let mut alone = vec![0u32; 64];
        for (x, y) in [(2, 3), (3, 3), (5, 6)] {
            ids[y * w + x] = deer;
        }
        for k in 0..12 {
            alone[20 + k] = deer;
        }
        ids[0] = tree;
        let l = labels(&[0u8; 64 * 3], &ids, &alone, w as u32, 3, |i| i as f64);
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].index, 1);
        assert_eq!(l[0].box_px, [2, 3, 6, 7]);
        assert_eq!(l[0].visible_px, 3);
        assert!((l[0].visible_fraction - 0.25).abs() < 1e-12);
        assert!(l[0].ignore);
    }

    /// A 16 x 16 frame of grey noise around 110 (102 to 118 in steps of 4;
    /// side-by-side pixels differ by 8 or 12, mostly 8: a noise of about
    /// 8.4 grey levels) with a 5 x 5 deer of `deer_grey` in the middle, a
    /// second deer of 255 beside it, and, with `trunk`, a white trunk
    /// standing in its surround. Neither is noise around the first deer.
    fn deer_in_noise(deer_grey: u8, trunk: bool) -> Vec<DeerLabel> {
        let w = 16usize;
        let (first, second) = (Id::new(Class::Deer, 1).0, Id::new(Class::Deer, 2).0);
        let tree = Id::new(Class::Tree, 0).0;
        let mut ids = vec![0u32; w * w];
        let mut rgb = vec![0u8; w * w * 3];
        for y in 0..w {
            for x in 0..w {
                let k = y * w + x;
                let noise = 102 + 4 * ((x * 7 + y * 13) % 5) as u8;
                let (id, v) = if (5..10).contains(&x) && (5..10).contains(&y) {
                    (first, deer_grey)
                } else if x == 11 && (5..10).contains(&y) {
                    (second, 255)
                } else if trunk && (2..4).contains(&x) {
                    (tree, 250)
                } else {
                    (0, noise)
                };
                ids[k] = id;
                rgb[k * 3..k * 3 + 3].fill(v);
            }
        }
        labels(&rgb, &ids, &ids, w as u32, 2, |_| 1.0)
    }

    fn assert_snr(l: &DeerLabel, want: f64) {
        assert!(
            (l.contrast_snr - want).abs() < 0.01,
            "{} against {want}",
            l.contrast_snr
        );
    }

    #[test]
    fn a_deer_fainter_than_the_rose_criterion_is_ignored() {
        // 25 pixels 6 grey levels off the surround's median (110) in a
        // noise of 8 / (0.6745 sqrt 2) = 8.39: 6 / 8.39 x 5 = 3.6, under 5.
        let faint = deer_in_noise(116, false);
        assert_snr(&faint[0], 3.576);
        assert!(faint[0].ignore);
        // 12 off: 7.2.
        let seen = deer_in_noise(122, false);
        assert_snr(&seen[0], 7.152);
        assert!(!seen[0].ignore);
        assert_eq!(seen[0].visible_px, 25);
        // The second deer, 5 pixels of white: seen, but too small to count.
        assert!(seen[1].contrast_snr > 20.0 && seen[1].ignore);
        // A white trunk filling a quarter of its surround moves the
        // surround's median by one step of the noise (110 to 114) and not
        // the noise at all: 16 levels off gives 9.5 without it and 7.2 with
        // it. (With the surround's mean and standard deviation, about 144
        // and 60, it would be 1.5: ignored.)
        let alone = deer_in_noise(126, false);
        assert_snr(&alone[0], 9.537);
        let by_trunk = deer_in_noise(126, true);
        assert_snr(&by_trunk[0], 7.152);
        assert!(!by_trunk[0].ignore);
    }

    #[test]
    fn a_half_covered_pixel_gets_half_the_light() {
        // 4 x 4 drawn at 2x: the left half of the left output pixel's block
        // white, the rest black; ids from the block's centre.
        let mut rgb = vec![0u8; 4 * 4 * 3];
        for y in 0..4 {
            for c in 0..3 {
                rgb[(y * 4) * 3 + c] = 255;
            }
        }
        let raw = crate::gpu::RawFrame {
            width: 4,
            height: 4,
            rgb,
            ids: (0..16).collect(),
            depth: (0..16).map(|v| v as f32).collect(),
            ids_alone: vec![0; 16],
        };
        let d = downsample(raw, 2);
        assert_eq!((d.width, d.height), (2, 2));
        // Half the light is sRGB 188, not 128.
        assert_eq!(&d.rgb[0..3], &[188, 188, 188]);
        assert_eq!(&d.rgb[3..6], &[0, 0, 0]);
        assert_eq!(d.ids, vec![5, 7, 13, 15]);
        assert_eq!(d.depth[3], 15.0);
    }
}
