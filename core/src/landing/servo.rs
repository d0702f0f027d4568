//! The visual servo for the last metres of a landing on an autopilot flown
//! by velocity commands: from the camera's fixes of the tag and the
//! autopilot's own velocity estimate, the velocity to command so that the
//! vehicle closes on the tag.
//!
//! Why it is more than a gain on the camera's offset: an autopilot flies a
//! velocity command in its own estimate, and that estimate's velocity can be
//! biased against the truth by decimetres a second (PX4 SITL's EKF2 by up to
//! 0.9 m/s over a few seconds, while its GPS velocity was within 0.1 m/s). A
//! proportional servo on the camera alone then settles `bias / gain` away
//! from the tag. This one integrates the estimate's velocity (`q`) and fits
//! a line through `c = r - q` at the frames' times, where `r` is where the
//! camera saw the vehicle from the tag: `c` changes only by the bias (its
//! slope is minus the bias), so the fit gives the bias, and `q` now plus
//! the fit now gives where the vehicle is from the tag now, free of the
//! camera's latency. The command is the true velocity wanted plus the bias.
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
    /// The fixes the bias is fitted over: the last this many seconds.
    pub window_s: f64,
    /// The largest true horizontal speed it asks for, m/s.
    pub max_mps: f64,
    /// The servo steers only while its latest fix is at most this old, s.
    pub fresh_s: f64,
    /// Below this height above the pad the servo steers, m.
    pub below_m: f64,
    /// How far ahead the bias is taken, s: about the autopilot's time to
    /// answer a velocity command.
    pub lead_s: f64,
}

impl Default for ServoConfig {
    fn default() -> Self {
        ServoConfig {
            gain: 3.0,
            window_s: 0.8,
            max_mps: 0.8,
            fresh_s: 0.4,
            below_m: 3.5,
            lead_s: 0.25,
        }
    }
}

impl ServoConfig {
    /// Every setting in range, or the first that is not, named.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("gain", self.gain),
            ("window_s", self.window_s),
            ("max_mps", self.max_mps),
            ("fresh_s", self.fresh_s),
            ("below_m", self.below_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "landing.servo.{name} = {v}: must be a positive number"
                ));
            }
        }
        if !(self.lead_s.is_finite() && self.lead_s >= 0.0) {
            return Err(format!(
                "landing.servo.lead_s = {}: must be zero or more",
                self.lead_s
            ));
        }
        Ok(())
    }
}

/// The servo's state: the integrated velocity estimate and recent fixes.
#[derive(Debug, Clone)]
pub struct TagServo {
    cfg: ServoConfig,
    /// The latest velocity estimate and its time.
    last_v: Option<(f64, DVec3)>,
    /// The integral of the velocity estimate, and its recent values.
    q: DVec3,
    q_at: VecDeque<(f64, DVec3)>,
    /// `r - q` at the frames' times, newest last.
    c: VecDeque<(f64, DVec3)>,
}

/// What the servo asks for, and what it made of the fixes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCommand {
    /// The velocity to command, in the autopilot's estimate (farm axes,
    /// z up), m/s.
    pub velocity_mps: DVec3,
    /// Where the vehicle is now from the tag (x, y; z the height above
    /// it), by the camera and the estimate's velocity since.
    pub from_tag_m: DVec3,
    /// The estimate's velocity bias: estimate minus truth, m/s.
    pub bias_mps: DVec3,
}

impl TagServo {
    /// A servo with no velocity and no fix yet.
    pub fn new(cfg: ServoConfig) -> Self {
        TagServo {
            cfg,
            last_v: None,
            q: DVec3::ZERO,
            q_at: VecDeque::new(),
            c: VecDeque::new(),
        }
    }

    /// The autopilot's velocity estimate at `t_s` (farm axes, z up).
    pub fn velocity(&mut self, t_s: f64, v: DVec3) {
        if !v.is_finite() {
            return;
        }
        if let Some((t0, v0)) = self.last_v {
            if t_s <= t0 {
                return;
            }
            self.q += (v0 + v) * 0.5 * (t_s - t0);
        }
        self.last_v = Some((t_s, v));
        self.q_at.push_back((t_s, self.q));
        while self
            .q_at
            .front()
            .is_some_and(|(t, _)| t_s - t > self.cfg.window_s + 2.0)
        {
            self.q_at.pop_front();
        }
    }

