//! A rendered frame and its labels: per deer, the box of its visible pixels
//! in the id mask, its visible fraction, its distance, and whether it is too
//! small or too hidden to count (marked `ignore`, for the evaluation).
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
    /// Distance from the camera to the deer's middle, metres.
    pub distance_m: f64,
    /// Too small or too hidden to be seen: not a training target, and the
    /// evaluation ignores it.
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

/// Labels of `deer` deer from the full and deer-only id masks; `distance`
/// gives each deer's distance from the camera.
pub fn labels(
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
        out.push(DeerLabel {
            index: i,
            box_px: b,
            visible_px: n,
            alone_px: na.max(n),
            visible_fraction: fraction,
            distance_m: distance(i),
            ignore: n < MIN_VISIBLE_PX || side < MIN_BOX_SIDE_PX || fraction < MIN_VISIBLE_FRACTION,
        });
    }
    out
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
        let l = labels(&ids, &alone, w as u32, 3, |i| i as f64);
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].index, 1);
        assert_eq!(l[0].box_px, [2, 3, 6, 7]);
        assert_eq!(l[0].visible_px, 3);
        assert!((l[0].visible_fraction - 0.25).abs() < 1e-12);
        assert!(l[0].ignore);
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
