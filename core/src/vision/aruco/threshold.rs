//! Adaptive thresholding (OpenCV's `ADAPTIVE_THRESH_MEAN_C`, inverted): a
//! pixel is dark when it is darker than the mean of the window around it by
//! more than a constant, so the tag's black border stands out under any
//! light. Means come from one integral image for every window size.

use super::GreyImage;

/// Sums of the image over rectangles in constant time.
pub struct Integral {
    width: usize,
    height: usize,
    /// `(width + 1) * (height + 1)` running sums, modulo 2^32: a window's
    /// sum, the difference of four, is exact while it is below 2^32 (any
    /// window of fewer than 16 million pixels), in half the memory of u64
    /// and twice the lanes.
    sums: Vec<u32>,
}

impl Integral {
    /// The integral image of `img`.
    pub fn new(img: &GreyImage) -> Self {
        let (w, h) = (img.width, img.height);
        let mut sums = vec![0u32; (w + 1) * (h + 1)];
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row = row.wrapping_add(u32::from(img.data[y * w + x]));
                sums[(y + 1) * (w + 1) + x + 1] = sums[y * (w + 1) + x + 1].wrapping_add(row);
            }
        }
        Integral {
            width: w,
            height: h,
            sums,
        }
    }

    /// The mean over the window of side `win` centred on (x, y), clipped to
    /// the image (OpenCV replicates the edge instead; the difference is
    /// confined to the outer `win / 2` pixels, where no candidate is kept).
    pub fn mean(&self, x: usize, y: usize, win: usize) -> f64 {
        let (sum, area) = self.window(x, y, win);
        sum as f64 / area as f64
    }

    /// The sum and the pixel count of that window (per pixel in a loop,
    /// [`dark_mask`] reads the rows of sums as slices instead: twice as
    /// fast).
    pub fn window(&self, x: usize, y: usize, win: usize) -> (u64, u64) {
        let r = win / 2;
        let (x0, y0) = (x.saturating_sub(r), y.saturating_sub(r));
        let (x1, y1) = ((x + r + 1).min(self.width), (y + r + 1).min(self.height));
        let w1 = self.width + 1;
        let s = box_sum(
            &self.sums[y0 * w1..(y0 + 1) * w1],
            &self.sums[y1 * w1..(y1 + 1) * w1],
            x0,
            x1,
        );
        (u64::from(s), ((x1 - x0) * (y1 - y0)) as u64)
    }
}

/// The sum between columns `x0..x1` of the rows of running sums `top` and
/// `bottom` (exact while below 2^32; see [`Integral`]).
#[inline]
fn box_sum(top: &[u32], bottom: &[u32], x0: usize, x1: usize) -> u32 {
    bottom[x1]
        .wrapping_sub(bottom[x0])
        .wrapping_sub(top[x1])
        .wrapping_add(top[x0])
}

/// The dark mask for one window size: 1 where the pixel is at least `c`
/// darker than its window's mean, else 0 (bytes, so that the regions'
/// runs are found eight pixels at a time). Compares `(v + c) * area` with
/// the window's sum in integers (`c` to a sixteenth of a grey level), so
/// no division per pixel.
pub fn dark_mask(img: &GreyImage, integral: &Integral, win: usize, c: f64) -> Vec<u8> {
    let (w, h) = (img.width, img.height);
    let mut out = vec![0u8; w * h];
    let r = win / 2;
    let w1 = w + 1;
    let c16 = (c * 16.0).round() as i64;
    // Inside the image by a window's half width, the window is whole: its
    // area is the same and the test fits in i32 (sums below 2^18 for the
    // windows used; wider windows take the i64 path everywhere).
    let span = 2 * r + 1;
    let fast = (span as i64).pow(2) * (16 * 255 + c16.abs()) < i64::from(i32::MAX) && w > 2 * r;
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        let top = &integral.sums[y0 * w1..(y0 + 1) * w1];
        let bottom = &integral.sums[y1 * w1..(y1 + 1) * w1];
        let rows = (y1 - y0) as i64;
        let row = &img.data[y * w..(y + 1) * w];
        let dst = &mut out[y * w..(y + 1) * w];
        let edge = |x: usize| {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let sum = i64::from(box_sum(top, bottom, x0, x1));
            let area = rows * (x1 - x0) as i64;
            u8::from((16 * i64::from(row[x]) + c16) * area <= 16 * sum)
        };
        if !fast {
            for (x, d) in dst.iter_mut().enumerate() {
                *d = edge(x);
            }
            continue;
        }
        for x in (0..r).chain(w - r..w) {
            dst[x] = edge(x);
        }
        let area = (rows * span as i64) as i32;
        let c = c16 as i32;
        let n = w - 2 * r;
        // x runs over r..w - r; the window over x - r..x + r + 1.
        let (t0, t1) = (&top[..n], &top[span..span + n]);
        let (b0, b1) = (&bottom[..n], &bottom[span..span + n]);
        for (k, d) in dst[r..w - r].iter_mut().enumerate() {
            let sum = b1[k]
                .wrapping_sub(b0[k])
                .wrapping_sub(t1[k])
                .wrapping_add(t0[k]) as i32;
            *d = u8::from((16 * i32::from(row[r + k]) + c) * area <= 16 * sum);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dark_square_on_white_is_dark_at_its_edge() {
        let (w, h) = (20, 20);
        let mut data = vec![220u8; w * h];
        for y in 5..15 {
            for x in 5..15 {
                data[y * w + x] = 20;
            }
        }
        let img = GreyImage::new(w, h, &data).expect("image");
        let integral = Integral::new(&img);
        assert!((integral.mean(10, 10, 3) - 20.0).abs() < 1e-9);
        let m = dark_mask(&img, &integral, 7, 7.0);
        assert!(m[5 * w + 5] == 1 && m[10 * w + 5] == 1);
        assert!(m[2 * w + 2] == 0 && m[4 * w + 10] == 0);
    }

    #[test]
    fn the_mask_is_the_windows_mean_less_c_everywhere_edges_included() {
        let (w, h) = (37, 23);
        let mut rng = crate::rng::Rand::new(3, 0);
        let data: Vec<u8> = (0..w * h).map(|_| (rng.uniform() * 256.0) as u8).collect();
        let img = GreyImage::new(w, h, &data).expect("image");
        let integral = Integral::new(&img);
        for win in [3, 4, 13, 23, 41, 81] {
            let m = dark_mask(&img, &integral, win, 7.0);
            for y in 0..h {
                for x in 0..w {
                    let (sum, area) = integral.window(x, y, win);
                    let want = (f64::from(data[y * w + x]) + 7.0) * area as f64 <= sum as f64;
                    assert_eq!(m[y * w + x] == 1, want, "window {win} at ({x}, {y})");
                }
            }
        }
    }
}
