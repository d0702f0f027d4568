//! Telling a greyscale infrared night frame from a colour one, by its
//! pixels, and the confidence threshold each gets.
//!
//! A model's confidences run differently under the infrared illuminator
//! than by day, so a card may hold a threshold per light
//! ([`Thresholds`]); the detector reads the light of each frame
//! ([`light_of`]) and applies that light's. The rule is the one
//! `scripts/eval/real_dataset.py` marks the real validation set's frames by,
//! so a threshold chosen on that set's night frames is applied to the
//! frames it was chosen for. Reads pixels only; never decides what a
//! detection means.

use super::image::RgbImage;
use serde::Serialize;

/// A frame whose colour channels differ by less than this on average
/// (mean absolute difference of red and green, and of green and blue, on
/// 0..255) is a greyscale infrared night frame: `GREY_LIMIT` in
/// `scripts/eval/real_dataset.py`.
pub const GREY_LIMIT: f64 = 4.0;

/// Pixels sampled at most: a grid this dense gives the mean to well under
/// one grey level on any camera frame, in a fraction of a millisecond.
const MAX_SAMPLES: usize = 1 << 16;

/// The light a frame was taken in, as its pixels show it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Light {
    /// A colour frame (day and dusk).
    Day,
    /// A greyscale frame: the camera's infrared illuminator at night.
    Night,
}

impl Light {
    /// The name datasets and reports use: `day` or `night`.
    pub fn name(self) -> &'static str {
        match self {
            Light::Day => "day",
            Light::Night => "night",
        }
    }
}

/// The mean absolute difference between neighbouring colour channels
/// (red-green and green-blue, averaged), 0..255, over a grid of at most
/// [`MAX_SAMPLES`] pixels. 0 for an empty image.
pub fn channel_difference(img: &RgbImage) -> f64 {
    let (w, h) = (img.width as usize, img.height as usize);
    if w == 0 || h == 0 || img.data.len() < 3 * w * h {
        return 0.0;
    }
    // The same step across and down, so the grid covers the frame evenly.
    let step = ((w * h) as f64 / MAX_SAMPLES as f64).sqrt().ceil().max(1.0) as usize;
    let (mut sum, mut n) = (0u64, 0u64);
    for y in (0..h).step_by(step) {
        let row = &img.data[3 * w * y..3 * w * (y + 1)];
        for px in row.chunks_exact(3).step_by(step) {
            let (r, g, b) = (i32::from(px[0]), i32::from(px[1]), i32::from(px[2]));
            sum += u64::from((r - g).unsigned_abs() + (g - b).unsigned_abs());
            n += 1;
        }
    }
    sum as f64 / (2 * n) as f64
}

/// The light of a frame: night when its channels (nearly) agree.
pub fn light_of(img: &RgbImage) -> Light {
    if channel_difference(img) < GREY_LIMIT {
        Light::Night
    } else {
        Light::Day
    }
}

/// The confidence threshold for each light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Thresholds {
    /// For colour frames.
    pub day: f64,
    /// For greyscale infrared frames.
    pub night: f64,
}

impl Thresholds {
    /// One threshold for every light.
    pub fn one(t: f64) -> Thresholds {
        Thresholds { day: t, night: t }
    }

    /// Whether every light gets the same threshold (then no frame needs
    /// its light read).
    pub fn is_one(&self) -> bool {
        self.day == self.night
    }

    /// The threshold of a light.
    pub fn of(&self, light: Light) -> f64 {
        match light {
            Light::Day => self.day,
            Light::Night => self.night,
        }
    }

    /// The threshold of a frame: its light's, reading the light (and
    /// giving it) only when the two differ.
    pub fn for_frame(&self, img: &RgbImage) -> (Option<Light>, f64) {
        if self.is_one() {
            (None, self.day)
        } else {
            let light = light_of(img);
            (Some(light), self.of(light))
        }
    }

    /// The lower of the two: the floor below which no light keeps a
    /// detection.
    pub fn lowest(&self) -> f64 {
        self.day.min(self.night)
    }
}

impl std::fmt::Display for Thresholds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_one() {
            write!(f, "{:.3}", self.day)
        } else {
            write!(f, "{:.3} by day, {:.3} at night", self.day, self.night)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, px: impl Fn(u32, u32) -> [u8; 3]) -> RgbImage {
        let mut data = Vec::with_capacity((3 * w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                data.extend_from_slice(&px(x, y));
            }
        }
        RgbImage {
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn grey_frames_are_night_and_colour_frames_day() {
        let grey = image(640, 480, |x, y| {
            let v = ((x + y) % 256) as u8;
            [v, v, v]
        });
        assert_eq!(channel_difference(&grey), 0.0);
        assert_eq!(light_of(&grey), Light::Night);
        // Green grass with a brown deer: far over the limit.
        let field = image(640, 480, |x, _| {
            if x < 40 {
                [140, 100, 60]
            } else {
                [60, 120, 40]
            }
        });
        assert!(channel_difference(&field) > 20.0);
        assert_eq!(light_of(&field), Light::Day);
        // A grey frame with JPEG-like noise of a level or two stays night.
        let noisy = image(1920, 1080, |x, y| {
            let v = ((x * 7 + y * 3) % 200) as u8;
            [v, v.saturating_add(((x + y) % 3) as u8), v]
        });
        assert!(channel_difference(&noisy) < GREY_LIMIT);
        assert_eq!(light_of(&noisy), Light::Night);
    }

    #[test]
    fn the_sampled_mean_is_the_full_mean_on_an_even_pattern() {
        // |r-g| = 10 and |g-b| = 0 on every pixel: the mean is 5 on any grid.
        let img = image(4000, 3000, |_, _| [110, 100, 100]);
        assert_eq!(channel_difference(&img), 5.0);
        let empty = RgbImage {
            width: 0,
            height: 0,
            data: Vec::new(),
        };
        assert_eq!(channel_difference(&empty), 0.0);
    }

    #[test]
    fn each_light_gets_its_threshold() {
        let t = Thresholds {
            day: 0.53,
            night: 0.58,
        };
        let grey = image(8, 8, |_, _| [90, 90, 90]);
        let colour = image(8, 8, |_, _| [90, 140, 60]);
        assert_eq!(t.for_frame(&grey), (Some(Light::Night), 0.58));
        assert_eq!(t.for_frame(&colour), (Some(Light::Day), 0.53));
        assert_eq!(t.lowest(), 0.53);
        assert!(!t.is_one());
        assert_eq!(t.to_string(), "0.530 by day, 0.580 at night");
        let one = Thresholds::one(0.4);
        assert_eq!(one.for_frame(&grey), (None, 0.4));
        assert_eq!(one.to_string(), "0.400");
    }
}