    /// A fix from a frame taken at `t_s`: the tag's offset from the vehicle
    /// (x, y) and the vehicle's height above it, both by the camera.
    pub fn fix(&mut self, t_s: f64, offset_m: DVec2, height_m: f64) {
        let Some(q) = self.q_when(t_s) else { return };
        if !(offset_m.is_finite() && height_m.is_finite()) {
            return;
        }
        let r = DVec3::new(-offset_m.x, -offset_m.y, height_m);
        self.c.push_back((t_s, r - q));
        let newest = self.c.back().map_or(t_s, |(t, _)| *t);
        while self
            .c
            .front()
            .is_some_and(|(t, _)| newest - t > self.cfg.window_s)
        {
            self.c.pop_front();
        }
    }

    /// When the latest fix's frame was taken, s.
    pub fn latest_fix_s(&self) -> Option<f64> {
        self.c.back().map(|(t, _)| *t)
    }

    /// The velocity to command at `now_s` to close on the tag and hold
    /// `height_m` above it; `None` without a fresh fix, or above the
    /// height it steers from. `max_descent_mps` bounds the true descent.
    pub fn command(
        &self,
        now_s: f64,
        height_m: f64,
        max_descent_mps: f64,
    ) -> Option<ServoCommand> {
        let &(newest, _) = self.c.back()?;
        if now_s - newest > self.cfg.fresh_s {
            return None;
        }
        let (c_now, slope) = self.fit(now_s, self.cfg.lead_s);
        let from_tag = self.q + c_now;
        if from_tag.z > self.cfg.below_m {
            return None;
        }
        let bias = -slope;
        let xy = (-from_tag.truncate() * self.cfg.gain).clamp_length_max(self.cfg.max_mps);
        let z = ((height_m - from_tag.z) * self.cfg.gain).clamp(-max_descent_mps, 1.0);
        Some(ServoCommand {
            velocity_mps: DVec3::new(xy.x, xy.y, z) + bias,
            from_tag_m: from_tag,
            bias_mps: bias,
        })
    }

    /// The least-squares quadratic through the recent `c` (a line from
    /// fewer than five fixes or under half a second, a constant from fewer
    /// than three or under a fifth of a second, when more would fit noise):
    /// its value at `t` and its slope at `t + lead`.
    fn fit(&self, t: f64, lead: f64) -> (DVec3, DVec3) {
        let t0 = self.c.back().map_or(t, |b| b.0);
        let span = t0 - self.c.front().map_or(t0, |f| f.0);
        let latest = self.c.back().map_or(DVec3::ZERO, |(_, c)| *c);
        if self.c.len() < 3 || span < 0.2 {
            return (latest, DVec3::ZERO);
        }
        // Normal equations in u = time from the newest fix, per axis.
        let deg = if self.c.len() >= 5 && span >= 0.5 { 2 } else { 1 };
        let mut a = nalgebra::Matrix3::<f64>::zeros();
        let mut b = [nalgebra::Vector3::<f64>::zeros(); 3];
        for (tk, ck) in &self.c {
            let u = tk - t0;
            let basis = nalgebra::Vector3::new(1.0, u, if deg == 2 { u * u } else { 0.0 });
            a += basis * basis.transpose();
            for (axis, v) in ck.to_array().into_iter().enumerate() {
                b[axis] += basis * v;
            }
        }
        if deg == 1 {
            a[(2, 2)] = 1.0;
        }
        let Some(inv) = a.try_inverse() else {
            return (latest, DVec3::ZERO);
        };
        let (u, ul) = (t - t0, t + lead - t0);
        let mut value = [0.0; 3];
        let mut slope = [0.0; 3];
        for axis in 0..3 {
            let k = inv * b[axis];
            value[axis] = k[0] + k[1] * u + k[2] * u * u;
            slope[axis] = k[1] + 2.0 * k[2] * ul;
        }
        (DVec3::from_array(value), DVec3::from_array(slope))
    }

