//! The visual servo for the last metres of a landing on an autopilot flown
//! by velocity commands: from the camera's fixes of the tag and the
//! autopilot's own position and velocity estimates, the velocity to
//! command so that the vehicle closes on the tag and holds over it.
//!
//! Why it is more than a gain on the camera's offset: an autopilot flies a
//! velocity command in its own estimate, and that estimate's velocity can
//! disagree with the truth, and even with its own position estimate, by
//! decimetres a second. PX4 SITL's EKF2 did, by up to 0.9 m/s over a few
//! seconds, while its GPS velocity was within 0.1 m/s of the truth: a
//! proportional servo on the camera alone then settles `bias / gain` from
//! the tag, and PX4's own position hold `bias / MPC_XY_P` from its setpoint.
//! The servo's command is the true velocity wanted plus two corrections:
//! - the estimate's inconsistency: its velocity minus the rate of its own
//!   position, fitted over the last `bias_window_s` (PX4's data alone);
//! - the drift of the tag in the estimate's frame (the position estimate's
//!   error changing), fitted over the camera's fixes of the last `window_s`.
//!
//! Where the vehicle is from the tag comes from the estimate now and that
//! fit, so the camera's latency does not enter the loop.
//!
//! The corrections are not led by default (`lead_s` 0). Replayed against
//! PX4 SITL's logs, the correction led by 0.6 s was further from EKF2's
//! error 0.3 s later than the unled one, with EKF2's stock IMU noise (0.15
//! against 0.10 m/s RMS) and with it told SIH's (0.18 against 0.105), and
//! it swung the command by 0.3-0.6 m/s just before the drops that missed
//! the pad; unled, 28 of 30 SITL landings were within 10 cm.
//!
//! The offset it closes may be taken ahead by its rate (`damping_s`, 0 by
//! default): damping for an autopilot that follows commands late under a
//! slow camera (docs/landing.md, "A damped servo for a slow camera").
//!
//! Pure: time comes in with every call; no I/O, no clock.

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The servo's settings (scenario `[landing.controller.servo]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServoConfig {
    /// Gain from the offset to the tag to the velocity towards it, 1/s.
    pub gain: f64,
    /// The camera's fixes the tag's drift is fitted over: the last this
    /// many seconds.
    pub window_s: f64,
    /// The estimates the inconsistency is fitted over, s.
    pub bias_window_s: f64,
    /// The largest true horizontal speed it asks for, m/s.
    pub max_mps: f64,
    /// The largest correction it adds, m/s a component.
    pub max_correction_mps: f64,
    /// The servo steers only while its latest fix is at most this old, s.
    pub fresh_s: f64,
    /// How far ahead the corrections are taken by their change, s (0, the
    /// default: not led; see the module's notes). At most about the time
    /// the autopilot takes to follow a velocity command (0.6 s for PX4).
    pub lead_s: f64,
    /// The offset the servo closes is taken this far ahead, s, by its
    /// rate (the position estimate's own rate, less the tag's drift in
    /// it): damping, for an autopilot that follows a velocity command late
    /// (PX4 SITL about half a second), which a gain on the offset alone
    /// overshoots. 0: not taken ahead.
    pub damping_s: f64,
    /// Below this height above the pad the servo steers, m.
    pub below_m: f64,
    /// The fastest the correction may change, m/s a second a component
    /// (unset: as fast as its fits say). Its fits over a few tenths of a
    /// second swing by up to 1.8 m/s from one command to the next against
    /// PX4 SITL, where the disagreement they correct drifts by some
    /// 0.05 m/s a second.
    #[serde(default)]
    pub correction_rate_mps2: Option<f64>,
}

impl Default for ServoConfig {
    fn default() -> Self {
        ServoConfig {
            gain: 1.5,
            window_s: 0.8,
            bias_window_s: 0.3,
            max_mps: 0.8,
            max_correction_mps: 1.5,
            fresh_s: 0.4,
            lead_s: 0.0,
            damping_s: 0.0,
            below_m: 3.5,
            correction_rate_mps2: None,
        }
    }
}

