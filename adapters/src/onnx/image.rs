//! Reading camera images from files (PNG and JPEG) into 8-bit RGB, and the
//! letterbox that fits them to the model's square input as Ultralytics
//! does (keep the aspect, pad with grey 114, centred).

use std::path::Path;

/// An 8-bit RGB image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// 3 bytes a pixel.
    pub data: Vec<u8>,
}

/// Why an image could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be read.
    #[error("{path}: {reason}")]
    Io {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
    /// The bytes are not an image GUARD reads.
    #[error("{path}: not a readable image: {reason}")]
    Format {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
}

/// Whether a path names a PNG or JPEG file by its extension.
pub fn is_image_path(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

/// Largest side accepted, pixels.
pub const MAX_SIDE: u32 = 16_384;

impl RgbImage {
    /// Reads a PNG or JPEG file (told apart by their signatures).
    pub fn read(path: &Path) -> Result<RgbImage, ImageError> {
        let bytes = std::fs::read(path).map_err(|e| ImageError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::decode(&bytes).map_err(|reason| ImageError::Format {
            path: path.display().to_string(),
            reason,
        })
    }

    /// Decodes PNG or JPEG bytes.
    pub fn decode(bytes: &[u8]) -> Result<RgbImage, String> {
        let img = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            decode_png(bytes)?
        } else if bytes.starts_with(&[0xff, 0xd8]) {
            decode_jpeg(bytes)?
        } else {
            return Err("neither PNG nor JPEG".into());
        };
        if img.width == 0 || img.height == 0 || img.width > MAX_SIDE || img.height > MAX_SIDE {
            return Err(format!(
                "size {} x {} is out of range",
                img.width, img.height
            ));
        }
        Ok(img)
    }
}

fn decode_png(bytes: &[u8]) -> Result<RgbImage, String> {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(|e| e.to_string())?;
    let (w, h) = (reader.info().width, reader.info().height);
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("size {w} x {h} is out of range"));
    }
    let mut buf = vec![0; reader.output_buffer_size().ok_or("image too large")?];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let px = &buf[..info.buffer_size()];
    let data = match info.color_type {
        png::ColorType::Rgb => px.to_vec(),
        png::ColorType::Rgba => px
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        png::ColorType::Grayscale => px.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => px
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0]])
            .collect(),
        png::ColorType::Indexed => return Err("indexed colour was not expanded".into()),
    };
    Ok(RgbImage {
        width: w,
        height: h,
        data,
    })
}

fn decode_jpeg(bytes: &[u8]) -> Result<RgbImage, String> {
    let mut dec = jpeg_decoder::Decoder::new(std::io::Cursor::new(bytes));
    dec.read_info().map_err(|e| e.to_string())?;
    let info = dec.info().ok_or("no JPEG header")?;
    let (w, h) = (u32::from(info.width), u32::from(info.height));
    // Before decoding: a header may claim up to 65535 x 65535.
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("size {w} x {h} is out of range"));
    }
    match info.pixel_format {
        jpeg_decoder::PixelFormat::RGB24 | jpeg_decoder::PixelFormat::L8 => {}
        jpeg_decoder::PixelFormat::L16 => {
            return Err("lossless JPEG of more than 8 bits is not supported".into());
        }
        jpeg_decoder::PixelFormat::CMYK32 => return Err("CMYK JPEG is not supported".into()),
    }
    let px = dec.decode().map_err(|e| e.to_string())?;
    let data = match info.pixel_format {
        jpeg_decoder::PixelFormat::L8 => px.iter().flat_map(|&g| [g, g, g]).collect(),
        _ => px,
    };
    Ok(RgbImage {
        width: w,
        height: h,
        data,
    })
}

/// How an image was fitted into the model's input: scale, then offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// Input pixels per image pixel.
    pub scale: f64,
    /// Left padding, input pixels.
    pub pad_x: f64,
    /// Top padding, input pixels.
    pub pad_y: f64,
    /// Resized width and height inside the input.
    pub inner: (usize, usize),
}

impl Letterbox {
    /// The letterbox of a `w` x `h` image into a `side` x `side` input
    /// (Ultralytics' rounding).
    pub fn of(w: u32, h: u32, side: usize) -> Letterbox {
        let s = side as f64;
        let r = (s / f64::from(h)).min(s / f64::from(w));
        let (nw, nh) = (
            (f64::from(w) * r).round() as usize,
            (f64::from(h) * r).round() as usize,
        );
        let (dw, dh) = ((s - nw as f64) / 2.0, (s - nh as f64) / 2.0);
        Letterbox {
            scale: r,
            pad_x: (dw - 0.1).round(),
            pad_y: (dh - 0.1).round(),
            inner: (nw, nh),
        }
    }

