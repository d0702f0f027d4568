//! Precision landing on the dock's tag, as a sans-IO controller: fed the
//! vehicle's position estimate and, when the downward camera sees it, where
//! the tag is relative to the vehicle; answering with the next position
//! setpoint, or with touchdown, an abort or a diversion.
//!
//! The stages: approach on GPS to above the pad at the acquisition height;
//! acquire the tag; descend with lateral corrections, only while the
//! vehicle is within a cone above the tag's estimate (otherwise hold and
//! correct); when the tag is lost, hold, then climb; abort above the pad and
//! try again; after the last attempt, land on the safe spot beside the dock
//! and say so. The tag's position is kept in the estimate's frame (a GPS
//! bias moves the vehicle and the tag's estimate together, so it cancels)
//! and smoothed over fixes; each fix comes with its frame's age and is
//! placed with the estimate of that moment. The touchdown waits for a fresh
//! fix and for the fixes' trend to keep the tag within tolerance through
//! the drop. For autopilots flown by velocity, [`servo`] steers the last
//! metres. A camera slower or later than the windows were set for
//! stretches them ([`cadence`]). Pure: time comes in with each step; no I/O.

pub mod cadence;
pub mod servo;

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

pub use cadence::Cadence;
pub use servo::{ServoCommand, ServoConfig, TagServo};

use std::collections::VecDeque;

/// Estimates kept for placing late fixes, s.
const RECENT_S: f64 = 2.0;

/// The fixes a touchdown's trend is taken over, s, and the fewest fixes
/// and shortest span that make one.
const TREND_S: f64 = 0.6;
const TREND_MIN_FIXES: usize = 3;
const TREND_MIN_SPAN_S: f64 = 0.2;

/// The least climb for a lost tag, m (see `climb_for_lost_tag`).
const LOST_CLIMB_MIN_M: f64 = 0.2;

/// The descent waits for the touchdown at this fraction of its height.
const WAIT_BELOW_TOUCHDOWN: f64 = 0.8;

/// After the drop's own time, until the vehicle sits (the autopilot's
/// answer and the ground's), s.
const DROP_SETTLE_S: f64 = 0.3;

/// The controller's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LandingConfig {
    /// Height above the pad where the tag is looked for, m (assumed: where
    /// a 16 cm tag has enough pixels for the downward camera).
    pub acquire_alt_m: f64,
    /// Seconds to wait above the pad for a first fix before aborting.
    pub acquire_timeout_s: f64,
    /// Seconds the approach may take to bring the estimate within 0.5 m
    /// and 0.3 m of the acquisition point before the attempt is given up
    /// (an autopilot whose position hold wanders wider would otherwise
    /// keep the landing waiting for ever).
    pub approach_timeout_s: f64,
    /// Descent speed while centred, m/s.
    pub descend_mps: f64,
    /// Lateral error allowed while descending: this much ...
    pub cone_base_m: f64,
    /// ... plus this much a metre of height.
    pub cone_slope: f64,
    /// Below this height the last fix steers the touchdown, m. The
    /// descent waits for its moment a little lower
    /// ([`LandingConfig::wait_height_m`]), where the downward camera must
    /// still see the whole tag with the autopilot's height hold sagging a
    /// decimetre (PX4 SITL's did: from 0.3 m the tag went out of view at
    /// 0.15 m and each loss cost a climb).
    pub touchdown_alt_m: f64,
    /// Speed of the last descent to the pad, m/s (short, so a gust has
    /// little time to push).
    pub touchdown_mps: f64,
    /// A fix this recent, s, measures the lateral error for the touchdown
    /// (the camera's offset, free of the GPS estimate's noise); stretched
    /// for a camera slower or later than nominal ([`cadence`]), as the
    /// fixes' trend is.
    pub fresh_fix_s: f64,
    /// Lateral error allowed for the touchdown, m (inside the dock's 6 cm
    /// envelope, with margin).
    pub touchdown_tolerance_m: f64,
    /// After this long since the attempt first came down to the touchdown
    /// height, s, ...
    pub touchdown_wait_s: f64,
    /// ... a touchdown within this is taken, m (still inside the dock's
    /// 6 cm envelope: a long wait costs energy and risks losing the tag).
    pub touchdown_relaxed_m: f64,
    /// Seconds without a fix before climbing.
    pub lost_hold_s: f64,
    /// Climb a lost tag at most this far, m: no more than doubling the
    /// height (at least 0.2 m up), and no higher than the acquisition
    /// height.
    pub lost_climb_m: f64,
    /// Seconds without a fix before aborting the attempt.
    pub lost_abort_s: f64,
    /// Seconds of descent from the acquisition height before the attempt
    /// is given up.
    pub descend_timeout_s: f64,
    /// Losses of the tag within one attempt before it is given up.
    pub max_losses: u32,
    /// Attempts before diverting to the safe spot.
    pub max_attempts: u32,
    /// Weight of a new fix in the smoothed tag position (0..1].
    pub fix_gain: f64,
    /// The visual servo, for autopilots flown by velocity (PX4): the twin's
    /// flight follows position setpoints and does not use it.
    pub servo: ServoConfig,
}