impl ServoConfig {
    /// Every setting in range, or the first that is not, named.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("gain", self.gain),
            ("window_s", self.window_s),
            ("bias_window_s", self.bias_window_s),
            ("max_mps", self.max_mps),
            ("max_correction_mps", self.max_correction_mps),
            ("fresh_s", self.fresh_s),
            ("below_m", self.below_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "landing.servo.{name} = {v}: must be a positive number"
                ));
            }
        }
        if let Some(r) = self.correction_rate_mps2
            && !(r.is_finite() && r > 0.0)
        {
            return Err(format!(
                "landing.servo.correction_rate_mps2 = {r}: must be a positive number"
            ));
        }
        for (name, v) in [("lead_s", self.lead_s), ("damping_s", self.damping_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("landing.servo.{name} = {v}: must be zero or more"));
            }
        }
        Ok(())
    }
}

/// How far apart the two fits are that give the inconsistency's rate, s.
const LEAD_BASE_S: f64 = 0.2;

/// The servo's state: recent estimates and fixes.
#[derive(Debug, Clone)]
pub struct TagServo {
    cfg: ServoConfig,
    /// The integral of the velocity estimate so far.
    q: DVec3,
    /// Recent estimates: time, the autopilot's own time stamp, position,
    /// and the integral of the velocity estimate (over the stamps) minus
    /// the position (its slope is the inconsistency).
    est: VecDeque<(f64, f64, DVec3, DVec3)>,
    /// The latest velocity estimate.
    last_v: Option<DVec3>,
    /// The tag's position in the estimate's frame at the frames' times
    /// (z: the pad's height in it), newest last.
    tags: VecDeque<(f64, DVec3)>,
    /// The correction last commanded, and when.
    last_correction: Option<(f64, DVec3)>,
    /// The tag's drift in the estimate's frame last fitted, m/s.
    drift: DVec3,
    /// How much the camera's cadence stretches `fresh_s` and `window_s`
    /// (the landing controller's [`super::Cadence`]; 1 by default).
    stretch: f64,
}

/// What the servo asks for, and what it made of the fixes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCommand {
    /// The velocity to command, in the autopilot's estimate (farm axes,
    /// z up), m/s.
    pub velocity_mps: DVec3,
    /// Where the vehicle is now from the tag (x, y; z the height above
    /// it).
    pub from_tag_m: DVec3,
    /// The corrections added, m/s.
    pub correction_mps: DVec3,
    /// The tag's drift in the estimate's frame that went into them, before
    /// the lead, m/s (the rest is the estimate's inconsistency).
    pub drift_mps: DVec3,
}

impl TagServo {
    /// A servo with no estimate and no fix yet.
    pub fn new(cfg: ServoConfig) -> Self {
        TagServo {
            cfg,
            q: DVec3::ZERO,
            est: VecDeque::new(),
            last_v: None,
            tags: VecDeque::new(),
            last_correction: None,
            drift: DVec3::ZERO,
            stretch: 1.0,
        }
    }

    /// Stretches the windows on the camera's fixes (`fresh_s`,
    /// `window_s`) by `stretch` (the landing controller's
    /// [`super::LandingController::cadence_stretch`]), for a camera slower
    /// or later than they were set for; 1 (the default) leaves them.
    pub fn stretch_to(&mut self, stretch: f64) {
        if stretch.is_finite() && stretch >= 1.0 {
            self.stretch = stretch;
        }
    }

    /// The autopilot's position and velocity estimates at `t_s` (farm
    /// axes, z up), timed only by when they came.
    pub fn estimate(&mut self, t_s: f64, position_m: DVec3, velocity_mps: DVec3) {
        self.estimate_stamped(t_s, t_s, position_m, velocity_mps);
    }

    /// As [`TagServo::estimate`], with the autopilot's own time stamp,
    /// seconds on its clock. The estimate's inconsistency is fitted over
    /// the stamps: a loaded computer hears estimates in bunches, and PX4
    /// SITL's clock (the simulator's) ran some 15 % slower than this one,
    /// so arrival times misstate the rate of the position; on its stamps,
    /// PX4's own log shows the inconsistency changing by 0.02 m/s in a
    /// tenth of a second. Where they are placed among the camera's frames
    /// stays their arrival (`t_s`): the frames are timed on this
    /// computer's clock too.
    pub fn estimate_stamped(
        &mut self,
        t_s: f64,
        stamp_s: f64,
        position_m: DVec3,
        velocity_mps: DVec3,
    ) {
        if !(position_m.is_finite() && velocity_mps.is_finite() && stamp_s.is_finite()) {
            return;
        }
        if let (Some(&(t0, s0, _, _)), Some(v0)) = (self.est.back(), self.last_v) {
            if t_s < t0 || stamp_s <= s0 {
                return;
            }
            self.q += (v0 + velocity_mps) * 0.5 * (stamp_s - s0);
        }
        self.last_v = Some(velocity_mps);
        self.est
            .push_back((t_s, stamp_s, position_m, self.q - position_m));
        let keep = (self.cfg.window_s * self.stretch).max(self.cfg.bias_window_s) + 2.0;
        while self.est.front().is_some_and(|(t, _, _, _)| t_s - t > keep) {
            self.est.pop_front();
        }
    }