    /// An input-pixel box mapped back onto the image, clipped to it.
    pub fn unmap(&self, b: [f64; 4], w: u32, h: u32) -> [f64; 4] {
        let (w, h) = (f64::from(w), f64::from(h));
        [
            ((b[0] - self.pad_x) / self.scale).clamp(0.0, w),
            ((b[1] - self.pad_y) / self.scale).clamp(0.0, h),
            ((b[2] - self.pad_x) / self.scale).clamp(0.0, w),
            ((b[3] - self.pad_y) / self.scale).clamp(0.0, h),
        ]
    }
}

/// Fills `out` (3 planes of `side` x `side`, RGB, 0..1) with the image
/// letterboxed: bilinear resampling with pixel centres aligned (OpenCV's
/// INTER_LINEAR, as Ultralytics uses), grey 114 around.
pub fn letterbox_into(img: &RgbImage, side: usize, out: &mut [f32]) -> Letterbox {
    let lb = Letterbox::of(img.width, img.height, side);
    let plane = side * side;
    let grey = 114.0 / 255.0;
    let (nw, nh) = lb.inner;
    let (px, py) = (lb.pad_x as usize, lb.pad_y as usize);
    if (nw, nh) != (side, side) {
        // Grey where the picture does not reach.
        out[..3 * plane].fill(grey);
    }
    let (w, h) = (img.width as usize, img.height as usize);
    let inv = 1.0 / 255.0;
    if (nw, nh) == (w, h) {
        // Already the input's scale: copy into the planes.
        for y in 0..h.min(side - py) {
            let src = &img.data[y * w * 3..(y + 1) * w * 3];
            let row = (py + y) * side + px;
            for (x, p) in src.chunks_exact(3).enumerate().take(side - px) {
                out[row + x] = f32::from(p[0]) * inv;
                out[plane + row + x] = f32::from(p[1]) * inv;
                out[2 * plane + row + x] = f32::from(p[2]) * inv;
            }
        }
        return lb;
    }
    let (sx, sy) = (w as f64 / nw as f64, h as f64 / nh as f64);
    // Column weights once per row pass.
    let cols: Vec<(usize, usize, f32)> = (0..nw)
        .map(|x| {
            let fx = ((x as f64 + 0.5) * sx - 0.5).max(0.0);
            let x0 = (fx.floor() as usize).min(w - 1);
            let x1 = (x0 + 1).min(w - 1);
            (x0, x1, (fx - x0 as f64) as f32)
        })
        .collect();
    // Separable: each source row is blended across once, into the planes'
    // layout, and kept while the next output rows still need it; an
    // output row is then the blend of two such rows (the same arithmetic
    // as blending the four pixels, in the same order).
    let ncols = nw.min(side - px);
    let across = |r: &[u8], dst: &mut [f32]| {
        for (x, &(x0, x1, tx)) in cols.iter().enumerate().take(ncols) {
            for c in 0..3 {
                dst[c * ncols + x] =
                    f32::from(r[x0 * 3 + c]) * (1.0 - tx) + f32::from(r[x1 * 3 + c]) * tx;
            }
        }
    };
    let row_of = |y: usize| &img.data[y * w * 3..(y + 1) * w * 3];
    let (mut upper, mut lower) = (vec![0f32; 3 * ncols], vec![0f32; 3 * ncols]);
    let (mut upper_y, mut lower_y) = (usize::MAX, usize::MAX);
    for y in 0..nh.min(side - py) {
        let fy = ((y as f64 + 0.5) * sy - 0.5).max(0.0);
        let y0 = (fy.floor() as usize).min(h - 1);
        let y1 = (y0 + 1).min(h - 1);
        let ty = (fy - y0 as f64) as f32;
        if upper_y != y0 {
            if lower_y == y0 {
                std::mem::swap(&mut upper, &mut lower);
                lower_y = usize::MAX;
            } else {
                across(row_of(y0), &mut upper);
            }
            upper_y = y0;
        }
        if lower_y != y1 {
            across(row_of(y1), &mut lower);
            lower_y = y1;
        }
        let row = (py + y) * side + px;
        for c in 0..3 {
            let dst = &mut out[c * plane + row..c * plane + row + ncols];
            let (a, b) = (
                &upper[c * ncols..(c + 1) * ncols],
                &lower[c * ncols..(c + 1) * ncols],
            );
            for ((o, &a), &b) in dst.iter_mut().zip(a).zip(b) {
                *o = (a * (1.0 - ty) + b * ty) * inv;
            }
        }
    }
    lb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letterbox_of_a_wide_image_pads_top_and_bottom() {
        let lb = Letterbox::of(640, 480, 320);
        assert_eq!(lb.scale, 0.5);
        assert_eq!(lb.inner, (320, 240));
        assert_eq!((lb.pad_x, lb.pad_y), (0.0, 40.0));
        let b = lb.unmap([10.0, 50.0, 20.0, 60.0], 640, 480);
        assert_eq!(b, [20.0, 20.0, 40.0, 40.0]);
    }

    #[test]
    fn halving_averages_two_by_two_blocks() {
        let img = RgbImage {
            width: 4,
            height: 4,
            data: (0..48).map(|i| (i * 5) as u8).collect(),
        };
        let mut out = vec![0.0; 3 * 4];
        letterbox_into(&img, 2, &mut out);
        // Red of the top-left output pixel: mean of pixels (0,0),(1,0),(0,1),(1,1).
        let want = (0.0 + 15.0 + 60.0 + 75.0) / 4.0 / 255.0;
        assert!((out[0] - want).abs() < 1e-6, "{} vs {want}", out[0]);
    }

    #[test]
    fn enlarging_is_the_plain_bilinear_blend() {
        // A 640 x 640 frame into an 800 px input, against the per-pixel
        // blend written out, value for value.
        let (w, side) = (640usize, 800usize);
        let data: Vec<u8> = (0..w * w * 3).map(|i| (i * 7919 % 251) as u8).collect();
        let img = RgbImage {
            width: w as u32,
            height: w as u32,
            data,
        };
        let mut out = vec![0.0; 3 * side * side];
        letterbox_into(&img, side, &mut out);
        let s = w as f64 / side as f64;
        let at = |x: usize, y: usize, c: usize| f32::from(img.data[(y * w + x) * 3 + c]);
        for (y, x) in [(0, 0), (1, 799), (400, 3), (799, 799), (517, 262)] {
            let fy = ((y as f64 + 0.5) * s - 0.5).max(0.0);
            let fx = ((x as f64 + 0.5) * s - 0.5).max(0.0);
            let (y0, x0) = (fy.floor() as usize, fx.floor() as usize);
            let (y1, x1) = ((y0 + 1).min(w - 1), (x0 + 1).min(w - 1));
            let (ty, tx) = ((fy - y0 as f64) as f32, (fx - x0 as f64) as f32);
            for c in 0..3 {
                let a = at(x0, y0, c) * (1.0 - tx) + at(x1, y0, c) * tx;
                let b = at(x0, y1, c) * (1.0 - tx) + at(x1, y1, c) * tx;
                let want = (a * (1.0 - ty) + b * ty) * (1.0 / 255.0);
                assert_eq!(
                    out[c * side * side + y * side + x],
                    want,
                    "({x}, {y}) channel {c}"
                );
            }
        }
    }

    #[test]
    fn an_image_of_the_input_size_is_copied_exactly() {
        let img = RgbImage {
            width: 2,
            height: 2,
            data: vec![0, 51, 102, 153, 204, 255, 10, 20, 30, 40, 50, 60],
        };
        let mut out = vec![0.0; 12];
        let lb = letterbox_into(&img, 2, &mut out);
        assert_eq!(lb.scale, 1.0);
        assert!((out[1] - 153.0 / 255.0).abs() < 1e-7);
        assert!((out[4 + 1] - 204.0 / 255.0).abs() < 1e-7);
        assert!((out[8 + 3] - 60.0 / 255.0).abs() < 1e-7);
    }

    #[test]
    fn garbage_is_refused_with_a_reason() {
        assert!(RgbImage::decode(b"hello").is_err_and(|e| e.contains("neither PNG nor JPEG")));
        assert!(RgbImage::decode(b"\x89PNG\r\n\x1a\nbroken").is_err());
        assert!(RgbImage::decode(&[0xff, 0xd8, 0, 1, 2]).is_err());
    }
}
