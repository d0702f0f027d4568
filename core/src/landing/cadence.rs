//! The downward camera's cadence as the landing sees it: how old a fix
//! gets before the next one arrives (its frame's lateness when it came,
//! plus the time to the next frame). The landing's time windows (what
//! counts as a fresh fix, the trend a touchdown is judged by, the servo's
//! fits) were set for a camera whose fixes are at most [`NOMINAL_S`] old
//! when the next comes (a frame every 0.1 s, 0.1 s late: PX4 SITL's
//! rendered camera at speed factor 1-2). A slower or later camera
//! stretches them by as much, so that the newest fix such a camera can
//! give still counts as fresh: against PX4 SITL at speed factor 5 this
//! machine's camera gave a fix every 0.28 s, 0.28 s late, and with the
//! windows unstretched no fix was ever fresh enough to touch down on (the
//! drone hovered centred 0.36 m over the tag until the attempt timed out,
//! three times, and landed beside the dock). Stretched, 5 of 6 such
//! landings came down on the pad where 0 of 5 had, but 5-16 cm from its
//! centre: a camera this slow lands, not precisely.
//!
//! Pure: the frames' times come in; no clock.

use std::collections::VecDeque;

/// The oldest a fix gets before the next one arrives, for the camera the
/// windows were set for, s.
pub const NOMINAL_S: f64 = 0.2;

/// The fixes the cadence is the median of (a frame the tag was missed in
/// now and then does not stretch the windows).
const KEPT: usize = 9;

/// Fewest fixes before the cadence is judged (until then, nominal).
const MIN_KEPT: usize = 3;

/// A camera this much slower than nominal stretches no further: no fix
/// older than 0.75 s (this times the default `fresh_fix_s`, more than the
/// touchdown's drop takes) ever counts as fresh; a camera slower than that
/// is too slow to land by, and the attempt's own timeouts say so.
pub const MAX_STRETCH: f64 = 2.5;

/// The camera's cadence, from the fixes seen.
#[derive(Debug, Clone, Default)]
pub struct Cadence {
    /// When the newest fix's frame was taken, and how late it came.
    last: Option<(f64, f64)>,
    /// How old each fix got before the next arrived, newest last.
    worst_ages: VecDeque<f64>,
}

impl Cadence {
    /// A fix from a frame taken at `taken_s` that reached the landing
    /// `age_s` after it was taken.
    pub fn observe(&mut self, taken_s: f64, age_s: f64) {
        if !(taken_s.is_finite() && age_s.is_finite()) {
            return;
        }
        let age_s = age_s.max(0.0);
        match self.last {
            // The previous fix was the newest until this one came.
            Some((prev, _)) if taken_s > prev => {
                self.worst_ages.push_back(taken_s + age_s - prev);
                if self.worst_ages.len() > KEPT {
                    self.worst_ages.pop_front();
                }
                self.last = Some((taken_s, age_s));
            }
            // Older than one already seen: it says nothing of the cadence.
            Some(_) => {}
            None => self.last = Some((taken_s, age_s)),
        }
    }

    /// The median of how old a fix gets before the next comes, s (nominal
    /// until a few fixes have been seen).
    pub fn worst_age_s(&self) -> f64 {
        if self.worst_ages.len() < MIN_KEPT {
            return NOMINAL_S;
        }
        let mut v: Vec<f64> = self.worst_ages.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }

    /// How much the landing's time windows stretch for this camera: 1 for
    /// a camera at nominal or faster, up to [`MAX_STRETCH`].
    pub fn stretch(&self) -> f64 {
        (self.worst_age_s() / NOMINAL_S).clamp(1.0, MAX_STRETCH)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(every_s: f64, late_s: f64, frames: usize) -> Cadence {
        let mut c = Cadence::default();
        for k in 0..frames {
            c.observe(k as f64 * every_s, late_s);
        }
        c
    }

    fn about(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn a_camera_at_nominal_or_faster_stretches_nothing() {
        assert!(about(camera(0.1, 0.1, 20).stretch(), 1.0));
        assert_eq!(camera(0.1, 0.0, 20).stretch(), 1.0);
        assert_eq!(camera(0.033, 0.05, 20).stretch(), 1.0);
        // Too few fixes to judge.
        assert_eq!(camera(0.5, 0.5, 2).stretch(), 1.0);
    }

    #[test]
    fn a_slow_late_camera_stretches_by_how_old_its_fixes_get() {
        let c = camera(0.2, 0.2, 20);
        assert!(about(c.worst_age_s(), 0.4), "{}", c.worst_age_s());
        assert!(about(c.stretch(), 2.0));
        // PX4 SITL's at speed factor 5 here: as far as it stretches.
        let c = camera(0.28, 0.28, 20);
        assert!(about(c.worst_age_s(), 0.56), "{}", c.worst_age_s());
        assert_eq!(c.stretch(), MAX_STRETCH);
        assert_eq!(camera(2.0, 1.0, 20).stretch(), MAX_STRETCH);
    }

    #[test]
    fn a_missed_frame_now_and_then_stretches_nothing() {
        let mut c = Cadence::default();
        for k in 0..40 {
            // The tag missed in one frame of five.
            if k % 5 != 4 {
                c.observe(f64::from(k) * 0.1, 0.1);
            }
        }
        assert!(about(c.stretch(), 1.0), "{}", c.stretch());
    }

    #[test]
    fn fixes_out_of_order_or_broken_are_ignored() {
        let mut c = camera(0.1, 0.1, 10);
        c.observe(0.2, 0.1);
        c.observe(f64::NAN, 0.1);
        c.observe(5.0, f64::INFINITY);
        assert!(about(c.stretch(), 1.0));
        assert_eq!(c.worst_ages.len(), 9);
    }
}