    /// The integrated velocity at `t_s`, interpolated; the latest for a
    /// time after it; `None` before any velocity came.
    fn q_when(&self, t_s: f64) -> Option<DVec3> {
        let &(t1, q1) = self.q_at.back()?;
        if t_s >= t1 {
            // Carried on with the latest velocity.
            let v = self.last_v.map_or(DVec3::ZERO, |(_, v)| v);
            return Some(q1 + v * (t_s - t1));
        }
        let k = self.q_at.iter().position(|(t, _)| *t >= t_s)?;
        if k == 0 {
            return Some(self.q_at[0].1);
        }
        let (ta, qa) = self.q_at[k - 1];
        let (tb, qb) = self.q_at[k];
        Some(qa + (qb - qa) * ((t_s - ta) / (tb - ta)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rand;

    /// A vehicle over the tag whose autopilot tracks velocity commands in an
    /// estimate biased against the truth (a slow swing of `bias_amp` m/s),
    /// with a first-order lag; camera fixes at 8 Hz, 0.1 s late, 1 cm of
    /// noise. Returns the largest horizontal distance from the tag over the
    /// last 20 of 30 s, the servo's bias correction on or off.
    fn hold(bias_amp: f64, correct: bool) -> f64 {
        hold_with(ServoConfig::default(), bias_amp, correct)
    }

    fn hold_with(cfg: ServoConfig, bias_amp: f64, correct: bool) -> f64 {
        let mut s = TagServo::new(cfg);
        let mut rng = Rand::new(7, 0);
        let dt = 0.02;
        let (mut truth, mut est_v) = (DVec3::new(0.4, -0.3, 1.5), DVec3::ZERO);
        let mut cmd = DVec3::ZERO;
        let mut frames: VecDeque<(f64, DVec3)> = VecDeque::new();
        let mut worst: f64 = 0.0;
        for k in 0..1500 {
            let t = k as f64 * dt;
            let bias = DVec3::new(
                (t * std::f64::consts::TAU / 8.0).sin(),
                (t * std::f64::consts::TAU / 11.0).cos(),
                0.0,
            ) * bias_amp;
            // The autopilot: its estimate's velocity follows the command.
            est_v += (cmd - est_v) * (dt / 0.25);
            truth += (est_v - bias) * dt;
            s.velocity(t, est_v);
            if k % 6 == 0 {
                frames.push_back((t, truth));
            }
            while frames.front().is_some_and(|(at, _)| t - at >= 0.1) {
                let (at, p) = frames.pop_front().unwrap();
                let noise = DVec2::new(rng.normal(), rng.normal()) * 0.01;
                s.fix(at, -p.truncate() + noise, p.z);
            }
            if let Some(c) = s.command(t, 1.5, 0.5) {
                cmd = if correct {
                    c.velocity_mps
                } else {
                    c.velocity_mps - c.bias_mps
                };
            }
            if t > 10.0 {
                worst = worst.max(truth.truncate().length());
            }
        }
        worst
    }

    #[test]
    fn holds_over_the_tag_through_the_estimates_velocity_bias() {
        let corrected = hold(0.6, true);
        let plain = hold(0.6, false);
        // Seeded: these are the figures of one flight (0.075, 0.329 m).
        assert!(corrected < 0.09, "corrected: {corrected:.3} m");
        assert!(plain > 0.25, "plain: {plain:.3} m");
        // Without a bias it holds within the camera's noise (0.051 m).
        let none = hold(0.0, true);
        assert!(none < 0.06, "no bias: {none:.3} m");
    }

    #[test]
    fn no_command_without_a_fresh_fix_or_above_its_height() {
        let mut s = TagServo::new(ServoConfig::default());
        assert_eq!(s.command(0.0, 1.0, 0.5), None);
        s.velocity(0.0, DVec3::ZERO);
        s.velocity(1.0, DVec3::ZERO);
        s.fix(1.0, DVec2::new(0.1, 0.0), 2.0);
        let c = s.command(1.1, 2.0, 0.5).expect("fresh");
        assert!(c.velocity_mps.x > 0.0, "{c:?}");
        assert_eq!(s.command(2.0, 2.0, 0.5), None, "stale");
        s.fix(1.05, DVec2::ZERO, 5.0);
        assert_eq!(s.command(1.1, 2.0, 0.5), None, "too high");
    }

    #[test]
    fn bad_settings_are_named() {
        let e = ServoConfig {
            gain: 0.0,
            ..ServoConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("landing.servo.gain"), "{e}");
    }
}