    /// A fix from a frame taken at `t_s`: the tag's offset from the vehicle
    /// (x, y) and the vehicle's height above it, both by the camera.
    pub fn fix(&mut self, t_s: f64, offset_m: DVec2, height_m: f64) {
        if !(offset_m.is_finite() && height_m.is_finite()) {
            return;
        }
        let Some(p) = self.position_at(t_s) else {
            return;
        };
        self.tags
            .push_back((t_s, p + DVec3::new(offset_m.x, offset_m.y, -height_m)));
        let newest = self.tags.back().map_or(t_s, |(t, _)| *t);
        while self
            .tags
            .front()
            .is_some_and(|(t, _)| newest - t > self.cfg.window_s * self.stretch)
        {
            self.tags.pop_front();
        }
    }

    /// When the latest fix's frame was taken, s.
    pub fn latest_fix_s(&self) -> Option<f64> {
        self.tags.back().map(|(t, _)| *t)
    }

    /// The velocity to command at `now_s` to close on the tag and hold
    /// `height_m` above it; `None` without a fresh fix or an estimate, or
    /// above the height it steers from. `max_descent_mps` bounds the true
    /// descent.
    pub fn command(
        &mut self,
        now_s: f64,
        height_m: f64,
        max_descent_mps: f64,
    ) -> Option<ServoCommand> {
        let &(newest, _) = self.tags.back()?;
        if now_s - newest > self.cfg.fresh_s * self.stretch {
            return None;
        }
        let &(_, stamp, p, _) = self.est.back()?;
        let (tag, _) = fit(self.tags.iter().copied(), now_s, 3, 0.3);
        let from_tag = p - tag;
        if from_tag.z > self.cfg.below_m {
            return None;
        }
        // The tag's drift in the estimate's frame (its position error
        // changing), fitted over the camera's window; too few fixes for a
        // slope keep the last one. Taken as no drift instead, a fit of the
        // first few fixes, led against none a fifth of a second earlier,
        // made the correction jump by four times the drift.
        let drift_at = |end: f64| {
            fit_line(
                self.tags.iter().copied().filter(|(t, _)| *t <= end),
                end,
                3,
                0.3,
            )
            .map(|(_, slope)| slope)
        };
        if let Some(d) = drift_at(now_s) {
            self.drift = d;
        }
        let drift_before = drift_at(now_s - LEAD_BASE_S).unwrap_or(self.drift);
        // The correction now and a fifth of a second ago: the autopilot
        // follows a command late, so the correction is led by its rate.
        // On the autopilot's stamps, up to its latest estimate.
        let inconsistency_at = |end: f64| {
            let recent = self
                .est
                .iter()
                .filter(|(_, s, _, _)| *s >= end - self.cfg.bias_window_s && *s <= end)
                .map(|&(_, s, _, d)| (s, d));
            fit(recent, end, 3, 0.1).1
        };
        let now_c = inconsistency_at(stamp) + self.drift;
        let before_c = inconsistency_at(stamp - LEAD_BASE_S) + drift_before;
        let led = now_c + (now_c - before_c) * (self.cfg.lead_s / LEAD_BASE_S);
        let m = self.cfg.max_correction_mps;
        let mut correction = led.clamp(DVec3::splat(-m), DVec3::splat(m));
        if let (Some(rate), Some((t0, c0))) = (self.cfg.correction_rate_mps2, self.last_correction)
            && now_s > t0
        {
            let step = DVec3::splat(rate * (now_s - t0));
            correction = c0 + (correction - c0).clamp(-step, step);
        }
        self.last_correction = Some((now_s, correction));
        // Damped, the offset taken ahead by its rate: the position
        // estimate's own (on the autopilot's stamps, as the
        // inconsistency's) less the tag's drift in it; PX4's velocity
        // estimate is what the corrections doubt. Undamped (the default),
        // no fit.
        let ahead = if self.cfg.damping_s > 0.0 {
            let recent = self
                .est
                .iter()
                .filter(|(_, s, _, _)| *s >= stamp - self.cfg.bias_window_s)
                .map(|&(_, s, p, _)| (s, p));
            let rate = fit_line(recent, stamp, 3, 0.1).map_or(DVec3::ZERO, |(_, r)| r);
            from_tag.truncate() + (rate - self.drift).truncate() * self.cfg.damping_s
        } else {
            from_tag.truncate()
        };
        let xy = (-ahead * self.cfg.gain).clamp_length_max(self.cfg.max_mps);
        let z = ((height_m - from_tag.z) * self.cfg.gain).clamp(-max_descent_mps, 1.0);
        Some(ServoCommand {
            velocity_mps: DVec3::new(xy.x, xy.y, z) + correction,
            from_tag_m: from_tag,
            correction_mps: correction,
            drift_mps: self.drift,
        })
    }

