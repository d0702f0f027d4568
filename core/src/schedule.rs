//! The service's calendar: at a given time, which night GUARD is to fly
//! and when to wake for it. Nights run from sunset to sunrise at the
//! farm's position ([`crate::sun`]), within the season (mid-April to the
//! end of October by default), or, for a simulator run, are compressed:
//! nights and days of given lengths from an epoch. After a restart the
//! same time gives the same night, so a service that comes back picks up
//! the right one. Pure arithmetic: no clock, no I/O.

use crate::sun::{self, Night};
use crate::time::{Date, Duration, Timestamp};
use serde::{Deserialize, Serialize};

/// A day of the year, month and day.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct MonthDay {
    /// 1-12.
    pub month: u32,
    /// 1-31.
    pub day: u32,
}

/// The nights of the year GUARD flies: those whose evening falls from
/// `first` to `last`, inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Season {
    /// The first evening.
    pub first: MonthDay,
    /// The last evening.
    pub last: MonthDay,
}

impl Default for Season {
    /// Deer season on a Minnesota farm: 15 April to 31 October.
    fn default() -> Self {
        Season {
            first: MonthDay { month: 4, day: 15 },
            last: MonthDay { month: 10, day: 31 },
        }
    }
}

impl Season {
    /// Whether the evening of `d` is in the season (a season may wrap
    /// over the new year).
    pub fn contains(&self, d: Date) -> bool {
        let md = MonthDay {
            month: d.month,
            day: d.day,
        };
        if self.first <= self.last {
            self.first <= md && md <= self.last
        } else {
            md >= self.first || md <= self.last
        }
    }
}

/// Nights and days of fixed lengths from an epoch (a simulator's
/// compressed calendar); night `k` starts at `epoch + k * (night + day)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Compressed {
    /// The first night's dusk.
    pub epoch: Timestamp,
    /// Length of a night.
    pub night: Duration,
    /// Length of a day.
    pub day: Duration,
}

/// How nights are found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Calendar {
    /// Sunset to sunrise at a place, within a season.
    Sun {
        /// Latitude, degrees.
        lat_deg: f64,
        /// Longitude, degrees east.
        lon_deg: f64,
        /// The season.
        season: Season,
    },
    /// A simulator's compressed nights.
    Compressed(Compressed),
}

/// What the service does next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wake {
    /// Start the night's flight now (it waits for dusk itself, with the
    /// link up and the checks done).
    Fly(Night),
    /// Sleep until `until`, then ask again; `night` is the one it wakes
    /// for (the next in season).
    Sleep {
        /// When to wake.
        until: Timestamp,
        /// The night it wakes for.
        night: Night,
    },
}

/// Why there is no next night.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// The sun neither sets nor rises here for a year.
    #[error("no night at this place within a year of {0}")]
    NoNight(Date),
    /// A compressed night or day of zero length or less.
    #[error("compressed nights and days must be longer than zero")]
    Empty,
}

/// The night under way at `now`, or else the next one in season.
pub fn night_at(cal: &Calendar, now: Timestamp) -> Result<Night, ScheduleError> {
    match *cal {
        Calendar::Sun {
            lat_deg,
            lon_deg,
            season,
        } => {
            // The night under way (or next), then day by day to the season.
            let first = sun::current_or_next_night(now, lat_deg, lon_deg);
            let mut date = first.map_or(now.date(), |n| n.date);
            for _ in 0..=366 {
                if season.contains(date)
                    && let Some(n) = sun::night(date, lat_deg, lon_deg)
                    && now < n.dawn
                {
                    return Ok(n);
                }
                date = date.succ();
            }
            Err(ScheduleError::NoNight(now.date()))
        }
        Calendar::Compressed(c) => {
            if c.night.0 <= 0 || c.day.0 < 0 {
                return Err(ScheduleError::Empty);
            }
            let period = c.night.0 + c.day.0;
            let k = if now < c.epoch {
                0
            } else {
                let k = now.since(c.epoch).0 / period;
                let dawn = c.epoch.0 + k * period + c.night.0;
                if now.0 < dawn { k } else { k + 1 }
            };
            let dusk = Timestamp(c.epoch.0 + k * period);
            Ok(Night {
                date: Date::from_days_since_epoch(c.epoch.date().days_since_epoch() + k),
                dusk,
                dawn: dusk + c.night,
            })
        }
    }
}

