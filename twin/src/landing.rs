//! One precision landing on the dock, flown by the core's
//! [`LandingController`] in a closed loop: a GPS estimate with a bias
//! (RTK, or plain GPS), wind gusts the position controller does not fully
//! reject, a downward camera whose tag fixes follow a statistical model (how
//! often the tag is seen, and how far off the fix is, by height), and the
//! dock as geometry: the 6 cm envelope the V-rails settle, and the pad
//! around it. The outcome follows from the flight, not from a fixed
//! probability. Deterministic for a seed; never reads a clock.

use guard_core::landing::{LandingConfig, LandingController, Step, TagFix};
use guard_core::rng::Rand;
use serde::{Deserialize, Serialize};

/// The world a landing flies in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LandingModel {
    /// GPS error of the estimate, m, 1 sigma a horizontal axis, constant
    /// over a landing (RTK: the paper's 0.5 m radius; plain GPS: a few
    /// metres).
    pub gps_bias_sigma_m: f64,
    /// GPS noise a step, m, 1 sigma an axis.
    pub gps_noise_m: f64,
    /// Position error the gusts leave, m a metre a second of wind, 1 sigma
    /// an axis (assumed: a small quadcopter holds a few centimetres in
    /// light air).
    pub gust_m_per_mps: f64,
    /// How long a gust lasts, s (its correlation time).
    pub gust_time_s: f64,
    /// The vehicle's largest horizontal and vertical speeds while landing,
    /// m/s.
    pub max_speed_mps: f64,
    /// Time constant of the vehicle following a setpoint, s.
    pub response_s: f64,
    /// Chance a frame shows the tag, between these heights (the detector
    /// on renders: every view from 0.5 to 3 m by day, none from 7 m at 640
    /// px and 90 degrees; `guard tag`).
    pub detect_p: f64,
    /// Lowest height the tag is seen from (closer it overfills the view), m.
    pub detect_min_m: f64,
    /// Highest height the tag is seen from, m.
    pub detect_max_m: f64,
    /// Half the downward camera's field of view, degrees: the tag is seen
    /// only inside it.
    pub half_fov_deg: f64,
    /// Error of a fix, m: this much ...
    pub fix_sigma_m: f64,
    /// ... plus this much a metre of height (pose within 1 cm at 2 m).
    pub fix_sigma_per_m: f64,
    /// The dock's envelope: a touchdown this close to the centre settles
    /// into the V-rails, m (the paper: 6 cm).
    pub envelope_m: f64,
    /// Half the pad's side: beyond it the drone is off the pad, m (the
    /// renderer's pad: 1.2 m square).
    pub pad_half_m: f64,
    /// Camera frames a second during the landing.
    pub rate_hz: f64,
}

impl Default for LandingModel {
    fn default() -> Self {
        LandingModel {
            gps_bias_sigma_m: 0.35,
            gps_noise_m: 0.02,
            gust_m_per_mps: 0.003,
            gust_time_s: 2.0,
            max_speed_mps: 1.0,
            response_s: 0.5,
            detect_p: 0.9,
            detect_min_m: 0.25,
            detect_max_m: 5.0,
            half_fov_deg: 30.0,
            fix_sigma_m: 0.003,
            fix_sigma_per_m: 0.003,
            envelope_m: 0.06,
            pad_half_m: 0.6,
            rate_hz: 10.0,
        }
    }
}

impl LandingModel {
    /// Checks every value; names the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("gps_bias_sigma_m", self.gps_bias_sigma_m),
            ("gps_noise_m", self.gps_noise_m),
            ("gust_m_per_mps", self.gust_m_per_mps),
            ("fix_sigma_m", self.fix_sigma_m),
            ("fix_sigma_per_m", self.fix_sigma_per_m),
            ("detect_min_m", self.detect_min_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("landing_model.{name} = {v}: must be zero or more"));
            }
        }
        for (name, v) in [
            ("gust_time_s", self.gust_time_s),
            ("max_speed_mps", self.max_speed_mps),
            ("response_s", self.response_s),
            ("envelope_m", self.envelope_m),
            ("pad_half_m", self.pad_half_m),
            ("rate_hz", self.rate_hz),
            ("detect_max_m", self.detect_max_m),
            ("half_fov_deg", self.half_fov_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("landing_model.{name} = {v}: must be positive"));
            }
        }
        if !(0.0..=1.0).contains(&self.detect_p) {
            return Err(format!(
                "landing_model.detect_p = {}: must be in 0..=1",
                self.detect_p
            ));
        }
        if self.envelope_m > self.pad_half_m {
            return Err("landing_model.envelope_m cannot exceed pad_half_m".into());
        }
        Ok(())
    }
}