    /// The position estimate at `t_s`, interpolated; `None` outside the
    /// estimates kept (a frame older than them, or before any came).
    fn position_at(&self, t_s: f64) -> Option<DVec3> {
        let &(t1, _, p1, _) = self.est.back()?;
        if t_s >= t1 {
            return Some(p1 + self.last_v.unwrap_or(DVec3::ZERO) * (t_s - t1).min(0.2));
        }
        let k = self.est.iter().position(|(t, _, _, _)| *t >= t_s)?;
        if k == 0 {
            return None;
        }
        let (ta, _, pa, _) = self.est[k - 1];
        let (tb, _, pb, _) = self.est[k];
        Some(pa + (pb - pa) * ((t_s - ta) / (tb - ta)))
    }
}

/// The least-squares line through `(t, value)` samples: its value at `at`
/// and its slope; the latest value and no slope from fewer than `min_n`
/// samples or a span under `min_span_s`, when a slope would be noise.
pub(super) fn fit(
    samples: impl Iterator<Item = (f64, DVec3)> + Clone,
    at: f64,
    min_n: usize,
    min_span_s: f64,
) -> (DVec3, DVec3) {
    fit_line(samples.clone(), at, min_n, min_span_s).unwrap_or_else(|| {
        let latest = samples.last().map_or(DVec3::ZERO, |(_, v)| v);
        (latest, DVec3::ZERO)
    })
}

