//! Sunrise and sunset from NOAA's solar-position equations.
//!
//! The equations are those of NOAA's Solar Calculator (after Meeus,
//! "Astronomical Algorithms"): the sun's declination and the equation of
//! time from the Julian century, then the hour angle at which the sun's
//! centre is 0.833 degrees below the horizon (refraction and the solar
//! disc). Accurate to about a minute between +/-72 degrees latitude. Pure
//! arithmetic: no clock, no time zone database.

use crate::time::{Date, Duration, MICROS_PER_S, Timestamp};

/// A night for patrol: from the sunset of a date to the next sunrise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Night {
    /// The date whose evening starts the night (local civil date of dusk).
    pub date: Date,
    /// Sunset.
    pub dusk: Timestamp,
    /// The next morning's sunrise.
    pub dawn: Timestamp,
}

/// Sunrise and sunset of `date` (UTC day) at latitude and longitude
/// (degrees, east positive), minutes after that day's 00:00 UTC; `None` when
/// the sun does not rise or does not set that day.
pub fn sunrise_sunset_utc_min(date: Date, lat_deg: f64, lon_deg: f64) -> Option<(f64, f64)> {
    // Two passes: the second evaluates the sun at the first estimate.
    let mut rise = 360.0 - 4.0 * lon_deg;
    let mut set = 1080.0 - 4.0 * lon_deg;
    for _ in 0..2 {
        rise = event_min(date, lat_deg, lon_deg, rise, -1.0)?;
        set = event_min(date, lat_deg, lon_deg, set, 1.0)?;
    }
    Some((rise, set))
}

fn event_min(date: Date, lat_deg: f64, lon_deg: f64, at_min: f64, sign: f64) -> Option<f64> {
    let jd = date.days_since_epoch() as f64 + 2_440_587.5 + at_min / 1440.0;
    let t = (jd - 2_451_545.0) / 36_525.0;
    let l0 = (280.466_46 + t * (36_000.769_83 + t * 0.000_303_2)).rem_euclid(360.0);
    let m = 357.529_11 + t * (35_999.050_29 - 0.000_153_7 * t);
    let e = 0.016_708_634 - t * (0.000_042_037 + 0.000_000_126_7 * t);
    let mr = m.to_radians();
    let c = mr.sin() * (1.914_602 - t * (0.004_817 + 0.000_014 * t))
        + (2.0 * mr).sin() * (0.019_993 - 0.000_101 * t)
        + (3.0 * mr).sin() * 0.000_289;
    let omega = (125.04 - 1934.136 * t).to_radians();
    let lambda = (l0 + c - 0.005_69 - 0.004_78 * omega.sin()).to_radians();
    let eps0 =
        23.0 + (26.0 + (21.448 - t * (46.815 + t * (0.000_59 - t * 0.001_813))) / 60.0) / 60.0;
    let eps = (eps0 + 0.002_56 * omega.cos()).to_radians();
    let decl = (eps.sin() * lambda.sin()).asin();
    let y = (eps / 2.0).tan().powi(2);
    let l0r = l0.to_radians();
    let eq_time = 4.0
        * (y * (2.0 * l0r).sin() - 2.0 * e * mr.sin() + 4.0 * e * y * mr.sin() * (2.0 * l0r).cos()
            - 0.5 * y * y * (4.0 * l0r).sin()
            - 1.25 * e * e * (2.0 * mr).sin())
        .to_degrees();
    let phi = lat_deg.to_radians();
    let cos_ha = 90.833_f64.to_radians().cos() / (phi.cos() * decl.cos()) - phi.tan() * decl.tan();
    if !(-1.0..=1.0).contains(&cos_ha) {
        return None;
    }
    let ha = cos_ha.acos().to_degrees();
    let noon = 720.0 - 4.0 * lon_deg - eq_time;
    Some(noon + sign * 4.0 * ha)
}

