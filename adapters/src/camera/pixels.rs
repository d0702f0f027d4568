//! Camera pixel formats to RGB: packed YUYV (4:2:2, what most UVC cameras
//! send), planar YUV 4:2:0 / 4:2:2 / 4:4:4 (Y4M files), 8-bit grey (infrared
//! night cameras) and packed RGB with a row stride. BT.601 coefficients,
//! limited (video) range unless told full, chroma shared by the pixels it
//! covers; the same arithmetic as OpenCV's `cvtColor`, which the tests
//! compare with. Pure functions on byte slices: never reads a device.

use crate::onnx::RgbImage;

/// How luma and chroma codes map to light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    /// Y in 16..=235, chroma in 16..=240 (cameras, video files).
    Limited,
    /// All of 0..=255 (JPEG-style).
    Full,
}

/// One pixel's BT.601 YUV to RGB.
#[inline]
fn yuv_to_rgb(y: u8, u: u8, v: u8, range: Range) -> [u8; 3] {
    let (yf, k) = match range {
        Range::Limited => (
            (f32::from(y) - 16.0).max(0.0) * 1.164,
            [1.596, 0.391, 0.813, 2.018],
        ),
        Range::Full => (f32::from(y), [1.402, 0.344_136, 0.714_136, 1.772]),
    };
    let (u, v) = (f32::from(u) - 128.0, f32::from(v) - 128.0);
    let c = |x: f32| x.round().clamp(0.0, 255.0) as u8;
    [
        c(yf + k[0] * v),
        c(yf - k[1] * u - k[2] * v),
        c(yf + k[3] * u),
    ]
}

/// Why a buffer cannot be converted.
fn short(what: &str, need: usize, got: usize) -> String {
    format!("{what}: the frame needs {need} bytes, the buffer has {got}")
}

/// A packed frame, row by row: the first `row_bytes` of each
/// `stride`-byte row go to `px` with the row's `width` RGB pixels to fill.
fn packed(
    data: &[u8],
    (width, height): (u32, u32),
    stride: usize,
    row_bytes: usize,
    what: &str,
    mut px: impl FnMut(&[u8], &mut [u8]),
) -> Result<RgbImage, String> {
    let (w, h) = (width as usize, height as usize);
    let stride = stride.max(row_bytes);
    let need = stride * h.saturating_sub(1) + row_bytes;
    if w == 0 || h == 0 || data.len() < need {
        return Err(short(what, need, data.len()));
    }
    let mut out = vec![0u8; w * h * 3];
    for (r, dst) in out.chunks_exact_mut(w * 3).enumerate() {
        px(&data[r * stride..r * stride + row_bytes], dst);
    }
    Ok(RgbImage {
        width,
        height,
        data: out,
    })
}

/// Packed YUYV (Y0 U Y1 V per two pixels), `stride` bytes a row.
pub fn yuyv(
    data: &[u8],
    width: u32,
    height: u32,
    stride: usize,
    range: Range,
) -> Result<RgbImage, String> {
    let row = (width as usize).div_ceil(2) * 4;
    packed(data, (width, height), stride, row, "YUYV", |src, dst| {
        for (x, px) in dst.chunks_exact_mut(3).enumerate() {
            let q = &src[(x / 2) * 4..(x / 2) * 4 + 4];
            let y = if x % 2 == 0 { q[0] } else { q[2] };
            px.copy_from_slice(&yuv_to_rgb(y, q[1], q[3], range));
        }
    })
}

/// Chroma subsampling of planar YUV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chroma {
    /// Half width, half height (4:2:0).
    C420,
    /// Half width, full height (4:2:2).
    C422,
    /// Full resolution (4:4:4).
    C444,
    /// Luma only.
    Mono,
}

impl Chroma {
    /// Width and height of each chroma plane.
    pub fn plane(self, w: usize, h: usize) -> (usize, usize) {
        match self {
            Chroma::C420 => (w.div_ceil(2), h.div_ceil(2)),
            Chroma::C422 => (w.div_ceil(2), h),
            Chroma::C444 => (w, h),
            Chroma::Mono => (0, 0),
        }
    }

    /// Bytes of one frame: the Y plane then U then V.
    pub fn frame_len(self, w: usize, h: usize) -> usize {
        let (cw, ch) = self.plane(w, h);
        w * h + 2 * cw * ch
    }
}