impl Default for LandingConfig {
    fn default() -> Self {
        LandingConfig {
            acquire_alt_m: 3.0,
            acquire_timeout_s: 10.0,
            approach_timeout_s: 45.0,
            descend_mps: 0.5,
            cone_base_m: 0.03,
            cone_slope: 0.1,
            touchdown_alt_m: 0.45,
            touchdown_mps: 1.5,
            fresh_fix_s: 0.3,
            touchdown_tolerance_m: 0.03,
            touchdown_wait_s: 5.0,
            touchdown_relaxed_m: 0.05,
            lost_hold_s: 1.0,
            lost_climb_m: 1.0,
            lost_abort_s: 6.0,
            descend_timeout_s: 60.0,
            max_losses: 2,
            max_attempts: 3,
            fix_gain: 0.5,
            servo: ServoConfig::default(),
        }
    }
}

impl LandingConfig {
    /// The height above the pad the descent holds at while it waits for a
    /// still, centred moment to touch down, m.
    pub fn wait_height_m(&self) -> f64 {
        self.touchdown_alt_m * WAIT_BELOW_TOUCHDOWN
    }

    /// Checks the settings; names the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("acquire_alt_m", self.acquire_alt_m),
            ("acquire_timeout_s", self.acquire_timeout_s),
            ("approach_timeout_s", self.approach_timeout_s),
            ("descend_mps", self.descend_mps),
            ("touchdown_alt_m", self.touchdown_alt_m),
            ("touchdown_mps", self.touchdown_mps),
            ("fresh_fix_s", self.fresh_fix_s),
            ("touchdown_tolerance_m", self.touchdown_tolerance_m),
            ("touchdown_wait_s", self.touchdown_wait_s),
            ("touchdown_relaxed_m", self.touchdown_relaxed_m),
            ("lost_hold_s", self.lost_hold_s),
            ("lost_abort_s", self.lost_abort_s),
            ("descend_timeout_s", self.descend_timeout_s),
            ("fix_gain", self.fix_gain),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("landing.{name} = {v}: must be a positive number"));
            }
        }
        for (name, v) in [
            ("cone_base_m", self.cone_base_m),
            ("cone_slope", self.cone_slope),
            ("lost_climb_m", self.lost_climb_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("landing.{name} = {v}: must be zero or more"));
            }
        }
        if self.fix_gain > 1.0 {
            return Err(format!("landing.fix_gain = {}: at most 1", self.fix_gain));
        }
        if self.touchdown_alt_m >= self.acquire_alt_m {
            return Err("landing.touchdown_alt_m must be below acquire_alt_m".into());
        }
        if self.touchdown_relaxed_m < self.touchdown_tolerance_m {
            return Err(
                "landing.touchdown_relaxed_m must be at least touchdown_tolerance_m".into(),
            );
        }
        if self.lost_abort_s <= self.lost_hold_s {
            return Err("landing.lost_abort_s must exceed lost_hold_s".into());
        }
        self.servo.validate()?;
        if self.max_attempts == 0 || self.max_losses == 0 {
            return Err("landing.max_attempts and max_losses must be at least 1".into());
        }
        Ok(())
    }
}