/// The night that starts on the evening of `date` at a place, or `None` where
/// the sun does not set or rise (polar day or night).
pub fn night(date: Date, lat_deg: f64, lon_deg: f64) -> Option<Night> {
    // The local evening of `date`: its sunset may fall on the next UTC day.
    // Take the UTC day whose solar noon is nearest the local noon of `date`.
    let (_, set) = sunrise_sunset_utc_min(date, lat_deg, lon_deg)?;
    let (rise_next, _) = sunrise_sunset_utc_min(date.succ(), lat_deg, lon_deg)?;
    let midnight = Timestamp::from_date(date);
    let at = |min: f64| midnight + Duration((min * 60.0 * MICROS_PER_S as f64).round() as i64);
    let dusk = at(set);
    let dawn = at(rise_next + 1440.0);
    (dawn > dusk).then_some(Night { date, dusk, dawn })
}

/// The night under way at `t`, or else the next one to begin.
pub fn current_or_next_night(t: Timestamp, lat_deg: f64, lon_deg: f64) -> Option<Night> {
    let today = t.date();
    let yesterday = Date::from_days_since_epoch(today.days_since_epoch() - 1);
    for d in [yesterday, today, today.succ()] {
        if let Some(n) = night(d, lat_deg, lon_deg)
            && t < n.dawn
        {
            return Some(n);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hm(min: f64) -> (i64, i64) {
        let m = min.rem_euclid(1440.0).round() as i64;
        (m / 60, m % 60)
    }

    #[test]
    fn minneapolis_midsummer_matches_noaa() {
        // Minneapolis 44.98 N 93.27 W, 2025-07-01, as the independent
        // `astral` Python package computes it: sunrise 10:30:51 UTC, sunset
        // 02:03 UTC; 2025-10-31: 12:50:52 and 23:01:47 UTC.
        let d = Date::new(2025, 7, 1).expect("date");
        let (rise, set) = sunrise_sunset_utc_min(d, 44.98, -93.27).expect("sun rises");
        let (rh, rm) = hm(rise);
        let (sh, sm) = hm(set);
        assert!(
            (rh * 60 + rm - (10 * 60 + 31)).abs() <= 1,
            "sunrise {rh}:{rm}"
        );
        assert!((sh * 60 + sm - (2 * 60 + 3)).abs() <= 1, "sunset {sh}:{sm}");
        let n = night(d, 44.98, -93.27).expect("night");
        let hours = n.dawn.since(n.dusk).as_secs_f64() / 3600.0;
        assert!((hours - 8.47).abs() < 0.05, "night of {hours} h");
        let d = Date::new(2025, 10, 31).expect("date");
        let (rise, set) = sunrise_sunset_utc_min(d, 44.98, -93.27).expect("sun rises");
        assert!(
            (rise - (12.0 * 60.0 + 50.87)).abs() < 1.0,
            "sunrise {:?}",
            hm(rise)
        );
        assert!(
            (set - (23.0 * 60.0 + 1.78)).abs() < 1.0,
            "sunset {:?}",
            hm(set)
        );
    }

    #[test]
    fn the_night_under_way_is_found_after_midnight() {
        let d = Date::new(2025, 7, 1).expect("date");
        let n = night(d, 44.98, -93.27).expect("night");
        // 08:00 UTC on 2 July is 03:00 in Minnesota: still the night of 1 July.
        let t = Timestamp::from_date(d.succ()) + Duration::from_secs(8 * 3600);
        assert!(t < n.dawn);
        assert_eq!(current_or_next_night(t, 44.98, -93.27), Some(n));
        // Noon local (17:00 UTC) on 2 July: the next night, that evening's.
        let noon = Timestamp::from_date(d.succ()) + Duration::from_secs(17 * 3600);
        assert_eq!(
            current_or_next_night(noon, 44.98, -93.27).map(|n| n.date),
            Some(d.succ())
        );
    }

    #[test]
    fn nights_are_longer_in_autumn_and_polar_summer_has_none() {
        let at = |m, d| night(Date::new(2025, m, d).expect("date"), 44.98, -93.27).expect("night");
        let len = |n: Night| n.dawn.since(n.dusk).as_secs_f64();
        assert!(len(at(10, 31)) > len(at(6, 21)) + 4.0 * 3600.0);
        assert!(night(Date::new(2025, 6, 21).expect("date"), 78.2, 15.6).is_none());
    }
}