/// As [`fit`], but `None` where there are too few samples for a slope.
fn fit_line(
    samples: impl Iterator<Item = (f64, DVec3)> + Clone,
    at: f64,
    min_n: usize,
    min_span_s: f64,
) -> Option<(DVec3, DVec3)> {
    let n = samples.clone().count();
    let (t_last, _) = samples.clone().last()?;
    let t_first = samples.clone().next().map_or(t_last, |(t, _)| t);
    if n < min_n || t_last - t_first < min_span_s {
        return None;
    }
    let nf = n as f64;
    let mean_t = samples.clone().map(|(t, _)| t).sum::<f64>() / nf;
    let mean_v = samples.clone().map(|(_, v)| v).sum::<DVec3>() / nf;
    let stt: f64 = samples.clone().map(|(t, _)| (t - mean_t).powi(2)).sum();
    let stv: DVec3 = samples.map(|(t, v)| (v - mean_v) * (t - mean_t)).sum();
    let slope = stv / stt;
    Some((mean_v + slope * (at - mean_t), slope))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rand;

    /// The servo led by 0.6 s, as it flew until 2026-12-17: the flights
    /// below were written for it, and check what the lead does.
    fn led() -> ServoConfig {
        ServoConfig {
            lead_s: 0.6,
            ..ServoConfig::default()
        }
    }

    /// A vehicle over a tag at the origin whose autopilot is as PX4 SITL's
    /// was, the servo led (`led`): the position estimate off the truth by
    /// a slow swing of 0.3 m,
    /// its velocity estimate off the rate of that position by a faster
    /// swing of `inconsistency` m/s, velocity commands followed in the
    /// estimate with a 0.5 s lag; estimates at 50 Hz, commands at 10 Hz,
    /// camera fixes at 8 Hz, 0.1 s late, with 1 cm of noise. The largest
    /// horizontal distance from the tag over the last 20 of 30 s, the
    /// servo's corrections on or off.
    fn hold(inconsistency: f64, correct: bool) -> f64 {
        hold_with(led(), inconsistency, correct)
    }

    fn hold_with(cfg: ServoConfig, inconsistency: f64, correct: bool) -> f64 {
        let mut s = TagServo::new(cfg);
        let mut rng = Rand::new(7, 0);
        let dt = 0.02;
        let mut truth = DVec3::new(0.4, -0.3, 1.5);
        let (mut est_v, mut cmd) = (DVec3::ZERO, DVec3::ZERO);
        let mut frames: VecDeque<(f64, DVec3)> = VecDeque::new();
        let mut worst: f64 = 0.0;
        for k in 0..1500 {
            let t = k as f64 * dt;
            let e = DVec3::new((0.6 * t).sin(), (0.5 * t).cos(), 0.0) * 0.3;
            let e_rate = DVec3::new(0.6 * (0.6 * t).cos(), -0.5 * (0.5 * t).sin(), 0.0) * 0.3;
            let odd = DVec3::new((t / 1.3).sin(), (t / 1.7).cos(), 0.0) * inconsistency;
            est_v += (cmd - est_v) * (dt / 0.5);
            truth += (est_v - e_rate - odd) * dt;
            s.estimate(t, truth + e, est_v);
            if k % 6 == 0 {
                frames.push_back((t, truth));
            }
            while frames.front().is_some_and(|(at, _)| t - at >= 0.1) {
                let (at, p) = frames.pop_front().expect("a frame");
                let noise = DVec2::new(rng.normal(), rng.normal()) * 0.01;
                s.fix(at, -p.truncate() + noise, p.z);
            }
            if k % 5 == 0
                && let Some(c) = s.command(t, 1.5, 0.5)
            {
                cmd = if correct {
                    c.velocity_mps
                } else {
                    c.velocity_mps - c.correction_mps
                };
            }
            if t > 10.0 {
                worst = worst.max(truth.truncate().length());
            }
        }
        worst
    }

    #[test]
    fn holds_over_the_tag_through_the_estimates_errors() {
        let corrected = hold(0.6, true);
        let plain = hold(0.6, false);
        // Seeded: the figures of one flight (0.139, 1.152 and 0.102 m).
        assert!(corrected < 0.16, "corrected: {corrected:.3} m");
        assert!(plain > 0.6, "plain: {plain:.3} m");
        let consistent = hold(0.0, true);
        assert!(
            consistent < 0.12,
            "a consistent estimate: {consistent:.3} m"
        );
    }

    /// A vehicle still over the tag while its position estimate drifts
    /// east at 0.3 m/s (its velocity estimate agreeing): the tag drifts in
    /// the estimate's frame, and the correction is that drift. From the
    /// first fixes on, the correction never overshoots it: the first fit
    /// of a few fixes was once led against "no drift" a fifth of a second
    /// earlier, four times over.
    #[test]
    fn a_drift_first_seen_is_not_led_into_a_jump() {
        let mut s = TagServo::new(led());
        let drift = 0.3;
        let mut worst: f64 = 0.0;
        let mut last = DVec3::ZERO;
        for k in 0..150 {
            let t = k as f64 * 0.02;
            s.estimate(
                t,
                DVec3::new(drift * t, 0.0, 1.0),
                DVec3::new(drift, 0.0, 0.0),
            );
            // Fixes at 8 Hz from 1 s on; the vehicle is over the tag.
            if t >= 1.0 && k % 6 == 0 {
                s.fix(t, DVec2::ZERO, 1.0);
            }
            if k % 5 == 0
                && let Some(c) = s.command(t, 1.0, 0.5)
            {
                worst = worst.max(c.correction_mps.x);
                last = c.correction_mps;
            }
        }
        assert!(worst <= drift + 0.05, "overshot: {worst:.3} m/s");
        assert!((last.x - drift).abs() < 0.02, "settled at {last:?}");
    }

    #[test]
    fn no_command_without_a_fresh_fix_or_above_its_height() {
        let mut s = TagServo::new(ServoConfig::default());
        assert_eq!(s.command(0.0, 1.0, 0.5), None);
        s.estimate(0.0, DVec3::new(0.0, 0.0, 2.0), DVec3::ZERO);
        s.estimate(1.0, DVec3::new(0.0, 0.0, 2.0), DVec3::ZERO);
        s.fix(0.9, DVec2::new(0.1, 0.0), 2.0);
        let c = s.command(1.0, 2.0, 0.5).expect("fresh");
        assert!(c.velocity_mps.x > 0.0, "{c:?}");
        assert!(
            (c.from_tag_m - DVec3::new(-0.1, 0.0, 2.0)).length() < 1e-9,
            "{c:?}"
        );
        assert_eq!(s.command(2.0, 2.0, 0.5), None, "stale");
        s.fix(0.95, DVec2::ZERO, 5.0);
        assert_eq!(s.command(1.0, 2.0, 0.5), None, "too high");
        // A frame older than every estimate kept is not placed.
        let mut s = TagServo::new(ServoConfig::default());
        s.estimate(1.0, DVec3::ZERO, DVec3::ZERO);
        s.fix(0.5, DVec2::ZERO, 1.0);
        assert_eq!(s.latest_fix_s(), None);
    }

    /// A vehicle still over the tag whose position estimate drifts east at
    /// 0.5 m/s while its velocity estimate reads 0.9 m/s: the correction
    /// is the 0.4 m/s of inconsistency and the tag's 0.5 m/s of drift in
    /// the estimate's frame. PX4 stamps an estimate every 8 ms; they
    /// arrive up to 40 ms late, some in bursts. How far the correction
    /// strays from 0.9 m/s.
    fn swing_of_the_correction(stamped: bool) -> f64 {
        let mut s = TagServo::new(led());
        let mut rng = Rand::new(3, 0);
        let (mut heard, mut worst): (f64, f64) = (0.0, 0.0);
        let (mut next_fix, mut next_cmd) = (0.0, 0.0);
        for k in 0..500 {
            let stamp = k as f64 * 0.008;
            heard = heard.max(stamp + rng.range(0.0, 0.04));
            let (p, v) = (DVec3::new(0.5 * stamp, 0.0, 1.0), DVec3::new(0.9, 0.0, 0.0));
            if stamped {
                s.estimate_stamped(heard, stamp, p, v);
            } else {
                s.estimate(heard, p, v);
            }
            if heard >= next_fix {
                s.fix(heard, DVec2::ZERO, 1.0);
                next_fix += 0.125;
            }
            if heard >= next_cmd {
                next_cmd += 0.1;
                if let Some(c) = s.command(heard, 1.0, 0.5)
                    && heard > 1.5
                {
                    worst = worst.max((c.correction_mps.x - 0.9).abs());
                }
            }
        }
        worst
    }

    #[test]
    fn the_estimates_inconsistency_is_fitted_on_the_autopilots_stamps() {
        let stamped = swing_of_the_correction(true);
        let heard = swing_of_the_correction(false);
        // Seeded: 0.047 and 0.211 m/s.
        assert!(stamped < 0.08, "on the stamps: {stamped:.3} m/s off");
        assert!(
            heard > 2.0 * stamped,
            "on arrival: {heard:.3} against {stamped:.3}"
        );
    }

    /// With `correction_rate_mps2`, the correction follows a sudden
    /// disagreement of the velocity estimate no faster than its limit; it
    /// still gets there.
    #[test]
    fn a_rate_limited_correction_changes_no_faster_than_its_limit() {
        let cfg = ServoConfig {
            correction_rate_mps2: Some(1.0),
            ..ServoConfig::default()
        };
        let mut s = TagServo::new(cfg);
        let mut last: Option<(f64, DVec3)> = None;
        let mut end = DVec3::ZERO;
        for k in 0..200 {
            let t = k as f64 * 0.02;
            // Still, but from 1 s on the velocity estimate reads 0.6 m/s
            // east while the position stays put.
            let v = if t >= 1.0 {
                DVec3::new(0.6, 0.0, 0.0)
            } else {
                DVec3::ZERO
            };
            s.estimate(t, DVec3::new(0.0, 0.0, 1.0), v);
            if k % 5 == 0 {
                s.fix(t, DVec2::ZERO, 1.0);
                let c = s.command(t, 1.0, 0.5).expect("a command");
                if let Some((t0, c0)) = last {
                    let d = (c.correction_mps - c0).abs().max_element();
                    assert!(
                        d <= 1.0 * (t - t0) + 1e-9,
                        "at {t:.2} s: {d:.3} m/s in {:.2} s",
                        t - t0
                    );
                }
                last = Some((t, c.correction_mps));
                end = c.correction_mps;
            }
        }
        assert!(end.x > 0.5, "the correction never got there: {end:?}");
        let e = ServoConfig {
            correction_rate_mps2: Some(0.0),
            ..ServoConfig::default()
        }
        .validate()
        .expect_err("a zero rate");
        assert!(e.contains("correction_rate_mps2"), "{e}");
    }

    #[test]
    fn bad_settings_are_named() {
        let e = ServoConfig {
            gain: 0.0,
            ..ServoConfig::default()
        }
        .validate()
        .expect_err("a zero gain");
        assert!(e.contains("landing.servo.gain"), "{e}");
    }
}