/// What the downward camera says this step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TagFix {
    /// The tag's centre relative to the vehicle, horizontal, in the farm's
    /// axes (east, north), metres: the camera's pose of the tag turned by the
    /// vehicle's attitude and heading.
    pub offset_m: [f64; 2],
    /// Height of the camera above the tag, metres.
    pub height_m: f64,
    /// How old its frame was when the fix reached the controller, s: the
    /// offset and height are as the frame saw them, placed with the
    /// estimate of that moment; freshness and loss count from it too.
    #[serde(default)]
    pub age_s: f64,
}

/// What the controller asks for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Step {
    /// Fly to this point of the estimate's frame (east, north, up), m.
    Setpoint([f64; 3]),
    /// Centred low over the tag: land straight down from here.
    Touchdown([f64; 3]),
    /// This attempt is given up: climb back to the acquisition height
    /// above the pad's estimate and try again.
    Abort {
        /// The attempt given up, from 1.
        attempt: u32,
        /// Why.
        reason: AbortReason,
    },
    /// Every attempt failed: land at the safe spot beside the dock.
    Divert([f64; 3]),
}

/// Why an attempt was given up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AbortReason {
    /// Not over the acquisition point within `approach_timeout_s`.
    NotReached,
    /// No fix within `acquire_timeout_s` at the acquisition height.
    NotAcquired,
    /// The fix was lost for `lost_abort_s`.
    Lost,
    /// The descent took longer than `descend_timeout_s` (fixes kept coming
    /// but never let it touch down: too late, or never centred).
    TooSlow,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Since when (set at the first step of the approach).
    Approach {
        since: Option<f64>,
    },
    Acquire {
        since: f64,
    },
    Descend {
        since: f64,
    },
    Done,
}

/// The controller for one landing.
#[derive(Debug, Clone)]
pub struct LandingController {
    cfg: LandingConfig,
    /// The pad on the map, in the estimate's frame (GPS only), and the safe
    /// spot beside the dock.
    pad_m: DVec2,
    divert_m: DVec2,
    stage: Stage,
    attempt: u32,
    /// The tag's smoothed position in the estimate's frame.
    tag_m: Option<DVec2>,
    last_fix: Option<f64>,
    /// Height above the pad the descent is at, m (setpoints descend from
    /// here).
    alt_m: f64,
    /// The fixes' offsets (tag relative to the vehicle) of the last
    /// `TREND_S` (stretched by the cadence), with their frames' times,
    /// newest last.
    offsets: VecDeque<(f64, DVec2)>,
    /// The estimates of the last `RECENT_S`, for placing late fixes.
    recent: VecDeque<(f64, DVec3)>,
    /// When this attempt first came down to the touchdown height.
    low_since: Option<f64>,
    /// The estimate's altitude less the camera's height at the last fix:
    /// where the estimate puts the pad (it may be off by decimetres).
    height_bias: f64,
    /// The tag is lost (climbing for it) since this fix's loss.
    lost: bool,
    /// Losses in this attempt.
    losses: u32,
    /// The camera's cadence: a slow or late one stretches the windows a
    /// fix is fresh in and a trend is taken over.
    cadence: Cadence,
}

impl LandingController {
    /// A landing on the pad at `pad_m` (from the map, as the GPS estimate
    /// knows it), diverting to `divert_m` when every attempt fails.
    pub fn new(cfg: LandingConfig, pad_m: [f64; 2], divert_m: [f64; 2]) -> Self {
        LandingController {
            cfg,
            pad_m: DVec2::from_array(pad_m),
            divert_m: DVec2::from_array(divert_m),
            stage: Stage::Approach { since: None },
            attempt: 1,
            tag_m: None,
            last_fix: None,
            alt_m: cfg.acquire_alt_m,
            offsets: VecDeque::new(),
            recent: VecDeque::new(),
            low_since: None,
            height_bias: 0.0,
            lost: false,
            losses: 0,
            cadence: Cadence::default(),
        }
    }

    /// How much the camera's cadence stretches the landing's time windows
    /// (1 for a camera at nominal or faster; see [`cadence`]): the servo
    /// is told it too ([`TagServo::stretch_to`]).
    pub fn cadence_stretch(&self) -> f64 {
        self.cadence.stretch()
    }

    /// The attempt under way, from 1.
    pub fn attempt(&self) -> u32 {
        self.attempt
    }

    /// The height above the pad the controller wants now, m.
    pub fn height_setpoint(&self) -> f64 {
        self.alt_m
    }