/// What to do at `now`: fly tonight's night from `lead` before its dusk,
/// or sleep until then.
pub fn wake(cal: &Calendar, now: Timestamp, lead: Duration) -> Result<Wake, ScheduleError> {
    let night = night_at(cal, now)?;
    let start = night.dusk - lead;
    Ok(if now >= start {
        Wake::Fly(night)
    } else {
        Wake::Sleep {
            until: start,
            night,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(y: i32, m: u32, d: u32, h: i64) -> Timestamp {
        Timestamp::from_date(Date::new(y, m, d).expect("date")) + Duration(h * 3_600_000_000)
    }

    const FARM: Calendar = Calendar::Sun {
        lat_deg: 44.855,
        lon_deg: -92.817,
        season: Season {
            first: MonthDay { month: 4, day: 15 },
            last: MonthDay { month: 10, day: 31 },
        },
    };

    #[test]
    fn by_day_it_sleeps_until_before_dusk_and_at_night_it_flies_the_night_under_way() {
        let lead = Duration::from_secs(600);
        // 1 July, 18:00 UTC (13:00 in Minnesota): sleep until 10 min before
        // that evening's sunset (about 02:00 UTC on 2 July).
        let Wake::Sleep { until, night } = wake(&FARM, at(2026, 7, 1, 18), lead).expect("wake")
        else {
            panic!("by day it sleeps")
        };
        assert_eq!(night.date, Date::new(2026, 7, 1).expect("date"));
        assert_eq!(until, night.dusk - lead);
        let h = until.since(at(2026, 7, 2, 0)).as_secs_f64() / 3600.0;
        assert!((1.5..2.2).contains(&h), "{h}");
        // 2 July 05:00 UTC (midnight there): the night of 1 July, under way.
        assert_eq!(
            wake(&FARM, at(2026, 7, 2, 5), lead),
            Ok(Wake::Fly(night)),
            "a restart at night picks up the same night"
        );
        // After its dawn: the next evening's.
        let Ok(Wake::Sleep { night: next, .. }) = wake(&FARM, night.dawn, lead) else {
            panic!("after dawn it sleeps")
        };
        assert_eq!(next.date, Date::new(2026, 7, 2).expect("date"));
    }

    #[test]
    fn out_of_season_it_sleeps_until_the_first_evening_of_the_next() {
        let Ok(Wake::Sleep { night, .. }) = wake(&FARM, at(2026, 12, 23, 12), Duration(0)) else {
            panic!("sleeps")
        };
        assert_eq!(night.date, Date::new(2027, 4, 15).expect("date"));
        // The last evening is in, the one after is not.
        let Ok(n) = night_at(&FARM, at(2026, 10, 31, 18)) else {
            panic!()
        };
        assert_eq!(n.date, Date::new(2026, 10, 31).expect("date"));
        let Ok(n) = night_at(&FARM, n.dawn) else {
            panic!()
        };
        assert_eq!(n.date, Date::new(2027, 4, 15).expect("date"));
        // A season over the new year (a southern farm).
        let s = Season {
            first: MonthDay { month: 11, day: 1 },
            last: MonthDay { month: 3, day: 31 },
        };
        assert!(s.contains(Date::new(2026, 12, 23).expect("date")));
        assert!(!s.contains(Date::new(2026, 6, 1).expect("date")));
    }

    #[test]
    fn compressed_nights_follow_each_other_and_a_restart_finds_the_same_one() {
        let epoch = at(2026, 6, 1, 2);
        let cal = Calendar::Compressed(Compressed {
            epoch,
            night: Duration::from_secs(3600),
            day: Duration::from_secs(600),
        });
        let n0 = night_at(&cal, epoch - Duration::from_secs(5)).expect("night");
        assert_eq!(
            (n0.dusk, n0.dawn),
            (epoch, epoch + Duration::from_secs(3600))
        );
        assert_eq!(night_at(&cal, epoch + Duration::from_secs(1800)), Ok(n0));
        let n1 = night_at(&cal, n0.dawn).expect("night");
        assert_eq!(n1.dusk, n0.dawn + Duration::from_secs(600));
        assert_eq!(n1.date, n0.date.succ());
        assert!(matches!(
            wake(&cal, n0.dawn + Duration::from_secs(60), Duration(0)),
            Ok(Wake::Sleep { until, .. }) if until == n1.dusk
        ));
        let empty = Calendar::Compressed(Compressed {
            epoch,
            night: Duration(0),
            day: Duration(0),
        });
        assert_eq!(night_at(&empty, epoch), Err(ScheduleError::Empty));
    }
}