/// How a landing ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandingOutcome {
    /// Where the drone touched down relative to the pad's centre (east,
    /// north), m, by the truth.
    pub touchdown_m: [f64; 2],
    /// Inside the envelope: the V-rails settled it onto the contacts.
    pub docked: bool,
    /// On the pad at all.
    pub on_pad: bool,
    /// Every attempt failed: it landed on the safe spot beside the dock.
    pub diverted: bool,
    /// Attempts flown.
    pub attempts: u32,
    /// From arrival above the pad to touchdown, s.
    pub duration_s: f64,
}

/// Flies one landing: the vehicle arrives above the pad (the map's) at the
/// controller's acquisition height, in `wind_mps` of mean wind; `hidden`
/// keeps the tag from ever being seen (a blocked or glaring dock).
pub fn fly(
    model: &LandingModel,
    cfg: &LandingConfig,
    divert_m: [f64; 2],
    wind_mps: f64,
    hidden: bool,
    rng: &mut Rand,
) -> LandingOutcome {
    let dt = 1.0 / model.rate_hz;
    // Truth frame: the pad's centre at the origin. The estimate is the
    // truth plus the GPS bias (and noise).
    let bias = [
        model.gps_bias_sigma_m * rng.normal(),
        model.gps_bias_sigma_m * rng.normal(),
    ];
    let mut c = LandingController::new(*cfg, [0.0, 0.0], divert_m);
    // The vehicle's controlled position (it holds the setpoint, in the
    // estimate's frame, so the truth is off by the bias), and the gusts'
    // residual error on top of it: the truth is `p + gust`.
    let mut p = [-bias[0], -bias[1], cfg.acquire_alt_m];
    let mut gust = [0.0, 0.0];
    let gust_sigma = model.gust_m_per_mps * wind_mps.max(0.0);
    let a = (-dt / model.gust_time_s).exp();
    let blow = |gust: &mut [f64; 2], rng: &mut Rand| {
        for g in gust.iter_mut() {
            *g = a * *g + (1.0 - a * a).sqrt() * gust_sigma * rng.normal();
        }
    };
    let mut t = 0.0;
    let limit_s = 600.0;
    while t < limit_s {
        blow(&mut gust, rng);
        let truth = [p[0] + gust[0], p[1] + gust[1], p[2]];
        let est = [
            truth[0] + bias[0] + model.gps_noise_m * rng.normal(),
            truth[1] + bias[1] + model.gps_noise_m * rng.normal(),
            truth[2],
        ];
        let h = truth[2];
        let in_view = truth[0].hypot(truth[1]) <= h * model.half_fov_deg.to_radians().tan();
        let seen = !hidden
            && in_view
            && h >= model.detect_min_m
            && h <= model.detect_max_m
            && rng.chance(model.detect_p);
        let fix = seen.then(|| {
            let s = model.fix_sigma_m + model.fix_sigma_per_m * h;
            TagFix {
                offset_m: [-truth[0] + s * rng.normal(), -truth[1] + s * rng.normal()],
                height_m: h,
                age_s: 0.0,
            }
        });
        let step = c.step(t, est, fix);
        let target = match step {
            Step::Setpoint(q) => q,
            Step::Abort { .. } => {
                t += dt;
                continue;
            }
            Step::Touchdown(q) | Step::Divert(q) => {
                let diverted = matches!(step, Step::Divert(_));
                // Straight down from here, the gusts still pushing.
                let descent_s = p[2]
                    / if diverted {
                        cfg.descend_mps
                    } else {
                        cfg.touchdown_mps
                    };
                for _ in 0..(descent_s / dt).ceil() as usize {
                    blow(&mut gust, rng);
                }
                let base = if diverted {
                    [q[0] - bias[0], q[1] - bias[1]]
                } else {
                    [p[0], p[1]]
                };
                let xy = [base[0] + gust[0], base[1] + gust[1]];
                let r = xy[0].hypot(xy[1]);
                return LandingOutcome {
                    touchdown_m: xy,
                    docked: !diverted && r <= model.envelope_m,
                    on_pad: xy[0].abs() <= model.pad_half_m && xy[1].abs() <= model.pad_half_m,
                    diverted,
                    attempts: c.attempt(),
                    duration_s: t + descent_s,
                };
            }
        };
        // First-order response to the setpoint, speed limited.
        let goal = [target[0] - bias[0], target[1] - bias[1], target[2]];
        let v: Vec<f64> = (0..3)
            .map(|k| (goal[k] - p[k]) / model.response_s)
            .collect();
        let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let scale = if speed > model.max_speed_mps {
            model.max_speed_mps / speed
        } else {
            1.0
        };
        for k in 0..3 {
            p[k] += v[k] * scale * dt;
        }
        t += dt;
    }
    // Out of time (never by the rules above): land where it is, beside.
    LandingOutcome {
        touchdown_m: [p[0], p[1]],
        docked: false,
        on_pad: false,
        diverted: true,
        attempts: c.attempt(),
        duration_s: t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn many(wind: f64, model: &LandingModel, n: u64) -> Vec<LandingOutcome> {
        let cfg = LandingConfig::default();
        (0..n)
            .map(|k| fly(model, &cfg, [1.5, 0.0], wind, false, &mut Rand::new(k, 77)))
            .collect()
    }

    #[test]
    fn a_thousand_rtk_landings_in_wind_up_to_the_limit_dock() {
        let model = LandingModel::default();
        // Wind from calm to the mission's flight limit (10 m/s).
        let mut all = Vec::new();
        for wind in [0.0, 3.0, 6.0, 10.0] {
            let these = many(wind, &model, 300);
            eprintln!(
                "wind {wind} m/s: {} of 300 docked, {} diverted",
                these.iter().filter(|o| o.docked).count(),
                these.iter().filter(|o| o.diverted).count()
            );
            all.extend(these);
        }
        let docked = all.iter().filter(|o| o.docked).count();
        let off_pad = all.iter().filter(|o| !o.on_pad && !o.diverted).count();
        let worst = all
            .iter()
            .filter(|o| !o.diverted)
            .map(|o| o.touchdown_m[0].hypot(o.touchdown_m[1]))
            .fold(0.0, f64::max);
        let slowest = all.iter().map(|o| o.duration_s).fold(0.0, f64::max);
        eprintln!(
            "{} landings: {docked} docked, {off_pad} off the pad, worst touchdown {:.3} m, slowest {slowest:.1} s",
            all.len(),
            worst
        );
        assert!(
            docked as f64 >= 0.99 * all.len() as f64,
            "{docked} of {}",
            all.len()
        );
        assert_eq!(off_pad, 0);
        // Every landing that did not dock ended on the pad or at the safe spot.
        for o in all.iter().filter(|o| !o.docked) {
            assert!(o.on_pad || o.diverted, "{o:?}");
        }
    }

    #[test]
    fn a_hidden_tag_diverts_to_the_safe_spot() {
        let model = LandingModel::default();
        let cfg = LandingConfig::default();
        for k in 0..20 {
            let o = fly(&model, &cfg, [1.5, 0.0], 4.0, true, &mut Rand::new(k, 5));
            assert!(o.diverted && !o.docked, "{o:?}");
            assert_eq!(o.attempts, cfg.max_attempts);
            // At the safe spot, off by the GPS bias (0.35 m an axis).
            assert!(
                (o.touchdown_m[0] - 1.5).hypot(o.touchdown_m[1]) < 2.0,
                "{o:?}"
            );
        }
    }

    #[test]
    fn the_same_seed_flies_the_same_landing() {
        let model = LandingModel::default();
        let cfg = LandingConfig::default();
        let a = fly(&model, &cfg, [1.5, 0.0], 5.0, false, &mut Rand::new(3, 1));
        let b = fly(&model, &cfg, [1.5, 0.0], 5.0, false, &mut Rand::new(3, 1));
        assert_eq!(a, b);
    }

    #[test]
    fn plain_gps_docks_when_the_tag_is_in_view_and_never_lands_off_the_pad() {
        // Plain GPS (2 m an axis): the tag is often outside the camera's
        // view from 3 m, so some landings divert; none lands off the pad.
        let model = LandingModel {
            gps_bias_sigma_m: 2.0,
            ..LandingModel::default()
        };
        let cfg = LandingConfig::default();
        let all: Vec<LandingOutcome> = (0..300)
            .map(|k| fly(&model, &cfg, [1.5, 0.0], 3.0, false, &mut Rand::new(k, 9)))
            .collect();
        let docked = all.iter().filter(|o| o.docked).count();
        let diverted = all.iter().filter(|o| o.diverted).count();
        eprintln!("plain GPS: {docked} of 300 docked, {diverted} diverted");
        assert!(all.iter().all(|o| o.docked || o.diverted || o.on_pad));
        assert!(docked > 0 && diverted > 0 && docked + diverted >= 295);
    }

    #[test]
    fn bad_values_are_named() {
        let bad = LandingModel {
            detect_p: 1.5,
            ..LandingModel::default()
        };
        assert!(
            bad.validate()
                .err()
                .unwrap_or_default()
                .contains("detect_p")
        );
        assert!(LandingModel::default().validate().is_ok());
    }
}