    /// The estimate at `t_s`, interpolated between the steps' (the
    /// earliest kept for a time before them); `None` before the first step.
    fn estimate_at(&self, t_s: f64) -> Option<DVec3> {
        let k = self.recent.iter().position(|(t, _)| *t >= t_s);
        match k {
            None => self.recent.back().map(|(_, e)| *e),
            Some(0) => self.recent.front().map(|(_, e)| *e),
            Some(k) => {
                let (ta, a) = self.recent[k - 1];
                let (tb, b) = self.recent[k];
                Some(a + (b - a) * ((t_s - ta) / (tb - ta)))
            }
        }
    }

    /// Where the controller believes the pad is, in the estimate's frame.
    pub fn pad_estimate(&self) -> [f64; 2] {
        self.tag_m.unwrap_or(self.pad_m).to_array()
    }

    /// One step at time `t_s`: the vehicle's position estimate (east, north,
    /// height above the pad) and this step's fix, if any.
    pub fn step(&mut self, t_s: f64, estimate_m: [f64; 3], fix: Option<TagFix>) -> Step {
        let est = DVec3::from_array(estimate_m);
        self.recent.push_back((t_s, est));
        while self.recent.front().is_some_and(|(t, _)| t_s - t > RECENT_S) {
            self.recent.pop_front();
        }
        if let Some(f) = fix
            && f.offset_m.iter().all(|v| v.is_finite())
        {
            // The fix is where the tag was from the vehicle when its frame
            // was taken: placed with the estimate of that moment, so the
            // vehicle's motion since does not count.
            let seen_at = t_s - f.age_s.max(0.0);
            self.cadence.observe(seen_at, f.age_s);
            let then = self.estimate_at(seen_at).unwrap_or(est);
            let seen = then.truncate() + DVec2::from_array(f.offset_m);
            self.tag_m = Some(match self.tag_m {
                Some(old) => old + (seen - old) * self.cfg.fix_gain,
                None => seen,
            });
            self.last_fix = Some(self.last_fix.map_or(seen_at, |l| l.max(seen_at)));
            self.offsets
                .push_back((seen_at, DVec2::from_array(f.offset_m)));
            let trend_s = TREND_S * self.cadence.stretch();
            while self.offsets.front().is_some_and(|(t, _)| t_s - t > trend_s) {
                self.offsets.pop_front();
            }
            if f.height_m.is_finite() {
                self.height_bias = then.z - f.height_m;
            }
        }
        let target = self.tag_m.unwrap_or(self.pad_m);
        let at = |xy: DVec2, z: f64| [xy.x, xy.y, z];
        match self.stage {
            Stage::Done => Step::Divert(at(self.divert_m, 0.0)),
            Stage::Approach { since } => {
                let since = since.unwrap_or(t_s);
                self.stage = Stage::Approach { since: Some(since) };
                // At the height by the estimate (an autopilot flying the
                // setpoints) or by the camera's latest fix (one whose
                // velocity servo holds the camera there): PX4 SITL's
                // estimate read 0.8 m high while its servo held the camera
                // at 3 m, and an approach judged by the estimate alone
                // never arrived. The setpoints stay in the estimate's
                // frame: leaning them on the camera's bias here would feed
                // the bias back into itself.
                let at_height = |z: f64| (z - self.cfg.acquire_alt_m).abs() < 0.3;
                let by_camera = self.last_fix.is_some() && at_height(est.z - self.height_bias);
                let close =
                    est.truncate().distance(target) < 0.5 && (at_height(est.z) || by_camera);
                if close {
                    self.stage = Stage::Acquire { since: t_s };
                } else if t_s - since > self.cfg.approach_timeout_s {
                    return self.abort(AbortReason::NotReached);
                }
                self.alt_m = self.cfg.acquire_alt_m;
                Step::Setpoint(at(target, self.cfg.acquire_alt_m))
            }
            Stage::Acquire { since } => {
                if self.last_fix.is_some_and(|f| f >= since) {
                    self.stage = Stage::Descend { since: t_s };
                    self.alt_m = (est.z - self.height_bias).min(self.cfg.acquire_alt_m);
                    return Step::Setpoint(at(target, self.alt_m + self.height_bias));
                }
                if t_s - since > self.cfg.acquire_timeout_s {
                    return self.abort(AbortReason::NotAcquired);
                }
                Step::Setpoint(at(target, self.cfg.acquire_alt_m))
            }
            Stage::Descend { since } => {
                if t_s - since > self.cfg.descend_timeout_s {
                    return self.abort(AbortReason::TooSlow);
                }
                let since_fix = t_s - self.last_fix.unwrap_or(f64::NEG_INFINITY);
                if since_fix > self.cfg.lost_abort_s {
                    return self.abort(AbortReason::Lost);
                }
                if since_fix > self.cfg.lost_hold_s {
                    // Lost: climb once (a wider view) and keep over the
                    // estimate; lost too often, give the attempt up.
                    if !self.lost {
                        self.lost = true;
                        self.losses += 1;
                        if self.losses > self.cfg.max_losses {
                            return self.abort(AbortReason::Lost);
                        }
                        self.alt_m = self.climb_for_lost_tag();
                    }
                    return Step::Setpoint(at(target, self.alt_m + self.height_bias));
                }
                self.lost = false;
                // The camera's own offset when fresh (touchdown needs one),
                // else the estimate's.
                let seen = match self.offsets.back() {
                    Some(&(at, o)) if t_s - at <= self.cfg.fresh_fix_s * self.cadence.stretch() => {
                        Some(o.length())
                    }
                    _ => None,
                };
                let lateral = seen.unwrap_or_else(|| est.truncate().distance(target));
                // Height above the pad: the estimate's, corrected by the
                // camera's at the last fix (the estimate's altitude may be
                // off by decimetres).
                let h = (est.z - self.height_bias).max(0.0);
                // Where the fixes' trend puts the tag when the drop ends:
                // a vehicle still drifting touches down where it drifts to.
                let drop_s = self.cfg.touchdown_alt_m / self.cfg.touchdown_mps + DROP_SETTLE_S;
                // Too few fixes for a trend (the tag half out of view, say)
                // is no leave to touch down.
                let span = match (self.offsets.front(), self.offsets.back()) {
                    (Some(a), Some(b)) => b.0 - a.0,
                    _ => 0.0,
                };
                let trend = self.offsets.len() >= TREND_MIN_FIXES && span >= TREND_MIN_SPAN_S;
                let pts = self.offsets.iter().map(|&(t, o)| (t, o.extend(0.0)));
                let (now, rate) = servo::fit(pts, t_s, TREND_MIN_FIXES, TREND_MIN_SPAN_S);
                let after_drop = (now + rate * drop_s).truncate().length();
                if h <= self.cfg.touchdown_alt_m {
                    self.low_since.get_or_insert(t_s);
                }
                let tolerance = match self.low_since {
                    Some(since) if t_s - since >= self.cfg.touchdown_wait_s => {
                        self.cfg.touchdown_relaxed_m
                    }
                    _ => self.cfg.touchdown_tolerance_m,
                };
                if h <= self.cfg.touchdown_alt_m
                    && seen.is_some_and(|l| l <= tolerance)
                    && trend
                    && after_drop <= tolerance
                {
                    return Step::Touchdown(at(target, 0.0));
                }
                // `alt_m` is the height above the pad to be at; the setpoint
                // puts it in the estimate's frame.
                if lateral <= self.cfg.cone_base_m + self.cfg.cone_slope * h {
                    // Centred enough: go down a step (setpoints at 10 Hz).
                    // No lower than a little under the touchdown height:
                    // the wait for a still, centred moment happens where
                    // the camera still sees the whole tag with margin.
                    self.alt_m = (self.alt_m - self.cfg.descend_mps * 0.1)
                        .max(self.cfg.wait_height_m())
                        .min(h + 0.2);
                }
                Step::Setpoint(at(target, self.alt_m + self.height_bias))
            }
        }
    }