/// Planar YUV (Y plane, then U, then V, no padding) as in a Y4M frame.
pub fn planar(
    data: &[u8],
    width: u32,
    height: u32,
    chroma: Chroma,
    range: Range,
) -> Result<RgbImage, String> {
    let (w, h) = (width as usize, height as usize);
    let need = chroma.frame_len(w, h);
    if w == 0 || h == 0 || data.len() < need {
        return Err(short("planar YUV", need, data.len()));
    }
    if chroma == Chroma::Mono {
        return grey(&data[..w * h], width, height, w, range);
    }
    let (cw, ch) = chroma.plane(w, h);
    let (ys, rest) = data.split_at(w * h);
    let (us, vs) = rest.split_at(cw * ch);
    let (sx, sy) = (w / cw.max(1), h / ch.max(1));
    let mut out = vec![0u8; w * h * 3];
    for (r, dst) in out.chunks_exact_mut(w * 3).enumerate() {
        let crow = (r / sy.max(1)).min(ch - 1) * cw;
        for (x, px) in dst.chunks_exact_mut(3).enumerate() {
            let c = crow + (x / sx.max(1)).min(cw - 1);
            px.copy_from_slice(&yuv_to_rgb(ys[r * w + x], us[c], vs[c], range));
        }
    }
    Ok(RgbImage {
        width,
        height,
        data: out,
    })
}

/// 8-bit grey, `stride` bytes a row, to grey RGB. Limited range is
/// stretched to 0..=255, as for the luma of a colour frame.
pub fn grey(
    data: &[u8],
    width: u32,
    height: u32,
    stride: usize,
    range: Range,
) -> Result<RgbImage, String> {
    packed(
        data,
        (width, height),
        stride,
        width as usize,
        "grey",
        |src, dst| {
            for (px, &y) in dst.chunks_exact_mut(3).zip(src) {
                px.fill(yuv_to_rgb(y, 128, 128, range)[1]);
            }
        },
    )
}

/// Packed RGB24, `stride` bytes a row; `bgr` swaps red and blue.
pub fn rgb24(
    data: &[u8],
    width: u32,
    height: u32,
    stride: usize,
    bgr: bool,
) -> Result<RgbImage, String> {
    let row = width as usize * 3;
    packed(data, (width, height), stride, row, "RGB24", |src, dst| {
        if bgr {
            for (px, p) in dst.chunks_exact_mut(3).zip(src.chunks_exact(3)) {
                px.copy_from_slice(&[p[2], p[1], p[0]]);
            }
        } else {
            dst.copy_from_slice(src);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limited_range_black_white_and_primaries() {
        assert_eq!(yuv_to_rgb(16, 128, 128, Range::Limited), [0, 0, 0]);
        assert_eq!(yuv_to_rgb(235, 128, 128, Range::Limited), [255, 255, 255]);
        // BT.601 red: Y 81, U 90, V 240.
        let red = yuv_to_rgb(81, 90, 240, Range::Limited);
        assert!(red[0] >= 253 && red[1] <= 2 && red[2] <= 2, "{red:?}");
        assert_eq!(yuv_to_rgb(0, 128, 128, Range::Full), [0, 0, 0]);
        assert_eq!(yuv_to_rgb(255, 128, 128, Range::Full), [255, 255, 255]);
    }

    #[test]
    fn yuyv_pairs_share_chroma_and_honour_stride() {
        // Two rows of two pixels, with 4 bytes of padding a row.
        let data = [16, 128, 235, 128, 9, 9, 9, 9, 235, 128, 16, 128, 9, 9, 9, 9];
        let img = yuyv(&data, 2, 2, 8, Range::Limited).expect("converts");
        assert_eq!(
            img.data,
            vec![0, 0, 0, 255, 255, 255, 255, 255, 255, 0, 0, 0]
        );
        let err = yuyv(&data[..10], 2, 2, 8, Range::Limited).expect_err("too short");
        assert!(err.contains("needs 12 bytes"), "{err}");
    }

    #[test]
    fn planar_420_odd_sizes_use_the_last_chroma_sample() {
        let (w, h) = (3usize, 3usize);
        let len = Chroma::C420.frame_len(w, h);
        assert_eq!(len, 9 + 2 * 4);
        let mut data = vec![235u8; 9];
        data.extend([128u8; 8]);
        let img = planar(&data, 3, 3, Chroma::C420, Range::Limited).expect("converts");
        assert!(img.data.iter().all(|&b| b == 255));
        assert!(planar(&data[..16], 3, 3, Chroma::C420, Range::Limited).is_err());
    }

    #[test]
    fn grey_and_rgb_rows() {
        let img = grey(&[0, 255, 7, 128, 64, 7], 2, 2, 3, Range::Full).expect("converts");
        assert_eq!(
            img.data,
            vec![0, 0, 0, 255, 255, 255, 128, 128, 128, 64, 64, 64]
        );
        let img = rgb24(&[1, 2, 3, 4, 5, 6], 2, 1, 6, true).expect("converts");
        assert_eq!(img.data, vec![3, 2, 1, 6, 5, 4]);
    }
}