    /// Where to climb to for a lost tag: `lost_climb_m` higher, but no
    /// more than twice the height (at least `LOST_CLIMB_MIN_M` up), and
    /// never above the acquisition height. Doubling the height doubles the
    /// view's width, which is what the climb is for; near the pad, where
    /// the tag leaves the view as the height hold sags a few centimetres,
    /// a climb of a metre and back cost PX4 SITL ten seconds a time.
    fn climb_for_lost_tag(&self) -> f64 {
        let doubled = (2.0 * self.alt_m).max(self.alt_m + LOST_CLIMB_MIN_M);
        (self.alt_m + self.cfg.lost_climb_m)
            .min(doubled)
            .min(self.cfg.acquire_alt_m)
            .max(self.alt_m)
    }

    fn abort(&mut self, reason: AbortReason) -> Step {
        let attempt = self.attempt;
        if attempt >= self.cfg.max_attempts {
            self.stage = Stage::Done;
            return Step::Divert([self.divert_m.x, self.divert_m.y, 0.0]);
        }
        self.attempt += 1;
        self.stage = Stage::Approach { since: None };
        self.last_fix = None;
        self.low_since = None;
        self.lost = false;
        self.losses = 0;
        Step::Abort { attempt, reason }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a camera at `p` (east, north, height) sees of a tag at `tag`,
    /// from a frame `age_s` old.
    fn seen_from(p: [f64; 3], tag: [f64; 2], age_s: f64) -> TagFix {
        TagFix {
            offset_m: [tag[0] - p[0], tag[1] - p[1]],
            height_m: p[2],
            age_s,
        }
    }

    /// Flies the controller with a perfect vehicle that reaches each
    /// setpoint within a step; `see` says whether the tag is seen at a
    /// height; the tag is `bias` off the map's pad.
    fn fly(see: impl Fn(f64) -> bool, bias: [f64; 2]) -> (Vec<Step>, [f64; 3]) {
        let mut c = LandingController::new(LandingConfig::default(), [0.0, 0.0], [2.0, 0.0]);
        let mut p = [0.3, -0.2, 3.0];
        let mut steps = Vec::new();
        for k in 0..2000 {
            let t = k as f64 * 0.1;
            let fix = see(p[2]).then(|| seen_from(p, bias, 0.0));
            let s = c.step(t, p, fix);
            steps.push(s);
            match s {
                Step::Setpoint(q) => p = q,
                Step::Touchdown(q) | Step::Divert(q) => return (steps, q),
                Step::Abort { .. } => {}
            }
        }
        (steps, p)
    }

    /// An autopilot whose position hold wanders 0.8 m from every setpoint
    /// never brings the estimate over the acquisition point: each attempt
    /// times out and the landing diverts beside the dock, never hangs (as
    /// it did against PX4 SITL before the approach had a timeout).
    #[test]
    fn an_approach_that_never_arrives_gives_up_and_diverts() {
        let mut c = LandingController::new(LandingConfig::default(), [0.0, 0.0], [3.0, 0.0]);
        let mut p = [0.8, 0.0, 3.0];
        let mut aborts = Vec::new();
        for k in 0..20_000 {
            let t = k as f64 * 0.1;
            match c.step(t, p, None) {
                Step::Setpoint(q) => p = [q[0] + 0.8, q[1], q[2]],
                Step::Abort { reason, .. } => aborts.push((t, reason)),
                Step::Divert(q) => {
                    assert_eq!(aborts.len(), 2, "{aborts:?}");
                    assert!(aborts.iter().all(|a| a.1 == AbortReason::NotReached));
                    assert_eq!([q[0], q[1]], [3.0, 0.0]);
                    assert!(t < 3.0 * 46.0, "diverted after {t} s");
                    return;
                }
                Step::Touchdown(_) => panic!("touched down without a fix"),
            }
        }
        panic!("still approaching after 2,000 s: {aborts:?}");
    }

    #[test]
    fn lands_on_the_tag_not_on_the_map() {
        let (steps, end) = fly(|h| h < 3.5, [0.4, 0.1]);
        assert!(
            matches!(steps.last(), Some(Step::Touchdown(_))),
            "{:?}",
            steps.last()
        );
        assert!(
            (end[0] - 0.4).abs() < 1e-6 && (end[1] - 0.1).abs() < 1e-6,
            "{end:?}"
        );
    }

    #[test]
    fn a_late_fix_is_placed_where_the_vehicle_was_when_its_frame_was_taken() {
        let mut c = LandingController::new(LandingConfig::default(), [0.0, 0.0], [2.0, 0.0]);
        c.step(0.0, [0.0, 0.0, 3.0], None);
        c.step(0.1, [0.1, 0.0, 3.0], None);
        // Taken at 0.05 s (x = 0.05), the tag 0.5 m east of the vehicle.
        let fix = TagFix {
            offset_m: [0.5, 0.0],
            height_m: 2.9,
            age_s: 0.15,
        };
        c.step(0.2, [0.2, 0.0, 3.0], Some(fix));
        let [x, y] = c.pad_estimate();
        assert!((x - 0.55).abs() < 1e-9 && y.abs() < 1e-9, "{x} {y}");
    }

    #[test]
    fn a_vehicle_held_4_cm_off_touches_down_only_after_the_wait() {
        let cfg = LandingConfig::default();
        let mut c = LandingController::new(cfg, [0.0, 0.0], [2.0, 0.0]);
        // The vehicle holds 4 cm west of every setpoint (a steady push).
        let mut p = [-0.04, 0.0, 3.0];
        let (mut low, mut down) = (None, None);
        for k in 0..2000 {
            let t = k as f64 * 0.1;
            let fix = seen_from(p, [0.0, 0.0], 0.0);
            match c.step(t, p, Some(fix)) {
                Step::Setpoint(q) => p = [q[0] - 0.04, q[1], q[2]],
                Step::Touchdown(_) => {
                    down = Some(t);
                    break;
                }
                s => panic!("{s:?}"),
            }
            if p[2] <= cfg.touchdown_alt_m {
                low.get_or_insert(t);
            }
        }
        let (low, down) = (low.expect("came down"), down.expect("touched down"));
        assert!(down - low >= cfg.touchdown_wait_s - 0.2, "{low} {down}");
        assert!(down - low <= cfg.touchdown_wait_s + 1.0, "{low} {down}");
    }

    /// A centred descent whose every fix comes `late_steps` tenths of a
    /// second late, one a tenth of a second (as the frame saw it: where
    /// the vehicle was then): the aborts, and whether it touched down
    /// (else it diverted).
    fn descend_seeing_late(late_steps: usize) -> (Vec<(f64, AbortReason)>, bool) {
        let cfg = LandingConfig::default();
        let mut c = LandingController::new(cfg, [0.0, 0.0], [2.0, 0.0]);
        let mut p = [0.0, 0.0, 3.0];
        // The estimates so far, oldest first (padded with the start).
        let mut track = vec![p; late_steps + 1];
        let mut aborts = Vec::new();
        for k in 0..2500 {
            let t = k as f64 * 0.1;
            let then = track[track.len() - 1 - late_steps];
            let fix = seen_from(then, [0.0, 0.0], late_steps as f64 * 0.1);
            match c.step(t, p, Some(fix)) {
                Step::Setpoint(q) => p = q,
                Step::Touchdown(_) => return (aborts, true),
                Step::Abort { reason, .. } => aborts.push((t, reason)),
                Step::Divert(_) => return (aborts, false),
            }
            track.push(p);
        }
        panic!("neither touched down nor diverted: {aborts:?}");
    }

    #[test]
    fn fixes_later_than_any_camera_is_given_never_touch_down() {
        // 0.8 s late: older than a fix may ever be and count as fresh
        // (fresh_fix_s stretched as far as a slow camera may stretch it).
        let cfg = LandingConfig::default();
        assert!(0.8 > cfg.fresh_fix_s * cadence::MAX_STRETCH);
        let (aborts, down) = descend_seeing_late(8);
        assert!(!down, "touched down on fixes 0.8 s old: {aborts:?}");
        assert_eq!(aborts.len(), 2, "{aborts:?}");
        assert!(
            aborts.iter().all(|(_, r)| *r == AbortReason::TooSlow),
            "{aborts:?}"
        );
        assert!(aborts[0].0 > cfg.descend_timeout_s, "{aborts:?}");
        // The same fixes on time touch down.
        let mut c = LandingController::new(cfg, [0.0, 0.0], [2.0, 0.0]);
        let mut p = [0.0, 0.0, 3.0];
        let down = (0..1000).any(|k| {
            let fix = seen_from(p, [0.0, 0.0], 0.05);
            match c.step(k as f64 * 0.1, p, Some(fix)) {
                Step::Setpoint(q) => {
                    p = q;
                    false
                }
                s => matches!(s, Step::Touchdown(_)),
            }
        });
        assert!(down);
    }

    #[test]
    fn a_camera_late_by_as_much_every_frame_still_touches_down() {
        // 0.4 s late every frame, more than fresh_fix_s: the camera's own
        // cadence, so its newest fix counts as fresh (before the cadence
        // stretched the windows, this never touched down).
        assert!(0.4 > LandingConfig::default().fresh_fix_s);
        let (aborts, down) = descend_seeing_late(4);
        assert!(down, "{aborts:?}");
        assert!(aborts.is_empty(), "{aborts:?}");
    }

    #[test]
    fn a_tag_never_seen_aborts_each_attempt_then_diverts() {
        let (steps, end) = fly(|_| false, [0.0, 0.0]);
        let aborts: Vec<_> = steps
            .iter()
            .filter_map(|s| match s {
                Step::Abort { attempt, reason } => Some((*attempt, *reason)),
                _ => None,
            })
            .collect();
        assert_eq!(
            aborts,
            vec![(1, AbortReason::NotAcquired), (2, AbortReason::NotAcquired)]
        );
        assert_eq!(end, [2.0, 0.0, 0.0]);
        assert!(matches!(steps.last(), Some(Step::Divert(_))));
    }

    #[test]
    fn a_lost_tag_is_held_then_climbed_for() {
        // Seen above 1.5 m only: the descent stalls there, climbs, retries.
        let (steps, _) = fly(|h| h > 1.5, [0.0, 0.0]);
        let climbed = steps.windows(2).any(|w| match (w[0], w[1]) {
            (Step::Setpoint(a), Step::Setpoint(b)) => b[2] > a[2] + 0.5,
            _ => false,
        });
        assert!(climbed, "never climbed for the tag");
        assert!(matches!(steps.last(), Some(Step::Divert(_))));
    }

    /// An estimate whose altitude reads 0.8 m high while the autopilot
    /// holds the camera 3 m over the tag (PX4 SITL's velocity servo did):
    /// the approach arrives by the camera's height, acquires and lands,
    /// where judged by the estimate's it timed out three times and
    /// diverted.
    #[test]
    fn the_approach_arrives_by_the_cameras_height_when_the_estimate_reads_high() {
        let cfg = LandingConfig::default();
        let mut c = LandingController::new(cfg, [0.0, 0.0], [3.0, 0.0]);
        let high = 0.8;
        let mut truth = [0.2, -0.1, cfg.acquire_alt_m];
        for k in 0..3000 {
            let t = k as f64 * 0.1;
            let fix = seen_from(truth, [0.0, 0.0], 0.0);
            let est = [truth[0], truth[1], truth[2] + high];
            match c.step(t, est, Some(fix)) {
                // Horizontally where asked; the height, by the camera,
                // where the controller wants it.
                Step::Setpoint(q) => truth = [q[0], q[1], c.height_setpoint()],
                Step::Touchdown(_) => return,
                s => panic!("at {t:.1} s: {s:?}"),
            }
        }
        panic!("no touchdown in 300 s");
    }

    #[test]
    fn a_tag_lost_near_the_pad_is_climbed_for_by_doubling_the_height() {
        // Seen above 0.6 m only (the view too narrow below): each loss
        // climbs to twice the height, not a metre up.
        let (steps, _) = fly(|h| h > 0.6, [0.0, 0.0]);
        let climbs: Vec<(f64, f64)> = steps
            .windows(2)
            .filter_map(|w| match (w[0], w[1]) {
                (Step::Setpoint(a), Step::Setpoint(b)) if b[2] > a[2] + 0.1 => Some((a[2], b[2])),
                _ => None,
            })
            .collect();
        assert!(!climbs.is_empty(), "never climbed for the tag");
        for (from, to) in climbs {
            assert!(
                to <= 2.0 * from + 1e-9 && to >= from + LOST_CLIMB_MIN_M - 1e-9,
                "climbed from {from:.2} m to {to:.2} m"
            );
        }
    }

    #[test]
    fn bad_settings_are_named() {
        let bad = LandingConfig {
            descend_mps: 0.0,
            ..LandingConfig::default()
        };
        assert!(
            bad.validate()
                .err()
                .unwrap_or_default()
                .contains("descend_mps")
        );
        let bad = LandingConfig {
            touchdown_alt_m: 5.0,
            ..LandingConfig::default()
        };
        assert!(
            bad.validate()
                .err()
                .unwrap_or_default()
                .contains("touchdown_alt_m")
        );
        assert!(LandingConfig::default().validate().is_ok());
    }
}
